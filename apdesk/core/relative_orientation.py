"""Relative orientation of two projective bundles and the relative model (Brandstätter 1996, 2.4).

The paper numbers these equations (2.3.0)–(2.3.4) although they stand in subsection 2.4
(ERRATA E21). Given the epipoles, the images ``u3`` of G3 and a point ``y_A`` of the
epipolar axis (the base line):

a) left bundle: ``μ'1 = μ'2`` and ``y_A`` projects to the left epipole (2.3.0)/(2.3.2);
b) right bundle: ``y_A`` and the left centre ``y'0`` both project to the right epipole
   (2.3.3) and the interdependences after it (E22–E25);
c) the relative model by spatial intersection (2.3.4), Table 2.3 (E26).

The main routine uses the *homogeneous* form of the conditions (ERRATA reading guide,
item 4): ``M*(μ) y_A ∝ w`` is ``[w]× L(y_A) μ = 0`` with ``M*(μ) y = L(y) (μ0, μ1, μ2, μ3)``,
solved by SVD, so epipoles at infinity (``w0 = 0``) need no special case. The paper's
closed forms are kept (:func:`left_bundle_closed_form`, :func:`right_bundle_closed_form`)
and agree to ~1e-13 for finite epipoles.

Gauge: all relative models are projectively equivalent. The gauge freedom is the
projectivity fixing G0..G3, which scales ``μ_j → μ_j h0 / h_j`` in *both* bundles, so the
ratios ``r_j = μ''_j / μ'_j`` are invariants of the data; :func:`choose_axis_point` uses
them to pick a well-conditioned gauge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apdesk.core.conventions import INFINITY_TOLERANCE, is_at_infinity
from apdesk.core.projective import M_star_from_mu, centre_homogeneous_from_M_star, project_to_image_homogeneous

#: Default depth ratio of the gauge chosen by :func:`choose_axis_point` (the paper's
#: example has μ ≈ 0.66–0.71).
MU_REFERENCE = 0.7


class RelativeOrientationError(ValueError):
    """Relative orientation is impossible for this input; ``code`` names the reason."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class RelativeOrientation:
    """The two oriented projective bundles in the system of the basic points.

    Attributes
    ----------
    mu_left, mu_right : ndarray, shape (3,)
        ``(μ1, μ2, μ3)`` with ``μ0 = 1``; ``mu_left[0] == mu_left[1]`` (gauge μ'1 = μ'2).
    centre_left, centre_right : ndarray, shape (3,)
        Affine centres ``y'0``, ``y''0``.
    M_star_left, M_star_right : ndarray, shape (3, 4)
        Core matrices (1.2.3).
    axis_point : ndarray, shape (3,)
        The point ``y_A`` of the epipolar axis that fixed the gauge.
    u3_left, u3_right : ndarray, shape (2,)
        Images of G3 used.
    consistency : float
        ``σ_min / σ_max`` of the right-bundle system (4 conditions, 3 unknowns): 0 for
        exactly consistent data; grows when epipoles, ``u3`` and ``y_A`` disagree.
    """

    mu_left: np.ndarray
    mu_right: np.ndarray
    centre_left: np.ndarray
    centre_right: np.ndarray
    M_star_left: np.ndarray
    M_star_right: np.ndarray
    axis_point: np.ndarray
    u3_left: np.ndarray
    u3_right: np.ndarray
    consistency: float = 0.0


def _cross_matrix(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _homogeneous_point(y) -> np.ndarray:
    """(3,) affine → (4,) with weight 1; (4,) is taken as homogeneous ``(t, y1, y2, y3)``."""
    v = np.asarray(y, dtype=float).reshape(-1)
    if v.shape == (3,):
        v = np.r_[1.0, v]
    if v.shape != (4,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise RelativeOrientationError("bad_axis_point", f"a point must have 3 (affine) or 4 (homogeneous) finite components, got {np.shape(y)}")
    return v


def _epipole(w, name: str) -> np.ndarray:
    v = np.asarray(w, dtype=float).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise RelativeOrientationError("bad_epipole", f"{name} must be a finite non-zero homogeneous 3-vector (w0, w1, w2)")
    return v / np.linalg.norm(v)


def _u3(u3, name: str) -> np.ndarray:
    v = np.asarray(u3, dtype=float).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise RelativeOrientationError("bad_u3", f"{name} must be the finite affine image (u31, u32) of G3")
    if abs(v[0]) < 1e-9 or abs(v[1]) < 1e-9:
        raise RelativeOrientationError(
            "g3_coplanar", f"{name} = {v.tolist()}: the image of G3 lies on G0G1 or G0G2 (u31 = 0 or u32 = 0, E09)"
        )
    return v


def mu_design(y_h, u3) -> np.ndarray:
    """``L(y)`` (3, 4) with ``M*(μ) y = L(y) (μ0, μ1, μ2, μ3)ᵀ`` for a homogeneous ``y``.

    ``L = [[y0, y1, y2, y3], [0, y1, 0, u31 y3], [0, 0, y2, u32 y3]]`` with
    ``y0 = t − y1 − y2 − y3`` — the scalar form (2.3.0) of (1.1.6).
    """
    t, y1, y2, y3 = _homogeneous_point(y_h)
    u31, u32 = np.asarray(u3, dtype=float)
    return np.array([[t - y1 - y2 - y3, y1, y2, y3], [0.0, y1, 0.0, u31 * y3], [0.0, 0.0, y2, u32 * y3]])


def _null_vector(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _, s, vt = np.linalg.svd(A)
    return vt[-1], s


def left_bundle(w_left, u3_left, axis_point) -> np.ndarray:
    """``μ' = (μ'1, μ'1, μ'3)`` with ``M*'(μ') y_A ∝ w'`` and ``μ'1 = μ'2`` (homogeneous 2.3.0).

    ``[w']× L(y_A) Q (1, a, b)ᵀ = 0`` with ``Q`` mapping ``(μ0, a, b) → (μ0, a, a, b)``;
    the null vector of this 3 × 3 matrix of rank 2, scaled to ``μ0 = 1``.
    """
    w = _epipole(w_left, "w_left")
    u3 = _u3(u3_left, "u3_left")
    Q = np.array([[1.0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1]])
    G = _cross_matrix(w) @ mu_design(axis_point, u3) @ Q
    G = G / max(np.linalg.norm(G), 1e-300)
    nu, s = _null_vector(G)
    if s[1] <= 1e-10 * s[0] or abs(nu[0]) <= 1e-10:
        raise RelativeOrientationError(
            "axis_point_degenerate",
            "the axis point does not fix the left bundle (it lies on the e3 axis, in the plane y3 = 0, "
            "or the epipole coincides with the image of G3)",
        )
    nu = nu / nu[0]
    return np.array([nu[1], nu[1], nu[2]])


def right_bundle(w_right, u3_right, axis_point, centre_left) -> tuple[np.ndarray, float]:
    """``μ''`` with ``M*''(μ'') y_A ∝ w''`` and ``M*''(μ'') y'0 ∝ w''`` (homogeneous 2.3.3).

    Parameters
    ----------
    axis_point, centre_left : array_like, shape (3,) or (4,)
        Affine or homogeneous points of the base line.

    Returns
    -------
    mu_right : ndarray, shape (3,)
    consistency : float
        ``σ4 / σ1`` of the stacked 6 × 4 system (0 when the four conditions agree).
    """
    w = _epipole(w_right, "w_right")
    u3 = _u3(u3_right, "u3_right")
    W = _cross_matrix(w)
    rows = []
    for y in (axis_point, centre_left):
        block = W @ mu_design(y, u3)
        rows.append(block / max(np.linalg.norm(block), 1e-300))
    G = np.vstack(rows)
    mu, s = _null_vector(G)
    if s[2] <= 1e-10 * s[0]:
        raise RelativeOrientationError(
            "axis_point_degenerate",
            "the right bundle is not fixed: the axis point coincides with a centre or lies on the e3 axis",
        )
    if abs(mu[0]) <= 1e-10 * np.linalg.norm(mu):
        raise RelativeOrientationError("right_bundle_degenerate", "the right bundle has μ''0 = 0 (centre on the plane E)")
    return mu[1:] / mu[0], float(s[3] / s[0])


def _finite_centre(M_star: np.ndarray, side: str) -> np.ndarray:
    c = centre_homogeneous_from_M_star(M_star)
    if c[0] != 1.0:
        raise RelativeOrientationError(
            "centre_at_infinity", f"the {side} centre of projection is at infinity for this axis point; choose another"
        )
    return c[1:].copy()


def relative_orientation(w_left, w_right, u3_left, u3_right, axis_point) -> RelativeOrientation:
    """Relative orientation of the two projective bundles, subsection 2.4 (paper eqs. 2.3.0–2.3.3).

    Parameters
    ----------
    w_left, w_right : array_like, shape (3,)
        Homogeneous epipoles ``(w0, w1, w2)`` (``w0 = 0`` at infinity), e.g. from
        :func:`apdesk.core.epipoles.epipoles_from_correlation`.
    u3_left, u3_right : array_like, shape (2,)
        Image affine coordinates of G3.
    axis_point : array_like, shape (3,)
        ``y_A``, a point of the epipolar axis (see :func:`choose_axis_point`).

    Returns
    -------
    RelativeOrientation

    Raises
    ------
    RelativeOrientationError
        With ``code`` in ``bad_epipole``, ``bad_u3``, ``g3_coplanar``, ``bad_axis_point``,
        ``axis_point_degenerate``, ``right_bundle_degenerate``,
        ``centre_at_infinity``.
    """
    y_A = _homogeneous_point(axis_point)
    if is_at_infinity(y_A):
        raise RelativeOrientationError("bad_axis_point", "the axis point must be finite")
    u3l, u3r = _u3(u3_left, "u3_left"), _u3(u3_right, "u3_right")
    mu_l = left_bundle(w_left, u3l, y_A)
    M_l = M_star_from_mu(mu_l, u3l)
    c_l = _finite_centre(M_l, "left")
    mu_r, consistency = right_bundle(w_right, u3r, y_A, c_l)
    M_r = M_star_from_mu(mu_r, u3r)
    c_r = _finite_centre(M_r, "right")
    return RelativeOrientation(
        mu_left=mu_l, mu_right=mu_r, centre_left=c_l, centre_right=c_r, M_star_left=M_l, M_star_right=M_r,
        axis_point=y_A[1:] / y_A[0], u3_left=u3l, u3_right=u3r, consistency=consistency,
    )


# ---------------------------------------------------------------- the paper's closed forms


def left_bundle_closed_form(u0_left, u3_left, axis_point) -> np.ndarray:
    """``μ'1 = μ'2`` and ``μ'3`` by the closed form (2.3.2) (finite left epipole).

    ``μ'1 = μ'2 = yA0 yA3 (u'01 u'32 − u'02 u'31) / D'``, ``μ'3 = yA0 (yA1 u'02 − yA2 u'01) / D'``,
    ``D' = yA1 yA3 {u'32(1 − u'01) − u'02(1 − u'31)} + yA2 yA3 {−u'31(1 − u'02) + u'01(1 − u'32)}``.
    """
    u01, u02 = np.asarray(u0_left, dtype=float)
    u31, u32 = np.asarray(u3_left, dtype=float)
    yA1, yA2, yA3 = np.asarray(axis_point, dtype=float)
    yA0 = 1.0 - yA1 - yA2 - yA3
    D = yA1 * yA3 * (u32 * (1 - u01) - u02 * (1 - u31)) + yA2 * yA3 * (-u31 * (1 - u02) + u01 * (1 - u32))
    if D == 0.0:
        raise RelativeOrientationError("axis_point_degenerate", "D' = 0 in (2.3.2)")
    m12 = yA0 * yA3 * (u01 * u32 - u02 * u31) / D
    return np.array([m12, m12, yA0 * (yA1 * u02 - yA2 * u01) / D])


def right_bundle_closed_form(u0_right, u3_right, axis_point, centre_left) -> np.ndarray:
    """``μ''`` by (2.3.3) and the interdependences after it (E23–E25; finite right epipole).

    With ``c1 = u''01(1 − u''32) − u''31(1 − u''02)`` and
    ``c2 = u''02(1 − u''31) − u''32(1 − u''01)``, for ``y`` = ``y_A`` and ``y'0``::

        μ''1(y) = {y3 c1 μ''3 + y0 u''01} / (y1 u''00),   μ''2(y) = {y3 c2 μ''3 + y0 u''02} / (y2 u''00).

    Equating ``μ''1(y_A) = μ''1(y'0)`` gives ``μ''3``; the paper's identity makes the
    ``μ''2`` equation give the same value (checked in the tests).
    """
    u01, u02 = np.asarray(u0_right, dtype=float)
    u31, u32 = np.asarray(u3_right, dtype=float)
    u00 = 1.0 - u01 - u02
    a = np.asarray(axis_point, dtype=float)
    b = np.asarray(centre_left, dtype=float)
    a0, b0 = 1.0 - a.sum(), 1.0 - b.sum()
    c1 = u01 * (1 - u32) - u31 * (1 - u02)
    c2 = u02 * (1 - u31) - u32 * (1 - u01)
    denom = c1 * (a[2] * b[0] - b[2] * a[0])
    if u00 == 0.0 or denom == 0.0:
        raise RelativeOrientationError("right_bundle_degenerate", "(2.3.3) is singular (u''00 = 0 or y_A, y'0 on the e3 axis)")
    mu3 = u01 * (b0 * a[0] - a0 * b[0]) / denom
    mu1 = (a[2] * c1 * mu3 + a0 * u01) / (a[0] * u00)
    mu2 = (a[2] * c2 * mu3 + a0 * u02) / (a[1] * u00)
    return np.array([mu1, mu2, mu3])


# ---------------------------------------------------------------- gauge choice


def _point_on_left_ray(M_l: np.ndarray, c_l: np.ndarray, w_l: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The point of the left ray towards the epipole ``w_l`` nearest to ``target`` (affine)."""
    p = np.linalg.pinv(M_l) @ w_l  # M* p = w exactly; p ≠ centre (orthogonal to the null vector)
    d = p[1:] - p[0] * c_l  # direction of the line through c_l and p (homogeneous-safe)
    t = float(d @ (target - c_l)) / float(d @ d)
    return c_l + t * d


def gauge_invariants(w_left, w_right, u3_left, u3_right) -> np.ndarray:
    """The data's gauge invariants ``r_j = μ''_j / μ'_j`` (j = 1, 2, 3), (3,).

    Obtained from one auxiliary gauge (``μ' = (μ_ref, μ_ref, μ_ref)`` and a point of its
    left base ray). Positive ``r_j`` for all j means a gauge exists in which both
    bundles see all four basic points on the same side (a quasi-affine model).
    """
    w_l, w_r = _epipole(w_left, "w_left"), _epipole(w_right, "w_right")
    u3l, u3r = _u3(u3_left, "u3_left"), _u3(u3_right, "u3_right")
    mu_l = np.full(3, MU_REFERENCE)
    M_l = M_star_from_mu(mu_l, u3l)
    c_h = centre_homogeneous_from_M_star(M_l)
    p = np.linalg.pinv(M_l) @ w_l
    mu_r, _ = right_bundle(w_r, u3r, p, c_h)
    return mu_r / mu_l


def _axis_point_for_reference(w_l, u3l, u3r, r, mu_reference: float) -> np.ndarray:
    a = mu_reference / (r[0] * r[1]) ** 0.25
    b = mu_reference / np.sqrt(r[2])
    mu_l = np.array([a, a, b])
    M_l = M_star_from_mu(mu_l, u3l)
    c_l = _finite_centre(M_l, "left")
    c_r = _finite_centre(M_star_from_mu(r * mu_l, u3r), "right")
    return _point_on_left_ray(M_l, c_l, w_l, 0.5 * (c_l + c_r))


def choose_axis_point(w_left, w_right, u3_left, u3_right, u_left=None, u_right=None,
                      mu_reference: float = MU_REFERENCE) -> np.ndarray:
    """A point ``y_A`` of the epipolar axis that gives a well-conditioned relative model.

    The paper leaves ``y_A`` free (any point off the e3 axis and off ``y3 = 0``); all
    choices give projectively equivalent models. The rule used here:

    1. The gauge (the projectivity fixing G0..G3) changes ``μ_j → μ_j h0/h_j`` in both
       bundles, so ``r_j = μ''_j / μ'_j`` are data invariants (:func:`gauge_invariants`).
    2. Choose the gauge with ``μ'1 = μ'2`` whose six ``μ`` are, in the least-squares
       sense of ``log μ``, closest to ``μ_ref``: ``μ'1 = μ'2 = μ_ref / (r1 r2)^¼``,
       ``μ'3 = μ_ref / √r3``, ``μ''_j = r_j μ'_j``. Left and right depth ratios of each
       basic point then have the geometric mean ``μ_ref``; all six are positive, so the
       model is quasi-affine for the basic points and both centres. If all ``μ`` equal
       ``μ_ref`` the centres are ``y0 = (u31, u32, −1) / ((μ_ref − 1) u30)`` with
       ``y00 = μ_ref / (μ_ref − 1)``: finite, at a fixed distance from the plane E
       (restriction b of 1.3) and a few units from the basic tetrahedron (for
       ``μ_ref = 0.7``: ``y00 = −2.33``, as in the paper's example). Nothing here
       depends on the epipoles being finite.
    3. ``μ_ref = 0.7`` (centres beyond the face G1G2G3 as seen from G0); if tie points
       are given, ``1/0.7`` is tried too and the gauge with the more compact relative
       model (smaller ``max |ȳ|``) wins.
    4. ``y_A`` is the point of the left base ray nearest to the midpoint of the two
       centres, i.e. about half a base from each (the right-bundle system loses rank
       when ``y_A`` approaches the right centre).

    Parameters
    ----------
    w_left, w_right : array_like, shape (3,)
        Homogeneous epipoles.
    u3_left, u3_right : array_like, shape (2,)
        Images of G3.
    u_left, u_right : array_like, shape (N, 2), optional
        Tie points (image affine coordinates) for the compactness test of step 3.
    mu_reference : float
        Target depth ratio, positive and not 1; overrides step 3 when given.

    Returns
    -------
    y_A : ndarray, shape (3,)

    Raises
    ------
    RelativeOrientationError
        ``not_quasi_affine`` if some ``r_j <= 0`` (a basic point lies in front of one
        camera and behind the other: blunder or wrong basic-point identification), and
        the codes of :func:`relative_orientation`.

    Notes
    -----
    Numerical justification (tests/test_core_relative_orientation.py): over seeded
    convergent and normal-case pairs (epipoles at infinity) this ``y_A`` gives finite
    centres with ``|y00| > 1``, all ``μ > 0`` and a relative model no larger than
    twice the true one, mapping onto the truth by a projectivity to 1e-9; the paper's
    fixed ``y_A = (−1, 0.5, 3.5)`` gives negative ``μ`` and model points far away on
    the same scenes. With 0.5 px noise (200 seeded pairs, half of them normal cases)
    the error after the best-fitting projectivity to the truth is median 0.036 /
    p90 0.065 affine units here versus 0.055 / 0.136 with the paper's point, and the
    model extent is ≤ 1.1 × the true one versus up to 200 ×.
    """
    if not (mu_reference > 0 and abs(mu_reference - 1.0) > 1e-3 and np.isfinite(mu_reference)):
        raise ValueError("mu_reference must be positive and not 1")
    w_l = _epipole(w_left, "w_left")
    u3l, u3r = _u3(u3_left, "u3_left"), _u3(u3_right, "u3_right")
    r = gauge_invariants(w_left, w_right, u3_left, u3_right)
    if np.any(r <= 0):
        raise RelativeOrientationError(
            "not_quasi_affine",
            f"μ''/μ' = {np.round(r, 6).tolist()}: a basic point is in front of one camera and behind the other "
            "(check the basic-point measurements)",
        )
    y_A = _axis_point_for_reference(w_l, u3l, u3r, r, mu_reference)
    if u_left is None or u_right is None or mu_reference != MU_REFERENCE:
        return y_A
    best, best_size = y_A, np.inf
    for candidate_ref in (MU_REFERENCE, 1.0 / MU_REFERENCE):
        try:
            candidate = _axis_point_for_reference(w_l, u3l, u3r, r, candidate_ref)
            y_bar, _ = intersect(relative_orientation(w_left, w_right, u3l, u3r, candidate), u_left, u_right)
        except RelativeOrientationError:
            continue
        size = float(np.abs(y_bar).max()) if len(y_bar) else 0.0
        if size < best_size:
            best, best_size = candidate, size
    return best


# ---------------------------------------------------------------- relative model


def intersection_design(ro: RelativeOrientation, u_left, u_right) -> np.ndarray:
    """Coefficients (N, 4, 4) of (2.3.4): rows ``(u_i m_0 − m_i)ᵀ`` for i = 1, 2, left then right.

    Acting on ``(1, ȳ1, ȳ2, ȳ3)``; the columns 1–3 are Table 2.3 (E26), column 0 is
    minus its right-hand side (``u'1``, ``u'2``, ``u''1``, ``u''2``).
    """
    ul = np.asarray(u_left, dtype=float).reshape(-1, 2)
    ur = np.asarray(u_right, dtype=float).reshape(-1, 2)
    if ul.shape != ur.shape:
        raise ValueError(f"u_left and u_right must have the same shape, got {ul.shape} and {ur.shape}")
    if not (np.all(np.isfinite(ul)) and np.all(np.isfinite(ur))):
        raise ValueError("the image coordinates contain non-finite values")
    blocks = []
    for M, u in ((ro.M_star_left, ul), (ro.M_star_right, ur)):
        for i in (1, 2):
            blocks.append(u[:, i - 1, None] * M[0][None, :] - M[i][None, :])
    return np.stack(blocks, axis=1)


def intersect(ro: RelativeOrientation, u_left, u_right) -> tuple[np.ndarray, np.ndarray]:
    """Relative model ``ȳ`` by spatial intersection, (2.3.4) and Table 2.3, least squares.

    Parameters
    ----------
    ro : RelativeOrientation
    u_left, u_right : array_like, shape (N, 2)
        Image affine coordinates of homologous points.

    Returns
    -------
    y_bar : ndarray, shape (N, 3)
        Relative model coordinates (least-squares solution of the four equations).
    residual : ndarray, shape (N,)
        RMS of the four reprojection differences ``u − û`` in image affine units (the
        algebraic residual divided by ``m_0ᵀ ȳ``); a blunder / orientation check (ERRATA
        guide item 5). Points whose rays do not fix a point (on the base line) get the
        minimum-norm solution.
    """
    A = intersection_design(ro, u_left, u_right)
    coef, rhs = A[:, :, 1:], -A[:, :, 0]
    U_, s, Vt = np.linalg.svd(coef, full_matrices=False)
    keep = s > 1e-12 * s[:, :1]
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    y_bar = np.einsum("nji,nj,nkj,nk->ni", Vt, s_inv, U_, rhs)
    y_h = np.column_stack([np.ones(len(y_bar)), y_bar])
    algebraic = np.einsum("nkj,nj->nk", A, y_h)
    weights = np.column_stack([
        np.repeat(project_to_image_homogeneous(ro.M_star_left, y_bar)[:, :1], 2, axis=1),
        np.repeat(project_to_image_homogeneous(ro.M_star_right, y_bar)[:, :1], 2, axis=1),
    ])
    scale = np.maximum(np.abs(weights), INFINITY_TOLERANCE)
    residual = np.sqrt(np.mean((algebraic / scale) ** 2, axis=1))
    return y_bar, residual
