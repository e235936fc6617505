"""Help ▸ Keyboard and mouse (generated from the actions), Help ▸ About, shortcuts in tooltips, a still toolbar."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence, QUndoCommand
from PySide6.QtWidgets import QApplication, QToolBar

import apdesk
from apdesk.qt.help import HelpDialog, shortcut_rows, shortcut_sheet_html

pytestmark = pytest.mark.gui

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


def _menu_actions(window):
    from apdesk.qt.help import _walk

    for top in window.menuBar().actions():
        if top.menu() is not None:
            yield from (a for _p, a in _walk(top.menu(), ""))


def _keep(dialog: HelpDialog, name: str) -> None:
    if os.environ.get("APDESK_KEEP_SCREENSHOTS"):
        dialog.grab().save(os.path.join(os.environ["APDESK_KEEP_SCREENSHOTS"], name))


def test_f1_opens_a_sheet_of_every_shortcut_and_gesture(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    window.activateWindow()
    window.table.setFocus()
    qtbot.waitUntil(window.table.hasFocus, timeout=2000)
    qtbot.keyClick(window.table, Qt.Key.Key_F1)
    dialog = window.help_dialogs["shortcuts"]
    qtbot.waitUntil(dialog.isVisible)
    text = dialog.browser.toPlainText()
    _keep(dialog, "help_keyboard_and_mouse.png")
    for keys, action in (("Ctrl+S", "Save"), ("Ctrl+Z", "Undo"), ("Ctrl+Y", "Redo"), ("Ctrl+K", "Toggle check point"),
                         ("F2", "Rename point"), ("L", "Loupe"), ("Ctrl+0", "Fit"), ("F1", "Keyboard and mouse")):
        assert re.search(rf"(^|/ ){re.escape(keys)}( / [^\n]*)?\n{re.escape(action)}\n", text, re.M), (keys, action)
    for gesture in ("Ctrl+Click", "Shift+Arrow keys", "Drag a marker", "Wheel"):
        assert gesture in text
    # every menu action with a shortcut is on the sheet, named by its own keys
    with_keys = [a for a in _menu_actions(window) if not a.shortcut().isEmpty()]
    assert len(shortcut_rows(window)) == len(with_keys) >= 15
    for action in with_keys:
        assert action.shortcut().toString(QKeySequence.SequenceFormat.NativeText) in text


def test_the_sheet_is_generated_from_the_actions(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    tools = next(a.menu() for a in window.menuBar().actions() if a.menu() and "Tools" in a.menu().title())
    action = QAction("&Brand-new tool", window)
    action.setShortcut(QKeySequence("Ctrl+Alt+B"))
    tools.addAction(action)
    assert ("Tools", "Brand-new tool", "Ctrl+Alt+B") in shortcut_rows(window)
    assert "Ctrl+Alt+B" in shortcut_sheet_html(window)


def test_about_names_version_licences_and_the_data_attribution(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    window.act_about.trigger()
    dialog = window.help_dialogs["about"]
    qtbot.waitUntil(dialog.isVisible)
    _keep(dialog, "help_about.png")
    text = dialog.browser.toPlainText()
    assert f"apdesk {apdesk.__version__}" in text
    assert "MIT" in text and "CC BY 3.0" in text and "LGPL" in text
    merton = (RESOURCES / "merton" / "ATTRIBUTION.md").read_text(encoding="utf-8")
    assert "Visual Geometry" in merton and "Visual Geometry" in text  # read from the shipped file, not retyped
    assert "thin-plate spline" in text  # the paper example's synthetic renderings are described too


def test_every_menu_action_names_its_shortcut_in_its_tooltip_and_undo_follows_its_text(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    for action in _menu_actions(window):
        keys = action.shortcut().toString(QKeySequence.SequenceFormat.NativeText)
        if keys:
            assert keys in action.toolTip(), (action.text(), action.toolTip())
    command = QUndoCommand("Move point M17 in the left image")
    window.undo_stack.push(command)
    assert "Move point M17" in window.act_undo.toolTip() and "Ctrl+Z" in window.act_undo.toolTip()


def test_toolbar_buttons_stay_put_when_the_undo_text_changes(qtbot, make_main_window):
    window = make_main_window(persistent=False)
    toolbar = window.findChild(QToolBar, "mainToolbar")
    fit_button = toolbar.widgetForAction(window.act_fit)
    QApplication.processEvents()
    before = fit_button.mapTo(window, fit_button.rect().topLeft()).x()
    window.undo_stack.push(QUndoCommand("Rename point a-rather-long-point-identifier to another-long-one"))
    QApplication.processEvents()
    after = fit_button.mapTo(window, fit_button.rect().topLeft()).x()
    assert after == before


def test_the_sheet_says_how_often_unsaved_work_is_autosaved(make_main_window):
    """The new-user run lost 40 s of work after kill -9 and found the autosave interval said nowhere."""
    from apdesk.qt.recovery import AUTOSAVE_INTERVAL_MS

    window = make_main_window(persistent=False)
    sheet = shortcut_sheet_html(window)
    assert f"autosaved every {AUTOSAVE_INTERVAL_MS // 1000} s" in sheet and "next start offers" in sheet
