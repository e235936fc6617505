"""Logging throughout: real command-line runs leave what they read, refused and wrote in the rotating log file.

Each test runs ``python -m apdesk ...`` in a child process with its own log folder (``APDESK_LOG_DIR``) and reads
``apdesk.log`` back: the lines name the modules that did the work (``apdesk.io.images``, ``apdesk.export.pipeline``,
...) and agree with what the run printed and wrote.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

from apdesk.demo.resources import merton_project_path, paper_project_path, resources_dir
from apdesk.logs import LOG_FILE_NAME

ROOT = Path(__file__).resolve().parents[1]
LINE = re.compile(r"^\S+ \S+ (?P<pid>\d+) (?P<level>[A-Z]+) (?P<logger>[\w.]+): (?P<message>.*)$")


def _run(tmp_path: Path, *argv: str) -> tuple[subprocess.CompletedProcess, list[dict[str, str]]]:
    logs = tmp_path / "logs"
    env = {k: v for k, v in os.environ.items() if k != "APDESK_RESOURCES"}
    env.update(APDESK_LOG_DIR=str(logs), PYTHONPATH=str(ROOT), QT_QPA_PLATFORM="offscreen")
    proc = subprocess.run([sys.executable, "-m", "apdesk", *argv], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    text = (logs / LOG_FILE_NAME).read_text(encoding="utf-8")
    lines = [m.groupdict() for m in map(LINE.match, text.splitlines()) if m]
    assert len({line["pid"] for line in lines}) == 1, "a fresh log holds the lines of this one run"
    return proc, lines


def _messages(lines: list[dict[str, str]], logger: str) -> list[str]:
    return [line["message"] for line in lines if line["logger"] == logger]


def test_export_run_logs_what_it_read_and_wrote(tmp_path):
    project, out = merton_project_path(), tmp_path / "out"
    proc, lines = _run(tmp_path, "export", str(project), "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    read = _messages(lines, "apdesk.io.project_file")
    assert any(m.startswith(f"read {project} (project version 1, {project.stat().st_size} bytes)") for m in read), read
    loaded = _messages(lines, "apdesk.io.images")
    for name in ("001.jpg", "002.jpg"):
        assert any(m.startswith(f"loaded {project.parent / name}: 1024 x 768 RGB uint8") for m in loaded), loaded
    exported = _messages(lines, "apdesk.export.pipeline")
    assert any(m.startswith("exporting the normal-case pair of 001.jpg and 002.jpg to " + str(out)) for m in exported)
    assert f"export written: {len(result['files'])} files in {out}" in exported
    assert sorted(p.name for p in out.iterdir()) == sorted(result["files"])
    cli = _messages(lines, "apdesk.cli")
    assert cli[0].startswith("apdesk ") and cli[-1].startswith("exit 0 after ")
    assert all(line["level"] in ("INFO", "WARNING") for line in lines), "DEBUG lines without --debug"


def test_refused_export_into_the_demo_data_is_logged(tmp_path):
    target = resources_dir() / "merton" / "exported"
    proc, lines = _run(tmp_path, "export", str(merton_project_path()), "--out", str(target), "--json")
    assert proc.returncode == 2 and json.loads(proc.stdout)["error"]["code"] == "protected_output"
    assert not target.exists()
    assert f"no export into {target}: apdesk's own files" in _messages(lines, "apdesk.export.pipeline")
    assert any(m.startswith("refused: protected_output") for m in _messages(lines, "apdesk.cli"))
    assert _messages(lines, "apdesk.cli")[-1].startswith("exit 2 after ")


def test_report_and_debug_solve_are_logged(tmp_path):
    report = tmp_path / "r.html"
    proc, lines = _run(tmp_path, "report", str(paper_project_path()), "--out", str(report), "--no-figures")
    assert proc.returncode == 0, proc.stderr
    written = _messages(lines, "apdesk.report.writing")
    assert len(written) == 1 and re.fullmatch(rf"report written: {re.escape(str(report))} \(html, 0 figures, "
                                              rf"{report.stat().st_size} bytes, [0-9.]+ s\)", written[0]), written

    (tmp_path / "logs" / LOG_FILE_NAME).unlink()
    proc, lines = _run(tmp_path, "--debug", "solve", str(merton_project_path()), "--json")
    assert proc.returncode == 0, proc.stderr
    solution = json.loads(proc.stdout)
    solved = _messages(lines, "apdesk.project.solve")
    assert any(m.startswith(f"solved {solution['points_used']} of ") and f"rms {solution['rms_epipolar_px']:.3f} px"
               in m for m in solved), solved
    assert "apdesk.project.solve" in proc.stderr  # --debug: the same lines on stderr too


def _is_logging_call(node: ast.AST, *names: str) -> bool:
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
        and isinstance(node.func.value, ast.Name) and node.func.value.id == "logging" and node.func.attr in names


def test_modules_log_through_their_own_logger():
    # a module's own logger (module level) is named after the module (the log says which module spoke); nothing
    # logs through the root logger, which the rotating file does not receive (another library's logger may be
    # looked up to quieten it)
    for path in sorted((ROOT / "apdesk").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        where = path.relative_to(ROOT)
        for node in ast.walk(tree):
            assert not _is_logging_call(node, "debug", "info", "warning", "error", "exception", "critical", "log"), \
                f"{where}:{node.lineno}: logs through the root logger"
        for node in tree.body:
            if isinstance(node, ast.Assign) and _is_logging_call(node.value, "getLogger"):
                arg = node.value.args[0] if node.value.args else None
                named = (isinstance(arg, ast.Name) and arg.id == "__name__") or \
                    (isinstance(arg, ast.Constant) and str(arg.value).startswith("apdesk"))
                assert named, f"{where}:{node.lineno}: the module's logger is not named after it"
