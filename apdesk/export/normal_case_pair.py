"""Normal-case pairs for the export: the verified pair of homographies and its ``normal_case.json`` record.

The geometry lives in the core: the normal case of a solved pair (method 3.3 or 3.2, the basic points moved onto
the correlation, the normal-case bundles) in :func:`apdesk.core.normal_case.normal_case_of_pair`, the output
frame (common projective correction about the base, Loop & Zhang shear, canvas) and its checks in
:func:`apdesk.core.rectification.normal_case_frame`. This module puts them together for one export:

* :func:`normal_case_pair_from_solution` — from a stereo solution and the measured points (reuses the
  solution's normal case when it is of the method asked for, else computes that method the same way);
* :func:`normal_case_pair_from_normal_case` — from a :class:`~apdesk.core.normal_case.NormalCase` with its
  pixel frame;
* :func:`normal_case_pair_from_correlation` — from a correlation ``Z`` and basic-point pixels as given;
* :class:`NormalCasePair` — the result (tests false with ``error_code`` / ``error_message``), with
  :meth:`NormalCasePair.to_json_dict`, the ``normal_case.json`` object.

For each image ``H = P⁻¹ · M · T · A_v⁻¹ · P`` (see :mod:`apdesk.core.rectification`); rows of the output are
the common epipolar coordinate ``x1 = u_N1 + z_N u_N2`` of (3.4.1). The pair is verified: no folding, a bounded
canvas, and the rms vertical parallax of all measured points at most ``max_vertical_parallax``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from apdesk.core.affine import image_affine_from_pixels, image_affine_transform
from apdesk.core.normal_case import (DEFAULT_NORMAL_CASE_METHOD, NORMAL_CASE_METHODS, NormalCase, display_table,
                                     normal_case_bundles, normal_case_by_orientation, normal_case_direct,
                                     normal_case_of_pair, output_affine_transform, reconstruct_from_normal_case)
from apdesk.core.rectification import distortion_figures, normal_case_frame, parallax_figures

#: Default upper bound of the rms vertical parallax of the measured points [px].
MAX_VERTICAL_PARALLAX_RMS = 1.0


@dataclass
class NormalCasePair:
    """The two homographies of a normal-case pair with their verification (tests false on failure).

    Attributes
    ----------
    H_left, H_right : ndarray (3, 3)
        Input pixel ``(x, y, 1)`` → output pixel (1-last, normalised ``H[2, 2] = 1``).
    output_size : (int, int)
        ``(width, height)`` of both output images.
    T_left, T_right : ndarray (3, 3)
        The paper's normal-case transformations ``τ u_N = T u`` (3.1.1), 1-first.
    A_left, A_right : ndarray (3, 3) or None
        The paper's output affine transforms (3.4.1), informational (None where 3.4.1 is undefined, τ2 = 1).
    A_v_left, A_v_right : ndarray (3, 3)
        Pixel ↔ basic-point affine transforms ``(1, x, y) = A_v (1, u1, u2)`` (1.4.1).
    M_left, M_right : ndarray (3, 3)
        ``(1, col, row) ∝ M (1, u_N1, u_N2)``: the output frame chosen here (1-first).
    z_N : float
    method : str
        ``"3.3"`` or ``"3.2"``.
    vertical_parallax_px : dict
        ``{"rms", "max"}`` over all measured points.
    points : list of dict
        ``{"id", "left": [x, y], "right": [x, y]}`` in output pixels.
    distortion : dict
        Per image: orthogonality of the warped midlines [deg] and their aspect ratio relative to the input's,
        and the weight ratio over the image (1 = affine).
    projective_correction : float
        The parameter θ [rad] of the common projectivity (0 = the paper's normal-case plane).
    error_code, error_message : str or None
        Why the pair failed its checks (then ``bool(pair)`` is False; the matrices are still filled if they
        could be computed, for diagnosis).
    """

    H_left: np.ndarray | None = None
    H_right: np.ndarray | None = None
    output_size: tuple[int, int] = (0, 0)
    T_left: np.ndarray | None = None
    T_right: np.ndarray | None = None
    A_left: np.ndarray | None = None
    A_right: np.ndarray | None = None
    A_v_left: np.ndarray | None = None
    A_v_right: np.ndarray | None = None
    M_left: np.ndarray | None = None
    M_right: np.ndarray | None = None
    z_N: float = float("nan")
    method: str = "3.3"
    vertical_parallax_px: dict[str, float] = field(default_factory=dict)
    horizontal_parallax_px: dict[str, float] = field(default_factory=dict)
    points: list[dict[str, Any]] = field(default_factory=list)
    distortion: dict[str, dict[str, float]] = field(default_factory=dict)
    projective_correction: float = 0.0
    frame: str = "full"
    extra: dict[str, Any] = field(default_factory=dict)
    error_code: str | None = None
    error_message: str | None = None
    #: The :class:`apdesk.core.normal_case.NormalCase` the pair was built from (not written to the JSON).
    normal_case: Any = field(default=None, repr=False, compare=False)

    def __bool__(self) -> bool:
        return self.error_code is None

    def to_json_dict(self) -> dict[str, Any]:
        """The ``normal_case.json`` object (finite numbers only; matrices as nested lists)."""
        def mat(m: np.ndarray | None) -> Any:
            return None if m is None else np.asarray(m, float).tolist()

        out: dict[str, Any] = {
            "format": "apdesk-normal-case",
            "version": 1,
            "ok": bool(self),
            "H_left": mat(self.H_left),
            "H_right": mat(self.H_right),
            "output_size": [int(self.output_size[0]), int(self.output_size[1])],
            "T_left": mat(self.T_left),
            "T_right": mat(self.T_right),
            "A_left": mat(self.A_left),
            "A_right": mat(self.A_right),
            "A_v_left": mat(self.A_v_left),
            "A_v_right": mat(self.A_v_right),
            "M_left": mat(self.M_left),
            "M_right": mat(self.M_right),
            "z_N": float(self.z_N) if math.isfinite(self.z_N) else None,
            "method": self.method,
            "frame": self.frame,
            "projective_correction_rad": float(self.projective_correction),
            "vertical_parallax_px": dict(self.vertical_parallax_px),
            "horizontal_parallax_px": dict(self.horizontal_parallax_px),
            "distortion": {k: dict(v) for k, v in self.distortion.items()},
            "points": list(self.points),
            "conventions": "H maps input pixel (x, y, 1) to output pixel (x, y, 1); integer = pixel centre; "
                           "T, A, A_v, M act on the paper's 1-first vectors (1, u1, u2)",
        }
        out.update(self.extra)
        if not self:
            out["error"] = {"code": self.error_code, "message": self.error_message}
        return out




def normal_case_pair_from_normal_case(
    nc: NormalCase,
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    ids: Sequence[str],
    left_xy: np.ndarray,
    right_xy: np.ndarray,
    *,
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
) -> NormalCasePair:
    """The verified normal-case pair of a normal case that carries its pixel frame (``A_v_left``, ``A_v_right``).

    Parameters
    ----------
    nc : NormalCase
        E.g. :func:`apdesk.core.normal_case.normal_case_of_pair` (or a solution's ``normal_case``).
    left_size, right_size : (int, int)
        ``(width, height)`` of the input images [px].
    ids, left_xy, right_xy : sequence (N,), (N, 2), (N, 2)
        The measured homologous points (pixels): the parallax offset and the verification.
    frame : {"full", "overlap"}
        Canvas: bounding box of both warped images, or of their common part.
    projective_correction : bool
        Turn the normal-case plane about the base to minimise projective distortion.
    max_vertical_parallax : float
        rms vertical parallax [px] above which the pair fails its check (``"vertical_parallax"``).

    Returns
    -------
    NormalCasePair
        Tests false with ``error_code`` in ``{"bad_input", "no_normal_case", "folded", "too_distorted",
        "degenerate_frame", "vertical_parallax", ...}``.
    """
    method = getattr(nc, "method", DEFAULT_NORMAL_CASE_METHOD)
    result = NormalCasePair(method=method, frame=frame, normal_case=nc)
    if not nc:
        result.error_code = getattr(nc, "error_code", None) or "no_normal_case"
        result.error_message = getattr(nc, "error_message", None) or "no normal case"
        return result
    if nc.A_v_left is None or nc.A_v_right is None:
        result.error_code, result.error_message = "bad_input", "the normal case has no pixel frame (A_v)"
        return result
    xy = [np.asarray(left_xy, float).reshape(-1, 2), np.asarray(right_xy, float).reshape(-1, 2)]
    result.T_left, result.T_right, result.z_N = nc.T_left, nc.T_right, float(nc.z_N)
    result.A_v_left, result.A_v_right = nc.A_v_left, nc.A_v_right
    result.A_left = output_affine_transform(nc.z_N, nc.tau_left)
    result.A_right = output_affine_transform(nc.z_N, nc.tau_right)
    if len(ids) != len(xy[0]):
        result.error_code, result.error_message = "bad_input", "the measured points of the two images do not match up"
        return result
    geometry = normal_case_frame(nc.T_left, nc.T_right, nc.z_N, nc.A_v_left, nc.A_v_right, left_size, right_size,
                                 xy[0], xy[1], frame=frame, projective_correction=projective_correction)
    result.projective_correction = geometry.projective_correction
    if not geometry:
        result.error_code, result.error_message = geometry.error_code, geometry.error_message
        return result
    result.H_left, result.H_right, result.output_size = geometry.H_left, geometry.H_right, geometry.output_size
    result.M_left, result.M_right = geometry.M_left, geometry.M_right
    pl, pr, vertical, horizontal = parallax_figures(geometry.H_left, geometry.H_right, xy[0], xy[1])
    result.vertical_parallax_px, result.horizontal_parallax_px = vertical, horizontal
    result.points = [{"id": str(pid), "left": left, "right": right} for pid, left, right in zip(ids, pl.tolist(),
                                                                                                 pr.tolist())]
    sizes = (tuple(int(v) for v in left_size), tuple(int(v) for v in right_size))
    result.distortion = {side: distortion_figures(H, size)
                         for side, H, size in zip(("left", "right"), (geometry.H_left, geometry.H_right), sizes)}
    result.extra["normal_case_residual"] = float(nc.residual)
    result.extra["basic_points_adjusted_px"] = float(nc.basic_points_adjusted_px)
    if not all(math.isfinite(v) for v in vertical.values()):
        result.error_code, result.error_message = "degenerate_frame", "a measured point maps to infinity"
        return result
    result.extra["paper_display_table"] = _paper_display_table(nc, result, ids, xy[0], xy[1])
    if nc.model is not None:
        result.extra["normal_case_model"] = _normal_case_model(nc, ids, xy[0], xy[1])
    if vertical["rms"] > max_vertical_parallax:
        result.error_code = "vertical_parallax"
        result.error_message = (
            f"residual vertical parallax of the measured points is {vertical['rms']:.2f} px rms "
            f"(max {vertical['max']:.2f} px), above {max_vertical_parallax:g} px: the correlation does not fit the "
            "points; check the measurements")
    return result


def normal_case_pair(
    T_left: np.ndarray,
    T_right: np.ndarray,
    z_N: float,
    A_v_left: np.ndarray,
    A_v_right: np.ndarray,
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    ids: Sequence[str],
    left_xy: np.ndarray,
    right_xy: np.ndarray,
    *,
    method: str = DEFAULT_NORMAL_CASE_METHOD,
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
) -> NormalCasePair:
    """The verified pair for given ``T'``, ``T''`` (3.1.2, 1-first), ``z_N`` and ``A_v`` (1.4.1) of each image.

    ``τ`` is read off the diagonal of ``T`` (3.1.2). Other parameters as :func:`normal_case_pair_from_normal_case`.
    """
    T_left, T_right = np.asarray(T_left, float), np.asarray(T_right, float)
    nc = NormalCase(method, z_N=float(z_N), tau_left=np.array([T_left[1, 1], T_left[2, 2]]),
                    tau_right=np.array([T_right[1, 1], T_right[2, 2]]), T_left=T_left, T_right=T_right,
                    A_v_left=np.asarray(A_v_left, float), A_v_right=np.asarray(A_v_right, float))
    return normal_case_pair_from_normal_case(nc, left_size, right_size, ids, left_xy, right_xy, frame=frame,
                                             projective_correction=projective_correction,
                                             max_vertical_parallax=max_vertical_parallax)


def normal_case_pair_from_correlation(
    Z: np.ndarray,
    basic_left: np.ndarray,
    basic_right: np.ndarray,
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    ids: Sequence[str],
    left_xy: np.ndarray,
    right_xy: np.ndarray,
    *,
    method: str = DEFAULT_NORMAL_CASE_METHOD,
    centre_left: np.ndarray | None = None,
    centre_right: np.ndarray | None = None,
    axis_point: np.ndarray | None = None,
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
) -> NormalCasePair:
    """The verified normal-case pair from a correlation ``Z`` (affine, ``u'ᵀ Z u'' = 0``) and basic points as given.

    Parameters
    ----------
    Z : array_like (3, 3)
        The correlation of section 2 in the basic-point affine systems.
    basic_left, basic_right : array_like (4, 2) or (3, 2)
        Pixel coordinates of G0, G1, G2 (and G3, needed for method 3.2 and for the bundles) in each image.
    method : {"3.3", "3.2"}
        3.3: T directly from Z (:func:`apdesk.core.normal_case.normal_case_direct`); 3.2: from the relative
        orientation (``centre_left``, ``centre_right``, affine object coordinates, and optionally ``axis_point``;
        :func:`apdesk.core.normal_case.normal_case_by_orientation`).
    axis_point : array_like (3,), optional
        ``y_A``: with G3 the normal-case bundles and model are recorded (``normal_case_model``).
    Other parameters as :func:`normal_case_pair_from_normal_case`.
    """
    fail = NormalCasePair(method=method, frame=frame)
    try:
        gl, gr = np.asarray(basic_left, float), np.asarray(basic_right, float)
        A_v_left, A_v_right = image_affine_transform(*gl[:3]), image_affine_transform(*gr[:3])
        u3 = ((image_affine_from_pixels(gl[3:4], *gl[:3])[0], image_affine_from_pixels(gr[3:4], *gr[:3])[0])
              if len(gl) >= 4 and len(gr) >= 4 else None)
    except (ValueError, TypeError, IndexError) as exc:
        fail.error_code, fail.error_message = "bad_input", f"basic points: {exc}"
        return fail
    if method == "3.3":
        nc = normal_case_direct(Z)
    elif method == "3.2":
        if centre_left is None or centre_right is None or u3 is None:
            fail.error_code = "bad_input"
            fail.error_message = "method 3.2 needs the relative orientation (both centres) and G3 in both images"
            return fail
        nc = normal_case_by_orientation(centre_left, centre_right, u3[0], u3[1], axis_point)
    else:
        fail.error_code = "bad_input"
        fail.error_message = f"method must be one of {NORMAL_CASE_METHODS}, got {method!r}"
        return fail
    if not nc:
        fail.error_code, fail.error_message = nc.error_code or "no_normal_case", nc.error_message
        return fail
    nc.A_v_left, nc.A_v_right = A_v_left, A_v_right
    if u3 is not None and axis_point is not None:
        nc.axis_point = np.asarray(axis_point, float).reshape(3)
        nc.model = normal_case_bundles(nc, u3[0], u3[1], nc.axis_point)
    return normal_case_pair_from_normal_case(nc, left_size, right_size, ids, left_xy, right_xy, frame=frame,
                                             projective_correction=projective_correction,
                                             max_vertical_parallax=max_vertical_parallax)


def _normal_case_model(nc: NormalCase, ids: Sequence[str], left_xy: np.ndarray,
                       right_xy: np.ndarray) -> dict[str, Any]:
    """The normal-case bundles and the relative model ``ȳ`` reconstructed from the normal case by (2.3.4).

    Method 3.2: the bundles keep the centres of the relative orientation (item f) and ``ȳ`` is the relative
    model of item e (item h). Method 3.3: the bundles of (3.3.8)–(3.3.9) (item i).
    """
    model = nc.model
    if not model:
        return {"error": {"code": model.error_code, "message": model.error_message}}
    try:
        uN_left, uN_right = nc.coordinates_of_pixels("left", left_xy), nc.coordinates_of_pixels("right", right_xy)
        y_bar, residual = reconstruct_from_normal_case(model, uN_left, uN_right)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {"error": {"code": "model_failed", "message": str(exc)}}
    y_bar, residual = np.asarray(y_bar, float), np.asarray(residual, float)
    finite = np.all(np.isfinite(y_bar), axis=1) & np.isfinite(residual)
    note = ("relative (projectively distorted) model in basic-point affine coordinates: the bundles of the "
            "relative orientation in the normal case (3.2, items f and h) and 2.3.4" if nc.method == "3.2" else
            "relative (projectively distorted) model in basic-point affine coordinates, 3.3.8-3.3.9 and 2.3.4")
    return {
        "method": nc.method,
        "axis_point": np.asarray(model.axis_point, float).tolist(),
        "mu_left": np.asarray(model.mu_left, float).tolist(), "mu_right": np.asarray(model.mu_right, float).tolist(),
        "centre_left_h": np.asarray(model.centre_left_h, float).tolist(),
        "centre_right_h": np.asarray(model.centre_right_h, float).tolist(),
        "points": [{"id": str(pid), "y_bar": y.tolist(), "residual": float(r)}
                   for pid, y, r, ok in zip(ids, y_bar, residual, finite) if ok],
        "note": note,
    }


def _paper_display_table(nc: NormalCase, pair: NormalCasePair, ids: Sequence[str], left_xy: np.ndarray,
                         right_xy: np.ndarray) -> dict[str, Any]:
    """Normal-case coordinates (3.1.3) and the display table of section 4 item i (3.4.1, field 512, E44)."""
    try:
        uN_l, uN_r = nc.coordinates_of_pixels("left", left_xy), nc.coordinates_of_pixels("right", right_xy)
    except ValueError as exc:  # a point on the vanishing line of T' or T''
        return {"error": {"code": "point_at_infinity", "message": str(exc)}}
    table = display_table(pair.A_left, pair.A_right, uN_l, uN_r)
    rows = [{"id": str(pid), "uN_left": a, "uN_right": b, "X_left": xl, "X_right": xr, "parallax": d}
            for pid, a, b, xl, xr, d in zip(ids, uN_l.tolist(), uN_r.tolist(), table.X_left.tolist(),
                                            table.X_right.tolist(), table.parallax.tolist())]
    return {"offset": 100.0, "scale": 256.0, "shift": float(table.shift), "rows": rows,
            "note": "x = A u_N (3.4.1), X = 100 + 256 x as in section 4 item i; parallax X'2 - X''2"}


def _paired(points: Sequence[Any]) -> list[Any]:
    return [p for p in points if p.left is not None and p.right is not None]


def _basic_pixels(points: Sequence[Any]) -> tuple[np.ndarray, np.ndarray] | None:
    by_role = {p.role: p for p in _paired(points) if p.role}
    if any(r not in by_role for r in ("G0", "G1", "G2", "G3")):
        return None
    roles = ("G0", "G1", "G2", "G3")
    return (np.array([by_role[r].left for r in roles], float), np.array([by_role[r].right for r in roles], float))


def solve_points(points: Sequence[Any]) -> Any:
    """The stereo solution of measured points (:func:`apdesk.project.solve.solve_points`); tests false on failure."""
    from apdesk.project.solve import solve_points as solve

    return solve(list(points))


def normal_case_for_solution(solution: Any, points: Sequence[Any], method: str | None = None) -> NormalCase:
    """The normal case of ``method`` for a stereo solution: the solution's own when it is of that method.

    Otherwise computed the same way as the solve's stage 9
    (:func:`apdesk.core.normal_case.normal_case_of_pair` from the solution's ``F``, the measured basic points and
    the solution's axis point), so the solve and the export report the same z_N, T', T'' and centres.
    ``method=None``: the solution's method (3.3 without one).
    """
    own = getattr(solution, "normal_case", None)
    if method is None:
        method = getattr(own, "method", None) or DEFAULT_NORMAL_CASE_METHOD
    if own is not None and getattr(own, "method", None) == method and getattr(own, "A_v_left", None) is not None:
        return own
    basic = _basic_pixels(points)
    if basic is None:
        return NormalCase(method, error_code="missing_basic_points",
                          error_message="G0, G1, G2 and G3 must be measured in both images")
    return normal_case_of_pair(solution.F, basic[0], basic[1], method, getattr(solution, "axis_point", None))


def normal_case_pair_from_solution(
    solution: Any,
    points: Sequence[Any],
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    *,
    method: str | None = None,
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
) -> NormalCasePair:
    """The verified normal-case pair of a stereo solution (:func:`normal_case_for_solution` of ``method``).

    ``points`` are the measured points (:class:`apdesk.project.model.Point`): the basic points give the frame
    when the normal case must be computed; all points measured in both images (check points included) are
    verified. ``method=None`` takes the solution's normal case. Other options as
    :func:`normal_case_pair_from_normal_case`.
    """
    if not solution:
        pair = NormalCasePair(method=method or DEFAULT_NORMAL_CASE_METHOD)
        pair.error_code = getattr(solution, "error_code", None) or "solve_failed"
        pair.error_message = getattr(solution, "error_message", None) or "the stereo solution failed"
        return pair
    nc = normal_case_for_solution(solution, points, method)
    pts = _paired(points)
    return normal_case_pair_from_normal_case(
        nc, left_size, right_size, [p.id for p in pts], np.array([p.left for p in pts], float).reshape(-1, 2),
        np.array([p.right for p in pts], float).reshape(-1, 2), frame=frame,
        projective_correction=projective_correction, max_vertical_parallax=max_vertical_parallax)
