"""The 8-parameter transformation of a single photograph of a plane and the approximate
exterior orientation derived from it (numpy only).

The 8-parameter (plane projective) transformation maps film coordinates
``(u', v')`` [mm] to plane coordinates ``(u, v)`` [object units]::

    u = (a0 + a1 u' + a2 v') / (1 + c1 u' + c2 v')
    v = (b0 + b1 u' + b2 v') / (1 + c1 u' + c2 v')

In the paper's 1-first matrix form (Eq. 1.6.5) that is ``mu (1, u, v) = M_star (1, u', v')``
with ``M_star = [[1, c1, c2], [a0, a1, a2], [b0, b1, b2]]``.

Conventions (see :mod:`apdesk.core.rotations`): film x right, y up, origin at the
principal point, mm; object space right-handed, Z up; ``M = R3(kappa) R2(phi) R1(omega)``
rotates object into image space; ``x = -f m1.(X - XL) / m3.(X - XL)``.

The inversion (8 coefficients + f -> omega, phi, kappa, XL, YL, ZL) follows the note after
Moffitt & Mikhail (App. C) *as corrected* in EIGHT-PARAMETER-NOTES.md, section 3.2:
image origin shifted to the centroid (step 1), atan2 everywhere, corrected [21], [25], [26],
the vertical branch (V), the two-fold ambiguity t / 180 deg - t resolved with the
principal point (step 10) and, for small tilts, XL, YL anchored on the principal point (step 13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from apdesk.core.projectivity import Outcome, Projectivity, apply_projectivity, projectivity_least_squares
from apdesk.core.rotations import opk_from_rotation, rotation_y, rotation_z

COEFFICIENT_NAMES = ("a0", "a1", "a2", "b0", "b1", "b2", "c1", "c2")

#: Below this tilt [rad] (by the principal-point form) the photograph counts as exactly vertical.
VERTICAL_TILT = 1e-8
#: Below this tilt [rad] XL, YL are anchored on the principal point (notes, step 13).
ANCHOR_BELOW_TILT = math.radians(10.0)


def coefficients_from_matrix(M_star: np.ndarray) -> np.ndarray:
    """``(a0, a1, a2, b0, b1, b2, c1, c2)`` of a 1-first plane projectivity, scaled to ``M_star[0,0] = 1``."""
    M = np.asarray(M_star, float) / float(M_star[0, 0])
    return np.array([M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2], M[0, 1], M[0, 2]])


def matrix_from_coefficients(coefficients: np.ndarray) -> np.ndarray:
    """The 1-first matrix ``[[1, c1, c2], [a0, a1, a2], [b0, b1, b2]]`` of 8 coefficients."""
    a0, a1, a2, b0, b1, b2, c1, c2 = np.asarray(coefficients, float)
    return np.array([[1.0, c1, c2], [a0, a1, a2], [b0, b1, b2]])


def translation(offset: np.ndarray) -> np.ndarray:
    """1-first 3x3 matrix adding ``offset (2,)`` to a point."""
    T = np.eye(3)
    T[1:, 0] = offset
    return T


@dataclass
class EightParameterFit(Outcome):
    """The fitted 8-parameter transformation film -> plane; tests False on failure.

    Attributes
    ----------
    coefficients : ndarray, shape (8,)
        ``(a0, a1, a2, b0, b1, b2, c1, c2)`` for film coordinates [mm] about the principal
        point -> plane coordinates (X, Y) as given. Zeros when the horizon passes through
        the origin (then use ``M_star``).
    M_star : ndarray, shape (3, 3)
        The same map, 1-first (Eq. 1.6.5).
    residuals_plane : ndarray, shape (N, 2)
        Observed minus transformed plane coordinates [object units].
    residuals_image : ndarray, shape (N, 2)
        Observed minus back-projected film coordinates [image units, mm].
    image_centroid, plane_centroid : ndarray, shape (2,)
        Centroids used to condition the inversion (notes, step 1).
    image_points : ndarray, shape (N, 2)
        The fitted film coordinates.
    """

    coefficients: np.ndarray = field(default_factory=lambda: np.zeros(8))
    M_star: np.ndarray = field(default_factory=lambda: np.eye(3))
    residuals_plane: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    residuals_image: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    image_centroid: np.ndarray = field(default_factory=lambda: np.zeros(2))
    plane_centroid: np.ndarray = field(default_factory=lambda: np.zeros(2))
    image_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def rms_plane(self) -> float:
        return _rms(self.residuals_plane)

    @property
    def rms_image(self) -> float:
        return _rms(self.residuals_image)

    def as_dict(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(COEFFICIENT_NAMES, self.coefficients)}


def _rms(res: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(res**2, axis=1)))) if len(res) else 0.0


def _check_points(image_xy: np.ndarray, plane_xy: np.ndarray) -> tuple[str, str] | None:
    if image_xy.ndim != 2 or image_xy.shape[1] != 2 or image_xy.shape != plane_xy.shape:
        return "bad_shape", f"need (N, 2) image and plane points, got {image_xy.shape} and {plane_xy.shape}"
    if len(image_xy) < 4:
        return "too_few_points", f"the 8-parameter transformation needs at least 4 points on the plane, got {len(image_xy)}"
    if not (np.all(np.isfinite(image_xy)) and np.all(np.isfinite(plane_xy))):
        return "bad_input", "coordinates must be finite numbers"
    return None  # collinear point sets: reported by projectivity_least_squares as "collinear_points"


def fit_eight_parameters(image_xy: np.ndarray, plane_xy: np.ndarray) -> EightParameterFit:
    """Fit the 8-parameter transformation film -> plane by normalised least squares.

    Parameters
    ----------
    image_xy : ndarray, shape (N, 2)
        Film coordinates [mm] (x right, y up, origin at the principal point), N >= 4.
    plane_xy : ndarray, shape (N, 2)
        Plane coordinates (X, Y) of the same points [object units].

    Returns
    -------
    EightParameterFit
        Tests False with ``error_code`` ``too_few_points``, ``collinear_points``,
        ``degenerate_configuration`` or ``bad_input``.
    """
    img = np.asarray(image_xy, float)
    pln = np.asarray(plane_xy, float)
    problem = _check_points(img, pln)
    if problem:
        return EightParameterFit.failed(*problem)
    fit: Projectivity = projectivity_least_squares(img, pln, min_conditioning=1e-10)
    if not fit:
        return EightParameterFit.failed(fit.error_code, fit.error_message)
    M_star = fit.M_star
    back = apply_projectivity(np.linalg.inv(M_star), pln)
    if not np.all(np.isfinite(back)):
        return EightParameterFit.failed("point_at_infinity", "a control point maps to the horizon of the photograph")
    scale = np.abs(M_star).max()
    coefficients = coefficients_from_matrix(M_star) if abs(M_star[0, 0]) > 1e-12 * scale else np.zeros(8)
    return EightParameterFit(
        ok=True,
        coefficients=coefficients,
        M_star=M_star,
        residuals_plane=fit.residuals,
        residuals_image=img - back,
        image_centroid=img.mean(axis=0),
        plane_centroid=pln.mean(axis=0),
        image_points=img.copy(),
    )


@dataclass
class ApproximateOrientation(Outcome):
    """Exterior orientation from the 8 parameters and f; tests False when there is none.

    Angles in radians (``omega``, ``phi``, ``kappa``, ``tilt``); ``XL, YL, ZL`` in object
    units; ``M`` the object -> image rotation. ``physical`` holds the note's parameters
    (alpha, d, e, alpha', d', e', f', h', h) in the centred frames; ``vertical`` says the
    vertical branch was used, ``anchored`` that XL, YL were anchored on the principal point;
    ``implied_principal_point`` [mm] is the PP the chosen tilt root implies.
    """

    omega: float = 0.0
    phi: float = 0.0
    kappa: float = 0.0
    XL: float = 0.0
    YL: float = 0.0
    ZL: float = 0.0
    tilt: float = 0.0
    M: np.ndarray = field(default_factory=lambda: np.eye(3))
    physical: dict[str, float] = field(default_factory=dict)
    vertical: bool = False
    anchored: bool = False
    implied_principal_point: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def parameters(self) -> np.ndarray:
        """``(omega, phi, kappa, XL, YL, ZL)`` — the start vector of the resection."""
        return np.array([self.omega, self.phi, self.kappa, self.XL, self.YL, self.ZL])


def _implied_principal_point(t: float, f: float, alpha_p: float, d_p: float, e_p: float) -> np.ndarray:
    """PP [mm, centred frame] implied by the tilt root t (notes, step 10)."""
    s = f * math.tan(t / 2.0) - d_p
    return np.array([math.cos(alpha_p) * s + math.sin(alpha_p) * e_p, math.sin(alpha_p) * s - math.cos(alpha_p) * e_p])


def exterior_orientation_from_fit(
    fit: EightParameterFit,
    focal: float,
    z_plane: float,
    principal_point: tuple[float, float] = (0.0, 0.0),
    anchor: bool | None = None,
) -> ApproximateOrientation:
    """Approximate exterior orientation from the 8 parameters and the focal length.

    Parameters
    ----------
    fit : EightParameterFit
        Film [mm, about the principal point] -> plane (X, Y).
    focal : float
        Calibrated focal length f [mm].
    z_plane : float
        Height Z of the control plane.
    principal_point : (float, float)
        Calibrated principal point in the film system (0, 0 when the film origin is the PP);
        it resolves the two-fold ambiguity and the vertical case.
    anchor : bool or None
        Anchor XL, YL on the principal point (notes, step 13); ``None``: when the tilt is
        below 10 deg, where the PP-free position is ill conditioned (error ~ 1/t).

    Returns
    -------
    ApproximateOrientation
        Tests False with the fit's ``error_code`` when the fit failed, or ``bad_focal``,
        ``point_at_infinity``, ``points_beyond_horizon`` (a gross control error), ``mirrored_image``
        (orientation-reversing map: y down?) or ``focal_inconsistent`` (f' < f: the data do
        not fit a camera with this f).

    Notes
    -----
    EIGHT-PARAMETER-NOTES.md, section 3.2, steps 1-15 and V; the note's Eq. [17]-[38].
    """
    if not fit:
        return ApproximateOrientation.failed(fit.error_code or "fit_failed", fit.error_message or "no 8-parameter transformation")
    f = float(focal)
    if not (math.isfinite(f) and f > 0):
        return ApproximateOrientation.failed("bad_focal", f"the focal length must be a positive number, got {focal!r}")
    c0 = fit.image_centroid
    ref = fit.plane_centroid
    pp = np.asarray(principal_point, float) - c0  # PP in the centred film frame
    # Step 1: centred frames; Mc maps centred film -> plane relative to ref.
    Mc = translation(-ref) @ fit.M_star @ translation(c0)
    if abs(Mc[0, 0]) <= 1e-12 * np.abs(Mc).max():
        return ApproximateOrientation.failed("point_at_infinity", "the centroid of the image points lies on the horizon")
    Mc = Mc / Mc[0, 0]
    # every control point must lie on the ground side of the horizon (positive weight)
    if len(fit.image_points) and np.any(1.0 + (fit.image_points - c0) @ Mc[0, 1:] <= 0):
        return ApproximateOrientation.failed(
            "points_beyond_horizon",
            "the 8-parameter map puts control points beyond the horizon: a gross error in the control?",
        )
    a0, a1, a2, b0, b1, b2, c1, c2 = coefficients_from_matrix(Mc)
    # Step 2: orientation check.
    J = (a1 - a0 * c1) * (b2 - b0 * c2) - (a2 - a0 * c2) * (b1 - b0 * c1)
    if J <= 0:
        return ApproximateOrientation.failed(
            "mirrored_image",
            "the image -> plane map reverses orientation: film y must point up (are pixel rows given as y?), "
            "or a control point is grossly wrong",
        )

    def plane_point_of(film_centred: np.ndarray) -> np.ndarray:
        return apply_projectivity(Mc, film_centred[None])[0]

    # Step 3: vertical test by the principal-point form of the tilt.
    r = math.hypot(c1, c2)
    tilt_pp = math.atan2(f * r, 1.0 + c1 * pp[0] + c2 * pp[1])
    if tilt_pp < VERTICAL_TILT:
        S = 0.5 * math.hypot(a1 + b2, a2 - b1)
        theta = math.atan2(a2 - b1, a1 + b2)
        kappa = -theta
        uv = plane_point_of(pp)
        M = rotation_z(kappa)
        return ApproximateOrientation(
            ok=True, omega=0.0, phi=0.0, kappa=_wrap(kappa), XL=float(ref[0] + uv[0]), YL=float(ref[1] + uv[1]),
            ZL=float(z_plane + f * S), tilt=0.0, M=M, physical={"h": f * S}, vertical=True, anchored=True,
            implied_principal_point=pp + c0,
        )
    physical = None
    for g in (1.0 / r, -1.0 / r):  # step 4 (the negative root only if f' <= 0)
        alpha_p = math.atan2(-c2 * g, -c1 * g)  # step 5, corrected [25]
        A = g * (a1 - b2)
        B = g * (a2 + b1)
        d = -(A * math.cos(alpha_p) + B * math.sin(alpha_p))  # step 6, corrected [26]
        e = A * math.sin(alpha_p) - B * math.cos(alpha_p)
        s1 = g * a1 + d * math.cos(alpha_p)  # step 7, corrected [21]
        s2 = g * b1 + e * math.cos(alpha_p)
        h_p = math.hypot(s1, s2)
        alpha = math.atan2(-s2, s1) - alpha_p
        P = (a0 - d) * g / h_p  # step 8, [29]
        Q = (b0 - e) * g / h_p
        d_p = P * math.cos(alpha) - Q * math.sin(alpha)
        e_p = P * math.sin(alpha) + Q * math.cos(alpha)
        f_p = g + d_p  # step 9, [30]
        if f_p > 0:
            physical = dict(alpha=alpha, d=d, e=e, alpha_p=alpha_p, d_p=d_p, e_p=e_p, f_p=f_p, h_p=h_p)
            break
    if physical is None:
        return ApproximateOrientation.failed("focal_inconsistent", "no physical solution: the horizon distance f' is not positive")
    if f_p < f * (1.0 - 1e-9):
        return ApproximateOrientation.failed(
            "focal_inconsistent",
            f"f' = {f_p:.6g} mm < f = {f:.6g} mm: the 8 parameters do not fit a camera of this focal length "
            "(wrong f, film units, or too much noise)",
        )
    # Step 10: the two tilt roots, chosen by the implied principal point.
    sin_t = min(1.0, f / f_p)  # rounding at t = 90 deg
    t1 = math.asin(sin_t)
    candidates = [t1, math.pi - t1]
    pps = [_implied_principal_point(t, f, alpha_p, d_p, e_p) for t in candidates]
    best = int(np.argmin([np.linalg.norm(q - pp) for q in pps]))
    t = candidates[best]
    if sin_t > 0.999:  # near 90 deg asin loses half the digits: the principal-point form instead
        t = tilt_pp
    # Step 11-12: height and nadir -> projection centre.
    h = h_p * math.sin(t)
    ZL = z_plane + h
    NI = h * math.tan(t / 2.0)
    XL = ref[0] + d - NI * math.cos(alpha)
    YL = ref[1] + e + NI * math.sin(alpha)
    # Step 14: rotation [38].
    M = rotation_z(-alpha_p) @ rotation_y(-t) @ rotation_z(-alpha)
    anchored = (t < ANCHOR_BELOW_TILT) if anchor is None else bool(anchor)
    if anchored:  # step 13: through the PP's ground point along the camera axis
        uv = plane_point_of(pp)
        ray = M.T @ np.array([0.0, 0.0, -f])
        lam = (z_plane - ZL) / ray[2]
        XL = ref[0] + uv[0] - lam * ray[0]
        YL = ref[1] + uv[1] - lam * ray[1]
    omega, phi, kappa = opk_from_rotation(M)  # step 15
    physical["h"] = h
    return ApproximateOrientation(
        ok=True, omega=omega, phi=phi, kappa=kappa, XL=float(XL), YL=float(YL), ZL=float(ZL), tilt=t, M=M,
        physical={k: float(v) for k, v in physical.items()}, vertical=False, anchored=anchored,
        implied_principal_point=pps[best] + c0,
    )


def _wrap(angle: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    return float(math.atan2(math.sin(angle), math.cos(angle)))


def approximate_orientation(
    image_xy: np.ndarray,
    object_xyz: np.ndarray,
    focal: float,
    principal_point: tuple[float, float] = (0.0, 0.0),
) -> tuple[EightParameterFit, ApproximateOrientation]:
    """8-parameter fit + exterior orientation from control points on one horizontal plane.

    Parameters
    ----------
    image_xy : ndarray, shape (N, 2)
        Film coordinates [mm], x right, y up, origin at the principal point.
    object_xyz : ndarray, shape (N, 3)
        Object coordinates; all Z must be equal (the control plane).
    focal : float
        f [mm].

    Returns
    -------
    (EightParameterFit, ApproximateOrientation)
        Both test False (with the same reason) when the fit fails.
    """
    xyz = np.asarray(object_xyz, float).reshape(-1, 3)
    if len(xyz) and np.ptp(xyz[:, 2]) > 1e-9 * max(1.0, float(np.abs(xyz[:, 2]).max())):
        fail = EightParameterFit.failed("not_planar", "the 8-parameter points must share one Z (a horizontal plane)")
        return fail, ApproximateOrientation.failed(fail.error_code, fail.error_message)
    fit = fit_eight_parameters(image_xy, xyz[:, :2])
    if not fit:
        return fit, ApproximateOrientation.failed(fit.error_code, fit.error_message)
    return fit, exterior_orientation_from_fit(fit, focal, float(xyz[0, 2]), principal_point)


@dataclass(frozen=True)
class NoteQuantity:
    """One intermediate quantity of the eight-parameter note (EIGHT-PARAMETER-NOTES.md, section 3).

    Attributes
    ----------
    key : str
        Stable machine name (JSON key): ``alpha``, ``d``, ``e``, ``alpha_p``, ``d_p``, ``e_p``, ``f_p``,
        ``h_p``, ``t``, ``h``.
    symbol : str
        The note's symbol (``α``, ``d``, ``α'``, ``f'`` ...).
    value : float
        Radians for angles, mm for image quantities, object units for ground quantities.
    unit : {"rad", "mm", "object"}
    equation : str
        Where the note defines it, with the erratum of EIGHT-PARAMETER-NOTES.md section 4 where the print is wrong.
    meaning : str
        What it is, in one line.
    """

    key: str
    symbol: str
    value: float
    unit: str
    equation: str
    meaning: str

    @property
    def display_value(self) -> float:
        """The value as shown: degrees for angles, else :attr:`value`."""
        return math.degrees(self.value) if self.unit == "rad" else self.value

    @property
    def display_unit(self) -> str:
        return {"rad": "deg", "mm": "mm", "object": ""}[self.unit]


#: key -> (symbol, unit, equation, meaning), in the note's order of computation (steps 4-11).
NOTE_QUANTITY_TABLE: dict[str, tuple[str, str, str, str]] = {
    "alpha_p": ("α'", "rad", "[25], erratum 6 (atan2(-c2, -c1))",
                "direction of the principal line in the image (x' axis from u')"),
    "d": ("d", "object", "[26], erratum 7", "ground isocentre, u (plane frame, about the control centroid)"),
    "e": ("e", "object", "[26], erratum 7", "ground isocentre, v (plane frame, about the control centroid)"),
    "h_p": ("h'", "object", "[27]", "ground distance from the isocentre to the line under the lens plane"),
    "alpha": ("α", "rad", "[28], erratum 8 (atan2)", "direction of the ground x axis, clockwise from +u"),
    "d_p": ("d'", "mm", "[29]", "image isocentre offset along x' (film, about the image centroid)"),
    "e_p": ("e'", "mm", "[29]", "image isocentre offset along y' (film, about the image centroid)"),
    "f_p": ("f'", "mm", "[30]", "image distance from the isocentre to the true horizon, f / sin t"),
    "t": ("t", "rad", "[31], erratum 9 (root by the principal point)", "tilt of the camera axis from the vertical"),
    "h": ("h", "object", "[32]", "flying height above the control plane, h' sin t"),
}


def note_quantities(approximation: ApproximateOrientation) -> tuple[NoteQuantity, ...]:
    """The note's intermediate quantities α', d, e, h', α, d', e', f', t, h of an approximation.

    Parameters
    ----------
    approximation : ApproximateOrientation
        From :func:`exterior_orientation_from_fit` (or :func:`apdesk.core.resection.orient_photograph`).

    Returns
    -------
    tuple of NoteQuantity
        In the note's order of computation (:data:`NOTE_QUANTITY_TABLE`). Empty when the approximation
        failed; for a vertical photograph (step V: α', d, e, d', e', f', h' undefined) only t = 0 and h.

    Notes
    -----
    EIGHT-PARAMETER-NOTES.md section 3.2, steps 4-11: d, e, h' in the plane frame about the centroid of the
    plane points, d', e' in film mm about the centroid of their images (step 1); the note's Eq. [24]-[32].
    """
    if not approximation:
        return ()
    values = dict(approximation.physical)
    values["t"] = float(approximation.tilt)
    out = []
    for key, (symbol, unit, equation, meaning) in NOTE_QUANTITY_TABLE.items():
        if key in values and math.isfinite(values[key]):
            out.append(NoteQuantity(key, symbol, float(values[key]), unit, equation, meaning))
    return tuple(out)
