"""A real left click on an image pane's viewport at an image pixel, as the GUI tests make it."""

from __future__ import annotations

from PySide6.QtCore import Qt


def click_pane(qtbot, win, side, xy, modifier=Qt.KeyboardModifier.NoModifier):
    """Click pane ``side`` of ``win`` at image pixel ``xy``; return where the click really landed.

    Widget positions are whole device pixels, so the landed image position differs from ``xy`` by up to
    one view pixel; tests compare against the returned position.
    """
    pane = win.panes[side]
    pos = pane.pixel_to_widget(*xy).toPoint()
    qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, modifier, pos=pos)
    return pane.widget_to_pixel(pos)
