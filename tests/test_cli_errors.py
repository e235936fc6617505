"""One error base class, and the command line telling bad input (exit 2) from a bug (exit 3, a log file).

The bug cases run ``apdesk`` in a real subprocess with a real defect planted in a function the command calls
(the module attribute replaced before the command line is imported): what the user sees is what a bug in the
shipped code would show.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from apdesk.errors import ApdeskError, Cancelled

sys.path.insert(0, str(Path(__file__).parent))
from planted_bug import environment as _environment  # noqa: E402
from planted_bug import run_with_planted_bug  # noqa: E402


def _run_with_planted_bug(argv: list[str], env: dict[str, str], where: Path) -> subprocess.CompletedProcess:
    """``apdesk ARGV`` in a subprocess whose control-point reader raises ZeroDivisionError (a bug, not bad input)."""
    return run_with_planted_bug(argv, env, where, "apdesk.io.control_csv", "read_control_csv")


RESECT = ["resect", "--points", "control.csv", "--focal", "152", "--pixel-size", "0.012", "--principal-point", "10,10"]
RECTIFY = ["rectify", "--image", "facade.png", "--points", "plane.csv", "--gsd", "0.01", "--out", "rect.png"]


@pytest.mark.parametrize("argv", [RESECT, RECTIFY], ids=["resect", "rectify"])
def test_a_bug_exits_3_with_one_line_naming_the_log(tmp_path, argv):
    state = tmp_path / "state"
    proc = _run_with_planted_bug(argv, _environment(XDG_STATE_HOME=str(state)), tmp_path)
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" in lines[0]
    logs = sorted((state / "apdesk").glob("internal-error-*.log"))
    assert len(logs) == 1 and str(logs[0]) in lines[0]
    text = logs[0].read_text()
    assert "Traceback" in text and "ZeroDivisionError" in text and "the planted bug" in text
    assert f"apdesk {' '.join(argv)}" in text
    assert not [p for p in logs[0].parent.iterdir() if p.name.endswith(".tmp")]  # written atomically


def test_a_bug_with_json_is_one_internal_error_object(tmp_path):
    state = tmp_path / "state"
    proc = _run_with_planted_bug([*RESECT, "--json"], _environment(XDG_STATE_HOME=str(state)), tmp_path)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    assert proc.stderr == ""
    obj = json.loads(proc.stdout)
    assert proc.stdout.count("\n") == 1
    assert obj["ok"] is False and obj["error"]["code"] == "internal_error"
    assert "\n" not in obj["error"]["message"] and "Traceback" not in obj["error"]["message"]
    log = Path(obj["error"]["log"])
    assert log.parent == state / "apdesk" and "ZeroDivisionError" in log.read_text()


def test_the_log_falls_back_to_the_temporary_directory(tmp_path):
    blocked = tmp_path / "not-a-directory"
    blocked.write_text("")
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    env = _environment(XDG_STATE_HOME=str(blocked), TMPDIR=str(temporary))
    proc = _run_with_planted_bug([*RESECT, "--json"], env, tmp_path)
    assert proc.returncode == 3, proc.stderr
    log = Path(json.loads(proc.stdout)["error"]["log"])
    assert log.parent == temporary / "apdesk" and "ZeroDivisionError" in log.read_text()


def test_bad_input_is_exit_2_not_an_internal_error(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "apdesk", *RESECT, "--json"], capture_output=True, text=True,
                          cwd=tmp_path, env=_environment(XDG_STATE_HOME=str(tmp_path / "state")), timeout=120)
    assert proc.returncode == 2, proc.stderr
    obj = json.loads(proc.stdout)
    assert obj["ok"] is False and obj["error"]["code"] == "file_not_found" and "log" not in obj["error"]
    state = tmp_path / "state" / "apdesk"
    assert not list(state.glob("internal-error-*"))  # no internal-error log: only the run's line in apdesk.log
    assert "refused: file_not_found" in (state / "apdesk.log").read_text(encoding="utf-8")


def test_any_apdesk_error_escaping_a_command_is_bad_input(monkeypatch, capsys):
    """The entry point maps every ApdeskError (here one the subcommand does not catch itself) to exit 2."""
    import apdesk.cli.rectify as rectify
    from apdesk.cli import main
    from apdesk.project.model import ProjectError

    def refuse(args):
        raise ProjectError("duplicate_id", "point 'p1' exists")

    monkeypatch.setattr(rectify, "run", refuse)  # register() reads it when main builds the parser
    assert main([*RECTIFY, "--json"]) == 2
    assert json.loads(capsys.readouterr().out) == {"ok": False, "error": {"code": "duplicate_id",
                                                                          "message": "point 'p1' exists"}}
    assert main(RECTIFY) == 2
    assert capsys.readouterr().err == "apdesk: error: point 'p1' exists\n"


def test_a_broken_subcommand_module_fails_loudly(tmp_path):
    """A subcommand whose module cannot be imported is a bug when it is run: exit 3, the log names the module."""
    state = tmp_path / "state"
    script = ("import sys\nsys.modules['apdesk.cli.rectify'] = None\nfrom apdesk.cli import main\n"
              f"sys.exit(main({[*RECTIFY, '--json']!r}))\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=_environment(XDG_STATE_HOME=str(state)), timeout=120)
    assert proc.returncode == 3, (proc.stdout, proc.stderr)
    obj = json.loads(proc.stdout)
    assert obj["error"]["code"] == "internal_error" and "ModuleNotFoundError" in obj["error"]["message"]
    assert "apdesk.cli.rectify" in Path(obj["error"]["log"]).read_text()
    # and asking for every subcommand (as the layering test does) fails at once, naming it
    script = ("import sys\nsys.modules['apdesk.cli.rectify'] = None\nimport apdesk.cli\n"
              "apdesk.cli._subcommand_parser()\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=_environment(),
                          timeout=120)
    assert proc.returncode != 0 and "apdesk.cli.rectify" in proc.stderr


@pytest.mark.parametrize("command", ["solve", "export", "resect", "rectify"])
def test_a_subcommand_imports_only_its_own_module(command):
    """Start-up pays for the subcommand being run: the other subcommands' modules are never imported."""
    others = sorted({"solve", "export", "resect", "rectify"} - {command})
    script = ("import sys\nfrom apdesk.cli import main\n"
              "try:\n"
              f"    main([{command!r}, '--help'])\n"
              "except SystemExit:\n"
              "    pass\n"
              f"print(sorted(m for m in {['apdesk.cli.' + o for o in others]!r} if m in sys.modules))\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=_environment(),
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f"usage: apdesk {command}" in proc.stdout
    assert proc.stdout.splitlines()[-1] == "[]"


def test_help_still_lists_every_subcommand():
    proc = subprocess.run([sys.executable, "-m", "apdesk", "--help"], capture_output=True, text=True,
                          env=_environment(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    for command in ("solve", "export", "resect", "rectify"):
        assert command in proc.stdout


def test_every_error_of_the_project_shares_the_base_class():
    from apdesk.cli._common import CliError
    from apdesk.core.relative_orientation import RelativeOrientationError
    from apdesk.demo.resources import ResourcesNotFound
    from apdesk.export.resample import ExportCancelled
    from apdesk.export.writer import ExportError
    from apdesk.io.errors import FormatError, ImageError
    from apdesk.project.model import ProjectError

    for cls in (CliError, RelativeOrientationError, ResourcesNotFound, ExportError, FormatError, ImageError,
                ProjectError):
        error = cls("demo") if cls is ResourcesNotFound else cls("some_code", "one line")
        assert isinstance(error, ApdeskError) and error.code and error.message == str(error)
    # the standard bases callers test for stay
    assert issubclass(FormatError, ValueError) and issubclass(ProjectError, ValueError)
    assert issubclass(RelativeOrientationError, ValueError) and issubclass(ResourcesNotFound, FileNotFoundError)
    # a cancel is not an error
    assert issubclass(ExportCancelled, Cancelled) and not issubclass(ExportCancelled, ApdeskError)
    assert ImageError("x", "m", line=3).as_dict() == {"code": "x", "message": "m"}


def test_a_cancel_escaping_a_command_is_an_interruption_not_an_error(monkeypatch, capsys):
    import apdesk.cli.rectify as rectify
    from apdesk.cli import main
    from apdesk.export.resample import ExportCancelled

    def cancelled(args):
        raise ExportCancelled("export cancelled")

    monkeypatch.setattr(rectify, "run", cancelled)
    assert main([*RECTIFY, "--json"]) == 130
    assert json.loads(capsys.readouterr().out)["error"]["code"] == "cancelled"
    assert main(RECTIFY) == 130
    assert capsys.readouterr().err == "apdesk rectify: cancelled\n"


def test_where_the_log_goes(monkeypatch, tmp_path):
    from apdesk.logs import log_directory

    monkeypatch.delenv("APDESK_LOG_DIR", raising=False)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    if sys.platform.startswith("linux"):
        assert log_directory() == tmp_path / "state" / "apdesk"
        monkeypatch.setenv("XDG_STATE_HOME", "relative/dir")  # not absolute: ignored, as the XDG spec says
        assert log_directory() == Path.home() / ".local" / "state" / "apdesk"
    monkeypatch.setenv("APDESK_LOG_DIR", str(tmp_path / "logs"))
    assert log_directory() == tmp_path / "logs"
