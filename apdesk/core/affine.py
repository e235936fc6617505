"""Affine coordinate systems of the basic points (Brandstätter 1996, section 1.4).

Image points are expressed in the affine system of the images of the basic points
G0, G1, G2 (``u = (1, u1, u2)``), object points in the affine system of G0..G3
(``y = (1, y1, y2, y3)``); see :mod:`apdesk.core.conventions`.

Functions
---------
image_affine_transform
    ``A_v`` of Eq. (1.4.1) (E11 corrected): ``(1, x, y)ᵀ = A_v (1, u1, u2)ᵀ``.
image_affine_from_pixels, pixels_from_image_affine
    Pixel ↔ image affine coordinates.
object_affine_transform
    ``A_X`` of Eq. (1.4.3)–(1.4.4): ``(1, X, Y, Z)ᵀ = A_X (1, y1, y2, y3)ᵀ``.
object_affine_from_cartesian, cartesian_from_object_affine
    Cartesian ↔ object affine coordinates.
"""

from __future__ import annotations

import numpy as np

#: Relative size of the frame determinant below which the basic points count as
#: collinear (image) / coplanar (object).
DEGENERATE_FRAME_TOLERANCE = 1e-12


def _as_points(points: np.ndarray, dim: int, name: str) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts.reshape(1, -1)
    if pts.ndim != 2 or pts.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got {np.shape(points)}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} contains non-finite coordinates")
    return pts


def _frame_matrix(origin: np.ndarray, axes: list[np.ndarray], what: str) -> np.ndarray:
    """``[[1, 0..0], [origin, axis_1 .. axis_k]]`` with a degeneracy check."""
    k = len(origin)
    A = np.eye(k + 1)
    A[1:, 0] = origin
    for j, axis in enumerate(axes, start=1):
        A[1:, j] = axis
    B = A[1:, 1:]
    scale = float(np.prod([max(np.linalg.norm(a), 1e-300) for a in axes]))
    if not np.isfinite(scale) or abs(np.linalg.det(B)) <= DEGENERATE_FRAME_TOLERANCE * scale:
        raise ValueError(f"the basic points are {what}; they do not define an affine frame")
    return A


def image_affine_transform(g0_xy, g1_xy, g2_xy) -> np.ndarray:
    """Matrix ``A_v`` (3, 3) with ``(1, x, y)ᵀ = A_v (1, u1, u2)ᵀ``, Eq. (1.4.1).

    Parameters
    ----------
    g0_xy, g1_xy, g2_xy : array_like, shape (2,)
        Pixel (or any rectangular) coordinates of the images of G0, G1, G2.

    Returns
    -------
    A_v : ndarray, shape (3, 3)
        ``[[1, 0, 0], [x0, x1 - x0, x2 - x0], [y0, y1 - y0, y2 - y0]]``.

    Notes
    -----
    The printed last matrix of (1.4.1) has ``x1 - xC`` etc. in columns 1 and 2; the
    product with ``U`` gives ``x1 - x0`` (ERRATA E11). The principal point ``xC`` is
    zero here: pixels are measured from the pixel origin.

    Raises
    ------
    ValueError
        If the three points are (nearly) collinear or not finite.
    """
    g = _as_points(np.array([g0_xy, g1_xy, g2_xy], dtype=float).reshape(3, 2), 2, "basic points")
    return _frame_matrix(g[0], [g[1] - g[0], g[2] - g[0]], "collinear")


def image_affine_from_pixels(points_xy, g0, g1, g2) -> np.ndarray:
    """Image affine coordinates ``u (N, 2)`` of pixel points ``(N, 2)``: ``u = A_v⁻¹ v``.

    Parameters
    ----------
    points_xy : array_like, shape (N, 2)
        Pixel coordinates.
    g0, g1, g2 : array_like, shape (2,)
        Pixel coordinates of the images of the basic points G0, G1, G2.
    """
    pts = _as_points(points_xy, 2, "points_xy")
    A_v = image_affine_transform(g0, g1, g2)
    B = A_v[1:, 1:]
    return np.linalg.solve(B, (pts - A_v[1:, 0]).T).T


def pixels_from_image_affine(u, g0, g1, g2) -> np.ndarray:
    """Pixel coordinates ``(N, 2)`` of image affine coordinates ``u (N, 2)``: ``v = A_v u``."""
    uu = _as_points(u, 2, "u")
    A_v = image_affine_transform(g0, g1, g2)
    return uu @ A_v[1:, 1:].T + A_v[1:, 0]


def object_affine_transform(X_G0, X_G1, X_G2, X_G3) -> np.ndarray:
    """Matrix ``A_X`` (4, 4) with ``(1, X, Y, Z)ᵀ = A_X (1, y1, y2, y3)ᵀ``, Eq. (1.4.3)–(1.4.4).

    Parameters
    ----------
    X_G0, X_G1, X_G2, X_G3 : array_like, shape (3,)
        Cartesian coordinates of the basic points.

    Notes
    -----
    ``X_Gi = A_X e_i`` with the quasi-homogeneous unit points ``e_0 = (1, 0, 0, 0)``,
    ``e_1 = (1, 1, 0, 0)`` … (1.4.4).

    Raises
    ------
    ValueError
        If the four points are (nearly) coplanar or not finite.
    """
    g = _as_points(np.array([X_G0, X_G1, X_G2, X_G3], dtype=float).reshape(4, 3), 3, "basic points")
    return _frame_matrix(g[0], [g[1] - g[0], g[2] - g[0], g[3] - g[0]], "coplanar")


def object_affine_from_cartesian(X, basic) -> np.ndarray:
    """Object affine coordinates ``y (N, 3)`` of cartesian points ``X (N, 3)``, Eq. (1.4.3).

    Parameters
    ----------
    X : array_like, shape (N, 3)
        Cartesian object coordinates.
    basic : array_like, shape (4, 3)
        Cartesian coordinates of G0, G1, G2, G3.
    """
    pts = _as_points(X, 3, "X")
    b = np.asarray(basic, dtype=float).reshape(4, 3)
    A_X = object_affine_transform(*b)
    return np.linalg.solve(A_X[1:, 1:], (pts - A_X[1:, 0]).T).T


def cartesian_from_object_affine(y, basic) -> np.ndarray:
    """Cartesian coordinates ``X (N, 3)`` of object affine coordinates ``y (N, 3)``: ``X = A_X y``."""
    yy = _as_points(y, 3, "y")
    b = np.asarray(basic, dtype=float).reshape(4, 3)
    A_X = object_affine_transform(*b)
    return yy @ A_X[1:, 1:].T + A_X[1:, 0]
