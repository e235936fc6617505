"""Panning at 1:1 never shows a blank band: a real steady drag over a real large image, probed mid-drag.

The image is written as a TIFF and loaded by the pane's own loader (display pyramid); the drag is mouse
press / move / release events sent to the viewport with the event loop running 16 ms between the moves
(the pane's real refresh timer fires or not, as it would for a hand on a mouse).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtWidgets import QApplication

from apdesk.qt.image_pane import ImagePane

pytestmark = pytest.mark.gui

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from bench_gui_hover import BACKGROUND, blank_band_px, make_scan, send_mouse  # noqa: E402

#: A scan big enough for the display pyramid (more than 4096² pixels), small enough for the suite.
SIZE = 6000


def _run_loop(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        QApplication.processEvents()
        time.sleep(0.001)


def _grey(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3)[:, :, 0].astype(int)


@pytest.fixture(scope="module")
def scan_file(tmp_path_factory):
    import tifffile

    scan = make_scan(SIZE, seed=2)
    path = tmp_path_factory.mktemp("scan") / "scan.tif"
    tifffile.imwrite(path, scan, tile=(512, 512))
    return path, scan


def _pane_at_one_to_one(qtbot, path) -> ImagePane:
    pane = ImagePane("right")
    qtbot.addWidget(pane)
    pane.resize(700, 600)
    pane.show()
    qtbot.waitExposed(pane)
    pane.load_file(path)
    qtbot.waitUntil(lambda: not pane.loading, timeout=30000)
    assert pane.pyramid is not None and not pane.pyramid.shows_whole
    pane.centre_on(SIZE / 2, SIZE / 2)
    pane.one_to_one()
    _run_loop(0.2)  # the refresh timer fetches the 1:1 patch
    return pane


def test_a_steady_drag_at_one_to_one_shows_image_at_the_leading_edge(qtbot, scan_file):
    path, scan = scan_file
    pane = _pane_at_one_to_one(qtbot, path)
    vp = pane.view.viewport()
    w, h = vp.width(), vp.height()
    assert blank_band_px(vp) == (0, 0)
    first_patch = pane.displayed_patch
    left = Qt.MouseButton.LeftButton
    pos = QPoint(int(0.95 * w), h // 2)
    send_mouse("press", vp, pos, left, left)
    _run_loop(0.016)
    step, probes, patches, seen = 12, 0, set(), []
    while pos.x() - step > 0.05 * w:  # about 54 moves, 650 px: far past the patch's margin
        pos = QPoint(pos.x() - step, pos.y())
        send_mouse("move", vp, pos, Qt.MouseButton.NoButton, left)
        _run_loop(0.016)
        patches.add(id(pane.displayed_patch))
        if len(seen) % 4 == 3:
            grey = _grey(vp)
            band = blank_band_px(vp)[1]
            assert band == 0, f"{band} px blank at the leading edge after {len(seen) * step} px of dragging"
            # the leading column shows the photograph's own pixels (1:1: each screen pixel one image pixel)
            for row in range(20, h - 20, 37):
                x, y = pane.widget_to_pixel(QPoint(w - 2, row))
                ix, iy = int(round(x)), int(round(y))
                near = scan[iy - 1:iy + 2, ix - 1:ix + 2]
                assert near.min() - 2 <= grey[row, w - 2] <= near.max() + 2, (row, ix, iy)
            probes += 1
        seen.append(pos.x())
    send_mouse("release", vp, pos, left, Qt.MouseButton.NoButton)
    (x0, x1), _ = pane.viewbox.viewRange()
    assert x0 > SIZE / 2 - w / 2 + 500  # the view did pan by the drag
    assert probes >= 10
    # refreshed during the drag (throttled, not postponed to its end): more than one new patch
    assert pane.displayed_patch is not first_patch and len(patches) >= 3, len(patches)


def test_background_is_what_a_blank_band_is_made_of(qtbot, scan_file):
    """The probe's premise: off the photograph the pane shows BACKGROUND, which the scan never fills a column with."""
    path, _ = scan_file
    pane = _pane_at_one_to_one(qtbot, path)
    pane.centre_on(SIZE - 1, SIZE / 2)  # half the view beyond the right edge of the photograph
    _run_loop(0.1)
    vp = pane.view.viewport()
    left, right = blank_band_px(vp)
    assert left == 0 and abs(right - vp.width() / 2) <= 2, (left, right)
    assert tuple(_grey(vp)[5:8, -3].tolist()) == (BACKGROUND[0],) * 3


def test_a_pan_leaves_the_other_pane_alone(qtbot, make_main_window):
    """The cursor rides on one image point while it drags the photograph: the other pane's hover line and
    band stay, and that pane is not repainted move after move (it was, doubling a drag's cost)."""
    from bench_gui_hover import PaintProbe, scene_points

    from apdesk.project.model import Project

    win = make_main_window(persistent=False)
    project = Project()
    project.replace_points(scene_points(30, 3000, 2000))
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((2000, 3000), 90, np.uint8))
    win.one_to_one_all()
    qtbot.waitUntil(lambda: not win.solving and bool(win.solution), timeout=10000)
    right, left = win.panes["right"], win.panes["left"]
    vp = right.view.viewport()
    w, h = vp.width(), vp.height()
    pos = next(QPoint(int(0.8 * w), h // 2 + dy) for dy in range(0, h // 2, 7)
               if right.markers.hit_test(right.view.mapToScene(QPoint(int(0.8 * w), h // 2 + dy))) is None)
    button = Qt.MouseButton.LeftButton
    send_mouse("move", vp, pos)
    _run_loop(0.05)
    line = left.hover_line.line
    assert line is not None  # the hovered point's line in the other pane
    send_mouse("press", vp, pos, button, button)
    _run_loop(0.016)
    # (the scene reports a move before the drag moves the view: from the first drag move on, the cursor
    # rides one step behind the image point it was pressed on)
    pos = QPoint(pos.x() - 10, pos.y())
    send_mouse("move", vp, pos, Qt.MouseButton.NoButton, button)
    _run_loop(0.05)
    line = left.hover_line.line
    probe = PaintProbe(left.view.viewport(), lambda: None)
    for _ in range(25):
        pos = QPoint(pos.x() - 10, pos.y())
        send_mouse("move", vp, pos, Qt.MouseButton.NoButton, button)
        _run_loop(0.016)
    send_mouse("release", vp, pos, button, Qt.MouseButton.NoButton)
    (x0, _), _ = right.viewbox.viewRange()
    assert x0 > 1500 - w / 2 + 200  # the view panned
    assert len(probe.painted) <= 1, f"the other pane was repainted {len(probe.painted)} times during 25 moves"
    assert np.allclose(left.hover_line.line, line, atol=1e-6)
    probe.remove()


@pytest.mark.parametrize("zoom", [0.61, 1.7])
def test_a_drag_at_a_fractional_zoom_shows_what_the_photograph_drawn_anew_shows(qtbot, scan_file, zoom):
    """The photograph's device cache (a repaint copies it) never shows other pixels than a drawing without it:
    Qt's own scrolling of the cache left a seam column at a fractional zoom, and a new patch that only moved
    the image (1:1) kept the old patch's pixels."""
    from PySide6.QtCore import QRectF
    from PySide6.QtWidgets import QGraphicsItem

    path, _ = scan_file
    pane = _pane_at_one_to_one(qtbot, path)
    (x0, x1), (y0, y1) = pane.viewbox.viewRange()
    pane.viewbox.setRange(QRectF(x0 + 0.37, y0 + 0.21, (x1 - x0) * zoom, (y1 - y0) * zoom), padding=0)
    _run_loop(0.2)
    vp = pane.view.viewport()
    w, h = vp.width(), vp.height()
    left = Qt.MouseButton.LeftButton
    pos = QPoint(int(0.95 * w), h // 2)
    send_mouse("press", vp, pos, left, left)
    _run_loop(0.016)
    compared = 0
    for k in range(40):
        pos = QPoint(pos.x() - 7, pos.y() - (k % 3 == 0))
        send_mouse("move", vp, pos, Qt.MouseButton.NoButton, left)
        _run_loop(0.016)
        if k % 4 == 3:
            shown = _grey(vp)
            pane.image_item.setCacheMode(QGraphicsItem.CacheMode.NoCache)
            drawn = _grey(vp)
            pane.image_item.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
            assert np.array_equal(shown, drawn), f"{int((shown != drawn).sum())} px differ after {k + 1} moves"
            compared += 1
    send_mouse("release", vp, pos, left, Qt.MouseButton.NoButton)
    assert compared == 10  # (a new patch during a drag at 1:1: the steady-drag test above probes its pixels)
