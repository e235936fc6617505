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

Homogeneous points at infinity
    Epipoles are kept homogeneous ``(w0, w1, w2)`` in ``(1, u1, u2)`` order; ``w0 = 0``
    means at infinity. Affine / pixel forms are ``None`` there.

Rotations (single photographs)
    ``M = R3(κ) · R2(φ) · R1(ω)`` rotates object into image space; collinearity
    ``x = -f m1·(X - XL) / m3·(X - XL)``; film x right, y up, origin at the principal
    point, in mm; object space right-handed with Z up. Angles are radians inside the
    library, degrees only at the UI / CLI edge.
"""

from __future__ import annotations

import numpy as np

#: Numeric threshold below which a homogeneous weight counts as "at infinity"
#: (relative to the norm of the vector).
INFINITY_TOLERANCE = 1e-12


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
