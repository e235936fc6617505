"""The loupe: a magnified, pixel-exact view of the neighbourhood of the cursor.

It reads the full-resolution ``uint8`` image directly (a tiny crop per mouse move),
draws every pixel as a square of ``zoom`` device pixels and marks the cursor's
sub-pixel position and the points nearby, so an operator can place a point to a
fraction of a pixel.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QImage, QPainter, QPen
from PySide6.QtWidgets import QWidget

from apdesk.qt.overlays import COLORS, Marker

#: Height (device px) of the strip under the magnified patch: zoom and cursor position.
CAPTION_HEIGHT = 16


class Loupe(QWidget):
    """Magnifier widget (child of a pane's viewport, parked in a corner).

    Parameters
    ----------
    radius : int
        Half-size of the magnified patch in image pixels (patch is ``2 r + 1`` wide).
    zoom : int
        Device pixels per image pixel.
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

    def _to_widget(self, x: float, y: float) -> QPointF:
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
            for m in self._markers:
                p = self._to_widget(m.x, m.y)
                painter.setPen(QPen(COLORS.get(m.kind, COLORS["tie"]), 1.5))
                painter.drawEllipse(p, 6.0, 6.0)
            c = self._to_widget(*self._cursor)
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
