"""``apdesk resect``: exterior orientation of one photograph from control points.

Conventions: film coordinates x right, y up, origin at the principal point, mm; object
space right-handed with Z up; M = R3(kappa) R2(phi) R1(omega) rotates object into image
space; x = -f m1.(X - XL) / m3.(X - XL), y = -f m2.(X - XL) / m3.(X - XL).

CSV: ``id,x,y,X,Y,Z`` (a header row is optional; blank lines and ``#`` comments are
skipped; see apdesk.io.control_csv). x, y are pixels (x right, y down, integers at pixel centres) converted to film by
``x_film = (x - px) s``, ``y_film = -(y - py) s``; with ``--film`` they are film mm already; with
``--fiducials FID.csv`` (``id,x,y,film_x,film_y``: the fiducial marks measured on the scan and their calibrated
film coordinates) they are scanner pixels, converted by the affine (or ``--fiducial-model projective``) map
fitted to the fiducials, minus ``--principal-point-film X0,Y0`` (apdesk.core.fiducials).
The 8-parameter approximation uses the control points on one plane: by default the robust
best-fit plane (least median of distances, tolerance 2.5 robust standard deviations), or the
points within --plane-tolerance of one plane, or the points named by --plane-points; the
rigorous resection uses all points. The output says which points were taken as the plane and
why, and gives the eight-parameter note's intermediate quantities (alpha', d, e, h', alpha,
d', e', f', t, h).
"""

from __future__ import annotations

import argparse
import logging
import math

import numpy as np

from apdesk.cli._common import CliError, fail, print_json
from apdesk.core.conventions import film_from_pixels, pixel_offsets_from_film
from apdesk.core.fiducials import FIDUCIAL_MODELS, FiducialFit, fit_fiducials
from apdesk.core.resection import PARAMETER_NAMES, orient_photograph
from apdesk.errors import ApdeskError
from apdesk.io.control_csv import RESECTION_COLUMNS, read_control_csv
from apdesk.io.fiducial_csv import FIDUCIAL_COLUMNS, read_fiducial_csv

logger = logging.getLogger(__name__)

CONVENTIONS = (
    "film x right, y up, origin at the principal point, mm; object right-handed, Z up; "
    "M = R3(kappa) R2(phi) R1(omega) object->image; x = -f m1.(X-XL)/m3.(X-XL)"
)


def _parse_pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected PX,PY (two numbers), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"principal point must be finite, got {text!r}")
    return a, b


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "resect",
        help="exterior orientation of one photograph (8-parameter approximation + collinearity resection)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--points", required=True, metavar="CSV", help="control points: id,x,y,X,Y,Z")
    parser.add_argument("--focal", required=True, type=float, metavar="MM", help="calibrated focal length f [mm]")
    unit = parser.add_mutually_exclusive_group(required=True)
    unit.add_argument("--film", action="store_true", help="x, y are film coordinates [mm] (x right, y up, about the PP)")
    unit.add_argument("--pixel-size", type=float, metavar="MM", help="pixel size [mm]; x, y are pixels (x right, y down)")
    unit.add_argument("--fiducials", metavar="CSV",
                      help="interior orientation from fiducial marks: id,x,y,film_x,film_y (measured scanner pixels, "
                           "calibrated film mm); x, y of the control are scanner pixels")
    parser.add_argument("--principal-point", type=_parse_pair, metavar="PX,PY", help="principal point [pixels] (with --pixel-size)")
    parser.add_argument("--fiducial-model", choices=FIDUCIAL_MODELS, default="affine",
                        help="scanner -> film map fitted to the fiducials (default affine)")
    parser.add_argument("--principal-point-film", type=_parse_pair, metavar="X0,Y0", default=None,
                        help="principal point in the calibrated fiducial system [mm] (with --fiducials; default 0,0)")
    plane = parser.add_mutually_exclusive_group()
    plane.add_argument("--plane-points", metavar="ID,ID,...", type=_parse_ids,
                       help="the control points taken as the plane of the 8-parameter approximation (at least 4)")
    plane.add_argument("--plane-tolerance", metavar="DIST", type=float,
                       help="largest distance of a plane point from the plane [object units] "
                            "(default: robust best-fit plane with its own tolerance)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def _parse_ids(text: str) -> list[str]:
    ids = [v.strip() for v in text.split(",")]
    if not all(ids):
        raise argparse.ArgumentTypeError(f"expected point ids separated by commas, got {text!r}")
    return ids


def _angles_deg(values) -> dict[str, float]:
    return {f"{name}_deg": math.degrees(float(v)) for name, v in zip(("omega", "phi", "kappa"), values)}


def _plane_marks(ids: list[str], plane_points: list[str] | None) -> np.ndarray | None:
    if plane_points is None:
        return None
    unknown = [i for i in plane_points if i not in ids]
    if unknown:
        raise CliError("unknown_point", f"--plane-points names points not in the control: {', '.join(unknown)}")
    return np.isin(np.array(ids, dtype=object), np.array(plane_points, dtype=object))


def plane_json(plane, ids: list[str]) -> dict:
    """The ``"plane"`` object: which points were taken as the plane of the 8-parameter step, and why."""
    return {
        "rule": plane.rule,
        "ids": [i for i, on in zip(ids, plane.mask) if on],
        "not_on_plane": [{"id": i, "distance": float(d)} for i, d, on in zip(ids, plane.distances, plane.mask) if not on],
        "tolerance": plane.tolerance,
        "robust_sigma": plane.robust_sigma,
        "rms_distance": plane.rms_distance,
        "horizontal": plane.horizontal,
        "normal": [float(v) for v in plane.normal],
        "point": [float(v) for v in plane.point],
        "tilt_deg": math.degrees(plane.tilt),
        "message": plane.explanation(ids),
    }


def note_quantities_json(quantities) -> dict:
    """``"note_quantities"``: key -> {symbol, value (deg for angles), unit, value_rad (angles), equation, meaning}."""
    out = {}
    for q in quantities:
        item = {"symbol": q.symbol, "value": q.display_value, "unit": q.display_unit or "object units",
                "equation": q.equation, "meaning": q.meaning}
        if q.unit == "rad":
            item["value_rad"] = q.value
        out[q.key] = item
    return out


def solve_resection(ids: list[str], image_mm: np.ndarray, object_xyz: np.ndarray, focal: float,
                    plane_points: list[str] | None = None, plane_tolerance: float | None = None) -> dict:
    """The whole ``resect`` computation; returns the JSON object (raises CliError on failure)."""
    sol = orient_photograph(image_mm, object_xyz, focal, plane_marked=_plane_marks(ids, plane_points),
                            plane_tolerance=plane_tolerance)
    if not sol:
        message = sol.error_message
        if sol.control_plane is not None:
            message += " " + sol.control_plane.summary(ids)
        raise CliError(sol.error_code, message)
    fit, approx, result = sol.fit, sol.approximation, sol.resection
    p, s = result.parameters, result.sigma
    logger.info("resection of %d points: rms %.4g mm after %d iterations, %d points on the plane", len(ids),
                result.rms_image, result.iterations, sum(bool(on) for on in sol.plane))
    plane_ids = [i for i, on in zip(ids, sol.plane) if on]
    return {
        "ok": True,
        "conventions": CONVENTIONS,
        "eight_parameters": fit.as_dict(),
        "eight_parameter_residuals": [
            {"id": i, "image_mm": list(ri), "plane": list(rp)}
            for i, ri, rp in zip(plane_ids, fit.residuals_image, fit.residuals_plane)
        ],
        "plane": plane_json(sol.control_plane, ids),
        "note_quantities": note_quantities_json(sol.note_quantities),
        "approximation": {
            **_angles_deg(approx.parameters[:3]),
            "XL": approx.XL, "YL": approx.YL, "ZL": approx.ZL,
            "tilt_deg": math.degrees(approx.tilt),
            "vertical_branch": approx.vertical, "anchored_on_principal_point": approx.anchored,
        },
        "refined": {
            **_angles_deg(p[:3]),
            "XL": p[3], "YL": p[4], "ZL": p[5],
            "rms_image_mm": result.rms_image,
            "sigma0_mm": result.sigma0,
            "iterations": result.iterations,
            "sigma": {
                **{f"{n}_deg": math.degrees(float(v)) for n, v in zip(PARAMETER_NAMES[:3], s[:3])},
                **{n: float(v) for n, v in zip(PARAMETER_NAMES[3:], s[3:])},
            },
        },
        "residuals": [{"id": i, "image_mm": list(r)} for i, r in zip(ids, result.residuals)],
    }


def interior_orientation_json(fit: FiducialFit, ids: list[str], principal_point_mm: tuple[float, float]) -> dict:
    """``"interior_orientation"``: the fiducial fit scanner -> film (matrix acts on (x_px, y_px, 1))."""
    return {
        "model": fit.model,
        "matrix_film_from_pixel": fit.matrix.tolist(),
        "principal_point_film_mm": list(principal_point_mm),
        "fiducials": [{"id": i, "residual_um": r.tolist()} for i, r in zip(ids, fit.residuals_um)],
        "rms_um": fit.rms_um,
        "sigma0_um": fit.sigma0_um,
        "dof": fit.dof,
        "pixel_size_um": fit.pixel_size_um.tolist(),
        "rotation_deg": fit.rotation_deg,
        "shear_deg": fit.shear_deg,
        "mirrored": fit.mirrored,
    }


def _interior_orientation(args) -> tuple[FiducialFit, list[str], tuple[float, float]]:
    table = read_fiducial_csv(args.fiducials, (FIDUCIAL_COLUMNS,))
    fit = fit_fiducials(table.column("x", "y"), table.column("film_x", "film_y"), args.fiducial_model)
    if not fit:
        raise CliError(fit.error_code, f"{args.fiducials}: {fit.error_message}")
    return fit, table.ids, args.principal_point_film or (0.0, 0.0)


def _print_text(out: dict) -> None:
    a, r = out["approximation"], out["refined"]
    print("conventions: " + out["conventions"])
    io = out.get("interior_orientation")
    if io:
        sx, sy = io["pixel_size_um"]
        print(f"interior orientation: {io['model']} from {len(io['fiducials'])} fiducials, rms {io['rms_um']:.2f} µm, "
              f"sigma0 {io['sigma0_um']:.2f} µm ({io['dof']} dof); pixel {sx:.4f} x {sy:.4f} µm, "
              f"rotation {io['rotation_deg']:.4f} deg, shear {io['shear_deg']:.4f} deg")
        for item in io["fiducials"]:
            dx, dy = item["residual_um"]
            print(f"  {item['id']:>8}  dx={dx:8.2f} µm  dy={dy:8.2f} µm")
    print(out["plane"]["message"])
    print("8 parameters: " + "  ".join(f"{k}={v:.9g}" for k, v in out["eight_parameters"].items()))
    print(f"approximation: omega={a['omega_deg']:.5f} phi={a['phi_deg']:.5f} kappa={a['kappa_deg']:.5f} deg  "
          f"XL={a['XL']:.3f} YL={a['YL']:.3f} ZL={a['ZL']:.3f}  tilt={a['tilt_deg']:.4f} deg")
    quantities = out["note_quantities"]
    if quantities:
        print("eight-parameter note: " + "  ".join(
            f"{q['symbol']}={q['value']:.6f}{'°' if q['unit'] == 'deg' else ''}" for q in quantities.values()))
        print("  (α, α', t in degrees; d, e, h', h in object units in the plane frame; d', e', f' in mm)")
    s = r["sigma"]
    print(f"refined:       omega={r['omega_deg']:.5f}±{s['omega_deg']:.5f} phi={r['phi_deg']:.5f}±{s['phi_deg']:.5f} "
          f"kappa={r['kappa_deg']:.5f}±{s['kappa_deg']:.5f} deg")
    print(f"               XL={r['XL']:.3f}±{s['XL']:.3f} YL={r['YL']:.3f}±{s['YL']:.3f} ZL={r['ZL']:.3f}±{s['ZL']:.3f}")
    print(f"rms image residual: {r['rms_image_mm'] * 1000:.2f} µm ({r['iterations']} iterations)")
    for item in out["residuals"]:
        dx, dy = item["image_mm"]
        print(f"  {item['id']:>8}  dx={dx * 1000:8.2f} µm  dy={dy * 1000:8.2f} µm")


def run(args) -> int:
    try:
        table = read_control_csv(args.points, RESECTION_COLUMNS)
        ids, data = table.ids, table.values
        fiducial_fit = None
        if args.principal_point_film is not None and not args.fiducials:
            raise CliError("bad_arguments", "--principal-point-film goes with --fiducials")
        if args.film:
            if args.principal_point is not None:
                raise CliError("bad_arguments", "--principal-point goes with --pixel-size (film coordinates are about the PP)")
            image_mm = data[:, :2]
        elif args.fiducials:
            if args.principal_point is not None:
                raise CliError("bad_arguments", "with --fiducials the principal point is --principal-point-film X0,Y0 (mm)")
            fiducial_fit, fiducial_ids, pp_film = _interior_orientation(args)
            image_mm = fiducial_fit.film_from_scanner(data[:, :2]) - np.asarray(pp_film)
        else:
            if not (math.isfinite(args.pixel_size) and args.pixel_size > 0):
                raise CliError("bad_pixel_size", f"the pixel size must be positive, got {args.pixel_size}")
            if args.principal_point is None:
                raise CliError("bad_arguments", "--pixel-size needs --principal-point PX,PY (pixels)")
            image_mm = film_from_pixels(data[:, :2], args.pixel_size, args.principal_point)
            out_pixel = args.pixel_size
        if args.plane_tolerance is not None and not (math.isfinite(args.plane_tolerance) and args.plane_tolerance >= 0):
            raise CliError("bad_arguments", f"--plane-tolerance must be a distance >= 0, got {args.plane_tolerance}")
        out = solve_resection(ids, image_mm, data[:, 2:5], float(args.focal), args.plane_points, args.plane_tolerance)
        if fiducial_fit is not None:
            out["interior_orientation"] = interior_orientation_json(fiducial_fit, fiducial_ids, pp_film)
    except ApdeskError as exc:
        return fail(exc.code, exc.message, args.json)
    if fiducial_fit is not None:  # film offsets to scanner pixels through the local Jacobian of the fit
        where = dict(zip(ids, data[:, :2]))
        for item in out["residuals"] + out["eight_parameter_residuals"]:
            item["image_px"] = fiducial_fit.pixel_offsets(where[item["id"]], item["image_mm"])[0].tolist()
    elif not args.film:
        for item in out["residuals"] + out["eight_parameter_residuals"]:
            item["image_px"] = pixel_offsets_from_film(item["image_mm"], out_pixel)[0].tolist()  # pixel y is down
    if args.json:
        print_json(out)
    else:
        _print_text(out)
    return 0
