"""Child process of tests/test_gui_window_layout.py: the real main window at the screen scale of its environment.

Run with ``QT_QPA_PLATFORM=offscreen QT_SCALE_FACTOR=2`` (the offscreen screen made large enough for the window with
its ``configfile`` option, so that real cursor moves reach every part of it): it opens a 1280 × 720 window on a seeded
scene,
probes it with real mouse clicks and moves and by reading the rendered device pixels, saves a screenshot to
``argv[1]`` and prints one JSON object of what it found (the parent test asserts on it).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from PySide6.QtCore import QPoint, QSettings, Qt
from PySide6.QtGui import QImage
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QToolBar

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import make_stereo_scene  # noqa: E402  (the seeded scene of the suite)

from apdesk.project.model import Project  # noqa: E402
from apdesk.qt.app import make_application  # noqa: E402
from apdesk.qt.overlays import COLORS  # noqa: E402


def settle(app, ms: int = 60) -> None:
    QTest.qWait(ms)
    for _ in range(5):
        app.processEvents()


def device_image(widget) -> np.ndarray:
    """The widget's rendering in device pixels, ``(H, W, 3)`` uint8."""
    image = widget.grab().toImage().convertToFormat(QImage.Format.Format_RGB888)
    bits = np.frombuffer(image.constBits(), np.uint8, image.sizeInBytes())
    return bits.reshape(image.height(), image.bytesPerLine())[:, :3 * image.width()].reshape(
        image.height(), image.width(), 3).copy()


def colour_centroid(rgb: np.ndarray, colour, near: tuple[float, float], radius: int) -> tuple[float, float] | None:
    """Centroid (device px) of the pixels within 40 of ``colour`` inside ``radius`` of ``near``."""
    x0, y0 = int(near[0]) - radius, int(near[1]) - radius
    crop = rgb[max(0, y0):y0 + 2 * radius, max(0, x0):x0 + 2 * radius].astype(int)
    target = np.array([colour.red(), colour.green(), colour.blue()])
    ys, xs = np.nonzero(np.abs(crop - target).max(axis=-1) < 40)
    if len(xs) < 4:
        return None
    return float(xs.mean() + max(0, x0) + 0.5), float(ys.mean() + max(0, y0) + 0.5)


def main(screenshot: str) -> dict:
    app = make_application()
    folder = tempfile.mkdtemp()
    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, folder)
    from apdesk.qt.main_window import MainWindow

    window = MainWindow(settings=QSettings(str(Path(folder) / "apdesk.ini"), QSettings.Format.IniFormat),
                        persistent=False)
    window.resize(1280, 720)
    window.show()
    QTest.qWaitForWindowExposed(window)
    points, size = make_stereo_scene()
    project = Project()
    project.replace_points(points)
    window.set_project(project)
    for side in ("left", "right"):
        window.panes[side].set_image_array(np.full((size[1], size[0]), 70, np.uint8))
    window.fit_all()
    settle(app, 300)
    out: dict = {"device_pixel_ratio": window.devicePixelRatio(),
                 "screen_ratio": app.primaryScreen().devicePixelRatio()}
    pane = window.panes["left"]
    viewport = pane.view.viewport()
    ratio = viewport.devicePixelRatio()

    # markers drawn where the view maps their pixel: centroid of the tie colour at ratio × the logical position
    rgb = device_image(viewport)
    out["grab_size"] = [rgb.shape[1], rgb.shape[0]]
    out["viewport_size"] = [viewport.width(), viewport.height()]
    offsets = []
    for p in points[4:]:
        logical = pane.pixel_to_widget(*p.left)
        found = colour_centroid(rgb, COLORS["tie"], (logical.x() * ratio, logical.y() * ratio), int(12 * ratio))
        if found is not None:
            offsets.append([found[0] - logical.x() * ratio, found[1] - logical.y() * ratio])
    out["marker_offsets_device_px"] = offsets

    # a real click at a marker's screen position selects that marker
    hits = {}
    for p in points[4:10]:
        pos = pane.pixel_to_widget(*p.left).toPoint()
        QTest.mouseClick(viewport, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
        settle(app)
        hits[p.id] = window.selected_id
    out["marker_clicks"] = hits

    # a real Ctrl+click on an empty spot, zoomed in (4 screen px per image px): the pixel under the cursor
    pane.viewbox.setRange(xRange=(300, 300 + viewport.width() / 4), yRange=(200, 200 + viewport.height() / 4),
                          padding=0)
    settle(app, 200)
    target = (322.25, 215.75)
    pos = pane.pixel_to_widget(*target)
    QTest.mouseClick(viewport, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, pos.toPoint())
    settle(app)
    pending = window.workspace.pending
    out["click_target"] = list(target)
    out["click_logical_pos"] = [pos.toPoint().x(), pos.toPoint().y()]
    out["click_measured"] = None if pending is None else list(pending.xy)
    out["click_expected"] = list(pane.widget_to_pixel(pos.toPoint()))
    out["logical_px_per_image_px"] = 1.0 / pane.viewbox.viewPixelSize()[0]
    window.cancel_pending()

    # the loupe at the cursor: texels of exactly ratio·zoom device px, only the photograph's grey values inside
    textured = (np.indices((size[1], size[0])).sum(axis=0) % 7 * 30 + 20).astype(np.uint8)
    pane.set_image_array(textured)
    pane.viewbox.setRange(xRange=(300, 300 + viewport.width() / 4), yRange=(200, 200 + viewport.height() / 4),
                          padding=0)
    window.act_loupe.setChecked(True)
    cursor = QPoint(viewport.width() // 3, viewport.height() // 3)
    QTest.mouseMove(viewport, cursor + QPoint(5, 5))
    settle(app, 60)
    QTest.mouseMove(viewport, cursor)
    settle(app, 120)
    loupe = pane.loupe
    out["loupe_visible"] = loupe.isVisible()
    out["loupe_geometry"] = [loupe.x(), loupe.y(), loupe.width(), loupe.height()]
    out["loupe_cursor"] = [cursor.x(), cursor.y()]
    lrgb = device_image(loupe)[..., 0]
    z = int(round(loupe.zoom * ratio))
    patch = lrgb[int(ratio):int(ratio) + (2 * loupe.radius + 1) * z, int(ratio):int(ratio) + (2 * loupe.radius + 1) * z]
    values = set(np.unique(textured).tolist())
    blocks = patch[: (patch.shape[0] // z) * z, : (patch.shape[1] // z) * z]
    tiles = blocks.reshape(blocks.shape[0] // z, z, blocks.shape[1] // z, z).transpose(0, 2, 1, 3).reshape(-1, z * z)
    uniform = [bool(np.all(t == t[0])) for t in tiles]
    out["loupe_texel_device_px"] = z
    out["loupe_uniform_texels"] = float(np.mean(uniform))
    out["loupe_texel_values_in_image"] = float(np.mean([int(t[0]) in values for t, u in zip(tiles, uniform) if u]))
    # near the pane's bottom-right corner the loupe flips to the upper left of the cursor, inside the pane
    corner = QPoint(viewport.width() - 20, viewport.height() - 20)
    QTest.mouseMove(viewport, corner - QPoint(5, 5))
    settle(app, 60)
    QTest.mouseMove(viewport, corner)
    settle(app, 120)
    out["loupe_corner_cursor"] = [corner.x(), corner.y()]
    out["loupe_corner_geometry"] = [loupe.x(), loupe.y(), loupe.width(), loupe.height()]
    out["loupe_corner_visible"] = loupe.isVisible()
    window.act_loupe.setChecked(False)

    # icons: the tool bar's icons are rendered at the device ratio
    toolbar = window.findChild(QToolBar, "mainToolbar")
    pixmap = window.act_open.icon().pixmap(toolbar.iconSize(), ratio)
    out["icon_pixmap_ratio"] = pixmap.devicePixelRatio()
    out["icon_pixmap_device_size"] = [pixmap.width(), pixmap.height()]
    out["toolbar_icon_size"] = [toolbar.iconSize().width(), toolbar.iconSize().height()]

    # the whole window, as a screenshot
    window.panes["left"].set_image_array(np.full((size[1], size[0]), 70, np.uint8))
    window.fit_all()
    settle(app, 300)
    window.grab().save(screenshot)
    window.close()
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1])))
