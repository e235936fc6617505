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
from typing import NamedTuple

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetricsF, QPainter, QPainterPath, QPen, QPixmap, QRegion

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
    # the 95 % bands of the epipolar lines (two thin bounding curves, paler than their line)
    "band_hover": QColor("#fff59d"),
    "band_selected": QColor("#ffab91"),
    "band_pending": QColor("#b9f6ca"),
}


#: Radius (device px) within which a click picks a marker.
PICK_RADIUS = 9.0


class Marker(NamedTuple):
    """One marker to draw (immutable; a tuple, cheap to build by the ten thousand).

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
    """All point markers of one pane, painted in device space from a backing store.

    A tie point is a cross with an open centre (the exact position stays visible), a
    basic point a square with a cross, a check point a diamond; the selected point
    gets a ring and a bold label; a flagged point (large residual) a bold white label on red.

    Markers are keyed (a point's id; ``"\\0pending"`` etc. for the others). The layer draws
    them once into a pixmap of the view's size and repaints from it; :meth:`update_markers`
    redraws only the neighbourhood of the markers that changed (cleared and repainted under
    a clip), so a click or a selection costs the markers near it, not every marker. Zoom,
    pan, resize or :meth:`set_markers` redraw everything once.
    """

    #: Grid cell of the spatial index of drawn markers and labels (device px).
    CELL = 64.0
    #: With more markers in view than this, only the labels that matter are drawn (selected,
    #: flagged, basic, the half-made pair): thousands of ids are no reading, only clutter.
    LABEL_LIMIT = 1500

    def __init__(self) -> None:
        super().__init__()
        self._markers: dict[str, Marker] = {}
        self._rank: dict[str, int] = {}  # drawing order: insertion order of the key
        self._next_rank = 0
        self._xy: np.ndarray | None = None  # hit-test arrays, rebuilt lazily
        self._xy_keys: list[str] = []
        # every marker's key, position and "may be stamped plain" flag, in drawing order: rebuilt lazily after
        # a change, so a pan or zoom costs numpy over them and Python only for the markers in view
        self._all: tuple[list[str], np.ndarray, np.ndarray] | None = None
        self._font = QFont()
        self._font.setPointSizeF(8.0)
        self._font_bold = QFont(self._font)
        self._font_bold.setBold(True)
        self._metrics = {False: QFontMetricsF(self._font), True: QFontMetricsF(self._font_bold)}
        self._label_sizes: dict[tuple[str, bool], tuple[float, float]] = {}
        # backing store, valid for one device transform (``_store_key``)
        self._store: QPixmap | None = None
        self._store_key: tuple | None = None
        self._label_boxes: dict[str, QRectF] = {}
        self._extent: dict[str, tuple[float, float, float, float]] = {}  # marker ∪ label, device px
        self._grid: dict[tuple[int, int], set[str]] = {}
        # plain markers (unlabelled ties of a dense view): device centres in arrays, no grid
        self._plain_keys: list[str] = []
        self._plain_xy = np.zeros((0, 2))
        self._plain_alive = np.zeros(0, bool)
        self._plain_index: dict[str, int] = {}
        self._glyph: QPixmap | None = None
        self._changed: dict[str, Marker | None] = {}  # key -> marker as last drawn (None: new)
        self._dense = False  # more than LABEL_LIMIT markers in view
        #: How many markers the last redraw of the backing store drew (every marker in view after
        #: zoom or pan; the changed ones and their neighbours after an update); a paint that only
        #: copies the store draws none and leaves it as it is.
        self.drawn_last_paint = 0
        #: Markers drawn into the backing store since the layer was made (every redraw adds its count):
        #: what a hover, a pan or an edit cost, counted.
        self.drawn_total = 0
        self.setZValue(20)

    @staticmethod
    def key_of(marker: Marker, index: int = 0) -> str:
        """The key of a marker: its point id, else its kind (``"\\0pending"``)."""
        return marker.point_id if marker.point_id is not None else f"\0{marker.kind}{index or ''}"

    def set_markers(self, markers: list[Marker]) -> None:
        """Replace every marker (a full redraw at the next paint)."""
        self._markers = {}
        self._rank = {}
        self._next_rank = 0
        for k, m in enumerate(markers):
            key = self.key_of(m, k if m.point_id is None and any(
                o.point_id is None and o.kind == m.kind for o in markers[:k]) else 0)
            self._markers[key] = m
            self._rank[key] = self._next_rank
            self._next_rank += 1
        self._xy = None
        self._all = None
        self._store_key = None
        self._changed = {}
        self.update()

    def update_markers(self, changes: dict[str, Marker | None]) -> None:
        """Add, replace or remove (``None``) the markers of the given keys; redraws only those."""
        for key, marker in changes.items():
            old = self._markers.get(key)
            if old == marker:
                continue
            if key not in self._changed:
                self._changed[key] = old
            if marker is None:
                self._markers.pop(key, None)
                self._rank.pop(key, None)
            else:
                if key not in self._markers:
                    self._rank[key] = self._next_rank
                    self._next_rank += 1
                self._markers[key] = marker
            self._xy = None
            self._all = None
        if self._changed:
            self.update()

    def marker(self, key: str) -> Marker | None:
        return self._markers.get(key)

    def point_ids(self) -> list[str]:
        """Ids of the point markers (in drawing order)."""
        return [m.point_id for m in self._markers.values() if m.point_id is not None]

    def markers(self) -> list[Marker]:
        return list(self._markers.values())

    def boundingRect(self) -> QRectF:  # Qt override
        # Device-space drawing: cover everything the view can show.
        return QRectF(-1.0e7, -1.0e7, 2.0e7, 2.0e7)

    def _hit_arrays(self) -> tuple[np.ndarray, list[str]]:
        if self._xy is None:
            keys = [k for k, m in self._markers.items() if m.point_id is not None]
            self._xy = np.array([[self._markers[k].x, self._markers[k].y] for k in keys], dtype=float).reshape(-1, 2)
            self._xy_keys = keys
        return self._xy, self._xy_keys

    def _all_arrays(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Keys, positions ``(n, 2)`` and the markers a dense view stamps plain (unselected tie points
        whose label is not wanted: see :meth:`_wants_label`), in drawing order; rebuilt after a change."""
        if self._all is None:
            keys = list(self._markers)
            markers = self._markers.values()
            xy = np.array([(m.x, m.y) for m in markers], dtype=float).reshape(-1, 2)
            plain = np.array([m.kind == "tie" and not m.selected and not (m.label and m.flagged) for m in markers],
                             bool).reshape(-1)
            self._all = (keys, xy, plain)
        return self._all

    def hit_test(self, scene_pos: QPointF, radius: float = PICK_RADIUS) -> str | None:
        """Id of the point marker nearest to ``scene_pos`` within ``radius`` device px."""
        xy, keys = self._hit_arrays()
        if not len(xy):
            return None
        view_box = self.getViewBox()
        if view_box is not None:  # a zoom or pan moves the view's matrix only at the next paint, or now
            view_box.updateMatrix()
        t = self.sceneTransform()
        sx = t.m11() * xy[:, 0] + t.m21() * xy[:, 1] + t.dx()
        sy = t.m12() * xy[:, 0] + t.m22() * xy[:, 1] + t.dy()
        d2 = (sx - scene_pos.x()) ** 2 + (sy - scene_pos.y()) ** 2
        best = int(np.argmin(d2))
        return self._markers[keys[best]].point_id if d2[best] <= radius * radius else None

    # ---- painting ---------------------------------------------------------------------
    def paint(self, painter: QPainter, option, widget=None) -> None:  # Qt override
        transform = painter.transform()
        device = QRectF(painter.viewport() if widget is None else widget.rect())
        ratio = painter.device().devicePixelRatioF() if painter.device() is not None else 1.0
        key = (transform.m11(), transform.m12(), transform.m21(), transform.m22(), transform.dx(),
               transform.dy(), device.width(), device.height(), ratio)
        if key != self._store_key or self._store is None:
            self._redraw_all(transform, device, ratio)
            self._store_key = key
        elif self._changed:
            self._redraw_changed(transform, device)
        self._changed = {}
        painter.save()
        painter.resetTransform()
        painter.drawPixmap(QPointF(0.0, 0.0), self._store)
        painter.restore()

    def _redraw_all(self, transform, device: QRectF, ratio: float) -> None:
        """Every marker in view into a fresh backing store (zoom, pan, resize, new markers).

        The markers without a label to place are indexed with numpy and drawn in one path per
        style; the labelled ones are placed most important first and drawn one by one on top.
        """
        store = QPixmap(max(int(math.ceil(device.width() * ratio)), 1), max(int(math.ceil(device.height() * ratio)), 1))
        store.setDevicePixelRatio(ratio)
        store.fill(Qt.GlobalColor.transparent)
        self._store = store
        limit = device.adjusted(-40, -40, 40, 40)
        self._label_boxes, self._extent, self._grid = {}, {}, {}
        keys, xy, plain_kind = self._all_arrays()
        dx = transform.m11() * xy[:, 0] + transform.m21() * xy[:, 1] + transform.dx()
        dy = transform.m12() * xy[:, 0] + transform.m22() * xy[:, 1] + transform.dy()
        in_view = (dx >= limit.left()) & (dx <= limit.right()) & (dy >= limit.top()) & (dy <= limit.bottom())
        self._dense = int(in_view.sum()) > self.LABEL_LIMIT
        plain = plain_kind & in_view if self._dense else np.zeros(len(keys), bool)
        idx = np.flatnonzero(plain)
        self._plain_keys = [keys[i] for i in idx]
        self._plain_xy = np.column_stack([dx[idx], dy[idx]]) if len(idx) else np.zeros((0, 2))
        self._plain_alive = np.ones(len(idx), bool)
        self._plain_index = {k: j for j, k in enumerate(self._plain_keys)}
        others = [keys[i] for i in np.flatnonzero(in_view & ~plain)]
        for k in sorted(others, key=self._placement_priority):
            self._place(k, transform, device, limit)
        painter = QPainter(self._store)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        glyph = self._plain_glyph(ratio)
        half = glyph.width() / ratio / 2.0
        for x, y in self._plain_xy.tolist():
            painter.drawPixmap(QPointF(x - half, y - half), glyph)
        painter.end()
        self._draw(sorted(others, key=self._rank.__getitem__), transform, None)
        self.drawn_last_paint = int(in_view.sum())
        self.drawn_total += self.drawn_last_paint

    #: Half the size of the stamped glyph (its cross, halo included, reaches 9.4 px): what a plain marker covers.
    PLAIN_RADIUS = 11.0

    def _plain_extent(self, j: int) -> tuple[float, float, float, float]:
        x, y = self._plain_xy[j]
        r = self.PLAIN_RADIUS
        return (float(x) - r, float(y) - r, float(x) + r, float(y) + r)

    def _plain_touching(self, boxes: list[tuple[float, float, float, float]]) -> np.ndarray:
        """Indices (ascending: drawing order) of the plain markers whose glyph touches one of ``boxes``."""
        if not len(self._plain_keys) or not boxes:
            return np.zeros(0, int)
        b = np.asarray(boxes, dtype=float).reshape(-1, 4)
        x, y, r = self._plain_xy[:, :1], self._plain_xy[:, 1:], self.PLAIN_RADIUS
        hit = ((x + r >= b[:, 0]) & (x - r <= b[:, 2]) & (y + r >= b[:, 1]) & (y - r <= b[:, 3])).any(axis=1)
        return np.flatnonzero(hit & self._plain_alive)

    def _wants_label(self, m: Marker) -> bool:
        """A label is placed unless too many markers are in view and it is a plain tie point's."""
        return bool(m.label) and (not self._dense or m.selected or m.flagged or m.kind != "tie")

    def _plain_glyph(self, ratio: float) -> QPixmap:
        """The unselected tie marker (halo and cross) once, as a pixmap stamped at every plain marker."""
        if self._glyph is None or self._glyph.devicePixelRatio() != ratio:
            size = 20
            glyph = QPixmap(int(math.ceil(size * ratio)), int(math.ceil(size * ratio)))
            glyph.setDevicePixelRatio(ratio)
            glyph.fill(Qt.GlobalColor.transparent)
            painter = QPainter(glyph)
            painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
            path = self._shape("tie", QPointF(size / 2.0, size / 2.0), large=False)
            halo = QPen(QColor(0, 0, 0, 160), 3.8)
            halo.setCapStyle(Qt.PenCapStyle.FlatCap)
            pen = QPen(COLORS["tie"], 1.7)
            pen.setCapStyle(Qt.PenCapStyle.FlatCap)
            painter.setPen(halo)
            painter.drawPath(path)
            painter.setPen(pen)
            painter.drawPath(path)
            painter.end()
            self._glyph = glyph
        return self._glyph

    def _redraw_changed(self, transform, device: QRectF) -> None:
        limit = device.adjusted(-40, -40, 40, 40)
        dirty: list[tuple[float, float, float, float]] = []
        for k in self._changed:
            old = self._extent.pop(k, None)
            self._label_boxes.pop(k, None)
            if old is not None:
                dirty.append(old)
                self._grid_remove(k, old)
            j = self._plain_index.pop(k, None)
            if j is not None:  # a plain marker that changed is placed and drawn on its own from now on
                dirty.append(self._plain_extent(j))
                self._plain_alive[j] = False
        for k in sorted((k for k in self._changed if k in self._markers), key=self._placement_priority):
            self._place(k, transform, device, limit)
            if k in self._extent:
                dirty.append(self._extent[k])
        if not dirty:
            return
        # every marker whose drawing touches a dirty box is drawn again, in drawing order
        keys: set[str] = set()
        boxes = [(x0 - 2, y0 - 2, x1 + 2, y1 + 2) for x0, y0, x1, y1 in dirty]
        for box in boxes:
            for cell in self._cells(box):
                keys.update(k for k in self._grid.get(cell, ()) if self._boxes_meet(self._extent[k], box))
        # as in the full redraw: the plain markers under the others, each group in drawing order
        self._draw(sorted(keys, key=self._rank.__getitem__), transform, dirty, self._plain_touching(boxes))

    def _placement_priority(self, k: str) -> tuple:
        m = self._markers[k]
        rank = {"basic": 2, "pending": 1, "predicted": 1}
        return (not m.selected, not m.flagged, -rank.get(m.kind, 0), self._rank[k])

    def _cells(self, box: tuple[float, float, float, float]):
        c = self.CELL
        return [(gx, gy) for gx in range(int(box[0] // c), int(box[2] // c) + 1)
                for gy in range(int(box[1] // c), int(box[3] // c) + 1)]

    def _grid_remove(self, k: str, box: tuple[float, float, float, float]) -> None:
        for cell in self._cells(box):
            members = self._grid.get(cell)
            if members is not None:
                members.discard(k)

    def _place(self, k: str, transform, bounds: QRectF, limit: QRectF) -> None:
        """Place marker ``k``'s label where it overlaps no other label, and index what it covers.

        Greedy, most important first (selected, flagged, basic, the rest): the label takes
        the first free spot of up-right, up-left, down-right, down-left of its marker that
        lies inside the view (up-right when none is free). Markers outside the view (plus a
        margin) are not placed and not drawn.
        """
        m = self._markers[k]
        c = transform.map(QPointF(m.x, m.y))
        cx, cy = c.x(), c.y()
        if not (limit.left() <= cx <= limit.right() and limit.top() <= cy <= limit.bottom()):
            return
        r = 15.0  # the marker with its ring and halo
        extent = (cx - r, cy - r, cx + r, cy + r)
        if self._wants_label(m):
            w, h = self._label_size(m)
            up, down = cy - 6.0 - h, cy + 7.0
            candidates = [(cx + 8.0, up), (cx - 8.0 - w, up), (cx + 8.0, down), (cx - 8.0 - w, down)]
            boxes = [(x0, y0, x0 + w, y0 + h) for x0, y0 in candidates]
            inside = [b for b in boxes if b[0] >= bounds.left() and b[1] >= bounds.top()
                      and b[2] <= bounds.right() and b[3] <= bounds.bottom()] or boxes[:1]
            chosen = inside[0]
            for box in inside:
                if not any(o in self._label_boxes and self._overlaps(self._label_boxes[o], box)
                           for cell in self._cells(box) for o in self._grid.get(cell, ())):
                    chosen = box
                    break
            self._label_boxes[k] = QRectF(chosen[0], chosen[1], w, h)
            extent = (min(extent[0], chosen[0]), min(extent[1], chosen[1]),
                      max(extent[2], chosen[2]), max(extent[3], chosen[3]))
        self._extent[k] = extent
        for cell in self._cells(extent):
            self._grid.setdefault(cell, set()).add(k)

    @staticmethod
    def _boxes_meet(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> bool:
        return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]

    @staticmethod
    def _overlaps(rect: QRectF, box: tuple[float, float, float, float]) -> bool:
        return rect.left() < box[2] and box[0] < rect.right() and rect.top() < box[3] and box[1] < rect.bottom()

    def _draw(self, keys: list[str], transform, clip: list[tuple[float, float, float, float]] | None,
              plain: np.ndarray | None = None) -> None:
        """Draw the markers ``keys`` into the backing store (under ``clip``, cleared first, when given), over
        the plain markers of the indices ``plain`` (stamped in one loop, as the full redraw stamps them)."""
        painter = QPainter(self._store)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        if clip is not None:
            region = QRegion()
            for x0, y0, x1, y1 in clip:
                region = region.united(QRectF(x0 - 2, y0 - 2, x1 - x0 + 4, y1 - y0 + 4).toAlignedRect())
            painter.setClipRegion(region)
            painter.setCompositionMode(QPainter.CompositionMode.CompositionMode_Clear)
            painter.fillRect(region.boundingRect(), Qt.GlobalColor.transparent)
            painter.setCompositionMode(QPainter.CompositionMode.CompositionMode_SourceOver)
        halo = QPen(QColor(0, 0, 0, 160), 3.8)
        halo.setCapStyle(Qt.PenCapStyle.FlatCap)
        glyph = self._glyph
        stamped = 0
        if plain is not None and len(plain) and glyph is not None:
            half = glyph.width() / glyph.devicePixelRatio() / 2.0
            for x, y in (self._plain_xy[plain] - half).tolist():
                painter.drawPixmap(QPointF(x, y), glyph)
            stamped = len(plain)
        for k in keys:
            m = self._markers.get(k)
            if m is None:
                continue
            j = self._plain_index.get(k)
            if j is not None and glyph is not None:  # a plain neighbour: stamped as in the full redraw
                half = glyph.width() / glyph.devicePixelRatio() / 2.0
                x, y = self._plain_xy[j]
                painter.drawPixmap(QPointF(float(x) - half, float(y) - half), glyph)
                continue
            c = transform.map(QPointF(m.x, m.y))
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
                painter.setPen(QPen(COLORS["selected"], 2.0))
                painter.drawEllipse(c, 13.0, 13.0)
            box = self._label_boxes.get(k)
            if m.label and box is not None:
                self._draw_label(painter, m, box)
        painter.end()
        self.drawn_last_paint = len(keys) + stamped
        if clip is not None:  # a narrow redraw (the full one counts itself)
            self.drawn_total += self.drawn_last_paint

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
        self.kind = kind  # its colour's key in COLORS (the loupe draws the line again)
        self.line: tuple[float, float, float] | None = None
        self._segment: tuple | None = None  # the end points drawn (px)
        self.setVisible(False)

    def set_line(self, line: tuple[float, float, float] | None,
                 rect: tuple[float, float, float, float]) -> None:
        """Show the line ``a x + b y + c = 0`` clipped to ``rect`` (or hide with ``None``)."""
        segment = clip_line_to_rect(line, rect) if line is not None else None
        self.line = line if segment is not None else None
        if segment is None:
            self.setVisible(False)
            self._segment = None
            return
        if self._segment is not None and self.isVisible() and max(
                abs(a - b) for p, q in zip(segment, self._segment) for a, b in zip(p, q)) < 1e-3:
            return  # the same line on screen (a pan keeps the cursor on its image point): no repaint
        self._segment = segment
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


class EpipolarBandItem(pg.GraphicsObject):
    """The 95 % band of one epipolar line: its two bounding curves, thin and paler than the line.

    The curves are :meth:`apdesk.core.stereo.StereoSolution.epipolar_band`'s ``"lower"`` and
    ``"upper"`` (pixels of this pane); :meth:`set_band` replaces them, ``None`` hides the band.
    Child items of one group, so that the pane holds one item per band. Solid, without a fill between
    them: a fill or a dashed pen doubled to tripled the repaint of a hover (the band follows the cursor).

    Signals
    -------
    None (passive, like the lines).
    """

    def __init__(self, kind: str, z: float = 9.0) -> None:
        super().__init__()
        self.kind = kind  # its colour's key in COLORS (the loupe draws the band again)
        colour = QColor(COLORS[kind])
        pen = pg.mkPen(colour, width=1.0)
        pen.setCosmetic(True)
        self.lower = pg.PlotCurveItem(pen=pen, antialias=False)
        self.upper = pg.PlotCurveItem(pen=pen, antialias=False)
        for item in (self.lower, self.upper):
            item.setParentItem(self)
        self.setZValue(z)
        self.band: dict | None = None
        self.setVisible(False)

    def boundingRect(self) -> QRectF:  # Qt override: the children draw
        return QRectF()

    def paint(self, painter: QPainter, option, widget=None) -> None:  # Qt override
        pass

    def set_band(self, band: dict | None) -> None:
        """Show ``{"lower": (S, 2), "upper": (S, 2), ...}`` (pixels), or hide with ``None``."""
        lower = None if band is None else np.asarray(band.get("lower"), dtype=float).reshape(-1, 2)
        upper = None if band is None else np.asarray(band.get("upper"), dtype=float).reshape(-1, 2)
        if lower is None or upper is None or len(lower) < 2 or len(upper) < 2 \
                or not (np.isfinite(lower).all() and np.isfinite(upper).all()):
            self.band = None
            self.setVisible(False)
            return
        self.band = band
        self.lower.setData(x=lower[:, 0], y=lower[:, 1])
        self.upper.setData(x=upper[:, 0], y=upper[:, 1])
        self.setVisible(True)
