"""The numerical example of section 4 of Brandstätter (1996), as data.

The paper's image-coordinate table (item b) was destroyed by OCR, so the image
coordinates are computed here from the printed cameras: ``v = R (X - O)``,
``x = -v1/v3``, ``y = -v2/v3`` (ERRATA.md, reading guide), then expressed in the
affine system of the images of the basic points G0, G1, G2.

Basic points (ERRATA.md): G0 = point 1, G1 = point 4, G2 = point 5, G3 = point 2.
Points 1-8 are the correlation points of item c; 11-16 are further model points.
The third row of R' lost its first element in the OCR; it is completed as
row1 × row2 (ERRATA E38). R' is orthonormal only to ~1e-8; projection uses R as printed.
"""

from __future__ import annotations

import numpy as np

#: Cartesian object coordinates [m] of the example (item a), by point number.
OBJECT_XYZ: dict[str, tuple[float, float, float]] = {
    "1": (292.50, 202.50, 120.00),
    "2": (435.00, 900.00, 990.00),
    "3": (660.00, 1537.50, 312.00),
    "4": (577.50, 2295.00, 91.50),
    "5": (1537.50, 480.00, 772.50),
    "6": (1357.50, 1057.50, 138.00),
    "7": (1717.50, 1695.00, 247.50),
    "8": (1462.50, 2115.00, 975.00),
    "11": (300.00, 225.00, 142.50),
    "12": (532.50, 999.00, 517.50),
    "13": (1048.50, 684.00, 867.00),
    "14": (1359.00, 1267.50, 417.00),
    "15": (1660.50, 1509.00, 799.50),
    "16": (1504.50, 2068.50, 648.00),
}

#: Basic-point roles of the example.
BASIC_POINTS = {"G0": "1", "G1": "4", "G2": "5", "G3": "2"}

#: Points 1..8 used for the correlation of item c (basic points included).
CORRELATION_POINTS = ("1", "2", "3", "4", "5", "6", "7", "8")

CENTRE_LEFT = np.array([367.50, 1261.50, 3712.50])
CENTRE_RIGHT = np.array([1612.50, 1192.50, 3987.00])

_r1 = np.array([0.99564508, -0.09007407, 0.02403194])
_r2 = np.array([0.09096120, 0.99509814, -0.03880383])
ROTATION_LEFT = np.array([_r1, _r2, [-0.02041892, 0.04082082, 0.99895782]])
ROTATION_RIGHT = np.array([
    [0.99817506, 0.05377542, -0.0274727873],
    [-0.05336033, 0.99845306, 0.0156255137],
    [0.02827056, -0.01413104, 0.9995004198],
])

#: The axis point y_A assumed in item d.
AXIS_POINT = np.array([-1.0, 0.5, 3.5])


def image_xy(X: np.ndarray, R: np.ndarray, O: np.ndarray) -> np.ndarray:
    """Rectangular image coordinates ``(N, 2)`` of object points ``X (N, 3)``: x = -v1/v3, y = -v2/v3."""
    v = (np.asarray(X, float) - O) @ R.T
    return np.column_stack([-v[:, 0] / v[:, 2], -v[:, 1] / v[:, 2]])


def _affine_frame(pts: dict[str, np.ndarray], ids: tuple[str, str, str]) -> np.ndarray:
    """Matrix ``A`` with ``p = A @ (1, u1, u2)`` for the frame (G0, G1, G2) = ids."""
    p0, p1, p2 = (np.asarray(pts[i], float) for i in ids)
    A = np.eye(len(p0) + 1)
    A[1:, 0] = p0
    A[1:, 1] = p1 - p0
    A[1:, 2] = p2 - p0
    return A


def object_affine() -> dict[str, np.ndarray]:
    """Object affine coordinates ``(y1, y2, y3)`` w.r.t. G0..G3, incl. the centres ``O'``, ``O''`` (table a)."""
    g = [np.asarray(OBJECT_XYZ[BASIC_POINTS[r]]) for r in ("G0", "G1", "G2", "G3")]
    B = np.column_stack([g[1] - g[0], g[2] - g[0], g[3] - g[0]])
    out = {pid: np.linalg.solve(B, np.asarray(X) - g[0]) for pid, X in OBJECT_XYZ.items()}
    out["O'"] = np.linalg.solve(B, CENTRE_LEFT - g[0])
    out["O''"] = np.linalg.solve(B, CENTRE_RIGHT - g[0])
    return out


def image_points() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Rectangular image coordinates of every point in the left and right image."""
    ids = list(OBJECT_XYZ)
    X = np.array([OBJECT_XYZ[i] for i in ids])
    left = image_xy(X, ROTATION_LEFT, CENTRE_LEFT)
    right = image_xy(X, ROTATION_RIGHT, CENTRE_RIGHT)
    return dict(zip(ids, left)), dict(zip(ids, right))


def image_affine() -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Image affine coordinates ``(u1, u2)`` w.r.t. the images of G0, G1, G2 (item b), left and right.

    Also contains the images of the other centre (the epipoles) under the keys ``"O''"``
    (in the left image) and ``"O'"`` (in the right image).
    """
    frame = (BASIC_POINTS["G0"], BASIC_POINTS["G1"], BASIC_POINTS["G2"])
    left, right = image_points()
    left["O''"] = image_xy(CENTRE_RIGHT[None], ROTATION_LEFT, CENTRE_LEFT)[0]
    right["O'"] = image_xy(CENTRE_LEFT[None], ROTATION_RIGHT, CENTRE_RIGHT)[0]
    result = []
    for pts in (left, right):
        A = _affine_frame(pts, frame)
        Ainv = np.linalg.inv(A)
        result.append({pid: (Ainv @ np.r_[1.0, xy])[1:] for pid, xy in pts.items()})
    return result[0], result[1]
