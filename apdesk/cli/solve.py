"""``apdesk solve``: the correlation, epipoles, relative orientation and normal case of a pair.

::

    apdesk solve (--points CSV | PROJECT) [--axis-point=Y1,Y2,Y3] [--json]

Exit codes: 0 solved; 2 bad input or a degenerate configuration (with ``--json`` exactly one
object ``{"ok": false, "error": {"code", "message"}}`` on stdout, else one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from apdesk.cli._common import EXIT_BAD_INPUT, EXIT_OK, CliError, fail, print_json

DESCRIPTION = """\
Solve a stereo pair measured in pixels (Brandstaetter 1996): the projective correlation Z of
the images (u'^T Z u'' = 0 in the affine systems of the basic points G0, G1, G2; scaled so that
z10 = 1) and the same correlation F in pixels, the epipoles, the epipolar residuals, the relative
orientation of the two bundles (2.3), the relative model (2.3.4) and the normal case (3.3).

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
    from apdesk.io import FormatError
    from apdesk.io.points_csv import read_points_csv
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_points, solve_project

    if args.points and args.project:
        raise CliError("bad_arguments", "give either --points CSV or a PROJECT, not both")
    if not args.points and not args.project:
        raise CliError("bad_arguments", "nothing to solve: give --points CSV or a PROJECT file")
    axis_point = parse_axis_point(args.axis_point) if args.axis_point is not None else None
    source = args.points or args.project
    as_points = bool(args.points) or str(source).lower().endswith(".csv")
    try:
        if as_points:
            points = read_points_csv(source)
            solution = solve_points(points, axis_point=axis_point, full_diagnosis=True)
        else:
            project = load_project(source)
            solution = solve_project(project, axis_point=axis_point, full_diagnosis=True)
    except FormatError as exc:
        message = exc.message if str(source) in exc.message else f"{source}: {exc.message}"
        raise CliError(exc.code, message) from None
    return source, solution


def run(args: argparse.Namespace) -> int:
    as_json = bool(getattr(args, "json", False))
    try:
        source, solution = _solve(args)
        if not solution:
            return fail(solution.error_code, solution.error_message, as_json)
        if as_json:
            out = solution.to_json_dict()
            out["input"] = str(source)
            print_json(out)
        else:
            _write_text(format_report(solution, str(source)))
        return EXIT_OK
    except CliError as exc:
        return fail(exc.code, exc.message, as_json)
    except Exception as exc:  # never a traceback to the user
        return fail("internal_error", f"unexpected error: {type(exc).__name__}: {exc}", as_json)


def _write_text(text: str) -> None:
    try:
        sys.stdout.write(text)
    except UnicodeEncodeError:  # a console without Unicode: spell the symbols out
        sys.stdout.write(text.encode("ascii", "backslashreplace").decode("ascii"))


# -----------------------------------------------------------------------------------------
# the readable report
# -----------------------------------------------------------------------------------------
def _num(x: float, digits: int = 7) -> str:
    return f"{x: .{digits}f}"


def _vec(v, digits: int = 7) -> str:
    return "(" + ", ".join(_num(float(x), digits).strip() for x in np.asarray(v).ravel()) + ")"


def _mat(M, indent: str = "    ", digits: int = 8) -> list[str]:
    return [indent + "[" + "  ".join(f"{float(x): .{digits}f}" for x in row) + " ]" for row in np.asarray(M)]


def _epipole_line(name: str, w, affine_xy, pixel_xy) -> str:
    if affine_xy is None:
        return (f"  {name} at infinity, direction (u1, u2) = {_vec(w[1:], 6)}"
                f"   [homogeneous {_vec(w, 6)}]")
    px = f"   pixel ({pixel_xy[0]:.2f}, {pixel_xy[1]:.2f})" if pixel_xy is not None else "   pixel: at infinity"
    return f"  {name} = {_vec(affine_xy, 5)}{px}"


def format_report(sol, source: str) -> str:
    """The human-readable report of a successful solve (the paper's symbols)."""
    lines: list[str] = []
    add = lines.append
    basic = {role: pid for pid, role in zip(sol.ids, sol.roles) if role}
    n_check = int(np.count_nonzero(~sol.residual_used))
    add(f"apdesk solve: {source}")
    add(f"points used: {sol.points_used} (basic points G0={basic['G0']}, G1={basic['G1']}, G2={basic['G2']}, "
        f"G3={basic['G3']}); check points: {n_check}")
    for w in sol.warnings:
        add(f"note: {w}")
    add("")
    add("Correlation matrix Z  (u'^T Z u'' = 0, basic-point affine coordinates, z10 = 1; Eq. 2.1.4)")
    lines += _mat(sol.Z)
    add("Same correlation in pixels F  ([xl, yl, 1] F [xr, yr, 1]^T = 0, |F| = 1)")
    lines += _mat(sol.F, digits=10)
    add("Epipoles (Z^T u'0 = 0, Z u''0 = 0; Eq. 2.1.6)")
    add(_epipole_line("u'0 ", sol.epipole_left, sol.epipole_left_affine, sol.epipole_left_pixel))
    add(_epipole_line("u''0", sol.epipole_right, sol.epipole_right_affine, sol.epipole_right_pixel))
    add("")
    rms_check = f", check points {sol.rms_excluded_px:.3f} px" if sol.rms_excluded_px is not None else ""
    add(f"Epipolar residuals: rms {sol.rms_epipolar_px:.3f} px over the points used{rms_check}")
    if sol.conditioning is not None:
        add(f"Conditioning sigma8/sigma1 of the normalised design matrix: {sol.conditioning:.2e}")
    add(f"    {'id':>10} {'role':>5} {'left px':>9} {'right px':>9}")
    role_of = dict(zip(sol.ids, sol.roles))
    for pid, dl, dr, used in zip(sol.residual_ids, sol.residual_left_px, sol.residual_right_px, sol.residual_used):
        tag = role_of.get(pid) or ("" if used else "check")
        add(f"    {pid:>10} {tag:>5} {dl:9.3f} {dr:9.3f}")
    add("")
    ro = sol.relative_orientation
    how = "chosen by apdesk" if sol.axis_point_chosen else "given"
    add(f"Relative orientation (2.3): axis point y_A = {_vec(sol.axis_point, 6)} ({how})")
    add(f"  mu'  = {_vec(ro.mu_left)}      (mu'0 = 1, mu'1 = mu'2)")
    add(f"  mu'' = {_vec(ro.mu_right)}")
    for name, c in (("y'0 ", getattr(ro, "centre_left", None)), ("y''0", getattr(ro, "centre_right", None))):
        add(f"  centre {name} = {_vec(c)}" if c is not None and np.all(np.isfinite(c)) else
            f"  centre {name} at infinity")
    add("")
    add("Relative model y_bar (2.3.4, projectively distorted)")
    add(f"    {'id':>10} {'y1':>12} {'y2':>12} {'y3':>12} {'residual':>10}")
    for pid, y, r in zip(sol.model_ids, sol.model_y, sol.model_residual):
        add(f"    {pid:>10} {y[0]:12.7f} {y[1]:12.7f} {y[2]:12.7f} {r:10.2e}")
    add("")
    nc = sol.normal_case
    if nc is None or not nc:  # a warning of the solve, not a failure
        add(f"Normal case (3.3): none — {getattr(nc, 'error_message', '') or 'not available'}")
    else:
        add(f"Normal case (method {nc.method}, Eq. 3.3.5-3.3.7): z_N = {nc.z_N:.8f}")
        add(f"  tau'  = {_vec(nc.tau_left, 8)}   tau'' = {_vec(nc.tau_right, 8)}")
        add("  T'  =")
        lines += _mat(nc.T_left, indent="      ")
        add("  T'' =")
        lines += _mat(nc.T_right, indent="      ")
    diag = sol.diagnosis
    if diag is not None:
        summary = getattr(diag, "summary", None) or getattr(diag, "message", None) or ""
        if summary:
            add("")
            add(f"Configuration: {summary}")
    _object_section(sol.object_transform, add)
    return "\n".join(lines) + "\n"


def _object_section(transform, add) -> None:
    """Object coordinates of the model points from the control points (1.5), when there are any."""
    if transform is None:
        return
    add("")
    if not transform:
        add(f"Object coordinates (1.5): none — {transform.error_message}")
        return
    add(f"Object coordinates (1.5): regular 3-D projectivity from {len(transform.control_ids)} control points"
        f" ({transform.method}); rms at control {transform.rms_control:.4g}"
        + (f", at {len(transform.check_ids)} check points {transform.rms_check:.4g}" if transform.check_ids else ""))
    for pid, X in transform.object_xyz.items():
        tag = " control" if pid in transform.control_residuals else (" check" if pid in transform.check_residuals else "")
        add(f"  {pid:>8}  X = {_vec(X, 4)}{tag}")


__all__ = ["register", "run", "format_report", "parse_axis_point", "EXIT_BAD_INPUT"]
