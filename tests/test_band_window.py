"""The window's 95 % epipolar band (issue 10): drawn where the solution says, narrowing, in the status bar.

The Merton demo's measured points (real clicks, σ₀ ≈ 0.16 px) over uniform grey images: the band's two
curves are found in the grabbed pane at the positions of ``StereoSolution.epipolar_band``; the status bar's
width is ``2 · band_half_width_px`` at the cursor; fewer points give a wider band. The estimator setting
(Tools ▸ Estimator) is a project setting: an undo step, saved in the file, what the solve uses.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from PySide6.QtCore import QPointF
from PySide6.QtWidgets import QApplication

from apdesk.demo.resources import demo_project_path
from apdesk.io.project_file import load_project
from apdesk.project.model import Project
from apdesk.project.workspace import PendingPair
from apdesk.qt.overlays import COLORS

pytestmark = pytest.mark.gui

GREY = 90
WIDTH, HEIGHT = 1024, 768


def _rgb_array(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _near_colour(rgb: np.ndarray, colour, tol: float) -> np.ndarray:
    target = np.array([colour.red(), colour.green(), colour.blue()], float)
    return np.linalg.norm(rgb.astype(float) - target, axis=-1) < tol


def _demo_points(count: int | None = None):
    points = list(load_project(demo_project_path()))
    return points if count is None else points[:count]


def _show(qtbot, win, points) -> None:
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((HEIGHT, WIDTH), GREY, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert win.solution
    QApplication.processEvents()


@pytest.fixture
def demo_window(qtbot, make_main_window):
    win = make_main_window(persistent=False)
    _show(qtbot, win, _demo_points())
    return win


def _zoom_on(pane, xy, device_px_per_pixel: float) -> None:
    pane.centre_on(*xy)
    pane.one_to_one()
    pane.viewbox.scaleBy(s=(1 / device_px_per_pixel, 1 / device_px_per_pixel), center=QPointF(*xy))
    QApplication.processEvents()


def test_the_selected_points_band_is_drawn_as_two_curves_where_the_solution_puts_them(demo_window):
    win = demo_window
    point = win.project.point("M452")
    win.select_point(point.id, centre=False)
    pane = win.panes["right"]
    # 25 device px per image pixel: the band (≈ 1 px wide) shows its two curves apart from the line
    _zoom_on(pane, point.right, 25.0)
    band = win.solution.epipolar_band(point.left, "left", (-0.5, WIDTH - 0.5), (-0.5, HEIGHT - 0.5))
    assert band is not None and np.all(band["sigma"] > 0)
    assert win.overlays.selected_bands["right"].isVisible()
    rgb = _rgb_array(pane.view.viewport())
    band_mask = _near_colour(rgb, COLORS["band_selected"], tol=70)
    marker = pane.pixel_to_widget(*point.right)
    lo_x, hi_x = point.right[0] - 12, point.right[0] + 12  # the part of the band in view
    checked = 0
    for curve in ("lower", "upper"):
        xy = band[curve]
        # resample the curve finely inside the view, away from the marker and its label
        xs = np.linspace(lo_x, hi_x, 15)
        order = np.argsort(xy[:, 0])
        ys = np.interp(xs, xy[order, 0], xy[order, 1])
        for x, y in zip(xs, ys):
            w = pane.pixel_to_widget(x, y)
            if np.hypot(w.x() - marker.x(), w.y() - marker.y()) < 60:
                continue
            u, v = int(round(w.x() - 0.5)), int(round(w.y() - 0.5))
            if not (2 <= u < rgb.shape[1] - 2 and 2 <= v < rgb.shape[0] - 2):
                continue
            assert band_mask[v - 2:v + 3, u - 2:u + 3].any(), f"no {curve} band pixel within 2 px of ({x:.2f}, {y:.2f})"
            checked += 1
    assert checked >= 10
    # the two curves are apart (the band has a width on screen), the line runs between them
    half = 0.5 * np.hypot(*(band["upper"][32] - band["lower"][32])) * 25.0
    assert half > 6.0


def test_the_band_narrows_as_points_are_added(qtbot, make_main_window):
    win = make_main_window(persistent=False)
    point = _demo_points()[20]  # not among the first 12
    widths = []
    for count in (12, 20, None):
        points = _demo_points(count)
        if count is not None:
            points = points + [point]
        _show(qtbot, win, points)
        win.select_point(point.id, centre=False)
        drawn = win.overlays.selected_bands["right"].band
        assert drawn is not None
        widths.append(float(np.median(np.hypot(*(drawn["upper"] - drawn["lower"]).T))))
    assert widths[0] > widths[1] > widths[2] > 0


def test_the_status_bar_gives_the_bands_width_at_the_cursor(demo_window, qtbot):
    win = demo_window
    point = win.project.point("M452")
    # a half-made pair on the left: the right pane shows its line and band; the cursor moves over it
    win.workspace.set_pending(PendingPair("left", point.left, "new", None))
    QApplication.processEvents()
    assert win.overlays.pending_bands["right"].isVisible()
    cursor = (point.right[0] + 40.0, point.right[1] - 3.0)
    win._on_hover("right", *cursor)
    qtbot.waitUntil(lambda: "band" in win.band_label.text(), timeout=2000)
    expected = 2 * win.solution.band_half_width_px(point.left, "left", [list(cursor)])[0]
    assert f"{expected:.2f} px" in win.band_label.text()
    # hovering in the left pane: the band of the hovered place's line is drawn in the right pane
    win.workspace.set_pending(None)
    win._on_hover("left", *point.left)
    qtbot.waitUntil(lambda: win.overlays.hover_bands["right"].isVisible(), timeout=2000)
    assert "right image" in win.band_label.text()
    win._on_hover_left("left")
    assert not win.overlays.hover_bands["right"].isVisible() and win.band_label.text() == ""


def test_no_band_without_a_solution_and_never_nan(qtbot, make_main_window):
    win = make_main_window(persistent=False)
    _show_points = _demo_points(7)  # below 8 points: no solution, no band, nothing in the status bar
    project = Project()
    project.replace_points(_show_points)
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((HEIGHT, WIDTH), GREY, np.uint8))
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    win.select_point(_show_points[5].id, centre=False)
    win._on_hover("left", 300.0, 300.0)
    win._apply_hover()
    assert not any(b.isVisible() for bands in (win.overlays.selected_bands, win.overlays.hover_bands)
                   for b in bands.values())
    assert "nan" not in win.band_label.text().lower() and win.band_label.text() == ""


def test_the_estimator_setting_is_an_undo_step_saved_with_the_project(demo_window, qtbot, tmp_path):
    win = demo_window
    choice = win.estimator_choice
    assert choice.actions["optimal"].isChecked()
    assert win.solution.estimate.method == "optimal"
    choice.actions["linear"].trigger()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert win.project.settings["estimator"] == "linear"
    assert win.solution.estimate.method == "linear"
    assert choice.actions["linear"].isChecked()
    text = win.results_panel.text()
    assert "estimator = linear" in text and "σ₀" in text and not re.search(r"\bnan\b", text, re.IGNORECASE)
    path = tmp_path / "p.apdesk.json"
    assert win.save_to(path)
    assert json.loads(path.read_text())["settings"]["estimator"] == "linear"
    win.undo_stack.undo()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert "estimator" not in win.project.settings
    assert win.solution.estimate.method == "optimal" and choice.actions["optimal"].isChecked()


def test_the_results_panel_gives_sigma0_and_its_degrees_of_freedom(demo_window):
    win = demo_window
    est = win.solution.estimate
    text = win.results_panel.text()
    assert f"σ₀ = {est.sigma0_px:.3g} px" in text
    assert f"{est.dof} degrees of freedom" in text
    left = win.solution.epipole_uncertainty("left")
    if left is not None:
        assert "± (" in text
    assert not re.search(r"\b(nan|inf)\b", text, re.IGNORECASE)
