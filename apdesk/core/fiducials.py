"""Interior orientation of a scanned photograph from its fiducial marks (numpy only).

A metric camera exposes fiducial marks on the film whose positions in the film plane are known from the
camera's calibration certificate (*calibrated film coordinates*, mm, x right, y up). On a scan their pixel
positions are measured (*scanner coordinates*, px, x right, y down, integers at pixel centres). The map
scanner -> film absorbs the scanner's pixel size in x and y, the rotation of the film on the scanner
platen, its shift, a shear (non-perpendicular scanner axes), a mirror (film scanned emulsion up) and —
with the projective model — a slight tilt of the film plane::

    affine      (x_f, y_f) = A (x, y) + a                    6 parameters, >= 3 fiducials
    projective  (x_f, y_f, 1) ~ H (x, y, 1)                  8 parameters, >= 4 fiducials

The fit is least squares in the film plane: residuals ``v = film_calibrated - film(scanner)`` [µm];
``sigma0 = sqrt(vᵀv / (2N - u))`` with u = 6 or 8. The projective fit starts from the normalised DLT
(Hartley) and is refined by Gauss-Newton on the film residuals (the geometric error, not the algebraic).

Film coordinates about the principal point (what the resection takes) are ``film - principal_point``,
where the principal point is given in the calibrated fiducial system (the certificate's x0, y0).

Matrices act on 1-last column vectors (as OpenCV's homographies): ``matrix @ (x, y, 1)``, pixels in,
film mm out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from apdesk.core.projectivity import Outcome

FIDUCIAL_MODELS = ("affine", "projective")
#: Fiducials needed by each model (the unknowns / 2).
MIN_FIDUCIALS = {"affine": 3, "projective": 4}
PARAMETER_COUNT = {"affine": 6, "projective": 8}


@dataclass
class FiducialFit(Outcome):
    """The fitted map scanner pixels -> calibrated film mm; tests False when there is none.

    Attributes
    ----------
    model : {"affine", "projective"}
    matrix : ndarray, shape (3, 3)
        ``(x_f, y_f, 1) ~ matrix @ (x, y, 1)``: pixels -> film mm (``matrix[2] = (0, 0, 1)`` when affine).
    scanner_px : ndarray, shape (N, 2)
        The measured fiducials [px].
    film_mm : ndarray, shape (N, 2)
        Their calibrated film coordinates [mm].
    residuals_um : ndarray, shape (N, 2)
        Calibrated minus transformed film coordinates [µm].
    sigma0_um : float
        ``sqrt(vᵀv / (2N - u))`` [µm]; 0 without redundancy.
    dof : int
        ``2N - u``.
    iterations : int
        Gauss-Newton steps of the projective refinement (0 for affine).
    """

    model: str = "affine"
    matrix: np.ndarray = field(default_factory=lambda: np.eye(3))
    scanner_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    film_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    residuals_um: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    sigma0_um: float = 0.0
    dof: int = 0
    iterations: int = 0

    @property
    def rms_um(self) -> float:
        """rms length of the residual vectors, sqrt(vᵀv / N) [µm]."""
        r = self.residuals_um
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if len(r) else 0.0

    def film_from_scanner(self, scanner_px: np.ndarray) -> np.ndarray:
        """Film coordinates ``(N, 2)`` [mm, calibrated fiducial system] of scanner pixels ``(N, 2)``."""
        return apply_one_last(self.matrix, scanner_px)

    def scanner_from_film(self, film_mm: np.ndarray) -> np.ndarray:
        """Scanner pixels ``(N, 2)`` of film coordinates ``(N, 2)`` [mm] (the inverse map)."""
        return apply_one_last(np.linalg.inv(self.matrix), film_mm)

    def jacobian(self, scanner_px: np.ndarray) -> np.ndarray:
        """``d film / d pixel`` ``(N, 2, 2)`` [mm / px] at each point (constant for affine)."""
        px = np.asarray(scanner_px, float).reshape(-1, 2)
        H = self.matrix
        h = np.column_stack([px, np.ones(len(px))]) @ H.T
        w = h[:, 2:3]
        out = np.empty((len(px), 2, 2))
        for i in range(2):
            out[:, i, :] = (H[i, :2][None, :] * w - h[:, i:i + 1] * H[2, :2][None, :]) / w**2
        return out

    def pixel_offsets(self, scanner_px: np.ndarray, film_offsets_mm: np.ndarray) -> np.ndarray:
        """Film offsets ``(N, 2)`` [mm] (e.g. residuals) at ``scanner_px`` as pixel offsets ``(N, 2)``."""
        J = self.jacobian(scanner_px)
        d = np.asarray(film_offsets_mm, float).reshape(-1, 2)
        return np.linalg.solve(J, d[:, :, None])[:, :, 0]

    def pixel_line(self, line: np.ndarray, principal_point_mm: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """A film line ``l0 + l1 x + l2 y = 0`` (film about the principal point, constant first) in pixels.

        Returns ``(k0, k1, k2)`` with ``k0 + k1 x_px + k2 y_px = 0`` (constant first, not normalised): the
        film line ``(l1, l2, l0 - l1 x0 - l2 y0)`` (1-last, in the fiducial system) pulled back by ``matrixᵀ``.
        """
        l0, l1, l2 = (float(v) for v in np.asarray(line, float).reshape(3))
        x0, y0 = principal_point_mm
        k = self.matrix.T @ np.array([l1, l2, l0 - l1 * x0 - l2 * y0])
        return np.array([k[2], k[0], k[1]])

    @property
    def affine_part(self) -> np.ndarray:
        """The linear part ``A (2, 2)`` [mm / px] (of the projectivity at the origin's row normalisation)."""
        H = self.matrix / self.matrix[2, 2]
        return H[:2, :2]

    @property
    def pixel_size_um(self) -> np.ndarray:
        """Scanner pixel size along the scan's x and y axes, ``(2,)`` [µm] (the column lengths of A)."""
        return 1000.0 * np.linalg.norm(self.affine_part, axis=0)

    @property
    def rotation_deg(self) -> float:
        """Rotation of the scanner x axis in the film system [deg] (counter-clockwise from film x)."""
        a = self.affine_part[:, 0]
        return math.degrees(math.atan2(a[1], a[0]))

    @property
    def shear_deg(self) -> float:
        """Departure of the scanner axes from perpendicular, seen on the film [deg] (0 for a perfect scanner)."""
        A = self.affine_part
        c = float(A[:, 0] @ A[:, 1]) / float(np.linalg.norm(A[:, 0]) * np.linalg.norm(A[:, 1]))
        return math.degrees(math.asin(max(-1.0, min(1.0, c))))

    @property
    def mirrored(self) -> bool:
        """True when the scan is mirrored against the film (x right / y down pixels normally give det A < 0)."""
        return float(np.linalg.det(self.affine_part)) > 0


def apply_one_last(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """``H @ (x, y, 1)`` de-homogenised: ``(N, 2)`` points through a 1-last 3x3 matrix."""
    p = np.asarray(xy, float).reshape(-1, 2)
    h = np.column_stack([p, np.ones(len(p))]) @ np.asarray(H, float).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[:, :2] / h[:, 2:3]


def _normaliser(p: np.ndarray) -> np.ndarray:
    """Hartley's similarity: centroid to the origin, mean distance sqrt(2)."""
    c = p.mean(axis=0)
    d = float(np.mean(np.linalg.norm(p - c, axis=1)))
    s = math.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def _affine(px: np.ndarray, film: np.ndarray) -> np.ndarray:
    Tp, Tf = _normaliser(px), _normaliser(film)
    p = apply_one_last(Tp, px)
    f = apply_one_last(Tf, film)
    design = np.column_stack([p, np.ones(len(p))])
    coef, *_ = np.linalg.lstsq(design, f, rcond=None)
    A = np.eye(3)
    A[:2, :] = coef.T
    return np.linalg.inv(Tf) @ A @ Tp


def _projective(px: np.ndarray, film: np.ndarray) -> np.ndarray:
    Tp, Tf = _normaliser(px), _normaliser(film)
    p = apply_one_last(Tp, px)
    f = apply_one_last(Tf, film)
    rows = []
    for (x, y), (u, v) in zip(p, f):
        rows.append([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u])
        rows.append([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v])
    _, _, Vt = np.linalg.svd(np.array(rows))
    H = np.linalg.inv(Tf) @ Vt[-1].reshape(3, 3) @ Tp
    return H / H[2, 2]


def _refine_projective(H: np.ndarray, px: np.ndarray, film: np.ndarray, max_iterations: int = 20):
    """Gauss-Newton on the film residuals, ``H[2, 2] = 1``, in normalised pixels (for conditioning)."""
    Tp = _normaliser(px)
    p = apply_one_last(Tp, px)
    G = H @ np.linalg.inv(Tp)
    G = G / G[2, 2]
    h = G.reshape(-1)[:8].copy()
    iterations = 0

    def residual(h_):
        Gm = np.append(h_, 1.0).reshape(3, 3)
        return (film - apply_one_last(Gm, p)).reshape(-1)

    v = residual(h)
    for iterations in range(1, max_iterations + 1):
        x, y = p[:, 0], p[:, 1]
        w = h[6] * x + h[7] * y + 1.0
        u_ = (h[0] * x + h[1] * y + h[2]) / w
        v_ = (h[3] * x + h[4] * y + h[5]) / w
        J = np.zeros((2 * len(p), 8))
        J[0::2, 0], J[0::2, 1], J[0::2, 2] = x / w, y / w, 1.0 / w
        J[1::2, 3], J[1::2, 4], J[1::2, 5] = x / w, y / w, 1.0 / w
        J[0::2, 6], J[0::2, 7] = -u_ * x / w, -u_ * y / w
        J[1::2, 6], J[1::2, 7] = -v_ * x / w, -v_ * y / w
        step, *_ = np.linalg.lstsq(J, v, rcond=None)
        trial = h + step
        v_t = residual(trial)
        if not np.all(np.isfinite(v_t)) or v_t @ v_t > v @ v:
            break
        h, v = trial, v_t
        if np.abs(step).max() < 1e-14 * (1.0 + np.abs(h).max()):
            break
    G = np.append(h, 1.0).reshape(3, 3)
    H = G @ Tp
    return H / H[2, 2], iterations


def fit_fiducials(scanner_px: np.ndarray, film_mm: np.ndarray, model: str = "affine") -> FiducialFit:
    """Fit the map scanner pixels -> calibrated film coordinates from measured fiducial marks.

    Parameters
    ----------
    scanner_px : ndarray, shape (N, 2)
        Measured fiducial positions on the scan [px] (x right, y down).
    film_mm : ndarray, shape (N, 2)
        Their calibrated film coordinates [mm] (x right, y up), from the camera's calibration certificate.
    model : {"affine", "projective"}

    Returns
    -------
    FiducialFit
        Tests False with ``bad_model``, ``bad_shape``, ``bad_input`` (non-finite), ``too_few_fiducials``,
        ``collinear_fiducials`` (the marks do not span the film plane) or ``singular_map``.
    """
    if model not in FIDUCIAL_MODELS:
        return FiducialFit.failed("bad_model", f"the fiducial model is 'affine' or 'projective', got {model!r}")
    px = np.asarray(scanner_px, float)
    film = np.asarray(film_mm, float)
    if px.ndim != 2 or px.shape[1:] != (2,) or film.shape != px.shape:
        return FiducialFit.failed("bad_shape", f"need (N, 2) scanner and film coordinates, got {px.shape} and {film.shape}")
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(film))):
        return FiducialFit.failed("bad_input", "fiducial coordinates must be finite numbers")
    need = MIN_FIDUCIALS[model]
    if len(px) < need:
        return FiducialFit.failed("too_few_fiducials",
                                  f"the {model} interior orientation needs at least {need} fiducials with "
                                  f"calibrated film coordinates, got {len(px)}")
    for name, pts in (("measured", px), ("calibrated", film)):
        centred = pts - pts.mean(axis=0)
        s = np.linalg.svd(centred, compute_uv=False)
        if s[0] == 0 or s[1] <= 1e-9 * s[0]:
            return FiducialFit.failed("collinear_fiducials", f"the {name} fiducials lie on one line: they do not span "
                                                             "the film plane")
    if model == "projective":
        H = _projective(px, film)
        H, iterations = _refine_projective(H, px, film)
    else:
        H, iterations = _affine(px, film), 0
    if not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-300 or np.linalg.cond(H[:2, :2]) > 1e12:
        return FiducialFit.failed("singular_map", "the fiducials give no regular map scanner -> film")
    v = film - apply_one_last(H, px)
    dof = 2 * len(px) - PARAMETER_COUNT[model]
    sigma0 = math.sqrt(float(np.sum(v**2)) / dof) if dof > 0 else 0.0
    return FiducialFit(ok=True, model=model, matrix=H, scanner_px=px.copy(), film_mm=film.copy(),
                       residuals_um=1000.0 * v, sigma0_um=1000.0 * sigma0, dof=dof, iterations=iterations)


#: Calibrated film coordinates [mm] of the 8 fiducials of a typical 230 mm aerial camera: 4 in the corners,
#: 4 at the side midpoints, each a few µm off nominal as on a calibration certificate (x right, y up).
STANDARD_FIDUCIALS_MM = {
    "F1": (-109.998, 110.004), "F2": (110.003, 110.001), "F3": (110.001, -109.997), "F4": (-110.004, -110.002),
    "F5": (0.002, 112.001), "F6": (112.003, -0.001), "F7": (-0.001, -111.998), "F8": (-112.002, 0.003),
}


def scan_affinity(pixel_size_mm: tuple[float, float], rotation_rad: float, shear_rad: float,
                  scan_size_px: tuple[int, int]) -> np.ndarray:
    """A scanner's map film mm -> pixels ``(3, 3)`` (1-last): film centred on the scan, y flipped.

    ``pixel_size_mm`` along the scan's x and y axes, the film turned by ``rotation_rad`` on the platen, the
    scanner's y axis ``shear_rad`` off perpendicular. For synthetic scanned photographs (tests, exercises).
    """
    sx, sy = pixel_size_mm
    c, s = math.cos(rotation_rad), math.sin(rotation_rad)
    R = np.array([[c, -s], [s, c]])
    # pixel axes seen on the film: x along R e1, y (down) along R (-e2) turned by the shear
    ax = R @ np.array([sx, 0.0])
    ay = R @ np.array([sy * math.sin(shear_rad), -sy * math.cos(shear_rad)])
    A = np.column_stack([ax, ay])  # film = A (px - centre)
    centre = np.array([(scan_size_px[0] - 1) / 2.0, (scan_size_px[1] - 1) / 2.0])
    film_from_px = np.eye(3)
    film_from_px[:2, :2] = A
    film_from_px[:2, 2] = -A @ centre
    return np.linalg.inv(film_from_px)
