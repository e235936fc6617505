"""Epipoles and epipolar lines of a correlation (Brandstätter 1996, (2.1.5)–(2.1.6), (2.2.5)–(2.2.7)).

Epipoles are homogeneous ``w = (w0, w1, w2)`` in the paper's ``(1, u1, u2)`` order;
``w0 = 0`` is an epipole at infinity (near-normal pairs). The SVD null vectors of
``Zᵀ`` and ``Z`` are the general method; the closed forms (2.2.6)/(2.2.7) (ERRATA
E18/E19: both printed with the wrong sign) use two rows only and are exact only for
``det Z = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from apdesk.core.conventions import INFINITY_TOLERANCE, is_at_infinity, pixel_to_homogeneous


def _normalised_homogeneous(w: np.ndarray, weight_index: int) -> np.ndarray:
    """Weight 1 if finite, else unit norm with the largest component positive."""
    if not is_at_infinity(w, weight_index):
        return w / w[weight_index]
    w = w / np.linalg.norm(w)
    w[weight_index] = 0.0 if abs(w[weight_index]) <= INFINITY_TOLERANCE else w[weight_index]
    k = int(np.argmax(np.abs(w)))
    return w * np.sign(w[k])


def _null_vector(M: np.ndarray) -> np.ndarray:
    _, _, vt = np.linalg.svd(M)
    return vt[-1]


def _matrix(Z) -> np.ndarray:
    Z = np.asarray(Z, dtype=float)
    if Z.shape != (3, 3) or not np.isfinite(Z).all() or not Z.any():
        raise ValueError(f"Z must be a finite, non-zero 3 x 3 matrix, got shape {np.shape(Z)}")
    return Z


def epipoles_from_correlation(Z) -> tuple[np.ndarray, np.ndarray]:
    """Homogeneous epipoles ``(w_left, w_right)`` from ``Zᵀ u'0 = 0`` and ``Z u''0 = 0`` (2.1.6).

    Parameters
    ----------
    Z : array_like, shape (3, 3)
        Correlation ``u'ᵀ Z u'' = 0`` in image affine coordinates.

    Returns
    -------
    w_left, w_right : ndarray, shape (3,)
        ``(1, u01, u02)`` when finite; unit norm with ``w0 = 0`` at infinity. The right
        singular vectors of the smallest singular value, so a ``Z`` of rank 3 (noisy,
        not rank-2 enforced) still gives the least-squares epipole.
    """
    Z = _matrix(Z)
    return (_normalised_homogeneous(_null_vector(Z.T), 0), _normalised_homogeneous(_null_vector(Z), 0))


def _cross(a: tuple, b: tuple) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _null_of_rank_two(r0: tuple, r1: tuple, r2: tuple) -> tuple[float, float, float] | None:
    """The unit vector orthogonal to three vectors spanning a plane: the longest cross product of two of them.

    ``None`` when no two of them span a plane (the matrix of rank < 2 to rounding).
    """
    best, best2, scale2 = None, -1.0, 0.0
    for c in (_cross(r0, r1), _cross(r0, r2), _cross(r1, r2)):
        c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        if c2 > best2:
            best, best2 = c, c2
    for r in (r0, r1, r2):
        scale2 += r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if not (math.isfinite(best2) and best2 > (1e-8 * scale2) ** 2):
        return None
    n = math.sqrt(best2)
    return best[0] / n, best[1] / n, best[2] / n


def epipoles_of_rank_two(Z) -> tuple[np.ndarray, np.ndarray]:
    """:func:`epipoles_from_correlation` for a ``Z`` of rank 2 (to rounding), e.g. of a rank-2 ``F`` (2.1.4).

    The null vectors of ``Zᵀ`` and ``Z`` of a rank-2 matrix are the cross products of two of its columns and
    rows (the longest of the three, which is as accurate as the SVD's: both to ``ε σ1/σ2``), in plain floats —
    the solve on every click pays ~3 µs instead of two SVDs. Normalised as :func:`epipoles_from_correlation`;
    a ``Z`` of rank < 2 is handed to it.
    """
    Z = _matrix(Z)
    (z00, z01, z02), (z10, z11, z12), (z20, z21, z22) = Z.tolist()
    left = _null_of_rank_two((z00, z10, z20), (z01, z11, z21), (z02, z12, z22))  # Zᵀ w' = 0: w' ⊥ columns
    right = _null_of_rank_two((z00, z01, z02), (z10, z11, z12), (z20, z21, z22))  # Z w'' = 0: w'' ⊥ rows
    if left is None or right is None:
        return epipoles_from_correlation(Z)
    return _normalised_unit(left), _normalised_unit(right)


def _normalised_unit(w: tuple[float, float, float]) -> np.ndarray:
    """:func:`_normalised_homogeneous` (weight first) of a unit vector given as plain floats."""
    w0, w1, w2 = w
    if abs(w0) > INFINITY_TOLERANCE * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2):
        return np.array([w0 / w0, w1 / w0, w2 / w0])
    return _normalised_homogeneous(np.array(w), 0)


def epipoles_closed_form(Z) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Affine epipoles ``(u'0, u''0)`` (2,) by the closed forms (2.2.6)/(2.2.7), E18/E19 corrected.

    From the second and third rows of ``Zᵀ u'0 = 0`` and ``Z u''0 = 0`` with
    ``D = z11 z22 − z12 z21``::

        u'01 = (z02 z21 − z01 z22) / D     u'02 = (z01 z12 − z02 z11) / D
        u''01 = (z12 z20 − z10 z22) / D    u''02 = (z10 z21 − z11 z20) / D

    With the structure (2.2.3) (``z10 = 1``, ``z01 = −1 − z11``, ``z02 = −z20 − z22``) these
    are the corrected ``u'01 = {z22(1 + z11) − z21(z20 + z22)}/D``,
    ``u'02 = {z11(z20 + z22) − z12(1 + z11)}/D``, ``u''01 = (z12 z20 − z22)/D``,
    ``u''02 = (z21 − z11 z20)/D``. ``None`` where ``D`` vanishes (epipole at infinity).
    """
    Z = _matrix(Z)
    z = Z / np.linalg.norm(Z)
    D = z[1, 1] * z[2, 2] - z[1, 2] * z[2, 1]
    if abs(D) <= 1e-12:
        return None, None
    left = np.array([z[0, 2] * z[2, 1] - z[0, 1] * z[2, 2], z[0, 1] * z[1, 2] - z[0, 2] * z[1, 1]]) / D
    right = np.array([z[1, 2] * z[2, 0] - z[1, 0] * z[2, 2], z[1, 0] * z[2, 1] - z[1, 1] * z[2, 0]]) / D
    return left, right


def epipole_affine(w) -> np.ndarray | None:
    """Affine coordinates ``(u01, u02)`` of a homogeneous epipole, ``None`` at infinity."""
    w0, w1, w2 = np.asarray(w, dtype=float).reshape(3).tolist()
    if _weight_vanishes(w0, w1, w2):
        return None
    return np.array([w1 / w0, w2 / w0])


def epipole_pixels(w, A_v) -> np.ndarray | None:
    """Pixel coordinates ``(x, y)`` of a homogeneous affine epipole, ``None`` at infinity.

    ``(1, x, y) ∝ A_v w`` (1.4.1).
    """
    w0, w1, w2 = np.asarray(w, dtype=float).reshape(3).tolist()
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = np.asarray(A_v, dtype=float).reshape(3, 3).tolist()
    v0, v1, v2 = a00 * w0 + a01 * w1 + a02 * w2, a10 * w0 + a11 * w1 + a12 * w2, a20 * w0 + a21 * w1 + a22 * w2
    if _weight_vanishes(v0, v1, v2):
        return None
    return np.array([v1 / v0, v2 / v0])


def _weight_vanishes(w0: float, w1: float, w2: float) -> bool:
    """:func:`apdesk.core.conventions.is_at_infinity` of ``(w0, w1, w2)`` (weight first), in plain floats."""
    n = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    return n == 0.0 or abs(w0) <= INFINITY_TOLERANCE * n


def _points_h(u) -> tuple[np.ndarray, bool]:
    uu = np.asarray(u, dtype=float)
    single = uu.ndim == 1
    uu = uu.reshape(-1, 2)
    if not np.all(np.isfinite(uu)):
        raise ValueError("the point coordinates contain non-finite values")
    return np.column_stack([np.ones(len(uu)), uu]), single


def epipolar_line_in_right(Z, u_left) -> np.ndarray:
    """Line ``h'' = Zᵀ u'`` in the right image with ``h''ᵀ u'' = 0``, Eq. (2.1.5)/(2.2.5).

    ``u_left`` (2,) gives a (3,) line, ``(N, 2)`` gives ``(N, 3)``; coefficients act on
    ``(1, u''1, u''2)``.
    """
    Z = _matrix(Z)
    uh, single = _points_h(u_left)
    lines = uh @ Z
    return lines[0] if single else lines


def epipolar_line_in_left(Z, u_right) -> np.ndarray:
    """Line ``h' = Z u''`` in the left image with ``h'ᵀ u' = 0``, Eq. (2.1.5)/(2.2.5)."""
    Z = _matrix(Z)
    uh, single = _points_h(u_right)
    lines = uh @ Z.T
    return lines[0] if single else lines


def epipolar_line_pixels(F, xy, side: str) -> np.ndarray:
    """Epipolar line(s) ``(a, b, c)`` in pixels, ``a x + b y + c = 0``, ``a² + b² = 1``.

    Parameters
    ----------
    F : array_like, shape (3, 3)
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``.
    xy : array_like, shape (2,) or (N, 2)
        Pixel point(s) measured in the image named by ``side``.
    side : {"left", "right"}
        The image *of the point*; the line lies in the other image
        (``"left"``: ``Fᵀ x̃l`` in the right image, ``"right"``: ``F x̃r`` in the left).

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        Normalised line(s). A point at the epipole has no line; ``(0, 0, 0)`` is
        returned for it (never NaN).
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    pts = np.asarray(xy, dtype=float)
    single = pts.ndim == 1
    h = pixel_to_homogeneous(pts.reshape(-1, 2))
    if side == "left":
        lines = h @ F
    elif side == "right":
        lines = h @ F.T
    else:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    n = np.hypot(lines[:, 0], lines[:, 1])
    ok = n > 1e-15 * np.maximum(np.linalg.norm(lines, axis=1), 1e-300)
    out = np.zeros_like(lines)
    out[ok] = lines[ok] / n[ok, None]
    return out[0] if single else out


def epipoles_from_fundamental(F) -> tuple[np.ndarray, np.ndarray]:
    """Homogeneous pixel epipoles ``(e_left, e_right)`` in 1-last order ``[x, y, w]``.

    ``Fᵀ e_left = 0`` and ``F e_right = 0``; weight 1 when finite, else unit norm with
    ``w = 0`` (at infinity).
    """
    F = _matrix(F)
    return (_normalised_homogeneous(_null_vector(F.T), 2), _normalised_homogeneous(_null_vector(F), 2))
