"""The loupe draws its pane's epipolar lines and their 95 % bands, exactly where the pane's own items put them.

The new-user run placed the second click of a pair with the loupe on and found no line in it: the line had to be
read beside the loupe, at the pane's scale. Pixel probes of the loupe's rendering against the pane's line and band
(the same items' data, mapped by the loupe's own texel mapping), after real mouse moves.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QApplication

from apdesk.project.model import Project
from apdesk.qt.overlays import COLORS
from pane_clicks import click_pane

pytestmark = pytest.mark.gui

#: A probe pixel belongs to a curve when its colour is this close to the curve's (per channel; the pens are
#: antialiased over the grey photograph).
COLOUR_TOLERANCE = 60
#: And it lies this close (loupe px) to where the pane's data puts the curve.
PLACE_TOLERANCE = 1.6


def _rgb(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
    bits = np.frombuffer(image.constBits(), np.uint8, image.sizeInBytes())
    return bits.reshape(image.height(), image.bytesPerLine())[:, :3 * image.width()].reshape(
        image.height(), image.width(), 3).astype(int)


def _pixels_of(rgb: np.ndarray, kind: str, side: int) -> np.ndarray:
    """``(N, 2)`` centres (x, y) of the patch's pixels drawn in ``kind``'s colour."""
    colour = COLORS[kind]
    target = np.array([colour.red(), colour.green(), colour.blue()])
    patch = rgb[1:1 + side, 1:1 + side]
    ys, xs = np.nonzero(np.abs(patch - target).max(axis=-1) < COLOUR_TOLERANCE)
    return np.column_stack([xs + 1.5, ys + 1.5])


def _distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(((points[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    foot = a + t[..., None] * ab
    return np.sqrt(((points[:, None, :] - foot) ** 2).sum(-1)).min(axis=1)


def _mapped(loupe, curve) -> np.ndarray:
    return np.array([[p.x(), p.y()] for p in (loupe.image_to_widget(float(x), float(y)) for x, y in curve)])


def _line_in_loupe(loupe, line, box) -> np.ndarray:
    """The line ``a x + b y + c = 0`` as a dense polyline in loupe pixels over the shown box."""
    a, b, c = line
    xs = np.linspace(box[0], box[2], 200)
    return _mapped(loupe, np.column_stack([xs, -(a * xs + c) / b]))


@pytest.fixture
def window(qtbot, make_main_window, stereo_scene):
    """Noisy measurements (seeded, 0.6 px on the right) so that the band is a few pixels wide; a window that fits
    the 800 × 800 offscreen screen, so that real cursor moves reach both panes."""
    rng = np.random.default_rng(3)
    points = [replace(p, right=(p.right[0] + rng.normal(0, 0.6), p.right[1] + rng.normal(0, 0.6)))
              for p in stereo_scene[0]]
    win = make_main_window(persistent=False)
    win.resize(780, 740)
    qtbot.waitExposed(win)
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    qtbot.wait(300)  # the layout settles
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving and bool(win.workspace.solution), timeout=5000)
    win.act_loupe.setChecked(True)
    return win


def _hover(qtbot, pane, pos: QPoint) -> None:
    viewport = pane.view.viewport()
    qtbot.mouseMove(viewport, pos + QPoint(4, 3))
    qtbot.wait(40)  # pyqtgraph's mouse-move rate limit
    qtbot.mouseMove(viewport, pos)
    x, y = pane.widget_to_pixel(pos)
    qtbot.waitUntil(lambda: pane.loupe.isVisible() and pane.loupe.caption().endswith(f"x {x:.2f}   y {y:.2f}"),
                    timeout=3000)
    QApplication.processEvents()


def _on_line_near(pane, line, widget_x: int, off: float = 2.0) -> QPoint:
    """A viewport position ``off`` image px beside ``line`` (image px of ``pane``) at viewport column ``widget_x``
    (beside it: the crosshair, drawn over the line, then does not hide a stretch of it)."""
    a, b, c = line
    x = pane.widget_to_pixel(QPoint(widget_x, 0))[0]
    n = math.hypot(a, b)
    return pane.pixel_to_widget(x + off * a / n, -(a * x + c) / b + off * b / n).toPoint()


def _assert_drawn(loupe, rgb, kind: str, polylines: list[np.ndarray], min_span: float,
                  cursor: tuple[float, float]) -> np.ndarray:
    """The pixels of ``kind``'s colour lie on ``polylines`` and span the loupe (the red crosshair through
    ``cursor``, image px, is left out: it is close to the selected line's orange)."""
    side = (2 * loupe.radius + 1) * loupe.zoom
    found = _pixels_of(rgb, kind, side)
    centre = loupe.image_to_widget(*cursor)
    found = found[(np.abs(found[:, 0] - centre.x()) > 2.5) & (np.abs(found[:, 1] - centre.y()) > 2.5)]
    assert len(found) > 0, f"no {kind} pixels in the loupe"
    distance = np.min([_distance_to_polyline(found, p) for p in polylines], axis=0)
    assert np.percentile(distance, 98) < PLACE_TOLERANCE, (kind, np.sort(distance)[-10:])
    spans = [len(np.unique(found[:, axis].astype(int))) for axis in (0, 1)]
    assert max(spans) >= min_span * side, spans  # across the loupe, not a speck
    return found


def test_the_half_made_pairs_line_and_band_in_the_loupe_are_the_panes(qtbot, window):
    left, right = window.panes["left"], window.panes["right"]
    click_pane(qtbot, window, "left", (250.0, 260.0))  # the first click of a pair: its line in the right pane
    assert window.pending is not None
    line = right.pending_line.line
    band = window.overlays.pending_bands["right"].band
    assert line is not None and band is not None
    # on the line, in the left part of the pane (the loupe beside the cursor), away from the predicted partner
    pos = _on_line_near(right, line, 70)
    predicted = window.predicted_partner()
    if predicted is not None and math.dist(right.widget_to_pixel(pos), predicted) < 15:
        pos = _on_line_near(right, line, 110)
    _hover(qtbot, right, pos)
    loupe = right.loupe
    overlay = right.loupe_overlay()  # the pane's own items, as they are: no second computation
    assert overlay.lines == (("line_pending", line),)
    assert [kind for kind, *_ in overlay.bands] == ["band_pending"]
    assert np.array_equal(overlay.bands[0][1], np.asarray(band["lower"], float).reshape(-1, 2))

    rgb = _rgb(loupe)
    box = loupe.shown_box(right.image_rect())
    cursor = right.widget_to_pixel(pos)
    _assert_drawn(loupe, rgb, "line_pending", [_line_in_loupe(loupe, line, box)], 0.8, cursor)
    lower, upper = (_mapped(loupe, np.asarray(band[k], float).reshape(-1, 2)) for k in ("lower", "upper"))
    found = _assert_drawn(loupe, rgb, "band_pending", [lower, upper], 0.8, cursor)
    # both bounding curves, one on each side of the line, as far from it as the pane's band says
    centre = _line_in_loupe(loupe, line, box)
    a, b, _c = line
    normal = np.array([a, b]) / math.hypot(a, b)
    sides = np.sign(((found - centre[100]) * normal).sum(-1))
    assert (sides > 0).sum() > 20 and (sides < 0).sum() > 20
    drawn_half_width = np.median(_distance_to_polyline(found, centre))  # loupe px, from the drawn pixels
    assert drawn_half_width > 2 * PLACE_TOLERANCE  # a band the probe can tell from its line
    # as wide as the window says: the status bar's band width at the cursor, magnified
    width = window.overlays.band_width_px("left", window.pending.xy, right.widget_to_pixel(pos))
    assert width is not None and drawn_half_width == pytest.approx(width / 2 * loupe.zoom, rel=0.1)

    solution = window.workspace.solution
    calls = []
    original = solution.epipolar_band
    object.__setattr__(solution, "epipolar_band", lambda *a, **k: calls.append(a) or original(*a, **k))
    try:
        loupe.repaint()
    finally:
        object.__delattr__(solution, "epipolar_band")
    assert calls == []  # painting the loupe computed no band

    # the second click completes the pair: the loupe, still under the cursor, loses the line at once
    qtbot.mouseClick(right.view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    qtbot.waitUntil(lambda: window.pending is None, timeout=2000)
    QApplication.processEvents()
    assert len(_pixels_of(_rgb(loupe), "line_pending", (2 * loupe.radius + 1) * loupe.zoom)) == 0


def test_the_selected_points_line_and_band_in_the_loupe(qtbot, window):
    left, right = window.panes["left"], window.panes["right"]
    point = window.project.points[6]
    window.select_point(point.id, centre=False)
    qtbot.waitUntil(lambda: left.selected_line.line is not None, timeout=2000)
    line = left.selected_line.line  # the right position's line in the left image
    band = window.overlays.selected_bands["left"].band
    assert band is not None
    pos = _on_line_near(left, line, 60)
    if math.dist(left.widget_to_pixel(pos), point.left) < 15:
        pos = _on_line_near(left, line, 120)
    _hover(qtbot, left, pos)
    loupe = left.loupe
    rgb = _rgb(loupe)
    box = loupe.shown_box(left.image_rect())
    cursor = left.widget_to_pixel(pos)
    _assert_drawn(loupe, rgb, "line_selected", [_line_in_loupe(loupe, line, box)], 0.8, cursor)
    lower, upper = (_mapped(loupe, np.asarray(band[k], float).reshape(-1, 2)) for k in ("lower", "upper"))
    _assert_drawn(loupe, rgb, "band_selected", [lower, upper], 0.8, cursor)


def test_the_half_made_pairs_line_stays_on_top_while_the_cursor_rests_on_its_first_click(qtbot, window):
    # The new-user run: after the first click of a pair the cursor still rests where it clicked, so the cursor's
    # (yellow) line in the other pane lies on the half-made pair's (green) one and hid it, while the banner said
    # the partner "lies on the green line".
    window.act_loupe.setChecked(False)
    left, right = window.panes["left"], window.panes["right"]
    click_pane(qtbot, window, "left", (250.0, 260.0))
    assert window.pending is not None
    pos = left.pixel_to_widget(250.0, 260.0).toPoint()
    viewport = left.view.viewport()
    qtbot.mouseMove(viewport, pos + QPoint(3, 2))
    qtbot.wait(40)  # pyqtgraph's mouse-move rate limit
    qtbot.mouseMove(viewport, pos)
    qtbot.waitUntil(lambda: right.hover_line.line is not None, timeout=3000)
    qtbot.wait(60)
    pending, hover = right.pending_line.line, right.hover_line.line
    assert pending is not None
    # the two lines coincide to a fraction of a pixel across the pane
    a, b, c = pending
    xs = np.linspace(0, 640, 9)
    ys_pending = -(a * xs + c) / b
    ah, bh, ch = hover
    assert np.max(np.abs(-(ah * xs + ch) / bh - ys_pending)) < 1.0
    rgb = _rgb(right.view.viewport())
    h, w = rgb.shape[:2]
    side = min(h, w) - 2
    green, yellow = (len(_pixels_of(rgb, kind, side)) for kind in ("line_pending", "line_hover"))
    assert green > 50, green
    # the cursor's line shows only along the edges (it lies a fraction of a pixel off): on top it was 10x the green
    assert green > 2 * yellow, (green, yellow)
