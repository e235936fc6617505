"""The report of a single photograph (Qt-free): the project's ``single_photo`` section oriented step by step.

The 8-parameter transformation film → control plane with its residuals (paper 1.6, Eq. 1.6.5), the
eight-parameter note's intermediate quantities (α′, d, e, h′, α, d′, e′, f′, t, h;
EIGHT-PARAMETER-NOTES.md, from :func:`apdesk.core.eight_parameter.note_quantities`), the approximation,
the collinearity resection ± σ with σ0 and the residual vectors (table and figure). The orientation is
:func:`apdesk.project.single_photo.orient` — the single-photo window's own.
"""

from __future__ import annotations

import html as _html
import math

import numpy as np

from apdesk.project.single_photo import SINGLE_PHOTO_SECTION, SinglePhotoState, orient, residual_drawing
from apdesk.report.document import Heading, Paragraph, Report, Table, number
from apdesk.report.stereo import ReportError


def single_photo_state(project) -> SinglePhotoState | None:
    """The project's single-photograph state (``None`` without a ``single_photo`` section)."""
    section = project.extra_sections.get(SINGLE_PHOTO_SECTION)
    if section is None:
        return None
    try:
        return SinglePhotoState.from_section(section)
    except ValueError as exc:
        raise ReportError("bad_single_photo", f"the project's {SINGLE_PHOTO_SECTION} section: {exc}") from None


def add_single_photo(report: Report, project, state: SinglePhotoState, figures: bool = True) -> None:
    """Append the single-photograph part to ``report``."""
    sol = orient(state)
    usable = state.usable_points()
    report.add(Heading(f"Single photograph ({state.side})", 2, "single-photo"))
    report.add(Paragraph(
        f"Camera: f = {number(state.focal_mm, 4)} mm. Film x right, y up about the principal point [mm]; "
        "M = R3(\u03ba) R2(\u03c6) R1(\u03c9) rotates object into image space; object right-handed, Z up. "
        f"{len(usable)} control points."))
    _interior_orientation(report, state)
    if not sol:
        report.add(Paragraph(f"Not oriented: {_html.escape(sol.error_message)}", "warn"))
    plane = sol.control_plane
    film = _film(state)
    on_plane = plane.mask if plane is not None else np.zeros(len(usable), bool)
    rows = [[p.id, number(p.xy[0], 3), number(p.xy[1], 3), number(f[0], 6), number(f[1], 6),
             *(number(v, 4) for v in p.xyz), "yes" if m else ""] for p, f, m in zip(usable, film, on_plane)]
    report.add(Table(["id", "x [px]", "y [px]", "x [mm]", "y [mm]", "X", "Y", "Z", "plane"], rows,
                     anchor="single-control"))
    if plane is not None:
        report.add(Paragraph(_html.escape(plane.explanation([p.id for p in usable]))))
    fit = sol.fit
    if fit is not None and fit:
        report.add(Heading("The 8 parameters: film \u2192 control plane (1.6.5)", 3))
        c = fit.as_dict()
        report.add(Table(["", "0", "1", "2"], [["a", number(c["a0"]), number(c["a1"]), number(c["a2"])],
                                                ["b", number(c["b0"]), number(c["b1"]), number(c["b2"])],
                                                ["c", "1", number(c["c1"]), number(c["c2"])]],
                         f"rms {fit.rms_plane:.4g} on the plane, {1000 * fit.rms_image:.3f} \u00b5m in the image",
                         anchor="single-eight"))
        ids = [p.id for p, m in zip(usable, on_plane) if m] if plane is not None else [p.id for p in usable]
        rows = [[pid, number(rp[0], 6), number(rp[1], 6), number(1000 * ri[0], 3), number(1000 * ri[1], 3)]
                for pid, rp, ri in zip(ids, fit.residuals_plane, fit.residuals_image)]
        report.add(Table(["id", "dX (plane)", "dY (plane)", "dx [\u00b5m]", "dy [\u00b5m]"], rows,
                         "residuals of the 8-parameter transformation", anchor="single-eight-residuals"))
    if sol.note_quantities:
        report.add(Heading("The eight-parameter note's intermediate quantities", 3))
        rows = [[q.symbol, number(q.display_value, 8), q.display_unit, q.equation, q.meaning]
                for q in sol.note_quantities]
        report.add(Table(["", "value", "unit", "note", "meaning"], rows, anchor="single-note"))
    ap = sol.approximation
    if ap is not None and ap:
        report.add(Heading("Approximation from the 8 parameters and f", 3))
        o, p_, k = (math.degrees(v) for v in ap.parameters[:3])
        report.add(Table(["\u03c9 [\u00b0]", "\u03c6 [\u00b0]", "\u03ba [\u00b0]", "tilt [\u00b0]", "XL", "YL", "ZL"],
                         [[number(o, 6), number(p_, 6), number(k, 6), number(math.degrees(ap.tilt), 6),
                           number(ap.XL, 4), number(ap.YL, 4), number(ap.ZL, 4)]], anchor="single-approximation"))
    res = sol.resection
    if res is not None and res:
        report.add(Heading("Refinement: collinearity resection with all points", 3))
        p, s = res.parameters, res.sigma
        names = ("\u03c9 [\u00b0]", "\u03c6 [\u00b0]", "\u03ba [\u00b0]", "XL", "YL", "ZL")
        rows = [[n, number(math.degrees(v) if i < 3 else v, 6), number(math.degrees(e) if i < 3 else e, 6)]
                for i, (n, v, e) in enumerate(zip(names, p, s))]
        report.add(Table(["", "value", "\u00b1 \u03c3"], rows,
                         f"{res.iterations} iterations; \u03c3<sub>0</sub> = {1000 * res.sigma0:.3f} \u00b5m, rms "
                         f"{1000 * res.rms_image:.3f} \u00b5m", anchor="single-resection"))
        rows = [[q.id, number(1000 * r[0], 3), number(1000 * r[1], 3)] for q, r in zip(usable, res.residuals)]
        report.add(Table(["id", "dx [\u00b5m]", "dy [\u00b5m]"], rows, "residual vectors (observed \u2212 computed, film)",
                         anchor="single-residuals"))
        if figures:
            _residual_figure(report, project, state, sol)


def _film(state: SinglePhotoState) -> np.ndarray:
    """Film coordinates [mm] of the usable control points, as :func:`apdesk.project.single_photo.orient` takes them."""
    from apdesk.core.conventions import film_from_pixels

    usable = state.usable_points()
    px = np.array([p.xy for p in usable], float).reshape(-1, 2)
    fit = state.fiducial_fit()
    if fit:
        return fit.film_from_scanner(px) - np.asarray(state.principal_point_film_mm)
    return film_from_pixels(px, state.pixel_size_mm, state.principal_point_px)


def _interior_orientation(report: Report, state: SinglePhotoState) -> None:
    """Pixel size and principal point, or the fit to the fiducial marks with its residuals [µm]."""
    fit = state.fiducial_fit()
    if fit is None:
        report.add(Paragraph(
            f"Interior orientation: pixel {number(1000 * state.pixel_size_mm, 4)} \u00b5m, principal point "
            f"({number(state.principal_point_px[0], 3)}, {number(state.principal_point_px[1], 3)}) px."))
        return
    report.add(Heading(f"Interior orientation from the fiducial marks ({_html.escape(state.interior)})", 3))
    if not fit:
        report.add(Paragraph(f"not determined: {_html.escape(fit.error_message)}", "warn"))
        return
    sx, sy = fit.pixel_size_um
    x0, y0 = state.principal_point_film_mm
    done = [f for f in state.fiducials if f.complete]
    rows = [[f.id, number(f.xy[0], 3), number(f.xy[1], 3), number(f.film[0], 4), number(f.film[1], 4),
             number(r[0], 3), number(r[1], 3)] for f, r in zip(done, fit.residuals_um)]
    report.add(Table(["id", "x [px]", "y [px]", "x film [mm]", "y film [mm]", "dx [\u00b5m]", "dy [\u00b5m]"], rows,
                     f"{_html.escape(fit.model)} scanner \u2192 film from {len(done)} fiducials: rms "
                     f"{fit.rms_um:.3f} \u00b5m, \u03c3<sub>0</sub> {fit.sigma0_um:.3f} \u00b5m ({fit.dof} dof); pixel "
                     f"{sx:.4f} \u00d7 {sy:.4f} \u00b5m, rotation {fit.rotation_deg:.4f}\u00b0, shear "
                     f"{fit.shear_deg:.4f}\u00b0; principal point x0 = {x0:.4f}, y0 = {y0:.4f} mm",
                     anchor="single-fiducials"))


def _residual_figure(report: Report, project, state, sol) -> None:
    """The photograph (or a blank frame of its size) with the control points and their residual vectors."""
    import cv2

    from apdesk.io.images import load_image
    from apdesk.report.figures import FIGURE_SIDE, png_bytes, rgb8

    path = project.images.get(state.side)
    xy = np.array([p.xy for p in state.usable_points()], float).reshape(-1, 2)
    if path is not None:
        image = rgb8(load_image(path))
    else:
        w, h = (int(math.ceil(v)) + 1 for v in 2 * np.asarray(state.principal_point_px))
        image = np.full((max(h, 2), max(w, 2), 3), 235, np.uint8)
    h, w = image.shape[:2]
    drawing = residual_drawing(state, sol, (w, h))
    s = FIGURE_SIDE / max(w, h)
    canvas = cv2.resize(image, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)

    def at(p):
        return (int(round((p[0] + 0.5) * s - 0.5)), int(round((p[1] + 0.5) * s - 0.5)))

    for a, b in zip(drawing.xy[0::2], drawing.xy[1::2]):
        cv2.arrowedLine(canvas, at(a), at(b), (255, 0, 200), 2, cv2.LINE_AA, tipLength=0.3)
    for p, q in zip(state.usable_points(), xy):
        cv2.circle(canvas, at(q), 4, (20, 120, 255), 2, cv2.LINE_AA)
        cv2.putText(canvas, p.id, (at(q)[0] + 5, at(q)[1] - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 120, 255), 1,
                    cv2.LINE_AA)
    from apdesk.report.document import Figure

    note = drawing.note or "residual vectors"
    report.add(Figure(png_bytes(canvas), f"The {state.side} photograph: control points (blue) and residual vectors "
                                         f"(magenta). {_html.escape(note)}.", f"single_photo_{state.side}",
                      canvas.shape[1] * 2 // 3))


__all__ = ["single_photo_state", "add_single_photo"]
