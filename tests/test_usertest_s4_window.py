"""Defects of the window found by the session-4 new-user run (the sheet's keys, a stale fine-tune line, Save as on
the bundled demo, the loupe and fine-tune settings, the fiducial message)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence, QUndoCommand

from apdesk.qt.help import on_ordinary_keyboards, shortcut_rows, shortcut_sheet_html
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui


def _row(window, name: str) -> tuple[str, str, str]:
    return next(row for row in shortcut_rows(window) if row[1] == name)


def test_the_sheet_lists_undo_by_the_keys_a_keyboard_has_each_once_and_by_its_own_name(make_main_window):
    window = make_main_window(persistent=False)
    # the X11 bindings the new user saw ("Ctrl+Z / F14 / Undo"), and the extra Ctrl+Z once more
    window.act_undo.setShortcuts([QKeySequence("Ctrl+Z"), QKeySequence(Qt.Key.Key_F14), QKeySequence(Qt.Key.Key_Undo),
                                  QKeySequence("Ctrl+Z")])
    window.undo_stack.push(QUndoCommand("Add point M718"))  # the action's text becomes "Undo Add point M718"
    assert window.act_undo.text().replace("&", "").startswith("Undo Add point")
    assert _row(window, "Undo") == ("Edit", "Undo", "Ctrl+Z")
    assert _row(window, "Redo")[0] == "Edit"
    sheet = shortcut_sheet_html(window)
    assert "F14" not in sheet and "Undo Add point" not in sheet
    assert QKeySequence(Qt.Key.Key_Undo) in window.act_undo.shortcuts()  # the binding still works where it exists


def test_every_key_on_the_sheet_is_on_an_ordinary_keyboard_and_named_once(make_main_window):
    window = make_main_window(persistent=False)
    rows = shortcut_rows(window)
    assert len(rows) >= 15
    for _path, name, keys in rows:
        names = keys.split(" / ")
        assert len(names) == len(set(names)), (name, keys)
        for text in names:
            key = QKeySequence.fromString(text, QKeySequence.SequenceFormat.NativeText)
            assert not key.isEmpty() and on_ordinary_keyboards(key), (name, text)
    # the platform's own Undo bindings minus the special keys: what this keyboard types
    undo = [k for k in QKeySequence.keyBindings(QKeySequence.StandardKey.Undo) if on_ordinary_keyboards(k)]
    assert _row(window, "Undo")[2].split(" / ")[0] == undo[0].toString(QKeySequence.SequenceFormat.NativeText)
    assert not on_ordinary_keyboards(QKeySequence(Qt.Key.Key_F14))
    assert not on_ordinary_keyboards(QKeySequence(Qt.Key.Key_Redo))
    assert on_ordinary_keyboards(QKeySequence("Alt+Backspace")) and on_ordinary_keyboards(QKeySequence("F12"))


# ---- the fine-tune line of the status bar is transient ------------------------------------------------------------
@pytest.fixture
def shifted_pair(make_main_window, textured_image):
    """A window showing a textured left photograph and the same moved by (7, -4) px on the right, no points."""
    window = make_main_window(persistent=False)
    left = textured_image(640, 480, seed=5)
    window.panes["left"].set_image_array(left)
    window.panes["right"].set_image_array(np.roll(np.roll(left, -4, axis=0), 7, axis=1))
    window.fit_all()
    return window


def test_the_fine_tune_line_goes_at_the_next_edit_and_after_its_time(qtbot, shifted_pair, monkeypatch):
    import time

    monkeypatch.setattr("apdesk.qt.refine_ui.OUTCOME_SHOWN_MS", 600)
    window, label = shifted_pair, shifted_pair.refine_label
    window.act_fine_tune.setChecked(True)
    a = _click(qtbot, window, "left", (300.0, 200.0))
    _click(qtbot, window, "right", (a[0] + 7 + 2.4, a[1] - 4 - 1.6))  # G0, fine-tuned
    assert label.text().startswith("fine-tune r = ") and window.undo_stack.count() == 1
    qtbot.wait(100)
    assert label.text().startswith("fine-tune r = ")  # its own edit does not clear it
    window.act_fine_tune.setChecked(False)  # not an edit: the line stays
    assert label.text().startswith("fine-tune r = ")
    b = _click(qtbot, window, "left", (420.0, 300.0))
    assert label.text()  # a first click is no edit yet
    _click(qtbot, window, "right", (b[0] + 7 + 3.0, b[1] - 4))  # G1, not fine-tuned: the line of G0 goes
    assert window.undo_stack.count() == 2 and label.text() == ""

    window.select_point(window.project.points[1].id, centre=False)
    window.last_clicked_side = "right"
    started = time.monotonic()
    assert window.fine_tune_selected()  # F: moves G1's right position onto the match, one step
    assert label.text().startswith("fine-tune r = ")
    qtbot.wait(300)
    assert label.text().startswith("fine-tune r = ")  # nothing happened: still shown
    qtbot.waitUntil(lambda: label.text() == "", timeout=3000)  # then its time is up (a real timer)
    assert time.monotonic() - started >= 0.55


# ---- the loupe and fine-tune of every click are the operator's settings ----------------------------------------
def test_loupe_and_fine_tune_every_click_are_remembered_and_fine_tune_is_no_edit(qtbot, make_main_window):
    from apdesk.project.model import Project

    window = make_main_window(persistent=True)
    assert not window.act_loupe.isChecked() and not window.act_fine_tune.isChecked()  # a new user
    window.act_loupe.trigger()
    window.act_fine_tune.trigger()
    assert window.panes["left"].loupe_enabled and window.refine_panel.enabled_box.isChecked()
    assert window.undo_stack.count() == 0 and not window.is_modified() and not window.isWindowModified()
    assert "refine_by_correlation" not in window.project.settings
    window.set_project(Project())  # another project: the switch stays
    assert window.refine_panel.enabled_box.isChecked() and window.act_fine_tune.isChecked()
    window.refine_panel.enabled_box.setChecked(False)  # the dock's box is the same setting
    assert not window.act_fine_tune.isChecked()
    window.refine_panel.enabled_box.setChecked(True)
    window.close()

    again = make_main_window(persistent=True)  # the next start, same settings
    assert again.act_loupe.isChecked() and all(pane.loupe_enabled for pane in again.panes.values())
    assert again.act_fine_tune.isChecked() and again.refine_panel.enabled_box.isChecked()
    again.act_loupe.trigger()
    again.close()
    third = make_main_window(persistent=True)
    assert not third.act_loupe.isChecked() and not third.panes["right"].loupe_enabled


def test_fine_tune_every_click_still_moves_the_second_click_after_a_restart(qtbot, shifted_pair, make_main_window):
    first = make_main_window(persistent=True)
    first.act_fine_tune.trigger()
    first.close()
    window = make_main_window(persistent=True)
    for side in ("left", "right"):
        window.panes[side].set_image_array(shifted_pair.panes[side].pyramid.base)
    window.fit_all()
    a = _click(qtbot, window, "left", (300.0, 200.0))
    _click(qtbot, window, "right", (a[0] + 7 + 2.4, a[1] - 4 - 1.6))
    point = window.project.point(window.selected_id)
    assert point.right == pytest.approx((a[0] + 7, a[1] - 4), abs=0.15)  # snapped to the match
    assert window.undo_stack.count() == 1  # the point, nothing else


# ---- Save as and Export point CSV on the bundled demo -------------------------------------------------------------
@pytest.fixture
def demo_of_a_new_user(tmp_path, monkeypatch, make_main_window):
    """The bundled demo (a copy apdesk takes for its installed data) opened and edited by a user whose home folder has
    no Documents folder yet (QStandardPaths names it all the same); returns ``(window, bundled folder, home)``."""
    import shutil

    from apdesk.commands.points import MovePointCommand
    from apdesk.demo.resources import RESOURCES_ENV, resources_dir

    folder = tmp_path / "share" / "apdesk-resources"
    shutil.copytree(resources_dir(), folder, ignore=shutil.ignore_patterns("exercises", "strip", "paper"))
    monkeypatch.setenv(RESOURCES_ENV, str(folder))
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setattr("apdesk.qt.window_files.documents_dir", lambda: home / "Documents")
    window = make_main_window(persistent=False)
    assert window.open_project(folder / "demo.apdesk.json", interactive=False)
    point = window.project.points[4]
    window.push_edit(MovePointCommand, window.project, point.id, "left", (point.left[0] + 3.0, point.left[1]))
    return window, folder, home


def _save_dialog_answering(monkeypatch, answers: list[str]) -> list[Path]:
    """The window's save dialogs answer ``answers`` in turn (``""``: cancelled); returns the files they proposed."""
    proposed: list[Path] = []

    def dialog(parent, caption, default, *args, **kwargs):
        proposed.append(Path(default))
        return answers.pop(0), ""

    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName", dialog)
    return proposed


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_save_as_on_the_demo_proposes_an_existing_folder_and_refuses_the_bundle_before_asking_replace(
        demo_of_a_new_user, monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    window, bundled, home = demo_of_a_new_user
    before = _tree(bundled)
    answers, questions, warnings = [], [], []
    proposed = _save_dialog_answering(monkeypatch, answers)
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.question",
                        lambda *a, **k: questions.append(a[2]) or QMessageBox.StandardButton.Yes)
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.warning", lambda *a, **k: warnings.append(a[2]))

    answers[:] = [str(bundled / "demo.apdesk.json"), str(home / "demo.apdesk.json")]
    assert window.save_as()
    first = proposed[0]
    assert first.name == "demo.apdesk.json" and first.parent.is_dir()  # a folder the dialog can open
    assert bundled not in first.parents and first.parent != bundled
    assert len(warnings) == 1 and "bundled" in warnings[0]  # the bundle refused at once …
    assert questions == []  # … without a "Replace?" for a file that would not be written
    assert bundled not in proposed[1].parents  # the dialog opened again outside the bundle
    assert _tree(bundled) == before and (home / "demo.apdesk.json").is_file() and not window.is_modified()

    answers[:] = [str(home / "demo.apdesk.json")]  # the user's own file exists now: Replace? is asked, then saved
    assert window.save_as() and len(questions) == 1 and "Replace" in questions[0]


def test_export_point_csv_of_the_demo_never_writes_into_the_bundle(demo_of_a_new_user, monkeypatch):
    window, bundled, home = demo_of_a_new_user
    before = _tree(bundled)
    warnings = []
    proposed = _save_dialog_answering(monkeypatch, [str(bundled / "points.csv"), ""])
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.warning", lambda *a, **k: warnings.append(a[2]))
    window.act_export_csv.trigger()
    assert proposed[0].parent.is_dir() and bundled not in proposed[0].parents and proposed[0].parent != bundled
    assert warnings and _tree(bundled) == before


def test_quit_has_ctrl_q_on_every_platform_and_the_sheet_says_so(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    assert QKeySequence("Ctrl+Q") in window.act_quit.shortcuts()
    assert ("File", "Quit", window.act_quit.shortcut().toString(QKeySequence.SequenceFormat.NativeText)) in [
        (path, name, keys.split(" / ")[0]) for path, name, keys in shortcut_rows(window)]
    window.activateWindow()
    window.table.setFocus()
    qtbot.waitUntil(window.table.hasFocus, timeout=2000)
    qtbot.keyClick(window.table, Qt.Key.Key_Q, Qt.KeyboardModifier.ControlModifier)
    qtbot.waitUntil(lambda: not window.isVisible(), timeout=2000)


def test_at_1280_the_status_bar_labels_stand_apart_and_leave_room_for_messages(qtbot, make_main_window):
    """The new-user run at 1280 × 720: "band 1.01 px (95 %) at the cursor rms 0.212 px" ran together, and a
    fine-tune message was cut to "Fine-tune refused: correl"."""
    from apdesk.qt.main_window import coordinate_text

    window = make_main_window(persistent=False)
    window.resize(1280, 720)
    qtbot.waitUntil(lambda: not window.solving, timeout=5000)
    qtbot.wait(200)  # the empty project's own solve and banner are done: they would clear the solve label below
    window.band_label.setText("band 1.22 px (95 %) at the cursor")
    window.refine_label.setText("fine-tune refused (r = 0.10): click kept")
    window.solve_label.setText("rms 0.228 px   solve 10.4 ms")
    window.coord_label.setText(coordinate_text("right", 759.88, 213.93))
    qtbot.waitUntil(lambda: window.width() == 1280 and window.coord_label.isVisible(), timeout=2000)
    qtbot.wait(50)
    labels = [window.refine_label, window.band_label, window.solve_label, window.coord_label]
    for a, b in zip(labels, labels[1:]):
        text_end = a.x() + a.contentsMargins().left() + a.fontMetrics().horizontalAdvance(a.text())
        assert b.x() + b.contentsMargins().left() - text_end >= 12, (a.text(), b.text())
    room = min(label.x() for label in labels)
    message = "Fine-tune refused: the correlation peak is not well"  # what the bar shows of a message
    # with room to spare: with all four labels shown the room was 297 px, the message 298 (the test passed alone
    # only because the empty project's banner update emptied the solve label before it measured)
    assert room >= window.statusBar().fontMetrics().horizontalAdvance(message) + 12, room
    widths = {len(coordinate_text(side, x, y)) for side in ("left", "right") for x in (-99999.99, 0.0, 19999.99)
              for y in (-99999.99, 7.5)}
    assert len(widths) == 1  # the position keeps its width (no jitter) for every coordinate the bar can show


def test_the_banner_of_a_suspicious_point_names_the_fine_tune_key(qtbot, make_main_window, stereo_scene):
    """The new-user run: a click on the predicted ring at Fit zoom was flagged, F then fixed it — the banner said
    only "re-measure or make it a check point"."""
    from dataclasses import replace

    from apdesk.project.model import Project

    points = list(stereo_scene[0])
    points[9] = replace(points[9], right=(points[9].right[0], points[9].right[1] + 12.0))
    window = make_main_window(persistent=False)
    project = Project()
    project.replace_points(points)
    window.set_project(project)
    for side in ("left", "right"):
        window.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    qtbot.waitUntil(lambda: not window.solving and bool(window.suspicious_points()), timeout=5000)
    text = window.banner.text()
    key = window.act_fine_tune_point.shortcut().toString(QKeySequence.SequenceFormat.NativeText)
    assert points[9].id in text and f"fine-tune it by correlation ({key})" in text and "(Ctrl+K)" in text
