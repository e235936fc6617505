"""Defects of the window found by the session-4 new-user run (the sheet's keys, a stale fine-tune line, Save as on
the bundled demo, the loupe and fine-tune settings, the fiducial message)."""

from __future__ import annotations

import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence, QUndoCommand

from apdesk.qt.help import on_ordinary_keyboards, shortcut_rows, shortcut_sheet_html

pytestmark = pytest.mark.gui


def _row(window, name: str) -> tuple[str, str, str]:
    return next(row for row in shortcut_rows(window) if row[1] == name)


def test_the_sheet_lists_undo_by_the_keys_a_keyboard_has_each_once_and_by_its_own_name(make_main_window):
    window = make_main_window(persistent=False)
    # the X11 bindings the new user saw ("Ctrl+Z / F14 / Undo"), and the extra Ctrl+Z once more
    window.act_undo.setShortcuts([QKeySequence("Ctrl+Z"), QKeySequence(Qt.Key.Key_F14), QKeySequence(Qt.Key.Key_Undo),
                                  QKeySequence("Ctrl+Z")])
    window.undo_stack.push(QUndoCommand("Add point M718"))  # the action's text becomes "Undo Add point M718"
    assert window.act_undo.text().replace("&", "").startswith("Undo Add point")
    assert _row(window, "Undo") == ("Edit", "Undo", "Ctrl+Z")
    assert _row(window, "Redo")[0] == "Edit"
    sheet = shortcut_sheet_html(window)
    assert "F14" not in sheet and "Undo Add point" not in sheet
    assert QKeySequence(Qt.Key.Key_Undo) in window.act_undo.shortcuts()  # the binding still works where it exists


def test_every_key_on_the_sheet_is_on_an_ordinary_keyboard_and_named_once(make_main_window):
    window = make_main_window(persistent=False)
    rows = shortcut_rows(window)
    assert len(rows) >= 15
    for _path, name, keys in rows:
        names = keys.split(" / ")
        assert len(names) == len(set(names)), (name, keys)
        for text in names:
            key = QKeySequence.fromString(text, QKeySequence.SequenceFormat.NativeText)
            assert not key.isEmpty() and on_ordinary_keyboards(key), (name, text)
    # the platform's own Undo bindings minus the special keys: what this keyboard types
    undo = [k for k in QKeySequence.keyBindings(QKeySequence.StandardKey.Undo) if on_ordinary_keyboards(k)]
    assert _row(window, "Undo")[2].split(" / ")[0] == undo[0].toString(QKeySequence.SequenceFormat.NativeText)
    assert not on_ordinary_keyboards(QKeySequence(Qt.Key.Key_F14))
    assert not on_ordinary_keyboards(QKeySequence(Qt.Key.Key_Redo))
    assert on_ordinary_keyboards(QKeySequence("Alt+Backspace")) and on_ordinary_keyboards(QKeySequence("F12"))
