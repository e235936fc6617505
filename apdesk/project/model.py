"""The project document: a stereo pair, its measured points and settings.

Plain Python objects with change events (napari-style): views subscribe with
``project.events.<name>.connect(callback)`` and never poke the model directly
except through its methods (in the GUI: through undo commands that call them).

Events
------
points_changed(kind: str, point_id: str | None)
    ``kind`` is one of ``"added"``, ``"removed"``, ``"moved"``, ``"renamed"``,
    ``"role"``, ``"flags"``, ``"object"``, ``"reset"``. For ``"renamed"`` the id is
    the *new* id. Emitted after the change.
images_changed(side: str)
    ``"left"`` or ``"right"``: the image path of that side changed.
settings_changed(key: str)
    One setting changed.

Pixel coordinates follow :mod:`apdesk.core.conventions` (x right, y down,
integer values at pixel centres).
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterator

from apdesk.errors import ApdeskError

BASIC_ROLES = ("G0", "G1", "G2", "G3")
SIDES = ("left", "right")
#: Longest point id accepted (ids are labels on screen and keys in files).
MAX_ID_LENGTH = 64
_TRAILING_NUMBER = re.compile(r"^(.*?)(\d+)$")

XY = tuple[float, float]


class ProjectError(ApdeskError, ValueError):
    """A request the project cannot honour (duplicate id, unknown point, bad value).

    ``code`` is a short machine-readable name (used by the CLI's JSON errors).
    """


class Signal:
    """A minimal synchronous signal: ``connect``, ``disconnect``, ``emit``, ``blocked()``."""

    def __init__(self) -> None:
        self._callbacks: list[Callable[..., Any]] = []
        self._blocked = 0

    def connect(self, callback: Callable[..., Any]) -> None:
        if callback not in self._callbacks:
            self._callbacks.append(callback)

    def disconnect(self, callback: Callable[..., Any]) -> None:
        if callback in self._callbacks:
            self._callbacks.remove(callback)

    def emit(self, *args: Any) -> None:
        if self._blocked:
            return
        for cb in list(self._callbacks):
            cb(*args)

    def blocked(self) -> "_Blocker":
        """Context manager that suppresses emission (to break feedback loops)."""
        return _Blocker(self)


class _Blocker:
    def __init__(self, signal: Signal) -> None:
        self._signal = signal

    def __enter__(self) -> None:
        self._signal._blocked += 1

    def __exit__(self, *exc: Any) -> None:
        self._signal._blocked -= 1


class ProjectEvents:
    def __init__(self) -> None:
        self.points_changed = Signal()
        self.images_changed = Signal()
        self.settings_changed = Signal()


def validate_xy(xy: Any, what: str) -> XY | None:
    """A finite (x, y) pair as floats, or None; raises ProjectError('bad_coordinate') naming `what`."""
    if xy is None:
        return None
    if type(xy) is tuple and len(xy) == 2 and type(xy[0]) is float and type(xy[1]) is float:
        if math.isfinite(xy[0]) and math.isfinite(xy[1]):
            return xy  # already what it must be: kept as it is (loading n points makes no n copies)
    try:
        x, y = float(xy[0]), float(xy[1])
    except (TypeError, ValueError, IndexError, OverflowError):
        raise ProjectError("bad_coordinate", f"{what}: not a coordinate pair: {xy!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ProjectError("bad_coordinate", f"{what}: coordinates must be finite, got ({x}, {y})")
    return (x, y)


def validate_xyz(xyz: Any, what: str) -> tuple[float, float, float] | None:
    """A finite (X, Y, Z) triple as floats, or None; raises ProjectError('bad_coordinate')."""
    if xyz is None:
        return None
    if type(xyz) is tuple and len(xyz) == 3 and all(type(v) is float and math.isfinite(v) for v in xyz):
        return xyz  # already what it must be
    try:
        vals = tuple(float(v) for v in xyz)
    except (TypeError, ValueError, OverflowError):
        raise ProjectError("bad_coordinate", f"{what}: not an X,Y,Z triple: {xyz!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ProjectError("bad_coordinate", f"{what}: object coordinates must be 3 finite numbers")
    return vals  # type: ignore[return-value]


@dataclass(frozen=True)
class Point:
    """One measured point (immutable; the project replaces it on every edit).

    Attributes
    ----------
    id : str
        Unique, non-empty identifier.
    role : str or None
        ``"G0"``..``"G3"`` for a basic point, ``None`` for a tie (homologous) point.
    left, right : (x, y) or None
        Pixel coordinates in the left / right image; ``None`` when not measured there.
    object_xyz : (X, Y, Z) or None
        Object coordinates of a control point.
    check : bool
        A check point: excluded from the solve, its residual still reported.
    extra : dict
        Keys of the point that this version does not know (``"note"``, ``"colour"``, ... from another tool or
        a newer apdesk), JSON values kept verbatim: every edit carries them along and the project file writes
        them back. Compared, not hashed; treat as read-only.
    """

    id: str
    role: str | None = None
    left: XY | None = None
    right: XY | None = None
    object_xyz: tuple[float, float, float] | None = None
    check: bool = False
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    def xy(self, side: str) -> XY | None:
        return self.left if side == "left" else self.right

    @property
    def is_paired(self) -> bool:
        """Measured in both images."""
        return self.left is not None and self.right is not None


@dataclass
class Project:
    """The document of one stereo pair.

    ``images`` maps ``"left"`` / ``"right"`` to absolute :class:`Path` (or ``None``);
    the project file stores them relative to itself (see :mod:`apdesk.io.project_file`).
    ``settings`` is a free dict of JSON-serialisable values (known keys:
    ``"axis_point"``, ``"normal_case_method"``, ``"pixel_size_um"``,
    ``"refine_by_correlation"``, ...).
    """

    images: dict[str, Path | None] = field(default_factory=lambda: {"left": None, "right": None})
    settings: dict[str, Any] = field(default_factory=dict)
    _points: dict[str, Point] = field(default_factory=dict, repr=False)
    path: Path | None = None
    #: Sections of the project file this version does not know (from a newer minor
    #: writer, or a future ``"single_photo"`` / ``"export"`` section): kept verbatim
    #: and written back on save by :mod:`apdesk.io.project_file`.
    extra_sections: dict[str, Any] = field(default_factory=dict, repr=False)
    #: What the file layer saw of the files this project was read from or written to, by absolute path (the
    #: file's identity at the last load or save; opaque here): :mod:`apdesk.io.project_file` compares it at
    #: the next save to notice another writer.
    file_states: dict[Path, Any] = field(default_factory=dict, repr=False, compare=False)
    events: ProjectEvents = field(default_factory=ProjectEvents, repr=False, compare=False)
    # Indexes kept beside the ordered point dict so that every edit and query is O(1) (amortised) and
    # loading n points O(n): role -> id, and id -> position (None: to be rebuilt on the next index_of).
    _role_holders: dict[str, str] = field(default_factory=dict, init=False, repr=False, compare=False)
    _positions: dict[str, int] | None = field(default=None, init=False, repr=False, compare=False)
    # next_id's numbering: (prefix of the last id ending in digits, largest number per prefix); None: to be
    # rebuilt (after a removal, a rename, an insertion before the end); an appended point updates it in O(1)
    _numbering: tuple[str, dict[str, int]] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._reindex()

    def _reindex(self) -> None:
        self._role_holders = {p.role: pid for pid, p in self._points.items() if p.role is not None}
        self._positions = None
        self._numbering = None

    # ---- queries -------------------------------------------------------------
    @property
    def points(self) -> list[Point]:
        """All points in insertion order."""
        return list(self._points.values())

    def __iter__(self) -> Iterator[Point]:
        return iter(list(self._points.values()))

    def __len__(self) -> int:
        return len(self._points)

    def __contains__(self, point_id: object) -> bool:
        return point_id in self._points

    def point(self, point_id: str) -> Point:
        try:
            return self._points[point_id]
        except KeyError:
            raise ProjectError("unknown_point", f"no point with id {point_id!r}") from None

    def index_of(self, point_id: str) -> int:
        """The position of a point in :attr:`points`; ``ProjectError('unknown_point')`` for an unknown id."""
        if self._positions is None:
            self._positions = {pid: i for i, pid in enumerate(self._points)}
        try:
            return self._positions[point_id]
        except KeyError:
            raise ProjectError("unknown_point", f"no point with id {point_id!r}") from None

    def basic_point(self, role: str) -> Point | None:
        holder = self._role_holders.get(role)
        return self._points[holder] if holder is not None else None

    def next_basic_role(self) -> str | None:
        """The first of G0..G3 not yet measured in both images (guided measuring)."""
        for role in BASIC_ROLES:
            p = self.basic_point(role)
            if p is None or not p.is_paired:
                return role
        return None

    def next_id(self) -> str:
        """A fresh id that continues the operator's numbering.

        The most recently added id that ends in digits sets the pattern: ``"M452"`` →
        ``"M<n+1>"`` with n the largest number already used with prefix ``"M"``. Without such
        an id the numbering is plain integers, starting at ``"1"``.
        """
        prefix, largest = self._numbering_state()
        candidate = largest.get(prefix, 0) + 1
        while f"{prefix}{candidate}" in self._points:
            candidate += 1
        return f"{prefix}{candidate}"

    def _numbering_state(self) -> tuple[str, dict[str, int]]:
        if self._numbering is None:
            last, largest = "", {}
            for pid in self._points:
                match = _TRAILING_NUMBER.match(pid)
                if match:
                    last = match.group(1)
                    largest[last] = max(largest.get(last, 0), int(match.group(2)))
            self._numbering = (last, largest)
        return self._numbering

    def _count_in_numbering(self, pid: str) -> None:
        """An id appended at the end: it is the last one now (O(1))."""
        if self._numbering is not None:
            match = _TRAILING_NUMBER.match(pid)
            if match:
                largest = self._numbering[1]
                largest[match.group(1)] = max(largest.get(match.group(1), 0), int(match.group(2)))
                self._numbering = (match.group(1), largest)

    def check_new_id(self, new_id: str, point_id: str | None = None) -> str:
        """The stripped ``new_id`` for point ``point_id`` (``None``: a new point), or raise :class:`ProjectError`.

        Refused: an empty id (``bad_id``), one longer than ``MAX_ID_LENGTH`` (``long_id``), and
        the name of a basic role G0..G3 held by *another* point (``role_name_id``: both markers
        would read "G1"). Duplicates are checked by the edits themselves (``duplicate_id``).
        """
        text = str(new_id).strip()
        if not text:
            raise ProjectError("bad_id", "a point id must not be empty or only spaces")
        if len(text) > MAX_ID_LENGTH:
            raise ProjectError("long_id", f"a point id may have at most {MAX_ID_LENGTH} characters ({len(text)} given)")
        if text in BASIC_ROLES:
            holder = self.basic_point(text)
            if holder is not None and holder.id != point_id:
                raise ProjectError("role_name_id", f"{text!r} is the name of basic point {text} (point "
                                                   f"{holder.id!r}); choose another id")
        return text

    def _check_role_free_of_ids(self, role: str | None, point_id: str) -> None:
        """A role G0..G3 may not go to a point while *another* point is named after it."""
        if role is not None and role in self._points and role != point_id:
            raise ProjectError("role_name_id", f"another point is named {role!r}; rename it before assigning "
                                               f"basic point {role} to point {point_id!r}")

    # ---- edits (each emits one event) ---------------------------------------
    def add_point(self, point: Point, index: int | None = None) -> Point:
        pid = self.check_new_id(point.id, point.id if point.role == str(point.id).strip() else None)
        if pid in self._points:
            raise ProjectError("duplicate_id", f"a point with id {pid!r} exists already")
        if point.role is not None and point.role not in BASIC_ROLES:
            raise ProjectError("bad_role", f"role must be one of {', '.join(BASIC_ROLES)} or empty, got {point.role!r}")
        if point.role is not None and self.basic_point(point.role) is not None:
            raise ProjectError("duplicate_role", f"basic point {point.role} is already assigned")
        self._check_role_free_of_ids(point.role, pid)
        left = validate_xy(point.left, f"point {pid} left")
        right = validate_xy(point.right, f"point {pid} right")
        object_xyz = validate_xyz(point.object_xyz, f"point {pid}")
        if not (pid == point.id and left is point.left and right is point.right and object_xyz is point.object_xyz):
            point = replace(point, id=pid, left=left, right=right, object_xyz=object_xyz)
        self._insert(pid, point, index)
        self.events.points_changed.emit("added", pid)
        return point

    def _insert(self, pid: str, point: Point, index: int | None) -> None:
        """Put a validated point at ``index`` (``None`` or past the end: append, O(1); else O(n))."""
        if index is None or index >= len(self._points):
            if self._positions is not None:
                self._positions[pid] = len(self._points)
            self._points[pid] = point
            self._count_in_numbering(pid)
        else:
            items = list(self._points.items())
            items.insert(max(0, index), (pid, point))
            self._points = dict(items)
            self._positions = None
            self._numbering = None
        if point.role is not None:
            self._role_holders[point.role] = pid

    def remove_point(self, point_id: str) -> tuple[Point, int]:
        """Remove a point; returns it and its former index (for undo)."""
        p = self.point(point_id)
        index = self.index_of(point_id)
        del self._points[point_id]
        self._numbering = None
        if p.role is not None:
            del self._role_holders[p.role]
        if self._positions is not None and index == len(self._points):  # the last one: the others keep theirs
            del self._positions[point_id]
        else:
            self._positions = None
        self.events.points_changed.emit("removed", point_id)
        return p, index

    def move_point(self, point_id: str, side: str, xy: XY | None) -> None:
        """Set (or clear, with ``None``) the pixel position of a point in one image."""
        if side not in SIDES:
            raise ProjectError("bad_side", f"side must be 'left' or 'right', got {side!r}")
        p = self.point(point_id)
        xy = validate_xy(xy, f"point {point_id} {side}")
        self._points[point_id] = replace(p, **{side: xy})
        self.events.points_changed.emit("moved", point_id)

    def rename_point(self, old_id: str, new_id: str) -> None:
        p = self.point(old_id)
        new_id = self.check_new_id(new_id, old_id)
        if new_id == old_id:
            return
        if new_id in self._points:
            raise ProjectError("duplicate_id", f"a point with id {new_id!r} exists already")
        if new_id in BASIC_ROLES and p.role is not None and p.role != new_id:
            raise ProjectError("role_name_id", f"point {old_id!r} is basic point {p.role}; it cannot be named {new_id!r}")
        self._points = {(new_id if k == old_id else k): (replace(p, id=new_id) if k == old_id else v)
                        for k, v in self._points.items()}
        self._numbering = None
        if p.role is not None:
            self._role_holders[p.role] = new_id
        if self._positions is not None:
            self._positions[new_id] = self._positions.pop(old_id)
        self.events.points_changed.emit("renamed", new_id)

    def set_role(self, point_id: str, role: str | None) -> None:
        """Assign a basic-point role (or ``None``); the role must be free."""
        p = self.point(point_id)
        if role is not None and role not in BASIC_ROLES:
            raise ProjectError("bad_role", f"role must be one of {', '.join(BASIC_ROLES)} or empty, got {role!r}")
        holder = self.basic_point(role) if role else None
        if holder is not None and holder.id != point_id:
            raise ProjectError("duplicate_role", f"basic point {role} is already point {holder.id!r}")
        self._check_role_free_of_ids(role, point_id)
        self._points[point_id] = replace(p, role=role)
        if p.role is not None:
            del self._role_holders[p.role]
        if role is not None:
            self._role_holders[role] = point_id
        self.events.points_changed.emit("role", point_id)

    def set_check(self, point_id: str, check: bool) -> None:
        p = self.point(point_id)
        self._points[point_id] = replace(p, check=bool(check))
        self.events.points_changed.emit("flags", point_id)

    def set_object_xyz(self, point_id: str, xyz: tuple[float, float, float] | None) -> None:
        p = self.point(point_id)
        self._points[point_id] = replace(p, object_xyz=validate_xyz(xyz, f"point {point_id}"))
        self.events.points_changed.emit("object", point_id)

    def replace_points(self, points: list[Point]) -> None:
        """Replace all points at once (import, load); validated as a whole before anything changes. O(n)."""
        trial = Project()
        for p in points:
            trial.add_point(p)
        self._points = trial._points
        self._reindex()
        self.events.points_changed.emit("reset", None)

    def set_image(self, side: str, path: Path | str | None) -> None:
        if side not in SIDES:
            raise ProjectError("bad_side", f"side must be 'left' or 'right', got {side!r}")
        self.images[side] = Path(path) if path is not None else None
        self.events.images_changed.emit(side)

    def set_setting(self, key: str, value: Any) -> None:
        self.settings[key] = copy.deepcopy(value)
        self.events.settings_changed.emit(key)

    def remove_setting(self, key: str) -> None:
        """Forget a setting (back to its default); emits only when it was set."""
        if key in self.settings:
            del self.settings[key]
            self.events.settings_changed.emit(key)
