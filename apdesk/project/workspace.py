"""The solved workspace: a project, its current solution and what every view derives from it.

State that more than one view needs lives here, not in a widget (napari keeps its layer
state out of Qt the same way): the window, the points table, the results panel, the export
dialog, the single-photograph window and the command line all read one :class:`Workspace`.
No Qt: the solve may run in a Qt worker thread, but its result is handed to
:meth:`Workspace.set_solution`, which derives the diagnostics once and tells the views.

Events (``workspace.events.<name>.connect(callback)``, :class:`apdesk.project.model.Signal`)
-----------------------------------------------------------------------------------------
project_changed(project)
    Another document (File ▸ New / Open); the solution, pair and selection are reset.
solution_changed(solution)
    A new solution and its diagnostics (:attr:`Workspace.misclick`, :attr:`Workspace.findings`).
pending_changed(old, new)
    The half-made pair changed (:class:`PendingPair` or ``None`` each).
selection_changed(old_id, new_id)
    The selected point changed (ids or ``None``); follows renames and deletions.
block_changed(block)
    Another block (a :class:`~apdesk.project.block.Block`) or ``None``: the project is one pair of a block, or not.
pair_changed(key)
    Another pair of the block shown (``(left, right)`` image ids).
pair_solutions_changed()
    A pair's solution may have changed (an edit of the block): :meth:`Workspace.pair_solution` solves it anew.

Block mode
----------
When the project is a :class:`~apdesk.project.block.BlockPairProject` (a pair of a block), :attr:`Workspace.block`
is its block, every edit of the project goes into the block (:class:`~apdesk.project.block.PairLink`), and the
workspace holds the solution of every pair (:meth:`Workspace.pair_solution`, solved by
:func:`~apdesk.project.block.solve_pair` when first asked after an edit that touches it; what ``apdesk solve BLOCK``
prints).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Any

from apdesk.core.correlation import MIN_POINTS
from apdesk.core.stereo import StereoSolution
from apdesk.project.block import (Block, BlockPairProject, PairKey, PairLink, PairStatus, epipolar_lines_into,
                                  line_pair_keys, pair_project, pair_status, solve_pair)
from apdesk.project.diagnostics import STATUS_NOT_CHECKED, MisclickCheck, misclick_check, misclick_check_of_points
from apdesk.project.model import Point, Project, Signal
from apdesk.project.solve import solve_project, solve_with_settings

__all__ = ["Workspace", "WorkspaceEvents", "PendingPair", "Finding", "MIN_POINTS", "other_side", "SolveJob"]

#: The mis-click check of "nothing solved".
UNCHECKED = MisclickCheck(STATUS_NOT_CHECKED, reason="the pair is not solved")


def other_side(side: str) -> str:
    """``"right"`` for ``"left"`` and the other way round."""
    return "right" if side == "left" else "left"


@dataclass(frozen=True)
class PendingPair:
    """A half-made homologous pair: measured on ``side`` only, not in the project yet.

    Attributes
    ----------
    side : {"left", "right"}
        Where the first click was.
    xy : (x, y)
        The first click, pixels.
    point_id : str
        The id the point will get (``Project.next_id()`` when it was begun).
    role : str or None
        ``"G0"``..``"G3"`` when it is a basic point of the guided start.
    """

    side: str
    xy: tuple[float, float]
    point_id: str
    role: str | None

    @property
    def other(self) -> str:
        """The side the partner click is expected on."""
        return other_side(self.side)

    @property
    def name(self) -> str:
        """The role of a basic point, else the id."""
        return self.role or self.point_id

    def point_with(self, partner: tuple[float, float]) -> Point:
        """The complete point once ``partner`` is measured on the other side."""
        left, right = (self.xy, partner) if self.side == "left" else (partner, self.xy)
        return Point(self.point_id, role=self.role, left=left, right=right)


@dataclass(frozen=True)
class Finding:
    """A configuration finding of the solve's diagnosis (critical surface, weak geometry, ...).

    ``severity`` is ``"critical"`` (no orientation can be trusted) or ``"weak"``.
    """

    severity: str
    code: str
    message: str


def findings_of(solution: Any) -> tuple[Finding, ...]:
    """The diagnosis issues of a solution as :class:`Finding` (empty when there are none)."""
    diagnosis = getattr(solution, "diagnosis", None)
    issues = getattr(diagnosis, "issues", None) or ()
    return tuple(Finding(str(getattr(i, "severity", "")), str(getattr(i, "code", "")),
                         str(getattr(i, "message", "") or getattr(i, "code", ""))) for i in issues)


class WorkspaceEvents:
    def __init__(self) -> None:
        self.project_changed = Signal()
        self.solution_changed = Signal()
        self.pending_changed = Signal()
        self.selection_changed = Signal()
        self.block_changed = Signal()
        self.pair_changed = Signal()
        self.pair_solutions_changed = Signal()


class Workspace:
    """A project with its current solution, diagnostics, half-made pair and selection.

    Parameters
    ----------
    project : Project, optional
        The document (default: an empty one).

    Attributes
    ----------
    project : Project
    solution : StereoSolution or None
        The solution of the project's points as last set (``None``: not solved yet). It may
        lag behind an edit while a worker solve runs.
    solve_ms : float
        How long that solve took, milliseconds.
    misclick : MisclickCheck
        The mis-click check of (project, solution), :func:`apdesk.project.diagnostics.misclick_check`.
    findings : tuple of Finding
        The solve's configuration findings (critical / weak).
    pending : PendingPair or None
    selected_id : str or None
    """

    def __init__(self, project: Project | None = None) -> None:
        self.events = WorkspaceEvents()
        self.project = Project() if project is None else project
        self.solution: Any = None
        self.solve_ms = 0.0
        self.misclick: MisclickCheck = UNCHECKED
        self.findings: tuple[Finding, ...] = ()
        self._suspicious: frozenset[str] = frozenset()
        self._refit: dict[str, float] = {}
        self.pending: PendingPair | None = None
        self.selected_id: str | None = None
        self._next_id: str | None = None
        self._used_count: int | None = None
        self.block: Block | None = None
        self.pair_key: PairKey | None = None
        self._link: PairLink | None = None
        self._pair_solutions: dict[PairKey, Any] = {}
        #: Invalidations so far: of all pairs (epoch) and of each pair (generation); a solve made before one is stale.
        self._pair_epoch = 0
        self._pair_generation: dict[PairKey, int] = {}
        self.project.events.points_changed.connect(self._on_points_changed)

    # ---- the document ---------------------------------------------------------------
    def set_project(self, project: Project) -> None:
        """Another document: solution, diagnostics, pair and selection start empty."""
        self.project.events.points_changed.disconnect(self._on_points_changed)
        self.project = project
        project.events.points_changed.connect(self._on_points_changed)
        self.pending = None
        self.selected_id = None
        self._next_id = None
        self._used_count = None
        self._set_solution_silently(None, 0.0)
        key_before = self.pair_key
        block_before = self._follow_block(project)
        if block_before is not self.block:
            self.events.block_changed.emit(self.block)
        self.events.project_changed.emit(project)
        if self.block is not None and (self.pair_key != key_before or block_before is not self.block):
            self.events.pair_changed.emit(self.pair_key)

    def next_id(self) -> str:
        """:meth:`Project.next_id`, computed once per edit (the banner and the next click both ask)."""
        if self._next_id is None:
            self._next_id = self.project.next_id()
        return self._next_id

    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        self._next_id = None
        self._used_count = None
        if self.selected_id is not None and self.selected_id not in self.project:
            self.select(point_id if kind == "renamed" else None)

    # ---- the solution ---------------------------------------------------------------
    def solve(self) -> Any:
        """Solve the project now (in this thread) and set the result; returns it."""
        t0 = time.perf_counter()
        solution = solve_project(self.project)
        self.set_solution(solution, (time.perf_counter() - t0) * 1e3)
        return solution

    def set_solution(self, solution: Any, solve_ms: float = 0.0, misclick: MisclickCheck | None = None) -> None:
        """Set the solution of the current points and derive its diagnostics (once, for every view).

        ``misclick``: the mis-click check already computed with the solve (:class:`SolveJob`, in
        a worker); by default it is computed here.
        """
        self._set_solution_silently(solution, solve_ms, misclick)
        self.events.solution_changed.emit(solution)

    def _set_solution_silently(self, solution: Any, solve_ms: float, misclick: MisclickCheck | None = None) -> None:
        self.solution = solution
        self.solve_ms = float(solve_ms)
        solved = solution is not None and bool(solution) and isinstance(solution, StereoSolution)
        if misclick is None:
            misclick = misclick_check(self.project, solution) if solved else UNCHECKED
        self.misclick = misclick if solved else UNCHECKED
        self._suspicious = frozenset(self.misclick.suspicious_ids)
        self._refit = dict(self.misclick.refit_residuals)
        self.findings = findings_of(solution)

    @property
    def solved(self) -> bool:
        return self.solution is not None and bool(self.solution)

    def suspicious_points(self) -> list[tuple[str, float]]:
        """The points the mis-click check flags, ``(id, re-fitted residual px)``, worst first."""
        return [(p.id, p.residual_px) for p in self.misclick.suspicious] if self.solved else []

    def is_suspicious(self, point_id: str) -> bool:
        return point_id in self._suspicious

    def refit_residual(self, point_id: str) -> float | None:
        """The residual the mis-click check judged for one point, pixels (``None`` when not judged)."""
        return self._refit.get(point_id) if self.solved else None

    @property
    def misclick_note(self) -> str:
        """Why the mis-click check did not run ("" when it ran or nothing is solved)."""
        return self.misclick.reason if self.solved and not self.misclick else ""

    def used_point_count(self) -> int:
        """Points measured in both images that enter the solve (check points do not); counted once per edit."""
        if self._used_count is None:
            self._used_count = sum(1 for p in self.project if p.is_paired and not p.check)
        return self._used_count

    def critical_findings(self) -> list[str]:
        return [f.message for f in self.findings if f.severity == "critical" and f.message]

    # ---- measuring ------------------------------------------------------------------
    def set_pending(self, pending: PendingPair | None) -> None:
        """Begin, re-place or forget (``None``) the half-made pair."""
        old, self.pending = self.pending, pending
        if old != pending:
            self.events.pending_changed.emit(old, pending)

    def select(self, point_id: str | None) -> None:
        """Select a point (an id the project does not hold selects nothing)."""
        if point_id is not None and point_id not in self.project:
            point_id = None
        old, self.selected_id = self.selected_id, point_id
        if old != point_id:
            self.events.selection_changed.emit(old, point_id)

    def selected_point(self) -> Point | None:
        return self.project.point(self.selected_id) if self.selected_id in self.project else None

    # ---- a block ----------------------------------------------------------------------
    def _follow_block(self, project: Project) -> Block | None:
        """Enter, keep or leave block mode for a new project; returns the block before."""
        before = self.block
        if self._link is not None:
            self._link.close()
            self._link = None
        block = project.block if isinstance(project, BlockPairProject) else None
        if block is not before:
            if before is not None:
                before.events.points_changed.disconnect(self._on_block_points_changed)
                before.events.pairs_changed.disconnect(self._on_block_pairs_changed)
            if block is not None:
                block.events.points_changed.connect(self._on_block_points_changed)
                block.events.pairs_changed.connect(self._on_block_pairs_changed)
            self.block = block
            self._invalidate_pairs(None)
        if isinstance(project, BlockPairProject):
            self._link = PairLink(project.block, project)
            self.pair_key = project.pair_key
        else:
            self.pair_key = None
        return before

    @property
    def image_ids(self) -> tuple[str, str] | None:
        """The block's image ids shown as left and right, ``None`` outside block mode."""
        return self.pair_key if self.block is not None else None

    def pair_solution(self, key: PairKey) -> Any:
        """The solution of two images of the block (a pair of it or not), solved on first request after an edit."""
        if self.block is None:
            return None
        key = (key[0], key[1])
        if key not in self._pair_solutions:
            self._pair_solutions[key] = solve_pair(self.block, key)
        return self._pair_solutions[key]

    def cached_pair_solution(self, key: PairKey) -> Any:
        """The solution of two images as last solved, ``None`` when an edit since made it stale (or never solved)."""
        return self._pair_solutions.get((key[0], key[1]))

    def pair_solve_job(self, key: PairKey) -> tuple[Project, tuple[int, int]]:
        """``(pair project, stamp)``: a copy of two images' pair project to solve elsewhere (a worker thread), and
        the stamp :meth:`store_pair_solution` needs to tell whether an edit came in between."""
        key = (key[0], key[1])
        self._pair_generation.setdefault(key, 0)
        return pair_project(self.block, key), (self._pair_epoch, self._pair_generation[key])

    def store_pair_solution(self, key: PairKey, stamp: tuple[int, int], solution: Any) -> bool:
        """Keep a solution of :meth:`pair_solve_job`'s project unless an edit made it stale; True when kept."""
        key = (key[0], key[1])
        if self.block is None or stamp != (self._pair_epoch, self._pair_generation.get(key, 0)):
            return False
        self._pair_solutions[key] = solution
        self.events.pair_solutions_changed.emit()
        return True

    def pair_statuses(self, solve: bool = True) -> list[PairStatus]:
        """Every pair's :class:`~apdesk.project.block.PairStatus`, in the block's order; ``solve``: solve what is
        stale now (else a stale pair is ``"not solved"``)."""
        if self.block is None:
            return []
        solution_of = self.pair_solution if solve else self.cached_pair_solution
        return [pair_status(self.block, key, solution_of(key)) for key in self.block.pair_keys]

    def block_lines(self, point_id: str, side: str, solve: bool = True) -> list[tuple[str, tuple[float, float, float]]]:
        """The epipolar lines on ``side`` of a point from the block's other images (the other pane's left out);
        ``solve=False``: from the pairs solved already only."""
        if self.block is None or self.pair_key is None or point_id not in self.block:
            return []
        image_id = self.pair_key[0] if side == "left" else self.pair_key[1]
        other = self.pair_key[1] if side == "left" else self.pair_key[0]
        solution_of = self.pair_solution if solve else self.cached_pair_solution
        return epipolar_lines_into(self.block, point_id, image_id, solution_of, skip=(other,))

    def block_line_pairs(self, point_id: str, side: str) -> list[PairKey]:
        """The pairs of images whose solutions :meth:`block_lines` draws for a point on ``side``."""
        if self.block is None or self.pair_key is None or point_id not in self.block:
            return []
        image_id = self.pair_key[0] if side == "left" else self.pair_key[1]
        other = self.pair_key[1] if side == "left" else self.pair_key[0]
        return line_pair_keys(self.block, point_id, image_id, skip=(other,))

    def _invalidate_pairs(self, touched: set[str] | None) -> None:
        """Forget the solutions of the pairs with an image in ``touched`` (``None``: of all pairs)."""
        if touched is None:
            self._pair_epoch += 1
            self._pair_solutions.clear()
            self._pair_generation.clear()
            return
        for key in set(self._pair_solutions) | set(self._pair_generation):
            if touched & set(key):
                self._pair_solutions.pop(key, None)
                self._pair_generation[key] = self._pair_generation.get(key, 0) + 1

    def _on_block_points_changed(self, kind: str, point_id: str | None) -> None:
        if kind in ("removed", "renamed", "reset") or point_id is None or point_id not in self.block:
            self._invalidate_pairs(None)
        else:
            self._invalidate_pairs(set(self.block.point(point_id).xy) | set(self.pair_key or ()))
        self.events.pair_solutions_changed.emit()

    def _on_block_pairs_changed(self, kind: str, key: PairKey) -> None:
        self._invalidate_pairs(set(key))  # another pair's basic points or settings: its solution anew
        self.events.pair_solutions_changed.emit()



class SolveJob:
    """A solve of the project as it is now, with its mis-click check, to be run later (in a worker thread).

    Captures the points (immutable) and a copy of the settings in O(n); :meth:`run` does what
    :func:`apdesk.project.solve.solve_project` and :func:`apdesk.project.diagnostics.misclick_check`
    do on them and never touches the live project, which the GUI thread may be editing meanwhile.
    """

    def __init__(self, project: Project) -> None:
        self.points = project.points
        self.settings = copy.deepcopy(project.settings)

    def solve(self) -> Any:
        """The solve ``apdesk solve`` gives for these points and settings (axis point, estimator, method, ...)."""
        return solve_with_settings(self.points, self.settings)

    def check(self, solution: Any) -> MisclickCheck:
        """The mis-click check of ``solution`` on the captured points."""
        if isinstance(solution, StereoSolution) and solution:
            return misclick_check_of_points(self.points, solution)
        return UNCHECKED
