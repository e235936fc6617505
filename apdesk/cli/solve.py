"""``apdesk solve``: the correlation, epipoles, relative orientation and normal case of a pair.

::

    apdesk solve (--points CSV | PROJECT) [--axis-point=Y1,Y2,Y3] [--method 3.3|3.2] [--json]

Exit codes: 0 solved; 2 bad input, a degenerate configuration or a refused orientation (with
``--json`` exactly one object ``{"ok": false, "error": {"code", "message"}}`` on stdout, else one
line on stderr); 3 an internal error (a bug; :func:`apdesk.cli.main` says where its log is).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import textwrap
from dataclasses import dataclass
from typing import Any

import numpy as np

from apdesk.cli._common import EXIT_BAD_INPUT, EXIT_OK, CliError, add_estimator_argument, fail, print_json
from apdesk.project.diagnostics import MISCLICK_RULE
from apdesk.project.labels import ASCII_SPELLING, label
from apdesk.project.model import BASIC_ROLES
from apdesk.project.section4 import (DISPLAY_OFFSET, DISPLAY_SCALE, fifth_point_from_settings, model_to_object_affine,
                                     normal_case_figures)

logger = logging.getLogger(__name__)

DESCRIPTION = """\
Solve a stereo pair measured in pixels (Brandstaetter 1996): the projective correlation Z of
the images (u'^T Z u'' = 0 in the affine systems of the basic points G0, G1, G2; scaled so that
z10 = 1) and the same correlation F in pixels, the epipoles, the epipolar residuals, the relative
orientation of the two bundles (2.3), the relative model (2.3.4) and the normal case (3.3, or
3.2 with --method 3.2); the report follows the items of the paper's section 4.

Input: a point CSV (--points; header id,role,left_x,left_y,right_x,right_y[,X,Y,Z][,check];
role G0..G3 or empty; pixels x right, y down, integers at pixel centres; rows with check = 1
are check points: left out of the solve, residuals reported) or a project file (.apdesk.json).
At least 8 points measured in both images are needed, G0..G3 included.
"""

EPILOG = """\
The axis point y_A (2.3.1): the relative orientation needs one point of the epipolar axis, given
in the object affine system of G0..G3. --axis-point=Y1,Y2,Y3 sets it (write it with '=' so that
a leading minus sign is not read as an option, e.g. --axis-point=-1,0.5,3.5); a project's
settings.axis_point is used otherwise. Without either, apdesk chooses y_A itself:
{axis_doc}
Every admissible y_A gives a projectively equivalent relative model (ERRATA guide
item 8); the report states the y_A used.
"""
EPILOG += "\n" + textwrap.fill(MISCLICK_RULE, width=96) + "\n"
EPILOG += """
Both estimates: the report (and --json's "estimates", "residuals_linear") gives the optimal and the linear
estimate side by side, each with its Z, F, sigma0, rms and every point's residual; --estimator (or
settings.estimator) chooses the one the orientation, the model and the normal case follow.
--json's "F_covariance" is the 9 x 9 covariance of the row-major entries of its "F" (the printed unit norm
and sign): for the optimal estimate H&Z Result 5.10 at the minimum (the window draws its 95 % bands from
it); for --estimator linear the first-order covariance of the normalised linear estimate (H&Z 5.2), which
the solve itself does not give (Result 5.10 does not hold at the linear F: the window draws no band and the
results panel no epipole sigma for it). "F_covariance_source" says which; null without redundancy (8 points).
"""

AXIS_POINT_RULE = """\
  the depth ratios mu of the basic points are a free gauge (a projectivity fixing G0..G3);
  apdesk takes the gauge with mu'1 = mu'2 whose six mu are closest (least squares in log mu)
  to 0.7, so both centres are finite, a few units from the basic tetrahedron and clear of
  the plane E, and then y_A = the point of the left base ray nearest to the midpoint of the
  two centres (half a base from each). Nothing in this depends on the epipoles being finite
  (apdesk.core.relative_orientation.choose_axis_point)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "solve", help="solve a stereo pair (Z, F, epipoles, relative orientation, normal case)",
        description=DESCRIPTION, epilog=EPILOG.format(axis_doc=AXIS_POINT_RULE),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("project", nargs="?", metavar="PROJECT", help="project file (.apdesk.json)")
    parser.add_argument("--points", metavar="CSV", help="point CSV instead of a project")
    parser.add_argument("--axis-point", metavar="Y1,Y2,Y3",
                        help="the axis point y_A in object affine coordinates (default: chosen, see below)")
    parser.add_argument("--method", choices=("3.3", "3.2"), default=None,
                        help="normal case: 3.3 direct from Z (section 4 item i) or 3.2 via the relative orientation "
                             "(items f, g); also the 'normal_case' object of --json (default: the project's "
                             "normal_case_method setting, else 3.3)")
    parser.add_argument("--allow-coplanar-basis", action="store_true",
                        help="orient and build the model even when G3 is not measurably off the plane of G0, G1, "
                             "G2 (refused by default with exit 2 and code g3_in_basic_plane; the correlation, "
                             "the epipoles and the normal case are printed all the same, labelled)")
    add_estimator_argument(parser)
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object")
    parser.set_defaults(run=run)
    _json_aware_errors(parser)


def _json_aware_errors(parser: argparse.ArgumentParser) -> None:
    """With ``--json`` among the arguments, argparse's own errors become the JSON error object too."""
    state = {"json": False}
    parse_known_args, error = parser.parse_known_args, parser.error

    def parse_known_args_recording(args=None, namespace=None):
        state["json"] = args is not None and "--json" in args
        return parse_known_args(args, namespace)

    def json_error(message: str):
        if state["json"]:
            print_json({"ok": False, "error": {"code": "bad_arguments", "message": f"apdesk solve: {message}"}})
            sys.exit(EXIT_BAD_INPUT)
        error(message)

    parser.parse_known_args = parse_known_args_recording  # type: ignore[method-assign]
    parser.error = json_error  # type: ignore[method-assign]


def parse_axis_point(text: str) -> np.ndarray:
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise CliError("bad_axis_point", f"--axis-point: {text!r} is not three numbers Y1,Y2,Y3") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise CliError("bad_axis_point", f"--axis-point: {text!r} must be three finite numbers Y1,Y2,Y3")
    return np.array(values)


def _solve(args: argparse.Namespace):
    """``(source, points, solution, settings)``: the input named, its points (project or CSV), their solution
    and the project's settings (empty for a CSV)."""
    from apdesk.io import FormatError
    from apdesk.io.points_csv import read_points_csv
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_points, solve_project

    if args.points and args.project:
        raise CliError("bad_arguments", "give either --points CSV or a PROJECT, not both")
    if not args.points and not args.project:
        raise CliError("bad_arguments", "nothing to solve: give --points CSV or a PROJECT file")
    axis_point = parse_axis_point(args.axis_point) if args.axis_point is not None else None
    allow = bool(getattr(args, "allow_coplanar_basis", False))
    source = args.points or args.project
    as_points = bool(args.points) or str(source).lower().endswith(".csv")
    settings: dict = {}
    try:
        if as_points:
            points = read_points_csv(source)
            solution = solve_points(points, axis_point=axis_point, full_diagnosis=True, allow_coplanar_basis=allow,
                                    method=args.method or "3.3", estimator=args.estimator or "optimal")
        else:
            project = load_project(source)
            points = project.points
            settings = project.settings
            solution = solve_project(project, axis_point=axis_point, full_diagnosis=True,
                                     allow_coplanar_basis=allow or None, method=args.method,
                                     estimator=args.estimator)
    except FormatError as exc:
        message = exc.message if str(source) in exc.message else f"{source}: {exc.message}"
        raise CliError(exc.code, message) from None
    return source, points, solution, settings


def run(args: argparse.Namespace) -> int:
    # the solve's modules are imported when it runs: every subcommand registers at start-up
    from apdesk.project.diagnostics import misclick_check_of_points

    as_json = bool(getattr(args, "json", False))
    try:
        source, points, solution, settings = _solve(args)
        fifth = fifth_point_from_settings(settings)
        if not solution and solution.Z is not None and solution.error_stage in REFUSED_STAGES:
            return _refused(solution, points, str(source), as_json, args.method, _estimates(args, solution, points))
        if not solution:
            return fail(solution.error_code, solution.error_message, as_json)
        estimates = _estimates(args, solution, points)
        check = misclick_check_of_points(points, solution)  # the points table's rule and inputs
        logger.info("solved %s: %d points used, rms %.3f px, %d flagged by the mis-click check", source,
                    solution.points_used, solution.rms_epipolar_px, len(check.suspicious) if check else 0)
        if as_json:
            out = solution.to_json_dict()
            out["input"] = str(source)
            _extend_json(out, solution, check, fifth, estimates)
            print_json(out)
        else:
            _write_text(format_report(solution, str(source), ascii_only=not _stdout_takes_unicode(),
                                      misclick=check, fifth_point=fifth, estimates=estimates))
        return EXIT_OK
    except CliError as exc:
        if exc.code == "block_project":  # a block: every pair's solution (_run_block)
            return _run_block(args, as_json)
        return fail(exc.code, exc.message, as_json)
    # anything else is a bug: apdesk.cli.main logs its traceback and exits 3


def _estimates(args: argparse.Namespace, solution, points):
    """Both estimates (:func:`apdesk.report.estimates.compare_estimates`): ``solution`` and the same input solved
    with the other estimator, exactly as ``apdesk solve --estimator OTHER`` solves it."""
    from apdesk.report.estimates import compare_estimates, other_estimator

    other_args = argparse.Namespace(**{**vars(args), "estimator": other_estimator(solution)})
    return compare_estimates(solution, _solve(other_args)[2], points)


#: Stages whose failure leaves the correlation, the epipoles and the residuals standing.
REFUSED_STAGES = ("relative_orientation", "model")

#: What a refused solve says about what it still gives.
REFUSAL_NOTE = ("the relative orientation and the model are refused (see error); the correlation Z / F, the epipoles, "
                "the epipolar residuals and the normal case 3.3 (from Z alone) hold")


def _refused(sol, points, source: str, as_json: bool, method: str | None, estimates=None) -> int:
    logger.info("%s: %s refused (%s), the correlation stands", source, sol.error_stage, sol.error_code)
    """Exit 2 for a refused orientation, giving what stands without it, labelled (``correlation`` in JSON).

    A G3 in the plane of G0, G1, G2 (``g3_in_basic_plane``, :func:`apdesk.core.critical.g3_within_noise`)
    leaves the object affine frame undefined, not the correlation: its figures still serve epipolar
    lines and a normal-case pair. Text: the error line on stderr, items b and c and the normal case on
    stdout under a REFUSED heading.
    """
    from apdesk.core.normal_case import normal_case_of_pair

    nc = None  # 3.2 needs the refused orientation; 3.3 is the one the export builds (normal_case_of_pair)
    if method != "3.2":
        basic = {p.role: p for p in points if p.role}
        nc = normal_case_of_pair(sol.F, [basic[r].left for r in BASIC_ROLES], [basic[r].right for r in BASIC_ROLES],
                                 "3.3")
    if as_json:
        print_json({"ok": False, "error": {"code": sol.error_code, "message": sol.error_message,
                                           "stage": sol.error_stage},
                    "input": source, "correlation": _correlation_json(sol, nc, estimates)})
    else:
        _write_text(format_refused_report(sol, source, nc, ascii_only=not _stdout_takes_unicode(),
                                          estimates=estimates))
        fail(sol.error_code, sol.error_message, as_json=False)
    return EXIT_BAD_INPUT


def _correlation_json(sol, nc, estimates=None) -> dict:
    """The part of a solution that holds without the relative orientation (strict JSON); with ``estimates`` also
    both estimates (:func:`_estimates_json`)."""
    def epipole(w, affine_xy, pixel_xy):
        return {"homogeneous": _json_vector(w), "affine": _json_vector(affine_xy),
                "pixel": _json_vector(pixel_xy), "at_infinity": affine_xy is None}

    out = {"note": REFUSAL_NOTE, "points_used": sol.points_used, "Z": _json_matrix(sol.Z), "F": _json_matrix(sol.F),
           "det_Z": float(np.linalg.det(sol.Z)),
           "epipole_left": epipole(sol.epipole_left, sol.epipole_left_affine, sol.epipole_left_pixel),
           "epipole_right": epipole(sol.epipole_right, sol.epipole_right_affine, sol.epipole_right_pixel),
           "rms_epipolar_px": sol.rms_epipolar_px,
           "residuals": [{"id": pid, "epipolar_left_px": float(dl), "epipolar_right_px": float(dr), "used": bool(u)}
                         for pid, dl, dr, u in zip(sol.residual_ids, sol.residual_left_px.tolist(),
                                                   sol.residual_right_px.tolist(), sol.residual_used.tolist())],
           "A_v_left": _json_matrix(sol.A_v_left), "A_v_right": _json_matrix(sol.A_v_right),
           "diagnostics": None if sol.diagnosis is None else sol.diagnosis.to_dict(),
           "warnings": list(sol.warnings), "normal_case": None}
    if nc is not None and nc:
        out["normal_case"] = {"method": nc.method, "z_N": float(nc.z_N), "tau_left": _json_vector(nc.tau_left),
                              "tau_right": _json_vector(nc.tau_right), "T_left": _json_matrix(nc.T_left),
                              "T_right": _json_matrix(nc.T_right), "residual": float(nc.residual)}
    if estimates is not None:
        out.update(_estimates_json(estimates))
    return out


#: How ``F_covariance`` was found, by estimator (``"F_covariance_source"`` of the JSON).
F_COVARIANCE_SOURCES = {
    "optimal": "optimal estimate: H&Z Result 5.10 at the minimum of the Sampson error (the solve's)",
    "linear": "linear estimate: first-order propagation of the coordinate noise through the normalised linear estimate (H&Z 5.2; "
              "apdesk.report.estimates.linear_fundamental_covariance)",
}


def _linear_covariance_json(out: dict, solution, estimates) -> None:
    """``F_covariance`` and the epipoles' pixel covariances of a linear solve (the solve itself leaves them null:
    Result 5.10 does not hold away from the minimum), and ``F_covariance_source`` for either estimator."""
    from apdesk.core.optimal import epipole_covariance

    used = estimates.used_estimate
    if out.get("F_covariance") is None and used.covariance is not None:
        out["F_covariance"] = _json_matrix(used.covariance)
        for side in ("left", "right"):
            found = epipole_covariance(solution.F, used.covariance, side)
            out[f"epipole_{side}_pixel_covariance"] = None if found is None else _json_matrix(found[1])
    out["F_covariance_source"] = None if out.get("F_covariance") is None else F_COVARIANCE_SOURCES[used.method]


def _estimates_json(estimates) -> dict:
    """``"estimates"`` (both estimates side by side, :func:`apdesk.report.estimates.estimates_json`) and
    ``"residuals_linear"``: each point's epipolar distances under the linear estimate, in the form of
    ``"residuals"`` (``null`` when the linear estimate is not available)."""
    from apdesk.report.estimates import estimates_json, residuals_json

    return {"estimates": estimates_json(estimates), "residuals_linear": residuals_json(estimates, estimates.linear)}


def _extend_json(out: dict, solution, check, fifth_point: str | None = None, estimates=None) -> None:
    """Add to ``out`` (``solution.to_json_dict()``) what the readable report prints beyond it.

    ``det_Z`` and ``image_affine`` (item b, 1.4.1), ``epipoles_closed_form`` (2.2.6/2.2.7),
    ``model_to_object_affine`` (item e: M̄ → M and y, 1.5; scaled to ``fifth_point``), ``misclick_check`` (the points
    table's rule) and, inside ``normal_case``, ``Z_N``, ``A_left``, ``A_right``, the ``u_N`` and
    display table (``points``, ``display``) and the bundles of the normal case (3.3.8-3.3.9 for
    3.3; ``uN3_*``, ``mu_N*``, ``w_left`` for 3.2); with ``estimates`` (both estimates) ``estimates`` and
    ``residuals_linear`` (:func:`_estimates_json`). Full precision; nothing is ever NaN
    (a value at infinity is ``null``).
    """
    from apdesk.core.epipoles import epipoles_closed_form

    def pair(u, k):
        return [float(u[k, 0]), float(u[k, 1])] if np.all(np.isfinite(u[k])) else None

    closed_left, closed_right = epipoles_closed_form(solution.Z)
    out.update({"det_Z": float(np.linalg.det(solution.Z)),
                "image_affine": [{"id": pid, "u_left": pair(solution.u_left, k), "u_right": pair(solution.u_right, k)}
                                 for k, pid in enumerate(solution.ids)],
                "epipoles_closed_form": {"left": _json_vector(closed_left), "right": _json_vector(closed_right)},
                "model_to_object_affine": _object_affine_json(solution, fifth_point),
                "misclick_check": check.to_json()})
    if estimates is not None:
        out.update(_estimates_json(estimates))
        _linear_covariance_json(out, solution, estimates)
    if out.get("normal_case") is not None:
        out["normal_case"].update(_normal_case_detail(solution, solution.normal_case))


def _json_vector(v) -> list[float] | None:
    """A finite vector as a list of floats, ``None`` when absent or not finite (at infinity)."""
    if v is None:
        return None
    arr = np.asarray(v, dtype=float).ravel()
    return [float(x) for x in arr] if np.all(np.isfinite(arr)) else None


def _json_matrix(M) -> list[list[float]] | None:
    if M is None:
        return None
    arr = np.asarray(M, dtype=float)
    return [[float(x) for x in row] for row in arr] if np.all(np.isfinite(arr)) else None


def _object_affine_json(sol, fifth_point: str | None = None) -> dict | None:
    """Item e: the transformation M̄ → M of the model to the object affine system and the y of the points."""
    found = model_to_object_affine(sol, fifth_point)
    if found is None:
        return None
    return {"M": _json_matrix(found.M), "scaled_to": found.fifth,
            "points": [{"id": pid, "y": _json_vector(found.y.get(pid))} for pid in sol.model_ids]}


def _normal_case_detail(sol, nc) -> dict:
    """The keys items f-i add to the ``normal_case`` object of a successful normal case."""
    figures = normal_case_figures(sol, nc)
    points = []
    shown = iter(range(len(figures.table.parallax)))
    for k, pid in enumerate(figures.ids):
        row = {"id": pid, "uN_left": None, "uN_right": None, "X_left": None, "X_right": None, "d": None}
        if figures.finite[k]:
            j = next(shown)
            row.update(uN_left=_json_vector(figures.uN_left[k]), uN_right=_json_vector(figures.uN_right[k]),
                       X_left=_json_vector(figures.table.X_left[j]), X_right=_json_vector(figures.table.X_right[j]),
                       d=float(figures.table.parallax[j]))
        points.append(row)
    detail = {"Z_N": _json_matrix(nc.Z_N), "A_left": _json_matrix(figures.A_left),
              "A_right": _json_matrix(figures.A_right), "points": points,
              "display": {"offset": DISPLAY_OFFSET, "scale": DISPLAY_SCALE, "shift": float(figures.table.shift)}}
    if nc.method == "3.2":
        detail.update(uN3_left=_json_vector(nc.uN3_left), uN3_right=_json_vector(nc.uN3_right),
                      mu_N=_json_vector(nc.mu_N), mu_N_right=_json_vector(nc.mu_N_right),
                      w_left=_json_vector(nc.w_left), centre_left=_json_vector(nc.centre_left),
                      centre_right=_json_vector(nc.centre_right))
    else:
        bundles, error = _normal_case_bundle_model(sol, nc)
        detail["bundles"] = None if bundles is None else {
            "mu_left": _json_vector(bundles.mu_left), "centre_left": _json_vector(bundles.centre_left),
            "mu_right": _json_vector(bundles.mu_right), "centre_right": _json_vector(bundles.centre_right)}
        if bundles is None:
            detail["bundles_error"] = error
    return detail


#: How the report's symbols are spelled on a console without Unicode: :data:`apdesk.project.labels.ASCII_SPELLING`.


def _stdout_takes_unicode() -> bool:
    """Whether standard output can encode the report's symbols (e.g. not a cp1252 file on Windows)."""
    try:
        (PRIME + DPRIME + MU + "\u03c4\u0233\u1d40\u2192").encode(getattr(sys.stdout, "encoding", None) or "utf-8")
    except (UnicodeEncodeError, LookupError):
        return False
    return True


def _write_text(text: str) -> None:
    try:
        sys.stdout.write(text)
    except UnicodeEncodeError:
        sys.stdout.write(text.encode("ascii", "backslashreplace").decode("ascii"))


# -----------------------------------------------------------------------------------------
# the readable report: the paper's section 4, item by item
# -----------------------------------------------------------------------------------------
PRIME, DPRIME = "\u2032", "\u2033"  # ′ left image, ″ right image
MU = "\u03bc"



def _num(x: float, digits: int = 7) -> str:
    """Fixed point with ``digits`` decimals; a value that rounds to zero is printed without a sign."""
    value = float(x)
    if not math.isfinite(value):  # never reaches a user from a successful solve; never print "nan"
        return "n/a"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _vec(v, digits: int = 7) -> str:
    return "(" + ", ".join(_num(x, digits) for x in np.asarray(v, dtype=float).ravel()) + ")"


def _align(rows: list[list[str]], indent: str, left_columns: int = 0) -> list[str]:
    """Rows of cells as text lines, columns right-aligned (the first ``left_columns`` left-aligned)."""
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return [indent + "  ".join(c.ljust(w) if k < left_columns else c.rjust(w)
                               for k, (c, w) in enumerate(zip(r, widths))).rstrip() for r in rows]


@dataclass
class _Table:
    """A table of the report, aligned only when the report is written (after any ASCII spelling)."""

    rows: list[list[str]]
    indent: str = "    "
    left_columns: int = 0

    def render(self, spelling: dict | None) -> list[str]:
        rows = self.rows if spelling is None else [[c.translate(spelling) for c in r] for r in self.rows]
        return _align(rows, self.indent, self.left_columns)


def _aligned(rows: list[list[str]], indent: str, left_columns: int = 0) -> list[_Table]:
    """A table as one item of the report's lines (``lines += _aligned(...)``)."""
    return [_Table(rows, indent, left_columns)]


def _mat(M, indent: str = "    ", digits: int = 8) -> list[str]:
    rows = [[_num(x, digits) for x in row] for row in np.asarray(M, dtype=float)]
    return [line.replace(indent, indent + "[ ", 1) + " ]" for line in _align(rows, indent)]


def _matrices_side_by_side(named: list[tuple[str, np.ndarray]], indent: str = "    ", digits: int = 8) -> list[str]:
    """Several matrices of equal height next to each other, each under its name."""
    blocks = [[name] + _mat(M, "", digits) for name, M in named]
    width = [max(len(s) for s in b) for b in blocks]
    return [indent + "     ".join(b[i].ljust(w) for b, w in zip(blocks, width)).rstrip()
            for i in range(len(blocks[0]))]


def _epipole_line(name: str, w, affine_xy, pixel_xy) -> str:
    if affine_xy is None:
        return (f"  {name} at infinity, direction (u1, u2) = {_vec(w[1:], 6)}"
                f"   [homogeneous {_vec(w, 6)}]")
    px = (f"   pixel ({_num(pixel_xy[0], 2)}, {_num(pixel_xy[1], 2)})" if pixel_xy is not None
          else "   pixel: at infinity")
    return f"  {name} = {_vec(affine_xy, 5)}{px}"


def format_report(sol, source: str, ascii_only: bool = False, misclick=None, fifth_point: str | None = None,
                  estimates=None) -> str:
    """The human-readable report of a successful solve, in the order of the paper's section 4.

    Items b (image affine coordinates), c (correlation, epipoles, residuals), d (relative
    orientation), e (relative model, object coordinates) and i (normal case 3.3) or f–g (3.2,
    when ``sol.normal_case.method == "3.2"``), with the paper's symbols and equation numbers.
    ``ascii_only`` spells the symbols in ASCII (μ′ → mu', ȳ → y_bar; :data:`ASCII_SPELLING`).
    ``misclick`` (a :class:`~apdesk.project.diagnostics.MisclickCheck`) adds its verdict under the
    header: the suspicious points by name, with the figures the window shows. ``fifth_point``: the point
    M̄ → M is scaled to (item e; a project's ``settings["fifth_point"]``, the paper's 13). ``estimates``
    (:class:`~apdesk.report.estimates.EstimateComparison`) adds both estimates side by side to item c.
    """
    lines: list = []
    add = lines.append
    _header(sol, source, add)
    if misclick is not None:
        _misclick_lines(misclick, add)
    _item_b(sol, add, lines)
    _item_c(sol, add, lines, estimates)
    _item_d(sol, add)
    _item_e(sol, add, lines, fifth_point)
    _normal_case_items(sol, add, lines)
    if estimates is not None:
        _estimates_side_by_side(estimates, add, lines)
    return _render(lines, ascii_only)


def format_refused_report(sol, source: str, nc=None, ascii_only: bool = False, estimates=None) -> str:
    """The report of a solve whose relative orientation was refused: what holds without it, labelled.

    Items b and c (the correlation, the epipoles, the residuals) and, when given, the normal
    case 3.3 of the pair (``nc``, :func:`apdesk.core.normal_case.normal_case_of_pair`: it needs
    only ``F`` and the basic points), under a REFUSED heading naming the code and the reason.
    """
    lines: list = []
    add = lines.append
    add(f"apdesk solve: {source}")
    add(f"REFUSED ({sol.error_code}): {sol.error_message}")
    add(f"  Not given: the relative orientation (item d) and the model (item e). Below: {REFUSAL_NOTE.split('; ')[1]}.")
    if sol.error_code == "g3_in_basic_plane":
        add("  `apdesk solve --allow-coplanar-basis` orients anyway (the orientation and the model are then not "
            "meaningful).")
    basic = {role: pid for pid, role in zip(sol.ids, sol.roles) if role}
    add("")
    add(f"points used: {sol.points_used} (basic points " + ", ".join(f"{r}={basic[r]}" for r in sorted(basic)) + ")")
    for w in sol.warnings:
        add(f"note: {w}")
    _item_b(sol, add, lines)
    _item_c(sol, add, lines, estimates)
    add("")
    if nc is None or not nc:
        add(f"Normal case: none \u2014 {getattr(nc, 'error_message', '') or 'method 3.2 needs the relative orientation'}")
    else:
        add("Normal case by the direct method (section 3.3), from the correlation alone (as the export builds it)")
        add(f"  z_N = {_num(nc.z_N, 8)}   (3.3.5)")
        add(_tau_text(nc))
        lines += _matrices_side_by_side([(f"T{PRIME} =", nc.T_left), (f"T{DPRIME} =", nc.T_right)])
    if estimates is not None:
        _estimates_side_by_side(estimates, add, lines)
    return _render(lines, ascii_only)


def _render(lines: list, ascii_only: bool) -> str:
    """The report's lines and tables as text (tables aligned after any ASCII spelling)."""
    spelling = ASCII_SPELLING if ascii_only else None
    text: list[str] = []
    for item in lines:
        if isinstance(item, _Table):
            text += item.render(spelling)
        else:
            text.append(item if spelling is None else item.translate(spelling))
    return "\n".join(text) + "\n"


def _header(sol, source: str, add) -> None:
    basic = {role: pid for pid, role in zip(sol.ids, sol.roles) if role}
    n_check = int(np.count_nonzero(~sol.residual_used))
    nc = sol.normal_case
    method = getattr(nc, "method", "3.3")
    add(f"apdesk solve: {source}")
    add("Algebro-projective photogrammetry after Brandst\u00e4tter (1996), step by step as in its section 4.")
    add("  (n.n.n) are the paper's equations, E.. the entries of its errata (their corrected forms are used).")
    add("Conventions:")
    add("  pixels: x to the right, y down, integer values at pixel centres.")
    add("  image points u = (1, u1, u2): affine coordinates w.r.t. the images of G0, G1, G2 (G0 = (0, 0),")
    add(f"  G1 = (1, 0), G2 = (0, 1)); {PRIME} marks the left image, {DPRIME} the right one.")
    add("  object points y = (1, y1, y2, y3): affine coordinates w.r.t. the basic points G0, G1, G2, G3.")
    add(f"  vectors and matrices are written 1-first, (1, u1, u2), indices 0..2; the correlation is u{PRIME}\u1d40 Z u{DPRIME} = 0.")
    if method == "3.2":
        add("Normal case: method 3.2 via the relative orientation (items f, g); without --method the direct")
        add("  method 3.3 (item i).")
    else:
        add("Normal case: the direct method 3.3 (item i); `apdesk solve --method 3.2` gives method 3.2 (items f, g).")
    add("  `apdesk export PROJECT --out DIR --homographies-only` writes normal_case.json with the full display table.")
    add("")
    add(f"points used: {sol.points_used} (basic points G0={basic['G0']}, G1={basic['G1']}, G2={basic['G2']}, "
        f"G3={basic['G3']}); check points: {n_check}")
    for w in sol.warnings:  # weak-configuration findings of the diagnosis (2.3) are among them
        add(f"note: {w}")


def _misclick_lines(check, add) -> None:
    """The mis-click check's verdict (the window's rule): the suspicious points, or why nothing was checked."""
    percent = f"{100.0 * check.false_alarm:g} %"
    if check.status != "ok":
        add(f"mis-click check: {check.reason or 'not checked'}")
        return
    if not check.suspicious:
        add(f"mis-click check: no suspicious point (studentised residual limit {check.limit:.2f}, {percent} "
            "false-alarm probability)")
        return
    add(f"mis-click check: suspicious point{'s' if len(check.suspicious) > 1 else ''} "
        f"{', '.join(p.id for p in check.suspicious)} \u2014 re-measure or make a check point")
    for p in check.suspicious:
        residual = f"{p.residual_px:.2f} px" if math.isfinite(p.residual_px) else "far"
        add(f"  {p.id}: {residual} off its epipolar line re-fitted without it, studentised residual "
            f"{p.studentised:.2f} > limit {check.limit:.2f} ({percent} false-alarm probability)")


def _cite(key: str) -> str:
    """The paper's equation (and errata) of a quantity, from the one table of labels."""
    return label(key).reference()


def _roles(sol) -> dict[str, str]:
    return {pid: role for pid, role in zip(sol.ids, sol.roles) if role}


def _item_b(sol, add, lines) -> None:
    add("")
    add("b. Image affine coordinates (1.4.1): (1, x, y)\u1d40 = A_v (1, u1, u2)\u1d40, i.e. u = A_v\u207b\u00b9 (1, x, y)\u1d40")
    lines += _matrices_side_by_side([(f"A_v{PRIME} (left) =", sol.A_v_left), (f"A_v{DPRIME} (right) =", sol.A_v_right)],
                                    digits=4)
    role = _roles(sol)
    rows = [["id", "role", f"u{PRIME}1", f"u{PRIME}2", f"u{DPRIME}1", f"u{DPRIME}2"]]
    for k, pid in enumerate(sol.ids):
        cells = []
        for u in (sol.u_left, sol.u_right):
            measured = u is not None and np.all(np.isfinite(u[k]))
            cells += [_num(u[k, 0]), _num(u[k, 1])] if measured else ["\u2014", "\u2014"]
        rows.append([pid, role.get(pid, ""), *cells])
    lines += _aligned(rows, "    ", left_columns=2)


def _item_c(sol, add, lines, estimates=None) -> None:
    from apdesk.core.epipoles import epipoles_closed_form

    add("")
    add(f"c. Correlation Z {_cite('Z')}: u{PRIME}\u1d40 Z u{DPRIME} = 0 (2.1.3), scaled to z10 = 1. The paper solves "
        "(2.2.4) for 8 points;")
    if getattr(sol.estimate, "method", "linear") == "optimal":
        add(f"   apdesk uses all {sol.points_used} points of the solve (the optimal estimate: minimum geometric (Sampson)")
        add("   error of all points over rank-2 correlations, started from the linear least squares in pixels;")
        add("   check points left out; the linear estimate beside it below)")
    else:
        add(f"   apdesk uses all {sol.points_used} points of the solve (least squares in pixels, Hartley-normalised,")
        add("   rank 2 enforced; check points left out)")
    lines += _mat(sol.Z)
    add(f"  det Z = {_num(np.linalg.det(sol.Z), 10)}   (rank 2: all epipolar lines (2.2.5) meet in the epipoles)")
    add("  the same correlation in pixels F  ([xl, yl, 1] F [xr, yr, 1]\u1d40 = 0, |F| = 1):")
    lines += _mat(sol.F, digits=10)
    add(f"  Epipoles (SVD null vectors): {label('epipole_left').text} {_cite('epipole_left')} in P{PRIME} from "
        f"Z\u1d40 u{PRIME}0 = 0, {label('epipole_right').text} {_cite('epipole_right')} in P{DPRIME} from Z u{DPRIME}0 = 0")
    add(_epipole_line(label("epipole_left").text, sol.epipole_left, sol.epipole_left_affine, sol.epipole_left_pixel))
    add(_epipole_line(label("epipole_right").text, sol.epipole_right, sol.epipole_right_affine,
                      sol.epipole_right_pixel))
    left, right = epipoles_closed_form(sol.Z)
    if left is not None and right is not None:
        add(f"  closed forms (2.2.6)/(2.2.7), signs corrected (E18/E19): u{PRIME}0 = {_vec(left, 5)}, "
            f"u{DPRIME}0 = {_vec(right, 5)}")
    add("")
    rms_check = f", check points {_num(sol.rms_excluded_px, 3)} px" if sol.rms_excluded_px is not None else ""
    add("  Epipolar residuals: distance of each point from the epipolar line of its partner, in pixels;")
    add(f"  rms {_num(sol.rms_epipolar_px, 3)} px over the points used{rms_check}")
    _estimator_lines(sol, add, estimates)
    if sol.conditioning is not None:
        add(f"  conditioning \u03c38/\u03c31 of the normalised design matrix: {sol.conditioning:.2e}"
            " (< 1e-9 critical, < 1e-3 weak)")
    role = _roles(sol)
    rows = [["id", "role", "left px", "right px", "in Z"]]
    for pid, dl, dr, used in zip(sol.residual_ids, sol.residual_left_px, sol.residual_right_px, sol.residual_used):
        rows.append([pid, role.get(pid, ""), _num(dl, 3), _num(dr, 3), "used" if used else "check"])
    lines += _aligned(rows, "    ", left_columns=2)
    if estimates is not None:
        add("  Both estimates (optimal and linear) side by side, with each point's residual: at the end of this report.")


def _estimates_side_by_side(estimates, add, lines) -> None:
    """Both estimates of the correlation (the optimal one first): Z and F, σ₀, rms and each point's residual."""
    add("")
    add("Both estimates of the correlation of item c side by side (the optimal one first; \"used\": the one the")
    add("  items after c follow; `apdesk solve --estimator linear` continues with the linear one)")
    for e in estimates.estimates:
        state = "used" if e.used else ("not used" if e else f"not available: {e.error_message}")
        for k, line in enumerate(textwrap.wrap(f"{e.method} ({state}): {e.description}", width=100)):
            add(("    " if k == 0 else "      ") + line)
    shown = [e for e in estimates.estimates if e]
    if not shown:
        return
    name = {e.method: f"{e.method}{' (used)' if e.used else ''}" for e in shown}

    def figure(value, digits=3, unit=" px"):
        return "none" if value is None else f"{_num(value, digits)}{unit}"

    rows = [["", *(name[e.method] for e in shown)],
            ["sigma0 (std. dev. of a measured coordinate)", *(figure(e.sigma0_px) for e in shown)],
            ["dof", *(str(e.dof) for e in shown)],
            ["rms epipolar distance, points used", *(figure(e.rms_px) for e in shown)]]
    if any(e.rms_check_px is not None for e in shown):
        rows.append(["rms epipolar distance, check points", *(figure(e.rms_check_px) for e in shown)])
    rows.append(["iterations", *(f"{e.iterations}{'' if e.converged else ' (not converged)'}" for e in shown)])
    lines += _aligned(rows, "    ", left_columns=1)
    lines += _matrices_side_by_side([(f"Z ({e.method}) =", e.Z) for e in shown])
    lines += _matrices_side_by_side([(f"F ({e.method}) =", e.F) for e in shown], digits=10)
    add("  Epipolar residuals (px) under each estimate: distance of each point from the epipolar line of its partner")
    header = ["id", "role"]
    for e in shown:
        header += [f"{e.method} left", f"{e.method} right"]
    table = [header + ["in Z"]]
    for k, pid in enumerate(estimates.ids):
        cells = [pid, estimates.roles.get(pid, "")]
        for e in shown:
            cells += [_num(e.residual_left_px[k], 3), _num(e.residual_right_px[k], 3)]
        table.append(cells + ["used" if estimates.used[k] else "check"])
    lines += _aligned(table, "    ", left_columns=2)


def _estimator_lines(sol, add, estimates=None) -> None:
    """The estimator, σ₀ and the epipoles ± σ (1σ, pixels; at infinity none; for the linear estimate from its own
    covariance, :func:`apdesk.report.estimates.linear_fundamental_covariance`, when ``estimates`` has it)."""
    from apdesk.core.optimal import epipole_covariance

    est = sol.estimate
    if est is None:
        return
    how = ("optimal: minimum geometric (Sampson) error of all points, rank 2, started from the linear solution"
           if est.method == "optimal" else "linear: the paper's least squares")
    add(f"  estimator {how}; {est.iterations} iteration(s){'' if est.converged else ', not converged'}")
    sigma0 = f"{_num(est.sigma0_px, 3)} px" if est.sigma0_px is not None else "unknown (no redundancy)"
    linear = f"; linear estimate rms {_num(sol.rms_linear_px, 3)} px" if sol.rms_linear_px is not None else ""
    add(f"  sigma0 (a-posteriori std. dev. of a measured coordinate) {sigma0}, dof {est.dof}{linear}")
    covariance = None if estimates is None else estimates.used_estimate.covariance
    for name, side in ((label("epipole_left").text, "left"), (label("epipole_right").text, "right")):
        found = sol.epipole_uncertainty(side)
        if found is None and covariance is not None:
            found = epipole_covariance(sol.F, covariance, side)
        if found is not None:
            (x, y), cov = found
            add(f"  epipole {name} pixel ({_num(x, 2)} ± {_num(math.sqrt(max(cov[0, 0], 0.0)), 2)}, "
                f"{_num(y, 2)} ± {_num(math.sqrt(max(cov[1, 1], 0.0)), 2)})")


def _mu_text(symbol: str, mu) -> str:
    return "  ".join([f"{symbol}0 = 1"] + [f"{symbol}{i} = {_num(m)}" for i, m in enumerate(mu, start=1)])


def _centre_text(name: str, c) -> str:
    if c is None or not np.all(np.isfinite(c)):
        return f"  centre {name} at infinity"
    return "  centre " + "  ".join(f"{name}{i} = {_num(v)}" for i, v in enumerate(np.asarray(c).ravel(), start=1))


def _item_d(sol, add) -> None:
    ro = sol.relative_orientation
    how = "chosen by apdesk, see --help" if sol.axis_point_chosen else "given"
    add("")
    add("d. Relative orientation of the two projective bundles (2.3.0-2.3.3, the paper's subsection 2.4: E21)")
    add("  y_A: one point of the epipolar axis (the base line), object affine coordinates (2.3.1)")
    add(f"  axis point y_A = {_vec(sol.axis_point, 6)} ({how})   {_cite('axis_point')}")
    add(f"  {_mu_text(label('mu_left').text, ro.mu_left)}   {_cite('mu_left')}; gauge \u03bc{PRIME}1 = \u03bc{PRIME}2")
    add(_centre_text(label("centre_left").text, getattr(ro, "centre_left", None)) + f"   {_cite('centre_left')}")
    add(f"  {_mu_text(label('mu_right').text, ro.mu_right)}   {_cite('mu_right')}")
    add(_centre_text(label("centre_right").text, getattr(ro, "centre_right", None))
        + f"   {_cite('centre_right')}; (1.3.5) gives \u03bc back")


def _item_e(sol, add, lines, fifth_point: str | None = None) -> None:
    add("")
    add("e. Relative (projectively distorted) model \u0233 by spatial intersection (2.3.4, Table 2.3 with E26;")
    add("   least squares over its four equations, residual = their rms)")
    found = model_to_object_affine(sol, fifth_point)
    y_of, M, fifth = (None, None, None) if found is None else (found.y, found.M, found.fifth)
    control = set(sol.object_transform.control_ids) if y_of is not None else set()
    role = _roles(sol)
    header = ["id", "role", "\u02331", "\u02332", "\u02333", "residual"]
    if y_of is not None:
        header += ["y1", "y2", "y3", ""]
    rows = [header]
    for pid, yb, r in zip(sol.model_ids, sol.model_y, sol.model_residual):
        row = [pid, role.get(pid, ""), _num(yb[0]), _num(yb[1]), _num(yb[2]), f"{float(r):.1e}"]
        if y_of is not None:
            y = y_of.get(pid)
            row += ([_num(v) for v in y] if y is not None else ["at infinity", "", ""])
            row.append("control" if pid in control else "")
        rows.append(row)
    if y_of is not None:
        add("   right: y = the transformation M\u0304 \u2192 M of the model to the object affine system (1.5)")
    lines += _aligned(rows, "    ", left_columns=2)
    if M is not None:
        scale = f", scaled so that point {fifth} has weight 1" if fifth is not None else ""
        add(f"  Matrix of the transformation M\u0304 \u2192 M: (1, y)\u1d40 \u221d M (1, \u0233)\u1d40 "
            f"{_cite('model_to_object_affine')}")
        add(f"  (it fixes the basic points{scale}; the paper's normalisation: its fifth point 13, settings.fifth_point)")
        lines += _mat(M, digits=9)
    _object_section(sol.object_transform, add)


def _object_section(transform, add) -> None:
    """Object coordinates of the model points from the control points (1.5), when there are any."""
    if transform is None:
        return
    add("")
    if not transform:
        add(f"Object coordinates (1.5): none \u2014 {transform.error_message}")
        return
    add(f"Object coordinates (1.5): regular 3-D projectivity from {len(transform.control_ids)} control points"
        f" ({transform.method}); rms at control {transform.rms_control:.4g}"
        + (f", at {len(transform.check_ids)} check points {transform.rms_check:.4g}" if transform.check_ids else ""))
    add("  (1, X, Y, Z)\u1d40 \u221d M* (1, \u0233)\u1d40 with")
    for line in _mat(transform.M_star, digits=6):
        add(line)
    rows = [["id", "X", "Y", "Z", ""]]
    for pid, X in transform.object_xyz.items():
        tag = "control" if pid in transform.control_residuals else ("check" if pid in transform.check_residuals else "")
        rows.append([pid, *(_num(v, 4) for v in X), tag])
    add(_Table(rows, "    ", left_columns=1))


def _normal_case_items(sol, add, lines) -> None:
    nc = sol.normal_case
    add("")
    if nc is None or not nc:  # a warning of the solve, not a failure
        method = getattr(nc, "method", "3.3")
        add(f"Normal case ({method}): none \u2014 {getattr(nc, 'error_message', '') or 'not available'}")
        return
    if nc.method == "3.2":
        _items_f_g(sol, nc, add, lines)
    else:
        _item_i(sol, nc, add, lines)
    if getattr(nc, "warning", ""):
        add(f"  note: {nc.warning}")


def _tau_text(nc) -> str:
    (t1l, t2l), (t1r, t2r) = nc.tau_left, nc.tau_right
    return (f"  \u03c4{PRIME}1 = {_num(t1l, 8)}  \u03c4{PRIME}2 = {_num(t2l, 8)}   "
            f"\u03c4{DPRIME}1 = {_num(t1r, 8)}  \u03c4{DPRIME}2 = {_num(t2r, 8)}")


def _items_f_g(sol, nc, add, lines) -> None:
    add("f. Normal case via the relative orientation (section 3.2)")
    add(f"  G{PRIME}3 in the normal case: u{PRIME}N31 = u{PRIME}31 = {_num(nc.uN3_left[0])}  "
        f"u{PRIME}N32 = {_num(nc.uN3_left[1])}   (3.2.7)")
    add(_centre_text(f"y{PRIME}0", nc.centre_left) + f"   (P{PRIME}_N has the centre of P{PRIME})")
    add(f"  {_mu_text(MU + PRIME + 'N', nc.mu_N)}   (1.3.5)")
    w = nc.w_left
    add(f"  w{PRIME}0 = M*{PRIME}_N y_A: w01 = {_num(w[1])}  w02 = {_num(w[2])}  \u21d2  z_N = \u2212w01/w02 = "
        f"{_num(nc.z_N)}   (3.2.9)")
    add(f"  G{DPRIME}3 in the normal case: u{DPRIME}N31 = {_num(nc.uN3_right[0])}  u{DPRIME}N32 = {_num(nc.uN3_right[1])}"
        "   (3.2.6/3.2.8, E29/E41)")
    add(_centre_text(f"y{DPRIME}0", nc.centre_right) + f"   (P{DPRIME}_N has the centre of P{DPRIME})")
    if nc.mu_N_right is not None:
        add(f"  {_mu_text(MU + DPRIME + 'N', nc.mu_N_right)}   (1.3.5; equal to \u03bc{PRIME}N: the normal case)")
    add("")
    add("g. Transformed affine coordinates")
    add(_tau_text(nc) + "   (3.1.2)")
    _transforms_and_table(sol, nc, add, lines)


def _item_i(sol, nc, add, lines) -> None:
    add("i. Normal case by the direct method (section 3.3), from Z of item c")
    add(f"  z_N = {_num(nc.z_N, 8)}   (3.3.5: z_N = \u2212z02/(1 + z12) = z01 z20/(z01 + z20 + z21 + z01 z20))")
    add("  \u03c4 (3.3.6; 3.3.7 inverted, E31; the paper's printed \u03c4\u20322, \u03c4\u20331, \u03c4\u20332 are off, E42):")
    add(_tau_text(nc))
    _transforms_and_table(sol, nc, add, lines)
    _normal_case_bundles(sol, nc, add)


def _transforms_and_table(sol, nc, add, lines) -> None:
    """T′, T″, Z_N, A′, A″ and the table of normal-case and display coordinates (3.1–3.4)."""
    residual = getattr(nc, "residual", 0.0)
    fit = f", 3.3.3; Z \u221d T{PRIME}\u1d40 Z_N T{DPRIME} to {residual:.1e}" if nc.method == "3.3" else ""
    add(f"  T{PRIME}, T{DPRIME} (3.1.2{fit}) and Z_N (3.2.1):")
    lines += _matrices_side_by_side([(f"T{PRIME} =", nc.T_left), (f"T{DPRIME} =", nc.T_right)])
    lines += _matrices_side_by_side([("Z_N =", nc.Z_N)])
    figures = normal_case_figures(sol, nc)
    table = figures.table
    add(f"  A{PRIME}, A{DPRIME}: affine transformations to rectangular image coordinates x = A u_N (3.4.1, the "
        "paper's frame, E35)")
    lines += _matrices_side_by_side([(f"A{PRIME} =", figures.A_left), (f"A{DPRIME} =", figures.A_right)], digits=6)
    add(f"  Normal-case coordinates u_N, \u03c4 u_N = T u (3.3.1, 3.1.3), and the display of 3.4 as in item i: "
        f"X = {DISPLAY_OFFSET:g} + {DISPLAY_SCALE:g} x")
    add(f"  (512 \u00d7 512 field), X{DPRIME}2 shifted by {_num(table.shift, 2)} for zero mean parallax (E44), "
        f"d = X{PRIME}2 \u2212 X{DPRIME}2:")
    role = _roles(sol)
    out = [["id", "role", f"u{PRIME}N1", f"u{PRIME}N2", f"u{DPRIME}N1", f"u{DPRIME}N2",
            f"X{PRIME}1", f"X{PRIME}2", f"X{DPRIME}1", f"X{DPRIME}2", "d"]]
    shown = iter(range(len(table.parallax)))
    for k, pid in enumerate(figures.ids):
        if not figures.finite[k]:
            out.append([pid, role.get(pid, ""), *["\u221e"] * 9])  # on the vanishing line of T′ or T″
            continue
        j = next(shown)
        out.append([pid, role.get(pid, ""), *(_num(v, 8) for v in (*figures.uN_left[k], *figures.uN_right[k])),
                    *(_num(v, 1) for v in (*table.X_left[j], *table.X_right[j], table.parallax[j]))])
    lines += _aligned(out, "    ", left_columns=2)


def _normal_case_bundle_model(sol, nc):
    """``(NormalCaseModel or None, why not)``: the normal-case bundles of the solve (the export reports the same).

    :func:`apdesk.core.normal_case.normal_case_bundles` for the y_A of item d: (3.3.8)–(3.3.9) for 3.3.
    """
    model = nc.model
    if model is None:
        return None, "no axis point y_A"
    if not model:
        return None, model.error_message
    return model, ""


def _normal_case_bundles(sol, nc, add) -> None:
    """Centres and μ of the normal-case bundles, (3.3.8)–(3.3.9), for the same y_A as item d."""
    model, error = _normal_case_bundle_model(sol, nc)
    if model is None:
        add(f"  normal-case bundles (3.3.8, 3.3.9): none \u2014 {error}")
        return
    add("  Centres and projective parameters of the normal-case bundles (3.3.8, 3.3.9; same y_A):")
    add(f"  {_mu_text(MU + PRIME + 'N', model.mu_left)}")
    add(_centre_text(f"y{PRIME}0", model.centre_left))
    add(f"  {_mu_text(MU + DPRIME + 'N', model.mu_right)}")
    add(_centre_text(f"y{DPRIME}0", model.centre_right))
    add("  (2.3.4) with these bundles and u_N gives a relative model projectively equivalent to item e (item h;")
    add("  ERRATA reading guide item 8).")


__all__ = ["register", "run", "format_report", "parse_axis_point", "EXIT_BAD_INPUT"]


# -----------------------------------------------------------------------------------------
# a block project: every pair's solution
# -----------------------------------------------------------------------------------------
def _run_block(args: argparse.Namespace, as_json: bool) -> int:
    """``apdesk solve BLOCK``: each pair solved as its own pair project (:func:`apdesk.project.block.solve_pair`),
    reported one after the other (text) or as ``"pairs"`` (JSON), then one status line per pair.

    Exit 0 when every pair is solved; else 2, naming the pairs that are not (``pairs_not_solved``).
    """
    from apdesk.io import FormatError
    from apdesk.io.project_file import load_block
    from apdesk.project.block import pair_label, pair_project, pair_status, solve_pair, status_text
    from apdesk.project.diagnostics import misclick_check_of_points
    from apdesk.report.estimates import compare_estimates, other_estimator

    if args.axis_point is not None:
        return fail("bad_arguments", "--axis-point names a point in the frame of one pair's basic points: give it "
                                     "to a block's pairs in their settings (pairs[].settings.axis_point)", as_json)
    try:
        block = load_block(args.project)
    except FormatError as exc:
        return fail(exc.code, exc.message, as_json)
    ascii_only = not _stdout_takes_unicode()
    pairs, statuses = [], []
    for n, key in enumerate(block.pair_keys, 1):
        points = pair_project(block, key).points
        solution = solve_pair(block, key, full_diagnosis=True,
                              allow_coplanar_basis=bool(getattr(args, "allow_coplanar_basis", False)) or None,
                              method=args.method, estimator=args.estimator)
        status = pair_status(block, key, solution)
        statuses.append((key, status))
        label = f"pair {n} of {len(block.pairs)}: {pair_label(block, key)}"
        check = misclick_check_of_points(points, solution) if solution else None
        estimates = None
        if solution:
            other = solve_pair(block, key, allow_coplanar_basis=bool(getattr(args, "allow_coplanar_basis", False))
                               or None, method=args.method, estimator=other_estimator(solution))
            estimates = compare_estimates(solution, other, points)
        if as_json:
            out = solution.to_json_dict()
            if solution:
                _extend_json(out, solution, check, estimates=estimates)
            pairs.append({"left": key[0], "right": key[1], "status": {
                "state": status.state, "points": status.points, "rms_px": status.rms_px,
                "sigma0_px": status.sigma0_px, "code": status.code or None}, "solution": out})
        else:
            heading = f"==== {label} " + "=" * max(4, 70 - len(label))
            body = (format_report(solution, f"{args.project} ({label})", ascii_only=ascii_only, misclick=check,
                                  estimates=estimates)
                    if solution else f"  not solved: {status_text(status, not ascii_only)}\n")
            _write_text(heading + "\n" + body + "\n")
    failed = [(key, status) for key, status in statuses if not status]
    if as_json:
        result: dict = {"ok": not failed, "input": str(args.project), "images": [
            {"id": image.id, "path": None if image.path is None else str(image.path)} for image in block.images],
            "pairs": pairs}
        if failed:
            result["error"] = {"code": "pairs_not_solved", "message": _not_solved_message(block, failed)}
        print_json(result)
    else:
        lines = [f"Pairs of {args.project}:"] + [f"  {pair_label(block, key)}: {status_text(status, not ascii_only)}"
                                                 for key, status in statuses]
        _write_text("\n".join(lines) + "\n")
        if failed:
            fail("pairs_not_solved", _not_solved_message(block, failed), as_json=False)
    return EXIT_BAD_INPUT if failed else EXIT_OK


def _not_solved_message(block, failed) -> str:
    from apdesk.project.block import pair_label

    names = "; ".join(f"{pair_label(block, key)} ({status.state}: {status.code})" for key, status in failed)
    return f"{len(failed)} of {len(block.pairs)} pairs not solved: {names}"
