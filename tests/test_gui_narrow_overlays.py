"""Narrow overlay updates: an edit redraws the markers near it, and the result is what a full redraw draws."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QApplication

from apdesk.project.model import Project
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.overlays import Marker

pytestmark = pytest.mark.gui

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


def _rgb(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _grid_markers(n_side: int, kind=lambda k: "tie"):
    xs = np.linspace(20, 620, n_side)
    ys = np.linspace(20, 460, n_side)
    return [Marker(float(x), float(y), kind(k), "", f"p{k}") for k, (x, y) in enumerate((x, y) for y in ys for x in xs)]


def _shown_pane(qtbot) -> ImagePane:
    """A left pane on screen, fitted to a uniform grey 640 x 480 photograph."""
    pane = ImagePane("left")
    qtbot.addWidget(pane)
    pane.resize(700, 560)
    pane.show()
    qtbot.waitExposed(pane)
    pane.set_image_array(np.full((480, 640), 90, np.uint8))
    pane.fit()
    return pane


def test_an_update_redraws_its_neighbourhood_and_matches_a_full_redraw(qtbot):
    pane = _shown_pane(qtbot)
    markers = _grid_markers(20)  # 400 markers, no labels: the drawing does not depend on placement order
    pane.set_markers(markers)
    _rgb(pane.view.viewport())
    assert pane.markers.drawn_last_paint == len(markers)
    changed = {"p210": markers[210]._replace(kind="check", selected=True), "p3": None,
               "new": Marker(333.3, 222.2, "basic", "", "new")}
    pane.markers.update_markers(changed)
    narrow = _rgb(pane.view.viewport())
    assert 0 < pane.markers.drawn_last_paint < 40  # the three changed markers and their neighbours
    final = [changed.get(m.point_id, m) for m in markers if changed.get(m.point_id, m) is not None]
    pane.set_markers(final + [changed["new"]])
    full = _rgb(pane.view.viewport())
    assert pane.markers.drawn_last_paint == len(final) + 1
    differs = np.abs(narrow.astype(int) - full.astype(int)).max(axis=-1) > 24
    assert differs.sum() <= 6, f"{differs.sum()} pixels differ between the narrow and the full redraw"


def test_completing_a_pair_in_the_window_redraws_a_few_markers_not_all(qtbot, make_main_window):
    from bench_gui_click import scene_points

    win = make_main_window(persistent=False)
    points = scene_points(303, 640, 480)
    project = Project()
    project.replace_points(points[:300])
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving, timeout=10000)
    QApplication.processEvents()
    for pane in win.panes.values():
        pane.view.viewport().repaint()
    new = points[300]
    left, right = win.panes["left"], win.panes["right"]
    qtbot.mouseClick(left.view.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier,
                     pos=left.pixel_to_widget(*new.left).toPoint())
    assert win.pending is not None
    qtbot.mouseClick(right.view.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier,
                     pos=right.pixel_to_widget(*new.right).toPoint())
    qtbot.waitUntil(lambda: not win.solving, timeout=10000)
    assert win.pending is None and len(win.project) == 301 and win.selected_id in win.project
    for pane in win.panes.values():
        pane.view.viewport().repaint()
        assert 0 < pane.markers.drawn_last_paint < 60, pane.markers.drawn_last_paint  # of 301 markers
    keys = {m.point_id for m in right.markers.markers()}
    assert win.selected_id in keys and not any(m.kind in ("pending", "predicted") for m in right.markers.markers())
    selected = [m for m in right.markers.markers() if m.point_id == win.selected_id]
    assert selected[0].selected


def test_a_dense_view_draws_the_selected_label_over_the_plain_markers_as_a_full_redraw_does(qtbot):
    pane = _shown_pane(qtbot)
    markers = [m._replace(label=m.point_id) for m in _grid_markers(45)]  # 2025 labelled ties: a dense view
    pane.set_markers(markers)
    _rgb(pane.view.viewport())
    assert pane.markers.drawn_last_paint == len(markers) and not pane.markers._label_boxes  # no tie labels
    chosen = markers[1000]._replace(selected=True)
    pane.markers.update_markers({chosen.point_id: chosen})
    narrow = _rgb(pane.view.viewport())
    assert pane.markers.drawn_last_paint < 60 and list(pane.markers._label_boxes) == [chosen.point_id]
    pane.set_markers([chosen if m.point_id == chosen.point_id else m for m in markers])
    full = _rgb(pane.view.viewport())
    differs = np.abs(narrow.astype(int) - full.astype(int)).max(axis=-1) > 24
    assert differs.sum() <= 6, f"{differs.sum()} pixels differ between the narrow and the full redraw"
