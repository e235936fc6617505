"""Undo command of the single-photograph tool: one edit of the project's ``"single_photo"`` section.

Same rules as :mod:`apdesk.commands.points`: the old value is captured at construction
and the command addresses the document, not widgets (the window is only told to show
the state it puts back). The tool itself is :mod:`apdesk.qt.single_photo`.
"""

from __future__ import annotations

import copy

from PySide6.QtGui import QUndoCommand

__all__ = ["SINGLE_PHOTO_SECTION", "SinglePhotoEditCommand", "describe_edit"]

#: Key of the tool's state in ``Project.extra_sections`` (saved with the project file).
SINGLE_PHOTO_SECTION = "single_photo"


def describe_edit(old: dict | None, new: dict) -> tuple[str, str | None]:
    """Undo text of a change of the single-photo state, and a merge key (camera edits merge)."""
    if old is None:
        return "Single photograph: start", None
    if old.get("side") != new.get("side"):
        return f"Single photograph: {new.get('side')} photograph", None
    camera = ("focal_mm", "pixel_size_mm", "principal_point_px")
    if any(old.get(k) != new.get(k) for k in camera):
        return "Single photograph: camera", "camera"
    before = {p["id"]: p for p in old.get("points", [])}
    after = {p["id"]: p for p in new.get("points", [])}
    added = [i for i in after if i not in before]
    removed = [i for i in before if i not in after]
    if len(added) == 1 and not removed:
        return f"Single photograph: measure {added[0]}", None
    if len(removed) == 1 and not added:
        return f"Single photograph: remove {removed[0]}", None
    if len(added) == 1 and len(removed) == 1:
        return f"Single photograph: rename {removed[0]} -> {added[0]}", None
    changed = [i for i in after if i in before and before[i] != after[i]]
    if len(changed) == 1 and not added and not removed:
        what = "move" if before[changed[0]]["xy"] != after[changed[0]]["xy"] else "object coordinates of"
        return f"Single photograph: {what} {changed[0]}", None
    return "Single photograph: control points", None


class SinglePhotoEditCommand(QUndoCommand):
    """One edit of the project's ``"single_photo"`` section, on the workspace's undo stack.

    Holds the section before and after (plain JSON data); ``redo``/``undo`` put one of
    them into the project and, except on the first ``redo`` (the window already shows
    it), into the window. Consecutive camera edits of one window merge into one step.

    Parameters
    ----------
    window : apdesk.qt.single_photo.SinglePhotoWindow
        The tool that made the edit; used through ``window._project()`` (the workspace's
        current project) and ``window.apply_state(state)``.
    project : Project
        The document whose ``extra_sections[SINGLE_PHOTO_SECTION]`` is edited.
    old, new : dict or None
        The section before (``None``: absent) and after the edit; deep-copied here.
    """

    MERGE_ID = 0x53504854  # "SPHT"

    def __init__(self, window, project, old: dict | None, new: dict) -> None:
        text, self.merge_key = describe_edit(old, new)
        super().__init__(text)
        self.window, self.project = window, project
        self.old, self.new = copy.deepcopy(old), copy.deepcopy(new)
        self._first = True

    def id(self) -> int:  # Qt override
        return self.MERGE_ID if self.merge_key else -1

    def mergeWith(self, other) -> bool:  # Qt override
        if not isinstance(other, SinglePhotoEditCommand) or other.merge_key != self.merge_key \
                or other.window is not self.window or other.project is not self.project:
            return False
        self.new = other.new
        return True

    def redo(self) -> None:  # Qt override
        self._put(self.new, show=not self._first)
        self._first = False

    def undo(self) -> None:  # Qt override
        self._put(self.old, show=True)

    def _put(self, state: dict | None, show: bool) -> None:
        sections = self.project.extra_sections
        if state is None:
            sections.pop(SINGLE_PHOTO_SECTION, None)
        else:
            sections[SINGLE_PHOTO_SECTION] = copy.deepcopy(state)
        if show and self.window._project() is self.project:
            self.window.apply_state(state)
