"""The window never reaches past the screen: the first window of a new user, and one restored from a larger screen.

The new-user run on a 1280 × 720 screen got a 1600 × 1000 window: the Solution cut off at the right, the points table
and the status bar below the screen. The offscreen test screen is 800 × 800; the 1280 × 720 screen (at 1× and as
the logical screen of a 2560 × 1440 one at 2×) is a child process on an offscreen screen of that size.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PySide6.QtCore import QRect
from PySide6.QtWidgets import QApplication

from apdesk.qt.window_layout import COMPACT, FIRST_WINDOW_SIZE, fit_frame

pytestmark = pytest.mark.gui

HERE = Path(__file__).resolve().parent


def _inside(inner: QRect | list, outer: QRect | list) -> bool:
    inner = QRect(*inner) if isinstance(inner, list) else inner
    outer = QRect(*outer) if isinstance(outer, list) else outer
    return outer.contains(inner)


SCREENS = [QRect(0, 0, 1280, 720), QRect(0, 0, 1920, 1080), QRect(0, 27, 1366, 741), QRect(1920, 0, 1280, 1024),
           QRect(0, 0, 960, 540), QRect(-1280, 200, 1280, 800)]
FRAMES = [QRect(0, 0, 1608, 1036), QRect(100, 50, 800, 600), QRect(2500, 900, 1200, 700), QRect(-400, -30, 900, 500),
          QRect(1900, 10, 300, 200)]


@pytest.mark.parametrize("available", SCREENS, ids=lambda r: f"{r.width()}x{r.height()}@{r.x()},{r.y()}")
def test_the_fitted_frame_lies_on_the_screen_and_keeps_what_fits(available):
    for frame in FRAMES:
        fitted = fit_frame(frame, available)
        assert available.contains(fitted), (frame, fitted)
        assert fitted.width() == min(frame.width(), available.width())  # shrunk only as far as needed
        assert fitted.height() == min(frame.height(), available.height())
        if available.contains(frame):
            assert fitted == frame  # the window manager's placement stays


def test_the_first_window_fits_the_screen(qtbot, isolated_settings):
    from apdesk.qt.main_window import MainWindow

    available = QApplication.primaryScreen().availableGeometry()
    assert FIRST_WINDOW_SIZE.width() > available.width()  # the test screen is smaller than the first size
    window = MainWindow(settings=isolated_settings)  # a new user: nothing stored
    qtbot.addWidget(window)
    window.show()
    qtbot.waitExposed(window)
    assert _inside(window.frameGeometry(), available), (window.frameGeometry(), available)
    assert _inside(QRect(window.statusBar().mapToGlobal(window.statusBar().rect().topLeft()),
                         window.statusBar().size()), available)
    window.undo_stack.setClean()
    window.close()


def test_a_geometry_restored_from_a_larger_screen_is_fitted_to_this_one(qtbot, isolated_settings):
    from apdesk.qt.main_window import MainWindow

    available = QApplication.primaryScreen().availableGeometry()
    first = MainWindow(settings=isolated_settings)
    qtbot.addWidget(first)
    first.show()
    qtbot.waitExposed(first)
    first.resize(1500, 950)  # as on the 1920 × 1080 screen of another session
    first.move(300, 120)
    qtbot.wait(50)
    first.close()  # saves the geometry
    assert isolated_settings.value("window/geometry") is not None
    second = MainWindow(settings=isolated_settings)
    qtbot.addWidget(second)
    second.show()
    qtbot.waitExposed(second)
    assert _inside(second.frameGeometry(), available), (second.frameGeometry(), available)
    second.undo_stack.setClean()
    second.close()


@pytest.mark.slow
@pytest.mark.parametrize("screen, scale", [((1280, 720), "1"), ((2560, 1440), "2")], ids=["1280x720", "2x"])
def test_a_new_users_first_window_at_1280x720_fits_with_table_and_status_bar(tmp_path, screen, scale):
    config = tmp_path / "screen.json"
    config.write_text(json.dumps({"screens": [{"name": "s", "x": 0, "y": 0, "width": screen[0], "height": screen[1],
                                               "logicalDpi": 96, "logicalBaseDpi": 96, "dpr": 1}]}))
    env = dict(os.environ, QT_QPA_PLATFORM=f"offscreen:configfile={config}", QT_SCALE_FACTOR=scale,
               PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
    env.pop("QT_SCREEN_SCALE_FACTORS", None)
    run = subprocess.run([sys.executable, str(HERE / "window_first_size_child.py")], env=env,
                         capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    assert found["available"] == [0, 0, 1280, 720]  # logical px: 2560 × 1440 at 2× is 1280 × 720 too
    assert found["device_pixel_ratio"] == float(scale)
    assert _inside(found["frame"], found["available"]), found
    assert found["layout"] == COMPACT  # the docks tabbed at the bottom
    assert _inside(found["status_bar"], found["available"]) and _inside(found["points_table"], found["available"])
    assert found["points_visible"]
    for pane in found["panes"]:
        assert _inside(pane, found["available"]) and pane[2] >= 550 and pane[3] >= 250, found
