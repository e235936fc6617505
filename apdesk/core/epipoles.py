"""Epipoles and epipolar lines of a correlation (Brandstätter 1996, (2.1.5)–(2.1.6), (2.2.5)–(2.2.7)).

Epipoles are homogeneous ``w = (w0, w1, w2)`` in the paper's ``(1, u1, u2)`` order;
``w0 = 0`` is an epipole at infinity (near-normal pairs). The SVD null vectors of
``Zᵀ`` and ``Z`` are the general method; the closed forms (2.2.6)/(2.2.7) (ERRATA
E18/E19: both printed with the wrong sign) use two rows only and are exact only for
``det Z = 0``.
"""

from __future__ import annotations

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
    w = np.asarray(w, dtype=float).reshape(3)
    if is_at_infinity(w, 0):
        return None
    return w[1:] / w[0]


def epipole_pixels(w, A_v) -> np.ndarray | None:
    """Pixel coordinates ``(x, y)`` of a homogeneous affine epipole, ``None`` at infinity.

    ``(1, x, y) ∝ A_v w`` (1.4.1).
    """
    v = np.asarray(A_v, dtype=float).reshape(3, 3) @ np.asarray(w, dtype=float).reshape(3)
    if is_at_infinity(v, 0):
        return None
    return v[1:] / v[0]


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
