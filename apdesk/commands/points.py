"""Undo commands for every point edit on a :class:`~apdesk.project.model.Project`.

Each class is one user edit: it captures the old value at construction, addresses
points by id (never by row or object identity) and changes the project only through
its public methods, so every view hears the project's events. Push them on the one
``QUndoStack`` of the window; ``QUndoStack.push`` calls :meth:`redo` at once.

Validation happens in the constructor: an edit the project would refuse (duplicate
id, unknown point, non-finite coordinate, taken role), and an id the workspace refuses
(empty, over 64 characters, or another point's basic role name, :func:`check_point_id`) raises
:class:`~apdesk.project.model.ProjectError` *before* anything is pushed, so the caller
can show ``error.message`` and the stack never holds a command that cannot run.

Drags
    ``MovePointCommand(..., drag_id=k)``: consecutive moves of the same point and side
    with the same ``drag_id`` merge into one undo step (Qt's ``id()`` /
    ``mergeWith()``); the step keeps the position from before the drag started.
    Use one fresh ``drag_id`` per mouse press (or per run of arrow-key nudges).
"""

from __future__ import annotations

import itertools
from typing import Any, Hashable, Iterable, Sequence

from PySide6.QtGui import QUndoCommand, QUndoStack

from apdesk.project.model import BASIC_ROLES, MAX_ID_LENGTH, SIDES, XY, Point, Project, ProjectError
# The model's own coordinate check, so commands refuse exactly what the model refuses.
from apdesk.project.model import validate_xy

__all__ = [
    "AddPointCommand",
    "RemovePointCommand",
    "RemovePointsCommand",
    "MovePointCommand",
    "RenamePointCommand",
    "SetRoleCommand",
    "SetCheckCommand",
    "SetObjectXYZCommand",
    "ReplacePointsCommand",
    "check_point_id",
    "new_drag_id",
    "push_edit",
]

#: Qt merge id of :class:`MovePointCommand` (any constant other than -1).
MOVE_MERGE_ID = 0x4D4F5645  # "MOVE"

_drag_counter = itertools.count(1)


def new_drag_id() -> int:
    """A fresh drag id: call once per mouse press (or key-nudge run)."""
    return next(_drag_counter)


def push_edit(stack: QUndoStack, make_command: Any, *args: Any, **kwargs: Any) -> str | None:
    """Build a command and push it; return ``None`` on success or the refusal message.

    ``push_edit(stack, RenamePointCommand, project, "12", "A")`` is the pattern for
    views that must report a refused edit instead of raising.
    """
    try:
        command = make_command(*args, **kwargs)
    except ProjectError as exc:
        return exc.message
    stack.push(command)
    return None




def check_point_id(project: Project, new_id: str, point_id: str | None = None) -> str:
    """The stripped id ``new_id`` for point ``point_id`` (``None``: a new point), or raise.

    The model's rule (:meth:`Project.check_new_id`): empty (``bad_id``), longer than
    :data:`MAX_ID_LENGTH` (``long_id``), or a basic role G0..G3 held by another point
    (``role_name_id``). Checked here too so that a refused edit never reaches the undo stack.
    """
    return project.check_new_id(new_id, point_id)


def _trial_of(project: Project, *names: str | None) -> Project:
    """A small detached project holding what the model's rules compare an edit with.

    The rules of :class:`Project` look at the basic points (a role is held once, an id may
    not be another point's role) and at the points named ``names`` (the edited point, the
    id or role it would take); a copy of just those gives the model's own verdict and
    message in O(1) instead of copying every point.
    """
    related = [p for p in (project.basic_point(role) for role in BASIC_ROLES) if p is not None]
    related += [project.point(name) for name in names if name is not None and name in project]
    trial = Project()
    trial.replace_points(list({p.id: p for p in related}.values()))
    return trial


class _ProjectCommand(QUndoCommand):
    """Common base: keeps the project; subclasses implement ``redo`` / ``undo``."""

    def __init__(self, project: Project, text: str) -> None:
        super().__init__(text)
        self.project = project


class AddPointCommand(_ProjectCommand):
    """Add one point (at the end, or at ``index``).

    Parameters
    ----------
    project : Project
    point : Point
        The new point; its id must be free (``project.next_id()`` gives one).
    index : int, optional
        Insertion position in the project's point order.
    """

    def __init__(self, project: Project, point: Point, index: int | None = None) -> None:
        # Validate on a copy: raises ProjectError with the project's own message.
        if point.role is None or str(point.id).strip() != point.role:
            check_point_id(project, point.id)
        self.point = _trial_of(project, str(point.id).strip(), point.role).add_point(point, index)
        self.index = index
        what = f"basic point {point.role} ({self.point.id})" if point.role else f"point {self.point.id}"
        super().__init__(project, f"Add {what}")

    def redo(self) -> None:
        self.project.add_point(self.point, self.index)

    def undo(self) -> None:
        self.project.remove_point(self.point.id)


class RemovePointCommand(_ProjectCommand):
    """Delete one point; undo puts it back, with all its attributes, at its old index."""

    def __init__(self, project: Project, point_id: str) -> None:
        self.point = project.point(point_id)  # raises unknown_point
        self.index = project.index_of(point_id)
        super().__init__(project, f"Delete point {point_id}")

    def redo(self) -> None:
        self.project.remove_point(self.point.id)

    def undo(self) -> None:
        self.project.add_point(self.point, self.index)


class RemovePointsCommand(_ProjectCommand):
    """Delete several points in one undo step (a multi-row selection)."""

    def __init__(self, project: Project, point_ids: Iterable[str]) -> None:
        ids = list(dict.fromkeys(point_ids))
        if not ids:
            raise ProjectError("no_points", "no points selected to delete")
        # (index, point) in ascending index order, so undo can re-insert in order.
        self.removed = sorted((project.index_of(project.point(pid).id), project.point(pid)) for pid in ids)
        label = f"point {ids[0]}" if len(ids) == 1 else f"{len(ids)} points"
        super().__init__(project, f"Delete {label}")

    def redo(self) -> None:
        for _, point in self.removed:
            self.project.remove_point(point.id)

    def undo(self) -> None:
        for index, point in self.removed:
            self.project.add_point(point, index)


class MovePointCommand(_ProjectCommand):
    """Set the pixel position of a point in one image (``None`` clears it).

    Parameters
    ----------
    project : Project
    point_id : str
    side : {"left", "right"}
    new_xy : (x, y) or None
        New pixel position (x right, y down, integer = pixel centre).
    old_xy : (x, y) or None, optional
        The position before the edit. Default: read from the project now. Pass it when
        the view already moved the model during a live drag.
    drag_id : hashable, optional
        Consecutive moves of the same point/side with the same ``drag_id`` merge into
        one undo step.
    """

    def __init__(self, project: Project, point_id: str, side: str, new_xy: XY | None,
                 old_xy: Any = None, drag_id: Hashable | None = None) -> None:
        if side not in SIDES:
            raise ProjectError("bad_side", f"side must be 'left' or 'right', got {side!r}")
        point = project.point(point_id)
        self.point_id = point.id
        self.side = side
        self.new_xy = validate_xy(new_xy, f"point {point_id} {side}")
        # None (or nothing) means "read the old value from the project now": a point
        # that really had no position on this side reads back as None anyway.
        if old_xy is None:
            self.old_xy = point.xy(side)
        else:
            self.old_xy = validate_xy(old_xy, f"point {point_id} {side} (old)")
        self.drag_id = drag_id
        super().__init__(project, self._label())

    def _label(self) -> str:
        if self.new_xy is None:
            verb = "Clear"
        else:
            verb = "Place" if self.old_xy is None else "Move"
        return f"{verb} point {self.point_id} ({self.side})"

    def redo(self) -> None:
        self.project.move_point(self.point_id, self.side, self.new_xy)

    def undo(self) -> None:
        self.project.move_point(self.point_id, self.side, self.old_xy)

    def id(self) -> int:  # Qt override
        return MOVE_MERGE_ID if self.drag_id is not None else -1

    def mergeWith(self, other: QUndoCommand) -> bool:  # Qt override
        if not isinstance(other, MovePointCommand):
            return False
        if (other.drag_id != self.drag_id or other.point_id != self.point_id
                or other.side != self.side):
            return False
        self.new_xy = other.new_xy
        # A drag that ends where it began is no step at all (Qt drops obsolete commands).
        self.setObsolete(self.new_xy == self.old_xy)
        return True


class RenamePointCommand(_ProjectCommand):
    """Change a point's id (undo gives it back its old id)."""

    def __init__(self, project: Project, old_id: str, new_id: str) -> None:
        project.point(old_id)  # raises unknown_point
        new_id = check_point_id(project, new_id, old_id)  # bad_id / long_id / role_name_id
        trial = _trial_of(project, old_id, new_id)
        trial.rename_point(old_id, new_id)  # raises duplicate_id
        self.old_id = old_id
        self.new_id = new_id
        super().__init__(project, f"Rename point {old_id} to {new_id}")

    def redo(self) -> None:
        self.project.rename_point(self.old_id, self.new_id)

    def undo(self) -> None:
        self.project.rename_point(self.new_id, self.old_id)


class SetRoleCommand(_ProjectCommand):
    """Make a point a basic point G0..G3 (or a tie point with ``role=None``).

    With ``steal=True`` a role held by another point is taken from it (that point
    becomes a tie point) in the same undo step.
    """

    def __init__(self, project: Project, point_id: str, role: str | None, steal: bool = False) -> None:
        role = role or None
        if role is not None and role not in BASIC_ROLES:
            raise ProjectError("bad_role", f"role must be one of {', '.join(BASIC_ROLES)} or empty, got {role!r}")
        point = project.point(point_id)
        holder = project.basic_point(role) if role else None
        self.previous_holder = holder.id if holder is not None and holder.id != point.id and steal else None
        if holder is not None and holder.id != point.id and not steal:
            raise ProjectError("duplicate_role", f"basic point {role} is already point {holder.id!r}")
        self.point_id = point.id
        self.old_role = point.role
        self.new_role = role
        label = f"Make point {point.id} basic point {role}" if role else f"Make point {point.id} a tie point"
        super().__init__(project, label)

    def redo(self) -> None:
        if self.previous_holder is not None:
            self.project.set_role(self.previous_holder, None)
        self.project.set_role(self.point_id, self.new_role)

    def undo(self) -> None:
        self.project.set_role(self.point_id, self.old_role)
        if self.previous_holder is not None:
            self.project.set_role(self.previous_holder, self.new_role)


class SetCheckCommand(_ProjectCommand):
    """Mark a point as a check point (excluded from the solve) or use it again."""

    def __init__(self, project: Project, point_id: str, check: bool) -> None:
        point = project.point(point_id)
        self.point_id = point.id
        self.old = point.check
        self.new = bool(check)
        label = (f"Mark point {point.id} as check point" if self.new
                 else f"Use point {point.id} in the solve")
        super().__init__(project, label)

    def redo(self) -> None:
        self.project.set_check(self.point_id, self.new)

    def undo(self) -> None:
        self.project.set_check(self.point_id, self.old)


class SetObjectXYZCommand(_ProjectCommand):
    """Set (or clear with ``None``) the object coordinates X, Y, Z of a control point."""

    def __init__(self, project: Project, point_id: str, xyz: Sequence[float] | None) -> None:
        point = project.point(point_id)
        trial = _trial_of(project, point.id)
        trial.set_object_xyz(point.id, xyz)  # validates: 3 finite numbers
        self.point_id = point.id
        self.old = point.object_xyz
        self.new = trial.point(point.id).object_xyz
        verb = "Clear object coordinates of" if self.new is None else "Set object coordinates of"
        super().__init__(project, f"{verb} point {point.id}")

    def redo(self) -> None:
        self.project.set_object_xyz(self.point_id, self.new)

    def undo(self) -> None:
        self.project.set_object_xyz(self.point_id, self.old)


class ReplacePointsCommand(_ProjectCommand):
    """Replace all points at once (CSV import) as one undo step."""

    def __init__(self, project: Project, points: Iterable[Point], text: str | None = None) -> None:
        trial = Project()
        trial.replace_points(list(points))  # validates the whole set first
        self.new_points = trial.points
        self.old_points = project.points
        super().__init__(project, text or f"Import {len(self.new_points)} points")

    def redo(self) -> None:
        self.project.replace_points(self.new_points)

    def undo(self) -> None:
        self.project.replace_points(self.old_points)

