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

from apdesk.core import correlation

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
    covariance : ndarray (9, 9) or None
        Covariance of ``F.ravel()``: the optimal estimate's (H&Z Result 5.10, the solve's), the linear one's by
        :func:`linear_fundamental_covariance` (given the points); ``None`` without redundancy.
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
    covariance: np.ndarray | None = None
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
    def estimates(self) -> tuple[EstimateFigures, ...]:
        return tuple(getattr(self, method) for method in ESTIMATOR_ORDER)

    @property
    def used_estimate(self) -> EstimateFigures:
        return next(e for e in self.estimates if e.used)

    @property
    def used_method(self) -> str:
        return self.used_estimate.method


def linear_fundamental_covariance(xl, xr, F, sigma0_px: float) -> np.ndarray | None:
    """First-order covariance (9, 9) of the normalised linear estimate ``F`` of the points ``xl``, ``xr``.

    Parameters
    ----------
    xl, xr : array_like (N, 2)
        The pixel pairs the linear ``F`` was computed from (the solve's used points, in its order), N ≥ 8.
    F : array_like (3, 3)
        That estimate, as printed: ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``, rank 2, unit Frobenius norm, largest-magnitude
        entry positive (:func:`apdesk.core.correlation.fundamental_from_pixels`).
    sigma0_px : float
        σ₀ of one measured coordinate (the linear estimate's, ``estimator.sigma0_px``).

    Returns
    -------
    ndarray (9, 9) or None
        Covariance of ``F.ravel()`` (row-major), rank 7 (none along ``F`` nor off ``det F = 0``); ``None`` without
        redundancy (N < 9) or when the points do not give back ``F``.

    Notes
    -----
    The linear estimate is the unit null vector ``f̂`` of the Hartley-normalised design matrix ``A`` (rows
    ``x̂'_i ⊗ x̂''_i``, the paper's (2.2.4) for N points), made rank 2 by the nearest rank-2 matrix ``R(F̂)``,
    denormalised ``T'ᵀ R(F̂) T''`` and scaled to the printed norm and sign. To first order in the coordinate
    noise (H&Z 5.2, Result 5.6, applied to each step; the dependence of ``T'``, ``T''`` on the points is left
    out, as is the second-order term ``dAᵀ A f̂``): ``df̂ = −(AᵀA − λ₀I)⁺ Aᵀ dr`` with ``dr_i`` the change of the
    algebraic residual ``r_i = x̂'ᵢᵀ F̂ x̂''ᵢ``, ``Var r_i = σ₀² ‖∂r_i/∂(x', y', x'', y'')‖²``, so
    ``Σ_f̂ = (AᵀA − λ₀I)⁺ Aᵀ diag(Var r) A (AᵀA − λ₀I)⁺``; then the Jacobians of the rank-2 truncation (the
    derivative of the smallest singular triple), of the denormalisation and of the unit scaling. The covariance
    of the optimal estimate (H&Z Result 5.10) holds at the minimum of the geometric error only, not here
    (:func:`apdesk.core.optimal.assess_fundamental`).
    """
    a = np.asarray(xl, dtype=float).reshape(-1, 2)
    b = np.asarray(xr, dtype=float).reshape(-1, 2)
    F = np.asarray(F, dtype=float).reshape(3, 3)
    if len(a) < 9 or len(a) != len(b) or sigma0_px is None or not np.isfinite(sigma0_px):
        return None
    T_l, T_r = correlation.hartley_normalisation(a), correlation.hartley_normalisation(b)
    hl = np.column_stack([a, np.ones(len(a))]) @ T_l.T
    hr = np.column_stack([b, np.ones(len(b))]) @ T_r.T
    A = (hl[:, :, None] * hr[:, None, :]).reshape(len(a), 9)
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    f_hat = vt[-1]
    gap = s[:-1] ** 2 - s[-1] ** 2
    if not np.all(gap > 0):
        return None
    pseudo = (vt[:-1].T / gap) @ vt[:-1]  # (AᵀA − λ₀ I)⁺ on the complement of f̂
    F_hat = f_hat.reshape(3, 3)
    grad_left = (hr @ F_hat.T)[:, :2] * T_l[0, 0]  # ∂r_i/∂(x', y') in pixels
    grad_right = (hl @ F_hat)[:, :2] * T_r[0, 0]
    var_r = sigma0_px ** 2 * (np.sum(grad_left ** 2, axis=1) + np.sum(grad_right ** 2, axis=1))
    cov_hat = pseudo @ (A.T * var_r) @ A @ pseudo
    R, dR = _rank_two_with_jacobian(F_hat)
    G = T_l.T @ R @ T_r
    norm = float(np.linalg.norm(G))
    sign = 1.0 if float(np.sum(G * F)) >= 0 else -1.0
    f = sign * G.ravel() / norm
    if not np.allclose(f, F.ravel(), rtol=0.0, atol=1e-8):
        return None  # not the linear estimate of these points
    denormalise = np.kron(T_l.T, T_r.T)  # vec(T'ᵀ X T'') = (T'ᵀ ⊗ T''ᵀ) vec(X), row-major
    scale = sign * (np.eye(9) - np.outer(f, f)) / norm
    J = scale @ denormalise @ dR
    C = J @ cov_hat @ J.T
    C = 0.5 * (C + C.T)
    return C if np.all(np.isfinite(C)) else None


def _rank_two_with_jacobian(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest rank-2 matrix ``R = M − s₃ u₃ v₃ᵀ`` (Frobenius) and ``∂ vec R / ∂ vec M`` (9, 9), row-major.

    ``d(s₃ u₃ v₃ᵀ) = u₃ u₃ᵀ dM v₃ v₃ᵀ + s₃ (du₃ v₃ᵀ + u₃ dv₃ᵀ)`` with the derivatives of the singular vectors
    ``du₃ = Σ_j u_j (s₃ u_jᵀ dM v₃ + s_j u₃ᵀ dM v_j) / (s₃² − s_j²)``, ``dv₃`` likewise (j = 1, 2; distinct
    singular values).
    """
    U, s, Vt = np.linalg.svd(M)
    V = Vt.T
    u3, v3, s3 = U[:, 2], V[:, 2], s[2]
    R = M - s3 * np.outer(u3, v3)
    E = np.eye(9).reshape(9, 3, 3)  # the unit changes dM of each entry
    a = np.einsum("i,kij,jm->km", u3, E, V[:, :2])  # u₃ᵀ dM v_j
    c = np.einsum("im,kij,j->km", U[:, :2], E, v3)  # u_jᵀ dM v₃
    d3 = np.einsum("i,kij,j->k", u3, E, v3)
    den = s3 ** 2 - s[:2] ** 2
    du3 = ((s3 * c + s[:2] * a) / den) @ U[:, :2].T  # (9, 3)
    dv3 = ((s3 * a + s[:2] * c) / den) @ V[:, :2].T
    dR = E - (d3[:, None, None] * np.outer(u3, v3) + s3 * (du3[:, :, None] * v3 + u3[:, None] * dv3[:, None, :]))
    return R, dR.reshape(9, 9).T


def other_estimator(solution) -> str:
    """The estimator a solution was *not* solved with (``"linear"`` for an optimal solve, else ``"optimal"``).

    An optimal solve whose refinement failed fell back on the linear estimate: its other is ``"optimal"`` too
    (:func:`compare_estimates` then reports the optimal one as missing, with the solve's warning).
    """
    return "linear" if _method(solution) == "optimal" else "optimal"


def _method(solution) -> str:
    est = getattr(solution, "estimate", None)
    return getattr(est, "method", None) or "linear"


def _figures(solution, method: str, used: bool, points=None) -> EstimateFigures:
    """The figures of ``solution`` (solved with ``method``) as one estimate; ``points`` (the solve's
    :class:`~apdesk.project.model.Point` list) for the linear estimate's covariance."""
    if solution is None or solution.F is None or solution.residual_left_px is None:
        reason = getattr(solution, "error_message", "") or "not available"
        return EstimateFigures(method=method, used=used, error_message=reason)
    if _method(solution) != method:  # the optimal refinement failed: the solve fell back on the linear estimate
        why = next((w for w in solution.warnings if "optimal estimate failed" in w), "the refinement failed")
        return EstimateFigures(method=method, used=False, error_message=why)
    est = solution.estimate
    covariance = None if est is None or est.covariance is None else np.array(est.covariance, dtype=float)
    if covariance is None and method == "linear" and points is not None and est is not None:
        xl, xr = used_coordinates(solution, points)
        covariance = linear_fundamental_covariance(xl, xr, solution.F, est.sigma0_px)
    return EstimateFigures(
        method=method, used=used, F=np.array(solution.F, dtype=float), Z=np.array(solution.Z, dtype=float),
        covariance=covariance,
        sigma0_px=None if est is None else est.sigma0_px, dof=0 if est is None else int(est.dof),
        iterations=0 if est is None else int(est.iterations), converged=True if est is None else bool(est.converged),
        rms_px=solution.rms_epipolar_px, rms_check_px=solution.rms_excluded_px,
        residual_left_px=np.array(solution.residual_left_px, dtype=float),
        residual_right_px=np.array(solution.residual_right_px, dtype=float))


def used_coordinates(solution, points) -> tuple[np.ndarray, np.ndarray]:
    """The pixel pairs ``(xl, xr)`` (n, 2) of the points that entered ``solution``'s correlation, in its order."""
    by_id = {p.id: p for p in points}
    return (np.array([by_id[pid].left for pid in solution.used_ids], dtype=float).reshape(-1, 2),
            np.array([by_id[pid].right for pid in solution.used_ids], dtype=float).reshape(-1, 2))


def compare_estimates(solution, other, points=None) -> EstimateComparison:
    """Both estimates of a pair: ``solution`` (the one the solve continued with) and ``other``, the same points
    solved with :func:`other_estimator` (``None`` or a failed solve when that is not available). ``points``: the
    solve's points, for the covariance of the linear estimate (:func:`linear_fundamental_covariance`).

    Both solutions must come from the same points (the same residual points, in the same order); a refused
    orientation (the correlation standing, ``error_stage`` after the correlation) counts as solved here.
    """
    method = _method(solution)
    mine = _figures(solution, method, used=True, points=points)
    theirs = _figures(other, other_estimator(solution), used=False, points=points)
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
    ``rms_px``, ``rms_check_px``, ``residuals`` (as ``"residuals"`` of the solve), ``F_covariance`` (of its ``F``,
    :attr:`EstimateFigures.covariance`); a missing one: ``null`` with its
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
                         "rms_check_px": _optional(e.rms_check_px), "residuals": residuals_json(comparison, e),
                         "F_covariance": None if e.covariance is None else _matrix(e.covariance)}
    return out


def _optional(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _matrix(M) -> list[list[float]] | None:
    arr = np.asarray(M, dtype=float)
    return [[float(v) for v in row] for row in arr] if np.all(np.isfinite(arr)) else None


__all__ = ["ESTIMATOR_ORDER", "ESTIMATOR_TEXT", "EstimateFigures", "EstimateComparison", "compare_estimates",
           "other_estimator", "residuals_json", "estimates_json", "linear_fundamental_covariance", "used_coordinates"]
