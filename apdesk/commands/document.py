"""Undo commands for the document beyond its points: the photographs and settings.

Same rules as :mod:`apdesk.commands.points`: the old value is captured at
construction, bad input raises :class:`~apdesk.project.model.ProjectError` before
anything is pushed (use :func:`apdesk.commands.points.push_edit`), and the project is
changed only through its public methods, so every view hears its events.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from PySide6.QtGui import QUndoCommand

from apdesk.project.model import SIDES, Project, ProjectError

__all__ = ["SetImageCommand", "SetSettingCommand"]


class SetImageCommand(QUndoCommand):
    """Show another photograph on one side (open or drop); undo brings the old one back.

    Parameters
    ----------
    project : Project
    side : {"left", "right"}
    path : path-like or None
        The new photograph (``None``: no photograph on that side).
    """

    def __init__(self, project: Project, side: str, path: Path | str | None) -> None:
        if side not in SIDES:
            raise ProjectError("bad_side", f"side must be 'left' or 'right', got {side!r}")
        self.project = project
        self.side = side
        self.old = project.images.get(side)
        self.new = Path(path) if path is not None else None
        name = self.new.name if self.new is not None else "none"
        super().__init__(f"{side.capitalize()} photograph: {name}")

    def redo(self) -> None:
        self.project.set_image(self.side, self.new)

    def undo(self) -> None:
        self.project.set_image(self.side, self.old)


class SetSettingCommand(QUndoCommand):
    """Change one project setting (``None`` removes it); undo restores the old value.

    Parameters
    ----------
    project : Project
    key : str
    value : any JSON-serialisable value, or None
    text : str, optional
        The undo-history label (default "Set <key>").
    """

    _MISSING = object()

    def __init__(self, project: Project, key: str, value: Any, text: str | None = None) -> None:
        self.project = project
        self.key = key
        self.old = copy.deepcopy(project.settings.get(key, self._MISSING), {id(self._MISSING): self._MISSING})
        self.new = copy.deepcopy(value)
        super().__init__(text or f"Set {key}")

    def _apply(self, value: Any) -> None:
        if value is self._MISSING or value is None:
            self.project.remove_setting(self.key)
        else:
            self.project.set_setting(self.key, value)

    def redo(self) -> None:
        self._apply(self.new)

    def undo(self) -> None:
        self._apply(self.old)
