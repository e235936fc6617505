"""The singular projective transformation in the system of the basic points (sections 1.1–1.3).

A photograph is, in the affine systems of the basic points, ``μ u = M* y`` (1.1.6) with
the *core* matrix (1.2.3), normalised by ``μ0 = 1`` (1.3.2)::

    P* = [[μ1 − 1, μ2 − 1, μ3 − 1],          M* = [−P* y0 | P*]
          [μ1,     0,      u31 μ3],             = [[1, μ1 − 1, μ2 − 1, μ3 − 1],
          [0,      μ2,     u32 μ3]]                [0, μ1,     0,      u31 μ3],
                                                   [0, 0,      μ2,     u32 μ3]]

``u3 = (u31, u32)`` is the image of G3, ``μ = (μ1, μ2, μ3)`` the projective parameters,
``y0`` the centre. ``M*`` is kept 3 × 4 (the paper's zero fourth row is dropped).
Complements: ``u30 = 1 − u31 − u32``, ``y00 = 1 − y01 − y02 − y03``.

All closed forms are the paper's (ERRATA E05–E09 applied) and are checked in the tests
against generic linear algebra (``np.linalg.inv``, SVD null vectors).
"""

from __future__ import annotations

import numpy as np

from apdesk.core.conventions import INFINITY_TOLERANCE

#: ``U`` of (1.1.4) (``P = B U``) and ``U*`` of (1.1.5) (``U* = U⁻¹``).
U = np.array([[1.0, -1.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
U_STAR = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def _vec(a, n: int, name: str) -> np.ndarray:
    v = np.asarray(a, dtype=float).reshape(-1)
    if v.shape != (n,):
        raise ValueError(f"{name} must have {n} components, got shape {np.shape(a)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} contains non-finite values")
    return v


def P_star_from_mu(mu, u3, mu0: float = 1.0) -> np.ndarray:
    """Projection matrix ``P*`` (3, 3) from ``μ = (μ1, μ2, μ3)`` and ``u3``, Eq. (1.2.2)/(1.3.2).

    ``mu0`` is the paper's ``μ0`` (``p00``); the library normalises it to 1 (1.3.2).
    Entries as corrected by ERRATA E06 (``u31 μ3``, ``u32 μ3``).
    """
    m1, m2, m3 = _vec(mu, 3, "mu")
    u31, u32 = _vec(u3, 2, "u3")
    return np.array([
        [m1 - mu0, m2 - mu0, m3 - mu0],
        [m1, 0.0, u31 * m3],
        [0.0, m2, u32 * m3],
    ])


def M_star_from_mu(mu, u3, mu0: float = 1.0) -> np.ndarray:
    """Core matrix ``M*`` (3, 4) of (1.2.3), ``μ u = M* y`` (1.1.6), E06 corrected."""
    M = np.zeros((3, 4))
    M[0, 0] = mu0
    M[:, 1:] = P_star_from_mu(mu, u3, mu0)
    return M


def M_star_from_P_star(P_star, y0) -> np.ndarray:
    """``M* = [−P* y0 | P*]`` (3, 4), Eq. (1.1.6), for any ``P*`` and affine centre ``y0``."""
    P = np.asarray(P_star, dtype=float).reshape(3, 3)
    c = _vec(y0, 3, "y0")
    return np.column_stack([-P @ c, P])


def delta(mu, u3) -> float:
    """``Δ = det P*`` from ``μ`` (μ0 = 1), Eq. (1.3.3)."""
    m1, m2, m3 = _vec(mu, 3, "mu")
    u31, u32 = _vec(u3, 2, "u3")
    return float(m1 * m2 * (m3 - 1.0) - u31 * (m1 - 1.0) * m2 * m3 - u32 * m1 * (m2 - 1.0) * m3)


def delta_from_centre(y0, u3) -> float:
    """``Δ = −u31 u32 y00² / (u30² y01 y02 y03)``, Eq. (1.3.8).

    Raises ``ValueError`` where the closed form is undefined (``u30 = 0`` or a
    ``y0i = 0``, ERRATA E09).
    """
    y01, y02, y03 = _vec(y0, 3, "y0")
    u31, u32 = _vec(u3, 2, "u3")
    y00, u30 = 1.0 - y01 - y02 - y03, 1.0 - u31 - u32
    denom = u30 * u30 * y01 * y02 * y03
    if denom == 0.0:
        raise ValueError("(1.3.8) needs u30 != 0 and y01, y02, y03 != 0")
    return float(-u31 * u32 * y00 * y00 / denom)


def centre_homogeneous_from_M_star(M_star) -> np.ndarray:
    """Centre of projection as a homogeneous 4-vector from ``M* y0 = 0``, Eq. (1.1.7).

    The right singular vector of the smallest singular value; scaled so that the
    weight (component 0) is 1 when it is not vanishing, otherwise to unit norm
    (centre at infinity: a parallel projection, ``Δ = 0``).
    """
    M = np.asarray(M_star, dtype=float)
    if M.shape == (4, 4):
        M = M[:3]
    if M.shape != (3, 4) or not np.all(np.isfinite(M)):
        raise ValueError(f"M_star must be a finite (3, 4) matrix, got shape {np.shape(M_star)}")
    _, s, vt = np.linalg.svd(M)
    c = vt[-1]
    if abs(c[0]) > INFINITY_TOLERANCE * np.linalg.norm(c) * 1e3:
        return c / c[0]
    k = int(np.argmax(np.abs(c)))
    return c * np.sign(c[k])


def centre_from_M_star(M_star) -> np.ndarray:
    """Affine centre ``y0 (3,)`` from ``M* y0 = 0`` by the SVD null vector, Eq. (1.1.7).

    Raises ``ValueError`` if the centre is at infinity (``Δ = 0``).
    """
    c = centre_homogeneous_from_M_star(M_star)
    if c[0] != 1.0:
        raise ValueError("the centre of projection is at infinity (det P* = 0)")
    return c[1:].copy()


def centre_from_mu(mu, u3) -> np.ndarray:
    """Closed-form centre from ``μ`` (μ0 = 1): the solution of (1.3.4) (E07, E08 corrected).

    ``y01 = u31 μ2 μ3 / Δ``, ``y02 = u32 μ3 μ1 / Δ``, ``y03 = −μ1 μ2 / Δ``.
    """
    m1, m2, m3 = _vec(mu, 3, "mu")
    u31, u32 = _vec(u3, 2, "u3")
    d = delta(mu, u3)
    if d == 0.0:
        raise ValueError("det P* = 0: the centre of projection is at infinity")
    return np.array([u31 * m2 * m3 / d, u32 * m3 * m1 / d, -m1 * m2 / d])


def mu_from_centre(y0, u3) -> np.ndarray:
    """``μ = (μ1, μ2, μ3)`` from the centre and ``u3``, Eq. (1.3.5).

    ``μ1 = u31 y00 / (u30 y01)``, ``μ2 = u32 y00 / (u30 y02)``, ``μ3 = −y00 / (u30 y03)``.
    Needs ``u30 != 0`` and ``y0i != 0`` (ERRATA E09).
    """
    y01, y02, y03 = _vec(y0, 3, "y0")
    u31, u32 = _vec(u3, 2, "u3")
    y00, u30 = 1.0 - y01 - y02 - y03, 1.0 - u31 - u32
    if u30 == 0.0 or y01 == 0.0 or y02 == 0.0 or y03 == 0.0:
        raise ValueError("(1.3.5) needs u30 != 0 and y01, y02, y03 != 0")
    return np.array([u31 * y00 / (u30 * y01), u32 * y00 / (u30 * y02), -y00 / (u30 * y03)])


def P_star_from_centre(y0, u3) -> np.ndarray:
    """``P*`` (3, 3) from the centre and ``u3`` alone, Eq. (1.3.6)."""
    y01, y02, y03 = _vec(y0, 3, "y0")
    u31, u32 = _vec(u3, 2, "u3")
    y00, u30 = 1.0 - y01 - y02 - y03, 1.0 - u31 - u32
    if u30 == 0.0 or y00 == 0.0 or y01 == 0.0 or y02 == 0.0 or y03 == 0.0:
        raise ValueError("(1.3.6) needs u30 != 0 and y00, y01, y02, y03 != 0")
    r = u30 / y00
    return (y00 / u30) * np.array([
        [u31 / y01 - r, u32 / y02 - r, -1.0 / y03 - r],
        [u31 / y01, 0.0, -u31 / y03],
        [0.0, u32 / y02, -u32 / y03],
    ])


def P_from_centre(y0, u3) -> np.ndarray:
    """Reconstruction matrix ``P = (P*)⁻¹`` (3, 3) from the centre and ``u3``, Eq. (1.3.7)."""
    y01, y02, y03 = _vec(y0, 3, "y0")
    u31, u32 = _vec(u3, 2, "u3")
    y00, u30 = 1.0 - y01 - y02 - y03, 1.0 - u31 - u32
    if u31 == 0.0 or u32 == 0.0 or y00 == 0.0:
        raise ValueError("(1.3.7) needs u31, u32 != 0 and y00 != 0")
    a = 1.0 / (u31 * y00)
    b = 1.0 / (u32 * y00)
    return np.array([
        [-y01, y01 * a * (y00 * (1.0 - u32) + u30 * (y02 + y03)), y01 * b * (u32 * y00 - u30 * y02)],
        [-y02, y02 * a * (u31 * y00 - u30 * y01), y02 * b * (y00 * (1.0 - u31) + u30 * (y01 + y03))],
        [-y03, y03 * a * (u31 * y00 - u30 * y01), y03 * b * (u32 * y00 - u30 * y02)],
    ])


def P_from_mu(mu, u3) -> np.ndarray:
    """Reconstruction matrix ``P = (P*)⁻¹`` (3, 3) from ``μ``: the explicit form after (1.3.3)."""
    m1, m2, m3 = _vec(mu, 3, "mu")
    u31, u32 = _vec(u3, 2, "u3")
    d = delta(mu, u3)
    if d == 0.0:
        raise ValueError("det P* = 0: P* is not invertible")
    return np.array([
        [-m2 * m3 * u31, m2 * (m3 - 1.0) - (m2 - 1.0) * m3 * u32, (m2 - 1.0) * m3 * u31],
        [-m1 * m3 * u32, (m1 - 1.0) * m3 * u32, m1 * (m3 - 1.0) - (m1 - 1.0) * m3 * u31],
        [m1 * m2, -(m1 - 1.0) * m2, -m1 * (m2 - 1.0)],
    ]) / d


def base_from_P(P) -> np.ndarray:
    """Base ``B = P U*`` (3, 3), columns ``b0, b1, b2``, from ``P = B U`` (1.1.4), E01 corrected."""
    return np.asarray(P, dtype=float).reshape(3, 3) @ U_STAR


def reciprocal_vectors(B) -> np.ndarray:
    """``B*`` (3, 3) whose rows are the reciprocal vectors ``b^j`` of the columns of ``B``, (1.1.3).

    ``b^j = (b_{j+1} × b_{j+2}) / det B`` with cyclic indices (ERRATA E02), so that
    ``b_i · b^j = δ_ij`` (E03) and ``B* = B⁻¹``.
    """
    Bm = np.asarray(B, dtype=float).reshape(3, 3)
    D = float(np.linalg.det(Bm))
    if D == 0.0:
        raise ValueError("the base vectors are linearly dependent (det B = 0)")
    b = [Bm[:, j] for j in range(3)]
    return np.array([np.cross(b[(j + 1) % 3], b[(j + 2) % 3]) for j in range(3)]) / D


def project_to_image_homogeneous(M_star, y) -> np.ndarray:
    """Homogeneous images ``μ u = M* y`` (N, 3) of affine object points ``y (N, 3)``, Eq. (1.1.6)."""
    M = np.asarray(M_star, dtype=float)[:3]
    yy = np.asarray(y, dtype=float).reshape(-1, 3)
    return np.column_stack([np.ones(len(yy)), yy]) @ M.T


def project_to_image(M_star, y) -> np.ndarray:
    """Image affine coordinates ``u (N, 2)`` of object points ``y (N, 3)``, Eq. (1.3.1).

    ``u_i = m_iᵀ y / m_0ᵀ y``. Raises ``ValueError`` naming the points that project
    to infinity (they lie in the vanishing plane ``m_0ᵀ y = 0``).
    """
    h = project_to_image_homogeneous(M_star, y)
    w = h[:, 0]
    bad = np.abs(w) <= INFINITY_TOLERANCE * np.linalg.norm(h, axis=1)
    if np.any(bad):
        raise ValueError(f"points {np.flatnonzero(bad).tolist()} project to infinity")
    return h[:, 1:] / w[:, None]
