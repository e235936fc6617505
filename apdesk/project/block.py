"""A block of photographs: N images, one set of object points, the pairs to be oriented.

A *block* generalises the stereo pair of :class:`apdesk.project.model.Project`:

* ``images`` — an ordered list of :class:`BlockImage` (an id unique in the block and a path);
* ``points`` — :class:`BlockPoint`: one id is one object point, measured in any number of images
  (``point.xy[image_id] = (x, y)``, pixels, :mod:`apdesk.core.conventions`); a role G0..G3 makes it one of the
  block's basic points;
* ``pairs`` — :class:`BlockPair`, the pairs to be oriented (``left``, ``right`` image ids), each with its own
  basic points: the block's basic points by default, ``pair.basic`` overriding a role (a point id, or ``None``
  for "this pair has no such basic point by default").

Each pair is an ordinary pair project: :func:`pair_project` builds the :class:`Project` of a pair — the points
measured in either of its images (and those measured in no image at all, as a pair project keeps them), with
the pair's roles, the block's settings overlaid by the pair's — and :func:`solve_pair` solves it by the chain
of :func:`apdesk.project.solve.solve_project`, so a pair of a block and the same pair as its own project
have one solution, and ``apdesk export`` of that project is the pair's export.

:func:`propose_pairs` proposes the pairs from the image order (neighbours) and from shared points.
:class:`PairLink` keeps a pair project that is being edited (the workspace's) and the block in step: every edit
of the pair project is written into the block. Qt-free.

Events (``block.events.<name>.connect(callback)``)
--------------------------------------------------
points_changed(kind, point_id)
    A point was added / removed / changed / renamed (``kind`` as in :class:`Project`; ``"reset"``: many).
pairs_changed(kind, key)
    A pair was added / removed / its basic points or settings changed (``key`` = ``(left, right)``).
images_changed(image_id)
    An image was added or its path changed.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping

import numpy as np

from apdesk.core.correlation import MIN_POINTS
from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.core.stereo import StereoSolution
from apdesk.project.model import (BASIC_ROLES, XY, Point, Project, ProjectError, Signal, validate_xy,
                                  validate_xyz)
from apdesk.project.solve import solve_project

__all__ = ["Block", "BlockImage", "BlockPoint", "BlockPair", "BlockEvents", "PairStatus", "PairLink",
           "BlockPairProject", "pair_project", "pair_roles", "solve_pair", "solve_block", "pair_status",
           "propose_pairs", "block_from_project", "PAIR_OK", "PAIR_NEEDS_POINTS", "PAIR_FAILED",
           "PAIR_NOT_SOLVED", "NEEDS_POINTS_CODES", "PairKey", "epipolar_lines_into", "pair_label", "status_text",
           "block_default_roles", "block_from_images", "pairs_of_image", "shared_points", "line_pair_keys"]

#: A pair's key: ``(left image id, right image id)``.
PairKey = tuple[str, str]

#: Pair states of :class:`PairStatus`.
PAIR_OK, PAIR_NEEDS_POINTS, PAIR_FAILED, PAIR_NOT_SOLVED = "ok", "needs points", "failed", "not solved"
#: Failures of the solve that more measuring mends (the pair "needs points"); any other failure is "failed".
NEEDS_POINTS_CODES = frozenset(("missing_basic_point", "too_few_points", "excluded_basic_point"))


@dataclass(frozen=True)
class BlockImage:
    """One photograph of a block.

    Attributes
    ----------
    id : str
        Unique in the block, non-empty (the key of ``BlockPoint.xy`` and of the pairs).
    path : Path or None
        Absolute (the file stores it relative to itself); ``None``: not set.
    extra : dict
        Keys this version does not know, kept verbatim.
    """

    id: str
    path: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    @property
    def name(self) -> str:
        """What the window and the reports call the image: its file name, else its id."""
        return self.path.name if self.path is not None else self.id


@dataclass(frozen=True)
class BlockPoint:
    """One object point of a block, measured in any number of images (immutable; edits replace it).

    Attributes
    ----------
    id : str
    role : str or None
        ``"G0"``..``"G3"``: one of the block's basic points (default of every pair).
    xy : dict image id -> (x, y)
        Pixel positions where the point is measured, in the block's image order.
    object_xyz, check, extra
        As :class:`apdesk.project.model.Point`.
    """

    id: str
    role: str | None = None
    xy: dict[str, XY] = field(default_factory=dict, hash=False)
    object_xyz: tuple[float, float, float] | None = None
    check: bool = False
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    def in_image(self, image_id: str) -> XY | None:
        return self.xy.get(image_id)


@dataclass(frozen=True)
class BlockPair:
    """A pair of a block to be oriented: ``left`` and ``right`` image ids.

    Attributes
    ----------
    basic : dict role -> point id or None
        Overrides of the block's basic points for this pair (``None``: no such basic point by default).
    settings : dict
        Settings of this pair over the block's (``axis_point`` belongs to a pair's basic points, for example).
    extra : dict
        Keys this version does not know, kept verbatim.
    """

    left: str
    right: str
    basic: dict[str, str | None] = field(default_factory=dict, hash=False)
    settings: dict[str, Any] = field(default_factory=dict, hash=False)
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    @property
    def key(self) -> PairKey:
        return (self.left, self.right)

    @property
    def is_plain(self) -> bool:
        """No overrides, settings or unknown keys: a pair a version-1 project can express."""
        return not self.basic and not self.settings and not self.extra


class BlockEvents:
    def __init__(self) -> None:
        self.points_changed = Signal()
        self.pairs_changed = Signal()
        self.images_changed = Signal()


@dataclass
class Block:
    """The document of a block of photographs (see the module docstring).

    ``format_version`` is the project-file version it was read from (1 for a pair project, 2 for a block;
    new blocks 2): :mod:`apdesk.io.project_file` saves a block read from version 1 as version 1 as long as
    it uses no block feature.
    """

    images: list[BlockImage] = field(default_factory=list)
    pairs: list[BlockPair] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    extra_sections: dict[str, Any] = field(default_factory=dict, repr=False)
    file_states: dict[Path, Any] = field(default_factory=dict, repr=False, compare=False)
    format_version: int = 2
    events: BlockEvents = field(default_factory=BlockEvents, repr=False, compare=False)
    _points: dict[str, BlockPoint] = field(default_factory=dict, repr=False)

    # ---- images ----------------------------------------------------------------------
    @property
    def image_ids(self) -> list[str]:
        return [image.id for image in self.images]

    def image(self, image_id: str) -> BlockImage:
        for image in self.images:
            if image.id == image_id:
                return image
        raise ProjectError("unknown_image", f"the block has no image {image_id!r}")

    def has_image(self, image_id: str) -> bool:
        return any(image.id == image_id for image in self.images)

    def add_image(self, image: BlockImage) -> BlockImage:
        image_id = str(image.id).strip()
        if not image_id:
            raise ProjectError("bad_image_id", "an image id must not be empty")
        if self.has_image(image_id):
            raise ProjectError("duplicate_image", f"the block has an image {image_id!r} already")
        image = replace(image, id=image_id, path=Path(image.path) if image.path is not None else None)
        self.images.append(image)
        self.events.images_changed.emit(image_id)
        return image

    def set_image_path(self, image_id: str, path: Path | str | None) -> None:
        index = self.image_ids.index(self.image(image_id).id)
        self.images[index] = replace(self.images[index], path=Path(path) if path is not None else None)
        self.events.images_changed.emit(image_id)

    # ---- points ----------------------------------------------------------------------
    @property
    def points(self) -> list[BlockPoint]:
        return list(self._points.values())

    def __iter__(self) -> Iterator[BlockPoint]:
        return iter(list(self._points.values()))

    def __len__(self) -> int:
        return len(self._points)

    def __contains__(self, point_id: object) -> bool:
        return point_id in self._points

    def point(self, point_id: str) -> BlockPoint:
        try:
            return self._points[point_id]
        except KeyError:
            raise ProjectError("unknown_point", f"the block has no point {point_id!r}") from None

    def basic_point(self, role: str) -> BlockPoint | None:
        """The block's point holding ``role`` (G0..G3), or ``None``."""
        for p in self._points.values():
            if p.role == role:
                return p
        return None

    def points_in(self, image_id: str) -> list[BlockPoint]:
        """The points measured in one image, in block order."""
        return [p for p in self._points.values() if image_id in p.xy]

    def images_of(self, point_id: str) -> list[str]:
        """The images a point is measured in, in the block's image order."""
        xy = self.point(point_id).xy
        return [i for i in self.image_ids if i in xy]

    def _checked(self, point: BlockPoint) -> BlockPoint:
        pid = str(point.id).strip()
        if not pid:
            raise ProjectError("bad_id", "a point id must not be empty or only spaces")
        if point.role is not None and point.role not in BASIC_ROLES:
            raise ProjectError("bad_role", f"role must be one of {', '.join(BASIC_ROLES)} or empty, "
                                           f"got {point.role!r}")
        known = set(self.image_ids)
        xy: dict[str, XY] = {}
        for image_id, value in point.xy.items():
            if image_id not in known:
                raise ProjectError("unknown_image", f"point {pid}: the block has no image {image_id!r}")
            checked = validate_xy(value, f"point {pid} in image {image_id}")
            if checked is not None:
                xy[image_id] = checked
        order = {i: k for k, i in enumerate(self.image_ids)}
        xy = dict(sorted(xy.items(), key=lambda item: order[item[0]]))
        return replace(point, id=pid, xy=xy, object_xyz=validate_xyz(point.object_xyz, f"point {pid}"),
                       check=bool(point.check))

    def add_point(self, point: BlockPoint) -> BlockPoint:
        point = self._checked(point)
        if point.id in self._points:
            raise ProjectError("duplicate_id", f"a point with id {point.id!r} exists already")
        if point.role is not None and self.basic_point(point.role) is not None:
            raise ProjectError("duplicate_role", f"basic point {point.role} is already assigned")
        self._points[point.id] = point
        self.events.points_changed.emit("added", point.id)
        return point

    def replace_point(self, point: BlockPoint, kind: str = "moved") -> BlockPoint:
        """Put ``point`` in place of the block's point with its id (role, positions, flags may all change)."""
        old = self.point(point.id)
        point = self._checked(point)
        holder = self.basic_point(point.role) if point.role else None
        if holder is not None and holder.id != point.id:
            raise ProjectError("duplicate_role", f"basic point {point.role} is already point {holder.id!r}")
        if point != old:
            self._points[point.id] = point
            self.events.points_changed.emit(kind, point.id)
        return point

    def set_measurement(self, point_id: str, image_id: str, xy: XY | None) -> None:
        """Measure (or clear, with ``None``) a point in one image."""
        p = self.point(point_id)
        positions = dict(p.xy)
        if xy is None:
            positions.pop(image_id, None)
        else:
            positions[image_id] = xy
        self.replace_point(replace(p, xy=positions))

    def remove_point(self, point_id: str) -> BlockPoint:
        p = self.point(point_id)
        del self._points[point_id]
        self.pairs = [replace(pair, basic={r: (None if v == point_id else v) for r, v in pair.basic.items()})
                      if point_id in pair.basic.values() else pair for pair in self.pairs]
        self.events.points_changed.emit("removed", point_id)
        return p

    def rename_point(self, old_id: str, new_id: str) -> None:
        """Rename a point everywhere in the block (its measurements and the pairs' basic points)."""
        p = self.point(old_id)
        new_id = str(new_id).strip()
        if new_id == old_id:
            return
        if not new_id:
            raise ProjectError("bad_id", "a point id must not be empty or only spaces")
        if new_id in self._points:
            raise ProjectError("duplicate_id", f"a point with id {new_id!r} exists already in the block")
        self._points = {(new_id if k == old_id else k): (replace(p, id=new_id) if k == old_id else v)
                        for k, v in self._points.items()}
        self.pairs = [replace(pair, basic={r: (new_id if v == old_id else v) for r, v in pair.basic.items()})
                      for pair in self.pairs]
        self.events.points_changed.emit("renamed", new_id)

    def next_id(self) -> str:
        """A fresh id continuing the operator's numbering over the whole block (:meth:`Project.next_id`'s rule)."""
        return Project(_points={pid: Point(pid) for pid in self._points}).next_id()

    # ---- pairs -----------------------------------------------------------------------
    @property
    def pair_keys(self) -> list[PairKey]:
        return [pair.key for pair in self.pairs]

    def pair(self, key: PairKey) -> BlockPair:
        for pair in self.pairs:
            if pair.key == tuple(key):
                return pair
        raise ProjectError("unknown_pair", f"the block has no pair {key[0]} – {key[1]}")

    def pair_or_default(self, key: PairKey) -> BlockPair:
        """The block's pair ``key``, or for two images the block does not orient (yet) a plain pair of them."""
        key = (str(key[0]), str(key[1]))
        for pair in self.pairs:
            if pair.key == key:
                return pair
        for image_id in key:
            self.image(image_id)
        if key[0] == key[1]:
            raise ProjectError("bad_pair", f"a pair needs two different images, got {key[0]!r} twice")
        return BlockPair(*key)

    def has_pair(self, key: PairKey) -> bool:
        return any(pair.key == tuple(key) for pair in self.pairs)

    def add_pair(self, pair: BlockPair | PairKey, index: int | None = None) -> BlockPair:
        """Add a pair to be oriented (``(left, right)`` or a :class:`BlockPair`)."""
        if not isinstance(pair, BlockPair):
            pair = BlockPair(str(pair[0]), str(pair[1]))
        for image_id in pair.key:
            self.image(image_id)
        if pair.left == pair.right:
            raise ProjectError("bad_pair", f"a pair needs two different images, got {pair.left!r} twice")
        if self.has_pair(pair.key) or self.has_pair((pair.right, pair.left)):
            raise ProjectError("duplicate_pair", f"the block orients {pair.left} – {pair.right} already")
        for role, pid in pair.basic.items():
            if role not in BASIC_ROLES:
                raise ProjectError("bad_role", f"pair {pair.left} – {pair.right}: {role!r} is not a basic point")
            if pid is not None and pid not in self._points:
                raise ProjectError("unknown_point", f"pair {pair.left} – {pair.right}: basic point {role} is "
                                                    f"point {pid!r}, which the block does not hold")
        if index is None:
            self.pairs.append(pair)
        else:
            self.pairs.insert(index, pair)
        self.events.pairs_changed.emit("added", pair.key)
        return pair

    def remove_pair(self, key: PairKey) -> tuple[BlockPair, int]:
        pair = self.pair(key)
        index = self.pairs.index(pair)
        del self.pairs[index]
        self.events.pairs_changed.emit("removed", pair.key)
        return pair, index

    def replace_pair(self, pair: BlockPair) -> None:
        """Put ``pair`` (same key) in place of the block's (its basic points or settings changed)."""
        index = self.pairs.index(self.pair(pair.key))
        if self.pairs[index] != pair:
            self.pairs[index] = pair
            self.events.pairs_changed.emit("changed", pair.key)

    def set_setting(self, key: str, value: Any) -> None:
        self.settings[key] = copy.deepcopy(value)

    # ---- what a version-1 file can hold ------------------------------------------------
    def uses_block_features(self) -> bool:
        """Anything a version-1 (pair) project cannot hold: other than two images oriented as one plain pair."""
        if len(self.images) != 2 or any(image.extra for image in self.images):
            return True
        if len(self.pairs) != 1 or not self.pairs[0].is_plain or self.pairs[0].key != tuple(self.image_ids):
            return True
        return False


def block_from_project(project: Project, image_ids: tuple[str, str] = ("left", "right")) -> Block:
    """The block of a pair project: its two images (ids ``image_ids``) oriented as one pair, its points.

    :func:`pair_project` of the result's pair gives the project back (points, roles, settings, sections).
    """
    block = Block(format_version=1, path=project.path)
    left_id, right_id = image_ids
    block.images = [BlockImage(left_id, project.images.get("left")), BlockImage(right_id, project.images.get("right"))]
    block.pairs = [BlockPair(left_id, right_id)]
    block.settings = copy.deepcopy(project.settings)
    block.extra_sections = copy.deepcopy(project.extra_sections)
    block.file_states = dict(project.file_states)
    for p in project.points:
        xy = {}
        if p.left is not None:
            xy[left_id] = p.left
        if p.right is not None:
            xy[right_id] = p.right
        block._points[p.id] = BlockPoint(p.id, p.role, xy, p.object_xyz, p.check, dict(p.extra))
    return block


# ---- the pairs as pair projects ---------------------------------------------------------------------
def _in_pair(point: BlockPoint, key: PairKey) -> bool:
    """A point belongs to a pair's project when measured in one of its images, or in no image at all."""
    return not point.xy or key[0] in point.xy or key[1] in point.xy


def pair_roles(block: Block, key: PairKey) -> dict[str, str]:
    """``role -> point id``: the basic points of a pair.

    ``pair.basic`` first (a point id, or ``None``: none); else the block's basic point of the role when it belongs
    to the pair (measured in one of its images; the solve needs it in both, a pair still short of it "needs
    points"). A point given a role by the pair loses its block role there. Two images the block does not orient as
    a pair have the block's basic points.
    """
    pair = block.pair_or_default(key)
    roles = block_default_roles(block, key)
    for role, pid in pair.basic.items():
        if pid is None:
            roles.pop(role, None)
        else:
            roles[role] = pid
    overridden = {pid for role, pid in pair.basic.items() if pid is not None}
    return {role: pid for role, pid in roles.items() if role in pair.basic or pid not in overridden}


def block_default_roles(block: Block, key: PairKey) -> dict[str, str]:
    """``role -> point id``: the block's basic points that belong to the pair's project (no override)."""
    roles = {}
    for role in BASIC_ROLES:
        holder = block.basic_point(role)
        if holder is not None and _in_pair(holder, key):
            roles[role] = holder.id
    return roles


def _fill_pair_project(project: Project, block: Block, key: PairKey) -> Project:
    pair = block.pair_or_default(key)
    left, right = key
    role_of = {pid: role for role, pid in pair_roles(block, key).items()}
    points = [Point(p.id, role=role_of.get(p.id), left=p.xy.get(left), right=p.xy.get(right),
                    object_xyz=p.object_xyz, check=p.check, extra=copy.deepcopy(p.extra))
              for p in block if _in_pair(p, key)]
    for p in points:
        project.add_point(p)
    project.images = {"left": block.image(left).path, "right": block.image(right).path}
    project.settings = copy.deepcopy({**block.settings, **pair.settings})
    project.extra_sections = copy.deepcopy(block.extra_sections)
    project.path = block.path
    return project


def pair_project(block: Block, key: PairKey) -> Project:
    """The ordinary pair :class:`Project` of one pair of the block.

    Images ``left`` / ``right`` of the pair; every point measured in one of the two images (or in none of the
    block's), in block order, with its positions in the two images, the pair's basic points
    (:func:`pair_roles`), object coordinates, check flag and unknown keys; the block's settings overlaid by the
    pair's; ``path`` the block's file (so an export guards it as an input). Exporting it is exactly
    ``apdesk export`` of the same pair saved as its own project. Independent of the block (copies). Any two
    images of the block make a pair project (one the block does not list has the block's basic points).

    Raises
    ------
    ProjectError
        ``unknown_image``, ``bad_pair`` (one image twice); or what :class:`Project` refuses (e.g. ``role_name_id``:
        a point named ``G1`` while another point is the pair's G1) — :mod:`apdesk.io.project_file` checks every
        pair on load.
    """
    return _fill_pair_project(Project(), block, key)


def solve_pair(block: Block, key: PairKey, **options: Any) -> StereoSolution:
    """The solution of one pair: :func:`apdesk.project.solve.solve_project` of :func:`pair_project`.

    ``options``: those of ``solve_project`` (``full_diagnosis``, ``method``, ``estimator``, ...).
    """
    return solve_project(pair_project(block, key), **options)


def solve_block(block: Block, **options: Any) -> dict[PairKey, StereoSolution]:
    """Every pair's solution, in the block's pair order (:func:`solve_pair`)."""
    return {key: solve_pair(block, key, **options) for key in block.pair_keys}


@dataclass(frozen=True)
class PairStatus:
    """What the block overview says of one pair.

    Attributes
    ----------
    key : (left, right)
    points : int
        Points measured in both images that enter the solve (check points do not).
    state : str
        ``"ok"``, ``"needs points"`` (too few points, a basic point missing), ``"failed"`` (any other refusal:
        a degenerate configuration, coplanar basic points, ...) or ``"not solved"``.
    rms_px, sigma0_px : float or None
        The epipolar rms of the used points and σ₀ of the estimate (pixels).
    code, message : str
        Why it is not ok ("" when it is).
    """

    key: PairKey
    points: int
    state: str
    rms_px: float | None = None
    sigma0_px: float | None = None
    code: str = ""
    message: str = ""

    def __bool__(self) -> bool:
        return self.state == PAIR_OK


def _finite_or_none(value: Any) -> float | None:
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


def pair_status(block: Block, key: PairKey, solution: Any) -> PairStatus:
    """The :class:`PairStatus` of a pair and its solution (``None``: not solved yet)."""
    left, right = key
    used = sum(1 for p in block if left in p.xy and right in p.xy and not p.check)
    if solution is None:
        return PairStatus(key, used, PAIR_NOT_SOLVED)
    if not solution:
        state = PAIR_NEEDS_POINTS if solution.error_code in NEEDS_POINTS_CODES else PAIR_FAILED
        return PairStatus(key, used, state, _finite_or_none(solution.rms_epipolar_px), None,
                          solution.error_code, solution.error_message)
    estimate = getattr(solution, "estimate", None)
    return PairStatus(key, used, PAIR_OK, _finite_or_none(solution.rms_epipolar_px),
                      _finite_or_none(getattr(estimate, "sigma0_px", None)))


def propose_pairs(block: Block, min_shared: int = MIN_POINTS) -> list[PairKey]:
    """Pairs to orient: the neighbours in the image order, then every other pair of images sharing points.

    Parameters
    ----------
    block : Block
    min_shared : int
        Points two non-neighbouring images must share (measured in both) to be proposed; default the least a
        solve needs (:data:`apdesk.core.correlation.MIN_POINTS`).

    Returns
    -------
    list of (left, right)
        Image ids, the earlier image of the block left; neighbours first (in order), then the others by the
        number of shared points, most first. Pairs the block orients already are included (a proposal is the
        whole list, to be edited).
    """
    ids = block.image_ids
    proposal: list[PairKey] = [(a, b) for a, b in zip(ids, ids[1:])]
    shared: dict[PairKey, int] = {}
    for p in block:
        measured = [i for i in ids if i in p.xy]
        for a, b in itertools.combinations(measured, 2):
            shared[(a, b)] = shared.get((a, b), 0) + 1
    others = [(n, ids.index(k[0]), ids.index(k[1]), k) for k, n in shared.items()
              if n >= min_shared and k not in proposal]
    proposal += [k for _n, _a, _b, k in sorted(others, key=lambda t: (-t[0], t[1], t[2]))]
    return proposal


# ---- a pair project being edited ------------------------------------------------------------------
class BlockPairProject(Project):
    """The pair project the workspace edits: a :class:`Project` whose new ids are unique in the whole block.

    New ids continue the block's numbering (:meth:`Block.next_id`), and renaming a point to an id another point
    of the block holds is refused, so an edit of the pair never collides with a point of the other images. Adding
    a point under the id of a block point measured in other images only (the undo of a removal, an imported CSV)
    measures that object point in the pair's images.
    """

    def __init__(self, block: Block, key: PairKey) -> None:
        super().__init__()
        self.block = block
        self.pair_key = tuple(key)
        _fill_pair_project(self, block, key)

    def next_id(self) -> str:
        return self.block.next_id()

    def check_new_id(self, new_id: str, point_id: str | None = None) -> str:
        text = super().check_new_id(new_id, point_id)
        renaming = point_id is not None and text != point_id
        if renaming and text not in self and text in self.block:
            images = ", ".join(self.block.image(i).name for i in self.block.images_of(text))
            raise ProjectError("duplicate_id", f"point {text!r} exists already in the block "
                                               f"(measured in {images or 'no image'}); choose another id")
        return text


class PairLink:
    """Writes every edit of a pair project into its block (the workspace edits a pair, the block follows).

    Parameters
    ----------
    block : Block
    project : BlockPairProject
        The pair project of ``project.pair_key``; its ``points_changed`` and ``settings_changed`` events are
        followed until :meth:`close`.

    Notes
    -----
    A point's positions in the pair's two images, role, object coordinates, check flag and unknown keys come from
    the pair project; its positions in the other images stay. A point removed from the pair loses its
    measurements in the pair's images and leaves the block when it is measured nowhere else. A role set in the
    pair becomes the block's basic point when the block has none of it yet, else the pair's own
    (``pair.basic``); the same for removing one.
    """

    def __init__(self, block: Block, project: BlockPairProject) -> None:
        self.block = block
        self.project = project
        self.key: PairKey = tuple(project.pair_key)  # type: ignore[assignment]
        project.events.points_changed.connect(self._on_points_changed)
        project.events.settings_changed.connect(self._on_settings_changed)
        project.events.images_changed.connect(self._on_images_changed)

    def close(self) -> None:
        self.project.events.points_changed.disconnect(self._on_points_changed)
        self.project.events.settings_changed.disconnect(self._on_settings_changed)
        self.project.events.images_changed.disconnect(self._on_images_changed)

    def _on_images_changed(self, side: str) -> None:
        image_id = self.key[0] if side == "left" else self.key[1]
        self.block.set_image_path(image_id, self.project.images.get(side))

    def _store_pair(self, pair: BlockPair) -> None:
        """Keep the pair's own basic points or settings: a pair the block did not list becomes one of its pairs."""
        if self.block.has_pair(pair.key):
            self.block.replace_pair(pair)
        elif not pair.is_plain:
            self.block.add_pair(pair)

    # ---- points ----------------------------------------------------------------------
    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        if kind == "renamed":
            old = next((pid for pid in self.block._points if pid not in self.project and
                        _in_pair(self.block.point(pid), self.key)), None)
            if old is not None and point_id is not None:
                self.block.rename_point(old, point_id)
        elif kind == "removed" and point_id is not None:
            self._remove(point_id)
        elif kind == "reset" or point_id is None:
            for pid in [p.id for p in self.block if _in_pair(p, self.key) and p.id not in self.project]:
                self._remove(pid)
            for p in self.project.points:
                self._write(p)
        else:
            self._write(self.project.point(point_id))
        self._sync_roles()

    def _write(self, p: Point) -> None:
        left, right = self.key
        block_point = self.block._points.get(p.id)
        xy = dict(block_point.xy) if block_point is not None else {}
        for image_id, value in ((left, p.left), (right, p.right)):
            if value is None:
                xy.pop(image_id, None)
            else:
                xy[image_id] = value
        if block_point is None:
            role = p.role if p.role is not None and self.block.basic_point(p.role) is None else None
            self.block.add_point(BlockPoint(p.id, role, xy, p.object_xyz, p.check, dict(p.extra)))
        else:
            self.block.replace_point(replace(block_point, xy=xy, object_xyz=p.object_xyz, check=p.check,
                                             extra=dict(p.extra)))

    def _remove(self, point_id: str) -> None:
        block_point = self.block._points.get(point_id)
        if block_point is None:
            return
        xy = {i: v for i, v in block_point.xy.items() if i not in self.key}
        if xy:
            self.block.replace_point(replace(block_point, xy=xy))
        else:
            self.block.remove_point(point_id)

    def _sync_roles(self) -> None:
        """The pair's basic points as the pair project has them: block roles where free, else ``pair.basic``."""
        pair = self.block.pair_or_default(self.key)
        for role in BASIC_ROLES:
            holder = self.project.basic_point(role)
            wanted = holder.id if holder is not None else None
            block_holder = self.block.basic_point(role)
            if wanted is not None and block_holder is None and self.block.point(wanted).role is None:
                self.block.replace_point(replace(self.block.point(wanted), role=role), kind="role")
        defaults = block_default_roles(self.block, self.key)
        basic: dict[str, str | None] = {}
        for role in BASIC_ROLES:
            holder = self.project.basic_point(role)
            wanted = holder.id if holder is not None else None
            if defaults.get(role) != wanted:
                basic[role] = wanted
        if basic != pair.basic:
            self._store_pair(replace(pair, basic=basic))

    def _on_settings_changed(self, key: str) -> None:
        pair = self.block.pair_or_default(self.key)
        settings = {k: copy.deepcopy(v) for k, v in self.project.settings.items() if self.block.settings.get(k) != v}
        if settings != pair.settings:
            self._store_pair(replace(pair, settings=settings))


def pairs_of_image(block: Block, image_id: str) -> list[PairKey]:
    """The pairs of the block with ``image_id`` in them, in pair order."""
    return [key for key in block.pair_keys if image_id in key]


def shared_points(block: Block, a: str, b: str, include_check: bool = False) -> list[BlockPoint]:
    """The points measured in both images ``a`` and ``b``."""
    return [p for p in block if a in p.xy and b in p.xy and (include_check or not p.check)]


def unique_image_id(existing: Iterable[str], stem: str) -> str:
    """An image id from a file stem, made unique among ``existing`` by a suffix ``-2``, ``-3``, ..."""
    taken = set(existing)
    base = stem.strip() or "image"
    candidate, n = base, 1
    while candidate in taken:
        n += 1
        candidate = f"{base}-{n}"
    return candidate


def block_from_images(paths: Iterable[Path], propose: bool = True) -> Block:
    """A new block of photographs (ids from the file names), the neighbours proposed as pairs."""
    block = Block()
    for path in paths:
        block.add_image(BlockImage(unique_image_id(block.image_ids, Path(path).stem), Path(path).absolute()))
    if propose:
        for key in propose_pairs(block):
            block.add_pair(key)
    return block


def positions_in(block: Block, point_id: str, image_ids: Mapping[str, Any] | Iterable[str]) -> dict[str, XY]:
    """Where a point is measured among ``image_ids``."""
    p = block.point(point_id)
    return {i: p.xy[i] for i in image_ids if i in p.xy}


def pair_label(block: Block, key: PairKey) -> str:
    """``"001.jpg – 002.jpg"``: a pair by its images' names (what the overview and ``apdesk solve`` print)."""
    return f"{block.image(key[0]).name} – {block.image(key[1]).name}"


def status_text(status: PairStatus, unicode: bool = True) -> str:
    """One line of a pair's status: ``"ok, 53 points, rms 0.012 px, σ₀ 0.010 px"`` or why it is not ok."""
    sigma = "σ₀" if unicode else "sigma0"
    parts = [status.state, f"{status.points} point{'' if status.points == 1 else 's'}"]
    if status.rms_px is not None:
        parts.append(f"rms {status.rms_px:.3f} px")
    if status.sigma0_px is not None:
        parts.append(f"{sigma} {status.sigma0_px:.3f} px")
    if status.code:
        parts.append(f"{status.code}: {status.message}")
    return ", ".join(parts)


def line_pair_keys(block: Block, point_id: str, image_id: str, skip: Iterable[str] = ()) -> list[PairKey]:
    """The keys :func:`epipolar_lines_into` asks ``solution_of`` for (the block's order of a listed pair)."""
    skipped = set(skip) | {image_id}
    return [(image_id, source) if block.has_pair((image_id, source)) else (source, image_id)
            for source in block.point(point_id).xy if source not in skipped]


def epipolar_lines_into(block: Block, point_id: str, image_id: str, solution_of: Callable[[PairKey], Any],
                        skip: Iterable[str] = ()) -> list[tuple[str, tuple[float, float, float]]]:
    """The epipolar lines in image ``image_id`` of a point measured in other images of the block.

    Parameters
    ----------
    block : Block
    point_id : str
    image_id : str
        The image the lines are drawn in (the point may or may not be measured there).
    solution_of : callable (left, right) -> solution
        The solution of any two images (the workspace's cache; :func:`solve_pair`). Either order is asked for
        as the block lists it, else ``(source, image_id)``.
    skip : iterable of str
        Source images to leave out (the other pane's, whose line the pair's own overlay draws).

    Returns
    -------
    list of (source image id, (a, b, c))
        ``a x + b y + c = 0`` in pixels of ``image_id`` (:func:`apdesk.core.epipoles.epipolar_line_pixels` with the
        pair's F, ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``), in block image order; pairs not solved give no line.
    """
    point = block.point(point_id)
    lines = []
    for key in line_pair_keys(block, point_id, image_id, skip):
        listed = key[0] == image_id
        source = key[1] if listed else key[0]
        xy = point.xy[source]
        solution = solution_of(key)
        F = getattr(solution, "F", None) if solution else None
        if F is None or not np.all(np.isfinite(F)):
            continue
        a, b, c = (float(v) for v in epipolar_line_pixels(np.asarray(F, float), xy, "right" if listed else "left"))
        if a != 0.0 or b != 0.0:
            lines.append((source, (a, b, c)))
    return lines
