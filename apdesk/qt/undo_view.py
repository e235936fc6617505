"""The undo history: a dock widget showing the window's ``QUndoStack``.

Clicking an entry undoes or redoes back to that step (Qt's ``QUndoView``). The
first line is the state before any edit, named for how the document came: "New project",
"Opened site.apdesk.json" (:func:`start_label`), or the restored autosave's.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QUndoStack
from PySide6.QtWidgets import QDockWidget, QUndoView, QWidget

__all__ = ["UndoHistoryView", "UndoHistoryDock", "start_label"]


def start_label(path: Path | None) -> str:
    """The history's first line for a document shown afresh: "New project" or "Opened NAME"."""
    return "New project" if path is None else f"Opened {Path(path).name}"


class UndoHistoryView(QUndoView):
    """``QUndoView`` on one stack with a plain-words first line and a tooltip.

    Parameters
    ----------
    undo_stack : QUndoStack
    parent : QWidget, optional
    clean_text : str
        Label of the state before the first edit.
    """

    def __init__(self, undo_stack: QUndoStack, parent: QWidget | None = None,
                 clean_text: str = "New project") -> None:
        super().__init__(undo_stack, parent)
        self.setEmptyLabel(clean_text)
        self.setToolTip("Click a step to undo or redo back to it")


class UndoHistoryDock(QDockWidget):
    """Dock widget wrapping a ``QUndoView`` on one undo stack.

    Parameters
    ----------
    undo_stack : QUndoStack
    parent : QWidget, optional
    clean_text : str
        Label of the state before the first edit.
    """

    def __init__(self, undo_stack: QUndoStack, parent: QWidget | None = None,
                 clean_text: str = "New project") -> None:
        super().__init__("Undo history", parent)
        self.setObjectName("undo_history_dock")  # QMainWindow.saveState needs a name
        self.undo_view = UndoHistoryView(undo_stack, self, clean_text)
        self.setWidget(self.undo_view)

    @property
    def undo_stack(self) -> QUndoStack:
        return self.undo_view.stack()

    def set_start(self, text: str) -> None:
        """Name the state before the first edit (the history's first line)."""
        self.undo_view.setEmptyLabel(text)
