"""Diagnostics of a solved project that every view shows alike (window, table, CLI, export).

:func:`misclick_check` runs the mis-click check of :mod:`apdesk.core.misclick` on a project
and its :class:`~apdesk.core.stereo.StereoSolution` with exactly the inputs the points table
has always used, so that the window and ``apdesk solve --json`` name the same points with the
same figures:

* the points are the solution's ``residual_ids`` (every point measured in both images, check
  points included) that the project still holds measured in both images, in that order;
* their pixel coordinates are read from the project;
* a point is *used* (enters the fit) as the solve used it (``residual_used``), a point the
  solution does not know by its check flag; check points are judged as predictions;
* points measured in one image only are not judged;
* nothing is judged for an unsolved or failed solution.

No Qt: the result is a frozen dataclass with a strict-JSON form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, NOT_ENOUGH_REDUNDANCY, flag_large_residuals
from apdesk.core.stereo import StereoSolution
from apdesk.project.model import Point, Project

__all__ = ["MisclickCheck", "SuspiciousPoint", "misclick_check", "misclick_check_of_points", "MISCLICK_RULE",
           "STATUS_OK", "STATUS_NOT_ENOUGH_REDUNDANCY", "STATUS_NOT_CHECKED"]

#: The mis-click check in words, for ``--help`` texts (the window and the CLI state the same rule).
MISCLICK_RULE = (
    "The mis-click check: each used point's externally studentised epipolar residual (against the fit of the "
    "others, leverage accounted for) is compared with Student's t limit for the largest of the m residuals "
    f"(Sidak's correction), so that a pair measured without any mis-click gets a point flagged with probability "
    f"{100 * FALSE_ALARM_PROBABILITY:g} % (family-wise, whatever m; seeded Gaussian scenes of 12 to 2,000 points give 0.75-1.2 %). "
    "A point is flagged only if its estimated gross error also exceeds 1 px; the worst is set aside and the "
    "rest tested again.")

#: The check ran (``suspicious`` may still be empty).
STATUS_OK = "ok"
#: Too few used points to tell a mis-click from the leverage of the points.
STATUS_NOT_ENOUGH_REDUNDANCY = "not_enough_redundancy"
#: Nothing was judged: the pair is not solved, or the fit of the check was degenerate.
STATUS_NOT_CHECKED = "not_checked"


@dataclass(frozen=True)
class SuspiciousPoint:
    """One point judged a mis-click.

    Attributes
    ----------
    id : str
    residual_px : float
        ``max(d_left, d_right)`` against the correlation re-fitted without the flagged points
        (a mis-click no longer hides in its own fit), pixels; NaN when unknown (``null`` in JSON).
    studentised : float
        Its studentised residual |t| (a prediction against the final fit), compared with
        :attr:`MisclickCheck.limit`.
    """

    id: str
    residual_px: float
    studentised: float

    def __iter__(self):  # ``pid, residual, t = point``
        return iter((self.id, self.residual_px, self.studentised))

    def to_json(self) -> dict[str, Any]:
        """``{"id", "residual_px", "studentised"}``; a value that is not finite is ``null``."""
        return {"id": self.id, "residual_px": _finite_or_none(self.residual_px),
                "studentised": _finite_or_none(self.studentised)}


@dataclass(frozen=True)
class MisclickCheck:
    """Outcome of :func:`misclick_check`; tests true when the check ran.

    Attributes
    ----------
    status : str
        ``"ok"`` (checked), ``"not_enough_redundancy"`` (fewer used points than
        :data:`apdesk.core.misclick.MIN_POINTS_TO_CHECK`) or ``"not_checked"`` (not solved,
        or a degenerate fit).
    limit : float or None
        The limit of the studentised residual (two-sided Student t with Šidák's correction over the
        used points, family-wise false alarm ``false_alarm``: :func:`apdesk.core.misclick.misclick_limit`);
        ``None`` when not checked.
    suspicious : tuple of SuspiciousPoint
        The flagged points, the largest re-fitted residual first (ties by id).
    threshold_px : float or None
        ``limit · s``: the re-fitted residual above which a point of low leverage is flagged,
        pixels (what the window calls the limit in pixels).
    reason : str
        Why nothing was checked ("" when checked), e.g. "not enough redundancy to check for
        mis-clicks (11 points, 12 needed)".
    refit_residuals : tuple of (id, float)
        The re-fitted residual of every judged point (finite values only), pixels.
    false_alarm : float
        The family-wise false-alarm probability of the check: the chance that it flags a point in a pair
        measured without any mis-click (1 %, whatever the number of points; see
        :data:`apdesk.core.misclick.FALSE_ALARM_PROBABILITY`).
    """

    status: str
    limit: float | None = None
    suspicious: tuple[SuspiciousPoint, ...] = ()
    threshold_px: float | None = None
    reason: str = ""
    refit_residuals: tuple[tuple[str, float], ...] = ()
    false_alarm: float = FALSE_ALARM_PROBABILITY

    def __bool__(self) -> bool:
        return self.status == STATUS_OK

    @property
    def suspicious_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.suspicious)

    def is_suspicious(self, point_id: str) -> bool:
        return any(p.id == point_id for p in self.suspicious)

    def refit_residual(self, point_id: str) -> float | None:
        """The re-fitted residual of one point, pixels (``None`` when it was not judged)."""
        return dict(self.refit_residuals).get(point_id)

    def to_json(self) -> dict[str, Any]:
        """``{"status", "limit", "suspicious": [{"id", "residual_px", "studentised"}], ...}``; never NaN.

        Besides the three keys of the contract: ``threshold_px``, ``reason`` and ``false_alarm``.
        """
        return {"status": self.status, "limit": self.limit,
                "suspicious": [p.to_json() for p in self.suspicious],
                "threshold_px": self.threshold_px, "reason": self.reason, "false_alarm": self.false_alarm}


def misclick_check(project: Project, solution: StereoSolution | None) -> MisclickCheck:
    """The mis-click check of a solved project (the rule of :func:`~apdesk.core.misclick.flag_large_residuals`).

    Parameters
    ----------
    project : Project
        The document the solution was computed from.
    solution : StereoSolution or None
        Its solution; ``None`` or a failed solution gives ``status == "not_checked"``.

    Returns
    -------
    MisclickCheck
    """
    return misclick_check_of_points(project.points, solution)


def misclick_check_of_points(points: Iterable[Point], solution: StereoSolution | None) -> MisclickCheck:
    """:func:`misclick_check` on the points of a project or a point CSV (the same rule and inputs)."""
    if solution is None or not solution or solution.residual_left_px is None or solution.residual_right_px is None:
        return MisclickCheck(STATUS_NOT_CHECKED, reason="the pair is not solved")
    by_id = {p.id: p for p in points}
    judged = [p for p in map(by_id.get, solution.residual_ids)
              if p is not None and p.left is not None and p.right is not None]
    if not judged:
        return MisclickCheck(STATUS_NOT_CHECKED, reason="no point is measured in both images")
    ids = [p.id for p in judged]
    xl = np.array([p.left for p in judged], dtype=float)
    xr = np.array([p.right for p in judged], dtype=float)
    if len(judged) == len(solution.residual_ids) and solution.residual_used is not None:
        used = np.array(solution.residual_used, dtype=bool)  # every point of the solution, in its order
    else:
        used_of = dict(zip(solution.residual_ids,
                           solution.residual_used.tolist() if solution.residual_used is not None else []))
        used = np.array([bool(used_of.get(p.id, not p.check)) for p in judged], dtype=bool)
    optimal = solution.estimate is not None and solution.estimate.method == "optimal"  # the solve's own fit
    flags = flag_large_residuals(xl, xr, used, estimator="optimal" if optimal else "linear",
                                 start=solution.F if optimal else None, fit=solution.estimate)
    finite = np.isfinite(flags.residual)
    residuals = flags.residual.tolist()  # Python floats
    refit = (tuple(zip(ids, residuals)) if finite.all()
             else tuple((pid, r) for pid, r, ok in zip(ids, residuals, finite.tolist()) if ok))
    if not flags.checked:
        status = (STATUS_NOT_ENOUGH_REDUNDANCY if flags.reason.startswith(NOT_ENOUGH_REDUNDANCY)
                  else STATUS_NOT_CHECKED)
        return MisclickCheck(status, reason=flags.reason, refit_residuals=refit)
    refit_of = dict(refit)
    suspicious = [SuspiciousPoint(ids[k], refit_of.get(ids[k], math.nan), float(flags.statistic[k]))
                  for k in np.flatnonzero(flags.mask).tolist()]
    # worst first; a residual that is not finite (a point at an epipole) last, as in the table
    suspicious.sort(key=lambda p: (-p.residual_px if math.isfinite(p.residual_px) else math.inf, p.id))
    return MisclickCheck(STATUS_OK, limit=_finite_or_none(flags.critical), suspicious=tuple(suspicious),
                         threshold_px=_finite_or_none(flags.threshold), refit_residuals=refit)


def _finite_or_none(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)
