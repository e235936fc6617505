"""Rotation matrices of single photographs (numpy only).

Convention (stated once, used by :mod:`apdesk.core.eight_parameter` and
:mod:`apdesk.core.resection`)::

    M = R3(kappa) @ R2(phi) @ R1(omega)          # object -> image space

with the *passive* elementary rotations ::

    R1(w) = [[1, 0, 0], [0, cos w, sin w], [0, -sin w, cos w]]
    R2(p) = [[cos p, 0, -sin p], [0, 1, 0], [sin p, 0, cos p]]
    R3(k) = [[cos k, sin k, 0], [-sin k, cos k, 0], [0, 0, 1]]

so that ``D = M (X - XL)`` are the coordinates of an object point in the image
space system and the collinearity equations read ``x = -f D1/D3``,
``y = -f D2/D3`` (film x right, y up, origin at the principal point, mm; object
space right-handed with Z up; a point is in front of the camera when D3 < 0).
Angles are radians.

References
----------
EIGHT-PARAMETER-NOTES.md, section 1 and erratum 11 (the full matrix [39]).
"""

from __future__ import annotations

import numpy as np

#: |cos phi| below which omega and kappa are not separable (gimbal lock).
GIMBAL_TOLERANCE = 1e-12


def rotation_x(angle: float) -> np.ndarray:
    """Passive rotation R1 about the x axis, ``(3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def rotation_y(angle: float) -> np.ndarray:
    """Passive rotation R2 about the y axis, ``(3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rotation_z(angle: float) -> np.ndarray:
    """Passive rotation R3 about the z axis, ``(3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_opk(omega: float, phi: float, kappa: float) -> np.ndarray:
    """Object -> image rotation ``M = R3(kappa) R2(phi) R1(omega)``, ``(3, 3)``.

    Parameters
    ----------
    omega, phi, kappa : float
        Angles in radians.
    """
    return rotation_z(kappa) @ rotation_y(phi) @ rotation_x(omega)


def opk_from_rotation(M: np.ndarray) -> tuple[float, float, float]:
    """Angles ``(omega, phi, kappa)`` [rad] of ``M = R3(kappa) R2(phi) R1(omega)``.

    Every quadrant is handled by ``atan2`` (EIGHT-PARAMETER-NOTES erratum 12):
    ``phi = atan2(m31, hypot(m11, m21))``, ``omega = atan2(-m32, m33)``,
    ``kappa = atan2(-m21, m11)``. At gimbal lock (|phi| = 90 deg) only
    omega +- kappa is defined; then omega = 0 and ``kappa = atan2(m12, m22)``.
    """
    M = np.asarray(M, dtype=float)
    cos_phi = float(np.hypot(M[0, 0], M[1, 0]))
    phi = float(np.arctan2(M[2, 0], cos_phi))
    if cos_phi > GIMBAL_TOLERANCE:
        omega = float(np.arctan2(-M[2, 1], M[2, 2]))
        kappa = float(np.arctan2(-M[1, 0], M[0, 0]))
    else:
        omega = 0.0
        kappa = float(np.arctan2(M[0, 1], M[1, 1]))
    return omega, phi, kappa


def tilt_from_rotation(M: np.ndarray) -> float:
    """Tilt [rad]: the angle between the camera axis and the plumb line, ``acos(m33)``."""
    return float(np.arccos(np.clip(np.asarray(M, float)[2, 2], -1.0, 1.0)))
