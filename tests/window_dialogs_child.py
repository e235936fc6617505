"""Child process of tests/test_gui_dialogs_fit.py: every tool window and dialog of the window on a small screen.

Run with ``QT_QPA_PLATFORM=offscreen:configfile=…`` (a screen of a given size): it opens the demo in the main window,
opens each tool window and dialog through its menu action (the stereo view through the export dialog's button), and
prints one JSON object: per window its frame, its minimum size and every visible button's rectangle (logical px).
"""

from __future__ import annotations

import json
import sys
import tempfile

from PySide6.QtCore import QSettings
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QAbstractButton, QApplication
from window_first_size_child import global_rect, rect_list  # beside this file (the script's folder is on sys.path)

#: The menu actions whose window is measured (the batch dialog is measured too: it fits by itself).
ACTIONS = ("act_export_normal", "act_floating_mark", "act_single_photo", "act_dense", "act_suggest", "act_batch",
           "act_shortcuts", "act_about")


def measure(window) -> dict:
    buttons = []
    for button in window.findChildren(QAbstractButton):
        if button.isVisibleTo(window) and button.window() is window:
            buttons.append({"text": button.text(), "rect": global_rect(button)})
    return {"type": type(window).__name__, "frame": rect_list(window.frameGeometry()),
            "minimum": [window.minimumSizeHint().width(), window.minimumSizeHint().height()], "buttons": buttons}


def main() -> dict:
    from apdesk.qt.app import make_application, wait_until_ready

    app = make_application()
    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, tempfile.mkdtemp())
    from apdesk.demo.resources import demo_project_path
    from apdesk.qt.main_window import MainWindow

    window = MainWindow(persistent=False)
    window.show()
    assert window.open_project(demo_project_path(), interactive=False)
    assert wait_until_ready(window, 60)
    found = {"available": rect_list(window.screen().availableGeometry()), "windows": {}}

    def opened() -> list:
        return [w for w in QApplication.topLevelWidgets() if w.isVisible() and w is not window]

    for name in ACTIONS:
        getattr(window, name).trigger()
        QTest.qWait(500)
        shown = opened()
        assert shown, f"{name} opened no window"
        found["windows"][name] = measure(shown[0])
        if name == "act_export_normal":
            QTest.qWait(1500)  # the preview of the pair
            stereo = shown[0].open_stereo_view()
            assert stereo is not None
            QTest.qWait(300)
            found["windows"]["stereo_view"] = measure(stereo)
            stereo.close()
        for w in opened():
            w.close()
        QTest.qWait(100)
    window.undo_stack.setClean()
    window.close()
    return found


if __name__ == "__main__":
    sys.stdout.write(json.dumps(main()) + "\n")
