"""The whole stereo pipeline on pixel input: validate, correlate, orient, reconstruct.

:func:`solve_stereo` takes the measured pixel coordinates of a stereo pair (basic points
G0..G3 and tie points) and returns a :class:`StereoSolution`:

1. validation — every basic point measured in both images, no duplicate ids / roles /
   measurements, G0 G1 G2 not coincident or collinear in either image, at least 8
   homologous points (G0..G3 included; exactly 8 is allowed);
2. the basic-point affine coordinates of every point (Eq. (1.4.1));
3. the critical-configuration diagnosis (section 2.3, :mod:`apdesk.core.critical`), before
   estimating, so that a degenerate configuration is named rather than just "singular";
4. the pixel correlation ``F`` by Hartley-normalised least squares over all paired,
   non-excluded points, rank 2 (:func:`apdesk.core.correlation.fundamental_from_pixels`);
   with ``estimator="optimal"`` (the default) refined from there to the minimum geometric
   (Sampson) error of all measured points, basic points included
   (:func:`apdesk.core.optimal.refine_fundamental`, Hartley & Zisserman 11.4), with σ₀ and
   the covariance of ``F``; ``Z`` in the basic-point affine systems, ``u'ᵀ Z u'' = 0``,
   scaled to ``z10 = 1``
   (:func:`~apdesk.core.correlation.correlation_from_fundamental`, Eq. (2.1.4));
5. homogeneous epipoles (2.1.6), with affine / pixel forms (``None`` at infinity);
6. point-to-epipolar-line distances in pixels for every paired point (check points too);
7. the relative orientation of the two bundles (2.3.0–2.3.3) for an axis point ``y_A``
   (given, or chosen by :func:`apdesk.core.relative_orientation.choose_axis_point`);
8. the relative (projectively distorted) model by spatial intersection (2.3.4);
9. the normal case by the chosen method (3.3 direct, 3.3.5–3.3.7, by default; or 3.2 via the
   relative orientation), with the basic points moved onto ``F``
   (:func:`apdesk.core.normal_case.normal_case_of_pair`, the one normal case that the report and
   the export share); its failure is a warning.

Bad input or a degenerate configuration never raises: the solution tests false and says
why (``error_code``, ``error_message``); whatever was computed before the failing stage is
kept (e.g. ``F`` for drawing epipolar lines while the orientation fails). No field is ever
NaN.

Pixel conventions: :mod:`apdesk.core.conventions`. Everything here is numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from apdesk.core import correlation, critical, epipoles, optimal
from apdesk.core import relative_orientation as rel
from apdesk.core.blocks import dot_long
from apdesk.core.critical import Diagnosis
from apdesk.core.misclick import median_of
from apdesk.core.normal_case import DEFAULT_NORMAL_CASE_METHOD, NORMAL_CASE_METHODS, normal_case_of_pair

BASIC_ROLES = ("G0", "G1", "G2", "G3")

#: Minimum number of homologous points (basic points included) for the correlation.
MIN_POINTS = correlation.MIN_POINTS

#: Relative triangle area (area / longest side²) below which G0, G1, G2 count as collinear.
COLLINEAR_TOLERANCE = 1e-6

#: The estimators of the correlation: the paper's linear least squares, or the optimal (minimum geometric error).
ESTIMATORS = ("linear", "optimal")
DEFAULT_ESTIMATOR = "optimal"

#: Largest pixel coordinate accepted (|x|, |y|): far beyond any image (a 600 MP scan is 24k px wide); larger
#: values are typing errors that would otherwise surface as a misleading "critical surface" or "coincide".
MAX_PIXEL_COORDINATE = 1e9

#: Largest object affine coordinate of a given axis point y_A (the basic tetrahedron has unit size; beyond this
#: the relative orientation would overflow).
MAX_AXIS_POINT_COORDINATE = 1e9

#: Distances are clamped here before squaring (a point at an epipole with a line at
#: infinity reports "very far"; squaring must not overflow).
_DISTANCE_CAP = 1e12


# -----------------------------------------------------------------------------------------
# the result
# -----------------------------------------------------------------------------------------
@dataclass(eq=False)
class StereoSolution:
    """The result of :func:`solve_stereo`; ``bool(solution)`` is False on failure.

    Attributes
    ----------
    error_code, error_message : str
        Why the solve failed (empty on success). ``error_stage`` names the stage.
    ids, roles : list
        The input points, in input order.
    used_ids : list of str
        Points that entered the correlation (paired, not excluded).
    points_used : int
        ``len(used_ids)``.
    A_v_left, A_v_right : ndarray (3, 3) or None
        Pixel ↔ basic-point affine transforms, ``(1, x, y)ᵀ = A_v (1, u1, u2)ᵀ`` (1.4.1).
    u_left, u_right : ndarray (N, 2)
        Image affine coordinates of every input point (NaN where not measured; internal).
    F : ndarray (3, 3) or None
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``, unit Frobenius norm.
    Z : ndarray (3, 3) or None
        ``u'ᵀ Z u'' = 0`` in the basic-point affine systems, ``z10 = 1`` (2.1.4).
    epipole_left, epipole_right : ndarray (3,) or None
        Homogeneous epipoles ``(w0, w1, w2)`` in ``(1, u1, u2)`` order (2.1.6).
    epipole_left_affine, epipole_right_affine, epipole_left_pixel, epipole_right_pixel :
        ndarray (2,) or None (at infinity).
    residual_ids : list of str
        Paired points with residuals (used, excluded and check points).
    residual_left_px, residual_right_px : ndarray (M,)
        Distance of each point from the epipolar line of its partner, pixels.
    residual_used : ndarray of bool (M,)
        Whether the point entered the correlation.
    rms_epipolar_px : float or None
        RMS of both distances over the used points.
    rms_excluded_px : float or None
        The same over the excluded (check) points, ``None`` when there are none.
    conditioning : float or None
        σ8/σ1 of the Hartley-normalised design matrix (≈ 0: critical).
    diagnosis : object or None
        :class:`apdesk.core.critical.Diagnosis`.
    axis_point : ndarray (3,) or None
        ``y_A`` used; ``axis_point_chosen`` tells whether the program chose it.
    relative_orientation : object or None
        :class:`apdesk.core.relative_orientation.RelativeOrientation` (2.3.0–2.3.3).
    model_ids : list of str
        Points of the relative model (the paired points).
    model_y : ndarray (M, 3) or None
        Relative model coordinates ``ȳ`` (2.3.4).
    model_residual : ndarray (M,) or None
        Intersection residuals (2.3.4, least squares).
    normal_case : object or None
        :class:`apdesk.core.normal_case.NormalCase` of the chosen method
        (:func:`~apdesk.core.normal_case.normal_case_of_pair`); when it fails it tests false
        with its ``error_message`` (a warning, the rest of the solution stands; ``null`` in JSON).
    warnings : list of str
        Non-fatal remarks (weak geometry, points measured in one image only).
    estimate : object or None
        :class:`apdesk.core.optimal.OptimalEstimate` of the ``F`` used: method (``"linear"`` or
        ``"optimal"``), iterations, convergence, σ₀, dof and the 9 × 9 covariance of ``F.ravel()``.
    F_linear : ndarray (3, 3) or None
        The linear (paper's least-squares) ``F``; ``rms_linear_px`` its RMS epipolar distance.
    """


    error_code: str = ""
    error_message: str = ""
    error_stage: str = ""
    ids: list[str] = field(default_factory=list)
    roles: list[str | None] = field(default_factory=list)
    used_ids: list[str] = field(default_factory=list)
    A_v_left: np.ndarray | None = None
    A_v_right: np.ndarray | None = None
    u_left: np.ndarray | None = None
    u_right: np.ndarray | None = None
    F: np.ndarray | None = None
    Z: np.ndarray | None = None
    epipole_left: np.ndarray | None = None
    epipole_right: np.ndarray | None = None
    epipole_left_affine: np.ndarray | None = None
    epipole_right_affine: np.ndarray | None = None
    epipole_left_pixel: np.ndarray | None = None
    epipole_right_pixel: np.ndarray | None = None
    residual_ids: list[str] = field(default_factory=list)
    residual_left_px: np.ndarray | None = None
    residual_right_px: np.ndarray | None = None
    residual_used: np.ndarray | None = None
    rms_epipolar_px: float | None = None
    rms_excluded_px: float | None = None
    conditioning: float | None = None
    diagnosis: Any = None
    axis_point: np.ndarray | None = None
    axis_point_chosen: bool = False
    relative_orientation: Any = None
    model_ids: list[str] = field(default_factory=list)
    model_y: np.ndarray | None = None
    model_residual: np.ndarray | None = None
    normal_case: Any = None
    warnings: list[str] = field(default_factory=list)
    #: :class:`~apdesk.core.object_transform.ObjectTransform` (1.5) when control points exist, else None.
    object_transform: Any = None
    estimate: Any = None
    F_linear: np.ndarray | None = None
    rms_linear_px: float | None = None

    def epipole_uncertainty(self, side: str) -> tuple[np.ndarray, np.ndarray] | None:
        """``(pixel (2,), covariance (2, 2))`` of the ``side`` epipole, ``None`` at infinity or unknown."""
        est = self.estimate
        if est is None or self.F is None or est.covariance is None:
            return None
        return optimal.epipole_covariance(self.F, est.covariance, side)

    def epipolar_band(self, point: Any, side: str, x_range: tuple[float, float], y_range: tuple[float, float],
                      samples: int = 64) -> dict[str, np.ndarray] | None:
        """The 95 % band of the epipolar line of ``point`` (pixels, image ``side``) in the other image.

        :func:`apdesk.core.optimal.epipolar_band` with this solution's ``F``, covariance, σ₀ and dof:
        ``{"centre", "lower", "upper": (S, 2), "sigma": (S,)}`` clipped to ``x_range`` × ``y_range`` of the
        other image, or ``None`` (no redundancy, the line misses the image, the point at the epipole).
        """
        est = self.estimate
        if self.F is None or est is None or est.covariance is None or est.sigma0_px is None:
            return None
        return optimal.epipolar_band(self.F, est.covariance, est.sigma0_px, point, side, x_range, y_range,
                                     samples=samples, dof=est.dof)

    def band_half_width_px(self, point: Any, side: str, at: Any) -> np.ndarray | None:
        """Half-width (px, 95 %) of the band of ``point``'s epipolar line at positions ``at`` (M, 2) of the other image."""
        est = self.estimate
        if self.F is None or est is None or est.covariance is None or est.sigma0_px is None:
            return None
        sigma = optimal.epipolar_distance_sigma(self.F, est.covariance, est.sigma0_px, point, side, at)
        return optimal.band_quantile(est.dof) * sigma


    def __bool__(self) -> bool:
        return not self.error_code

    @property
    def points_used(self) -> int:
        return len(self.used_ids)

    def residual_of(self, point_id: str) -> tuple[float, float] | None:
        """``(d_left, d_right)`` in pixels of one point, ``None`` when it has none."""
        try:
            i = self.residual_ids.index(point_id)
        except ValueError:
            return None
        return float(self.residual_left_px[i]), float(self.residual_right_px[i])

    def _fail(self, stage: str, code: str, message: str) -> "StereoSolution":
        self.error_stage, self.error_code, self.error_message = stage, code, message
        return self

    def to_json_dict(self) -> dict[str, Any]:
        """The object ``apdesk solve --json`` prints (plain lists/floats, never NaN).

        On failure ``{"ok": false, "error": {"code", "message", "stage"}}``.
        """
        if not self:
            return {"ok": False, "error": {"code": self.error_code, "message": self.error_message,
                                           "stage": self.error_stage}}
        ro = self.relative_orientation
        nc = self.normal_case
        out: dict[str, Any] = {
            "ok": True,
            "points_used": self.points_used,
            "Z": _matrix(self.Z),
            "F": _matrix(self.F),
            "epipole_left": _epipole_json(self.epipole_left, self.epipole_left_affine, self.epipole_left_pixel),
            "epipole_right": _epipole_json(self.epipole_right, self.epipole_right_affine, self.epipole_right_pixel),
            "rms_epipolar_px": _finite(self.rms_epipolar_px),
            "residuals": [
                {"id": pid, "epipolar_left_px": _finite(dl), "epipolar_right_px": _finite(dr),
                 "used": bool(used)}
                for pid, dl, dr, used in zip(self.residual_ids, self.residual_left_px.tolist(),
                                             self.residual_right_px.tolist(), self.residual_used.tolist())
            ],
            "relative_orientation": {
                "axis_point": _vector(self.axis_point),
                "axis_point_chosen": self.axis_point_chosen,
                "mu_left": _vector(ro.mu_left),
                "mu_right": _vector(ro.mu_right),
                "center_left": _optional_vector(getattr(ro, "centre_left", None)),
                "center_right": _optional_vector(getattr(ro, "centre_right", None)),
            },
            "model": [{"id": pid, "y": _vector(y), "residual": _finite(r)}
                      for pid, y, r in zip(self.model_ids, self.model_y, self.model_residual.tolist())],
            "normal_case": None if nc is None or not nc else {
                "method": nc.method,
                "z_N": _finite(nc.z_N),
                "tau_left": _vector(nc.tau_left),
                "tau_right": _vector(nc.tau_right),
                "T_left": _matrix(nc.T_left),
                "T_right": _matrix(nc.T_right),
                "residual": _finite(getattr(nc, "residual", 0.0)),
            },
            # extras
            "rms_check_px": None if self.rms_excluded_px is None else _finite(self.rms_excluded_px),
            "conditioning": None if self.conditioning is None else _finite(self.conditioning),
            "diagnostics": _diagnosis_json(self.diagnosis),
            "warnings": list(self.warnings),
            "basic_points": {role: pid for pid, role in zip(self.ids, self.roles) if role},
            "A_v_left": _matrix(self.A_v_left),
            "A_v_right": _matrix(self.A_v_right),
        }
        if self.object_transform is not None:  # "object", "control_residuals" (or "object_error"), 1.5
            out.update(self.object_transform.to_json_dict())
        out.update(self._estimator_json())
        return out

    def _estimator_json(self) -> dict[str, Any]:
        """``estimator``, ``F_covariance`` (9 × 9 or null), ``F_linear``, ``rms_linear_px``; epipole σ."""
        est = self.estimate
        out: dict[str, Any] = {"estimator": None if est is None else est.summary(),
                               "F_covariance": None if est is None or est.covariance is None
                               else _matrix(est.covariance)}
        if self.F_linear is not None:
            out["F_linear"] = _matrix(self.F_linear)
            out["rms_linear_px"] = None if self.rms_linear_px is None else _finite(self.rms_linear_px)
        for side in ("left", "right"):
            found = self.epipole_uncertainty(side)
            key = f"epipole_{side}_pixel_covariance"
            out[key] = None if found is None else _matrix(found[1])
        return out


def _finite(x: Any) -> float:
    value = float(x)
    if not math.isfinite(value):  # a bug upstream; never let it reach the output
        raise ValueError("non-finite number in a stereo solution")
    return value


def _vector(v: Any) -> list[float]:
    return [_finite(x) for x in np.asarray(v, dtype=float).ravel()]


def _optional_vector(v: Any) -> list[float] | None:
    if v is None:
        return None
    arr = np.asarray(v, dtype=float).ravel()
    return _vector(arr) if np.all(np.isfinite(arr)) else None


def _matrix(M: Any) -> list[list[float]]:
    return [_vector(row) for row in np.asarray(M, dtype=float)]


def _epipole_json(w, affine_xy, pixel_xy) -> dict[str, Any]:
    return {"homogeneous": _vector(w),
            "affine": None if affine_xy is None else _vector(affine_xy),
            "pixel": None if pixel_xy is None else _vector(pixel_xy),
            "at_infinity": affine_xy is None}


def _diagnosis_json(diagnosis: Any) -> Any:
    return None if diagnosis is None else diagnosis.to_dict()


# -----------------------------------------------------------------------------------------
# input handling
# -----------------------------------------------------------------------------------------
class _Invalid(Exception):
    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code, self.message = code, message


def _as_xy(values: Any, n: int, side: str, ids: Sequence[str] | None = None) -> tuple[np.ndarray, bool]:
    """``(N, 2)`` float array and whether every point is measured; rows of a side not measured are NaN (``None``
    entries allowed)."""
    if isinstance(values, np.ndarray) and values.dtype != object:
        arr = np.asarray(values, dtype=float)
    else:
        arr = np.array([(np.nan, np.nan) if v is None else (v[0], v[1]) for v in values], dtype=float)
    if arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape != (n, 2):
        raise _Invalid("bad_input", f"{side} coordinates must have shape ({n}, 2), got {np.shape(values)}")
    if n and np.isfinite(arr).all() and float(np.abs(arr).max()) <= MAX_PIXEL_COORDINATE:
        return arr, True  # every point measured, in range: nothing more to check
    nan = np.isnan(arr)
    if (nan[:, 0] != nan[:, 1]).any():
        i = int(np.nonzero(nan[:, 0] != nan[:, 1])[0][0])
        raise _Invalid("half_coordinate", f"point {_name(ids, i)}: only one {side} coordinate is given")
    if np.isinf(arr).any():
        i = int(np.nonzero(np.isinf(arr).any(axis=1))[0][0])
        raise _Invalid("bad_coordinate", f"point {_name(ids, i)}: {side} coordinates are not finite")
    far = np.abs(np.where(nan, 0.0, arr)) > MAX_PIXEL_COORDINATE
    if far.any():
        i = int(np.nonzero(far.any(axis=1))[0][0])
        raise _Invalid("bad_coordinate", f"point {_name(ids, i)}: {side} pixel coordinates ({arr[i, 0]:.6g}, "
                                         f"{arr[i, 1]:.6g}) are outside any image (|x|, |y| <= "
                                         f"{MAX_PIXEL_COORDINATE:.0e} px)")
    return arr, not nan.any()


def _name(ids: Sequence[str] | None, i: int) -> str:
    return repr(ids[i]) if ids is not None and i < len(ids) else f"#{i + 1}"


def _first_duplicate(items: Sequence[Any]) -> Any:
    seen: set[Any] = set()
    for item in items:
        if item in seen:
            return item
        seen.add(item)
    return None


def _check_frame(g: np.ndarray, side: str, ids: Sequence[str]) -> None:
    """G0, G1, G2 of one image (3, 2) must be distinct and span a triangle (plain floats: this runs per click)."""
    (x0, y0), (x1, y1), (x2, y2) = g.tolist()
    pts = ((x0, y0), (x1, y1), (x2, y2))
    tol = 1e-9 * max(1.0, abs(x0), abs(y0), abs(x1), abs(y1), abs(x2), abs(y2))
    for a, b in ((0, 1), (0, 2), (1, 2)):
        if abs(pts[a][0] - pts[b][0]) <= tol and abs(pts[a][1] - pts[b][1]) <= tol:
            raise _Invalid("coincident_basic_points",
                           f"basic points G{a} ({ids[a]}) and G{b} ({ids[b]}) coincide in the {side} image")
    area = abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))
    longest = max((x1 - x0) ** 2 + (y1 - y0) ** 2, (x2 - x0) ** 2 + (y2 - y0) ** 2, (x2 - x1) ** 2 + (y2 - y1) ** 2)
    if area <= COLLINEAR_TOLERANCE * longest:
        raise _Invalid("collinear_basic_points",
                       f"the basic points G0, G1, G2 ({', '.join(ids[:3])}) are collinear in the {side} image; "
                       "they must span a triangle")


def _rms(*arrays: np.ndarray) -> float | None:
    d = np.concatenate(arrays) if len(arrays) != 1 else arrays[0]
    if d.size == 0:
        return None
    if float(d.max()) > _DISTANCE_CAP:
        d = np.minimum(d, _DISTANCE_CAP)
    return math.sqrt(dot_long(d, d) / d.size)


# -----------------------------------------------------------------------------------------
# the pipeline
# -----------------------------------------------------------------------------------------
def solve_stereo(ids: Sequence[str], roles: Sequence[str | None], left_xy: Any, right_xy: Any,
                 axis_point: Any = None, exclude: Sequence[str] = (), full_diagnosis: bool = False,
                 allow_coplanar_basis: bool = False, normal_case_method: str = DEFAULT_NORMAL_CASE_METHOD,
                 estimator: str = DEFAULT_ESTIMATOR) -> StereoSolution:
    """Solve a stereo pair from measured pixel coordinates.

    Parameters
    ----------
    ids : sequence of str, length N
        Unique point ids.
    roles : sequence of str or None, length N
        ``"G0"``..``"G3"`` for the basic points, ``None`` / ``""`` for tie points.
    left_xy, right_xy : array_like (N, 2) or sequence of (x, y) / None
        Pixel coordinates (x right, y down, integers at pixel centres); NaN rows or
        ``None`` where a point is not measured in that image.
    axis_point : array_like (3,), optional
        ``y_A``, a point of the epipolar axis in basic-point object affine coordinates
        (2.3.1). ``None``: chosen by ``choose_axis_point`` (reported in the solution).
    exclude : sequence of str
        Ids left out of the correlation (check points); their residuals are still computed.
    full_diagnosis : bool
        Run the complete critical-configuration search (coplanar subsets, conics; tens of
        ms) even when the conditioning figure is good. Default: only when σ8/σ1 is weak
        (see :func:`_diagnose`); the CLI sets it.
    allow_coplanar_basis : bool
        Orient and build the model even when G3 is not measurably off the plane of G0, G1, G2
        (exactly in it, or within the noise: :func:`apdesk.core.critical.g3_within_noise`). By
        default that is refused: the solution tests false with ``g3_in_basic_plane`` at the stage
        ``relative_orientation`` and keeps ``F``, ``Z``, the epipoles and the residuals (the
        object affine frame of 1.2, and with it the orientation and the model, is undefined;
        the correlation is not). With the flag the finding is a warning.
    normal_case_method : {"3.3", "3.2"}
        The method of stage 9 (:data:`apdesk.core.normal_case.NORMAL_CASE_METHODS`).
    estimator : {"optimal", "linear"}
        ``"optimal"``: the linear solution refined to the minimum Sampson error of all used
        points (:func:`apdesk.core.optimal.refine_fundamental`); exact data keep the linear
        ``F`` digit for digit (it is the minimum). ``"linear"``: the paper's normalised least
        squares alone (what section 4 of the paper computes). Both report σ₀ and the
        covariance of ``F`` (``solution.estimate``).

    Returns
    -------
    StereoSolution
        Tests false with ``error_code`` / ``error_message`` on bad input or a degenerate
        configuration: ``bad_input``, ``duplicate_id``, ``duplicate_role``, ``bad_role``,
        ``half_coordinate``, ``bad_coordinate``, ``missing_basic_point``,
        ``excluded_basic_point``, ``coincident_basic_points``, ``collinear_basic_points``,
        ``duplicate_point``, ``too_few_points``, ``degenerate_configuration`` and the codes of
        the diagnosis and the relative orientation (a failed normal case is only a warning);
        ``g3_in_basic_plane`` refuses the orientation and the model but keeps the correlation.
    """
    sol = StereoSolution()
    try:
        if normal_case_method not in NORMAL_CASE_METHODS:
            raise _Invalid("bad_method", f"the normal-case method must be one of {', '.join(NORMAL_CASE_METHODS)}, "
                                         f"got {normal_case_method!r}")
        if estimator not in ESTIMATORS:
            raise _Invalid("bad_estimator", f"unknown estimator {estimator!r} (use {' or '.join(ESTIMATORS)})")
        return _solve(sol, ids, roles, left_xy, right_xy, axis_point, exclude, full_diagnosis, allow_coplanar_basis,
                      normal_case_method, estimator)
    except (_Invalid, rel.RelativeOrientationError) as exc:
        return sol._fail(sol.error_stage or "input", exc.code, exc.message)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError) as exc:
        # a degenerate configuration that an upstream routine refused
        return sol._fail(sol.error_stage or "solve", "degenerate_configuration",
                         f"the configuration is degenerate: {exc}")


def _solve(sol: StereoSolution, ids, roles, left_xy, right_xy, axis_point, exclude, full_diagnosis,
           allow_coplanar_basis, normal_case_method: str = DEFAULT_NORMAL_CASE_METHOD,
           estimator: str = DEFAULT_ESTIMATOR) -> StereoSolution:
    # ---- 1. validation -------------------------------------------------------------------
    sol.error_stage = "input"
    ids = list(map(str, ids))
    roles = [r or None for r in roles]
    n = len(ids)
    if len(roles) != n:
        raise _Invalid("bad_input", f"{n} ids but {len(roles)} roles")
    sol.ids, sol.roles = ids, roles
    if len(set(ids)) < n:
        raise _Invalid("duplicate_id", f"point id {_first_duplicate(ids)!r} is used twice")
    assigned = [r for r in roles if r is not None]
    bad = [r for r in assigned if r not in BASIC_ROLES]
    if bad:
        raise _Invalid("bad_role", f"unknown role {bad[0]!r} (use G0, G1, G2, G3 or none)")
    dup = _first_duplicate(assigned)
    if dup is not None:
        raise _Invalid("duplicate_role", f"basic point {dup} is assigned twice")
    xl, complete_left = _as_xy(left_xy, n, "left", ids)
    xr, complete_right = _as_xy(right_xy, n, "right", ids)

    basic_index = []
    for role in BASIC_ROLES:
        if role not in roles:
            raise _Invalid("missing_basic_point", f"basic point {role} is not assigned (the solve needs G0, G1, G2 "
                                                  f"and G3, each measured in both images)")
        basic_index.append(roles.index(role))
    complete = complete_left and complete_right  # every point measured in both images (the usual case)
    if not complete:
        nan_left, nan_right = np.isnan(xl[:, 0]), np.isnan(xr[:, 0])
        for role, i in zip(BASIC_ROLES, basic_index):
            for side, nan in (("left", nan_left), ("right", nan_right)):
                if nan[i]:
                    raise _Invalid("missing_basic_point", f"basic point {role} ({ids[i]}) is not measured in the "
                                                          f"{side} image")
    excluded = set(str(e) for e in exclude)
    for role, i in zip(BASIC_ROLES, basic_index):
        if ids[i] in excluded:
            raise _Invalid("excluded_basic_point", f"basic point {role} ({ids[i]}) cannot be a check point")
    basic_ids = [ids[i] for i in basic_index]
    gl, gr = xl[basic_index], xr[basic_index]
    _check_frame(gl[:3], "left", basic_ids)
    _check_frame(gr[:3], "right", basic_ids)

    paired = np.ones(n, dtype=bool) if complete else ~(nan_left | nan_right)
    if excluded:
        used = paired & ~np.array([pid in excluded for pid in ids], dtype=bool)
        used_idx = np.nonzero(used)[0]
    else:
        used, used_idx = paired, (np.arange(n) if complete else np.nonzero(paired)[0])
    all_input_used = len(used_idx) == n
    sol.used_ids = list(ids) if all_input_used else [ids[i] for i in used_idx.tolist()]
    one_sided = 0 if complete else int(np.count_nonzero(nan_left != nan_right))
    if one_sided:
        sol.warnings.append(f"{one_sided} point(s) measured in one image only are not used")
    if len(used_idx) < MIN_POINTS:
        raise _Invalid("too_few_points",
                       f"{len(used_idx)} homologous point(s) measured in both images (G0..G3 included, check points "
                       f"not counted); at least {MIN_POINTS} are needed")
    # the used points and the positions of G0..G3 among them (the same arrays when every point is used)
    xl_used, xr_used = (xl, xr) if all_input_used else (xl[used_idx], xr[used_idx])
    basic_pos = tuple(basic_index) if all_input_used else tuple(np.searchsorted(used_idx, basic_index).tolist())
    four = np.concatenate((xl_used, xr_used), axis=1)
    order = np.lexsort(four.T[::-1])
    sorted_four = four[order]
    same = (sorted_four[1:] == sorted_four[:-1]).all(axis=1)
    if same.any():
        k = int(np.argmax(same))
        a, b = sorted((int(used_idx[order[k]]), int(used_idx[order[k + 1]])))
        raise _Invalid("duplicate_point", f"points {ids[a]!r} and {ids[b]!r} have the same coordinates in both "
                                          f"images (measured twice?)")

    # ---- 2. affine systems ------------------------------------------------------------------
    sol.error_stage = "affine"
    sol.A_v_left = _image_affine_transform(gl)
    sol.A_v_right = _image_affine_transform(gr)
    sol.u_left = _affine_coordinates(xl, sol.A_v_left)
    sol.u_right = _affine_coordinates(xr, sol.A_v_right)
    # ---- 3. diagnosis (2.3) ----------------------------------------------------------------
    sol.error_stage = "diagnosis"
    # the normalised design of the used pixels and its SVD, once: the near-critical test and the linear estimate
    design = None
    if len(xl_used) >= correlation.MIN_POINTS:
        try:
            design = correlation.pixel_design(xl_used, xr_used)
        except ValueError:  # the points of one image coincide: the correlation step says so below
            design = None
    diagnosis, fast = _diagnose(*((sol.u_left, sol.u_right) if all_input_used else
                                  (sol.u_left[used_idx], sol.u_right[used_idx])), basic_pos, full_diagnosis,
                                (xl_used, xr_used), design)
    sol.diagnosis = diagnosis
    sol.conditioning = diagnosis.conditioning
    # Hartley's similarities of the used points and the SVD of the normalised linear F (its refinement starts there)
    normalisation = linear_svd = None
    if diagnosis or _plane_finding_to_confirm(diagnosis) or _only_basis_refused(diagnosis):
        # ---- 4. correlation ---------------------------------------------------------------
        sol.error_stage = "correlation"
        try:
            if design is not None:
                normalisation = design.normalisation
                sol.F, linear_svd = correlation.fundamental_and_svd_from_design(design)
            else:
                normalisation = correlation.hartley_normalisations(xl_used, xr_used)
                sol.F, linear_svd = correlation.fundamental_and_svd_from_checked_pixels(xl_used, xr_used,
                                                                                     normalisation=normalisation)
        except ValueError as exc:
            raise _Invalid("degenerate_configuration",
                           f"the correlation cannot be determined: {exc} — the points may all lie on one plane or "
                           "on a critical surface; measure points at different depths") from None
        sol.Z = correlation.correlation_from_fundamental(sol.F, sol.A_v_left, sol.A_v_right)
        if fast:  # the G3-plane test of the fast diagnosis needs Z
            sol.error_stage = "diagnosis"
            _finish_fast_diagnosis(diagnosis, sol.Z, sol.u_left[basic_index[3]], sol.u_right[basic_index[3]])
        _check_one_plane(diagnosis, xl_used, xr_used, sol.F, sol.used_ids, basic_pos[3])
    if not diagnosis and sol.F is not None and not any(
            i.severity == "critical" for i in diagnosis.issues):
        diagnosis.ok = True  # a plane finding the homography did not confirm
    for issue in diagnosis.issues:
        if issue.severity != "critical" and issue.code != critical.G3_IN_BASIC_PLANE:  # that one: after 6
            sol.warnings.append(issue.message)
    if not diagnosis and not (sol.F is not None and _only_basis_refused(diagnosis)):
        issue = next(i for i in diagnosis.issues if i.severity == "critical")
        return sol._fail("diagnosis", issue.code, issue.message)

    # ---- 4b. the estimate: the diagnosis above judged the configuration with the linear F (its limits are
    # calibrated on it); from here on the chosen estimator's F and Z -------------------------------------
    sol.error_stage = "correlation"
    Z_linear = sol.Z
    _estimate(sol, xl_used, xr_used, estimator, normalisation, linear_svd)
    refined = sol.F_linear is not None
    if refined:
        sol.Z = correlation.correlation_from_fundamental(sol.F, sol.A_v_left, sol.A_v_right)

    # ---- 5. epipoles -----------------------------------------------------------------------
    sol.error_stage = "epipoles"
    sol.epipole_left, sol.epipole_right = epipoles.epipoles_of_rank_two(sol.Z)  # Z of a rank-2 F
    sol.epipole_left_affine = epipoles.epipole_affine(sol.epipole_left)
    sol.epipole_right_affine = epipoles.epipole_affine(sol.epipole_right)
    sol.epipole_left_pixel = epipoles.epipole_pixels(sol.epipole_left, sol.A_v_left)
    sol.epipole_right_pixel = epipoles.epipole_pixels(sol.epipole_right, sol.A_v_right)

    # ---- 6. residuals ----------------------------------------------------------------------
    paired_idx = np.arange(n) if complete else np.nonzero(paired)[0]
    all_used = len(paired_idx) == len(used_idx)
    # ... and those of the linear F when it was refined (the report's linear rms, the G3 test below)
    linear_residuals = None
    if all_used:
        d = correlation.epipolar_distances_of_correlations((sol.F, sol.F_linear) if refined else (sol.F,),
                                                           xl_used, xr_used)
        d_left, d_right = d[0, 0], d[1, 0]
        if refined:
            linear_residuals = d[0, 1], d[1, 1]
    else:
        d_left, d_right = correlation.epipolar_distances_checked(sol.F, xl[paired_idx], xr[paired_idx])
        if refined:
            linear_residuals = correlation.epipolar_distances_checked(sol.F_linear, xl_used, xr_used)
    if refined:
        sol.rms_linear_px = _rms(*linear_residuals)
    sol.residual_ids = list(ids) if len(paired_idx) == n else [ids[i] for i in paired_idx.tolist()]
    sol.residual_left_px = np.minimum(d_left, _DISTANCE_CAP)
    sol.residual_right_px = np.minimum(d_right, _DISTANCE_CAP)
    sol.residual_used = used[paired_idx]
    if all_used:
        sol.rms_epipolar_px = _rms(d_left, d_right)
    else:
        sol.rms_epipolar_px = _rms(d_left[sol.residual_used], d_right[sol.residual_used])
        sol.rms_excluded_px = _rms(d_left[~sol.residual_used], d_right[~sol.residual_used])

    # ---- 6b. the basis: G3 off the plane of G0, G1, G2, beyond the noise (1.2) -------------------
    if linear_residuals is None:
        linear_residuals = sol.residual_left_px[sol.residual_used], sol.residual_right_px[sol.residual_used]
    # judged on the linear Z and its residuals, as its noise limit was calibrated
    basis = _g3_plane_finding(diagnosis, sol, Z_linear, basic_index[3], *linear_residuals, basic_left=gl,
                              basic_right=gr, fitted=(xl_used, xr_used, list(basic_pos)))
    if basis is not None:
        if basis.severity == "critical" and not allow_coplanar_basis:
            # F, Z, the epipoles and the residuals stand (and a normal case built from Z alone)
            return sol._fail("relative_orientation", basis.code, basis.message)
        if basis.severity == "critical":
            basis.severity = "weak"
            basis.message += (" — oriented anyway, as asked (allow_coplanar_basis): the relative orientation and "
                              "the model are not meaningful")
        diagnosis.ok = not any(i.severity == "critical" for i in diagnosis.issues)
        sol.warnings.append(basis.message)

    # ---- 7. relative orientation -----------------------------------------------------------
    sol.error_stage = "relative_orientation"
    u3_left, u3_right = sol.u_left[basic_index[3]], sol.u_right[basic_index[3]]
    u_model_left, u_model_right = ((sol.u_left, sol.u_right) if len(paired_idx) == n else
                                   (sol.u_left[paired_idx], sol.u_right[paired_idx]))
    model = None
    if axis_point is None:
        # y_A by choose_axis_point's rule, the orientation built in its gauge (no second solve)
        sol.axis_point_chosen = True
        ro, model = rel.choose_orientation(sol.epipole_left, sol.epipole_right, u3_left, u3_right,
                                           u_left=u_model_left, u_right=u_model_right)
        sol.axis_point = ro.axis_point
    else:
        sol.axis_point = np.asarray(axis_point, dtype=float).reshape(3)
        if not np.all(np.isfinite(sol.axis_point)):
            raise _Invalid("bad_axis_point", "the axis point y_A must be three finite numbers")
        if float(np.abs(sol.axis_point).max()) > MAX_AXIS_POINT_COORDINATE:
            raise _Invalid("bad_axis_point", f"the axis point y_A = ({', '.join(f'{v:.3g}' for v in sol.axis_point)}) "
                                             f"is absurdly far from the basic points (object affine coordinates "
                                             f"within ±{MAX_AXIS_POINT_COORDINATE:.0e}, a few units is usual)")
        ro = rel.relative_orientation(sol.epipole_left, sol.epipole_right, u3_left, u3_right, sol.axis_point)
    sol.relative_orientation = ro
    for issue in critical.centre_issues(ro.centre_left, ro.centre_right):  # restriction b on the centres
        if issue.severity == "critical":
            return sol._fail("relative_orientation", issue.code, issue.message)
        sol.warnings.append(issue.message)

    # ---- 8. relative model -----------------------------------------------------------------
    sol.error_stage = "model"
    y_bar, residual = model if model is not None else rel.intersect(ro, u_model_left, u_model_right)
    y_bar = np.asarray(y_bar, dtype=float)
    residual = np.asarray(residual, dtype=float)
    if not (np.isfinite(y_bar).all() and np.isfinite(residual).all()):
        bad_i = int(np.nonzero(~np.isfinite(y_bar).all(axis=1))[0][0]) if not np.all(np.isfinite(y_bar)) else 0
        return sol._fail("model", "point_at_infinity",
                         f"point {ids[paired_idx[bad_i]]!r} has no finite position in the relative model "
                         "(its rays are parallel or it is measured at an epipole)")
    sol.model_ids, sol.model_y, sol.model_residual = sol.residual_ids, y_bar, residual

    # ---- 9. normal case --------------------------------------------------------------------
    sol.error_stage = "normal_case"
    # a failed normal case is a warning: Z, the orientation and the model stand (the other method may work)
    sol.normal_case = nc = normal_case_of_pair(sol.F, gl, gr, normal_case_method, sol.axis_point)
    if not nc:
        how = "the direct method 3.3" if normal_case_method == "3.3" else "method 3.2"
        sol.warnings.append(f"no normal case by {how} ({nc.error_code}): {nc.error_message}")
    sol.error_stage = ""
    return sol


def _estimate(sol: StereoSolution, xl_used: np.ndarray, xr_used: np.ndarray,
              estimator: str, normalisation=None, linear_svd=None) -> None:
    """Refine the linear ``sol.F`` (``estimator="optimal"``) and attach the estimate's σ₀ and covariance.

    ``normalisation``: the Hartley similarities of the used points the linear ``F`` was computed with (the
    refinement works in the same ones instead of computing them again); ``linear_svd``: the SVD of the linear
    estimate in them (the refinement's start, not decomposed again).

    ``sol.F_linear`` is the linear ``F`` when it was refined (the solve then reports its residuals too), else None.

    A refinement that fails keeps the linear ``F`` with a warning; the linear estimator keeps
    it always, with σ₀ evaluated at it and no covariance (:func:`apdesk.core.optimal.assess_fundamental`).
    """
    sol.F_linear = sol.F
    if estimator == "optimal":
        est = optimal.refine_fundamental(xl_used, xr_used, F0=sol.F, normalisation=normalisation,
                                         start_svd=linear_svd if normalisation is not None else None)
        if est:
            sol.F, sol.estimate = est.F, est
            return
        sol.warnings.append(f"the optimal estimate failed ({est.error_message}): the linear estimate is used")
    sol.F_linear = None
    assessed = optimal.assess_fundamental(xl_used, xr_used, sol.F, normalisation=normalisation,
                                          start_svd=linear_svd if normalisation is not None else None)
    sol.estimate = assessed if assessed else None


def _image_affine_transform(g: np.ndarray) -> np.ndarray:
    """``A_v`` (3, 3) of (1.4.1) from G0, G1, G2 ``(3, 2)`` already checked by :func:`_check_frame`.

    The matrix of :func:`apdesk.core.affine.image_affine_transform` (whose own frame test is
    weaker than ``_check_frame``'s), without its second round of checks.
    """
    (x0, y0), (x1, y1), (x2, y2) = g[:3].tolist()
    return np.array([[1.0, 0.0, 0.0], [x0, x1 - x0, x2 - x0], [y0, y1 - y0, y2 - y0]])


def _affine_coordinates(xy: np.ndarray, A_v: np.ndarray) -> np.ndarray:
    """Basic-point affine coordinates ``u (N, 2)`` of pixels ``(N, 2)`` (NaN rows stay NaN), inverse of (1.4.1)."""
    (_, _, _), (x0, b00, b01), (y0, b10, b11) = A_v.tolist()
    det = b00 * b11 - b01 * b10
    return (xy - (x0, y0)) @ np.array([[b11 / det, -b10 / det], [-b01 / det, b00 / det]])  # (B⁻¹)ᵀ


def _diagnose(u_left: np.ndarray, u_right: np.ndarray, basic_pos: tuple[int, ...],
              full: bool, pixels: tuple[np.ndarray, np.ndarray] | None = None,
              design: correlation.PixelDesign | None = None) -> tuple[Diagnosis, bool]:
    """The critical-configuration diagnosis (2.3) of the used points, fast unless needed.

    The full :func:`~apdesk.core.critical.diagnose_configuration` also searches for coplanar
    subsets (hundreds of homographies, tens of ms). Unless ``full`` is set it runs only when
    the figures of the design matrix show something to explain
    (:func:`~apdesk.core.critical.severity_of_figures`: with noisy data the significance test of σ8
    against its noise, :func:`~apdesk.core.critical.surface_p_value` of the measured ``pixels``, is not
    "ok"). Otherwise only the
    cheap tests run: the basic-point restrictions a and b here, G3 off the plane G0G1G2 by
    :func:`_finish_fast_diagnosis` once ``Z`` is known. That is what a re-solve on every
    click needs. ``design``: the solve's :class:`~apdesk.core.correlation.PixelDesign` of ``pixels`` (its SVD
    read, not repeated). Returns ``(diagnosis, fast)``.
    """
    figure, s = critical.conditioning_figure(u_left, u_right)
    noise_ratio = float(s[7] / s[8]) if len(s) > 8 and s[8] > critical.CRITICAL_FIGURE * s[0] else None
    p_value = (critical.surface_p_value(*(pixels or (u_left, u_right)), design=design if pixels else None)
               if noise_ratio is not None and critical.SURFACE_RULE == "significance" else None)
    if full or critical.severity_of_figures(figure, noise_ratio, p_value) is not None:
        return critical.diagnose_configuration(u_left, u_right, basic=basic_pos, noise_points=pixels), False
    issues = critical.basic_point_issues(u_left, u_right, basic_pos)
    values = s.tolist()
    rank = sum(1 for v in values if v > critical.CRITICAL_FIGURE * values[0])
    ok = not any(i.severity == "critical" for i in issues)
    return critical.Diagnosis(ok=ok, issues=issues, conditioning=figure, rank=rank, n_points=len(u_left),
                              noise_ratio=noise_ratio, surface_p_value=p_value), True


def _only_basis_refused(diagnosis: Diagnosis) -> bool:
    """The only critical findings are "G3 in the plane G0G1G2" with a regular design: the correlation stands."""
    critical_issues = [i for i in diagnosis.issues if i.severity == "critical"]
    return (bool(critical_issues) and all(i.code == critical.G3_IN_BASIC_PLANE for i in critical_issues)
            and diagnosis.conditioning is not None and diagnosis.conditioning >= critical.CRITICAL_FIGURE)


def _g3_plane_finding(diagnosis: Diagnosis, sol: StereoSolution, Z: np.ndarray, g3_index: int,
                      d_left_used: np.ndarray, d_right_used: np.ndarray, basic_left: np.ndarray | None = None,
                      basic_right: np.ndarray | None = None,
                      fitted: tuple[np.ndarray, np.ndarray, list[int]] | None = None) -> critical.Issue | None:
    """The ``g3_in_basic_plane`` finding, decided by significance against the estimated noise σ₀.

    With noisy measurements (σ₀ above rounding, ``basic_left``/``basic_right`` given) the test is
    :func:`~apdesk.core.critical.g3_plane_test`: G3's parallax against the plane G0G1G2 in σ of its
    own first-order spread, under the solution's ``F``, its covariance and the robust σ₀ of
    :func:`_robust_sigma0` (with ``fitted = (xl_used, xr_used, basic rows)`` also the correlation of
    ``F`` with the basic points, :func:`apdesk.core.optimal.fundamental_by_points`).

    * Critical (the orientation is refused): in the plane to rounding (the diagnosis's finding), or
      not significantly off it *and* within the noise by :func:`~apdesk.core.critical.g3_within_noise`
      (small in the frame and within ten σ̂ of the epipolar residuals). Both must agree: the
      propagated σ is large where the basis is weakly determined (near-vertical aerial pairs over
      gentle terrain amplify σ₀ tenfold), and σ̂ alone flips with the noise draw (a Merton G3
      0.016 affine units off the plane, 0.3 px clicks: refused 2 times in 20, never now).
    * Weak: significant but below :data:`~apdesk.core.critical.G3_WEAK_Z` σ
      (:func:`~apdesk.core.critical.g3_plane_issue`); it replaces the geometric "nearly in the plane"
      of the diagnosis (a fixed 0.02 affine units, which a sub-pixel change of the clicks turns on
      and off).
    * Exact data (no σ₀) keep the geometric findings and the former rule.
    """
    found = diagnosis.issue(critical.G3_IN_BASIC_PLANE)
    if found is not None and found.severity == "critical":  # in the plane to rounding already
        return found
    test = None
    est = sol.estimate
    sigma = _robust_sigma0(est) if est is not None and basic_left is not None else None
    if sigma is not None:
        base = est.covariance if est.covariance is not None else est.linearised_covariance
        cov = None if base is None else base * (sigma / est.sigma0_px) ** 2
        test = critical.g3_plane_test(sol.F, cov, sigma, est.dof, basic_left, basic_right)
        if test is not None and test.covariance_px2 is not None and fitted is not None:
            # not screened: propagate with the correlation between F and the basic points it was fitted to
            by_basic = optimal.fundamental_by_points(est, *fitted)
            if by_basic is not None:
                test = critical.g3_plane_test(sol.F, cov, sigma, est.dof, basic_left, basic_right, by_basic)
    decided = critical.g3_within_noise(Z, sol.u_left[g3_index], sol.u_right[g3_index], sol.A_v_right,
                                       d_left_used, d_right_used)
    if test is not None and (decided is None or test.significant):
        decided = critical.g3_plane_issue(test)
        if decided is None:  # well off the plane, given the noise
            if found is not None:
                diagnosis.issues.remove(found)
            return None
    if decided is None:
        return found
    if found is not None:
        diagnosis.issues.remove(found)
        decided.points = found.points
    diagnosis.issues.append(decided)
    diagnosis.ok = not any(i.severity == "critical" for i in diagnosis.issues)
    return decided


def _robust_sigma0(est: optimal.OptimalEstimate) -> float | None:
    """σ₀ of the estimate, robust against a mis-click: ``min(σ₀, 1.4826 · median |e| · sqrt(n / dof))``.

    ``None`` for exact data (rms Sampson error at rounding, :data:`apdesk.core.optimal.EXACT_DATA_PX`) or
    without redundancy: then there is no noise to test against.
    """
    s0, dof = est.sigma0_px, est.dof
    e = np.asarray(est.residuals_px, dtype=float)
    if s0 is None or dof < 1 or not len(e) or not math.isfinite(s0):
        return None
    if math.sqrt(dot_long(e, e) / len(e)) <= optimal.EXACT_DATA_PX:
        return None
    robust = 1.4826 * median_of(np.abs(e)) * math.sqrt(len(e) / dof)
    sigma = min(s0, robust) if robust > 0 else s0
    return sigma if sigma > 0 else None


def _finish_fast_diagnosis(diagnosis: Diagnosis, Z: np.ndarray, u3_left: np.ndarray, u3_right: np.ndarray) -> None:
    """Complete a fast diagnosis: G3 off the plane G0G1G2 (for ``Z``), then the redundancy remark."""
    g3 = critical.g3_in_basic_plane(Z, u3_left, u3_right)
    if g3 is not None:
        diagnosis.issues.append(g3)
        diagnosis.ok = diagnosis.ok and g3.severity != "critical"
    n = diagnosis.n_points
    if n < critical.RECOMMENDED_POINTS:
        diagnosis.issues.append(critical.Issue(
            code="too_few_points", severity="weak",
            message=f"only {n} homologous points: no redundancy to detect blunders — measure "
                    f"{critical.RECOMMENDED_POINTS} or more", figure=float(n)))


#: Structural findings that, with the data not fixing Z beyond their noise, make the solution meaningless.
_NOISY_DEGENERATE = ("coplanar_points", "points_on_conic", "critical_surface")


#: ``plane_transfer_ratio`` below which one homography explains the points (all but G3) about as
#: well as the correlation does: they lie in one plane, Z only fits the noise (seeded noisy coplanar
#: scenes: 1.24–1.91). Between it and ``PLANE_RATIO_WEAK`` a warning (seeded gentle aerial terrain:
#: ≥ 2.24; general 3-D scenes: ≥ 2.31).
PLANE_RATIO_CRITICAL = 2.0
PLANE_RATIO_WEAK = 2.5


def _plane_finding_to_confirm(diagnosis: Diagnosis) -> bool:
    """The diagnosis failed only on plane / conic / quadric findings of data that are not exactly degenerate."""
    critical_issues = [i for i in diagnosis.issues if i.severity == "critical"]
    return (bool(critical_issues) and all(i.code in _NOISY_DEGENERATE for i in critical_issues)
            and diagnosis.conditioning is not None and diagnosis.conditioning >= critical.CRITICAL_FIGURE)


#: Below this many points (G3 aside) a plane / quadric finding at noise level cannot be confirmed:
#: with 8–9 points the correlation has (almost) no redundancy, so F fits them about as closely as
#: any homography does. Such findings stay warnings.
PLANE_CHECK_MIN_POINTS = 9

#: Leave-one-out search for a single mis-measured point, up to this many points.
PLANE_CHECK_MAX_LEAVE_ONE_OUT = 60


def _downgrade(diagnosis: Diagnosis, note: str) -> None:
    for issue in diagnosis.issues:
        if issue.code in _NOISY_DEGENERATE and issue.severity == "critical":
            issue.severity = "weak"
            issue.message += note


def _check_one_plane(diagnosis: Diagnosis, xl_used: np.ndarray, xr_used: np.ndarray, F: np.ndarray,
                     ids: list[str], g3_pos: int) -> None:
    """Points (G3 aside) that one homography explains as well as ``F``: critical, named ``coplanar_points``.

    The figures of the design matrix alone cannot tell noisy coplanar points from gently
    rolling terrain (both give ``σ8/σ9 ≈ 1–5``); what tells them apart is whether a single
    plane-to-plane homography fits the measurements as well as the correlation does
    (:func:`~apdesk.core.critical.plane_transfer_ratio`). It is only evaluated when the figures
    leave doubt (``σ8/σ1 < 10·WEAK_FIGURE`` or ``σ8/σ9 < 2·WEAK_NOISE_RATIO``), so a well
    conditioned re-solve pays nothing. Structural findings of the full diagnosis about planes,
    conics or ruled quadrics are made critical only when the homography confirms them, with
    enough points to tell (``PLANE_CHECK_MIN_POINTS``), and not when leaving out one point
    restores a clear ratio — then the finding is one mis-measured point, named in a warning,
    and the solution stands (the residuals flag it).
    """
    figure, noise = diagnosis.conditioning, diagnosis.noise_ratio
    to_confirm = _plane_finding_to_confirm(diagnosis)
    doubtful = to_confirm or (figure is not None and figure < 10 * critical.WEAK_FIGURE) or (
        noise is not None and noise < 2 * critical.WEAK_NOISE_RATIO)
    if not doubtful or len(xl_used) - 1 < 5:
        return
    off_g3 = np.arange(len(xl_used)) != g3_pos
    x_left, x_right = xl_used[off_g3], xr_used[off_g3]
    n = len(x_left)
    if n < PLANE_CHECK_MIN_POINTS:
        _downgrade(diagnosis, f" — with only {n + 1} points there is no redundancy to confirm it: solved; "
                              f"measure {critical.RECOMMENDED_POINTS} or more to be sure")
        return
    ratio = critical.plane_transfer_ratio(x_left, x_right, F)
    if ratio >= PLANE_RATIO_WEAK:
        _downgrade(diagnosis, f" — but one homography does not explain the points (transfer/epipolar ratio "
                              f"{ratio:.1f}): solved; check the result with check points")
        return
    if n - 1 >= PLANE_CHECK_MIN_POINTS and n <= PLANE_CHECK_MAX_LEAVE_ONE_OUT:
        best, worst_id = _ratio_without_one(xl_used, xr_used, ids, g3_pos)
        if best >= max(PLANE_RATIO_WEAK, BLUNDER_RATIO_GAIN * ratio):  # one blunder, not a plane
            _downgrade(diagnosis, f" — but without point {worst_id} the points are well determined")
            diagnosis.issues.append(critical.Issue(
                code="suspicious_point", severity="weak",
                message=f"point {worst_id} does not fit the others (without it the transfer/epipolar ratio is "
                        f"{best:.1f} instead of {ratio:.2f}) — re-measure it or make it a check point",
                figure=best))
            return
    critical_now = ratio < PLANE_RATIO_CRITICAL
    note = (f" (one homography fits the points as well as the correlation: transfer/epipolar ratio {ratio:.2f}"
            f"{' — Z only fits the noise' if critical_now else ''})")
    named = [i for i in diagnosis.issues if i.code in _NOISY_DEGENERATE]
    for issue in named:
        issue.severity = "critical" if critical_now else "weak"
        issue.message += note
    if not named:
        diagnosis.issues.append(critical.Issue(
            code="coplanar_points", severity="critical" if critical_now else "weak",
            message="all points lie nearly in one plane — measure points off the plane" + note, figure=ratio))
    if critical_now:
        diagnosis.ok = False


#: A left-out point counts as a blunder when its epipolar distance under the F of the others is
#: this many times their median (a weak screen: with few points leverage alone reaches ≈ 10).
BLUNDER_FACTOR = 4.0
#: ... and when leaving it out multiplies the plane-transfer ratio by at least this much (noisy
#: coplanar scenes: the best single removal gains < 2×; one 8 px mis-click among 12 real points: 5.9×).
BLUNDER_RATIO_GAIN = 3.0


def _ratio_without_one(xl_used: np.ndarray, xr_used: np.ndarray, ids: list[str], g3_pos: int) -> tuple[float, str]:
    """The largest plane-transfer ratio with one point (not G3) left out, and its id (``-1, ""`` if none).

    F is refitted from all the other points, G3 included; the ratio is taken over the points off
    G3. A candidate counts only if it is far off the correlation of the others (``BLUNDER_FACTOR``).
    """
    best, worst = -1.0, ""
    n = len(xl_used)
    for k in range(n):
        if k == g3_pos:
            continue
        keep = np.ones(n, dtype=bool)
        keep[k] = False
        try:
            F_k = correlation.fundamental_from_checked_pixels(xl_used[keep], xr_used[keep])
            d_l, d_r = correlation.epipolar_distances(F_k, xl_used, xr_used)
            d = np.hypot(d_l, d_r)
            if d[k] <= BLUNDER_FACTOR * median_of(d[keep]):
                continue
            plane = keep.copy()
            plane[g3_pos] = False
            r = critical.plane_transfer_ratio(xl_used[plane], xr_used[plane], F_k)
        except ValueError:
            continue
        if r > best:
            best, worst = r, ids[k]
    return best, worst


__all__ = ["StereoSolution", "solve_stereo", "MIN_POINTS"]
