"""Both estimates of the correlation side by side: the optimal one and the paper's linear one (Qt-free).

The solve (:func:`apdesk.core.stereo.solve_stereo`) continues with one estimate of ``F`` / ``Z`` — the optimal one
(minimum geometric error, issue 10) unless ``--estimator linear`` or ``settings.estimator`` asks for the paper's
linear least squares (2.2.4). A report shows both: the same points solved once with each estimator, so the figures
of each are exactly those of ``apdesk solve --estimator optimal`` / ``--estimator linear`` (one code path, the
solve's). ``apdesk solve`` (text and ``--json``) and ``apdesk report`` read them from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The two estimators in the order a report shows them: the default (optimal) first.
ESTIMATOR_ORDER = ("optimal", "linear")

#: How each estimator is described, one line.
ESTIMATOR_TEXT = {
    "optimal": "minimum geometric (Sampson) error of all points over rank-2 correlations, started from the linear "
               "solution (H&Z 11.4.3)",
    "linear": "the paper's least squares (2.2.4) in pixels, Hartley-normalised, rank 2 enforced",
}


@dataclass(frozen=True)
class EstimateFigures:
    """One estimate of the correlation and what follows from it directly.

    Attributes
    ----------
    method : {"optimal", "linear"}
    used : bool
        The solve continued with this estimate (its epipoles, orientation, model, normal case).
    F : ndarray (3, 3) or None
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``, unit Frobenius norm; ``None`` when this estimate is not available
        (``error_message`` says why).
    Z : ndarray (3, 3) or None
        The same correlation in the basic-point affine systems, ``z10 = 1`` (2.1.4).
    sigma0_px, dof : float or None, int
        A-posteriori standard deviation of a measured coordinate (px) and its redundancy ``n − 7``.
    iterations, converged : int, bool
        Of the minimisation (0 and True for the linear closed form).
    rms_px, rms_check_px : float or None
        RMS epipolar distance over the points used / the check points (``None`` without check points).
    residual_left_px, residual_right_px : ndarray (M,) or None
        Each point's distance from the epipolar line of its partner (px), in the order of
        :attr:`EstimateComparison.ids`.
    """

    method: str
    used: bool
    F: np.ndarray | None = None
    Z: np.ndarray | None = None
    sigma0_px: float | None = None
    dof: int = 0
    iterations: int = 0
    converged: bool = True
    rms_px: float | None = None
    rms_check_px: float | None = None
    residual_left_px: np.ndarray | None = None
    residual_right_px: np.ndarray | None = None
    error_message: str = ""

    def __bool__(self) -> bool:
        return self.F is not None

    @property
    def description(self) -> str:
        return ESTIMATOR_TEXT[self.method]


@dataclass(frozen=True)
class EstimateComparison:
    """The optimal and the linear estimate of the same points (:func:`compare_estimates`).

    ``ids`` and ``used`` are the solution's residual points (used and check points) and whether each entered the
    correlation; :attr:`estimates` lists the optimal estimate first.
    """

    ids: list[str]
    used: np.ndarray
    optimal: EstimateFigures
    linear: EstimateFigures
    roles: dict[str, str] = field(default_factory=dict)

    @property
    def estimates(self) -> tuple[EstimateFigures, EstimateFigures]:
        return self.optimal, self.linear

    @property
    def used_method(self) -> str:
        return next(e.method for e in self.estimates if e.used)


def other_estimator(solution) -> str:
    """The estimator a solution was *not* solved with (``"linear"`` for an optimal solve, else ``"optimal"``).

    An optimal solve whose refinement failed fell back on the linear estimate: its other is ``"optimal"`` too
    (:func:`compare_estimates` then reports the optimal one as missing, with the solve's warning).
    """
    return "linear" if _method(solution) == "optimal" else "optimal"


def _method(solution) -> str:
    est = getattr(solution, "estimate", None)
    return getattr(est, "method", None) or "linear"


def _figures(solution, method: str, used: bool) -> EstimateFigures:
    """The figures of ``solution`` (solved with ``method``) as one estimate."""
    if solution is None or solution.F is None or solution.residual_left_px is None:
        reason = getattr(solution, "error_message", "") or "not available"
        return EstimateFigures(method=method, used=used, error_message=reason)
    if _method(solution) != method:  # the optimal refinement failed: the solve fell back on the linear estimate
        why = next((w for w in solution.warnings if "optimal estimate failed" in w), "the refinement failed")
        return EstimateFigures(method=method, used=False, error_message=why)
    est = solution.estimate
    return EstimateFigures(
        method=method, used=used, F=np.array(solution.F, dtype=float), Z=np.array(solution.Z, dtype=float),
        sigma0_px=None if est is None else est.sigma0_px, dof=0 if est is None else int(est.dof),
        iterations=0 if est is None else int(est.iterations), converged=True if est is None else bool(est.converged),
        rms_px=solution.rms_epipolar_px, rms_check_px=solution.rms_excluded_px,
        residual_left_px=np.array(solution.residual_left_px, dtype=float),
        residual_right_px=np.array(solution.residual_right_px, dtype=float))


def compare_estimates(solution, other) -> EstimateComparison:
    """Both estimates of a pair: ``solution`` (the one the solve continued with) and ``other``, the same points
    solved with :func:`other_estimator` (``None`` or a failed solve when that is not available).

    Both solutions must come from the same points (the same residual points, in the same order); a refused
    orientation (the correlation standing, ``error_stage`` after the correlation) counts as solved here.
    """
    method = _method(solution)
    mine = _figures(solution, method, used=True)
    theirs = _figures(other, other_estimator(solution), used=False)
    if theirs and list(other.residual_ids) != list(solution.residual_ids):
        raise ValueError("the two solutions of a comparison must be of the same points")
    by_method = {mine.method: mine, theirs.method: theirs}  # a failed refinement: mine linear, theirs missing
    roles = {pid: role for pid, role in zip(solution.ids, solution.roles) if role}
    return EstimateComparison(ids=list(solution.residual_ids), used=np.array(solution.residual_used, dtype=bool),
                              optimal=by_method["optimal"], linear=by_method["linear"], roles=roles)


def residuals_json(comparison: EstimateComparison, estimate: EstimateFigures) -> list[dict] | None:
    """An estimate's residuals in the form of ``apdesk solve --json``'s ``"residuals"``; ``None`` when missing."""
    if not estimate:
        return None
    return [{"id": pid, "epipolar_left_px": float(dl), "epipolar_right_px": float(dr), "used": bool(u)}
            for pid, dl, dr, u in zip(comparison.ids, estimate.residual_left_px.tolist(),
                                      estimate.residual_right_px.tolist(), comparison.used.tolist())]


def estimates_json(comparison: EstimateComparison) -> dict:
    """``{"used": method, "optimal": {...} | null, "linear": {...} | null}`` (strict JSON, never NaN).

    Each estimate: ``method``, ``used``, ``F``, ``Z``, ``sigma0_px``, ``dof``, ``iterations``, ``converged``,
    ``rms_px``, ``rms_check_px``, ``residuals`` (as ``"residuals"`` of the solve); a missing one: ``null`` with its
    reason under ``"<method>_error"``.
    """
    out: dict = {"used": comparison.used_method}
    for e in comparison.estimates:
        if not e:
            out[e.method] = None
            out[f"{e.method}_error"] = e.error_message
            continue
        out[e.method] = {"method": e.method, "used": e.used, "F": _matrix(e.F), "Z": _matrix(e.Z),
                         "sigma0_px": _optional(e.sigma0_px), "dof": e.dof, "iterations": e.iterations,
                         "converged": e.converged, "rms_px": _optional(e.rms_px),
                         "rms_check_px": _optional(e.rms_check_px), "residuals": residuals_json(comparison, e)}
    return out


def _optional(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _matrix(M) -> list[list[float]] | None:
    arr = np.asarray(M, dtype=float)
    return [[float(v) for v in row] for row in arr] if np.all(np.isfinite(arr)) else None


__all__ = ["ESTIMATOR_ORDER", "ESTIMATOR_TEXT", "EstimateFigures", "EstimateComparison", "compare_estimates",
           "other_estimator", "residuals_json", "estimates_json"]
