"""Image panes: the view ↔ pixel mapping, the display pyramid, overlays' geometry, clicks, loupe."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
import pytest
from PySide6.QtCore import QPointF, Qt

from apdesk.qt.image_pane import ImagePane, set_pixel_rect
from apdesk.qt.image_tiles import WHOLE_IMAGE_PIXELS, DisplayPyramid, display_uint8
from apdesk.qt.loupe import Loupe
from apdesk.qt.overlays import Marker, clip_line_to_rect, predict_partner

pytestmark = pytest.mark.gui


@pytest.fixture
def pane(qtbot, textured_image):
    widget = ImagePane("left")
    widget.resize(700, 540)
    qtbot.addWidget(widget)
    widget.show()
    qtbot.waitExposed(widget)
    widget.set_image_array(textured_image(200, 150))
    qtbot.wait(10)
    return widget


# ---- the one mapping ---------------------------------------------------------------
def test_set_pixel_rect_puts_pixel_centres_at_integers(qtbot):
    vb = pg.ViewBox(invertY=True, lockAspect=True)
    item = pg.ImageItem(np.zeros((3, 4), np.uint8), axisOrder="row-major")
    vb.addItem(item)
    set_pixel_rect(item, 0, 0, 4, 3)
    assert item.mapRectToParent(item.boundingRect()) == pg.QtCore.QRectF(-0.5, -0.5, 4, 3)
    for col, row in [(0, 0), (3, 2), (1, 2)]:
        centre = item.mapToParent(QPointF(col + 0.5, row + 0.5))  # texel centre in item coordinates
        assert (centre.x(), centre.y()) == pytest.approx((col, row), abs=1e-12)


def test_coarse_patch_texels_cover_their_pixel_blocks(qtbot):
    """A patch of 4x4-pixel texels: texel (i, j) spans pixels 4i..4i+3, centre at 4i + 1.5."""
    item = pg.ImageItem(np.zeros((10, 10), np.uint8), axisOrder="row-major")
    set_pixel_rect(item, 40, 80, 40, 40)
    c = item.mapToParent(QPointF(0.5, 0.5))
    assert (c.x(), c.y()) == pytest.approx((41.5, 81.5))


def test_pane_maps_widget_positions_to_pixels_and_back(pane):
    for x, y in [(0.0, 0.0), (199.0, 149.0), (57.25, 101.5)]:
        w = pane.pixel_to_widget(x, y)
        assert pane.widget_to_pixel(w) == pytest.approx((x, y), abs=1e-9)
    # and the mapping is the view's: one device pixel is viewPixelSize image pixels
    scale = pane.viewbox.viewPixelSize()[0]
    a, b = pane.pixel_to_widget(10.0, 10.0), pane.pixel_to_widget(110.0, 10.0)
    assert b.x() - a.x() == pytest.approx(100.0 / scale, rel=1e-9) and b.y() == pytest.approx(a.y())


def test_click_reports_sub_pixel_coordinates_of_the_image(pane, qtbot):
    got = []
    pane.clicked.connect(lambda side, x, y: got.append((side, x, y)))
    target = pane.pixel_to_widget(120.0, 30.0)
    qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, pos=target.toPoint())
    assert len(got) == 1
    side, x, y = got[0]
    scale = pane.viewbox.viewPixelSize()[0]
    assert side == "left" and scale < 0.5  # the pane zooms the 200 px image up: sub-pixel clicks
    assert (x, y) == pytest.approx((120.0, 30.0), abs=scale)


def test_wheel_zooms_about_the_cursor(pane, qtbot):
    anchor = (150.0, 40.0)
    pos = pane.pixel_to_widget(*anchor)
    before = pane.viewbox.viewPixelSize()[0]
    pane.viewbox.scaleBy(s=(0.5, 0.5), center=QPointF(*anchor))  # what a wheel notch does
    after = pane.viewbox.viewPixelSize()[0]
    assert after == pytest.approx(before * 0.5, rel=1e-6)
    assert pane.widget_to_pixel(pos) == pytest.approx(anchor, abs=after + 1e-6)


def test_fit_and_one_to_one(pane):
    pane.one_to_one()
    assert pane.viewbox.viewPixelSize()[0] == pytest.approx(1.0, rel=1e-3)
    pane.fit()
    (x0, x1), (y0, y1) = pane.viewbox.viewRange()
    assert x0 <= -0.5 and x1 >= 199.5 and y0 <= -0.5 and y1 >= 149.5


# ---- display pyramid -------------------------------------------------------------
def test_pyramid_keeps_8bit_base_without_copy_and_adds_little():
    img = np.zeros((4200, 4100), np.uint8)
    assert img.size > WHOLE_IMAGE_PIXELS
    pyr = DisplayPyramid(img)
    assert pyr.base is img
    assert len(pyr.levels) >= 3
    assert pyr.nbytes <= 1.1 * img.nbytes
    assert all(level.dtype == np.uint8 for _, level in pyr.levels)


def test_patch_content_matches_its_pixel_rectangle():
    """Column value = x // 20 (a staircase): every patch texel must show the columns it covers."""
    w, h = 5000, 3600
    row = (np.arange(w) // 20).astype(np.uint8)
    img = np.broadcast_to(row, (h, w)).copy()
    pyr = DisplayPyramid(img)
    for box, screen in [((0, 0, w, h), (800, 600)), ((1000, 500, 1600, 900), (700, 500)),
                        ((2400, 100, 2440, 130), (640, 480))]:
        patch = pyr.patch_for_view(*box, *screen)
        assert patch.data.dtype == np.uint8 and patch.data.flags.c_contiguous
        assert patch.data.shape[1] <= 2 * screen[0] and patch.data.shape[0] <= 2 * screen[1]
        assert patch.covers(max(box[0], -0.5), max(box[1], -0.5), min(box[2], w - 0.5), min(box[3], h - 0.5))
        texel = patch.width_px / patch.data.shape[1]
        for i in (0, patch.data.shape[1] // 2, patch.data.shape[1] - 1):
            centre_x = patch.x0 - 0.5 + (i + 0.5) * texel  # pixel coordinate of the texel centre
            assert abs(float(patch.data[0, i]) - centre_x / 20.0) <= texel / 20.0 + 1.0


def test_display_uint8_stretches_16bit_in_chunks():
    ramp = (np.arange(2000, dtype=np.uint16) * 30).reshape(1, -1).repeat(700, axis=0)
    out = display_uint8(ramp)
    assert out.dtype == np.uint8 and out.shape == ramp.shape
    assert out[0, 0] == 0 and out[0, -1] == 255
    assert np.all(np.diff(out[0].astype(int)) >= 0)


# ---- overlay geometry --------------------------------------------------------------
def test_clip_line_to_rect_gives_points_on_line_and_box():
    rect = (-0.5, -0.5, 639.5, 479.5)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = rng.normal(size=2)
        n = np.hypot(a, b)
        a, b = a / n, b / n
        c = -(a * rng.uniform(0, 640) + b * rng.uniform(0, 480))
        seg = clip_line_to_rect((a, b, c), rect)
        assert seg is not None
        for x, y in seg:
            assert abs(a * x + b * y + c) < 1e-9
            assert rect[0] - 1e-9 <= x <= rect[2] + 1e-9 and rect[1] - 1e-9 <= y <= rect[3] + 1e-9
            assert min(abs(x - rect[0]), abs(x - rect[2]), abs(y - rect[1]), abs(y - rect[3])) < 1e-9
    assert clip_line_to_rect((1.0, 0.0, -1000.0), rect) is None  # x = 1000: outside
    assert clip_line_to_rect((0.0, 0.0, 1.0), rect) is None
    assert clip_line_to_rect((float("nan"), 1.0, 0.0), rect) is None


def test_predict_partner_reproduces_an_affine_map_and_snaps_to_the_line():
    rng = np.random.default_rng(5)
    src = rng.uniform(0, 600, (10, 2))
    A = np.array([[1.02, 0.05], [-0.03, 0.98]])
    dst = src @ A.T + [12.0, -7.0]
    xy = (250.0, 310.0)
    exact = np.array(xy) @ A.T + [12.0, -7.0]
    assert predict_partner(xy, src, dst) == pytest.approx(tuple(exact), abs=1e-6)
    line = (0.0, 1.0, -(exact[1] + 5.0))  # horizontal line 5 px below the prediction
    snapped = predict_partner(xy, src, dst, line)
    assert snapped == pytest.approx((exact[0], exact[1] + 5.0), abs=1e-6)
    assert predict_partner(xy, src[:2], dst[:2]) is None


def test_marker_hit_test_picks_the_nearest_point(pane):
    pane.set_markers([Marker(50.0, 50.0, "tie", "a", "a"), Marker(53.0, 50.0, "tie", "b", "b"),
                      Marker(150.0, 100.0, "basic", "G0", "g")])
    scene = pane.viewbox.mapViewToScene(QPointF(53.2, 50.1))
    assert pane.markers.hit_test(scene) == "b"
    far = pane.viewbox.mapViewToScene(QPointF(100.0, 20.0))
    assert pane.markers.hit_test(far) is None


def test_marker_click_emits_point_clicked(pane, qtbot):
    pane.set_markers([Marker(80.0, 60.0, "tie", "7", "7")])
    got = []
    pane.point_clicked.connect(lambda side, pid: got.append(pid))
    pos = pane.pixel_to_widget(80.4, 60.2).toPoint()
    qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    assert got == ["7"]


def test_loupe_shows_the_pixel_under_the_cursor(qtbot):
    loupe = Loupe(radius=5, zoom=8)
    qtbot.addWidget(loupe)
    img = np.zeros((50, 60), np.uint8)
    img[20, 30] = 250
    img[20, 31] = 120
    loupe.show_at(img, 30.0, 20.0)
    grabbed = loupe.grab().toImage()
    # cursor pixel is the centre texel: 1 + (r + 0.5) * zoom; sample off the red crosshair
    centre = 1 + int(5.5 * 8)
    assert grabbed.pixelColor(centre - 3, centre - 3).red() == 250
    assert grabbed.pixelColor(centre + 8 - 3 + 2, centre - 3).green() == 120


def test_pane_shows_16bit_colour_images(pane):
    rgb16 = np.zeros((90, 120, 3), np.uint16)
    rgb16[..., 0] = np.arange(120, dtype=np.uint16) * 500
    rgb16[..., 2] = 40000
    pane.set_image_array(rgb16)
    assert pane.image_size == (120, 90)
    shown = pane.image_item.image
    assert shown.dtype == np.uint8 and shown.shape == (90, 120, 3)
    assert shown[0, -1, 0] > shown[0, 0, 0]
