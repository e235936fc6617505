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

import math
from dataclasses import dataclass

import numpy as np

from apdesk.core.conventions import INFINITY_TOLERANCE, is_at_infinity
from apdesk.core.projective import M_star_from_mu, centre_homogeneous_from_M_star
from apdesk.errors import ApdeskError

#: Default depth ratio of the gauge chosen by :func:`choose_axis_point` (the paper's
#: example has μ ≈ 0.66–0.71).
MU_REFERENCE = 0.7


class RelativeOrientationError(ApdeskError, ValueError):
    """Relative orientation is impossible for this input; ``code`` names the reason."""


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
    if v.shape != (3,) or not np.isfinite(v).all() or not v.any():
        raise RelativeOrientationError("bad_epipole", f"{name} must be a finite non-zero homogeneous 3-vector (w0, w1, w2)")
    return v / np.linalg.norm(v)


def _u3(u3, name: str) -> np.ndarray:
    v = np.asarray(u3, dtype=float).reshape(-1)
    if v.shape != (2,) or not np.isfinite(v).all():
        raise RelativeOrientationError("bad_u3", f"{name} must be the finite affine image (u31, u32) of G3")
    if abs(v[0]) < 1e-9 or abs(v[1]) < 1e-9:
        raise RelativeOrientationError(
            "g3_coplanar", f"{name} = {v.tolist()}: the image of G3 lies on G0G1 or G0G2 (u31 = 0 or u32 = 0, E09)"
        )
    return v


def _unit_epipole(w, name: str) -> tuple[float, float, float]:
    """:func:`_epipole` as plain floats (the solve's path)."""
    v = np.asarray(w, dtype=float).reshape(-1)
    if v.shape != (3,):
        raise RelativeOrientationError("bad_epipole", f"{name} must be a finite non-zero homogeneous 3-vector (w0, w1, w2)")
    w0, w1, w2 = v.tolist()
    if not (math.isfinite(w0) and math.isfinite(w1) and math.isfinite(w2)) or not (w0 or w1 or w2):
        raise RelativeOrientationError("bad_epipole", f"{name} must be a finite non-zero homogeneous 3-vector (w0, w1, w2)")
    n = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    return w0 / n, w1 / n, w2 / n


def _u3_floats(u3, name: str) -> tuple[float, float]:
    """:func:`_u3` as plain floats (the solve's path)."""
    v = np.asarray(u3, dtype=float).reshape(-1)
    if v.shape != (2,):
        raise RelativeOrientationError("bad_u3", f"{name} must be the finite affine image (u31, u32) of G3")
    u31, u32 = v.tolist()
    if not (math.isfinite(u31) and math.isfinite(u32)):
        raise RelativeOrientationError("bad_u3", f"{name} must be the finite affine image (u31, u32) of G3")
    if abs(u31) < 1e-9 or abs(u32) < 1e-9:
        raise RelativeOrientationError(
            "g3_coplanar", f"{name} = {[u31, u32]}: the image of G3 lies on G0G1 or G0G2 (u31 = 0 or u32 = 0, E09)"
        )
    return u31, u32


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
    return _right_bundle_rows(w, u3, _homogeneous_point(axis_point), _homogeneous_point(centre_left))


def _finite_centre(M_star: np.ndarray, side: str) -> np.ndarray:
    c = centre_homogeneous_from_M_star(M_star)
    if c[0] != 1.0:
        raise RelativeOrientationError(
            "centre_at_infinity", f"the {side} centre of projection is at infinity for this axis point; choose another"
        )
    return c[1:].copy()


def _centre_floats(m1: float, m2: float, m3: float, u31: float, u32: float, side: str) -> tuple[float, float, float]:
    """Affine centre ``y0`` of ``M*(μ)`` (``μ0 = 1``) by the closed form (1.3.4) (``centre_from_mu``), plain floats.

    Same test for "at infinity" as :func:`centre_homogeneous_from_M_star` (the weight of the unit null vector
    below ``1e3 · INFINITY_TOLERANCE``).
    """
    d = m1 * m2 * (m3 - 1.0) - u31 * (m1 - 1.0) * m2 * m3 - u32 * m1 * (m2 - 1.0) * m3  # Δ (1.3.3)
    c1, c2, c3 = u31 * m2 * m3, u32 * m3 * m1, -m1 * m2  # Δ y0 (1.3.4)
    if abs(d) <= INFINITY_TOLERANCE * 1e3 * (d * d + c1 * c1 + c2 * c2 + c3 * c3) ** 0.5:
        raise RelativeOrientationError(
            "centre_at_infinity", f"the {side} centre of projection is at infinity for this axis point; choose another"
        )
    return c1 / d, c2 / d, c3 / d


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


def gauge_invariants(w_left, w_right, u3_left, u3_right) -> np.ndarray:
    """The data's gauge invariants ``r_j = μ''_j / μ'_j`` (j = 1, 2, 3), (3,).

    Obtained from one auxiliary gauge (``μ' = (μ_ref, μ_ref, μ_ref)`` and a point of its
    left base ray). Positive ``r_j`` for all j means a gauge exists in which both
    bundles see all four basic points on the same side (a quasi-affine model).
    """
    w_l, w_r = _epipole(w_left, "w_left"), _epipole(w_right, "w_right")
    u3l, u3r = _u3(u3_left, "u3_left"), _u3(u3_right, "u3_right")
    return _gauge_invariants_checked(w_l, w_r, u3l, u3r)


def _core_matrix(mu: np.ndarray, u3: np.ndarray) -> np.ndarray:
    """``M*`` (3, 4) of (1.2.3) with ``μ0 = 1`` (as :func:`M_star_from_mu`, without its input checks)."""
    m1, m2, m3 = float(mu[0]), float(mu[1]), float(mu[2])
    return np.array([[1.0, m1 - 1.0, m2 - 1.0, m3 - 1.0], [0.0, m1, 0.0, float(u3[0]) * m3],
                     [0.0, 0.0, m2, float(u3[1]) * m3]])


def _right_bundle_rows(w: np.ndarray, u3: np.ndarray, y_a, y_b) -> tuple[np.ndarray, float]:
    """:func:`right_bundle` for checked input: unit ``w''`` (3,), ``u3''`` and two homogeneous points (4,).

    The two blocks ``[w'']× L(y)`` (3, 4) of :func:`mu_design` are formed in plain floats
    (this runs three times per solve), each scaled to unit Frobenius norm.
    """
    w0, w1, w2 = float(w[0]), float(w[1]), float(w[2])
    u31, u32 = float(u3[0]), float(u3[1])
    rows = []
    for y in (y_a, y_b):
        t, y1, y2, y3 = float(y[0]), float(y[1]), float(y[2]), float(y[3])
        # L(y) = [[a0, y1, y2, y3], [0, y1, 0, b3], [0, 0, y2, c3]] (2.3.0); rows of [w]× L with the zero
        # terms kept (they fix the sign of a zero, which the SVD's Householder steps see)
        a0, b3, c3 = t - y1 - y2 - y3, u31 * y3, u32 * y3
        block = (w1 * 0.0 - w2 * 0.0, w1 * 0.0 - w2 * y1, w1 * y2 - w2 * 0.0, w1 * c3 - w2 * b3,
                 w2 * a0 - w0 * 0.0, w2 * y1 - w0 * 0.0, w2 * y2 - w0 * y2, w2 * y3 - w0 * c3,
                 w0 * 0.0 - w1 * a0, w0 * y1 - w1 * y1, w0 * 0.0 - w1 * y2, w0 * b3 - w1 * y3)
        norm = max(math.sqrt(sum([x * x for x in block])), 1e-300)
        rows.append([x / norm for x in block[0:4]])
        rows.append([x / norm for x in block[4:8]])
        rows.append([x / norm for x in block[8:12]])
    mu, s = _null_vector(np.array(rows))
    s0, _, s2, s3 = s.tolist()
    if s2 <= 1e-10 * s0:
        raise RelativeOrientationError(
            "axis_point_degenerate",
            "the right bundle is not fixed: the axis point coincides with a centre or lies on the e3 axis",
        )
    m0, m1, m2, m3 = mu.tolist()
    if abs(m0) <= 1e-10 * math.sqrt(m0 * m0 + m1 * m1 + m2 * m2 + m3 * m3):
        raise RelativeOrientationError("right_bundle_degenerate", "the right bundle has μ''0 = 0 (centre on the plane E)")
    return np.array([m1 / m0, m2 / m0, m3 / m0]), s3 / s0


def _gauge_invariants_checked(w_l, w_r, u3l, u3r) -> np.ndarray:
    """:func:`gauge_invariants` for checked input (closed-form centre and preimage instead of SVDs)."""
    return np.array(_gauge_invariants_floats(tuple(map(float, w_l)), tuple(map(float, w_r)),
                                             tuple(map(float, u3l)), tuple(map(float, u3r))))


def _gauge_invariants_floats(w_l: tuple, w_r: tuple, u3l: tuple, u3r: tuple) -> tuple[float, float, float]:
    """``r = μ''/μ'`` of :func:`gauge_invariants` from unit epipoles and G3's images given as plain floats.

    The auxiliary gauge ``μ' = (μ_ref, μ_ref, μ_ref)``: its left centre ``c`` by the closed form (1.3.4), the
    minimum-norm preimage of ``w'`` under its ``M*`` as the second point of the base, then the right bundle.
    """
    m = MU_REFERENCE
    u31, u32 = u3l
    d = m * m * (m - 1.0) - u31 * (m - 1.0) * m * m - u32 * m * (m - 1.0) * m
    c = (d, u31 * m * m, u32 * m * m, -m * m)
    c_norm = math.sqrt(sum([x * x for x in c]))
    if abs(d) > INFINITY_TOLERANCE * c_norm * 1e3:
        c = tuple([x / d for x in c])
    else:
        c = tuple([x / c_norm for x in c])
        largest = max(c, key=abs)
        c = tuple([-x for x in c]) if largest < 0 else c
    # pinv(M*) w': a solution p of M* p = w' minus its part along the null vector c
    w0, w1, w2 = w_l
    p1, p2 = w1 / m, w2 / m
    p = (w0 - (m - 1.0) * p1 - (m - 1.0) * p2, p1, p2, 0.0)
    n_len = math.sqrt(sum([x * x for x in c]))
    n = [x / n_len for x in c]
    along = p[0] * n[0] + p[1] * n[1] + p[2] * n[2] + p[3] * n[3]
    p = tuple([pi - along * ni for pi, ni in zip(p, n)])
    mu_r, _ = _right_bundle_rows(w_r, u3r, p, c)
    r1, r2, r3 = mu_r.tolist()
    return r1 / m, r2 / m, r3 / m


def _orientation_for_reference(w_l, w_r, u3l, u3r, r, mu_reference: float) -> RelativeOrientation:
    """The relative orientation in the gauge of :func:`choose_axis_point` step 2 for one ``μ_ref``.

    Left bundle ``μ' = (a, a, b)`` of the gauge itself (``y_A`` lies on its base ray, so
    (2.3.0) would return it), ``y_A`` by step 4, the right bundle from ``y_A`` and ``y'0``
    by (2.3.3) exactly as :func:`relative_orientation` does. Epipoles, ``u3`` and ``r`` as plain floats.
    """
    r1, r2, r3 = r
    a, b = _gauge_mu_floats(r, mu_reference)
    u31, u32 = u3l
    c_l = _centre_floats(a, a, b, u31, u32, "left")
    c_r = _centre_floats(r1 * a, r2 * a, r3 * b, u3r[0], u3r[1], "right")
    # the left ray towards w': direction p[1:] − p0 c of a solution p of M* p = w' (the same for every solution,
    # p + α (1, c))
    w0, w1, w2 = w_l
    p1, p2 = w1 / a, w2 / a
    p0 = w0 - (a - 1.0) * p1 - (a - 1.0) * p2
    d = (p1 - p0 * c_l[0], p2 - p0 * c_l[1], 0.0 - p0 * c_l[2])
    half = [0.5 * (x - y) for x, y in zip(c_r, c_l)]
    t = (d[0] * half[0] + d[1] * half[1] + d[2] * half[2]) / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    y_A = (c_l[0] + t * d[0], c_l[1] + t * d[1], c_l[2] + t * d[2])
    mu_r, consistency = _right_bundle_rows(w_r, u3r, (1.0, *y_A), (1.0, *c_l))
    m1, m2, m3 = mu_r.tolist()
    mu_l = np.array([a, a, b])
    return RelativeOrientation(
        mu_left=mu_l, mu_right=mu_r, centre_left=np.array(c_l),
        centre_right=np.array(_centre_floats(m1, m2, m3, u3r[0], u3r[1], "right")),
        M_star_left=_core_matrix(mu_l, u3l), M_star_right=_core_matrix(mu_r, u3r), axis_point=np.array(y_A),
        u3_left=np.array(u3l), u3_right=np.array(u3r), consistency=consistency,
    )


def choose_orientation(w_left, w_right, u3_left, u3_right, u_left=None, u_right=None,
                       mu_reference: float | None = None) -> tuple[RelativeOrientation, tuple | None]:
    """The relative orientation for the ``y_A`` of :func:`choose_axis_point`, built in its gauge.

    The same rule and result as ``relative_orientation(..., choose_axis_point(...))``
    (to rounding), without solving the left bundle again and with closed-form centres
    (1.3.4): the fast path of the stereo solve (the small vectors in plain floats).

    Parameters
    ----------
    w_left, w_right, u3_left, u3_right, u_left, u_right :
        As :func:`choose_axis_point`.
    mu_reference : float, optional
        Fixes ``μ_ref`` (no compactness test).

    Returns
    -------
    ro : RelativeOrientation
        ``ro.axis_point`` is the chosen ``y_A``.
    model : (y_bar (N, 3), residual (N,)) or None
        ``intersect(ro, u_left, u_right)`` when the tie points were given (computed for
        the compactness test anyway).

    Raises
    ------
    RelativeOrientationError
        As :func:`choose_axis_point`.
    """
    if mu_reference is not None and not (mu_reference > 0 and abs(mu_reference - 1.0) > 1e-3
                                         and np.isfinite(mu_reference)):
        raise ValueError("mu_reference must be positive and not 1")
    w_l, w_r = _unit_epipole(w_left, "w_left"), _unit_epipole(w_right, "w_right")
    u3l, u3r = _u3_floats(u3_left, "u3_left"), _u3_floats(u3_right, "u3_right")
    r = _gauge_invariants_floats(w_l, w_r, u3l, u3r)
    if any(x <= 0 for x in r):
        raise RelativeOrientationError(
            "not_quasi_affine",
            f"μ''/μ' = {np.round(np.array(r), 6).tolist()}: a basic point is in front of one camera and behind the "
            "other (check the basic-point measurements)",
        )
    with_ties = u_left is not None and u_right is not None
    if mu_reference is not None or not with_ties:
        ro = _orientation_for_reference(w_l, w_r, u3l, u3r, r, MU_REFERENCE if mu_reference is None else mu_reference)
        return ro, (intersect(ro, u_left, u_right) if with_ties else None)
    # step 3: the model in the gauge of 1/μ_ref follows from the one of μ_ref by the gauge projectivity
    # (barycentric Y_j -> Y_j μ_A,j / μ_B,j, which keeps μ_j Y_j and so every image), so only the winner
    # is intersected (again) by least squares
    try:
        ro = _orientation_for_reference(w_l, w_r, u3l, u3r, r, MU_REFERENCE)
    except RelativeOrientationError:
        ro = _orientation_for_reference(w_l, w_r, u3l, u3r, r, 1.0 / MU_REFERENCE)
        return ro, intersect(ro, u_left, u_right)
    model = intersect(ro, u_left, u_right)
    y = model[0]
    if not len(y):
        return ro, model
    a, b = _gauge_mu_floats(r, MU_REFERENCE)
    a_other, b_other = _gauge_mu_floats(r, 1.0 / MU_REFERENCE)
    mu_other = (a_other / a, a_other / a, b_other / b)  # μ_B / μ_A of G1, G2, G3 (G0: 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        Y = y / mu_other  # barycentric Y1..Y3 in the other gauge; Y0 = 1 − Σ y stays
        y_other = Y / ((1.0 - y.sum(axis=1)) + Y.sum(axis=1))[:, None]
    size, size_other = float(np.abs(y).max()), float(np.abs(y_other).max())
    # clearly more compact: the basic points have |ȳ| = 1 in every gauge, so when they bound both models the
    # sizes tie and rounding alone must not pick the gauge
    if math.isfinite(size_other) and size_other < size * (1.0 - 1e-9):
        try:
            other = _orientation_for_reference(w_l, w_r, u3l, u3r, r, 1.0 / MU_REFERENCE)
        except RelativeOrientationError:
            return ro, model
        return other, intersect(other, u_left, u_right)
    return ro, model


def _gauge_mu_floats(r, mu_reference: float) -> tuple[float, float]:
    """``(a, b)`` of :func:`_gauge_mu_left`'s ``μ' = (a, a, b)`` as plain floats."""
    r1, r2, r3 = r
    return mu_reference / (r1 * r2) ** 0.25, mu_reference / math.sqrt(r3)


def _gauge_mu_left(r: np.ndarray, mu_reference: float) -> np.ndarray:
    """``μ' = (a, a, b)`` of the gauge of :func:`choose_axis_point` step 2."""
    a, b = _gauge_mu_floats(tuple(map(float, r)), mu_reference)
    return np.array([a, a, b])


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
    if mu_reference == MU_REFERENCE and u_left is not None and u_right is not None:
        return choose_orientation(w_left, w_right, u3_left, u3_right, u_left, u_right)[0].axis_point
    return choose_orientation(w_left, w_right, u3_left, u3_right, mu_reference=mu_reference)[0].axis_point


# ---------------------------------------------------------------- relative model


def _image_pair(u_left, u_right) -> tuple[np.ndarray, np.ndarray]:
    """Checked ``(N, 2)`` image affine coordinates of homologous points."""
    ul = np.asarray(u_left, dtype=float).reshape(-1, 2)
    ur = np.asarray(u_right, dtype=float).reshape(-1, 2)
    if ul.shape != ur.shape:
        raise ValueError(f"u_left and u_right must have the same shape, got {ul.shape} and {ur.shape}")
    if not (np.isfinite(ul).all() and np.isfinite(ur).all()):
        raise ValueError("the image coordinates contain non-finite values")
    return ul, ur


def intersection_design(ro: RelativeOrientation, u_left, u_right) -> np.ndarray:
    """Coefficients (N, 4, 4) of (2.3.4): rows ``(u_i m_0 − m_i)ᵀ`` for i = 1, 2, left then right.

    Acting on ``(1, ȳ1, ȳ2, ȳ3)``; the columns 1–3 are Table 2.3 (E26), column 0 is
    minus its right-hand side (``u'1``, ``u'2``, ``u''1``, ``u''2``).
    """
    ul, ur = _image_pair(u_left, u_right)
    blocks = []
    for M, u in ((ro.M_star_left, ul), (ro.M_star_right, ur)):
        for i in (1, 2):
            blocks.append(u[:, i - 1, None] * M[0][None, :] - M[i][None, :])
    return np.stack(blocks, axis=1)


#: The columns of (2.3.4) in the order of :func:`intersect`'s Gram–Schmidt: the unknowns ȳ1, ȳ2, ȳ3, then the constant.
_MGS_COLUMNS = [1, 2, 3, 0]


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

    Notes
    -----
    The N small 4 × 3 least-squares problems are solved together by modified Gram–Schmidt
    on the augmented matrix ``[A | b]`` (backward stable, Björck), one column of all points
    at a time; points whose triangular factor is nearly singular (rays nearly parallel) are
    solved by the truncated SVD instead.
    """
    ul, ur = _image_pair(u_left, u_right)
    Ml, Mr = ro.M_star_left, ro.M_star_right
    # C[k, j] (N,): column j of (2.3.4), row k = u_i m_0j − m_ij, i = 1, 2, left then right
    U = np.concatenate((ul.T, ur.T))  # rows u'1, u'2, u''1, u''2
    top = np.array([Ml[0], Ml[0], Mr[0], Mr[0]])  # (4 rows, 4 columns j)
    low = np.array([Ml[1], Ml[2], Mr[1], Mr[2]])
    C = U[:, None, :] * top[:, :, None] - low[:, :, None]  # (4, 4, N)
    # modified Gram-Schmidt on [q0 q1 q2 | b] = [C1 C2 C3 | -C0], all points at once
    X = C[:, _MGS_COLUMNS]  # (4, 4 columns, N)
    X[:, 3] *= -1.0
    q0 = X[:, 0]
    r00 = np.sqrt((q0 * q0).sum(0))
    q0 = q0 / np.maximum(r00, 1e-300)  # a zero column stays zero
    r0 = (q0[:, None] * X[:, 1:]).sum(0)  # r01, r02, b0
    X1 = X[:, 1:] - r0[None] * q0[:, None]
    q1 = X1[:, 0]
    r11 = np.sqrt((q1 * q1).sum(0))
    q1 = q1 / np.maximum(r11, 1e-300)
    r1 = (q1[:, None] * X1[:, 1:]).sum(0)  # r12, b1
    X2 = X1[:, 1:] - r1[None] * q1[:, None]
    q2, b = X2[:, 0], X2[:, 1]
    r22 = np.sqrt((q2 * q2).sum(0))
    b2 = (q2 * b).sum(0) / np.maximum(r22, 1e-300)
    (r01, r02, b0), (r12, b1) = r0, r1
    weak = np.minimum(r11, r22) <= 1e-8 * np.maximum(r00, np.maximum(r11, r22))
    Y = np.empty((4, len(ul)))  # (1, ȳ1, ȳ2, ȳ3) of every point
    Y[0] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(b2, r22, out=Y[3])
        np.divide(b1 - r12 * Y[3], r11, out=Y[2])
        np.divide(b0 - r01 * Y[2] - r02 * Y[3], r00, out=Y[1])
    if weak.any():
        Y[1:, weak] = _intersect_svd(intersection_design(ro, ul[weak], ur[weak])).T
    algebraic = (C * Y).sum(axis=1)  # (4, N): C0 + C1 ȳ1 + C2 ȳ2 + C3 ȳ3
    w = (top[::2, :, None] * Y).sum(axis=1)  # (2, N): m_0ᵀ (1, ȳ) of the left and right M*
    s = np.maximum(np.abs(w), INFINITY_TOLERANCE)
    e = algebraic / s[[0, 0, 1, 1]]
    residual = np.sqrt((e * e).sum(0) / 4)  # the mean of the four
    return np.ascontiguousarray(Y[1:].T), residual


def _intersect_svd(A: np.ndarray) -> np.ndarray:
    """Truncated-SVD (minimum-norm) solutions ``ȳ (M, 3)`` of the designs ``A (M, 4, 4)`` of (2.3.4)."""
    coef, rhs = A[:, :, 1:], -A[:, :, 0]
    U_, s, Vt = np.linalg.svd(coef, full_matrices=False)
    keep = s > 1e-12 * s[:, :1]
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    return np.einsum("nji,nj,nkj,nk->ni", Vt, s_inv, U_, rhs)
