"""Stereo view of a normal-case pair: red-cyan anaglyph or side-by-side, with the points' parallaxes.

View coordinates are output pixel coordinates of the normal-case images (pixel centres at integers,
:func:`apdesk.qt.image_pane.set_pixel_rect`), also when the shown images are reduced previews. In the
side-by-side mode the right image sits ``width + gap`` pixels to the right.

Signals
-------
mode_changed(str)
    ``"anaglyph"`` or ``"side_by_side"`` after the user (or :meth:`StereoView.set_mode`) switched.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Signal
from PySide6.QtGui import QColor, QFont
from PySide6.QtCore import Qt
from PySide6.QtWidgets import (QAbstractItemView, QComboBox, QHBoxLayout, QLabel, QSplitter, QTableWidget,
                               QTableWidgetItem, QVBoxLayout, QWidget)

from apdesk.export.anaglyph import anaglyph, side_by_side
from apdesk.qt.image_pane import set_pixel_rect
from apdesk.qt.image_tiles import display_uint8

MODES = ("anaglyph", "side_by_side")
_MODE_LABELS = {"anaglyph": "Anaglyph (red-cyan)", "side_by_side": "Side by side"}
#: Points labelled in the view (all are in the table).
MAX_LABELS = 25
#: Columns between the two images in the side-by-side mode (output pixels).
GAP = 16


class StereoView(QWidget):
    """Anaglyph / side-by-side viewer of a normal-case pair with parallax labels.

    Use :meth:`set_pair` with the two (preview) images, the full output size, and the points as in
    ``normal_case.json`` (``{"id", "left": [x, y], "right": [x, y]}`` in output pixels).
    """

    mode_changed = Signal(str)

    def __init__(self, parent: QWidget | None = None, mode: str = "anaglyph"):
        super().__init__(parent)
        self._left: np.ndarray | None = None
        self._right: np.ndarray | None = None
        self._size = (0, 0)
        self._points: list[dict[str, Any]] = []
        self.mode = mode if mode in MODES else "anaglyph"

        self.mode_box = QComboBox()
        for m in MODES:
            self.mode_box.addItem(_MODE_LABELS[m], m)
        self.mode_box.setCurrentIndex(MODES.index(self.mode))
        self.mode_box.currentIndexChanged.connect(lambda i: self.set_mode(MODES[i]))
        self.info = QLabel("")
        top = QHBoxLayout()
        top.addWidget(QLabel("View:"))
        top.addWidget(self.mode_box)
        top.addStretch(1)
        top.addWidget(self.info)

        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground("#202020")
        self.viewbox = self.graphics.addViewBox(invertY=True, lockAspect=True, enableMenu=False)
        self.image_item = pg.ImageItem(axisOrder="row-major")
        self.viewbox.addItem(self.image_item)
        self.markers = pg.ScatterPlotItem(size=9, pen=pg.mkPen("#ffeb3b", width=1.5), brush=None, symbol="o")
        self.viewbox.addItem(self.markers)
        self._labels: list[pg.TextItem] = []

        self.table = QTableWidget(0, 3)
        self.table.setHorizontalHeaderLabels(["id", "x'−x'' [px]", "y'−y'' [px]"])
        self.table.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        self.table.setSortingEnabled(True)
        splitter = QSplitter(Qt.Orientation.Horizontal)
        splitter.addWidget(self.graphics)
        splitter.addWidget(self.table)
        splitter.setStretchFactor(0, 4)
        splitter.setStretchFactor(1, 1)
        self.table.setMinimumWidth(200)
        splitter.setSizes([760, 200])

        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(top)
        layout.addWidget(splitter, 1)

    # ---- data --------------------------------------------------------------------------------------
    def set_pair(self, left: np.ndarray | None, right: np.ndarray | None, output_size: Sequence[int],
                 points: Sequence[dict[str, Any]] = ()) -> None:
        """Show a normal-case pair (images of any reduction of ``output_size = (w, h)``)."""
        self._left, self._right = left, right
        self._size = (int(output_size[0]), int(output_size[1]))
        self._points = list(points)
        self._fill_table()
        self._refresh()

    def _fill_table(self) -> None:
        self.table.setSortingEnabled(False)
        rows = self.parallaxes()
        self.table.setRowCount(len(rows))
        for r, (pid, dx, dy) in enumerate(rows):
            self.table.setItem(r, 0, QTableWidgetItem(pid))
            for c, value in ((1, dx), (2, dy)):
                item = QTableWidgetItem()
                item.setData(Qt.ItemDataRole.DisplayRole, round(value, 3))
                item.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
                self.table.setItem(r, c, item)
        self.table.setSortingEnabled(True)
        self.table.resizeColumnsToContents()

    def clear(self, message: str = "") -> None:
        self._left = self._right = None
        self._points = []
        self.table.setRowCount(0)
        self.image_item.clear()
        self.markers.clear()
        self._clear_labels()
        self.info.setText(message)

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if mode == self.mode:
            return
        self.mode = mode
        self.mode_box.blockSignals(True)
        self.mode_box.setCurrentIndex(MODES.index(mode))
        self.mode_box.blockSignals(False)
        self._refresh()
        self.mode_changed.emit(mode)

    def parallaxes(self) -> list[tuple[str, float, float]]:
        """``(id, horizontal parallax x' - x'', vertical parallax y' - y'')`` per point [output px]."""
        return [(str(p["id"]), float(p["left"][0] - p["right"][0]), float(p["left"][1] - p["right"][1]))
                for p in self._points]

    # ---- drawing -----------------------------------------------------------------------------------
    def _clear_labels(self) -> None:
        for item in self._labels:
            self.viewbox.removeItem(item)
        self._labels = []

    def _refresh(self) -> None:
        self._clear_labels()
        if self._left is None or self._right is None:
            self.image_item.clear()
            self.markers.clear()
            return
        w, h = self._size
        left, right = display_uint8(self._left), display_uint8(self._right)
        if self.mode == "anaglyph":
            data = anaglyph(left, right)
            set_w = w
        else:
            scale = left.shape[1] / max(w, 1)
            data = side_by_side(left, right, gap=max(1, round(GAP * scale)))
            set_w = w * data.shape[1] / left.shape[1]
        self.image_item.setImage(data, autoLevels=False, levels=(0, 255))
        set_pixel_rect(self.image_item, 0.0, 0.0, set_w, h)
        spots, xs, ys = [], [], []
        shift = 0.0 if self.mode == "anaglyph" else set_w - w
        font = QFont()
        font.setPointSize(8)
        for pid, dx, dy in self.parallaxes():
            p = next(q for q in self._points if str(q["id"]) == pid)
            xl, yl = p["left"]
            xs.append(xl)
            ys.append(yl)
            if self.mode == "side_by_side":
                xs.append(p["right"][0] + shift)
                ys.append(p["right"][1])
            if len(self._points) <= MAX_LABELS:  # beyond that the table lists them
                label = pg.TextItem(f"{pid}  p={dx:+.1f}", color=QColor("#ffeb3b"), anchor=(0, 1))
                label.setFont(font)
                label.setPos(xl + 4, yl - 2)
                self.viewbox.addItem(label)
                self._labels.append(label)
        self.markers.setData(xs, ys)
        self.viewbox.autoRange(padding=0.01)
        if self._points:
            par = np.array([d for _, d, _ in self.parallaxes()])
            self.info.setText(f"{len(par)} points, horizontal parallax {par.min():+.1f} … {par.max():+.1f} px")
        else:
            self.info.setText("")


__all__ = ["StereoView", "MODES", "GAP"]
