"""Every tool window and dialog fits a small screen, with every button on it.

The new-user run on a 1024 × 700 screen: File ▸ Export normal case… opened 1280 × 660 at the screen's left edge —
its Export and Close buttons and the parallax table off the screen to the right; the floating-mark window
(1280 × 840) likewise; the single photograph (1480 × 900) and the stereo view (1280 × 800) did not fit 1280 × 720
either. Each window is opened through its menu action in a child process on an offscreen screen of that size.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PySide6.QtCore import QRect, Qt

pytestmark = [pytest.mark.gui, pytest.mark.slow]

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("screen", [(1024, 700), (1280, 720)], ids=lambda s: f"{s[0]}x{s[1]}")
def test_each_window_and_every_button_lies_on_a_small_screen(tmp_path, screen):
    config = tmp_path / "screen.json"
    config.write_text(json.dumps({"screens": [{"name": "s", "x": 0, "y": 0, "width": screen[0], "height": screen[1],
                                               "logicalDpi": 96, "logicalBaseDpi": 96, "dpr": 1}]}))
    env = dict(os.environ, QT_QPA_PLATFORM=f"offscreen:configfile={config}",
               PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]))
    env.pop("QT_SCALE_FACTOR", None)
    env.pop("QT_SCREEN_SCALE_FACTORS", None)
    run = subprocess.run([sys.executable, str(HERE / "window_dialogs_child.py")], env=env,
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-3000:]
    found = json.loads(run.stdout.strip().splitlines()[-1])
    available = QRect(*found["available"])
    assert available == QRect(0, 0, *screen)
    assert {"act_export_normal", "stereo_view", "act_floating_mark", "act_single_photo"} <= set(found["windows"])
    off = []
    for name, window in found["windows"].items():
        if not available.contains(QRect(*window["frame"])):
            off.append(f"{name}: frame {window['frame']} (minimum {window['minimum']})")
        off += [f"{name}: button {b['text']!r} at {b['rect']}" for b in window["buttons"]
                if not available.contains(QRect(*b["rect"]))]
    assert not off, "\n".join(off)


def test_a_tool_window_is_placed_centred_on_the_screen_with_its_frame(qtbot, make_main_window):
    """The new-user run at 1024 × 700: Tools ▸ Single photograph… filled the screen but openbox cascaded it to (8, 51),
    15 px past the bottom edge (a QMainWindow of its own: Qt centres dialogs only). It is now placed centred,
    frame allowance included, before it is shown."""
    from apdesk.demo.resources import demo_project_path
    from apdesk.qt.window_layout import FRAME_ALLOWANCE

    window = make_main_window(persistent=False)
    assert window.open_project(demo_project_path(), interactive=False)
    window.act_single_photo.trigger()
    tool = window.single_photo_window
    qtbot.waitExposed(tool)
    # placed by apdesk (X11: a program-specified position), not left to the window manager's cascade, which the
    # offscreen platform does not have
    assert tool.testAttribute(Qt.WidgetAttribute.WA_Moved)
    available = tool.screen().availableGeometry()
    frame = QRect(tool.pos(), tool.size().grownBy(FRAME_ALLOWANCE))
    assert available.contains(frame), (frame, available)
    assert (frame.center() - available.center()).manhattanLength() <= 4, (frame, available)
    tool.close()
