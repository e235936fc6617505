"""Crash recovery at start: every orphaned autosave is offered, with its project, time and point count.

A real apdesk window in a child process edits a saved project and autosaves; while it lives its autosave is
not offered (it holds the owner lock); after ``kill -9`` a new window's start offers it, restores it on a
real click of "Restore", and keeps it until the project is saved.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtWidgets import QApplication, QMessageBox

from apdesk.io.project_file import load_project, save_project
from apdesk.io.recovery_files import orphaned_recoveries, write_recovery
from apdesk.project.model import Point, Project
from apdesk.qt.recovery import RecoveryDialog, recovery_path

pytestmark = pytest.mark.gui

CHILD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication
    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, sys.argv[1])
    from apdesk.project.model import Point
    from apdesk.qt.main_window import MainWindow
    from apdesk.qt.settings import app_settings
    app = QApplication([])
    window = MainWindow(settings=app_settings(), persistent=True)
    assert window.open_project(Path(sys.argv[2]), interactive=False)
    points = list(window.project.points)
    points.append(Point("M99", left=(12.5, 30.0), right=(14.0, 31.5)))
    window.project.replace_points(points)
    window.mark_dirty()
    print(window.autosaver.autosave(), flush=True)
    time.sleep(120)
""")


def _project_file(tmp_path: Path, n: int) -> Path:
    project = Project()
    project.replace_points([Point(f"M{k}", left=(10.0 + k, 20.0), right=(11.0 + k, 21.0)) for k in range(n)])
    path = tmp_path / "site.apdesk.json"
    save_project(project, path)
    os.utime(path, (1_000_000_000, 1_000_000_000))  # long before any autosave
    return path


def _ids(project: Project) -> set[str]:
    return {p.id for p in project.points}


def _answer_dialog(qtbot, button_name: str, seen: list) -> None:
    """Click ``button_name`` of the recovery dialog as soon as it is shown (a real mouse click)."""

    def click():
        dialog = QApplication.activeModalWidget()
        if not isinstance(dialog, RecoveryDialog):
            QTimer.singleShot(20, click)
            return
        seen.append([dialog.list.item(k).text() for k in range(dialog.list.count())])
        qtbot.mouseClick(getattr(dialog, button_name), Qt.MouseButton.LeftButton)

    QTimer.singleShot(0, click)


def test_autosave_of_a_killed_window_is_offered_at_start_and_restored(qtbot, make_main_window, isolated_settings,
                                                                      tmp_path):
    project_path = _project_file(tmp_path, 9)
    settings_dir = Path(isolated_settings.fileName()).parent.parent  # what QSettings.setPath was given
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    started = time.time()
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(settings_dir), str(project_path)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = child.stdout.readline().strip()
        assert line.endswith(".recovery.apdesk.json"), child.stderr.read() if child.poll() is not None else line
        recovery = Path(line)
        window = make_main_window(persistent=False)
        assert window.autosaver.directory == recovery.parent
        assert orphaned_recoveries(recovery.parent) == []  # its window still runs: not offered
        assert not window.offer_recovery_at_start()
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        killed = time.time()
        child.stdout.close()
        child.stderr.close()

    entries = orphaned_recoveries(recovery.parent)
    assert [(e.path, e.project_path, e.points) for e in entries] == [(recovery, project_path.resolve(), 10)]
    seen: list = []
    _answer_dialog(qtbot, "restore_button", seen)
    assert window.offer_recovery_at_start()
    assert len(seen) == 1 and seen[0][0].startswith("site.apdesk.json — autosaved") and "10 points" in seen[0][0]
    saved_at = recovery.stat().st_mtime  # the time shown is when the killed window autosaved, to the second
    assert started - 1 <= saved_at <= killed
    assert f"autosaved {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(saved_at))}," in seen[0][0]
    assert window.project.path == project_path.resolve()
    assert len(window.project) == 10 and "M99" in _ids(window.project)
    assert window.is_modified()
    assert recovery.is_file()  # kept until the project is saved
    assert "M99" not in _ids(load_project(project_path))  # the project file itself is untouched so far
    assert window.save_to(project_path)
    assert not recovery.exists()
    assert "M99" in _ids(load_project(project_path))


def test_later_keeps_every_autosave_and_discard_asks_and_removes_only_that_one(qtbot, make_main_window,
                                                                               tmp_path, monkeypatch):
    window = make_main_window(persistent=False)
    directory = window.autosaver.directory
    project_path = _project_file(tmp_path, 4)
    untitled = Project()
    untitled.replace_points([Point("A", left=(1.0, 2.0), right=(3.0, 4.0))])
    titled = load_project(project_path)
    write_recovery(untitled, recovery_path(directory, None))
    write_recovery(titled, recovery_path(directory, project_path))
    os.utime(recovery_path(directory, None), (2_000_000_000, 2_000_000_000))  # the newer one
    assert untitled.path is None and titled.path == project_path.resolve()  # the copies never became the documents

    seen: list = []
    _answer_dialog(qtbot, "later_button", seen)
    assert not window.offer_recovery_at_start()
    assert "untitled" in seen[0][0] and "1 point" in seen[0][0] and "4 points" in seen[0][1]
    assert f"autosaved {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(2_000_000_000))}," in seen[0][0]
    assert len(orphaned_recoveries(directory)) == 2  # nothing lost by "Later"

    monkeypatch.setattr("apdesk.qt.recovery.QMessageBox.question",
                        lambda *a, **k: QMessageBox.StandardButton.Cancel)
    seen.clear()
    _answer_dialog(qtbot, "discard_button", seen)  # cancelled confirmation: the dialog stays; then "Later"
    QTimer.singleShot(300, lambda: _answer_dialog(qtbot, "later_button", seen))
    assert not window.offer_recovery_at_start()
    assert len(orphaned_recoveries(directory)) == 2

    monkeypatch.setattr("apdesk.qt.recovery.QMessageBox.question",
                        lambda *a, **k: QMessageBox.StandardButton.Discard)
    seen.clear()
    _answer_dialog(qtbot, "discard_button", seen)  # discards the selected (newest, untitled) one
    QTimer.singleShot(300, lambda: _answer_dialog(qtbot, "later_button", seen))
    assert not window.offer_recovery_at_start()
    left = orphaned_recoveries(directory)
    assert [e.project_path for e in left] == [project_path.resolve()]
    assert len(seen) == 2 and len(seen[1]) == 1  # shown again with what is left


def test_the_window_is_shown_before_the_recovery_question_at_start(qtbot, isolated_settings, tmp_path,
                                                                   monkeypatch):
    """The new-user run: after kill -9, ``apdesk`` asked "Recover unsaved work" on an empty screen — the window
    appeared only after the answer; ``apdesk PROJECT`` likewise. Now the question is asked over the window
    (``run_gui`` as ``apdesk`` does)."""
    from argparse import Namespace

    from apdesk.qt.app import run_gui
    from apdesk.qt.main_window import MainWindow
    from apdesk.qt.settings import recovery_directory

    project_path = _project_file(tmp_path, 4)
    write_recovery(load_project(project_path), recovery_path(recovery_directory(isolated_settings), project_path))
    asked: list = []
    # windows of other tests, hidden, not yet deleted; their wrappers are held, so that no new window can be
    # given the id of one that Python has freed meanwhile
    earlier_widgets = list(QApplication.topLevelWidgets())
    earlier = {id(w) for w in earlier_widgets}

    def started() -> list:
        return [w for w in QApplication.topLevelWidgets() if isinstance(w, MainWindow) and id(w) not in earlier]

    def answer_later(dialog):
        windows = started()
        asked.append((len(windows), all(w.isVisible() for w in windows), dialog.parentWidget() in windows))
        dialog.choice = ("later", None)
        return 0

    monkeypatch.setattr(RecoveryDialog, "exec", answer_later)
    monkeypatch.setattr(QApplication, "exec", lambda *a: 0)  # the event loop of apdesk: returns at once
    for project in (None, str(project_path)):  # `apdesk`, and `apdesk PROJECT` whose autosave is newer
        try:
            assert run_gui(Namespace(project=project, demo=False, screenshot=None, select=None)) == 0
        finally:
            for window in started():
                window.undo_stack.setClean()
                window.close()
                window.deleteLater()
            earlier_widgets += QApplication.topLevelWidgets()
            earlier.update(id(w) for w in earlier_widgets)
    assert asked == [(1, True, True), (1, True, True)]


def _older_project_with_newer_autosave(window, tmp_path) -> tuple[Path, Path]:
    """A project of 4 points saved long ago and an orphaned autosave of it with a fifth point, M99."""
    project_path = _project_file(tmp_path, 4)
    project = load_project(project_path)
    project.replace_points(list(project.points) + [Point("M99", left=(12.5, 30.0), right=(14.0, 31.5))])
    recovery = recovery_path(window.autosaver.directory, project_path)
    write_recovery(project, recovery)
    return project_path, recovery


@pytest.mark.parametrize("button", ["restore_button", "discard_button", "later_button"])
def test_opening_a_project_with_an_autosave_asks_as_the_start_does(qtbot, make_main_window, tmp_path, monkeypatch,
                                                                   button):
    """The new-user run: ``apdesk mydemo.apdesk.json`` asked "found unsaved changes … from Thu Dec 17 02:46:01
    2026 … Restore them?" with Yes / No, and No deleted the autosave. Now the recovery dialog of the start: the point
    count and time, Restore, Discard… (confirmed), or Cancel — nothing opened and the autosave kept."""
    window = make_main_window(persistent=True)
    window.undo_stack.setClean()
    project_path, recovery = _older_project_with_newer_autosave(window, tmp_path)
    monkeypatch.setattr("apdesk.qt.recovery.QMessageBox.question",
                        lambda *a, **k: QMessageBox.StandardButton.Discard)  # the confirmation of Discard…
    seen: list = []
    buttons: list = []
    looks = [0]

    def click():
        dialog = QApplication.activeModalWidget()
        if not isinstance(dialog, RecoveryDialog):
            looks[0] += 1
            if looks[0] < 250:  # 5 s
                QTimer.singleShot(20, click)
            return
        seen.append(dialog.list.item(0).text())
        buttons.append(getattr(dialog, button).text())
        qtbot.mouseClick(getattr(dialog, button), Qt.MouseButton.LeftButton)

    QTimer.singleShot(0, click)
    opened = window.open_project(project_path, interactive=True)
    saved_at = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(recovery.stat().st_mtime)) \
        if recovery.exists() else None
    assert len(seen) == 1 and seen[0].startswith("site.apdesk.json — autosaved") and ", 5 points" in seen[0]
    if button == "restore_button":
        assert opened and "M99" in _ids(window.project) and window.is_modified()
        assert recovery.is_file() and f"autosaved {saved_at}," in seen[0]
    elif button == "discard_button":
        assert opened and "M99" not in _ids(window.project) and len(window.project) == 4
        assert not recovery.exists()
    else:
        assert buttons == ["&Cancel"]
        assert not opened and window.project.path != project_path.resolve()
        assert recovery.is_file() and orphaned_recoveries(recovery.parent)[0].path == recovery
    window.undo_stack.setClean()


def test_recovery_dialog_screenshot(qtbot, tmp_path):
    from apdesk.io.recovery_files import RecoveryEntry

    entries = [RecoveryEntry(tmp_path / "a.recovery.apdesk.json", None, 17, 1_800_000_000.0),
               RecoveryEntry(tmp_path / "b.recovery.apdesk.json", tmp_path / "site.apdesk.json", 44, 1_799_990_000.0)]
    dialog = RecoveryDialog(entries)
    qtbot.addWidget(dialog)
    dialog.show()
    qtbot.waitExposed(dialog)
    shot = tmp_path / "recovery_dialog.png"
    assert dialog.grab().save(str(shot))
    if os.environ.get("APDESK_KEEP_SCREENSHOTS"):
        dialog.grab().save(os.environ["APDESK_KEEP_SCREENSHOTS"] + "/recovery_dialog.png")
    assert dialog.list.count() == 2 and dialog.list.currentRow() == 0


def _autosaved(make_main_window, tmp_path):
    """A window on a saved project of 4 points, edited and autosaved: ``(window, project file, autosave)``."""
    window = make_main_window(persistent=False)
    project_path = _project_file(tmp_path, 4)
    assert window.open_project(project_path, interactive=False)
    window.mark_dirty()
    return window, project_path, window.autosaver.autosave()


def test_no_owner_lock_file_is_left_after_a_save_or_a_normal_quit(qtbot, make_main_window, tmp_path):
    window, project_path, recovery = _autosaved(make_main_window, tmp_path)
    owner = recovery.with_name(recovery.name + ".owner")
    assert recovery.is_file() and owner.is_file()
    assert window.save_to(project_path)  # the autosave goes, and its lock file with it
    assert not recovery.exists() and not owner.exists()
    window.mark_dirty()
    window.autosaver.autosave()
    assert owner.is_file()
    window.autosaver.discard()
    assert not owner.exists()
    window.mark_dirty()
    window.autosaver.autosave()
    window.autosaver.stop()  # quitting with the autosave still there (not saved): its lock file stays with it
    assert recovery.is_file() and owner.is_file() and orphaned_recoveries(recovery.parent)[0].path == recovery


def test_save_as_leaves_no_lock_file_of_the_old_autosave_and_start_sweeps_stale_ones(qtbot, make_main_window,
                                                                                      tmp_path):
    """The new-user run: an autosave of the demo, Save as under a new name, kill -9 — the demo's zero-byte
    ``….recovery.apdesk.json.owner`` stayed in the recovery folder for good (its autosave had gone)."""
    window, project_path, old = _autosaved(make_main_window, tmp_path)
    old_owner = old.with_name(old.name + ".owner")
    assert old_owner.is_file()
    renamed = tmp_path / "renamed.apdesk.json"
    assert window.save_to(renamed)  # Save as: the old autosave goes, and its lock with it
    assert not old.exists() and not old_owner.exists()
    window.mark_dirty()
    new = window.autosaver.autosave()
    assert new != old and new.is_file()
    assert sorted(p.name for p in new.parent.iterdir()) == sorted([new.name, new.name + ".info", new.name + ".owner"])

    # a lock file left by a killed window (its autosave gone) is swept at the next start; a live one stays
    from apdesk.io.recovery_files import OwnerLock, remove_stale_locks

    stale = new.parent / "gone-0123456789ab.recovery.apdesk.json.owner"
    stale.write_bytes(b"")
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    held = OwnerLock()
    live = new.parent / "running-0123456789ab.recovery.apdesk.json"
    assert held.claim(live)  # another window that has not autosaved yet
    os.utime(live.with_name(live.name + ".owner"), (time.time() - 3600, time.time() - 3600))
    assert not window.offer_recovery_at_start()  # nothing to offer: the own autosave is held by this window
    assert not stale.exists()
    assert live.with_name(live.name + ".owner").exists() and new.with_name(new.name + ".owner").exists()
    assert remove_stale_locks(new.parent) == []
    held.release()
    window.autosaver.stop()


def test_a_long_recovery_row_is_shown_whole_or_elided_in_its_middle_never_cut(qtbot, tmp_path):
    """The new-user run saw the row cut at the dialog's right edge behind a scroll bar (the folder's end lost)."""
    from apdesk.io.recovery_files import RecoveryEntry

    folder = tmp_path / "a-rather-long-folder-name-of-an-operator" / "campaign-2026" / "strip-07"
    entry = RecoveryEntry(folder / "x.recovery.apdesk.json", folder / "site.apdesk.json", 52, 1_800_000_000.0)
    dialog = RecoveryDialog([entry])
    qtbot.addWidget(dialog)
    dialog.show()
    qtbot.waitExposed(dialog)
    text_width = dialog.list.fontMetrics().horizontalAdvance(entry.describe())
    room = int(0.9 * dialog.screen().availableGeometry().width())
    assert not dialog.list.horizontalScrollBar().isVisible()
    if text_width + 64 <= room:
        assert dialog.list.viewport().width() >= text_width  # the whole row is in view
    else:
        assert dialog.list.textElideMode() == Qt.TextElideMode.ElideMiddle
    assert dialog.list.item(0).toolTip() == str(entry.project_path)
