"""The window at 1280 × 720 and at 2× screen scale: the right-hand docks tab with the points, nothing is cut, each
photograph gets half the width; at 2× a real click lands on the pixel under it and the marker under it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QSize, Qt
from PySide6.QtWidgets import QApplication, QDockWidget, QTabBar, QToolBar, QToolButton

from apdesk.project.workspace import PendingPair
from apdesk.qt.window_layout import COMPACT, COMPACT_BELOW_WIDTH, WIDE, layout_for

pytestmark = pytest.mark.gui

HERE = Path(__file__).resolve().parent
#: A pane's viewport at 1280 px: half the window less the splitter handle and the frames. The wide layout gave
#: about 400 px (the 1024-px demo photographs at 0.39 scale); 600 px shows them at 0.59.
MIN_PANE_WIDTH = 600
#: Its height at 720 px: what the menu, tool bar, banner, pane title, bottom docks and status bar leave.
MIN_PANE_HEIGHT = 300


def _settled(qtbot, win, mode: str) -> None:
    qtbot.waitUntil(lambda: win.dock_layout.mode == mode, timeout=3000)
    for _ in range(5):
        QApplication.processEvents()


@pytest.fixture
def small(qtbot, scene_window):
    scene_window.resize(1280, 720)
    _settled(qtbot, scene_window, COMPACT)
    scene_window.fit_all()
    return scene_window


#: The small windows of issue 13 and each pane's smallest viewport there: 1280 × 720, and 1024 × 700, where the
#: banner and the tool bar were cut and each pane was about 270 px wide before the compact layout.
SMALL_WINDOWS = {(1280, 720): (MIN_PANE_WIDTH, MIN_PANE_HEIGHT), (1024, 700): (490, 290)}


@pytest.fixture(params=list(SMALL_WINDOWS), ids=lambda size: f"{size[0]}x{size[1]}")
def small_window(request, qtbot, scene_window):
    scene_window.resize(*request.param)
    _settled(qtbot, scene_window, COMPACT)
    scene_window.fit_all()
    return scene_window


def test_the_layout_follows_the_window_size():
    assert layout_for(QSize(1280, 720)) == COMPACT and layout_for(QSize(1366, 768)) == COMPACT
    assert layout_for(QSize(1400, 900)) == WIDE and layout_for(QSize(1920, 1080)) == WIDE
    assert layout_for(QSize(COMPACT_BELOW_WIDTH - 1, 2000)) == COMPACT and layout_for(QSize(1600, 600)) == WIDE


def test_in_a_small_window_the_right_docks_tab_with_the_points_and_each_pane_is_half_the_width(qtbot, small_window):
    win = small_window
    size = (win.width(), win.height())
    assert size in SMALL_WINDOWS  # the window can be this small
    min_width, min_height = SMALL_WINDOWS[size]
    assert win.minimumSizeHint().width() <= size[0] and win.minimumSizeHint().height() <= size[1]
    bottom = Qt.DockWidgetArea.BottomDockWidgetArea
    assert win.dockWidgetArea(win.results_dock) == bottom
    assert win.tabifiedDockWidgets(win.points_dock) == [win.results_dock]
    assert set(win.tabifiedDockWidgets(win.history_dock)) == {win.refine_dock, win.solve_history_dock}
    assert not any(d.isFloating() for d in win.findChildren(QDockWidget))
    assert win.points_dock.isVisible() and win.history_dock.isVisible()
    assert win.history_dock.geometry().left() > win.points_dock.geometry().right()  # the history to the right
    assert win.points_dock.width() > 2 * win.history_dock.width()
    for side, pane in win.panes.items():
        viewport = pane.view.viewport()
        assert viewport.width() >= min_width, (side, viewport.size())
        assert viewport.height() >= min_height, (side, viewport.size())
    left, right = (win.panes[s].view.viewport().width() for s in ("left", "right"))
    assert abs(left - right) <= 2  # the same scale for both photographs
    # the Solution is one click away: its tab
    tabs = [bar for bar in win.findChildren(QTabBar)
            if any(bar.tabText(i) == "Solution" for i in range(bar.count()))]
    assert tabs and tabs[0].isVisible()


def test_in_a_small_window_the_tool_bar_menus_and_banner_are_not_cut(qtbot, small_window):
    win = small_window
    toolbar = win.findChild(QToolBar, "mainToolbar")
    for action in toolbar.actions():
        if action.isSeparator():
            continue
        button = toolbar.widgetForAction(action)
        assert button.isVisible() and toolbar.rect().contains(button.geometry()), action.text()
    extension = [b for b in toolbar.findChildren(QToolButton) if b.objectName() == "qt_toolbar_ext_button"]
    assert not extension or not extension[0].isVisible()  # nothing went into the extension menu
    bar = win.menuBar()
    for action in bar.actions():
        assert bar.rect().contains(bar.actionGeometry(action)), action.text()
    # the longest banners of measuring, shown whole: on one line, or two in the smaller font, never "…"
    point = win.project.points[6]
    win.workspace.set_pending(PendingPair("left", point.left, win.workspace.next_id(), None))
    texts = [win.banner.text()]
    shown = [" ".join(win.banner.shown_lines())]
    win.workspace.set_pending(None)
    for text in ("  Solved from 44 points, rms 0.21 px — suspicious: M718 (1.9 px off its epipolar line): "
                 "re-measure or delete it (Del), or make it a check point (Ctrl+K)",
                 "  The left and right photographs are not shown — open them (File ▸ Open … image, or drop on "
                 "the pane) to measure; the solution uses the stored points"):
        win.banner.setText(text)
        texts.append(text)
        shown.append(" ".join(win.banner.shown_lines()))
    for text, painted in zip(texts, shown):
        assert painted.split() == text.split(), (text, painted)  # every word shown, none elided to "…"


def test_growing_the_window_gives_the_wide_layout_back_and_reset_layout_repairs_one(qtbot, small):
    win = small
    win.solve_history_dock.close()  # closed by the operator: stays closed through the re-arrangement
    win.resize(1600, 1000)
    _settled(qtbot, win, WIDE)
    assert win.solve_history_dock.isHidden() and not win.refine_dock.isHidden()
    win.solve_history_dock.show()
    assert win.dockWidgetArea(win.results_dock) == Qt.DockWidgetArea.RightDockWidgetArea
    assert win.results_dock.isVisible() and win.points_dock.isVisible()
    assert win.tabifiedDockWidgets(win.points_dock) == []
    assert set(win.tabifiedDockWidgets(win.history_dock)) == {win.refine_dock, win.solve_history_dock}
    assert win.results_dock.width() >= 400 and win.points_dock.width() > 2 * win.history_dock.width()
    # the operator's own arrangement within one size stays ...
    win.points_dock.setFloating(True)
    win.history_dock.hide()
    win.resize(1580, 990)
    qtbot.wait(300)
    assert win.points_dock.isFloating()
    # ... until View ▸ Reset layout
    assert win.act_reset_layout in win.menuBar().actions()[2].menu().actions()
    win.act_reset_layout.trigger()
    assert not win.points_dock.isFloating() and win.history_dock.isVisible()
    assert win.dockWidgetArea(win.points_dock) == Qt.DockWidgetArea.BottomDockWidgetArea


def test_the_layout_is_remembered_with_the_window_state(qtbot, make_main_window, isolated_settings):
    from apdesk.qt.main_window import MainWindow

    first = make_main_window(persistent=True)
    first.resize(1280, 720)
    _settled(qtbot, first, COMPACT)
    first.close()
    second = MainWindow(settings=isolated_settings, persistent=True)  # the next session
    qtbot.addWidget(second)
    assert second.dock_layout.mode == COMPACT  # the saved state is of the compact arrangement: kept as it is
    assert second.results_dock in second.tabifiedDockWidgets(second.points_dock)
    second.show()
    qtbot.waitExposed(second)
    qtbot.wait(300)
    assert second.dock_layout.mode == COMPACT
    assert second.results_dock in second.tabifiedDockWidgets(second.points_dock)
    second.close()


@pytest.mark.slow
def test_at_2x_scale_clicks_markers_and_the_loupe_are_where_they_are_drawn(tmp_path):
    png = tmp_path / "window-2x.png"
    screen = tmp_path / "screen.json"  # a 2560 × 1440 screen: at 2× the 1280 × 720 window fits on it
    screen.write_text(json.dumps({"screens": [{"name": "wide", "x": 0, "y": 0, "width": 2560, "height": 1440,
                                               "logicalDpi": 96, "logicalBaseDpi": 96, "dpr": 1}]}))
    env = dict(os.environ, QT_QPA_PLATFORM=f"offscreen:configfile={screen}", QT_SCALE_FACTOR="2",
               PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
    env.pop("QT_SCREEN_SCALE_FACTORS", None)
    run = subprocess.run([sys.executable, str(HERE / "window_scaled_child.py"), str(png)], env=env,
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    assert found["device_pixel_ratio"] == 2.0 and found["screen_ratio"] == 2.0
    assert found["grab_size"] == [2 * v for v in found["viewport_size"]]  # rendered in device pixels
    offsets = np.array(found["marker_offsets_device_px"])
    assert len(offsets) >= 8
    assert np.median(np.abs(offsets), axis=0).max() < 1.0  # drawn at 2 × the logical position
    assert all(hit == pid for pid, hit in found["marker_clicks"].items())  # a click on a marker selects it
    tolerance = 0.5 / found["logical_px_per_image_px"]
    assert np.allclose(found["click_measured"], found["click_target"], atol=tolerance)
    assert found["click_measured"] == pytest.approx(found["click_expected"], abs=1e-9)
    x, y, w, h = found["loupe_geometry"]
    cx, cy = found["loupe_cursor"]
    assert found["loupe_visible"] and not (x <= cx < x + w and y <= cy < y + h)
    x, y, w, h = found["loupe_corner_geometry"]
    cx, cy = found["loupe_corner_cursor"]
    assert found["loupe_corner_visible"] and x + w < cx and y + h < cy  # flipped to the upper left, inside
    assert x >= 0 and y >= 0
    assert found["loupe_texel_device_px"] == 18  # 9 screen px per image pixel, at 2 device px each
    assert found["loupe_uniform_texels"] > 0.6 and found["loupe_texel_values_in_image"] == 1.0  # crisp, no blur
    assert found["icon_pixmap_ratio"] == 2.0
    assert found["icon_pixmap_device_size"] == [2 * v for v in found["toolbar_icon_size"]]
    from PySide6.QtGui import QImage

    shot = QImage(str(png))
    assert (shot.width(), shot.height()) == (2560, 1440)
