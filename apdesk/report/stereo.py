"""The report of a stereo project: the paper's section 4, items a–i, for the project's own data (Qt-free).

:func:`stereo_report` solves the project (both normal-case methods when asked) and walks through the
items in the paper's order, each quantity under the paper's symbol and equation number from
:mod:`apdesk.project.labels` (errata cited where the print is wrong), every matrix and table at
:data:`~apdesk.report.document.FULL_DECIMALS` decimals, with the residual tables, the configuration
diagnosis and the figures of :mod:`apdesk.report.figures`.
"""

from __future__ import annotations

import html as _html

import numpy as np

from apdesk import __version__
from apdesk.errors import ApdeskError
from apdesk.project.diagnostics import misclick_check_of_points
from apdesk.project.labels import ITEMS, label
from apdesk.project.section4 import (DISPLAY_OFFSET, DISPLAY_SCALE, fifth_point_from_settings, model_to_object_affine,
                                     normal_case_figures)
from apdesk.project.solve import solve_project
from apdesk.report.document import FULL_DECIMALS, Heading, Matrix, Paragraph, Report, Table, number
from apdesk.report.estimates import compare_estimates, other_estimator

#: The ``--method`` choices of a report.
REPORT_METHODS = ("3.3", "3.2", "both")


class ReportError(ApdeskError):
    """The project cannot be reported (it does not solve, or a choice is not known)."""


def _L(key: str) -> str:
    """Symbol and citation of a quantity, HTML."""
    row = label(key)
    ref = row.reference()
    return f"{row.html}" + (f" <small>{_html.escape(ref)}</small>" if ref else "")


def _note(key: str) -> Paragraph | None:
    row = label(key)
    return Paragraph(f"Errata: {_html.escape(row.note)}", "note") if row.note else None


def _add_notes(report: Report, *keys: str) -> None:
    said = set()
    for key in keys:
        note = _note(key)
        if note is not None and note.html not in said:
            said.add(note.html)
            report.add(note)


def _item(report: Report, letter: str, extra: str = "") -> None:
    report.add(Heading(f"{letter}. {_html.escape(ITEMS[letter])}{extra}", 2, f"item-{letter}"))


def _mu_row(name: str, mu) -> list[str]:
    return [name, number(1.0), *(number(m) for m in np.asarray(mu, float).ravel())]


def _vector_row(name: str, v) -> list[str]:
    return [name, *(number(x) for x in np.asarray(v, float).ravel())] if v is not None else [name, "\u221e", "", ""]


def _solve(project, method: str, estimator: str | None):
    solution = solve_project(project, full_diagnosis=True, method=method, estimator=estimator)
    if not solution:
        raise ReportError(solution.error_code or "solve_failed",
                          f"the project does not solve, nothing to report: {solution.error_message}")
    return solution


def stereo_report(project, method: str = "both", estimator: str | None = None, figures: bool = True,
                  source: str = "") -> Report:
    """The section-4 report of a stereo ``project`` (:class:`apdesk.project.model.Project`).

    Parameters
    ----------
    method : {"3.3", "3.2", "both"}
        The normal case: items f–h (3.2), item i (3.3) or both side by side.
    estimator : {"optimal", "linear"}, optional
        The correlation's estimator (default: the project's setting).
    figures : bool
        Draw the figures (photographs, normal-case pair, histogram); False for text only.
    source : str
        How the project is named in the title (its path).

    Raises
    ------
    ReportError
        When the project does not solve (its code and message) or ``method`` is not known.
    """
    if method not in REPORT_METHODS:
        raise ReportError("bad_arguments", f"--method must be one of {', '.join(REPORT_METHODS)}, got {method!r}")
    main_method = "3.2" if method == "3.2" else "3.3"
    sol = _solve(project, main_method, estimator)
    sol32 = sol if method == "3.2" else (_solve(project, "3.2", estimator) if method == "both" else None)
    sol33 = sol if main_method == "3.3" else None
    estimates = compare_estimates(sol, solve_project(project, full_diagnosis=True, method=main_method,
                                                     estimator=other_estimator(sol)))
    fifth = fifth_point_from_settings(project.settings)
    title = str(project.settings.get("title") or source or "apdesk project")
    report = Report(f"apdesk report: {title}")
    _header(report, project, sol, source, method)
    affine = model_to_object_affine(sol, fifth)
    _item_a(report, project, sol, affine)
    _item_b(report, sol)
    _item_c(report, project, sol, estimates)
    _item_d(report, sol)
    _item_e(report, sol, affine)
    if sol32 is not None:
        _items_f_to_h(report, sol32)
    if sol33 is not None:
        _item_i(report, sol33)
    if sol32 is not None and sol33 is not None:
        _side_by_side(report, sol32.normal_case, sol33.normal_case)
    if figures:
        from apdesk.report.figures import stereo_figures

        report.add(Heading("Figures", 2, "figures"))
        for figure in stereo_figures(project, sol, sol32 or sol):
            report.add(figure)
    return report


def _header(report: Report, project, sol, source: str, method: str) -> None:
    basic = {role: pid for pid, role in zip(sol.ids, sol.roles) if role}
    est = sol.estimate
    report.add(Paragraph(
        f"Project <code>{_html.escape(source)}</code>; apdesk {__version__}. Algebro-projective photogrammetry "
        "after G. Brandst\u00e4tter, <i>Fundamentals of Algebro-Projective Photogrammetry</i> (1996), step by step "
        "as in its section 4 (items a\u2013i), for this project's own measurements. (n.n.n) are the paper's "
        "equations as printed, E.. the entries of its errata (the corrected forms are used; E21: the equations "
        "of subsection 2.4 are printed as (2.3.0)\u2013(2.3.4)). Numbers at full precision "
        f"({FULL_DECIMALS} decimals)."))
    report.add(Paragraph(
        f"Points used: {sol.points_used}; basic points G0 = {basic.get('G0')}, G1 = {basic.get('G1')}, "
        f"G2 = {basic.get('G2')}, G3 = {basic.get('G3')}; check points: "
        f"{int(np.count_nonzero(~sol.residual_used))}. Estimator of Z: "
        f"{_html.escape(getattr(est, 'method', 'linear'))} (both estimates side by side at the end of item c). "
        "Normal case: "
        + {"both": "both methods, 3.2 (items f\u2013h) and 3.3 (item i), side by side",
           "3.2": "method 3.2 (items f\u2013h)", "3.3": "method 3.3 (item i)"}[method] + "."))
    report.add(Paragraph(
        "Conventions: pixels x right, y down, integers at pixel centres. Image points u = (1, u1, u2) in the "
        "affine system of the images of G0, G1, G2; object points y = (1, y1, y2, y3) w.r.t. G0..G3; vectors "
        f"1-first; \u2032 the left image, \u2033 the right one; the correlation u\u2032\u1d40 Z u\u2033 = 0."))


def _item_a(report: Report, project, sol, affine) -> None:
    _item(report, "a")
    control = {p.id: p.object_xyz for p in project.points if p.object_xyz is not None}
    if not control:
        report.add(Paragraph("No point of the project has object coordinates: the spatial model is not known."))
        return
    report.add(Paragraph(f"Cartesian coordinates of the control points and their object affine coordinates "
                         f"{_L('object_affine')} (from M\u0304 \u2192 M of item e, the centres O\u2032, O\u2033 "
                         "included)."))
    rows = []
    y = affine.y if affine is not None else {}
    for pid, xyz in control.items():
        rows.append([pid, *(number(v, 4) for v in xyz), *(number(v) for v in y.get(pid, (None,) * 3))])
    if affine is not None:
        ro = sol.relative_orientation
        for name, c in (("O\u2032", ro.centre_left), ("O\u2033", ro.centre_right)):
            if c is None or not np.all(np.isfinite(c)):
                continue
            h = affine.M @ np.r_[1.0, c]
            rows.append([name, "", "", "", *(number(v) for v in h[1:] / h[0])])
    report.add(Table(["Nr.", "X", "Y", "Z", "y<sub>1</sub>", "y<sub>2</sub>", "y<sub>3</sub>"], rows,
                     anchor="table-a"))
    _add_notes(report, "object_affine")


def _item_b(report: Report, sol) -> None:
    _item(report, "b")
    report.add(Paragraph(f"Measured pixels (x, y) and image affine coordinates {_L('u_left')}, {_L('u_right')}: "
                         "(1, x, y)\u1d40 = A_v (1, u1, u2)\u1d40. The rows O\u2033 (in the left image) and "
                         "O\u2032 (in the right) are the epipoles of item c."))
    report.add(Matrix(_L("A_v_left"), sol.A_v_left, decimals=6, anchor="A_v_left"))
    report.add(Matrix(_L("A_v_right"), sol.A_v_right, decimals=6, anchor="A_v_right"))
    role = {pid: r for pid, r in zip(sol.ids, sol.roles) if r}
    rows = []
    for k, pid in enumerate(sol.ids):
        cells = [pid, role.get(pid, "")]
        for u in (sol.u_left, sol.u_right):
            ok = np.all(np.isfinite(u[k]))
            cells += [number(u[k, 0]), number(u[k, 1])] if ok else ["\u2014", "\u2014"]
        rows.append(cells)
    wl, wr = sol.epipole_left_affine, sol.epipole_right_affine
    rows.append(["O\u2033", "epipole", *((number(wl[0]), number(wl[1])) if wl is not None else ("\u221e", "\u221e")),
                 "", ""])
    rows.append(["O\u2032", "epipole", "", "",
                 *((number(wr[0]), number(wr[1])) if wr is not None else ("\u221e", "\u221e"))])
    report.add(Table(["Nr.", "role", "u\u2032<sub>1</sub>", "u\u2032<sub>2</sub>", "u\u2033<sub>1</sub>",
                      "u\u2033<sub>2</sub>"], rows, anchor="table-b"))
    _add_notes(report, "A_v_left", "u_right")


def _item_c(report: Report, project, sol, estimates=None) -> None:
    from apdesk.core.epipoles import epipoles_closed_form

    _item(report, "c", f" (all {sol.points_used} points of the solve)")
    report.add(Matrix(_L("Z"), sol.Z, f"u\u2032\u1d40 Z u\u2033 = 0 (2.1.3), z<sub>10</sub> = 1", anchor="Z"))
    report.add(Paragraph(f"{_L('det_Z')} = {number(np.linalg.det(sol.Z))}"))
    report.add(Matrix(_L("F"), sol.F, "pixels, |F| = 1", decimals=12, anchor="F"))
    report.add(Heading("Epipoles", 3))
    rows = []
    for key, w, a, px in (("epipole_left", sol.epipole_left, sol.epipole_left_affine, sol.epipole_left_pixel),
                          ("epipole_right", sol.epipole_right, sol.epipole_right_affine, sol.epipole_right_pixel)):
        rows.append([label(key).text, *(number(v) for v in (a if a is not None else (np.inf, np.inf))),
                     *(number(v, 3) for v in (px if px is not None else (np.inf, np.inf))),
                     "(" + ", ".join(number(v, 8) for v in w) + ")"])
    report.add(Table(["", "u<sub>01</sub>", "u<sub>02</sub>", "x [px]", "y [px]", "homogeneous"], rows,
                     f"{_L('epipole_left')}, {_L('epipole_right')}: null vectors of Z by SVD", anchor="epipoles"))
    left, right = epipoles_closed_form(sol.Z)
    if left is not None and right is not None:
        report.add(Paragraph(f"Closed forms (2.2.6)/(2.2.7), signs corrected (E18/E19): u\u2032<sub>0</sub> = "
                             f"({number(left[0])}, {number(left[1])}), u\u2033<sub>0</sub> = ({number(right[0])}, "
                             f"{number(right[1])})."))
    _add_notes(report, "epipole_left", "epipole_right")
    _residuals(report, project, sol)
    if estimates is not None:
        _both_estimates(report, estimates)


def _both_estimates(report: Report, estimates) -> None:
    """The optimal and the linear estimate side by side (:mod:`apdesk.report.estimates`): σ₀, rms, Z, F and
    each point's epipolar residual under each; the one items d–i follow marked "used"."""
    report.add(Heading("Both estimates of the correlation: optimal and linear", 3, "estimates"))
    shown = [e for e in estimates.estimates if e]
    described = []
    for e in estimates.estimates:
        state = "used in items d\u2013i" if e.used else ("for comparison" if e else
                                                         f"not available: {_html.escape(e.error_message)}")
        described.append(f"<b>{e.method}</b> ({state}): {_html.escape(e.description)}")
    report.add(Paragraph("<br>".join(described)))
    if not shown:
        return
    name = [f"{e.method}{' (used)' if e.used else ''}" for e in shown]
    def px(v) -> str:
        return number(v, 4) if v is not None else "\u2014"

    rows = [["\u03c3\u2080 [px]", *(px(e.sigma0_px) for e in shown)],
            ["degrees of freedom", *(str(e.dof) for e in shown)],
            ["rms, points used [px]", *(px(e.rms_px) for e in shown)]]
    if any(e.rms_check_px is not None for e in shown):
        rows.append(["rms, check points [px]", *(px(e.rms_check_px) for e in shown)])
    rows.append(["iterations", *(f"{e.iterations}{'' if e.converged else ' (not converged)'}" for e in shown)])
    report.add(Table(["", *name], rows, "the a-posteriori standard deviation of a measured coordinate and the "
                     "epipolar residuals of each estimate", anchor="estimates-table"))
    for e in shown:
        report.add(Matrix(f"Z ({e.method})", e.Z, "z<sub>10</sub> = 1", anchor=f"Z_{e.method}"))
    for e in shown:
        report.add(Matrix(f"F ({e.method})", e.F, "pixels, |F| = 1", decimals=12, anchor=f"F_{e.method}"))
    header = ["Nr.", "role"]
    for e in shown:
        header += [f"{e.method} left [px]", f"{e.method} right [px]"]
    rows = []
    for k, pid in enumerate(estimates.ids):
        cells = [pid, estimates.roles.get(pid, "")]
        for e in shown:
            cells += [number(e.residual_left_px[k], 4), number(e.residual_right_px[k], 4)]
        rows.append(cells + ["used" if estimates.used[k] else "check"])
    report.add(Table(header + ["in Z"], rows, f"{_L('epipolar_residual')} under each estimate",
                     anchor="residuals-both"))


def _residuals(report: Report, project, sol) -> None:
    report.add(Heading("Epipolar residuals and the configuration", 3))
    est = sol.estimate
    text = (f"{_L('epipolar_residual')}: rms {number(sol.rms_epipolar_px, 4)} px over the points used"
            + (f", {number(sol.rms_excluded_px, 4)} px at the check points" if sol.rms_excluded_px is not None else ""))
    if est is not None:
        sigma0 = f"{number(est.sigma0_px, 4)} px" if est.sigma0_px is not None else "unknown (no redundancy)"
        text += f"; \u03c3<sub>0</sub> = {sigma0}, {est.dof} degrees of freedom"
    report.add(Paragraph(text + "."))
    role = {pid: r for pid, r in zip(sol.ids, sol.roles) if r}
    rows = [[pid, role.get(pid, ""), number(dl, 4), number(dr, 4), "used" if used else "check"]
            for pid, dl, dr, used in zip(sol.residual_ids, sol.residual_left_px, sol.residual_right_px,
                                         sol.residual_used)]
    report.add(Table(["Nr.", "role", "left [px]", "right [px]", "in Z"], rows, anchor="residuals"))
    diag = sol.diagnosis
    lines = [f"{_L('conditioning')} = {sol.conditioning:.3e}" if sol.conditioning is not None else ""]
    for issue in getattr(diag, "issues", None) or []:
        lines.append(f"{_html.escape(issue.severity)}: {_html.escape(issue.message)}")
    for w in sol.warnings:
        if not any(w in line for line in lines):
            lines.append(_html.escape(w))
    check = misclick_check_of_points(project.points, sol)
    if check.status == "ok":
        lines.append("mis-click check: " + ("no suspicious point" if not check.suspicious else
                     "suspicious " + ", ".join(_html.escape(p.id) for p in check.suspicious))
                     + f" (studentised residual limit {check.limit:.2f})")
    else:
        lines.append(f"mis-click check: {_html.escape(check.reason or 'not checked')}")
    verdict = "regular" if not getattr(diag, "issues", None) else "see below"
    report.add(Paragraph(f"Configuration diagnosis ({verdict}):<br>" + "<br>".join(x for x in lines if x)))


def _item_d(report: Report, sol) -> None:
    ro = sol.relative_orientation
    _item(report, "d")
    how = "chosen by apdesk" if sol.axis_point_chosen else "given in the project"
    report.add(Paragraph(f"{_L('axis_point')} = ({', '.join(number(v) for v in sol.axis_point)}) ({how})."))
    rows = [_mu_row(label("mu_left").text, ro.mu_left), _vector_row(label("centre_left").text, ro.centre_left),
            _mu_row(label("mu_right").text, ro.mu_right), _vector_row(label("centre_right").text, ro.centre_right)]
    for r in rows[1::2]:
        r.insert(1, "")
    report.add(Table(["", "0", "1", "2", "3"], rows,
                     f"{_L('mu_left')}, {_L('centre_left')}, {_L('mu_right')}, {_L('centre_right')}",
                     anchor="item-d-table"))
    _add_notes(report, "mu_left", "mu_right", "centre_left")


def _item_e(report: Report, sol, affine) -> None:
    _item(report, "e")
    role = {pid: r for pid, r in zip(sol.ids, sol.roles) if r}
    header = ["Nr.", "role", "\u0233<sub>1</sub>", "\u0233<sub>2</sub>", "\u0233<sub>3</sub>", "r"]
    if affine is not None:
        header += ["y<sub>1</sub>", "y<sub>2</sub>", "y<sub>3</sub>"]
    rows = []
    for pid, yb, r in zip(sol.model_ids, sol.model_y, sol.model_residual):
        row = [pid, role.get(pid, ""), *(number(v) for v in yb), f"{float(r):.1e}"]
        if affine is not None:
            y = affine.y.get(pid)
            row += [number(v) for v in y] if y is not None else ["\u221e"] * 3
        rows.append(row)
    report.add(Table(header, rows, f"relative model {_L('model')}, residual {_L('model_residual')}"
                     + ("; right: Transformation M\u0304 \u2192 M" if affine is not None else ""), anchor="table-e"))
    if affine is not None:
        scaled = (f"scaled so that the fifth point {_html.escape(affine.fifth)} has weight 1"
                  if affine.fifth is not None else "not scaled (no fifth point)")
        report.add(Matrix(_L("model_to_object_affine"), affine.M,
                          f"(1, y) \u221d M (1, \u0233); it fixes the basic points; {scaled} (the paper: "
                          "basic points 1-4-5-2, fifth point 13; a project's settings.fifth_point)", 9,
                          anchor="M"))
    _add_notes(report, "model")
    ot = sol.object_transform
    if ot is not None and ot:
        report.add(Paragraph(f"Object coordinates {_L('object')}: regular 3-D projectivity from "
                             f"{len(ot.control_ids)} control points ({_html.escape(ot.method)}), rms "
                             f"{ot.rms_control:.3g} at control"
                             + (f", {ot.rms_check:.3g} at {len(ot.check_ids)} check points" if ot.check_ids else "")
                             + " (object units)."))


def _uN_table(sol, nc, with_zN: bool) -> tuple[list[str], list[list[str]], object]:
    fig = normal_case_figures(sol, nc)
    header = ["Nr.", "u\u2032<sub>N1</sub>", "u\u2032<sub>N2</sub>", "u\u2033<sub>N1</sub>", "u\u2033<sub>N2</sub>"]
    if with_zN:
        header.append("z<sub>N</sub>")
    rows = []
    for k, pid in enumerate(fig.ids):
        if not fig.finite[k]:
            rows.append([pid, *["\u221e"] * (len(header) - 1)])
            continue
        (a1, a2), (b1, b2) = fig.uN_left[k], fig.uN_right[k]
        row = [pid, *(number(v) for v in (a1, a2, b1, b2))]
        if with_zN:
            row.append(number(-(a1 - b1) / (a2 - b2)) if abs(a2 - b2) > 1e-3 else "")
        rows.append(row)
    return header, rows, fig


def _items_f_to_h(report: Report, sol) -> None:
    from apdesk.core.projective import M_star_from_mu
    from apdesk.core.relative_orientation import RelativeOrientation, intersect

    nc = sol.normal_case
    _item(report, "f")
    if nc is None or not nc:
        report.add(Paragraph(f"none: {_html.escape(getattr(nc, 'error_message', '') or 'not available')}", "warn"))
        return
    rows = [["u\u2032N31, u\u2032N32", number(nc.uN3_left[0]), number(nc.uN3_left[1]), "",
             label("uN3_left").reference()],
            ["y\u20320", *(number(v) for v in nc.centre_left), "centre of P\u2032_N = P\u2032"],
            ["\u03bc\u2032N", *(number(v) for v in nc.mu_N), label("mu_N_left").reference()],
            ["w\u203201, w\u203202", number(nc.w_left[1]), number(nc.w_left[2]), "",
             label("w_left").reference()],
            ["z_N", number(nc.z_N), "", "", label("z_N_32").reference()],
            ["u\u2033N31, u\u2033N32", number(nc.uN3_right[0]), number(nc.uN3_right[1]), "",
             label("uN3_right").reference()],
            ["y\u20330", *(number(v) for v in nc.centre_right), "centre of P\u2033_N = P\u2033"]]
    if nc.mu_N_right is not None:
        rows.append(["\u03bc\u2033N", *(number(v) for v in nc.mu_N_right), label("mu_N_right").reference()])
    report.add(_symbol_table(rows, "item-f"))
    _add_notes(report, "w_left", "uN3_right", "mu_N_right")

    _item(report, "g")
    report.add(Matrix(_L("T_left"), nc.T_left, anchor="T_left_32"))
    report.add(Matrix(_L("T_right"), nc.T_right, anchor="T_right_32"))
    header, rows, fig = _uN_table(sol, nc, with_zN=False)
    report.add(Table(header, rows, f"{_L('u_N')} of the normal case 3.2", anchor="table-g"))
    report.add(Matrix(_L("Z_N"), nc.Z_N, "control: the correlation of the normal-case images", anchor="Z_N_32"))

    _item(report, "h")
    mu_right = nc.mu_N_right if nc.mu_N_right is not None else nc.mu_N
    normal = RelativeOrientation(mu_left=nc.mu_N, mu_right=mu_right, centre_left=nc.centre_left,
                                 centre_right=nc.centre_right, M_star_left=M_star_from_mu(nc.mu_N, nc.uN3_left),
                                 M_star_right=M_star_from_mu(mu_right, nc.uN3_right), axis_point=sol.axis_point,
                                 u3_left=nc.uN3_left, u3_right=nc.uN3_right)
    finite = fig.finite
    y_normal, _ = intersect(normal, fig.uN_left[finite], fig.uN_right[finite])
    ids = [pid for pid, f in zip(fig.ids, finite) if f]
    index = {pid: k for k, pid in enumerate(sol.model_ids)}
    direct = np.array([sol.model_y[index[p]] for p in ids])
    rows = [[pid, *(number(v) for v in y)] for pid, y in zip(ids, y_normal)]
    report.add(Table(["Nr.", "\u0233<sub>1</sub>", "\u0233<sub>2</sub>", "\u0233<sub>3</sub>"], rows,
                     f"{_L('model_normal_case')}: the relative model from the normal case of 3.2", anchor="table-h"))
    report.add(Paragraph(f"Largest difference to the direct model of item e: "
                         f"{float(np.abs(y_normal - direct).max()):.1e} \u2014 the projectively distorted "
                         "coordinates are those of the direct reconstruction."))


def _symbol_table(rows: list[list[str]], anchor: str) -> Table:
    """Rows ``[symbol text, values..., citation]`` as a table."""
    return Table(["", "", "", "", ""], rows, anchor=anchor)


def _item_i(report: Report, sol) -> None:
    nc = sol.normal_case
    _item(report, "i")
    if nc is None or not nc:
        report.add(Paragraph(f"none: {_html.escape(getattr(nc, 'error_message', '') or 'not available')}", "warn"))
        return
    (t1l, t2l), (t1r, t2r) = nc.tau_left, nc.tau_right
    report.add(Paragraph(f"From Z of item c: {_L('z_N')} = {number(nc.z_N)}; {_L('tau_33')}: "
                         f"\u03c4\u2032<sub>1</sub> = {number(t1l)}, \u03c4\u2032<sub>2</sub> = {number(t2l)}, "
                         f"\u03c4\u2033<sub>1</sub> = {number(t1r)}, \u03c4\u2033<sub>2</sub> = {number(t2r)}."))
    report.add(Matrix(_L("T_left"), nc.T_left, label("T_33").reference(), anchor="T_left_33"))
    report.add(Matrix(_L("T_right"), nc.T_right, label("T_33").reference(), anchor="T_right_33"))
    _add_notes(report, "tau_33")
    model = nc.model
    if model is not None and model:
        rows = [_vector_row("\u03bc\u2032N", model.mu_left), _vector_row("y\u20320", model.centre_left),
                _vector_row("\u03bc\u2033N", model.mu_right), _vector_row("y\u20330", model.centre_right)]
        report.add(Table(["", "1", "2", "3"], rows, f"{_L('normal_case_bundles')}, same y_A as item d",
                         anchor="item-i-bundles"))
        _add_notes(report, "normal_case_bundles")
    header, rows, fig = _uN_table(sol, nc, with_zN=True)
    report.add(Table(header, rows, f"{_L('u_N')} of the normal case 3.3 and the per-point z<sub>N</sub>",
                     anchor="table-i"))
    _add_notes(report, "z_N")
    table = fig.table
    shown = iter(range(len(table.parallax)))
    rows = []
    for k, pid in enumerate(fig.ids):
        if not fig.finite[k]:
            rows.append([pid, *["\u221e"] * 5])
            continue
        j = next(shown)
        rows.append([pid, *(number(v, 3) for v in (*table.X_left[j], *table.X_right[j], table.parallax[j]))])
    report.add(Table(["Nr.", "X\u2032<sub>1</sub>", "X\u2032<sub>2</sub>", "X\u2033<sub>1</sub>",
                      "X\u2033<sub>2</sub>", "d"], rows,
                     f"{_L('display')}: X = {DISPLAY_OFFSET:g} + {DISPLAY_SCALE:g} x, X\u2033<sub>2</sub> shifted by "
                     f"{number(table.shift, 4)} for zero mean parallax", anchor="table-display"))
    _add_notes(report, "display")
    report.add(Matrix(_L("A_left"), fig.A_left, decimals=8, anchor="A_left"))
    report.add(Matrix(_L("A_right"), fig.A_right, decimals=8, anchor="A_right"))
    _add_notes(report, "A_right")


def _side_by_side(report: Report, first, second) -> None:
    from apdesk.core.normal_case import normal_plane_projectivity

    report.add(Heading("The two normal cases side by side (3.2 and 3.3)", 2, "side-by-side"))
    if not first or not second:
        report.add(Paragraph("one of the two normal cases is not available", "warn"))
        return
    rows = [["z_N", number(first.z_N), number(second.z_N)]]
    for name, a, b in (("\u03c4\u20321", first.tau_left[0], second.tau_left[0]),
                       ("\u03c4\u20322", first.tau_left[1], second.tau_left[1]),
                       ("\u03c4\u20331", first.tau_right[0], second.tau_right[0]),
                       ("\u03c4\u20332", first.tau_right[1], second.tau_right[1])):
        rows.append([name, number(a), number(b)])
    report.add(Table(["", "3.2 (items f, g)", "3.3 (item i)"], rows, anchor="side-by-side-table"))
    H, mismatch = normal_plane_projectivity(first, second)
    report.add(Matrix(_L("normal_plane_projectivity"), H,
                      f"T<sub>3.3</sub> = H T<sub>3.2</sub> for both images (mismatch {mismatch:.1e})", 8,
                      anchor="H"))
    _add_notes(report, "normal_plane_projectivity")


__all__ = ["stereo_report", "ReportError", "REPORT_METHODS"]
