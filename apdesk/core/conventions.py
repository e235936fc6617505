"""Coordinate conventions of apdesk, written down once for the whole library.

Pixel coordinates
    ``(x, y)``: x to the right, y down, integer values at pixel *centres* (as OpenCV).
    The top-left pixel covers ``[-0.5, 0.5] x [-0.5, 0.5]``. What the operator reads
    on screen is what is stored.

Quasi-homogeneous vectors (the paper's notation)
    Image points ``u = (1, u1, u2)`` and object points ``y = (1, y1, y2, y3)``: the 1
    comes *first*. ``u1, u2`` are affine coordinates with respect to the images of the
    basic points G0, G1, G2; ``y1, y2, y3`` are affine coordinates with respect to the
    basic points G0..G3 in space. The complements are ``u0 = 1 - u1 - u2`` and
    ``y0 = 1 - y1 - y2 - y3`` (the paper's u_30, y_00, ...).

Correlation
    ``u'ᵀ Z u'' = 0`` with the left image primed (Eq. 2.1.4). In pixels the same
    correlation is ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0`` — note the pixel vector has the 1
    *last*, as in OpenCV; ``F`` here is the transpose of OpenCV's ``F`` (which maps left
    to right as ``x_rᵀ F_cv x_l = 0``).

1 first and 1 last
    The paper writes ``(1, x, y)``, OpenCV ``(x, y, 1)``. :data:`ONE_LAST_FROM_ONE_FIRST`
    (``S``) reorders one into the other, ``(x, y, 1)ᵀ = S (1, x, y)ᵀ``; a map is carried
    across with :func:`one_last` (``S M Sᵀ``) and back with :func:`one_first`
    (``Sᵀ H S``) — the only place this reordering is written down.

Homogeneous points at infinity
    Epipoles are kept homogeneous ``(w0, w1, w2)`` in ``(1, u1, u2)`` order; ``w0 = 0``
    means at infinity. Affine / pixel forms are ``None`` there.

Rotations (single photographs)
    ``M = R3(κ) · R2(φ) · R1(ω)`` rotates object into image space; collinearity
    ``x = -f m1·(X - XL) / m3·(X - XL)``; film x right, y up, origin at the principal
    point, in mm; object space right-handed with Z up. Angles are radians inside the
    library, degrees only at the UI / CLI edge.

Pixels and film (single photographs)
    With the pixel size ``s`` [mm / px] and the principal point ``(px, py)`` [px]:
    ``x_film = (x - px) s``, ``y_film = -(y - py) s`` (the y axis flips). See
    :func:`film_from_pixels`, :func:`pixels_from_film`, :func:`pixel_offsets_from_film`
    and :func:`pixel_line_from_film_line`.
"""

from __future__ import annotations

import numpy as np

#: Numeric threshold below which a homogeneous weight counts as "at infinity"
#: (relative to the norm of the vector).
INFINITY_TOLERANCE = 1e-12


#: ``S`` with ``(x, y, 1)ᵀ = S (1, x, y)ᵀ``: the pixel (1-last) order from the paper's (1-first) order.
#: Its transpose (= inverse) goes the other way.
ONE_LAST_FROM_ONE_FIRST = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def one_last(M: np.ndarray) -> np.ndarray:
    """A projective map of 1-first vectors ``(1, x, ...)`` as the same map of 1-last vectors ``(x, ..., 1)``.

    Parameters
    ----------
    M : array_like, shape (n, n)
        The map in the paper's order (e.g. ``M*`` of Eq. 1.6.5, ``n = 3``).

    Returns
    -------
    ndarray, shape (n, n)
        ``H`` with ``H[i, j] = M[k(i), k(j)]``, ``k = (1, ..., n-1, 0)``; for ``n = 3`` this is
        ``S M Sᵀ`` with ``S =`` :data:`ONE_LAST_FROM_ONE_FIRST` (OpenCV's order).
    """
    M = np.asarray(M, dtype=float)
    order = [*range(1, M.shape[0]), 0]
    return M[np.ix_(order, order)]


def one_first(H: np.ndarray) -> np.ndarray:
    """The inverse of :func:`one_last`: a map of 1-last vectors ``(x, ..., 1)`` in the paper's order ``(1, x, ...)``.

    Parameters
    ----------
    H : array_like, shape (n, n)
        The map in pixel (OpenCV) order, e.g. a pixel homography.

    Returns
    -------
    ndarray, shape (n, n)
        ``M`` with ``M[i, j] = H[k(i), k(j)]``, ``k = (n-1, 0, ..., n-2)``; for ``n = 3``
        ``Sᵀ H S``.
    """
    H = np.asarray(H, dtype=float)
    n = H.shape[0]
    order = [n - 1, *range(n - 1)]
    return H[np.ix_(order, order)]


def pixel_to_homogeneous(points_xy: np.ndarray) -> np.ndarray:
    """Pixel points ``(N, 2)`` → homogeneous ``(N, 3)`` with the 1 last, ``[x, y, 1]``."""
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    return np.column_stack([pts, np.ones(len(pts))])


def quasi_homogeneous(affine: np.ndarray) -> np.ndarray:
    """Affine coordinates ``(N, k)`` → quasi-homogeneous ``(N, k+1)`` with the 1 first."""
    a = np.asarray(affine, dtype=float)
    a2 = a.reshape(-1, a.shape[-1])
    return np.column_stack([np.ones(len(a2)), a2])


def is_at_infinity(w: np.ndarray, weight_index: int = 0) -> bool:
    """True when the homogeneous vector ``w`` has a (relatively) vanishing weight."""
    w = np.asarray(w, dtype=float)
    n = float(np.linalg.norm(w))
    return n == 0.0 or abs(float(w[weight_index])) <= INFINITY_TOLERANCE * n


def film_from_pixels(xy: np.ndarray, pixel_size: float, principal_point: tuple[float, float]) -> np.ndarray:
    """Pixel points → film coordinates.

    Parameters
    ----------
    xy : array_like, shape (N, 2)
        Pixel coordinates ``(x, y)``: x right, y down, integers at pixel centres [px].
    pixel_size : float
        Size ``s`` of one pixel on the film [mm / px], positive.
    principal_point : (float, float)
        Principal point ``(px, py)`` in pixels.

    Returns
    -------
    ndarray, shape (N, 2)
        Film coordinates [mm]: x right, y up, origin at the principal point,
        ``x_film = (x - px) s``, ``y_film = -(y - py) s``.
    """
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    px, py = principal_point
    return np.column_stack([(pts[:, 0] - px) * pixel_size, -(pts[:, 1] - py) * pixel_size])


def pixels_from_film(xy_film: np.ndarray, pixel_size: float, principal_point: tuple[float, float]) -> np.ndarray:
    """Film coordinates → pixel points; the inverse of :func:`film_from_pixels`.

    Parameters
    ----------
    xy_film : array_like, shape (N, 2)
        Film coordinates [mm]: x right, y up, origin at the principal point.
    pixel_size : float
        Size ``s`` of one pixel on the film [mm / px], positive.
    principal_point : (float, float)
        Principal point ``(px, py)`` in pixels.

    Returns
    -------
    ndarray, shape (N, 2)
        Pixel coordinates (x right, y down) [px]: ``x = px + x_film / s``,
        ``y = py - y_film / s``.
    """
    pts = np.asarray(xy_film, dtype=float).reshape(-1, 2)
    px, py = principal_point
    return np.column_stack([px + pts[:, 0] / pixel_size, py - pts[:, 1] / pixel_size])


def pixel_offsets_from_film(d_film: np.ndarray, pixel_size: float) -> np.ndarray:
    """Film displacement vectors (e.g. residuals) → pixel displacement vectors.

    Parameters
    ----------
    d_film : array_like, shape (N, 2)
        Displacements ``(dx, dy)`` on the film [mm], dx right, dy up.
    pixel_size : float
        Size ``s`` of one pixel on the film [mm / px], positive.

    Returns
    -------
    ndarray, shape (N, 2)
        Displacements in pixels, dx right, dy down: ``(dx / s, -dy / s)``. The
        principal point does not enter (a difference of two points).
    """
    d = np.asarray(d_film, dtype=float).reshape(-1, 2)
    return np.column_stack([d[:, 0] / pixel_size, -d[:, 1] / pixel_size])


def pixel_line_from_film_line(line: np.ndarray, pixel_size: float,
                              principal_point: tuple[float, float]) -> np.ndarray:
    """A straight line on the film → the same line in pixel coordinates.

    Parameters
    ----------
    line : array_like, shape (3,)
        Line coefficients with the constant first, ``l0 + l1 x_film + l2 y_film = 0``
        (film mm, as a row of the paper's 1-first matrices, e.g. ``M*`` of Eq. 1.6.5).
    pixel_size : float
        Size ``s`` of one pixel on the film [mm / px], positive.
    principal_point : (float, float)
        Principal point ``(px, py)`` in pixels.

    Returns
    -------
    ndarray, shape (3,)
        ``(k0, k1, k2)`` with ``k0 + k1 x + k2 y = 0`` in pixels (constant first, not
        normalised). Substituting ``x_film = (x - px) s``, ``y_film = -(y - py) s``:
        ``k0 = l0 - l1 s px + l2 s py``, ``k1 = l1 s``, ``k2 = -l2 s``.
    """
    l0, l1, l2 = (float(v) for v in np.asarray(line, dtype=float).reshape(3))
    px, py = principal_point
    s = pixel_size
    return np.array([l0 - l1 * s * px + l2 * s * py, l1 * s, -l2 * s])
