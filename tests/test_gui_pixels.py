"""Pixel probes on rendered panes: image texels, epipolar lines and markers are where the numbers say."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPointF
from PySide6.QtWidgets import QApplication

from apdesk.project.model import Project
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.overlays import COLORS

pytestmark = pytest.mark.gui

GREY = 90


def _rgb_array(widget) -> np.ndarray:
    """The widget rendered to an (H, W, 3) uint8 array."""
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _near_colour(rgb: np.ndarray, colour, tol: float = 60.0) -> np.ndarray:
    target = np.array([colour.red(), colour.green(), colour.blue()], float)
    return np.linalg.norm(rgb.astype(float) - target, axis=-1) < tol


def _show_solved(qtbot, win, points):
    """Put ``points`` in a new project over uniform grey images and wait for the solve."""
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), GREY, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert win.solution
    QApplication.processEvents()


@pytest.fixture
def solved_window(qtbot, make_main_window, stereo_scene):
    win = make_main_window(persistent=False)
    _show_solved(qtbot, win, stereo_scene[0])
    return win


@pytest.mark.parametrize("size", [(200, 150), (5000, 3600)])  # whole image / pyramid patch
def test_a_pixel_is_drawn_centred_on_its_integer_coordinates(qtbot, size):
    w, h = size
    img = np.zeros((h, w), np.uint8)
    x0, y0 = w // 2 + 3, h // 3 + 1
    img[y0, x0] = 255
    pane = ImagePane("left")
    pane.resize(500, 420)
    qtbot.addWidget(pane)
    pane.show()
    qtbot.waitExposed(pane)
    pane.set_image_array(img)
    pane.centre_on(x0, y0)
    pane.one_to_one()
    pane.viewbox.scaleBy(s=(0.1, 0.1), center=QPointF(x0, y0))  # 10 device px per image pixel
    pane._refresh_patch()
    QApplication.processEvents()
    rgb = _rgb_array(pane.view.viewport())
    bright = np.argwhere(rgb[:, :, 0] > 200)
    assert len(bright) >= 50  # a 10 x 10 block
    cy, cx = bright.mean(axis=0)
    expected = pane.pixel_to_widget(x0, y0)
    # the texel block's centre (device px centres at +0.5) is the pixel's integer position
    assert cx + 0.5 == pytest.approx(expected.x(), abs=1.0)
    assert cy + 0.5 == pytest.approx(expected.y(), abs=1.0)


def test_selected_points_epipolar_line_is_drawn_where_computed(solved_window):
    win = solved_window
    win.select_point("7", centre=False)
    QApplication.processEvents()
    pane = win.panes["right"]
    a, b, c = win.epipolar_line("left", win.project.point("7").left)
    rgb = _rgb_array(pane.view.viewport())
    line_mask = _near_colour(rgb, COLORS["line_selected"], tol=50)
    marker_px = [pane.pixel_to_widget(*p.right) for p in win.project]
    checked = 0
    for x in np.linspace(20, 620, 13):
        y = -(a * x + c) / b
        if not -0.5 <= y <= 479.5:
            continue
        wpt = pane.pixel_to_widget(x, y)
        if any(np.hypot(wpt.x() - m.x(), wpt.y() - m.y()) < 30 for m in marker_px):
            continue  # markers and labels may cover the line there
        u, v = int(round(wpt.x() - 0.5)), int(round(wpt.y() - 0.5))
        window = line_mask[max(v - 2, 0):v + 3, max(u - 2, 0):u + 3]
        assert window.any(), f"no line pixel within 2 px of ({x:.1f}, {y:.1f})"
        checked += 1
    assert checked >= 5
    # and nowhere far from the computed line
    ys, xs = np.nonzero(line_mask)
    px = [win.panes["right"].widget_to_pixel(QPointF(u + 0.5, v + 0.5)) for u, v in zip(xs[::7], ys[::7])]
    scale = pane.viewbox.viewPixelSize()[0]
    dist = [abs(a * x + b * y + c) for x, y in px]
    assert max(dist) <= 2.5 * scale


def test_markers_sit_at_their_points(solved_window):
    win = solved_window
    win.select_point(None)
    QApplication.processEvents()
    pane = win.panes["left"]
    rgb = _rgb_array(pane.view.viewport())
    # the background, the markers' dark halo and the labels are grey: marker pixels are the
    # coloured ones (antialiased edges keep the hue while blending towards the halo)
    r, g, b = (rgb[:, :, k].astype(int) for k in range(3))
    tie = (b - r > 50) & (g - r > 30)  # cyan
    basic = (r - b > 60) & (g - b > 20)  # amber
    checked = 0
    others = [pane.pixel_to_widget(*p.left) for p in win.project]
    for p in win.project:
        w = pane.pixel_to_widget(*p.left)
        if sum(np.hypot(w.x() - o.x(), w.y() - o.y()) < 30 for o in others) > 1:
            continue  # a neighbour's marker or label would bias the centroid
        mask = basic if p.role else tie
        u, v = int(w.x()), int(w.y())
        win_mask = mask[v - 10:v + 11, u - 10:u + 11]
        ys, xs = np.nonzero(win_mask)
        assert len(xs) > 10, f"no marker drawn at point {p.id}"
        # the symmetric marker's centroid, in device coordinates (pixel centres at +0.5)
        cx = u - 10 + xs.mean() + 0.5
        cy = v - 10 + ys.mean() + 0.5
        assert np.hypot(cx - w.x(), cy - w.y()) <= 1.0, f"marker {p.id} off its point"
        checked += 1
    assert checked >= 5


def _forward_scene():
    """Two cameras, the second moved mostly along the viewing direction: the epipoles are in the image."""
    from apdesk.project.model import BASIC_ROLES, Point

    rng = np.random.default_rng(2)
    K = np.array([[600.0, 0, 319.5], [0, 600.0, 239.5], [0, 0, 1]])
    X = np.column_stack([rng.uniform(-3, 3, 14), rng.uniform(-2, 2, 14), rng.uniform(9, 14, 14)])
    points = []
    for i, Xi in enumerate(X):
        xy = []
        for C in (np.zeros(3), np.array([0.3, 0.2, 2.0])):
            v = K @ (Xi - C)
            xy.append((float(v[0] / v[2]), float(v[1] / v[2])))
        points.append(Point(str(i + 1), role=BASIC_ROLES[i] if i < 4 else None, left=xy[0], right=xy[1]))
    return points


def test_epipole_is_drawn_when_in_view_and_not_at_infinity(qtbot, solved_window):
    win = solved_window
    _show_solved(qtbot, win, _forward_scene())
    # true epipole in the right image: the first centre seen from the second camera
    expected = np.array([600.0 * -0.3 / -2.0 + 319.5, 600.0 * -0.2 / -2.0 + 239.5])
    markers = [m for m in win.panes["right"].markers.markers() if m.kind == "epipole"]
    assert len(markers) == 1
    assert np.hypot(markers[0].x - expected[0], markers[0].y - expected[1]) < 1e-3
    pane = win.panes["right"]
    rgb = _rgb_array(pane.view.viewport())
    w = pane.pixel_to_widget(*expected)
    u, v = int(w.x()), int(w.y())
    white = (rgb[v - 12:v + 13, u - 12:u + 13] > 235).all(axis=-1)
    assert white.sum() > 10  # the white epipole ring is on screen
    win.solution.epipole_right_pixel = None  # at infinity: nothing drawn
    win.workspace.set_solution(win.solution)  # the views hear of a solution through the workspace
    assert not [m for m in win.panes["right"].markers.markers() if m.kind == "epipole"]
