"""The loupe: a magnified, pixel-exact view of the neighbourhood of the cursor.

It reads the full-resolution ``uint8`` image directly (a tiny crop per mouse move),
draws every pixel as a square of ``zoom`` device pixels and marks the cursor's
sub-pixel position and the points nearby, so an operator can place a point to a
fraction of a pixel.

Where it sits is :func:`loupe_position`: beside the cursor, following it (the default, as
Hugin's magnifier sits at the point being placed), or parked in a corner of the pane
(PhotoModeler's fixed zoom window); either way never over the cursor, so the point being
measured stays visible.

Over the pixels it draws the epipolar lines of its pane (the half-made pair's, the selected point's, the hovered
point's) and their 95 % bands: the very lines and band curves the pane draws (:class:`LoupeOverlay`, read from the
pane's items when the loupe paints — nothing is computed twice), so the second click of a pair can be put on the
line at the loupe's magnification.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
from PySide6.QtCore import QPoint, QPointF, QRect, QRectF, QSize, Qt
from PySide6.QtGui import QColor, QImage, QPainter, QPainterPath, QPen
from PySide6.QtWidgets import QWidget

from apdesk.qt.overlays import COLORS, Marker, clip_line_to_rect

#: Height (device px) of the strip under the magnified patch: zoom and cursor position.
CAPTION_HEIGHT = 16
#: Gap (px) between the cursor and a loupe that follows it, in x and in y: the cursor's own arrow
#: (about 12 × 19 px below and right of the hot spot) and the crosshair's centre stay visible.
FOLLOW_OFFSET = 24
#: The loupe follows the cursor unless the operator parks it (View ▸ Loupe follows the cursor).
FOLLOWS_BY_DEFAULT = True
#: Gap (px) between a parked loupe and the pane's edges.
PARK_MARGIN = 8
#: Pen widths (device px) of the epipolar lines and of their bands' curves in the loupe: as thin as in the pane,
#: so that the magnified pixels under them stay visible.
LINE_WIDTH = 1.6
BAND_WIDTH = 1.0


class LoupeOverlay(NamedTuple):
    """What a pane draws over its photograph that the loupe draws too (image pixels of that pane).

    Attributes
    ----------
    lines : tuple of (kind, (a, b, c))
        Epipolar lines ``a x + b y + c = 0``, ``kind`` a key of :data:`apdesk.qt.overlays.COLORS`.
    bands : tuple of (kind, lower, upper)
        95 % bands: their bounding curves, arrays ``(S, 2)`` of pixel positions.
    image_rect : (x_min, y_min, x_max, y_max)
        The photograph's pixel box (pixel edges): the pane draws nothing outside it.
    """

    lines: tuple
    bands: tuple
    image_rect: tuple[float, float, float, float]


def loupe_position(cursor: QPoint, size: QSize, area: QSize, follow: bool) -> QPoint | None:
    """Top-left corner of a loupe of ``size`` inside a pane viewport of ``area`` for the cursor at ``cursor``.

    ``follow``: beside the cursor, :data:`FOLLOW_OFFSET` below and right of it, flipped to the left at the
    right edge and above it at the bottom edge; where neither side has room in one direction, the loupe is
    kept clear of the cursor in the other and slid along the edge. Not following: the first corner of
    top-right, top-left, bottom-right, bottom-left that keeps clear of the cursor.

    The loupe lies inside ``area`` and its rectangle (grown by 1 px) never contains ``cursor``; ``None`` when
    the pane is too small for that.
    """
    w, h = size.width(), size.height()
    width, height = area.width(), area.height()
    if w > width or h > height:
        return None
    cx, cy = cursor.x(), cursor.y()

    def clear(x: int, y: int) -> bool:
        return not QRect(x - 1, y - 1, w + 2, h + 2).contains(cursor)

    if not follow:
        right, bottom = max(0, width - w - PARK_MARGIN), max(0, height - h - PARK_MARGIN)
        left, top = min(PARK_MARGIN, width - w), min(PARK_MARGIN, height - h)
        for x, y in ((right, top), (left, top), (right, bottom), (left, bottom)):
            if clear(x, y):
                return QPoint(x, y)
        return None

    def beside(c: int, extent: int, room: int) -> int | None:
        """The loupe's start on one axis beside the cursor (after it, else before it), ``None`` without room."""
        if c + FOLLOW_OFFSET + extent <= room:
            return c + FOLLOW_OFFSET
        if c - FOLLOW_OFFSET - extent >= 0:
            return c - FOLLOW_OFFSET - extent
        return None

    def slid(c: int, extent: int, room: int) -> int:
        """On an axis where the loupe does not keep clear: offset like :func:`beside`, kept inside the pane."""
        return min(max(0, c + FOLLOW_OFFSET), room - extent)

    x, y = beside(cx, w, width), beside(cy, h, height)
    if x is not None and y is not None:
        return QPoint(x, y)
    if x is not None:
        return QPoint(x, slid(cy, h, height))
    if y is not None:
        return QPoint(slid(cx, w, width), y)
    return None


class Loupe(QWidget):
    """Magnifier widget (child of a pane's viewport, beside the cursor or parked in a corner).

    Parameters
    ----------
    radius : int
        Half-size of the magnified patch in image pixels (patch is ``2 r + 1`` wide).
    zoom : int
        Device pixels per image pixel.

    Attributes
    ----------
    follows : bool
        Placed beside the cursor (True, the default :data:`FOLLOWS_BY_DEFAULT`) or in a corner of the pane.
    """

    def __init__(self, parent: QWidget | None = None, radius: int = 10, zoom: int = 9) -> None:
        super().__init__(parent)
        self.radius = radius
        self.zoom = zoom
        side = (2 * radius + 1) * zoom
        self.setFixedSize(side + 2, side + 2 + CAPTION_HEIGHT)
        self.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents, True)
        self._qimage: QImage | None = None
        self._buffer: np.ndarray | None = None
        self._centre = (0, 0)
        self._cursor = (0.0, 0.0)
        self._markers: list[Marker] = []
        self.follows = FOLLOWS_BY_DEFAULT
        #: Gives the pane's lines and bands when the loupe paints (set by the pane); ``None``: none drawn.
        self.overlay_source: Callable[[], LoupeOverlay | None] | None = None

    def place_clear_of(self, cursor: QPoint, area: QSize) -> bool:
        """Move to :func:`loupe_position` in a parent of ``area``; False (not moved) when there is no room."""
        corner = loupe_position(cursor, self.size(), area, self.follows)
        if corner is None:
            return False
        self.move(corner)
        return True

    def show_at(self, image: np.ndarray | None, x: float, y: float, markers: list[Marker] = ()) -> None:
        """Magnify ``image`` (uint8, HxW or HxWx3) around pixel position ``(x, y)``."""
        if image is None:
            self._qimage = None
            self.update()
            return
        r = self.radius
        cx, cy = int(round(x)), int(round(y))
        h, w = image.shape[:2]
        shape = (2 * r + 1, 2 * r + 1) + image.shape[2:]
        patch = np.zeros(shape, dtype=np.uint8)
        x0, y0 = cx - r, cy - r
        sx0, sy0 = max(0, x0), max(0, y0)
        sx1, sy1 = min(w, cx + r + 1), min(h, cy + r + 1)
        if sx1 > sx0 and sy1 > sy0:
            patch[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = image[sy0:sy1, sx0:sx1]
        self._buffer = np.ascontiguousarray(patch)
        fmt = QImage.Format.Format_Grayscale8 if patch.ndim == 2 else QImage.Format.Format_RGB888
        bytes_per_line = self._buffer.strides[0]
        self._qimage = QImage(self._buffer.data, shape[1], shape[0], bytes_per_line, fmt)
        self._centre = (cx, cy)
        self._cursor = (float(x), float(y))
        self._markers = [m for m in markers if abs(m.x - cx) <= r + 1 and abs(m.y - cy) <= r + 1]
        self.update()

    def caption(self) -> str:
        """The strip under the patch: magnification and the cursor's sub-pixel position."""
        if self._qimage is None:
            return ""
        return f"×{self.zoom}   x {self._cursor[0]:.2f}   y {self._cursor[1]:.2f}"

    def image_to_widget(self, x: float, y: float) -> QPointF:
        """Image pixel coordinates → loupe widget coordinates (pixel centres at texel centres)."""
        r, z = self.radius, self.zoom
        return QPointF(1 + (x - self._centre[0] + r + 0.5) * z, 1 + (y - self._centre[1] + r + 0.5) * z)

    def paintEvent(self, event) -> None:  # Qt override
        painter = QPainter(self)
        painter.fillRect(self.rect(), QColor(20, 20, 20))
        if self._qimage is not None:
            side = (2 * self.radius + 1) * self.zoom
            painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, False)
            painter.drawImage(QRectF(1, 1, side, side), self._qimage)
            painter.setRenderHint(QPainter.RenderHint.Antialiasing, True)
            overlay = self.overlay_source() if self.overlay_source is not None else None
            if overlay is not None:
                self._draw_overlay(painter, overlay)
            for m in self._markers:
                p = self.image_to_widget(m.x, m.y)
                painter.setPen(QPen(COLORS.get(m.kind, COLORS["tie"]), 1.5))
                painter.drawEllipse(p, 6.0, 6.0)
            c = self.image_to_widget(*self._cursor)
            painter.setPen(QPen(QColor(255, 60, 60), 1.0))
            painter.drawLine(QPointF(c.x(), 1), QPointF(c.x(), c.y() - 5))
            painter.drawLine(QPointF(c.x(), c.y() + 5), QPointF(c.x(), side + 1))
            painter.drawLine(QPointF(1, c.y()), QPointF(c.x() - 5, c.y()))
            painter.drawLine(QPointF(c.x() + 5, c.y()), QPointF(side + 1, c.y()))
            painter.setPen(QColor(225, 227, 230))
            font = painter.font()
            font.setPointSizeF(8.0)
            painter.setFont(font)
            painter.drawText(QRectF(4, side + 2, side - 6, CAPTION_HEIGHT),
                             Qt.AlignmentFlag.AlignVCenter | Qt.AlignmentFlag.AlignLeft, self.caption())
        painter.setPen(QPen(QColor(200, 200, 200), 1.0))
        painter.drawRect(self.rect().adjusted(0, 0, -1, -1))
        painter.end()

    def shown_box(self, image_rect: tuple[float, float, float, float]) -> tuple[float, float, float, float] | None:
        """The part of the photograph (pixel box, edges) the loupe shows now; ``None`` when it shows none of it."""
        r, (cx, cy) = self.radius, self._centre
        x0, y0, x1, y1 = image_rect
        box = (max(cx - r - 0.5, x0), max(cy - r - 0.5, y0), min(cx + r + 0.5, x1), min(cy + r + 0.5, y1))
        return box if box[2] > box[0] and box[3] > box[1] else None

    def _draw_overlay(self, painter: QPainter, overlay: LoupeOverlay) -> None:
        """The pane's bands, then its lines, clipped to the part of the photograph shown."""
        box = self.shown_box(overlay.image_rect)
        if box is None:
            return
        painter.save()
        painter.setClipRect(QRectF(self.image_to_widget(box[0], box[1]), self.image_to_widget(box[2], box[3])))
        for kind, lower, upper in overlay.bands:
            pen = QPen(COLORS[kind], BAND_WIDTH)
            painter.setPen(pen)
            for curve in (lower, upper):
                path = QPainterPath(self.image_to_widget(*curve[0]))
                for x, y in curve[1:]:
                    path.lineTo(self.image_to_widget(x, y))
                painter.drawPath(path)
        for kind, line in overlay.lines:
            segment = clip_line_to_rect(line, box)
            if segment is not None:
                painter.setPen(QPen(COLORS[kind], LINE_WIDTH))
                painter.drawLine(self.image_to_widget(*segment[0]), self.image_to_widget(*segment[1]))
        painter.restore()
