"""A bug inside the running window (an exception in a Qt slot) is logged and shown, never a traceback on stderr.

The exceptions are real ones raised in slots run by Qt's event loop (``QTimer.singleShot``), reported through
``sys.excepthook`` as PySide6 reports them; the message box is found and closed by a timer, as an operator would.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QMessageBox, QWidget

from apdesk.qt.app import InternalErrorDialogs, keep_work_in_the_autosave

sys.path.insert(0, str(Path(__file__).parent))
from planted_bug import environment  # noqa: E402

pytestmark = pytest.mark.qt_no_exception_capture  # the hook under test, not pytest-qt's, receives the errors


def _zero_division_in_a_slot():
    return 1 / 0  # the planted bug


def _key_error_in_a_slot():
    return {}["no such key"]  # a second, different bug


class BoxWatcher:
    """Every few ms: note a message box that is open and close it (after ``keep_open`` ticks)."""

    def __init__(self, keep_open: int = 0, while_open=None):
        self.boxes: list[QMessageBox] = []
        self.texts: list[str] = []
        self.keep_open, self.while_open, self._ticks = keep_open, while_open, 0
        self.timer = QTimer()
        self.timer.timeout.connect(self._tick)
        self.timer.start(10)

    def _tick(self):
        box = QApplication.activeModalWidget()
        if not isinstance(box, QMessageBox):
            return
        if all(box is not seen for seen in self.boxes):
            self.boxes.append(box)
            self.texts.append(f"{box.text()}\n{box.informativeText()}")
            self._ticks = 0
            if self.while_open is not None:
                self.while_open()
        self._ticks += 1
        if self._ticks > self.keep_open:
            box.accept()


def test_a_bug_in_a_slot_is_logged_and_shown_and_the_window_keeps_running(qtbot, tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("APDESK_LOG_DIR", str(tmp_path / "logs"))
    window = QWidget()
    qtbot.addWidget(window)
    window.show()
    watcher = BoxWatcher()
    after = []
    with InternalErrorDialogs(window, keep_work=lambda: "Your work is kept in the autosave (here).") as dialogs:
        assert sys.excepthook == dialogs.handle
        QTimer.singleShot(0, _zero_division_in_a_slot)
        qtbot.waitUntil(lambda: bool(watcher.boxes) and not watcher.boxes[0].isVisible(), timeout=10_000)
        QTimer.singleShot(0, lambda: after.append("still running"))  # the event loop goes on after the box
        qtbot.waitUntil(lambda: after == ["still running"], timeout=5_000)
    assert sys.excepthook != dialogs.handle  # uninstalled on leaving
    assert window.isVisible()
    [log] = dialogs.logs
    assert sorted((tmp_path / "logs").iterdir()) == [log]
    text = log.read_text()
    assert "Traceback" in text and "ZeroDivisionError" in text and "the planted bug" in text
    [shown] = watcher.texts
    assert "internal error" in shown and "ZeroDivisionError" in shown and str(log) in shown
    assert "Your work is kept in the autosave (here)." in shown
    assert watcher.boxes[0].parent() is window
    err = capfd.readouterr().err
    assert "Traceback" not in err and "ZeroDivisionError" not in err


def test_never_a_second_box_while_one_is_open(qtbot, tmp_path, monkeypatch, capfd):
    """A different bug while the box is open gets its own log but no second box; the same bug again, nothing."""
    monkeypatch.setenv("APDESK_LOG_DIR", str(tmp_path / "logs"))

    def more_bugs():
        QTimer.singleShot(0, _key_error_in_a_slot)
        QTimer.singleShot(0, _zero_division_in_a_slot)  # the very bug being shown, repeating

    watcher = BoxWatcher(keep_open=10, while_open=more_bugs)
    with InternalErrorDialogs() as dialogs:
        QTimer.singleShot(0, _zero_division_in_a_slot)
        qtbot.waitUntil(lambda: len(dialogs.logs) == 2 and bool(watcher.boxes) and not watcher.boxes[0].isVisible(),
                        timeout=10_000)
        qtbot.wait(100)  # anything still queued has run
    assert len(watcher.boxes) == 1
    assert len(dialogs.logs) == 2 and len(set(dialogs.logs)) == 2
    assert "ZeroDivisionError" in dialogs.logs[0].read_text() and "KeyError" in dialogs.logs[1].read_text()
    assert sorted((tmp_path / "logs").iterdir()) == sorted(dialogs.logs)
    assert "Traceback" not in capfd.readouterr().err


def test_a_bug_in_the_main_window_keeps_the_work_in_the_autosave(qtbot, tmp_path, monkeypatch, make_main_window,
                                                                  capfd):
    from apdesk.io.project_file import load_project

    monkeypatch.setenv("APDESK_LOG_DIR", str(tmp_path / "logs"))
    window = make_main_window(persistent=False)
    assert keep_work_in_the_autosave(window) == "You have no unsaved changes."
    window.mark_dirty()
    recovery = window.autosaver.current_path()
    assert not recovery.exists()
    watcher = BoxWatcher()
    with InternalErrorDialogs(window, keep_work=lambda: keep_work_in_the_autosave(window)):
        QTimer.singleShot(0, _zero_division_in_a_slot)
        qtbot.waitUntil(lambda: bool(watcher.boxes) and not watcher.boxes[0].isVisible(), timeout=10_000)
    assert recovery.is_file() and len(load_project(recovery)) == len(window.project)
    assert f"Your work is kept in the autosave ({recovery})." in watcher.texts[0]
    assert window.isVisible() and "Traceback" not in capfd.readouterr().err


def test_the_workspace_started_from_the_command_line_reports_a_bug_in_a_slot(tmp_path):
    """``apdesk --demo`` in a real process: a bug in a slot after ``app.exec()`` gives a log and a box, no traceback."""
    script = tmp_path / "apdesk_with_a_bug_in_a_slot.py"
    script.write_text(textwrap.dedent("""
        import sys
        from PySide6.QtCore import QTimer
        from PySide6.QtWidgets import QApplication, QMessageBox
        import apdesk.qt.app as app_module

        def buggy_slot():
            return 1 / 0  # the planted bug

        def close_the_box_then_quit():
            box = QApplication.activeModalWidget()
            if isinstance(box, QMessageBox):
                print("box:", box.text(), box.informativeText())
                box.accept()
                QTimer.singleShot(50, QApplication.instance().quit)

        real_make_application = app_module.make_application

        def make_application():
            app = real_make_application()
            QTimer.singleShot(300, buggy_slot)
            closer = QTimer(app)
            closer.timeout.connect(close_the_box_then_quit)
            closer.start(20)
            QTimer.singleShot(10_000, app.quit)  # no box ever (no hook): end anyway, the asserts tell
            return app

        app_module.make_application = make_application
        from apdesk.cli import main
        sys.exit(main(["--demo"]))
    """))
    state = tmp_path / "state"
    env = environment(XDG_STATE_HOME=str(state), HOME=str(tmp_path / "home"), XDG_CONFIG_HOME=str(tmp_path / "config"),
                      QT_QPA_PLATFORM="offscreen")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "ZeroDivisionError" not in proc.stderr
    [log] = (state / "apdesk").glob("internal-error-*.log")
    assert "the planted bug" in log.read_text()
    [shown] = [line for line in proc.stdout.splitlines() if line.startswith("box:")]
    assert "ZeroDivisionError" in shown and str(log) in shown
