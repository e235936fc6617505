"""Overlays update narrowly, counted: a hover redraws no marker, a pan draws only the markers in view, a click
completing a pair among thousands redraws the markers near the change (real events, real window)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPointF, Qt
from PySide6.QtWidgets import QApplication

from apdesk.project.model import Project
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.overlays import Marker

pytestmark = pytest.mark.gui

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from bench_gui_hover import PaintProbe, scene_points, send_mouse  # noqa: E402

WIDTH = HEIGHT = 3000


def _repaint(panes) -> None:
    QApplication.processEvents()
    for pane in panes:
        pane.view.viewport().repaint()


@pytest.fixture
def dense_window(qtbot, make_main_window):
    """The window with 2,000 points on a 3000² pair, fitted and solved (the worker solves above 1,000)."""
    win = make_main_window(persistent=False)
    points = scene_points(2004, WIDTH, HEIGHT)
    project = Project()
    project.replace_points(points[:2000])
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((HEIGHT, WIDTH), 90, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving and bool(win.solution), timeout=30000)
    _repaint(win.panes.values())
    return win, points[2000:]


def test_hovering_redraws_no_marker(qtbot, dense_window):
    win, _ = dense_window
    left, right = win.panes["left"], win.panes["right"]
    before = {side: pane.markers.drawn_total for side, pane in win.panes.items()}
    probe = PaintProbe(right.view.viewport(), lambda: right.hover_line.line)
    vp = left.view.viewport()
    rng = np.random.default_rng(2)
    lines = set()
    for _ in range(12):
        pos = left.pixel_to_widget(*rng.uniform(300, WIDTH - 300, 2)).toPoint()
        qtbot.wait(15)  # slower than pyqtgraph's mouse rate limit
        old = right.hover_line.line
        probe.reset()
        send_mouse("move", vp, pos)
        qtbot.waitUntil(lambda: probe.seen_other_than(old), timeout=5000)  # the right pane painted the new line
        lines.add(right.hover_line.line)
    probe.remove()
    assert len(lines) == 12
    assert {side: pane.markers.drawn_total for side, pane in win.panes.items()} == before


def test_completing_a_pair_among_2000_redraws_the_markers_near_it(qtbot, dense_window):
    win, new_points = dense_window
    left, right = win.panes["left"], win.panes["right"]
    before = {side: pane.markers.drawn_total for side, pane in win.panes.items()}
    ctrl = Qt.KeyboardModifier.ControlModifier
    for pane, xy in ((left, new_points[0].left), (right, new_points[0].right)):
        qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, ctrl, pos=pane.pixel_to_widget(*xy).toPoint())
    qtbot.waitUntil(lambda: not win.solving and len(win.project) == 2001 and bool(win.solution), timeout=30000)
    _repaint(win.panes.values())
    for side, pane in win.panes.items():
        drawn = pane.markers.drawn_total - before[side]
        assert 0 < drawn < 400, (side, drawn)  # of 2,001 markers in view: the changed ones and their neighbours
    assert right.markers.marker(win.selected_id).selected


def test_a_pan_at_one_to_one_draws_only_the_markers_in_view(qtbot):
    pane = ImagePane("left")
    qtbot.addWidget(pane)
    pane.resize(700, 600)
    with qtbot.waitExposed(pane):
        pane.show()
    pane.set_image_array(np.full((6000, 6000), 90, np.uint8))
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 6000, (5000, 2))
    pane.set_markers([Marker(float(x), float(y), "tie", f"p{k}", f"p{k}") for k, (x, y) in enumerate(xy)])
    pane.one_to_one()
    for centre in ((1500.0, 1500.0), (1800.0, 1500.0), (4000.0, 5000.0)):
        pane.centre_on(*centre)
        before = pane.markers.drawn_total
        _repaint([pane])
        vp = pane.view.viewport()
        device = np.array([[p.x(), p.y()] for p in (pane.pixel_to_widget(x, y) for x, y in xy)])
        margin = 40  # MarkerLayer draws markers up to this far outside the view (their halo and label reach in)
        in_view = ((device[:, 0] >= -margin) & (device[:, 0] <= vp.width() + margin)
                   & (device[:, 1] >= -margin) & (device[:, 1] <= vp.height() + margin))
        assert pane.markers.drawn_total - before == pane.markers.drawn_last_paint == int(in_view.sum())
        assert 0 < in_view.sum() < 0.02 * len(xy)
        pane.view.viewport().repaint()  # nothing changed: the backing store is copied, no marker drawn
        assert pane.markers.drawn_total - before == int(in_view.sum())
    assert pane.markers.hit_test(QPointF(-1e6, -1e6)) is None


def test_a_hover_repaint_copies_the_photograph_instead_of_drawing_it_again(qtbot, make_main_window, monkeypatch):
    import pyqtgraph as pg
    from PySide6.QtWidgets import QGraphicsItem

    drawn = []
    real_paint = pg.ImageItem.paint
    monkeypatch.setattr(pg.ImageItem, "paint", lambda item, *a: (drawn.append(item), real_paint(item, *a))[1])
    win = make_main_window(persistent=False)
    points = scene_points(200, WIDTH, HEIGHT)
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    rng = np.random.default_rng(5)
    for side in ("left", "right"):  # a texture: a copy that were off by a pixel or blurred would show
        win.panes[side].set_image_array(rng.integers(0, 256, (HEIGHT, WIDTH), dtype=np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving and bool(win.solution), timeout=30000)
    left, right = win.panes["left"], win.panes["right"]
    _repaint(win.panes.values())
    assert right.image_item in drawn  # counted
    drawn.clear()
    probe = PaintProbe(right.view.viewport(), lambda: right.hover_line.line)
    vp = left.view.viewport()
    for _ in range(12):
        pos = left.pixel_to_widget(*rng.uniform(300, WIDTH - 300, 2)).toPoint()
        qtbot.wait(15)
        old = right.hover_line.line
        probe.reset()
        send_mouse("move", vp, pos)
        qtbot.waitUntil(lambda: probe.seen_other_than(old), timeout=5000)
    probe.remove()
    assert [item for item in drawn if item is right.image_item] == []  # 12 repaints with a new line, no redraw
    # the copy is the drawing: the pane grabbed with its cache and drawn anew without one, pixel for pixel
    cached = right.view.viewport().grab().toImage()
    right.image_item.setCacheMode(QGraphicsItem.CacheMode.NoCache)
    drawn_anew = right.view.viewport().grab().toImage()
    assert right.image_item in drawn
    assert cached == drawn_anew
