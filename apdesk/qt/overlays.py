"""Graphics items drawn over a photograph: point markers, epipolar lines, epipoles.

All items live in the pane's ViewBox, whose coordinates are pixel coordinates
(x right, y down, integer = pixel centre). Markers are painted in *device* space,
so they keep their size at every zoom; their centre is the point's exact sub-pixel
position.

Signals
-------
None: the items are passive; :class:`apdesk.qt.image_pane.ImagePane` owns the
interaction and asks :meth:`MarkerLayer.hit_test` which marker is under the mouse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetricsF, QPainter, QPainterPath, QPen

#: Colours of the measuring overlays (also used by the pixel-probe tests).
COLORS = {
    "tie": QColor("#35d0ff"),
    "basic": QColor("#ffb020"),
    "check": QColor("#ff5ad9"),
    "pending": QColor("#5dff6a"),
    "predicted": QColor("#5dff6a"),
    "selected": QColor("#fff23a"),
    "flagged": QColor("#ff4040"),
    "epipole": QColor("#ffffff"),
    "line_hover": QColor("#ffe400"),
    "line_selected": QColor("#ff6a3d"),
    "line_pending": QColor("#5dff6a"),
    "line_all": QColor(120, 200, 255, 150),
}

#: Radius (device px) within which a click picks a marker.
PICK_RADIUS = 9.0


@dataclass(frozen=True)
class Marker:
    """One marker to draw.

    ``kind`` is ``"tie"``, ``"basic"``, ``"check"``, ``"pending"``, ``"predicted"``
    or ``"epipole"``; ``point_id`` is ``None`` for markers that are not points.
    """

    x: float
    y: float
    kind: str
    label: str = ""
    point_id: str | None = None
    selected: bool = False
    flagged: bool = False


def clip_line_to_rect(line: tuple[float, float, float], rect: tuple[float, float, float, float]):
    """Segment of the line ``a x + b y + c = 0`` inside an axis-aligned box.

    Parameters
    ----------
    line : (a, b, c)
        Line coefficients (any scale).
    rect : (x_min, y_min, x_max, y_max)

    Returns
    -------
    ((x0, y0), (x1, y1)) or None
        The two end points on the box boundary, ``None`` when the line misses the box
        or the coefficients are degenerate / not finite.
    """
    a, b, c = (float(v) for v in line)
    x_min, y_min, x_max, y_max = rect
    if not all(math.isfinite(v) for v in (a, b, c)) or (a == 0.0 and b == 0.0):
        return None
    points: list[tuple[float, float]] = []
    if b != 0.0:
        for x in (x_min, x_max):
            y = -(a * x + c) / b
            if y_min <= y <= y_max:
                points.append((x, y))
    if a != 0.0:
        for y in (y_min, y_max):
            x = -(b * y + c) / a
            if x_min <= x <= x_max:
                points.append((x, y))
    if len(points) < 2:
        return None
    # the two points farthest apart (corners can appear twice)
    best, best_d = None, -1.0
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            d = (points[i][0] - points[j][0]) ** 2 + (points[i][1] - points[j][1]) ** 2
            if d > best_d:
                best, best_d = (points[i], points[j]), d
    return best


def predict_partner(xy: tuple[float, float], pairs_from: np.ndarray, pairs_to: np.ndarray,
                    line: tuple[float, float, float] | None = None) -> tuple[float, float] | None:
    """Predicted position of a point's partner in the other image.

    A locally weighted affine map fitted to the measured pairs (weights fall off with
    the distance from ``xy``) gives a first guess; when the epipolar ``line`` is known
    the guess is moved perpendicularly onto it.

    Parameters
    ----------
    xy : (x, y)
        The point in the first image [px].
    pairs_from, pairs_to : ndarray (N, 2)
        Measured pairs, first image → other image [px].
    line : (a, b, c) with a² + b² = 1, optional
        The epipolar line of ``xy`` in the other image.

    Returns
    -------
    (x, y) or None
        ``None`` with fewer than 3 pairs (and no usable line).
    """
    p = np.asarray(pairs_from, dtype=float).reshape(-1, 2)
    q = np.asarray(pairs_to, dtype=float).reshape(-1, 2)
    guess = None
    if len(p) >= 3:
        d2 = np.sum((p - np.asarray(xy, dtype=float)) ** 2, axis=1)
        spread = float(np.ptp(p, axis=0).max()) or 1.0
        w = 1.0 / (d2 + (0.25 * spread) ** 2)
        design = np.column_stack([p, np.ones(len(p))]) * np.sqrt(w)[:, None]
        target = q * np.sqrt(w)[:, None]
        coeffs, _, rank, _ = np.linalg.lstsq(design, target, rcond=None)
        if rank == 3:
            guess = np.array([xy[0], xy[1], 1.0]) @ coeffs
    if guess is None or not np.all(np.isfinite(guess)):
        return None
    if line is not None and all(math.isfinite(v) for v in line):
        a, b, c = line
        n2 = a * a + b * b
        if n2 > 0:
            dist = (a * guess[0] + b * guess[1] + c) / n2
            guess = guess - dist * np.array([a, b])
    return (float(guess[0]), float(guess[1]))


class MarkerLayer(pg.GraphicsObject):
    """All point markers of one pane, painted in device space in one pass.

    A tie point is a cross with an open centre (the exact position stays visible), a
    basic point a square with a cross, a check point a diamond; the selected point
    gets a ring and a bold label; a flagged point (large residual) a bold white label on red.
    """

    def __init__(self) -> None:
        super().__init__()
        self._markers: list[Marker] = []
        self._xy = np.zeros((0, 2))
        self._font = QFont()
        self._font.setPointSizeF(8.0)
        self._font_bold = QFont(self._font)
        self._font_bold.setBold(True)
        self._label_key: tuple | None = None
        self._metrics = {False: QFontMetricsF(self._font), True: QFontMetricsF(self._font_bold)}
        self._label_sizes: dict[tuple[str, bool], tuple[float, float]] = {}
        self._label_boxes: dict[int, QRectF] = {}
        self.setZValue(20)

    def set_markers(self, markers: list[Marker]) -> None:
        self._markers = list(markers)
        self._xy = np.array([[m.x, m.y] for m in markers], dtype=float).reshape(-1, 2)
        self._label_key = None  # placements are recomputed at the next paint
        self.update()

    def markers(self) -> list[Marker]:
        return list(self._markers)

    def boundingRect(self) -> QRectF:  # Qt override
        # Device-space drawing: cover everything the view can show.
        return QRectF(-1.0e7, -1.0e7, 2.0e7, 2.0e7)

    def hit_test(self, scene_pos: QPointF, radius: float = PICK_RADIUS) -> str | None:
        """Id of the point marker nearest to ``scene_pos`` within ``radius`` device px."""
        if not len(self._xy):
            return None
        t = self.sceneTransform()
        sx = t.m11() * self._xy[:, 0] + t.m21() * self._xy[:, 1] + t.dx()
        sy = t.m12() * self._xy[:, 0] + t.m22() * self._xy[:, 1] + t.dy()
        d2 = (sx - scene_pos.x()) ** 2 + (sy - scene_pos.y()) ** 2
        best = None
        for i in np.argsort(d2):
            if d2[i] > radius * radius:
                break
            if self._markers[i].point_id is not None:
                best = self._markers[i].point_id
                break
        return best

    def paint(self, painter: QPainter, option, widget=None) -> None:  # Qt override
        if not self._markers:
            return
        transform = painter.transform()
        device = painter.viewport() if widget is None else widget.rect()
        limit = QRectF(device).adjusted(-40, -40, 40, 40)
        painter.save()
        painter.resetTransform()
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        halo = QPen(QColor(0, 0, 0, 160), 3.8)
        halo.setCapStyle(Qt.PenCapStyle.FlatCap)
        key = (transform.m11(), transform.m12(), transform.m21(), transform.m22(), transform.dx(),
               transform.dy(), device.width(), device.height())
        if key != self._label_key:  # zoom, pan or new markers; a hover repaint reuses the placement
            self._label_boxes = self._place_labels(transform, QRectF(device), limit)
            self._label_key = key
        for k, m in enumerate(self._markers):
            c = transform.map(QPointF(m.x, m.y))
            if not limit.contains(c):
                continue
            color = COLORS.get(m.kind, COLORS["tie"])
            pen = QPen(color, 2.2 if m.selected else 1.7)
            pen.setCapStyle(Qt.PenCapStyle.FlatCap)
            path = self._shape(m.kind, c, large=m.selected)
            painter.setBrush(Qt.BrushStyle.NoBrush)
            painter.setPen(halo)
            painter.drawPath(path)
            if m.kind == "predicted":
                pen.setStyle(Qt.PenStyle.DashLine)
            painter.setPen(pen)
            painter.drawPath(path)
            if m.selected:
                ring = QPen(COLORS["selected"], 2.0)
                painter.setPen(ring)
                painter.drawEllipse(c, 13.0, 13.0)
            box = self._label_boxes.get(k)
            if m.label and box is not None:
                self._draw_label(painter, m, box)
        painter.restore()

    @staticmethod
    def _shape(kind: str, c: QPointF, large: bool) -> QPainterPath:
        path = QPainterPath()
        r_out, r_in = (9.0, 3.0) if large else (7.5, 2.5)
        x, y = c.x(), c.y()
        # open cross: the exact position stays visible
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            path.moveTo(x + dx * r_in, y + dy * r_in)
            path.lineTo(x + dx * r_out, y + dy * r_out)
        if kind == "basic":
            path.addRect(QRectF(x - r_out + 1.5, y - r_out + 1.5, 2 * r_out - 3, 2 * r_out - 3))
        elif kind == "check":
            s = r_out
            path.moveTo(x, y - s)
            path.lineTo(x + s, y)
            path.lineTo(x, y + s)
            path.lineTo(x - s, y)
            path.closeSubpath()
        elif kind in ("pending", "predicted", "epipole"):
            path.addEllipse(c, r_out, r_out)
        return path

    def _font_of(self, m: Marker) -> QFont:
        return self._font_bold if (m.selected or m.flagged) else self._font

    def _label_size(self, m: Marker) -> tuple[float, float]:
        """Width and height (device px) of a marker's label box, memoised per text and font."""
        bold = m.selected or m.flagged
        key = (m.label, bold)
        size = self._label_sizes.get(key)
        if size is None:
            text = self._metrics[bold].boundingRect(m.label)
            size = self._label_sizes[key] = (text.width() + 5, text.height() + 2)
        return size

    def _place_labels(self, transform, bounds: QRectF, limit: QRectF) -> dict[int, QRectF]:
        """Label boxes (device px) of the visible markers, placed so that they do not overlap.

        Greedy, most important first (selected, flagged, basic, the rest): each label takes
        the first free spot of up-right, up-left, down-right, down-left of its marker that
        lies inside the view (up-right when none is free). A grid of 64 px cells keeps the
        overlap test short; the result is cached until the zoom, pan or markers change.
        """
        rank = {"basic": 2, "pending": 1, "predicted": 1}
        order = sorted((k for k, m in enumerate(self._markers) if m.label),
                       key=lambda k: (not self._markers[k].selected, not self._markers[k].flagged,
                                      -rank.get(self._markers[k].kind, 0), k))
        cell = 64.0
        grid: dict[tuple[int, int], list[tuple[float, float, float, float]]] = {}
        placed: dict[int, QRectF] = {}
        left, top, right, bottom = bounds.left(), bounds.top(), bounds.right(), bounds.bottom()
        lx0, ly0, lx1, ly1 = limit.left(), limit.top(), limit.right(), limit.bottom()
        # plain float boxes (x0, y0, x1, y1): a few thousand overlap tests stay well under a millisecond
        for k in order:
            m = self._markers[k]
            c = transform.map(QPointF(m.x, m.y))
            cx, cy = c.x(), c.y()
            if not (lx0 <= cx <= lx1 and ly0 <= cy <= ly1):
                continue
            w, h = self._label_size(m)
            up, down = cy - 6.0 - h, cy + 7.0
            candidates = [(cx + 8.0, up), (cx - 8.0 - w, up), (cx + 8.0, down), (cx - 8.0 - w, down)]
            boxes = [(x0, y0, x0 + w, y0 + h) for x0, y0 in candidates]
            inside = [b for b in boxes if b[0] >= left and b[1] >= top and b[2] <= right and b[3] <= bottom]
            inside = inside or boxes[:1]
            chosen = inside[0]
            for box in inside:
                keys = [(gx, gy) for gx in range(int(box[0] // cell), int(box[2] // cell) + 1)
                        for gy in range(int(box[1] // cell), int(box[3] // cell) + 1)]
                if not any(o[0] < box[2] and box[0] < o[2] and o[1] < box[3] and box[1] < o[3]
                           for g in keys for o in grid.get(g, ())):
                    chosen = box
                    break
            for gx in range(int(chosen[0] // cell), int(chosen[2] // cell) + 1):
                for gy in range(int(chosen[1] // cell), int(chosen[3] // cell) + 1):
                    grid.setdefault((gx, gy), []).append(chosen)
            placed[k] = QRectF(chosen[0], chosen[1], w, h)
        return placed

    def _draw_label(self, painter: QPainter, m: Marker, box: QRectF) -> None:
        """One label in its box; a flagged point's is white on the flag colour, so a mis-click stands out."""
        font = self._font_of(m)
        painter.setFont(font)
        text = QFontMetricsF(font).boundingRect(m.label)
        painter.setPen(Qt.PenStyle.NoPen)
        painter.setBrush(QBrush(QColor(COLORS["flagged"]).darker(115) if m.flagged else QColor(0, 0, 0, 150)))
        painter.drawRoundedRect(box, 3, 3)
        color = QColor("#ffffff") if m.flagged else (COLORS["selected"] if m.selected else QColor("#f2f2f2"))
        painter.setPen(color)
        painter.drawText(QPointF(box.left() + 2, box.top() + 1 - text.top()), m.label)


def line_pen(kind: str, width: float = 1.5) -> QPen:
    """Cosmetic pen for an epipolar line of the given kind (see :data:`COLORS`)."""
    pen = pg.mkPen(COLORS[kind], width=width)
    pen.setCosmetic(True)
    return pen


class EpipolarLineItem(pg.PlotCurveItem):
    """One pre-allocated epipolar line; :meth:`set_line` only updates its end points."""

    def __init__(self, kind: str, width: float = 1.5, z: float = 10.0) -> None:
        super().__init__(pen=line_pen(kind, width), antialias=False)
        self.setZValue(z)
        self.line: tuple[float, float, float] | None = None
        self.setVisible(False)

    def set_line(self, line: tuple[float, float, float] | None,
                 rect: tuple[float, float, float, float]) -> None:
        """Show the line ``a x + b y + c = 0`` clipped to ``rect`` (or hide with ``None``)."""
        segment = clip_line_to_rect(line, rect) if line is not None else None
        self.line = line if segment is not None else None
        if segment is None:
            self.setVisible(False)
            return
        (x0, y0), (x1, y1) = segment
        self.setData(x=np.array([x0, x1]), y=np.array([y0, y1]))
        self.setVisible(True)


class EpipolarLineSet(pg.PlotCurveItem):
    """Many epipolar lines in one item (``connect="pairs"``) for "show all lines"."""

    def __init__(self) -> None:
        super().__init__(pen=line_pen("line_all", 1.0), antialias=False, connect="pairs")
        self.setZValue(5)
        self.setVisible(False)

    def set_lines(self, lines: list[tuple[float, float, float]],
                  rect: tuple[float, float, float, float]) -> None:
        xs: list[float] = []
        ys: list[float] = []
        for line in lines:
            segment = clip_line_to_rect(line, rect)
            if segment is None:
                continue
            (x0, y0), (x1, y1) = segment
            xs += [x0, x1]
            ys += [y0, y1]
        if not xs:
            self.setVisible(False)
            return
        self.setData(x=np.array(xs), y=np.array(ys), connect="pairs")
        self.setVisible(True)
