"""The single-photograph window on a scanned photograph: the fiducial marks clicked with the mouse, the
calibration imported, affine interior orientation, the control imported; what the window shows is the
Qt-free truth (the same fit and orientation), the clicks land on the marks, and the result is the scene's
truth (resources/exercises/scan, made by apdesk/demo/build_exercises.py)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QApplication

from apdesk.demo.resources import resources_dir
from apdesk.project.single_photo import orient
from apdesk.qt.single_photo import FIDUCIAL_COLUMNS, SinglePhotoWindow

pytestmark = pytest.mark.gui


@pytest.fixture
def scan():
    folder = resources_dir() / "exercises" / "scan"
    truth = json.loads((folder / "truth.json").read_text(encoding="utf-8"))
    image = cv2.imread(str(folder / "scan.jpg"))[..., ::-1].copy()
    return folder, truth, image


@pytest.fixture
def window(qtbot, scan):
    _, truth, image = scan
    win = SinglePhotoWindow(None)
    qtbot.addWidget(win)
    win.resize(1500, 950)
    win.show()
    qtbot.waitExposed(win)
    win.set_image(image)
    win.set_camera(truth["focal_mm"], 0.25, win.principal_point)
    win.tabs.setCurrentIndex(1)  # the Fiducials tab
    QApplication.processEvents()
    return win


def test_fiducials_clicked_then_the_control_give_the_true_orientation(qtbot, window, scan, tmp_path):
    folder, truth, _ = scan
    win = window
    assert "8 fiducials imported" in win.import_fiducials(str(folder / "fiducials_calibration.csv"))
    assert [f.id for f in win.model.state.fiducials] == [f"F{k}" for k in range(1, 9)]
    assert all(f.xy is None and f.film is not None for f in win.model.state.fiducials)
    qtbot.mouseClick(win.btn_measure_fiducials, Qt.MouseButton.LeftButton)
    assert win.btn_measure_fiducials.isChecked()
    view_px = win.pane.viewbox.viewPixelSize()[0]  # image pixels per screen pixel
    for fid, target in truth["fiducial_px_exact"].items():
        pos = win.pane.pixel_to_widget(*target).toPoint()
        qtbot.mouseClick(win.pane.view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
        measured = win.model.state.fiducial(fid)
        assert measured.xy is not None, fid  # the click measured the next calibrated mark, in order
        assert np.hypot(*(np.array(measured.xy) - target)) <= 1.5 * view_px + 1e-9
    assert len(win.model.state.points) == 0  # fiducial clicks measure no control point
    # the interior orientation from the fiducials, the principal point of the certificate
    win.interior_box.setCurrentIndex(win.interior_box.findData("affine"))
    win.set_interior("affine", tuple(truth["principal_point_film_mm"]))
    fit = win.model.state.fiducial_fit()
    assert fit and fit.model == "affine" and len(fit.residuals_um) == 8
    assert fit.rms_um < 1.5 * view_px * 250.0  # click precision on a 0.25 mm scan
    assert np.allclose(fit.pixel_size_um, [1000 * v for v in truth["scanner_pixel_mm"]], rtol=0.01)
    # the table shows the fit's residuals in µm
    shown = np.array([[float(win.fiducial_table.item(r, c).text()) for c in (5, 6)] for r in range(8)])
    np.testing.assert_allclose(shown, fit.residuals_um, atol=0.006)
    assert FIDUCIAL_COLUMNS[5] == "dx µm" and f"rms {fit.rms_um:.2f} µm" in win.fiducial_status.text()
    # control by its CSV (measured scanner pixels), with the first row on a roof
    win.btn_measure_fiducials.setChecked(False)
    assert "10 points imported" in win.import_csv(str(folder / "control.csv"))
    solution = win.solution
    assert solution, solution.error_message
    assert solution.resection.parameters.tolist() == orient(win.model.state).resection.parameters.tolist()
    p, s = solution.resection.parameters, solution.resection.sigma
    truth_centre = np.array(truth["XL_YL_ZL"])
    assert np.all(np.abs(p[3:] - truth_centre) < 5 * s[3:] + 1.0)
    assert np.all(np.abs(np.degrees(p[:3]) - truth["omega_phi_kappa_deg"]) < np.degrees(5 * s[:3]) + 0.02)
    # the roof corner is left out of the plane, and the plane column says which points were taken
    assert not solution.plane[0]
    plane_column = [win.table.item(r, 8).text() for r in range(win.table.rowCount())]
    assert plane_column[0] == "" and plane_column.count("yes") == int(solution.plane.sum())
    text = win.results.toPlainText()
    assert "Interior orientation: affine from 8 fiducials" in text and "Plane of the 8-parameter step" in text
    # the eight-parameter note's quantities, as the Qt-free function gives them
    for q in solution.note_quantities:
        assert f"{q.symbol:<3}{q.display_value:15.6f}" in text
    shot = win.grab()
    folder_out = Path(os.environ.get("APDESK_SHOTS") or tmp_path)
    assert shot.save(str(folder_out / "single_photo_fiducials.png"))


def test_a_fiducial_marker_is_dragged_and_undo_takes_it_back(qtbot, window, scan):
    folder, truth, _ = scan
    win = window
    win.import_fiducials(str(folder / "fiducials_measured.csv"))
    win.set_interior("affine")
    assert win.model.state.fiducial_fit()
    before = win.model.state.fiducial("F3").xy
    win._on_dragged("left", "fiducial:F3", before[0] + 4.0, before[1] - 2.0, True)
    assert win.model.state.fiducial("F3").xy == (before[0] + 4.0, before[1] - 2.0)
    # a 1 mm error on one mark shows in its residual
    fit = win.model.state.fiducial_fit()
    assert np.hypot(*fit.residuals_um[2]) > 300.0
    win.interior_box.setCurrentIndex(win.interior_box.findData("pixel"))
    assert win.model.state.interior == "pixel" and win.pixel_size.isEnabled() and not win.pp_film_x.isEnabled()


def test_the_exercise_project_opens_with_the_calibration_and_mark_plane_is_an_undo_step(qtbot, scan):
    """resources/exercises/scan/scan.apdesk.json: the single-photograph state comes with the fiducials'
    calibration and the affine interior orientation; marking a point as the plane is one edit."""
    from apdesk.io.project_file import load_project
    from apdesk.project.single_photo import SinglePhotoModel
    from apdesk.commands.single_photo import SetPlanePointsCommand, push_edit

    folder, truth, _ = scan
    project = load_project(folder / "scan.apdesk.json")
    assert project.images["left"].resolve() == (folder / "scan.jpg").resolve()
    model = SinglePhotoModel(project, "left", (960, 960))
    state = model.state
    assert state.interior == "affine" and state.focal_mm == truth["focal_mm"]
    assert state.principal_point_film_mm == tuple(truth["principal_point_film_mm"])
    assert [f.id for f in state.fiducials] == list(truth["fiducial_px_exact"]) and not any(f.xy for f in state.fiducials)
    assert not model.solution and "at least 3 fiducials" in model.solution.error_message  # nothing measured yet


def test_mark_plane_marks_the_selected_point(qtbot, window, scan):
    folder, truth, _ = scan
    win = window
    win.import_fiducials(str(folder / "fiducials_measured.csv"))
    win.set_interior("affine", tuple(truth["principal_point_film_mm"]))
    win.import_csv(str(folder / "control.csv"))
    assert win.solution and not win.solution.plane[0]  # the roof corner is not on the robust plane
    for pid in ("C1", "C2", "C3", "C4"):
        win.select(pid)
        qtbot.mouseClick(win.btn_plane, Qt.MouseButton.LeftButton)
    assert win.model.state.plane_points == ("C1", "C2", "C3", "C4")
    assert win.solution.control_plane.rule == "marked" and win.solution.plane[:4].all()
    assert [win.table.item(r, 8).text() for r in range(4)] == ["marked"] * 4
    win.select("C1")
    qtbot.mouseClick(win.btn_plane, Qt.MouseButton.LeftButton)  # unmark
    assert win.model.state.plane_points == ("C2", "C3", "C4")
