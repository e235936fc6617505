"""``apdesk solve … | head``: a reader that goes away stops the command quietly (exit 141), not as a bug.

Real processes: the command writes into a real pipe whose reading end is already closed, as when ``head`` has
read its lines and exited. A broken pipe that is not standard output stays an internal error.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from apdesk.errors import EXIT_INTERNAL_ERROR, EXIT_OUTPUT_CLOSED

sys.path.insert(0, str(Path(__file__).parent))
from planted_bug import REPO, run_with_planted_bug  # noqa: E402
from planted_bug import environment as _environment  # noqa: E402

DEMO = REPO / "resources" / "demo.apdesk.json"


def _run_into_a_closed_pipe(argv: list[str], env: dict[str, str]) -> tuple[int, str]:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before apdesk writes its first byte
    try:
        proc = subprocess.run([sys.executable, "-m", "apdesk", *argv], stdout=write_end, stderr=subprocess.PIPE,
                              env=env, text=True, timeout=120)
    finally:
        os.close(write_end)
    return proc.returncode, proc.stderr


def test_a_closed_standard_output_stops_quietly_with_141(tmp_path):
    state = tmp_path / "state"
    for argv in (["solve", str(DEMO)], ["solve", str(DEMO), "--json"]):
        code, stderr = _run_into_a_closed_pipe(argv, _environment(XDG_STATE_HOME=str(state)))
        assert code == EXIT_OUTPUT_CLOSED == 141, (argv, code, stderr)
        assert stderr == "", stderr  # no "internal error", no "Exception ignored … BrokenPipeError"
    assert not list((state / "apdesk").glob("internal-error-*.log"))


def test_the_same_command_into_an_open_pipe_prints_its_report(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(DEMO)], capture_output=True, text=True,
                          env=_environment(XDG_STATE_HOME=str(tmp_path / "state")), timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip(), proc.stderr  # the premise: there is output to break


def test_a_broken_pipe_elsewhere_is_still_a_bug(tmp_path):
    state = tmp_path / "state"
    (tmp_path / "control.csv").write_text("id,X,Y,Z,x,y\n")
    proc = run_with_planted_bug(
        ["resect", "--points", "control.csv", "--focal", "152", "--pixel-size", "0.012", "--principal-point", "10,10"],
        _environment(XDG_STATE_HOME=str(state)), tmp_path, "apdesk.io.control_csv", "read_control_csv",
        body="raise BrokenPipeError(32, 'Broken pipe')  # a pipe other than stdout")
    assert proc.returncode == EXIT_INTERNAL_ERROR, (proc.returncode, proc.stderr)
    assert "internal error" in proc.stderr
    assert len(list((state / "apdesk").glob("internal-error-*.log"))) == 1
