"""Undo commands of the single-photograph tool: one command per edit of a :class:`SinglePhotoModel`.

Same rules as :mod:`apdesk.commands.points`: a command addresses the model (and the project it was made
for), never a window; it captures the state before at construction and computes the state after from it,
so ``redo`` / ``undo`` only put one of two immutable states back. Views follow the model's ``changed`` event.
Consecutive camera edits merge into one step; the first edit of a project (the one that creates its
``"single_photo"`` section) never merges, so undoing it takes the section out again.

Build a command and hand it to :func:`push_edit` (which skips edits that change nothing and works without
an undo stack too).
"""

from __future__ import annotations

from typing import Iterable, Sequence

from PySide6.QtGui import QUndoCommand, QUndoStack

from apdesk.project.single_photo import (SINGLE_PHOTO_SECTION, ControlPoint, SinglePhotoModel, SinglePhotoState,
                                         write_section)

__all__ = ["SINGLE_PHOTO_SECTION", "SinglePhotoCommand", "MeasureControlPointCommand", "MoveControlPointCommand",
           "RemoveControlPointCommand", "RenameControlPointCommand", "SetObjectCoordinatesCommand",
           "SetCameraCommand", "ChoosePhotographCommand", "ReplaceControlPointsCommand", "MeasureFiducialCommand",
           "SetFiducialFilmCommand", "RemoveFiducialCommand", "SetInteriorCommand", "SetPlanePointsCommand",
           "push_edit"]


class SinglePhotoCommand(QUndoCommand):
    """One edit of the model: the states before and after (immutable), put back by ``undo`` / ``redo``.

    Parameters
    ----------
    model : SinglePhotoModel
        The model edited. Its project at construction is the one the edit belongs to: should the model have
        moved on to another project, ``undo`` / ``redo`` still write that project's section, unseen.
    new : SinglePhotoState
        The state after the edit.
    text : str
        The undo text (after ``"Single photograph: "``).
    """

    MERGE_ID = 0x53504854  # "SPHT"
    #: Commands of the same class and key merge (``None``: never).
    merge_key: str | None = None

    def __init__(self, model: SinglePhotoModel, new: SinglePhotoState, text: str) -> None:
        super().__init__(f"Single photograph: {text}")
        self.model, self.project = model, model.project
        self.old, self.old_stored = model.state, model.stored
        self.new = new

    def changes_something(self) -> bool:
        return self.new != self.old

    def id(self) -> int:  # Qt override
        return self.MERGE_ID if self.merge_key is not None and self.old_stored else -1

    def mergeWith(self, other: QUndoCommand) -> bool:  # Qt override
        if type(other) is not type(self) or other.merge_key != self.merge_key or other.model is not self.model \
                or other.project is not self.project:
            return False
        self.new = other.new
        return True

    def redo(self) -> None:  # Qt override
        self._put(self.new, True)

    def undo(self) -> None:  # Qt override
        self._put(self.old, self.old_stored)

    def _put(self, state: SinglePhotoState, stored: bool) -> None:
        if self.model.project is self.project:
            self.model.set_state(state, stored)
        else:
            write_section(self.project, state, stored)


def push_edit(stack: QUndoStack | None, command: SinglePhotoCommand) -> bool:
    """Do ``command`` — on ``stack`` (one undo step) or, without a stack, directly; False when it changes nothing."""
    if not command.changes_something():
        return False
    if stack is None:
        command.redo()
    else:
        stack.push(command)
    return True


class MeasureControlPointCommand(SinglePhotoCommand):
    """A control point measured at ``xy`` (a click): a new point, or the point of that id moved there.

    ``point_id`` defaults to the next free ``C<n>``; ``xyz`` also sets its object coordinates.
    """

    def __init__(self, model: SinglePhotoModel, xy: Sequence[float], point_id: str | None = None,
                 xyz: Sequence[float] | None = None) -> None:
        self.point_id = point_id or model.state.fresh_id()
        super().__init__(model, model.state.with_point(self.point_id, xy, xyz), f"measure {self.point_id}")


class MoveControlPointCommand(SinglePhotoCommand):
    """A control point moved to ``xy`` (a finished drag)."""

    def __init__(self, model: SinglePhotoModel, point_id: str, xy: Sequence[float]) -> None:
        super().__init__(model, model.state.moved(point_id, xy), f"move {point_id}")


class RemoveControlPointCommand(SinglePhotoCommand):
    def __init__(self, model: SinglePhotoModel, point_id: str) -> None:
        super().__init__(model, model.state.without(point_id), f"remove {point_id}")


class RenameControlPointCommand(SinglePhotoCommand):
    """Raises :class:`~apdesk.project.single_photo.SinglePhotoError` for an empty or a used id."""

    def __init__(self, model: SinglePhotoModel, point_id: str, new_id: str) -> None:
        new_id = str(new_id).strip()
        super().__init__(model, model.state.renamed(point_id, new_id), f"rename {point_id} -> {new_id}")


class SetObjectCoordinatesCommand(SinglePhotoCommand):
    """Object coordinates X, Y, Z of a point typed (``None``: no longer known)."""

    def __init__(self, model: SinglePhotoModel, point_id: str, xyz: Sequence[float] | None) -> None:
        super().__init__(model, model.state.with_object_xyz(point_id, xyz), f"object coordinates of {point_id}")


class SetCameraCommand(SinglePhotoCommand):
    """Focal length, pixel size or principal point changed (``None`` keeps a value); consecutive ones merge."""

    merge_key = "camera"

    def __init__(self, model: SinglePhotoModel, focal_mm: float | None = None, pixel_size_mm: float | None = None,
                 principal_point_px: Sequence[float] | None = None) -> None:
        super().__init__(model, model.state.with_camera(focal_mm, pixel_size_mm, principal_point_px), "camera")


class ChoosePhotographCommand(SinglePhotoCommand):
    """Work on the other photograph, with its ``points`` (and its principal point, when given)."""

    def __init__(self, model: SinglePhotoModel, side: str, points: Iterable[ControlPoint],
                 principal_point_px: Sequence[float] | None = None) -> None:
        super().__init__(model, model.state.on_side(side, points, principal_point_px), f"{side} photograph")


class ReplaceControlPointsCommand(SinglePhotoCommand):
    """Many points at once (set, imported, taken from the project): the new state is given whole."""

    def __init__(self, model: SinglePhotoModel, new: SinglePhotoState, text: str = "control points") -> None:
        super().__init__(model, new, text)


class MeasureFiducialCommand(SinglePhotoCommand):
    """A fiducial mark measured at ``xy`` (a click in fiducial mode): the next one waiting for its position
    (calibrated, not measured yet), or a new ``F<n>``; ``fiducial_id`` names it."""

    def __init__(self, model: SinglePhotoModel, xy: Sequence[float], fiducial_id: str | None = None) -> None:
        self.fiducial_id = fiducial_id or model.state.next_fiducial_to_measure()
        super().__init__(model, model.state.with_fiducial(self.fiducial_id, xy), f"measure fiducial {self.fiducial_id}")


class SetFiducialFilmCommand(SinglePhotoCommand):
    """Calibrated film coordinates of a fiducial typed (a new fiducial when the id is new)."""

    def __init__(self, model: SinglePhotoModel, fiducial_id: str, film: Sequence[float]) -> None:
        super().__init__(model, model.state.with_fiducial(fiducial_id, film=film),
                         f"film coordinates of fiducial {fiducial_id}")


class RemoveFiducialCommand(SinglePhotoCommand):
    def __init__(self, model: SinglePhotoModel, fiducial_id: str) -> None:
        super().__init__(model, model.state.without_fiducial(fiducial_id), f"remove fiducial {fiducial_id}")


class SetInteriorCommand(SinglePhotoCommand):
    """Interior orientation from the pixel size ("pixel") or from the fiducials ("affine", "projective"),
    and / or the principal point in the fiducial system."""

    def __init__(self, model: SinglePhotoModel, interior: str | None = None,
                 principal_point_film_mm: Sequence[float] | None = None) -> None:
        super().__init__(model, model.state.with_interior(interior, principal_point_film_mm), "interior orientation")


class SetPlanePointsCommand(SinglePhotoCommand):
    """The control points marked as the plane of the 8-parameter step (empty: the robust best-fit plane)."""

    def __init__(self, model: SinglePhotoModel, ids: Iterable[str]) -> None:
        super().__init__(model, model.state.with_plane_points(ids), "plane points")
