"""What the operator did and what the window told them, in apdesk's log file.

A failure report names the log (Help, the internal-error dialog); these lines say what led up to it: every
edit, undo and redo by its undo-stack text, every status-bar message, and every dialog or message box shown
(its title and text). One object per main window, fed by Qt's own signals and one application event filter
that looks only at ``Show`` events of dialogs, so hovering and painting cost nothing measurable.

Nothing here changes what the window does; without :func:`apdesk.logs.configure_logging` the lines go nowhere.
"""

from __future__ import annotations

import logging

from PySide6.QtCore import QEvent, QObject
from PySide6.QtWidgets import QApplication, QDialog, QMessageBox
from shiboken6 import isValid

log = logging.getLogger(__name__)

#: A dialog's text is cut to this many characters in the log (a long report stays one readable line).
MAX_TEXT = 300


def _one_line(text: str) -> str:
    flat = " ".join(str(text).split())
    return flat if len(flat) <= MAX_TEXT else flat[:MAX_TEXT - 1] + "…"


class ActivityLog(QObject):
    """Logs the edits of ``window.undo_stack``, its status-bar messages and the dialogs shown over it."""

    def __init__(self, window) -> None:
        super().__init__(window)
        self.window = window
        self._index = window.undo_stack.index()
        window.undo_stack.indexChanged.connect(self._on_index_changed)
        window.statusBar().messageChanged.connect(self._on_status_message)
        _install_dialog_log()

    def _on_index_changed(self, index: int) -> None:
        stack = self.window.undo_stack
        if not isValid(stack):  # the window is being destroyed
            return
        if stack.count() == 0:  # File ▸ New, Open: a new history
            if self._index:
                log.info("undo history cleared")
        elif index > self._index:
            for k in range(self._index, index):
                log.info("edit %d: %s", k + 1, stack.text(k))
        else:
            for k in range(self._index - 1, index - 1, -1):
                log.info("undo %d: %s", k + 1, stack.text(k))
        self._index = index

    def _on_status_message(self, text: str) -> None:
        if text:
            log.info("status: %s", _one_line(text))


class DialogLog(QObject):
    """Logs each dialog and message box of the application as it is shown (one per application)."""

    def eventFilter(self, watched, event) -> bool:  # Qt override
        if event.type() == QEvent.Type.Show and isinstance(watched, QDialog):
            if isinstance(watched, QMessageBox):
                detail = " ".join(t for t in (watched.text(), watched.informativeText()) if t)
                log.info("message box %r: %s", watched.windowTitle(), _one_line(detail))
            else:
                log.info("dialog shown: %r", watched.windowTitle())
        return False


def _install_dialog_log() -> None:
    app = QApplication.instance()
    if app is not None and app.findChild(DialogLog) is None:
        app.installEventFilter(DialogLog(app))


def install_activity_log(window) -> ActivityLog:
    """Start logging ``window``'s activity (see the module docstring); the log lives as long as the window."""
    return ActivityLog(window)


__all__ = ["ActivityLog", "DialogLog", "install_activity_log", "MAX_TEXT"]
