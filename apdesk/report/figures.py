"""The figures of a stereo report, drawn with OpenCV into PNG bytes (Qt-free).

- both photographs with the measured points (basic points in colour), the epipolar line of each
  point's partner and its residual vector (the offset from that line, exaggerated), and the epipoles
  (drawn where they fall on a canvas around the image, else their direction);
- the normal-case pair as a thumbnail (side by side) and as an anaglyph — made by the export's own
  functions (:func:`apdesk.export.normal_case_pair.normal_case_pair_from_solution`,
  :func:`apdesk.export.resample.preview_image`, :mod:`apdesk.export.anaglyph`);
- a histogram of the epipolar residuals.
"""

from __future__ import annotations

import cv2
import numpy as np

from apdesk.export.anaglyph import anaglyph, side_by_side
from apdesk.export.normal_case_pair import normal_case_pair_from_solution
from apdesk.export.resample import preview_image
from apdesk.io.images import load_image
from apdesk.report.document import Figure

#: Longest side of a figure [px].
FIGURE_SIDE = 900
#: Colours (RGB) of the basic points, the other points, the epipolar lines and the residual vectors.
BASIC_RGB, POINT_RGB, LINE_RGB, RESIDUAL_RGB, EPIPOLE_RGB = (230, 60, 30), (20, 120, 255), (0, 170, 60), \
    (255, 0, 200), (255, 200, 0)


def png_bytes(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def rgb8(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        top = float(img.max()) or 1.0
        img = np.clip(img.astype(float) * (255.0 / top), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    return np.ascontiguousarray(img[..., :3])


def _residual_vectors(sol, by_id, side: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{id: (point px, foot on the epipolar line of its partner px)}`` of every paired point, one image."""
    out = {}
    F = np.asarray(sol.F, float)
    for pid in sol.residual_ids:
        point = by_id.get(pid)
        if point is None or point.left is None or point.right is None:
            continue
        xl, xr = np.r_[point.left, 1.0], np.r_[point.right, 1.0]
        line = F @ xr if side == "left" else F.T @ xl  # xl^T F xr = 0
        p = np.asarray(point.left if side == "left" else point.right, float)
        n = float(np.hypot(line[0], line[1]))
        if not np.all(np.isfinite(p)) or n == 0:
            continue
        d = (line[0] * p[0] + line[1] * p[1] + line[2]) / n
        out[pid] = (np.asarray(p, float), np.asarray(p, float) - d * line[:2] / n)
    return out


def photograph_figure(sol, points, image: np.ndarray, side: str, exaggeration: float | None = None) -> Figure:
    """One photograph with its points, the partners' epipolar lines, the residual vectors and the epipole."""
    rgb = rgb8(image)
    h, w = rgb.shape[:2]
    margin = int(0.25 * max(w, h))
    canvas = np.full((h + 2 * margin, w + 2 * margin, 3), 245, np.uint8)
    canvas[margin:margin + h, margin:margin + w] = rgb
    s = FIGURE_SIDE / max(canvas.shape[:2])
    canvas = cv2.resize(canvas, (round(canvas.shape[1] * s), round(canvas.shape[0] * s)), interpolation=cv2.INTER_AREA)

    def to_canvas(p):
        return (int(round((p[0] + margin + 0.5) * s - 0.5)), int(round((p[1] + margin + 0.5) * s - 0.5)))

    by_id = {p.id: p for p in points}
    vectors = _residual_vectors(sol, by_id, side)
    largest = max((float(np.linalg.norm(a - b)) for a, b in vectors.values()), default=0.0)
    k = exaggeration or (0.04 * max(w, h) / largest if largest > 1e-9 else 1.0)
    F = np.asarray(sol.F, float)
    roles = dict(zip(sol.ids, sol.roles))
    for pid in vectors:
        q = np.r_[by_id[pid].right if side == "left" else by_id[pid].left, 1.0]
        line = F @ q if side == "left" else F.T @ q
        ends = _clip_line(line, -margin, -margin, w + margin, h + margin)
        if ends is not None:
            cv2.line(canvas, to_canvas(ends[0]), to_canvas(ends[1]), LINE_RGB, 1, cv2.LINE_AA)
    for pid, (p, foot) in vectors.items():
        tip = p + k * (foot - p)
        cv2.arrowedLine(canvas, to_canvas(p), to_canvas(tip), RESIDUAL_RGB, 2, cv2.LINE_AA, tipLength=0.3)
        colour = BASIC_RGB if roles.get(pid) else POINT_RGB
        cv2.circle(canvas, to_canvas(p), 4, colour, 2, cv2.LINE_AA)
        cv2.putText(canvas, pid, (to_canvas(p)[0] + 5, to_canvas(p)[1] - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    colour, 1, cv2.LINE_AA)
    epipole = sol.epipole_left_pixel if side == "left" else sol.epipole_right_pixel
    where = "at infinity"
    if epipole is not None and np.all(np.isfinite(epipole)):
        e = np.asarray(epipole, float)
        inside = -margin <= e[0] <= w + margin and -margin <= e[1] <= h + margin
        if inside:
            cv2.drawMarker(canvas, to_canvas(e), EPIPOLE_RGB, cv2.MARKER_CROSS, 24, 3)
            where = f"at ({e[0]:.1f}, {e[1]:.1f}) px, marked \u00d7"
        else:
            _arrow_to(canvas, to_canvas, np.array([(w - 1) / 2.0, (h - 1) / 2.0]), e, margin, w, h,
                      "u'0" if side == "left" else "u''0")
            where = (f"at ({e[0]:.1f}, {e[1]:.1f}) px, outside the figure: the arrow at the border points to it "
                     "(the epipolar lines meet there)")
    prime = "\u2032" if side == "left" else "\u2033"
    caption = (f"{'Left' if side == 'left' else 'Right'} photograph: measured points (basic points red), the "
               f"epipolar lines of their partners (green), residual vectors \u00d7{k:.3g} (magenta); epipole "
               f"u{prime}<sub>0</sub> {where}.")
    return Figure(png_bytes(canvas), caption, f"photograph_{side}", canvas.shape[1] * 2 // 3)


def _arrow_to(canvas, to_canvas, centre: np.ndarray, target: np.ndarray, margin: int, w: int, h: int,
              text: str) -> None:
    """An arrow at the edge of the canvas pointing from the image centre towards ``target`` (a far epipole)."""
    d = target - centre
    half = np.array([w / 2.0 + margin * 0.9, h / 2.0 + margin * 0.9])
    t = float(np.min(half / np.maximum(np.abs(d), 1e-12)))
    tip = centre + t * d
    tail = centre + max(t - 0.12 * max(w, h) / float(np.linalg.norm(d)), 0.0) * d  # 12 % of the image long
    cv2.arrowedLine(canvas, to_canvas(tail), to_canvas(tip), EPIPOLE_RGB, 3, cv2.LINE_AA, tipLength=0.35)
    x, y = to_canvas(tail)
    cv2.putText(canvas, text, (x + 6, y - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (120, 90, 0), 2, cv2.LINE_AA)


def _clip_line(line, x0, y0, x1, y1):
    """The two ends of the line ``a x + b y + c = 0`` inside the box, or None."""
    a, b, c = (float(v) for v in line)
    pts = []
    if abs(b) > 1e-15:
        for x in (x0, x1):
            y = -(a * x + c) / b
            if y0 <= y <= y1:
                pts.append((x, y))
    if abs(a) > 1e-15:
        for y in (y0, y1):
            x = -(b * y + c) / a
            if x0 <= x <= x1:
                pts.append((x, y))
    return (np.array(pts[0]), np.array(pts[-1])) if len(pts) >= 2 else None


def histogram_figure(sol) -> Figure:
    """Histogram of the epipolar residuals (both images, points used and check points)."""
    values = np.r_[sol.residual_left_px, sol.residual_right_px]
    width, height, pad = 640, 280, 40
    img = np.full((height, width, 3), 255, np.uint8)
    top = float(values.max()) if values.size else 0.0
    bins = 12
    edges = np.linspace(0.0, top if top > 0 else 1e-6, bins + 1)
    counts, _ = np.histogram(values, bins=edges)
    bar_w = (width - 2 * pad) / bins
    peak = max(int(counts.max()), 1) if counts.size else 1
    for i, c in enumerate(counts):
        x0 = int(pad + i * bar_w)
        y0 = int(height - pad - (height - 2 * pad) * c / peak)
        cv2.rectangle(img, (x0 + 1, y0), (int(x0 + bar_w) - 1, height - pad), (70, 110, 200), -1)
        if c:
            cv2.putText(img, str(int(c)), (x0 + 3, y0 - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.line(img, (pad, height - pad), (width - pad, height - pad), (0, 0, 0), 1)
    for i in (0, bins // 2, bins):
        x = int(pad + i * bar_w)
        cv2.putText(img, f"{edges[i]:.3g}", (x - 10, height - pad + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                    cv2.LINE_AA)
    cv2.putText(img, "epipolar residual [px]", (width // 2 - 80, height - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (0, 0, 0), 1, cv2.LINE_AA)
    caption = (f"Histogram of the {values.size} epipolar residuals (both images), largest {top:.3g} px, "
               f"rms {sol.rms_epipolar_px:.3g} px over the points used.")
    return Figure(png_bytes(img), caption, "residual_histogram", width)


def normal_case_figures_of(sol, points, left: np.ndarray, right: np.ndarray, method: str) -> list[Figure]:
    """The normal-case pair (thumbnail, side by side) and its anaglyph, by the export's pipeline."""
    size_l, size_r = (left.shape[1], left.shape[0]), (right.shape[1], right.shape[0])
    pair = normal_case_pair_from_solution(sol, points, size_l, size_r, method=method)
    if not pair:
        return []
    thumb_l, _ = preview_image(left, pair.H_left, pair.output_size, max_side=FIGURE_SIDE // 2)
    thumb_r, _ = preview_image(right, pair.H_right, pair.output_size, max_side=FIGURE_SIDE // 2)
    thumb_l, thumb_r = rgb8(thumb_l), rgb8(thumb_r)
    pair_img = side_by_side(thumb_l, thumb_r, gap=8)
    return [Figure(png_bytes(rgb8(pair_img)), f"The normal-case pair (method {method}, as apdesk export --method {method} writes it): "
                   "corresponding points lie on the same row.", f"normal_case_pair_{method}", FIGURE_SIDE * 2 // 3),
            Figure(png_bytes(rgb8(anaglyph(thumb_l, thumb_r))), f"Anaglyph of the normal-case pair (method {method}; "
                   "red left, cyan right).", f"anaglyph_{method}", FIGURE_SIDE // 2)]


def stereo_figures(project, sol, sol_normal) -> list[Figure]:
    """All figures of a stereo report (photographs only when the project names readable images)."""
    figures: list[Figure] = []
    images = {}
    for side in ("left", "right"):
        path = project.images.get(side)
        if path is not None:
            images[side] = load_image(path)
    for side, image in images.items():
        figures.append(photograph_figure(sol, project.points, image, side))
    if len(images) == 2:
        method = sol_normal.normal_case.method if sol_normal.normal_case is not None else "3.3"
        figures += normal_case_figures_of(sol_normal, project.points, images["left"], images["right"], method)
    figures.append(histogram_figure(sol))
    return figures


__all__ = ["stereo_figures", "photograph_figure", "histogram_figure", "normal_case_figures_of", "png_bytes", "rgb8"]
