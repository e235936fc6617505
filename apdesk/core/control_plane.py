"""The control plane of a single photograph: which control points the 8-parameter step uses (numpy only).

The 8-parameter approximation (:mod:`apdesk.core.eight_parameter`) needs control points on one plane; the
rigorous resection (:mod:`apdesk.core.resection`) then uses all of them. Real control is never exactly on a
plane (flat ground surveyed to a few cm, a roof corner among ground points, a first row that is not on the
ground), so the plane is chosen from the control itself, in one of three ways (:func:`control_plane_of_points`):

``marked``
    the points the user names (at least 4); the plane is their least-squares plane.
``tolerance``
    the largest set of points within a given distance of one plane (every plane through three points is a
    candidate, then refined by least squares on its points).
``robust`` (default)
    least median of distances (Rousseeuw's LMedS for a plane): the candidate plane through three points
    whose (lower) median distance to all points is smallest, refined by least squares on the nearest half;
    its robust standard deviation ``s = 1.4826 (1 + 5 / (N - 3)) median |d|`` starts a reweighted least
    squares (the points within ``2.5 s``, then ``s`` from their own fit, until the set holds still), whose
    ``2.5 s`` is the tolerance — never below :data:`EXTENT_RELATIVE` of the control's extent (closer to the
    plane than that, a point moves the 8-parameter fit by less than the measurement resolves). The plane holds
    at least half of the points; the others are left out of the approximation only.

The plane may be tilted. The approximation is computed in the *plane frame*: ``q = p + R (X - p)``, with
``p`` the centroid of the plane points and ``R`` the smallest rotation taking the plane's normal to +Z,
so the plane is ``q_Z = p_Z`` and its in-plane axes stay next to X and Y (for a horizontal plane ``R = I``
and ``q = X``). An orientation found in the plane frame maps back by :meth:`ControlPlane.orientation_in_object`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from apdesk.core.projectivity import Outcome

#: Exactly planar: distances below this fraction of the coordinates' size (max(1, max |X|)).
EXACT_RELATIVE = 1e-9
#: The robust tolerance is never below this fraction of the control's extent: a point that near the plane moves
#: the 8-parameter fit by less than the measurement resolves (1e-4 of a 230 mm format is 23 µm).
EXTENT_RELATIVE = 1e-4
#: The robust tolerance in robust standard deviations (Rousseeuw & Leroy 1987: 2.5).
ROBUST_CUTOFF = 2.5
#: Candidate planes tried at most (all triples when there are fewer; else a seeded sample).
MAX_CANDIDATES = 2000
#: Candidate planes are scored (median distance) on at most this many control points (a seeded sample).
MAX_SCORED = 500
MIN_PLANE_POINTS = 4
#: Larger control coordinates are refused: squares and cross products of them would overflow.
MAX_COORDINATE = 1e100
RULES = ("robust", "tolerance", "marked")


@dataclass
class ControlPlane(Outcome):
    """The plane of the 8-parameter step and which control points lie on it; tests False when there is none.

    Attributes
    ----------
    mask : ndarray of bool, shape (N,)
        The points taken as the plane (used by the 8-parameter approximation).
    normal : ndarray, shape (3,)
        Unit normal, Z component >= 0 (for a vertical plane: pointing to +X or +Y).
    point : ndarray, shape (3,)
        Centroid of the plane points (on the plane).
    distances : ndarray, shape (N,)
        Signed distance of every control point from the plane along ``normal`` [object units].
    tolerance : float
        The distance below which a point counts as on the plane [object units]; for ``marked`` the largest
        distance of a marked point.
    rule : {"robust", "tolerance", "marked"}
    rotation : ndarray, shape (3, 3)
        ``R``: object -> plane frame (``R @ normal = (0, 0, 1)``); the identity for a horizontal plane.
    horizontal : bool
        The plane points have one Z (to :data:`EXACT_RELATIVE`): no frame change at all.
    robust_sigma : float
        The robust standard deviation of the distances (``robust`` only, else 0).
    """

    mask: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tolerance: float = 0.0
    rule: str = "robust"
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    horizontal: bool = True
    robust_sigma: float = 0.0

    @property
    def count(self) -> int:
        return int(self.mask.sum())

    @property
    def tilt(self) -> float:
        """Angle between the plane and the horizontal [rad]."""
        return float(math.acos(min(1.0, abs(float(self.normal[2])))))

    @property
    def rms_distance(self) -> float:
        """rms distance of the plane points from the plane [object units]."""
        d = self.distances[self.mask]
        return float(np.sqrt(np.mean(d**2))) if len(d) else 0.0

    def in_plane_frame(self, object_xyz: np.ndarray) -> np.ndarray:
        """``q = p + R (X - p)`` ``(N, 3)``: the plane is ``q_Z = p_Z`` (``q = X`` for a horizontal plane)."""
        xyz = np.asarray(object_xyz, float).reshape(-1, 3)
        if self.horizontal:
            return xyz.copy()
        return self.point + (xyz - self.point) @ self.rotation.T

    def orientation_in_object(self, M_plane: np.ndarray, centre_plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """An orientation ``(M, L)`` found in the plane frame, in object space: ``M R`` and ``p + Rᵀ (L - p)``."""
        M_plane = np.asarray(M_plane, float)
        L = np.asarray(centre_plane, float)
        if self.horizontal:
            return M_plane.copy(), L.copy()
        return M_plane @ self.rotation, self.point + self.rotation.T @ (L - self.point)

    def flipped(self) -> ControlPlane:
        """The same plane seen from its other side (normal reversed, frame turned 180° about the first axis)."""
        turn = np.diag([1.0, -1.0, -1.0])
        return ControlPlane(ok=self.ok, mask=self.mask, normal=-self.normal, point=self.point,
                            distances=-self.distances, tolerance=self.tolerance, rule=self.rule,
                            rotation=turn @ self.rotation, horizontal=False, robust_sigma=self.robust_sigma)

    def summary(self, ids: Sequence[str] | None = None) -> str:
        """A short form of :meth:`explanation` for error messages: how many points, which are not on it."""
        n = len(self.mask)
        ids = [str(i) for i in ids] if ids is not None else [str(k + 1) for k in range(n)]
        off = [i for i, on in zip(ids, self.mask) if not on]
        text = f"(plane of the 8-parameter step: {self.count} of {n} points"
        if off:
            text += ", not on it: " + ", ".join(off[:4]) + (" …" if len(off) > 4 else "")
        return text + ")"

    def explanation(self, ids: Sequence[str] | None = None) -> str:
        """One sentence: which points were taken as the plane, and why (the CLI and the window print it)."""
        n = len(self.mask)
        ids = [str(i) for i in ids] if ids is not None else [str(k + 1) for k in range(n)]
        off = [(i, float(d)) for i, d, on in zip(ids, self.distances, self.mask) if not on]
        if self.horizontal:
            where = f"Z = {float(self.point[2]):.6g}"
        else:
            where = (f"through X {self.point[0]:.6g}, Y {self.point[1]:.6g}, Z {self.point[2]:.6g}, "
                     f"tilted {math.degrees(self.tilt):.4g}°")
        if self.rule == "marked":
            why = f"the points marked as the plane (largest distance {self.tolerance:.3g})"
        elif self.rule == "tolerance":
            why = f"the most points within the given tolerance {self.tolerance:.3g} of one plane"
        elif self.robust_sigma > 0:
            why = (f"robust best-fit plane (least median of distances), tolerance {ROBUST_CUTOFF:g} s = "
                   f"{self.tolerance:.3g} with s = {self.robust_sigma:.3g}")
        elif self.rms_distance <= EXACT_RELATIVE * max(1.0, float(np.abs(self.point).max())):
            why = "the control points exactly on one plane"
        else:
            why = (f"robust best-fit plane (least median of distances), tolerance {self.tolerance:.3g} "
                   f"({EXTENT_RELATIVE:g} of the control's extent: nearer, a point does not change the fit measurably)")
        text = f"Plane of the 8-parameter step: {self.count} of {n} points ({where}; rms {self.rms_distance:.3g}) — {why}."
        if off:
            listed = ", ".join(f"{i} ({d:+.3g})" for i, d in off[:12]) + (" …" if len(off) > 12 else "")
            text += f" Not on it (approximation only; the resection uses all points): {listed}."
        return text


def _least_squares_plane(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit normal of the least-squares plane of ``xyz (k, 3)``, k >= 3."""
    c = xyz.mean(axis=0)
    _, _, Vt = np.linalg.svd(xyz - c, full_matrices=False)
    return c, Vt[-1]


def _oriented(normal: np.ndarray) -> np.ndarray:
    """Unit normal with Z >= 0 (ties: X, then Y positive)."""
    n = normal / np.linalg.norm(normal)
    for k in (2, 0, 1):
        if abs(n[k]) > 1e-15:
            return n if n[k] > 0 else -n
    return n


def rotation_to_vertical(normal: np.ndarray) -> np.ndarray:
    """The smallest rotation ``R`` with ``R @ normal = (0, 0, 1)`` (Rodrigues; the identity for +Z)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(n, z)
    s, c = float(np.linalg.norm(axis)), float(n @ z)
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _candidate_planes(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(T, 3)`` and unit normals ``(T, 3)`` of the planes through triples of control points."""
    n = len(xyz)
    if math.comb(n, 3) <= MAX_CANDIDATES:
        triples = np.array([(i, j, k) for i in range(n) for j in range(i + 1, n) for k in range(j + 1, n)])
    else:
        rng = np.random.default_rng(0)  # seeded: the same control always gives the same plane
        triples = np.array([rng.choice(n, 3, replace=False) for _ in range(MAX_CANDIDATES)])
    a, b, c = xyz[triples[:, 0]], xyz[triples[:, 1]], xyz[triples[:, 2]]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    scale = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - a, axis=1)
    keep = length > 1e-9 * np.maximum(scale, 1e-300)  # collinear triples span no plane
    return a[keep], normals[keep] / length[keep, None]


def _exact_floor(xyz: np.ndarray) -> float:
    return EXACT_RELATIVE * max(1.0, float(np.abs(xyz).max()) if xyz.size else 1.0)


def _finish(xyz: np.ndarray, mask: np.ndarray, rule: str, tolerance: float, robust_sigma: float = 0.0) -> ControlPlane:
    """The least-squares plane of the points in ``mask``, with distances and the frame."""
    if mask.sum() < MIN_PLANE_POINTS:
        return ControlPlane.failed(
            "too_few_points",
            f"the 8-parameter approximation needs at least {MIN_PLANE_POINTS} control points on one plane, "
            f"got {int(mask.sum())}" + (f" within {tolerance:.3g} of a plane" if rule != "marked" else " marked"))
    plane_xyz = xyz[mask]
    floor = _exact_floor(xyz)
    z = plane_xyz[:, 2]
    if float(np.ptp(z)) <= floor:  # one Z: the horizontal plane, no frame change (the rule of old)
        normal, point, horizontal = np.array([0.0, 0.0, 1.0]), plane_xyz.mean(axis=0), True
        point[2] = float(z[0])
    else:
        point, normal = _least_squares_plane(plane_xyz)
        normal, horizontal = _oriented(normal), False
        if np.linalg.matrix_rank(plane_xyz - point, tol=floor) < 2:
            return ControlPlane.failed("collinear_points", "the plane points are collinear (on one line): they span no plane")
    distances = (xyz - point) @ normal
    rotation = np.eye(3) if horizontal else rotation_to_vertical(normal)
    if rule == "marked":
        tolerance = float(np.abs(distances[mask]).max())
    return ControlPlane(ok=True, mask=mask.copy(), normal=normal, point=point, distances=distances,
                        tolerance=float(tolerance), rule=rule, rotation=rotation, horizontal=horizontal,
                        robust_sigma=float(robust_sigma))


def control_plane_of_points(
    object_xyz: np.ndarray,
    marked: np.ndarray | None = None,
    tolerance: float | None = None,
) -> ControlPlane:
    """Choose the plane of the 8-parameter step from the control points (see the module docstring).

    Parameters
    ----------
    object_xyz : ndarray, shape (N, 3)
        Control points X, Y, Z [object units].
    marked : ndarray of bool, shape (N,), optional
        The points the user takes as the plane (rule ``marked``); at least 4.
    tolerance : float, optional
        Largest distance from the plane [object units] (rule ``tolerance``); without it and without
        ``marked`` the plane is the robust best-fit plane.

    Returns
    -------
    ControlPlane
        Tests False with ``too_few_points`` (fewer than 4 points on any plane, or marked),
        ``collinear_points``, ``bad_input`` (non-finite or absurdly large numbers, a negative tolerance, a
        mask of the wrong length).
    """
    xyz = np.asarray(object_xyz, float).reshape(-1, 3)
    n = len(xyz)
    if not np.all(np.isfinite(xyz)) or (xyz.size and float(np.abs(xyz).max()) > MAX_COORDINATE):
        return ControlPlane.failed("bad_input", f"control coordinates must be finite numbers below {MAX_COORDINATE:g} "
                                                "in size (their products must not overflow)")
    if marked is not None:
        mask = np.asarray(marked, bool).reshape(-1)
        if mask.shape != (n,):
            return ControlPlane.failed("bad_input", f"{len(mask)} plane marks for {n} control points")
        return _finish(xyz, mask, "marked", 0.0)
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance >= 0):
        return ControlPlane.failed("bad_input", f"the plane tolerance must be a distance >= 0, got {tolerance!r}")
    if n < MIN_PLANE_POINTS:
        return _finish(xyz, np.ones(n, bool), "robust" if tolerance is None else "tolerance", tolerance or 0.0)
    floor = _exact_floor(xyz)
    points, normals = _candidate_planes(xyz)
    if len(points) == 0:
        return ControlPlane.failed("collinear_points", "the control points are collinear (on one line): they span no plane")
    # candidates are scored on at most MAX_SCORED points (seeded): memory and time stay bounded for big control
    scored = xyz if n <= MAX_SCORED else xyz[np.sort(np.random.default_rng(1).choice(n, MAX_SCORED, replace=False))]
    distances = np.abs(scored @ normals.T - np.sum(normals * points, axis=1)).T  # (T, scored)
    if tolerance is not None:
        limit = max(float(tolerance), floor)
        inside = distances <= limit
        count = inside.sum(axis=1)
        spread = np.where(inside, distances**2, 0.0).sum(axis=1)
        best = int(np.lexsort((spread, -count))[0])  # most points, then the tightest
        mask = np.abs((xyz - points[best]) @ normals[best]) <= limit  # all points, from the best candidate
        for _ in range(3):  # refine: least squares on the points, then who is within the tolerance of it
            plane = _finish(xyz, mask, "tolerance", limit)
            if not plane:
                return plane
            new = np.abs(plane.distances) <= limit
            if new.sum() < MIN_PLANE_POINTS or np.array_equal(new, mask):
                return plane
            mask = new
        return _finish(xyz, mask, "tolerance", limit)
    # least median of distances over the candidates, then its robust scale and 2.5 s (reweighted)
    m = len(scored)
    k = (m + 1) // 2  # the lower median: with half the points exactly on a plane, that plane is exact
    median = np.partition(distances, k - 1, axis=1)[:, k - 1]
    best = int(np.argmin(median))
    sigma = 1.4826 * (1.0 + 5.0 / max(1, m - 3)) * float(median[best])
    least = max(EXTENT_RELATIVE * _extent(xyz), floor)
    d = np.abs((xyz - points[best]) @ normals[best])  # all points, from the best candidate
    mask = plane = None
    for _ in range(10):  # the points within 2.5 s, then s from their own least-squares plane, until they hold
        limit = max(ROBUST_CUTOFF * sigma, least)
        new = d <= limit
        if new.sum() < MIN_PLANE_POINTS:
            new = np.zeros(n, bool)
            new[np.argsort(d)[:MIN_PLANE_POINTS]] = True
            limit = float(np.sort(d)[MIN_PLANE_POINTS - 1])
        if mask is not None and np.array_equal(new, mask):
            break
        mask = new
        plane = _finish(xyz, mask, "robust", limit)
        if not plane:
            return plane
        d = np.abs(plane.distances)
        sigma = float(np.sqrt(np.sum(d[mask] ** 2) / max(1, int(mask.sum()) - 3)))
    return _finish(xyz, mask, "robust", limit, sigma if ROBUST_CUTOFF * sigma > least else 0.0)


def _extent(xyz: np.ndarray) -> float:
    """The diagonal of the control's bounding box [object units]."""
    return float(np.linalg.norm(np.ptp(xyz, axis=0))) if len(xyz) else 0.0
