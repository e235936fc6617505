"""The window's activity in the log: real clicks, undo/redo, a status message and a real message box leave
their lines under ``apdesk.qt.activity_log``, in order, and a hover leaves none."""

from __future__ import annotations

import logging

import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QMessageBox

from pane_clicks import click_pane

pytestmark = pytest.mark.gui

LOGGER = "apdesk.qt.activity_log"


def _lines(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == LOGGER]


def test_edits_undo_redo_messages_and_dialogs_are_logged(qtbot, make_main_window, textured_image, caplog):
    caplog.set_level(logging.INFO, logger="apdesk")
    win = make_main_window(persistent=False)
    for k, side in enumerate(("left", "right")):
        win.panes[side].set_image_array(textured_image(640, 480, seed=k + 1))
    caplog.clear()
    click_pane(qtbot, win, "left", (200.0, 150.0))
    click_pane(qtbot, win, "right", (210.0, 152.0))
    qtbot.waitUntil(lambda: win.undo_stack.count() >= 1)
    added = win.undo_stack.text(win.undo_stack.count() - 1)
    win.undo_stack.undo()
    win.undo_stack.redo()
    win.show_message("Exported 3 points to points.csv")
    QTimer.singleShot(50, lambda: [w.reject() for w in QApplication.topLevelWidgets()
                                   if isinstance(w, QMessageBox) and w.isVisible()])
    QMessageBox.warning(win, "Could not open", "site.apdesk.json: the file ends before the project does")
    lines = _lines(caplog)
    n = win.undo_stack.count()
    assert f"edit {n}: {added}" in lines
    assert lines.index(f"undo {n}: {added}") < lines.index(f"edit {n}: {added}", lines.index(f"undo {n}: {added}"))
    assert "status: Exported 3 points to points.csv" in lines
    assert "message box 'Could not open': site.apdesk.json: the file ends before the project does" in lines


def test_a_hover_writes_nothing(qtbot, make_main_window, textured_image, caplog):
    caplog.set_level(logging.DEBUG, logger="apdesk")
    win = make_main_window(persistent=False)
    win.panes["left"].set_image_array(textured_image(640, 480, seed=1))
    caplog.clear()
    pane = win.panes["left"]
    for x in range(100, 300, 10):
        qtbot.mouseMove(pane.view.viewport(), pos=pane.pixel_to_widget(float(x), 150.0).toPoint())
        qtbot.wait(5)
    assert _lines(caplog) == []
