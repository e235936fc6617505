"""Rigorous space resection of a single photograph by the collinearity equations (numpy only).

Conventions (as :mod:`apdesk.core.rotations`): ``M = R3(kappa) R2(phi) R1(omega)`` rotates
object into image space; with ``D = M (X - XL)``::

    x = px - f D1 / D3,    y = py - f D2 / D3

film x right, y up, origin at the principal point, mm; object space right-handed, Z up;
points in front of the camera have ``D3 < 0``. The six unknowns are
``(omega, phi, kappa)`` [rad] and ``(XL, YL, ZL)`` [object units].

The adjustment is Gauss-Newton with Levenberg-Marquardt damping (Marquardt's diagonal
scaling) and an analytic Jacobian, started from the 8-parameter approximation
(:mod:`apdesk.core.eight_parameter`). Standard deviations come from
``sigma0^2 (A^T A)^-1`` with ``sigma0^2 = v^T v / (2N - 6)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from apdesk.core.control_plane import ControlPlane, control_plane_of_points
from apdesk.core.eight_parameter import (ApproximateOrientation, exterior_orientation_from_fit, fit_eight_parameters,
                                         note_quantities)
from apdesk.core.projectivity import Outcome, scheimpflug_line
from apdesk.core.rotations import opk_from_rotation, rotation_from_opk, rotation_x, rotation_y, rotation_z

PARAMETER_NAMES = ("omega", "phi", "kappa", "XL", "YL", "ZL")


def project_collinearity(
    object_xyz: np.ndarray,
    parameters: np.ndarray,
    focal: float,
    principal_point: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Film coordinates ``(N, 2)`` [mm] of object points ``(N, 3)`` for ``(omega, phi, kappa, XL, YL, ZL)``."""
    p = np.asarray(parameters, float)
    M = rotation_from_opk(*p[:3])
    D = (np.asarray(object_xyz, float).reshape(-1, 3) - p[3:6]) @ M.T
    return np.column_stack([principal_point[0] - focal * D[:, 0] / D[:, 2], principal_point[1] - focal * D[:, 1] / D[:, 2]])


def _design(object_xyz: np.ndarray, p: np.ndarray, focal: float, pp: np.ndarray):
    """Predicted film coordinates (2N,) and the Jacobian (2N, 6), rows interleaved x, y."""
    R1, R2, R3 = rotation_x(p[0]), rotation_y(p[1]), rotation_z(p[2])
    sw, cw, sp, cp, sk, ck = math.sin(p[0]), math.cos(p[0]), math.sin(p[1]), math.cos(p[1]), math.sin(p[2]), math.cos(p[2])
    # derivatives of the passive elementary rotations
    dR1 = np.array([[0.0, 0.0, 0.0], [0.0, -sw, cw], [0.0, -cw, -sw]])
    dR2 = np.array([[-sp, 0.0, -cp], [0.0, 0.0, 0.0], [cp, 0.0, -sp]])
    dR3 = np.array([[-sk, ck, 0.0], [-ck, -sk, 0.0], [0.0, 0.0, 0.0]])
    R32 = R3 @ R2
    M = R32 @ R1
    # d D / d parameter as (6, 3, 3) matrices acting on (X - XL), and -M for the centre
    dM = np.stack([R32 @ dR1, R3 @ dR2 @ R1, dR3 @ R2 @ R1])
    dX = object_xyz - p[3:6]
    D = dX @ M.T
    dD = np.empty((len(D), 6, 3))
    dD[:, :3, :] = np.einsum("kij,nj->nki", dM, dX)
    dD[:, 3:, :] = -M.T  # d D_i / d XL_j = -M[i, j]
    D1, D2, D3 = D[:, 0:1], D[:, 1:2], D[:, 2:3]
    N = len(D)
    A = np.empty((2 * N, 6))
    pred = np.empty(2 * N)
    # a point in the camera's principal plane (D3 = 0, or D3**2 underflowing) gives inf / nan here without a
    # warning; every caller rejects such a state by its D3 < 0 test
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        A[0::2] = -focal * (dD[:, :, 0] * D3 - D1 * dD[:, :, 2]) / D3**2
        A[1::2] = -focal * (dD[:, :, 1] * D3 - D2 * dD[:, :, 2]) / D3**2
        pred[0::2] = pp[0] - focal * D[:, 0] / D[:, 2]
        pred[1::2] = pp[1] - focal * D[:, 1] / D[:, 2]
    return pred, A, D


@dataclass
class ResectionResult(Outcome):
    """Result of :func:`resect`; tests False when the adjustment failed.

    Attributes
    ----------
    parameters : ndarray, shape (6,)
        ``(omega, phi, kappa, XL, YL, ZL)``, radians and object units.
    sigma : ndarray, shape (6,)
        Standard deviations of the same (``sigma0^2 (A^T A)^-1``); zeros when there is no
        redundancy.
    residuals : ndarray, shape (N, 2)
        Observed minus computed film coordinates [mm].
    rms_image : float
        sqrt(v^T v / N) over the residual vectors [mm].
    sigma0 : float
        sqrt(v^T v / (2N - 6)) [mm].
    iterations : int
    """

    parameters: np.ndarray = field(default_factory=lambda: np.zeros(6))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(6))
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    residuals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    rms_image: float = 0.0
    sigma0: float = 0.0
    iterations: int = 0

    @property
    def M(self) -> np.ndarray:
        return rotation_from_opk(*self.parameters[:3])


def resect(
    image_xy: np.ndarray,
    object_xyz: np.ndarray,
    focal: float,
    initial: np.ndarray,
    principal_point: tuple[float, float] = (0.0, 0.0),
    max_iterations: int = 50,
    tolerance: float = 1e-12,
) -> ResectionResult:
    """Collinearity space resection (Levenberg-Marquardt) from an approximate orientation.

    Parameters
    ----------
    image_xy : ndarray, shape (N, 2)
        Film coordinates [mm] (x right, y up, origin at the principal point), N >= 4.
    object_xyz : ndarray, shape (N, 3)
        Control points, anywhere in space (not only on a plane).
    focal : float
        f [mm].
    initial : ndarray, shape (6,)
        Start ``(omega, phi, kappa, XL, YL, ZL)``, e.g. ``ApproximateOrientation.parameters``.
    max_iterations : int
    tolerance : float
        Stop when the relative decrease of v^T v and the step are below this.

    Returns
    -------
    ResectionResult
        Tests False with ``too_few_points``, ``bad_input``, ``singular`` (the points do not
        determine the orientation), ``no_convergence`` or ``points_behind_camera``.
    """
    img = np.asarray(image_xy, float)
    obj = np.asarray(object_xyz, float)
    if img.ndim != 2 or img.shape[1] != 2 or obj.shape != (len(img), 3):
        return ResectionResult.failed("bad_shape", f"need (N, 2) image and (N, 3) object points, got {img.shape} and {obj.shape}")
    if len(img) < 4:
        return ResectionResult.failed("too_few_points", f"the resection needs at least 4 control points, got {len(img)}")
    p = np.asarray(initial, float).copy()
    f = float(focal)
    if not (np.all(np.isfinite(img)) and np.all(np.isfinite(obj)) and np.all(np.isfinite(p)) and math.isfinite(f) and f > 0):
        return ResectionResult.failed("bad_input", "coordinates, start values and focal length must be finite (f > 0)")
    pp = np.asarray(principal_point, float)
    obs = img.reshape(-1)
    pred, A, D = _design(obj, p, f, pp)
    if np.any(D[:, 2] >= 0):
        return ResectionResult.failed("points_behind_camera", "the start orientation puts control points behind the camera")
    v = obs - pred
    cost = float(v @ v)
    lam = 1e-6
    iterations = 0
    converged = False
    for iterations in range(1, max_iterations + 1):
        N_ = A.T @ A
        g = A.T @ v
        diag = np.diag(N_).copy()
        diag[diag == 0] = 1.0
        while True:
            try:
                step = np.linalg.solve(N_ + lam * np.diag(diag), g)
            except np.linalg.LinAlgError:
                return ResectionResult.failed("singular", "the control points do not determine the orientation (normal matrix singular)")
            trial = p + step
            pred_t, A_t, D_t = _design(obj, trial, f, pp)
            v_t = obs - pred_t
            cost_t = float(v_t @ v_t)
            if np.all(D_t[:, 2] < 0) and np.isfinite(cost_t) and cost_t <= cost * (1 + 1e-15) + 1e-300:
                break
            lam *= 10.0
            if lam > 1e12:
                break
        if lam > 1e12:
            converged = cost < 1e-20 * len(obs)
            break
        small_step = np.all(np.abs(step[:3]) < 1e-13) and np.all(np.abs(step[3:]) < 1e-10 * (1 + np.abs(p[3:])))
        decrease = cost - cost_t
        p, A, v, D = trial, A_t, v_t, D_t
        cost = cost_t
        lam = max(lam / 10.0, 1e-12)
        if small_step or decrease <= tolerance * cost:
            converged = True
            break
    if not converged:
        return ResectionResult.failed("no_convergence", f"the resection did not converge in {max_iterations} iterations")
    N_ = A.T @ A
    try:
        Q = np.linalg.inv(N_)
    except np.linalg.LinAlgError:
        return ResectionResult.failed("singular", "the control points do not determine the orientation (normal matrix singular)")
    if not np.all(np.isfinite(Q)) or np.linalg.cond(N_) > 1e18:
        return ResectionResult.failed("singular", "the control points do not determine the orientation (normal matrix singular)")
    dof = len(obs) - 6
    sigma0_sq = cost / dof if dof > 0 else 0.0
    cov = Q * sigma0_sq
    residuals = v.reshape(-1, 2)
    p[:3] = np.arctan2(np.sin(p[:3]), np.cos(p[:3]))
    return ResectionResult(
        ok=True,
        parameters=p,
        sigma=np.sqrt(np.clip(np.diag(cov), 0.0, None)),
        covariance=cov,
        residuals=residuals,
        rms_image=float(np.sqrt(cost / len(img))),
        sigma0=float(math.sqrt(sigma0_sq)),
        iterations=iterations,
    )


@dataclass
class PhotographOrientation(Outcome):
    """The whole single-photo orientation: control plane, 8-parameter fit, approximation, resection.

    ``control_plane`` says which control points were taken as the plane of the 8-parameter fit and why
    (:mod:`apdesk.core.control_plane`); ``plane`` is its mask. The fit is in the plane frame (object
    coordinates for a horizontal plane); the approximation and the resection are in object space, and
    the resection uses all points. Tests False with the failing step's reason.
    """

    plane: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    fit: object = None
    approximation: object = None
    resection: ResectionResult | None = None
    control_plane: ControlPlane | None = None

    @property
    def note_quantities(self) -> tuple:
        """The eight-parameter note's α', d, e, h', α, d', e', f', t, h (:func:`~apdesk.core.eight_parameter.note_quantities`)."""
        return note_quantities(self.approximation) if self.approximation is not None else ()


def plane_mask(object_xyz: np.ndarray) -> np.ndarray:
    """The control points taken as the plane of the 8-parameter step (robust best-fit plane, see
    :func:`apdesk.core.control_plane.control_plane_of_points`); all False when there is none."""
    xyz = np.asarray(object_xyz, float).reshape(-1, 3)
    plane = control_plane_of_points(xyz)
    return plane.mask if plane else np.zeros(len(xyz), bool)


def _approximation_on_plane(img: np.ndarray, obj: np.ndarray, plane: ControlPlane, focal: float,
                            principal_point: tuple[float, float]):
    """The 8-parameter fit in the plane frame and the approximation mapped back into object space."""
    q = plane.in_plane_frame(obj[plane.mask])
    fit = fit_eight_parameters(img[plane.mask], q[:, :2])
    if not fit:
        return fit, ApproximateOrientation.failed(fit.error_code, fit.error_message)
    approx = exterior_orientation_from_fit(fit, focal, float(plane.point[2]), principal_point)
    if approx and not plane.horizontal:
        M, L = plane.orientation_in_object(approx.M, np.array([approx.XL, approx.YL, approx.ZL]))
        omega, phi, kappa = opk_from_rotation(M)
        approx = replace(approx, omega=omega, phi=phi, kappa=kappa, XL=float(L[0]), YL=float(L[1]),
                         ZL=float(L[2]), M=M)
    return fit, approx


def orient_photograph(
    image_xy: np.ndarray,
    object_xyz: np.ndarray,
    focal: float,
    principal_point: tuple[float, float] = (0.0, 0.0),
    plane_marked: np.ndarray | None = None,
    plane_tolerance: float | None = None,
) -> PhotographOrientation:
    """Choose the control plane, 8-parameter approximation on its points, then the rigorous resection on all.

    Parameters
    ----------
    image_xy : ndarray, shape (N, 2)
        Film coordinates [mm], x right, y up, about the principal point.
    object_xyz : ndarray, shape (N, 3)
        Control points anywhere in space; at least 4 of them near one plane.
    focal : float
        f [mm].
    plane_marked : ndarray of bool, shape (N,), optional
        The points the user takes as the plane.
    plane_tolerance : float, optional
        Largest distance of a plane point from the plane [object units]; default: the robust best-fit
        plane with its own tolerance (:func:`apdesk.core.control_plane.control_plane_of_points`).

    Returns
    -------
    PhotographOrientation
        ``error_code`` from the failing step (``too_few_points``, ``collinear_points``,
        ``focal_inconsistent``, ``mirrored_image``, ``no_convergence``, ...); ``control_plane`` is set
        whenever a plane was found.
    """
    img = np.asarray(image_xy, float).reshape(-1, 2)
    obj = np.asarray(object_xyz, float).reshape(-1, 3)
    if len(img) != len(obj):
        return PhotographOrientation.failed("bad_input", f"{len(img)} image points but {len(obj)} control points")
    if not (math.isfinite(float(focal)) and float(focal) > 0):
        return PhotographOrientation.failed("bad_focal", f"the focal length must be a positive number of mm, got {focal}")
    plane = control_plane_of_points(obj, plane_marked, plane_tolerance)
    if not plane:
        return PhotographOrientation.failed(plane.error_code, plane.error_message)
    fit, approx = _approximation_on_plane(img, obj, plane, focal, principal_point)
    if not approx and approx.error_code == "mirrored_image" and abs(float(plane.normal[2])) < 0.5:
        plane = plane.flipped()  # a steep plane (a facade): the camera is on the other side of it
        fit, approx = _approximation_on_plane(img, obj, plane, focal, principal_point)
    if not approx:
        out = PhotographOrientation.failed(approx.error_code, approx.error_message)
        out.plane, out.fit, out.approximation, out.control_plane = plane.mask, fit, approx, plane
        return out
    result = resect(img, obj, focal, approx.parameters, principal_point)
    if not result:
        out = PhotographOrientation.failed(result.error_code, result.error_message)
        out.plane, out.fit, out.approximation, out.resection, out.control_plane = plane.mask, fit, approx, result, plane
        return out
    return PhotographOrientation(ok=True, plane=plane.mask, fit=fit, approximation=approx, resection=result,
                                 control_plane=plane)


def scheimpflug_line_on_plane(
    M: np.ndarray, centre: np.ndarray, z_plane: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """Point and unit direction (object X, Y) of S = control plane ∩ lens plane (paper 1.6).

    In camera (lens) coordinates ``z = M (X - L)`` the plane Z = z_plane is
    ``a = (ZL - z_plane, m13, m23, m33)`` and S is ``a0 + a1 z1 + a2 z2 = 0`` in z3 = 0.
    ``None`` for a vertical photograph (S at infinity). S is the line of the plane whose
    image lies at infinity (m3.(X - L) = 0 on it).
    """

    a = np.array([centre[2] - z_plane, M[0, 2], M[1, 2], M[2, 2]])
    s = scheimpflug_line(a)
    n = float(np.hypot(s[1], s[2]))
    if n < 1e-12:
        return None
    foot = -s[0] * s[1:] / n**2  # the point of S nearest the axis
    direction = np.array([-s[2], s[1]]) / n
    p0 = M.T @ np.r_[foot, 0.0] + centre
    p1 = M.T @ np.r_[foot + direction, 0.0] + centre
    d = (p1 - p0)[:2]
    return p0[:2], d / np.linalg.norm(d)


def simulate_photograph(
    rng: np.random.Generator,
    tilt: float,
    swing: float,
    azimuth: float,
    n_points: int = 12,
    focal: float = 152.0,
    film_size: float = 230.0,
    height: float = 1500.0,
    z_plane: float = 250.0,
    relief: float = 0.0,
    n_on_plane: int | None = None,
    noise_mm: float = 0.0,
    centre_xy: tuple[float, float] = (5000.0, 3000.0),
) -> dict:
    """A seeded synthetic frame photograph over a plane or terrain (for tests and benchmarks).

    The camera is ``M = R3(swing) R1(tilt) R3(azimuth)``, ``height`` above the plane
    Z = ``z_plane``, XL, YL within +-500 m of ``centre_xy``. Image points are uniform in the
    format (5 mm margin) with rays at most 80 deg from the nadir; they are intersected with
    the plane, then (``relief`` > 0) all but the first ``n_on_plane`` (default: half)
    object points are moved up/down by a uniform height in [-relief, relief] and reprojected. Gaussian noise ``noise_mm`` is added to
    the image coordinates.

    Returns
    -------
    dict
        ``image`` (N, 2) noisy film mm, ``image_true`` (N, 2), ``object`` (N, 3),
        ``truth`` (6,) (omega, phi, kappa, XL, YL, ZL), ``M`` (3, 3), ``focal``.
    """

    M = rotation_z(swing) @ rotation_x(tilt) @ rotation_z(azimuth)
    L = np.array([centre_xy[0] + rng.uniform(-500, 500), centre_xy[1] + rng.uniform(-500, 500), z_plane + height])
    half = film_size / 2.0 - 5.0
    keep = (n_points + 1) // 2 if n_on_plane is None else n_on_plane
    pts_obj: list[np.ndarray] = []
    while len(pts_obj) < n_points:
        xy = rng.uniform(-half, half, size=2)
        ray = M.T @ np.array([xy[0], xy[1], -focal])
        if ray[2] >= -math.cos(math.radians(80.0)) * np.linalg.norm(ray):
            continue
        lam = (z_plane - L[2]) / ray[2]
        X = L + lam * ray
        X[2] = z_plane  # exactly on the plane
        if relief > 0 and len(pts_obj) >= keep:
            X[2] += rng.uniform(-relief, relief)
        pts_obj.append(X)
    obj = np.array(pts_obj)
    omega, phi, kappa = opk_from_rotation(M)
    truth = np.array([omega, phi, kappa, *L])
    img_true = project_collinearity(obj, truth, focal)
    img = img_true + rng.normal(0.0, noise_mm, img_true.shape) if noise_mm > 0 else img_true.copy()
    return {"image": img, "image_true": img_true, "object": obj, "truth": truth, "M": M, "focal": focal}
