"""Logging: every run leaves a line in the rotating log; --debug (anywhere) also writes every step to stderr."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


def _run(tmp_path: Path, *argv: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, APDESK_LOG_DIR=str(tmp_path / "logs"), QT_QPA_PLATFORM="offscreen")
    return subprocess.run([sys.executable, "-m", "apdesk", *argv], capture_output=True, text=True, env=env,
                          timeout=120)


def test_every_run_is_logged_to_the_rotating_file(tmp_path):
    out = _run(tmp_path, "solve", str(RESOURCES / "paper" / "paper.apdesk.json"), "--json")
    assert out.returncode == 0 and json.loads(out.stdout)["ok"] is True
    assert out.stderr == ""  # without --debug the terminal stays as it was
    text = (tmp_path / "logs" / "apdesk.log").read_text(encoding="utf-8")
    assert "started: solve" in text and "exit 0 after" in text


def test_debug_anywhere_logs_to_stderr_and_refusals_are_logged(tmp_path):
    out = _run(tmp_path, "solve", str(tmp_path / "missing.csv"), "--debug", "--json")
    assert out.returncode == 2
    assert json.loads(out.stdout)["ok"] is False  # --debug is not an argument of solve: stripped, stdout intact
    assert "DEBUG" in out.stderr or "INFO" in out.stderr
    assert "refused: " in out.stderr and "exit 2 after" in out.stderr
    first = _run(tmp_path, "--debug", "solve", str(RESOURCES / "paper" / "paper.apdesk.json"))
    assert first.returncode == 0 and "exit 0 after" in first.stderr
    log = (tmp_path / "logs" / "apdesk.log").read_text(encoding="utf-8")
    assert log.count("started: solve") == 2


def test_an_unwritable_log_folder_never_stops_a_run(tmp_path):
    blocker = tmp_path / "logs"
    blocker.write_text("a file where the log folder would be\n")
    out = _run(tmp_path, "solve", str(RESOURCES / "paper" / "paper.apdesk.json"), "--json")
    assert out.returncode == 0 and json.loads(out.stdout)["ok"] is True and out.stderr == ""
