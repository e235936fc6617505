"""What the session-3 user test found in the window's words: Redo's keys, the undo history's first line, a control
CSV imported as a point CSV, the fiducial message while calibrated marks are unmeasured, the report's title."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import pytest
from PySide6.QtGui import QKeySequence

from apdesk.io.errors import FormatError
from apdesk.io.points_csv import read_points_csv
from apdesk.io.project_file import load_document
from apdesk.project.model import Project

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


# ---- Redo: the platform's keys, its first one in the menu, all of them on the sheet and in the tooltip -------------
@pytest.mark.gui
def test_redo_shows_the_platforms_primary_key_and_accepts_ctrl_y_and_ctrl_shift_z(qtbot, make_main_window):
    from apdesk.qt.help import shortcut_rows

    win = make_main_window(persistent=False)
    platform = [k for k in QKeySequence.keyBindings(QKeySequence.StandardKey.Redo) if not k.isEmpty()]
    assert platform, "Qt gives Redo keys on every platform"
    edit_menu = win.menuBar().actions()[1].menu()
    assert win.act_redo in edit_menu.actions()
    assert win.act_redo.shortcut() == platform[0]  # what the menu shows beside "Redo"
    keys = win.act_redo.shortcuts()
    for key in ("Ctrl+Y", "Ctrl+Shift+Z"):
        assert QKeySequence(key) in keys
    assert keys[:len(platform)] == platform  # Qt's order kept
    native = [QKeySequence(k).toString(QKeySequence.SequenceFormat.NativeText) for k in ("Ctrl+Y", "Ctrl+Shift+Z")]
    rows = [r for r in shortcut_rows(win) if r[0] == "Edit" and r[1].startswith("Redo")]
    assert len(rows) == 1 and all(k in rows[0][2] for k in native)  # the Keyboard and mouse sheet lists both
    assert all(k in win.act_redo.toolTip() for k in native)
    assert win.act_undo.shortcut() == QKeySequence.keyBindings(QKeySequence.StandardKey.Undo)[0]


# ---- the undo history starts clean and says how the document came --------------------------------------------------
@pytest.mark.gui
def test_the_undo_history_starts_clean_and_names_the_document(qtbot, make_main_window, stereo_scene, tmp_path):
    from apdesk.io.project_file import save_project

    win = make_main_window(persistent=False)
    view = win.history_dock.undo_view
    assert view.emptyLabel() == "New project"  # not "Opened project" for a project that was never opened
    project = Project()
    project.replace_points(stereo_scene[0][:9])
    path = tmp_path / "site.apdesk.json"
    save_project(project, path)
    win.set_project(Project())
    win.undo_stack.push(_noop_command())  # an edit before the open: it must not survive it
    assert win.act_undo.isEnabled()
    assert win.open_project(path, interactive=False)
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert win.undo_stack.count() == 0 and win.undo_stack.isClean()
    assert not win.act_undo.isEnabled() and not win.act_redo.isEnabled()
    assert view.model().rowCount() == 1 and view.emptyLabel() == "Opened site.apdesk.json"
    assert view.model().index(0, 0).data() == "Opened site.apdesk.json"  # the first (and only) line shown
    win.new_project()
    assert view.emptyLabel() == "New project" and not win.act_undo.isEnabled()


def _noop_command():
    from PySide6.QtGui import QUndoCommand

    return QUndoCommand("Something")


# ---- a control or fiducial CSV given as a point CSV says what it is and where it goes ------------------------------
@pytest.mark.parametrize("header, what, where", [
    ("id,x,y,X,Y,Z", "control-point CSV of one photograph", "apdesk resect --points"),
    ("id,x,y,X,Y", "control-point CSV of a plane", "apdesk rectify --points"),
    ("id,X,Y,Z", "object coordinates", "Control points ▸ Import CSV"),
    ("id,x,y,film_x,film_y", "fiducial CSV", "apdesk resect --fiducials"),
    ("id,film_x,film_y", "fiducial calibration CSV", "Fiducials ▸ Import fiducials CSV"),
])
def test_a_single_photograph_csv_read_as_a_point_csv_says_what_it_is(tmp_path, header, what, where):
    path = tmp_path / "some.csv"
    path.write_text(header + "\nC1," + ",".join(["1.5"] * (header.count(",") - 1)) + "\n", encoding="utf-8")
    with pytest.raises(FormatError) as caught:
        read_points_csv(path)
    assert caught.value.code == "not_a_point_csv"
    message = caught.value.message
    assert what in message and where in message and "id,role,left_x,left_y,right_x,right_y" in message
    assert "appears twice" not in message


@pytest.mark.gui
def test_the_exercise_control_csv_in_the_window_and_the_cli(qtbot, make_main_window, capsys):
    from apdesk.cli import main

    control = RESOURCES / "exercises" / "scan" / "control.csv"
    code = main(["solve", "--points", str(control)])
    err = capsys.readouterr().err
    assert code == 2 and "control-point CSV" in err and "Traceback" not in err
    win = make_main_window(persistent=False)
    assert not win.import_points(control)
    assert "Could not import control.csv" in win._message and "control-point CSV" in win._message
    assert "Tools ▸ Single photograph" in win._message and len(win.project) == 0


def test_a_point_csv_with_a_duplicate_column_is_still_called_so(tmp_path):
    path = tmp_path / "dup.csv"
    path.write_text("id,role,left_x,left_y,right_x,right_y,left_x\n", encoding="utf-8")
    with pytest.raises(FormatError) as caught:
        read_points_csv(path)
    assert caught.value.code == "duplicate_column"


# ---- fiducials: calibrated but not measured is "measure them", not "needs calibrated film coordinates" -------------
def test_the_fiducial_message_asks_to_measure_the_calibrated_marks():
    from apdesk.report.single import single_photo_state

    state = single_photo_state(load_document(RESOURCES / "exercises" / "scan" / "scan.apdesk.json"))
    assert sum(f.film is not None for f in state.fiducials) == 8 and all(f.xy is None for f in state.fiducials)
    fit = state.fiducial_fit()
    assert not fit and fit.error_code == "too_few_fiducials"
    assert fit.error_message.startswith("measure at least 3 fiducials")
    assert "0 of the 8 calibrated marks are measured" in fit.error_message


def test_the_fiducial_message_asks_for_the_calibration_of_measured_marks():
    from dataclasses import replace

    from apdesk.report.single import single_photo_state

    state = single_photo_state(load_document(RESOURCES / "exercises" / "scan" / "scan.apdesk.json"))
    measured = tuple(replace(f, xy=(10.0 * i, 5.0 * i * i), film=None) for i, f in enumerate(state.fiducials))
    fit = replace(state, fiducials=measured).fiducial_fit()
    assert not fit and "import the camera's calibration" in fit.error_message
    assert "0 of the 8 measured marks have them" in fit.error_message


# ---- the report's title is Unicode (HTML and PDF): Brandstätter ----------------------------------------------------
def test_the_paper_report_title_says_brandstaetter_with_the_umlaut(tmp_path):
    from pypdf import PdfReader

    from apdesk.report.build import project_report
    from apdesk.report.html import report_html
    from apdesk.report.pdf import report_pdf_bytes

    folder = tmp_path / "paper"
    shutil.copytree(RESOURCES / "paper", folder)
    report = project_report(load_document(folder / "paper.apdesk.json"), figures=False, source="paper.apdesk.json")
    page = report_html(report)
    h1 = page[page.index("<h1>"):page.index("</h1>")]
    assert "Brandstätter" in h1 and "Brandstaetter" not in page
    title = PdfReader(io.BytesIO(report_pdf_bytes(report))).metadata.title
    assert "Brandstätter" in title


# ---- File ▸ New block from photographs… is in the File menu (the README names it) ----------------------------------
@pytest.mark.gui
def test_file_new_block_is_in_the_file_menu_and_makes_a_block(qtbot, make_main_window, tmp_path, monkeypatch):
    import cv2
    import numpy as np

    win = make_main_window(persistent=False)
    file_menu = win.menuBar().actions()[0].menu()
    assert win.act_new_block in file_menu.actions()
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert "File ▸ New block from photographs…" in readme and "File ▸ Open a block" not in readme
    paths = []
    for k in range(3):
        path = tmp_path / f"p{k}.png"
        cv2.imwrite(str(path), np.full((60, 80), 40 * k + 50, np.uint8))
        paths.append(str(path))
    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getOpenFileNames", lambda *a, **k: (paths, ""))
    win.act_new_block.trigger()
    assert win.workspace.block is not None and len(win.workspace.block.image_ids) == 3
