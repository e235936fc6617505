"""The optimal correlation: minimum geometric error over a rank-2 ``F``, and its uncertainty.

The paper's correlation (Eq. (2.1.3)–(2.1.4), least squares for more than 8 points, section
2.2) minimises the *algebraic* residuals ``u'ᵀ Z u''``; that is the normalised 8-point
estimate. With measured points the maximum-likelihood estimate under isotropic Gaussian
noise of the pixel coordinates minimises the *geometric* error instead — the distances of
the measured pairs ``(xl, xr)`` from pairs ``(x̂l, x̂r)`` that satisfy the correlation
exactly (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., ch. 11.4.1, "the gold
standard method", and Algorithm 11.3). Every measured point enters alike — the basic points
G0..G3 are measurements like any other, so ``Z`` no longer passes exactly through them.

Two estimators, both started from the linear solution and both keeping ``rank F = 2`` by a
minimal (7-parameter) parametrisation ``F̂ = U diag(1, s, 0) Vᵀ`` in Hartley-normalised
coordinates (H&Z 11.4.2, A6.9 rotations ``U ← U R(ω')``, ``V ← V R(ω'')``):

* :func:`refine_fundamental` — Levenberg–Marquardt on Sampson's first-order geometric error
  (H&Z 11.4.3, Eq. (11.9)): residual ``e_i = xlᵀ F xr / ‖(∇_xl, ∇_xr)‖``, pixels. It is the
  first-order approximation of the distance of a 4-D measurement from the correlation
  variety; for sub-pixel to pixel noise it gives the gold standard's accuracy (bench:
  ``bench/bench_optimal.py``) at O(n) cost with 7 unknowns. This is apdesk's
  ``"optimal"`` estimator.
* :func:`gold_standard_fundamental` — the bundle of H&Z 11.4.1: cameras ``P' = [I | 0]``,
  ``P'' = [M | t]`` and the 3-D points, reprojection error of all four coordinates,
  sparse LM with the Schur complement (H&Z A6.3). The reference the Sampson estimate is
  measured against.

The uncertainty (H&Z 5.2.3, Result 5.10, backward propagation; 11.4 for the dof): with
``J`` the Jacobian of the residuals by the 7 parameters, ``Σ_p = σ₀² (JᵀJ)⁻¹`` and
``σ₀² = Σ e_i² / (n − 7)``; the 9 × 9 covariance of the row-major entries of the printed
``F`` (unit Frobenius norm, largest-magnitude entry positive) is ``D Σ_p Dᵀ`` with ``D`` the
derivative of the normalised ``F`` by the parameters: it lives in the 7-dimensional tangent
space of the normalisation and of ``det F = 0``.

Conversion to the paper's ``Z`` (``u'ᵀ Z u'' = 0``, ``z10 = 1``, Eq. (2.1.4)):
:func:`apdesk.core.correlation.correlation_from_fundamental`.

Pixel conventions: :mod:`apdesk.core.conventions` (``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``).
Numpy only. Nothing here raises on bad data: a failed estimate tests false with a reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from apdesk.core.blocks import dot_long, product_wide
from apdesk.core.correlation import (MIN_POINTS, fundamental_and_svd_from_checked_pixels, fundamental_from_checked_pixels,
                                     hartley_normalisation)
from apdesk.core.student_t import student_t_quantile

__all__ = ["OptimalEstimate", "refine_fundamental", "assess_fundamental", "gold_standard_fundamental",
           "sampson_distances", "sampson_gradient", "sampson_jacobian", "fundamental_by_points", "band_quantile",
           "refine_subset",
           "epipole_covariance", "epipolar_distance_sigma", "pair_distance_sigma", "epipolar_band", "BAND_LEVEL_Z",
           "EXACT_DATA_PX"]

#: Two-sided 95 % quantile of the standard normal: the band's half-width in σ.
BAND_LEVEL_Z = 1.959963984540054

#: RMS Sampson error (px) at or below which the data are exact to rounding: the linear solution is
#: then already the minimum (geometric error 0) and is returned unchanged, digit for digit.
EXACT_DATA_PX = 1e-9

#: Relative decrease of the cost below which LM stops (converged): what is left to gain is far below
#: σ₀² per point (the estimate moves by < 1e-5 of its standard deviation).
_COST_TOLERANCE = 1e-10

#: Parameter step (radians / units of s) below which LM stops (converged).
_STEP_TOLERANCE = 1e-10

#: LM stops (converged) before a step when the Gauss–Newton decrement ``gᵀ (JᵀJ)⁻¹ g`` is at most this
#: times σ₀²: the minimum is then within 1e-3 of the estimate's own standard deviation (the decrement
#: over σ₀² is the squared Mahalanobis length of the remaining step under ``Σ_p = σ₀² (JᵀJ)⁻¹``), far
#: below anything a further iteration could change in the figures; a warm start at the minimum costs
#: one evaluation.
_DECREMENT_TOLERANCE = 1e-6


@dataclass(eq=False)
class OptimalEstimate:
    """Result of :func:`refine_fundamental` / :func:`gold_standard_fundamental`; false on failure.

    Attributes
    ----------
    F : ndarray (3, 3) or None
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``, rank 2, unit Frobenius norm, largest-magnitude entry positive.
    method : str
        ``"optimal"`` (minimum Sampson error), ``"linear"`` (assessed only) or ``"gold_standard"``.
    iterations : int
        LM iterations taken (0: the start was already optimal, e.g. exact data).
    converged : bool
        The cost or the step fell below the tolerances within the iteration limit.
    sigma0_px : float or None
        A-posteriori standard deviation of one measured pixel coordinate, ``sqrt(cost / dof)``.
    dof : int
        Redundancy ``n − 7``.
    cost_px2 : float
        Sum of the squared residuals (Sampson errors or reprojection errors), px².
    residuals_px : ndarray (n,)
        Signed Sampson errors of the points under ``F``, px.
    covariance : ndarray (9, 9) or None
        Covariance of ``F.ravel()`` (row-major), rank 7; ``None`` without redundancy.
    parameter_covariance : ndarray (7, 7) or None
        ``σ₀² (JᵀJ)⁻¹`` of the minimal parameters.
    tangent : ndarray (9, 7) or None
        Derivative of ``F.ravel()`` by the minimal parameters (``covariance = tangent Σ_p tangentᵀ``); with
        :func:`sampson_jacobian` it gives the Jacobian of any point's Sampson error.
    jacobian : ndarray (n, 7) or None
        Jacobian of ``residuals_px`` by the minimal parameters at ``F`` (the fitted points).
    fitted_coordinates : ndarray (6, n) or None
        The fitted points as rows xl, yl, 1, xr, yr, 1 (what ``residuals_px`` and ``jacobian`` belong to: the
        mis-click check reuses them for exactly these points instead of fitting again).
    error_code, error_message : str
        Why it failed (empty on success).
    """

    F: np.ndarray | None = None
    method: str = "optimal"
    iterations: int = 0
    converged: bool = False
    sigma0_px: float | None = None
    dof: int = 0
    cost_px2: float = 0.0
    residuals_px: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance: np.ndarray | None = None
    parameter_covariance: np.ndarray | None = None
    #: Result 5.10 evaluated at a ``F`` that is not the minimum (:func:`assess_fundamental`): kept for the
    #: configuration tests calibrated with it, never shown as the uncertainty of F.
    linearised_covariance: np.ndarray | None = None
    tangent: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    fitted_coordinates: np.ndarray | None = None
    #: ``(parameters, k)``: the minimal parametrisation where the minimisation stopped and the factor of the printed
    #: normalisation (its sign that of the residuals), for :func:`refine_subset`; ``(None, 1.0)`` when unknown.
    lm_state: tuple = (None, 1.0)
    error_code: str = ""
    error_message: str = ""

    def __bool__(self) -> bool:
        return not self.error_code and self.F is not None

    def summary(self) -> dict:
        """``{"method", "iterations", "converged", "sigma0_px", "dof"}`` (strict JSON, ``None`` for unknown)."""
        s = self.sigma0_px
        return {"method": self.method, "iterations": int(self.iterations), "converged": bool(self.converged),
                "sigma0_px": None if s is None or not math.isfinite(s) else float(s), "dof": int(self.dof)}


def _failed(method: str, code: str, message: str) -> OptimalEstimate:
    return OptimalEstimate(method=method, error_code=code, error_message=message)


# -----------------------------------------------------------------------------------------
# Sampson error and its derivative
# -----------------------------------------------------------------------------------------
def _homogeneous(xy: np.ndarray) -> np.ndarray:
    return np.column_stack([xy, np.ones(len(xy))])


def sampson_distances(F, xl, xr) -> np.ndarray:
    """Signed Sampson errors ``xlᵀ F xr / sqrt((F xr)₀² + (F xr)₁² + (Fᵀ xl)₀² + (Fᵀ xl)₁²)``, px.

    H&Z Eq. (11.9): the first-order distance of the measured pair ``(xl, xr)`` (a point of
    R⁴) from the variety ``xlᵀ F xr = 0``. Shapes: ``F`` (3, 3), ``xl``, ``xr`` (N, 2); ``(N,)``.
    A pair at both epipoles (zero gradient) gets 0.
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    hl, hr = _homogeneous(np.asarray(xl, float).reshape(-1, 2)), _homogeneous(np.asarray(xr, float).reshape(-1, 2))
    e, _ = _sampson_and_gradient(F, hl, hr, want_gradient=False)
    return e


def sampson_gradient(F, xl, xr) -> tuple[np.ndarray, np.ndarray]:
    """Signed Sampson errors ``(N,)`` (:func:`sampson_distances`) and their derivative by ``F.ravel()`` ``(N, 9)``."""
    F = np.asarray(F, dtype=float).reshape(3, 3)
    hl, hr = _homogeneous(np.asarray(xl, float).reshape(-1, 2)), _homogeneous(np.asarray(xr, float).reshape(-1, 2))
    with np.errstate(all="ignore"):
        return _sampson_and_gradient(F, hl, hr)


def _sampson_and_gradient(F: np.ndarray, hl: np.ndarray, hr: np.ndarray,
                          want_gradient: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Sampson errors ``(N,)`` and their derivative by ``F.ravel()`` ``(N, 9)`` (or None)."""
    g_left = hr @ F.T  # F xr: the epipolar line in the left image, gradient by xl
    g_right = hl @ F  # Fᵀ xl: gradient by xr
    a = np.einsum("ij,ij->i", hl, g_left)
    norm2 = g_left[:, 0] ** 2 + g_left[:, 1] ** 2 + g_right[:, 0] ** 2 + g_right[:, 1] ** 2
    ok = norm2 > 0
    inv = np.where(ok, 1.0 / np.sqrt(np.where(ok, norm2, 1.0)), 0.0)
    e = a * inv
    if not want_gradient:
        return e, None
    # d a / dF_jk = xl_j xr_k; d norm2 / dF_jk = 2 (gl_j xr_k [j < 2] + xl_j gr_k [k < 2])
    gl = g_left.copy()
    gl[:, 2] = 0.0
    gr = g_right.copy()
    gr[:, 2] = 0.0
    da = hl[:, :, None] * hr[:, None, :]
    dn = 2.0 * (gl[:, :, None] * hr[:, None, :] + hl[:, :, None] * gr[:, None, :])
    de = da * inv[:, None, None] - (0.5 * a * inv ** 3)[:, None, None] * dn
    return e, de.reshape(len(hl), 9)


def sampson_jacobian(F, tangent, xl, xr) -> tuple[np.ndarray, np.ndarray]:
    """Signed Sampson errors ``(N,)`` of points under ``F`` and their Jacobian ``(N, P)`` by ``F``'s parameters.

    ``tangent`` ``(9, P)`` is the derivative of ``F.ravel()`` by the parameters (e.g.
    :attr:`OptimalEstimate.tangent`); the result equals ``sampson_gradient(F, xl, xr)[1] @ tangent``
    (H&Z Eq. (11.9) differentiated) at half the cost, without the ``(N, 9)`` gradient.
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    coords = _coordinate_rows(np.asarray(xl, float).reshape(-1, 2), np.asarray(xr, float).reshape(-1, 2))
    with np.errstate(all="ignore"):
        return _sampson_and_jacobian(F, np.asarray(tangent, dtype=float), coords)


def _sampson_and_jacobian(F: np.ndarray, tangent: np.ndarray, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sampson errors ``e (N,)`` and ``de/dp (N, P)`` for ``dF/dp = tangent (9, P)``.

    ``coords`` (6, N): the homogeneous left points (rows xl, yl, 1) over the right ones (xr, yr, 1).
    With ``a = xlᵀ F xr``, ``g_l = F xr``, ``g_r = Fᵀ xl``, ``ν = ‖(g_l)₀₁‖² + ‖(g_r)₀₁‖²``,
    ``e = a ν^(-1/2)``: ``∂e/∂F = xl ⊗ u + v ⊗ xr`` with ``u = xr ν^(-1/2) − e ν⁻¹ (g_r)₀₁``,
    ``v = −e ν⁻¹ (g_l)₀₁`` (third components of the gradient terms zero), contracted with the tangent.
    Points along the last axis: a few dozen whole-array operations, O(N). A pair at both epipoles gets 0.
    """
    hl, hr = coords[:3], coords[3:]
    g_left = F @ hr  # F xr: the epipolar line in the left image (3, N)
    g_right = F.T @ hl  # Fᵀ xl: the line in the right image
    gl, gr = g_left[:2], g_right[:2]
    gl0, gl1, gl2 = g_left[0], g_left[1], g_left[2]
    gr0, gr1 = g_right[0], g_right[1]
    # row by row (one-dimensional operations cost a third of the two-dimensional ones with their axis sums), in the
    # order of numpy's reduction over the first axis; hl[2] = 1
    a = coords[0] * gl0 + coords[1] * gl1 + gl2
    inv = 1.0 / np.sqrt((gl0 * gl0 + gl1 * gl1) + (gr0 * gr0 + gr1 * gr1))
    if not math.isfinite(float(inv.sum())):  # a pair at both epipoles
        inv[~np.isfinite(inv)] = 0.0
    e = a * inv
    c = e * inv * inv
    u = hr * inv
    u[:2] -= c * gr
    M = hl[:, None, :] * u[None, :, :]  # (3, 3, N): xl_j u_k
    M[:2] -= (c * gl)[:, None, :] * hr[None, :, :]  # + v_j xr_k, v = −c (g_l)₀₁
    return e, product_wide(tangent.T, M.reshape(9, -1)).T  # blocks: one thread at 20,000 points (core.blocks)


def _coordinate_rows(xl: np.ndarray, xr: np.ndarray) -> np.ndarray:
    """``(6, N)`` contiguous rows xl, yl, 1, xr, yr, 1 of pixel pairs ``(N, 2)``."""
    out = np.ones((6, len(xl)))
    out[0:2] = np.asarray(xl, dtype=float).T
    out[3:5] = np.asarray(xr, dtype=float).T
    return out


# -----------------------------------------------------------------------------------------
# the minimal parametrisation of a rank-2 F (H&Z A6.9)
# -----------------------------------------------------------------------------------------
def _rotation(w0: float, w1: float, w2: float) -> np.ndarray:
    """Rodrigues: ``exp([w]×) = I + sin θ/θ [w]× + (1 − cos θ)/θ² (w wᵀ − θ² I)``, θ = ‖w‖ (plain floats in)."""
    tt = w0 * w0 + w1 * w1 + w2 * w2
    theta = math.sqrt(tt)
    if theta < 1e-12:
        return np.array([[1.0, -w2, w1], [w2, 1.0, -w0], [-w1, w0, 1.0]])
    a = math.sin(theta) / theta
    b = (1.0 - math.cos(theta)) / tt
    b01, b02, b12 = b * w0 * w1, b * w0 * w2, b * w1 * w2
    return np.array([[1.0 - b * (w1 * w1 + w2 * w2), b01 - a * w2, b02 + a * w1],
                     [b01 + a * w2, 1.0 - b * (w0 * w0 + w2 * w2), b12 - a * w0],
                     [b02 - a * w1, b12 + a * w0, 1.0 - b * (w0 * w0 + w1 * w1)]])


#: ``D = (W(s) K)ᵀ`` with ``K`` (9, 9) the rows ``vec(a_i b_jᵀ)`` (row ``3 i + j``): the constant part of ``W`` and
#: the part proportional to ``s`` (see :meth:`_RankTwo.derivative`).
_W_CONSTANT = np.zeros((7, 9))
_W_CONSTANT[1, 6], _W_CONSTANT[2, 3], _W_CONSTANT[4, 2], _W_CONSTANT[5, 1], _W_CONSTANT[6, 4] = -1.0, 1.0, -1.0, 1.0, 1.0
_W_BY_S = np.zeros((7, 9))
_W_BY_S[0, 7], _W_BY_S[2, 1], _W_BY_S[3, 5], _W_BY_S[5, 3] = 1.0, -1.0, 1.0, -1.0


class _RankTwo:
    """``F̂ = U diag(1, s, 0) Vᵀ`` (normalised coordinates) and ``F = T_lᵀ F̂ T_r`` (pixels).

    Kept as ``A = T_lᵀ U``, ``B = T_rᵀ V`` (the rotations act on the right: ``A ← A R(ω')``), so that
    ``F = A diag(1, s, 0) Bᵀ`` and every derivative is a sum of outer products ``a_i b_jᵀ``.
    """

    def __init__(self, F_hat: np.ndarray, T_l: np.ndarray, T_r: np.ndarray, svd=None):
        U, sv, Vt = np.linalg.svd(F_hat) if svd is None else svd
        self.A, self.B = T_l.T @ U, T_r.T @ Vt.T
        s0, s1 = float(sv[0]), float(sv[1])
        self.s = s1 / s0 if s0 > 0 else 0.0

    def pixels(self) -> np.ndarray:
        return (self.A * (1.0, self.s, 0.0)) @ self.B.T

    def moved(self, step: np.ndarray) -> "_RankTwo":
        w = step.tolist()
        out = object.__new__(_RankTwo)
        out.A, out.B = self.A @ _rotation(w[0], w[1], w[2]), self.B @ _rotation(w[3], w[4], w[5])
        out.s = self.s + w[6]
        return out

    def derivative(self) -> np.ndarray:
        """``d vec(F_pixels) / d p`` (9, 7) at the current point (ω', ω'', s).

        ``U [e_k]× diag(1, s, 0) Vᵀ`` (k = 0, 1, 2: ``s u₂v₁ᵀ``, ``−u₂v₀ᵀ``, ``u₁v₀ᵀ − s u₀v₁ᵀ``),
        ``U diag(1, s, 0) [e_k]×ᵀ Vᵀ`` (``s u₁v₂ᵀ``, ``−u₀v₂ᵀ``, ``u₀v₁ᵀ − s u₁v₀ᵀ``) and ``u₁v₁ᵀ``, each
        mapped to pixels as ``a_i b_jᵀ``: one product of the 7 × 9 combination with the nine outer products.
        """
        K = np.einsum("pi,qj->ijpq", self.A, self.B).reshape(9, 9)  # row 3 i + j: vec(a_i b_jᵀ)
        return ((_W_CONSTANT + self.s * _W_BY_S) @ K).T


def _sign_normalised(F: np.ndarray) -> tuple[np.ndarray, float]:
    """``(F / ‖F‖ · sign, sign / ‖F‖)`` with the largest-magnitude entry positive."""
    fv = F.ravel()
    n = math.sqrt(float(fv @ fv))  # = np.linalg.norm(F), without its wrapper
    f = F / n
    vals = f.ravel().tolist()
    magnitudes = [abs(v) for v in vals]
    largest = vals[magnitudes.index(max(magnitudes))]  # the first of the largest, as np.argmax
    if largest < 0:
        return -f, -1.0 / n
    return f, 1.0 / n


def _normalised_tangent(F_pix: np.ndarray, D_pix: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Printed ``F``, the derivative of its entries by the parameters ``D = k (I − f fᵀ) D_pix`` (9, 7), and ``k``."""
    f, k = _sign_normalised(F_pix)
    fv = f.ravel()
    return f, k * (D_pix - np.outer(fv, fv @ D_pix)), k


def _checked_points(xl, xr) -> tuple[np.ndarray, np.ndarray] | str:
    try:
        a = np.asarray(xl, dtype=float).reshape(-1, 2)
        b = np.asarray(xr, dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        return "the points must be arrays of shape (N, 2)"
    if a.shape != b.shape:
        return f"left and right points differ in shape: {a.shape} and {b.shape}"
    if len(a) < MIN_POINTS:
        return f"at least {MIN_POINTS} homologous points are needed, got {len(a)}"
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return "the point coordinates contain non-finite values"
    return a, b


def _start(a: np.ndarray, b: np.ndarray, F0, normalisation=None, start_svd=None) -> tuple | str:
    """``(F̂0, T_l, T_r, svd)`` from a given ``F0`` or the linear solution; a message when degenerate.

    ``normalisation``: ``(T_l, T_r)`` to work in instead of the points' own Hartley similarities. ``svd``: the
    SVD ``(U, sv, Vt)`` of the start in those normalised coordinates when it is known (``start_svd``, or the linear
    solution computed here in them), else None and ``F̂0`` (unit norm) to decompose.
    """
    try:
        T_l, T_r = normalisation if normalisation is not None else (hartley_normalisation(a), hartley_normalisation(b))
        if F0 is None:
            if normalisation is None:
                F0, start_svd = fundamental_and_svd_from_checked_pixels(a, b, normalisation=(T_l, T_r))
            else:  # the linear solution in the points' own normalisation, refined in the given one
                F0, start_svd = fundamental_from_checked_pixels(a, b), None
        F0 = np.asarray(F0, dtype=float).reshape(3, 3)
    except ValueError as exc:
        return f"the linear solution the refinement starts from is degenerate: {exc}"
    if not np.isfinite(F0).all() or not F0.any():
        return "the start F is zero or not finite"
    if start_svd is not None:
        return None, T_l, T_r, start_svd
    F_hat = _similarity_inverse(T_l).T @ F0 @ _similarity_inverse(T_r)
    return F_hat / np.linalg.norm(F_hat), T_l, T_r, None


def _similarity_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of Hartley's ``[[k, 0, −k cx], [0, k, −k cy], [0, 0, 1]]``: ``[[1/k, 0, cx], [0, 1/k, cy], [0, 0, 1]]``."""
    k = float(T[0, 0])
    return np.array([[1.0 / k, 0.0, -T[0, 2] / k], [0.0, 1.0 / k, -T[1, 2] / k], [0.0, 0.0, 1.0]])


# -----------------------------------------------------------------------------------------
# the Sampson estimate
# -----------------------------------------------------------------------------------------
def refine_fundamental(xl, xr, F0=None, max_iterations: int = 50,
                       decrement_tolerance: float | None = None, normalisation=None,
                       start_svd=None) -> OptimalEstimate:
    """The rank-2 ``F`` of minimum Sampson error over all points, started from the linear solution.

    Parameters
    ----------
    xl, xr : array_like (N, 2)
        Measured pixel coordinates, left and right image, N ≥ 8 (basic points included, as
        ordinary measurements).
    F0 : array_like (3, 3), optional
        Start (``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``); default the normalised linear solution
        (:func:`apdesk.core.correlation.fundamental_from_checked_pixels`, the paper's least
        squares of (2.1.3)).
    max_iterations : int
        LM iteration limit.
    decrement_tolerance : float, optional
        Stop (converged) when the Gauss–Newton decrement ``gᵀ(JᵀJ)⁻¹g`` is at most this many σ₀²;
        default :data:`_DECREMENT_TOLERANCE` (1e-6: within 1e-3 σ of the minimum).
    normalisation : (ndarray (3, 3), ndarray (3, 3)), optional
        The similarities ``(T_l, T_r)`` of the normalised coordinates the parameters live in; default the
        Hartley normalisation of these points (:func:`apdesk.core.correlation.hartley_normalisation`). The
        solve passes the ones its linear ``F`` was computed with (the same matrices, computed once); the
        mis-click check those of its first round (any similarity of that scale serves: the minimum is the
        same, only the parameters' conditioning depends on it).
    start_svd : (ndarray (3, 3), ndarray (3,), ndarray (3, 3)), optional
        ``(U, sv, Vt)`` with ``U diag(sv) Vt ∝ T_l⁻ᵀ F0 T_r⁻¹`` (positive factor, ``sv[2] = 0``): the SVD of ``F0`` in the normalised
        coordinates of ``normalisation``, as :func:`apdesk.core.correlation.fundamental_and_svd_from_checked_pixels`
        returns it with ``F0``; the refinement starts from it instead of decomposing ``F0`` again. Needs ``F0`` and
        ``normalisation``.

    Returns
    -------
    OptimalEstimate
        Tests false (``too_few_points``, ``bad_input``, ``degenerate_configuration``) instead of raising.

    Notes
    -----
    Minimises ``Σ e_i²`` with ``e_i`` the Sampson error (H&Z Eq. (11.9), 11.4.3) over the
    7 parameters of ``F̂ = U R(ω') diag(1, s, 0) (V R(ω''))ᵀ`` (H&Z A6.9) by
    Levenberg–Marquardt (H&Z A6.2). Exact data (RMS error ≤ :data:`EXACT_DATA_PX` at the
    start) return the start unchanged: it is already the minimum. Covariance: H&Z Result
    5.10, ``Σ_p = σ₀² (JᵀJ)⁻¹``, ``σ₀² = Σ e_i² / (n − 7)``.
    """
    method = "optimal"
    checked = _checked_points(xl, xr)
    if isinstance(checked, str):
        return _failed(method, "too_few_points" if "needed" in checked else "bad_input", checked)
    a, b = checked
    if start_svd is not None and (F0 is None or normalisation is None):
        return _failed(method, "bad_input", "start_svd needs F0 and its normalisation")
    start = _start(a, b, F0, normalisation, start_svd)
    if isinstance(start, str):
        return _failed(method, "degenerate_configuration", start)
    F_hat, T_l, T_r, svd = start
    coords = _coordinate_rows(a, b)
    tolerance = _DECREMENT_TOLERANCE if decrement_tolerance is None else float(decrement_tolerance)
    with np.errstate(all="ignore"):
        state = _RankTwo(F_hat, T_l, T_r, svd)
        D = state.derivative()
        e, J = _sampson_and_jacobian(state.pixels(), D, coords)
        return _minimised(method, state, D, e, J, coords, tolerance, max_iterations, F0)


def refine_subset(estimate: OptimalEstimate, keep, decrement_tolerance: float | None = None,
                  max_iterations: int = 50) -> OptimalEstimate:
    """:func:`refine_fundamental` on some of an estimate's points, continued from where the estimate stopped.

    Parameters
    ----------
    estimate : OptimalEstimate
        A successful estimate of :func:`refine_fundamental` (or of this function).
    keep : array_like of bool, shape (n,)
        Which of its fitted points (in its order) stay; at least 8.
    decrement_tolerance, max_iterations :
        As :func:`refine_fundamental`.

    Returns
    -------
    OptimalEstimate
        The minimum Sampson error of the kept points, started at the estimate's own parameters: the Sampson
        errors and Jacobian of the kept points there are the estimate's rows (no new start, no SVD, no first
        evaluation). The mis-click check sets points aside this way round after round.
    """
    method = "optimal"
    state, sign = estimate.lm_state
    if state is None or estimate.fitted_coordinates is None or estimate.jacobian is None:
        return _failed(method, "bad_input", "the estimate cannot be continued (no parameters kept)")
    keep = np.asarray(keep, dtype=bool).ravel()
    if keep.shape != (estimate.fitted_coordinates.shape[1],):
        return _failed(method, "bad_input", "keep must have one entry per fitted point")
    if int(keep.sum()) < MIN_POINTS:
        return _failed(method, "too_few_points", f"at least {MIN_POINTS} homologous points are needed, "
                                                 f"got {int(keep.sum())}")
    # the (7, n) rows of the Jacobian and the (6, n) coordinate rows, kept C-contiguous (numpy's column selection
    # returns Fortran order, which makes every later whole-row operation several times slower)
    e, J = estimate.residuals_px[keep], np.ascontiguousarray(estimate.jacobian.T[:, keep]).T
    coords = np.ascontiguousarray(estimate.fitted_coordinates[:, keep])
    if sign < 0:  # back to the parameters' own sign (undo the printed normalisation's)
        e, J = -e, -J
    tolerance = _DECREMENT_TOLERANCE if decrement_tolerance is None else float(decrement_tolerance)
    with np.errstate(all="ignore"):
        return _minimised(method, state, state.derivative(), e, J, coords, tolerance, max_iterations, None)


def _minimised(method: str, state: "_RankTwo", D: np.ndarray, e: np.ndarray, J: np.ndarray, coords: np.ndarray,
               tolerance: float, max_iterations: int, F0) -> OptimalEstimate:
    """Levenberg–Marquardt from ``state`` (its derivative ``D``, errors ``e`` and Jacobian ``J`` of the points
    ``coords``) to the minimum Sampson error, and the estimate there (:func:`refine_fundamental`'s Notes).

    ``F0``: the start as given by the caller, returned digit for digit when no iteration moves it (None: the
    state's own ``F``). Runs under ``np.errstate(all="ignore")``.
    """
    n = coords.shape[1]
    dof = n - 7
    cost = dot_long(e, e)
    if not math.isfinite(cost):
        return _failed(method, "degenerate_configuration", "the Sampson error of the start is not finite")
    exact = math.sqrt(cost / n) <= EXACT_DATA_PX
    iterations, converged, lam = 0, exact, 1e-4
    JtJ = None  # JᵀJ of the current J, once formed
    while not converged and iterations < max_iterations:
        JtJ, g = J.T @ J, J.T @ e
        minus_g = -g
        try:  # the Gauss–Newton decrement: how far the minimum is, in σ of the estimate
            decrement = float(minus_g @ np.linalg.solve(JtJ, minus_g))
        except np.linalg.LinAlgError:
            decrement = math.inf
        if decrement <= tolerance * cost / max(dof, 1):
            converged = True
            break
        iterations += 1
        diagonal = JtJ.diagonal()
        damping = diagonal + 1e-12 * (float(diagonal.sum()) / 7.0 + 1e-300)
        for _ in range(16):  # Levenberg–Marquardt: raise λ until the cost goes down
            try:
                step = np.linalg.solve(JtJ + _EYE_7 * (lam * damping), minus_g)  # JᵀJ + λ diag(damping)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            trial = state.moved(step)
            D_t = trial.derivative()
            e_t, J_t = _sampson_and_jacobian(trial.pixels(), D_t, coords)
            cost_t = dot_long(e_t, e_t)
            if cost_t <= cost:  # False for NaN
                break
            lam *= 10.0
        else:
            converged = True  # no step lowers the cost: a minimum to rounding
            break
        decrease = cost - cost_t
        state, D, e, J, cost, lam, JtJ = trial, D_t, e_t, J_t, cost_t, max(lam * 0.1, 1e-12), None
        converged = decrease <= _COST_TOLERANCE * cost_t or max(map(abs, step.tolist())) <= _STEP_TOLERANCE
    unchanged = iterations == 0 and F0 is not None  # the start stands (exact data, or only assessed)
    F_pix = np.asarray(F0, dtype=float).reshape(3, 3) if unchanged else state.pixels()
    sigma0 = math.sqrt(cost / dof) if dof > 0 else None
    cov9 = cov7 = None
    f, tangent, k = _normalised_tangent(F_pix, D)
    if dof > 0:
        try:
            inverse = np.linalg.inv(J.T @ J if JtJ is None else JtJ)
        except np.linalg.LinAlgError:
            inverse = None
        if inverse is not None and np.isfinite(inverse).all():
            cov7 = sigma0 ** 2 * inverse
            cov9 = tangent @ cov7 @ tangent.T
            cov9 = 0.5 * (cov9 + cov9.T)
    if not np.isfinite(f).all():
        return _failed(method, "degenerate_configuration", "the refined correlation is not finite")
    if unchanged and float(np.abs(f - F_pix).max()) <= 1e-15:
        f = F_pix.copy()  # already in the printed normalisation: keep its digits
    if k < 0:  # the printed sign flips F, and with it the residuals
        e, J = -e, -J
    return OptimalEstimate(F=f, method=method, iterations=iterations, converged=bool(converged),
                           sigma0_px=sigma0, dof=max(dof, 0), cost_px2=cost,
                           residuals_px=e, covariance=cov9, parameter_covariance=cov7,
                           tangent=tangent if np.isfinite(tangent).all() else None,
                           jacobian=J, fitted_coordinates=coords, lm_state=(state, k))


#: The 7 × 7 identity (``JᵀJ + I · (λ d)`` is ``JᵀJ + λ diag(d)`` without building the diagonal matrix).
_EYE_7 = np.eye(7)


def fundamental_by_points(estimate: OptimalEstimate, xl, xr, rows) -> np.ndarray | None:
    """``∂F/∂x`` (k, 9, 4): how the estimate's ``F.ravel()`` moves with the coordinates ``(xl, yl, xr, yr)`` of fitted points.

    Parameters
    ----------
    estimate : OptimalEstimate
        A successful estimate with ``jacobian`` and ``parameter_covariance``.
    xl, xr : array_like (n, 2)
        The points it was fitted to, in its order.
    rows : sequence of int, length k
        Which of them.

    Returns
    -------
    ndarray (k, 9, 4) or None
        First order at the least-squares minimum (H&Z 5.2.3, implicit function): ``∂p/∂x_i =
        −(JᵀJ)⁻¹ J_iᵀ ∂e_i/∂x_i`` with ``∂e_i/∂x_i`` the unit gradient of the Sampson error by the point,
        then ``∂F/∂x_i = tangent · ∂p/∂x_i``. ``None`` without the covariance. With it the covariance of a
        quantity that depends on ``F`` *and* on some of the fitted points (e.g. G3's parallax against
        the plane G0G1G2) gets the correlation between the two.
    """
    if (estimate.jacobian is None or estimate.parameter_covariance is None or estimate.tangent is None
            or not estimate.sigma0_px):
        return None
    a = np.asarray(xl, dtype=float).reshape(-1, 2)
    b = np.asarray(xr, dtype=float).reshape(-1, 2)
    rows = np.asarray(rows, dtype=int)
    F = estimate.F
    hl, hr = _homogeneous(a[rows]), _homogeneous(b[rows])
    grad = np.column_stack([(hr @ F.T)[:, :2], (hl @ F)[:, :2]])  # ∂(xlᵀ F xr)/∂(xl, yl, xr, yr)
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    unit = grad / np.where(norm > 0, norm, 1.0)
    inv_JtJ = estimate.parameter_covariance / estimate.sigma0_px ** 2
    dp = -np.einsum("pq,kq,kc->kpc", inv_JtJ, estimate.jacobian[rows], unit)  # (k, 7, 4)
    return np.einsum("fp,kpc->kfc", estimate.tangent, dp)


def assess_fundamental(xl, xr, F, method: str = "linear", normalisation=None, start_svd=None) -> OptimalEstimate:
    """σ₀ and dof of a given ``F`` (e.g. the linear solution), without refining it; no covariance.

    The Sampson errors of all points under ``F`` give ``σ₀² = Σ e_i² / (n − 7)``. The covariance of F
    (H&Z Result 5.10) holds at the minimum of the geometric error only: evaluated at the linear solution
    it understated the spread of the epipoles 25× on the Merton demo (Monte Carlo: σ_x 45.5 px against
    1.8 px from the formula; the optimal estimate's formula gives 30.6 px against 30.8 px), so the
    estimate returned has ``covariance = None`` — no epipole σ, no epipolar band, ``F_covariance`` null —
    rather than a wrong one. Its ``jacobian`` and ``parameter_covariance`` stay for the mis-click
    check's leverages. ``F`` is returned unchanged; ``iterations = 0``, ``converged`` True (a closed form).
    ``normalisation``, ``start_svd``: as :func:`refine_fundamental` (the parametrisation the Jacobian is taken in).
    """
    est = refine_fundamental(xl, xr, F0=F, max_iterations=0, normalisation=normalisation, start_svd=start_svd)
    if est:
        est.method, est.converged = method, True
        est.covariance, est.linearised_covariance = None, est.covariance
    else:
        est.method = method
    return est


# -----------------------------------------------------------------------------------------
# the gold standard (H&Z 11.4.1, sparse LM A6.3)
# -----------------------------------------------------------------------------------------
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _triangulate(P1: np.ndarray, P2: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Linear triangulation (H&Z 12.2) of ``(N, 2)`` pairs: homogeneous ``(N, 4)``."""
    A = np.stack([x1[:, 0, None] * P1[2] - P1[0], x1[:, 1, None] * P1[2] - P1[1],
                  x2[:, 0, None] * P2[2] - P2[0], x2[:, 1, None] * P2[2] - P2[1]], axis=1)
    return np.linalg.svd(A)[2][:, -1, :]


def _project(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = X @ P[:, :3].T + P[:, 3]
    return h[:, :2] / h[:, 2:3], h


def gold_standard_fundamental(xl, xr, F0=None, max_iterations: int = 100) -> OptimalEstimate:
    """The maximum-likelihood ``F``: minimum reprojection error of all four coordinates (H&Z 11.4.1).

    Parameters
    ----------
    xl, xr : array_like (N, 2)
        Measured pixels, N ≥ 8.
    F0 : array_like (3, 3), optional
        Start; default the Sampson estimate of :func:`refine_fundamental`.

    Returns
    -------
    OptimalEstimate
        ``method = "gold_standard"``; ``cost_px2 = Σ ‖x − x̂‖²`` over both images, ``σ₀² = cost / (n − 7)``;
        no covariance (use the Sampson estimate's).

    Notes
    -----
    Cameras ``P' = [I | 0]``, ``P'' = [[e'']× Fᵀ | e'']`` (H&Z Result 9.14, with ``Fᵀ`` since
    apdesk writes ``xlᵀ F xr = 0``), points triangulated from the Sampson-corrected pairs
    (H&Z 12.2), then Levenberg–Marquardt over the 12 entries of ``P''`` and the 3n point
    coordinates, the points eliminated by the Schur complement (H&Z A6.3, Algorithm A6.4).
    Computed in Hartley-normalised coordinates, residuals weighted back to pixels.
    """
    method = "gold_standard"
    checked = _checked_points(xl, xr)
    if isinstance(checked, str):
        return _failed(method, "too_few_points" if "needed" in checked else "bad_input", checked)
    a, b = checked
    if F0 is None:
        first = refine_fundamental(a, b)
        if not first:
            return _failed(method, first.error_code, first.error_message)
        F0 = first.F
    start = _start(a, b, F0)
    if isinstance(start, str):
        return _failed(method, "degenerate_configuration", start)
    F_hat, T_l, T_r, _ = start
    n = len(a)
    kl, kr = T_l[0, 0], T_r[0, 0]  # pixel distance = normalised distance / k
    with np.errstate(all="ignore"):
        ml = _homogeneous(a) @ T_l.T
        mr = _homogeneous(b) @ T_r.T
        ml, mr = ml[:, :2], mr[:, :2]
        F_hz = F_hat.T  # x_rᵀ F_hz x_l = 0
        e_r = np.linalg.svd(F_hz)[0][:, -1]  # F_hzᵀ e'' = 0
        P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
        P2 = np.hstack([_skew(e_r) @ F_hz, e_r[:, None]])
        # corrected pairs (Sampson steps on the normalised F) to triangulate from
        cl, cr = ml.copy(), mr.copy()
        for _ in range(3):
            hl_, hr_ = _homogeneous(cl), _homogeneous(cr)
            g_l, g_r = hr_ @ F_hat.T, hl_ @ F_hat
            res = np.einsum("ij,ij->i", hl_, g_l)
            nrm = g_l[:, 0] ** 2 + g_l[:, 1] ** 2 + g_r[:, 0] ** 2 + g_r[:, 1] ** 2
            k = np.where(nrm > 0, res / np.where(nrm > 0, nrm, 1.0), 0.0)
            cl, cr = cl - k[:, None] * g_l[:, :2], cr - k[:, None] * g_r[:, :2]
        Xh = _triangulate(P1, P2, cl, cr)
        if np.any(np.abs(Xh[:, 3]) < 1e-12 * np.abs(Xh).max(axis=1)):
            return _failed(method, "degenerate_configuration", "a point triangulates at infinity in the projective frame")
        X = Xh[:, :3] / Xh[:, 3:4]
        p = P2.ravel() / np.linalg.norm(P2)
        weight = np.array([kl, kl, kr, kr])

        def residuals(p_vec, X_pts):
            P = p_vec.reshape(3, 4)
            left = X_pts[:, :2] / X_pts[:, 2:3]
            right, _ = _project(P, X_pts)
            return (np.hstack([left - ml, right - mr]) / weight).ravel()

        r = residuals(p, X)
        cost = float(r @ r)
        if not math.isfinite(cost):
            return _failed(method, "degenerate_configuration", "the start of the bundle is not finite")
        lam, iterations, converged = 1e-3, 0, False
        while iterations < max_iterations:
            P = p.reshape(3, 4)
            h = X @ P[:, :3].T + P[:, 3]
            # Jacobians (N, 4, 12) by P'' and (N, 4, 3) by X, weighted
            A = np.zeros((n, 4, 12))
            Xh1 = np.column_stack([X, np.ones(n)])
            for row in range(2):
                A[:, 2 + row, 4 * row:4 * row + 4] = Xh1 / h[:, 2:3]
                A[:, 2 + row, 8:12] = -(h[:, row] / h[:, 2] ** 2)[:, None] * Xh1
            B = np.zeros((n, 4, 3))
            z = X[:, 2]
            B[:, 0, 0] = 1.0 / z
            B[:, 0, 2] = -X[:, 0] / z ** 2
            B[:, 1, 1] = 1.0 / z
            B[:, 1, 2] = -X[:, 1] / z ** 2
            for row in range(2):
                B[:, 2 + row, :] = (P[row, :3][None, :] / h[:, 2:3]) - (h[:, row] / h[:, 2] ** 2)[:, None] * P[2, :3]
            A /= weight[None, :, None]
            B /= weight[None, :, None]
            rr = r.reshape(n, 4)
            U = np.einsum("nij,nik->jk", A, A)
            V = np.einsum("nij,nik->njk", B, B)
            W = np.einsum("nij,nik->njk", A, B)
            ga = np.einsum("nij,ni->j", A, rr)
            gb = np.einsum("nij,ni->nj", B, rr)
            improved = False
            for _ in range(12):
                Ud = U + lam * np.diag(np.diag(U) + 1e-12)
                Vd = V + lam * (np.eye(3)[None] * (np.einsum("nii->ni", V)[:, :, None] + 1e-12))
                try:
                    Vinv = np.linalg.inv(Vd)
                    WV = np.einsum("njk,nkl->njl", W, Vinv)
                    S = Ud - np.einsum("njl,nml->jm", WV, W)
                    rhs = -(ga - np.einsum("njl,nl->j", WV, gb))
                    da = np.linalg.solve(S, rhs)
                except np.linalg.LinAlgError:
                    lam *= 10.0
                    continue
                db = -np.einsum("njk,nk->nj", Vinv, gb + np.einsum("nkj,k->nj", W, da))
                p_t, X_t = p + da, X + db
                r_t = residuals(p_t, X_t)
                cost_t = float(r_t @ r_t)
                if math.isfinite(cost_t) and cost_t <= cost:
                    decrease = cost - cost_t
                    cost_before = cost
                    nrm_p = np.linalg.norm(p_t)
                    p, X, r, cost = p_t / nrm_p, X_t, r_t, cost_t
                    # rescaling P'' leaves the projections unchanged: keep ‖P''‖ = 1
                    lam, improved = max(lam / 10.0, 1e-12), True
                    break
                lam *= 10.0
            iterations += 1
            if not improved:
                converged = True
                break
            if decrease <= _COST_TOLERANCE * max(cost_before, 1e-300):
                converged = True
                break
        P = p.reshape(3, 4)
        F_hat_out = (_skew(P[:, 3]) @ P[:, :3]).T
        F_pix = T_l.T @ F_hat_out @ T_r
    if not np.all(np.isfinite(F_pix)) or not F_pix.any():
        return _failed(method, "degenerate_configuration", "the bundle diverged")
    f, _ = _sign_normalised(F_pix)
    dof = n - 7
    return OptimalEstimate(F=f, method=method, iterations=iterations, converged=bool(converged),
                           sigma0_px=math.sqrt(cost / dof) if dof > 0 else None, dof=max(dof, 0),
                           cost_px2=cost, residuals_px=sampson_distances(f, a, b))


# -----------------------------------------------------------------------------------------
# propagation: epipoles, the epipolar line's distance, the band
# -----------------------------------------------------------------------------------------
def _epipole_pixel(F: np.ndarray, side: str) -> np.ndarray:
    M = F.T if side == "left" else F
    return np.linalg.svd(M)[2][-1]


def epipole_covariance(F, covariance, side: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The pixel epipole ``(2,)`` of one image and its 2 × 2 covariance, or ``None`` at infinity.

    ``Fᵀ e' = 0`` (left), ``F e'' = 0`` (right) (the pixel form of (2.1.6)). First-order
    propagation (H&Z 5.2.1): ``Σ_e = J Σ_F Jᵀ`` with ``J`` the derivative of the epipole's
    pixel position by the nine entries of ``F`` (central differences on the null vector).
    An epipole at infinity (weight ≤ 1e-9 of its norm, near-normal pairs) has no finite
    position and no covariance: ``None`` — the homogeneous epipole of the solution stands.
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    if covariance is None:
        return None
    cov = np.asarray(covariance, dtype=float).reshape(9, 9)

    def position(Fv: np.ndarray) -> np.ndarray | None:
        w = _epipole_pixel(Fv.reshape(3, 3), side)
        if abs(w[2]) <= 1e-9 * np.linalg.norm(w):
            return None
        return w[:2] / w[2]

    e = position(F.ravel())
    if e is None:
        return None
    h = 1e-7
    J = np.zeros((2, 9))
    for k in range(9):
        dF = np.zeros(9)
        dF[k] = h
        plus, minus = position(F.ravel() + dF), position(F.ravel() - dF)
        if plus is None or minus is None:
            return None
        J[:, k] = (plus - minus) / (2 * h)
    out = J @ cov @ J.T
    if not np.all(np.isfinite(out)):
        return None
    return e, 0.5 * (out + out.T)


def epipolar_distance_sigma(F, covariance, sigma0_px: float, point, side: str, at) -> np.ndarray:
    """σ (px) of the signed distance of points ``at`` from the epipolar line of ``point``.

    Parameters
    ----------
    F : array_like (3, 3)
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``.
    covariance : array_like (9, 9)
        Covariance of ``F.ravel()`` (:attr:`OptimalEstimate.covariance`).
    sigma0_px : float
        σ₀ of one measured coordinate.
    point : array_like (2,)
        The measured point whose epipolar line is meant, in the image ``side``.
    side : {"left", "right"}
        The image of ``point``; the line lies in the other image.
    at : array_like (M, 2)
        Positions in the other image.

    Returns
    -------
    ndarray (M,)
        ``sqrt(g_Fᵀ Σ_F g_F + σ₀² ‖∂d/∂point‖² + σ₀²)``: the line's uncertainty from ``F``,
        from the measured ``point``, and the measurement noise of a point at ``at`` — the
        spread of a homologous point measured there (H&Z 5.2.1, first order).
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    cov = np.asarray(covariance, dtype=float).reshape(9, 9)
    x = np.append(np.asarray(point, dtype=float).reshape(2), 1.0)
    y = _homogeneous(np.asarray(at, dtype=float).reshape(-1, 2))
    if side == "left":  # line in the right image: l = Fᵀ x;  d = yᵀ l / ‖l₀₁‖;  ∂l_k/∂F_jk = x_j
        line = F.T @ x
        dl_dF = np.einsum("j,kl->kjl", x, np.eye(3)).reshape(3, 9)  # l_k = Σ_j F_jk x_j
        dl_dx = F.T[:, :2]
    else:  # line in the left image: l = F x
        line = F @ x
        dl_dF = np.einsum("kj,l->kjl", np.eye(3), x).reshape(3, 9)  # l_k = Σ_l F_kl x_l
        dl_dx = F[:, :2]
    nrm = math.hypot(line[0], line[1])
    if not nrm > 0:
        return np.full(len(y), np.finfo(float).max)
    d = y @ line / nrm
    # ∂d/∂l = y / nrm − d · (l0, l1, 0) / nrm²
    dd_dl = y / nrm - d[:, None] * np.array([line[0], line[1], 0.0]) / nrm ** 2
    g_F = dd_dl @ dl_dF  # (M, 9)
    g_x = dd_dl @ dl_dx  # (M, 2)
    var = np.einsum("mi,ij,mj->m", g_F, cov, g_F) + sigma0_px ** 2 * (np.sum(g_x * g_x, axis=1) + 1.0)
    return np.sqrt(np.maximum(var, 0.0))


def pair_distance_sigma(F, covariance, sigma0_px: float, xl, xr) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For pairs: the signed distance of ``xr`` from the epipolar line of ``xl``, its σ, and the gradient by ``F``.

    The vectorised form of :func:`epipolar_distance_sigma` for ``N`` pairs at once (one line per pair,
    ``side="left"``): line ``l = Fᵀ xl``, ``d = xrᵀ l / ‖l₀₁‖``,
    ``σ² = g_Fᵀ Σ_F g_F + σ₀² (‖∂d/∂xl‖² + 1)``.

    Parameters
    ----------
    F : array (3, 3); covariance : array (9, 9); sigma0_px : float
    xl, xr : array (N, 2)
        Left points and the right positions to judge.

    Returns
    -------
    d (N,), sigma (N,), g_F (N, 9)
        Pixels; ``g_F`` the derivative of ``d`` by ``F.ravel()`` (the line's part of the spread).
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    cov = np.asarray(covariance, dtype=float).reshape(9, 9)
    hl = _homogeneous(np.asarray(xl, dtype=float).reshape(-1, 2))
    hr = _homogeneous(np.asarray(xr, dtype=float).reshape(-1, 2))
    line = hl @ F  # (N, 3): l_k = Σ_j xl_j F_jk
    nrm = np.hypot(line[:, 0], line[:, 1])
    nrm = np.where(nrm > 0, nrm, np.nan)
    d = np.einsum("ij,ij->i", hr, line) / nrm
    dd_dl = hr / nrm[:, None]
    dd_dl[:, :2] -= (d / nrm ** 2)[:, None] * line[:, :2]
    g_F = (hl[:, :, None] * dd_dl[:, None, :]).reshape(len(hl), 9)  # ∂d/∂F_jk = xl_j ∂d/∂l_k
    g_x = dd_dl @ F.T[:, :2]  # ∂d/∂xl (N, 2)
    var = np.einsum("mi,ij,mj->m", g_F, cov, g_F) + sigma0_px ** 2 * (np.sum(g_x * g_x, axis=1) + 1.0)
    return d, np.sqrt(np.maximum(var, 0.0)), g_F


def band_quantile(dof: int, level: float = 0.95) -> float:
    """Half-width in σ of a two-sided ``level`` band with σ₀ estimated on ``dof`` degrees of freedom.

    Student's t quantile ``t_{(1+level)/2}(dof)`` (1.96 for many points, 2.31 with dof = 8); the normal
    quantile without redundancy information (``dof`` < 1 returns ∞ — no band).
    """
    return student_t_quantile(0.5 + 0.5 * level, int(dof))


def epipolar_band(F, covariance, sigma0_px: float, point, side: str, x_range: tuple[float, float],
                  y_range: tuple[float, float], samples: int = 64,
                  dof: int | None = None) -> dict[str, np.ndarray] | None:
    """The 95 % band of the epipolar line of ``point`` in the other image, as two bounding curves.

    Parameters
    ----------
    F, covariance, sigma0_px, point, side :
        As in :func:`epipolar_distance_sigma`.
    x_range, y_range : (float, float)
        The other image's extent in pixels (e.g. ``(-0.5, W − 0.5)``, ``(-0.5, H − 0.5)``).
    samples : int
        Points along the line.
    dof : int, optional
        Degrees of freedom of σ₀ (:attr:`OptimalEstimate.dof`): the half-width is then Student's
        :func:`band_quantile` (2.31 σ with dof = 8); without it the normal 1.96 σ.

    Returns
    -------
    dict or None
        ``{"centre": (S, 2), "lower": (S, 2), "upper": (S, 2), "sigma": (S,)}`` pixels: the line
        clipped to the image, and its offsets by ``∓ q · σ`` along the line's unit normal (``q`` the 95 %
        quantile);
        ``None`` when the line misses the image (or ``point`` is at the epipole).
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    x = np.append(np.asarray(point, dtype=float).reshape(2), 1.0)
    line = F.T @ x if side == "left" else F @ x
    nrm = math.hypot(line[0], line[1])
    if not nrm > 0 or not np.all(np.isfinite(line)):
        return None
    a, b, c = line / nrm
    (x0, x1), (y0, y1) = x_range, y_range
    ends = []
    if abs(b) > 1e-12:
        for xe in (x0, x1):
            ye = -(a * xe + c) / b
            if y0 <= ye <= y1:
                ends.append((xe, ye))
    if abs(a) > 1e-12:
        for ye in (y0, y1):
            xe = -(b * ye + c) / a
            if x0 <= xe <= x1:
                ends.append((xe, ye))
    if len(ends) < 2:
        return None
    ends_arr = np.array(ends)
    direction = np.array([-b, a])
    t = ends_arr @ direction
    p0, p1 = ends_arr[int(np.argmin(t))], ends_arr[int(np.argmax(t))]
    s = np.linspace(0.0, 1.0, max(int(samples), 2))[:, None]
    centre = p0 + s * (p1 - p0)
    sigma = epipolar_distance_sigma(F, covariance, sigma0_px, point, side, centre)
    normal = np.array([a, b])
    level_z = BAND_LEVEL_Z if dof is None else band_quantile(dof)
    if not math.isfinite(level_z):
        return None
    return {"centre": centre, "lower": centre - level_z * sigma[:, None] * normal,
            "upper": centre + level_z * sigma[:, None] * normal, "sigma": sigma}
