"""Child process of tests/test_gui_window_fit.py: the first window of a new user on the screen of its environment.

Run with ``QT_QPA_PLATFORM=offscreen:configfile=…`` (a screen of a given size) and optionally ``QT_SCALE_FACTOR``:
it opens the persistent main window on empty settings, as ``apdesk --demo`` does on a first start, shows the demo,
and prints one JSON object of where the window, its status bar and its docks are on the screen (logical px).
"""

from __future__ import annotations

import json
import sys
import tempfile

from PySide6.QtCore import QPoint, QRect, QSettings
from PySide6.QtTest import QTest


def global_rect(widget) -> list[int]:
    top_left = widget.mapToGlobal(QPoint(0, 0))
    return [top_left.x(), top_left.y(), widget.width(), widget.height()]


def rect_list(rect: QRect) -> list[int]:
    return [rect.x(), rect.y(), rect.width(), rect.height()]


def main() -> dict:
    from apdesk.qt.app import make_application

    app = make_application()
    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, tempfile.mkdtemp())
    from apdesk.demo.resources import demo_project_path
    from apdesk.qt.main_window import MainWindow

    window = MainWindow()
    assert window.open_project(demo_project_path(), interactive=False)
    window.show()
    QTest.qWait(400)  # the dock layout settles 120 ms after the show
    for _ in range(5):
        app.processEvents()
    found = {
        "available": rect_list(window.screen().availableGeometry()),
        "frame": rect_list(window.frameGeometry()),
        "layout": window.dock_layout.mode,
        "status_bar": global_rect(window.statusBar()),
        "points_table": global_rect(window.table),
        "points_visible": window.table.isVisible(),
        "panes": [global_rect(pane.view.viewport()) for pane in window.panes.values()],
        "device_pixel_ratio": window.devicePixelRatioF(),
    }
    window.undo_stack.setClean()
    window.close()
    return found


if __name__ == "__main__":
    print(json.dumps(main()))
    sys.stdout.flush()
