"""Stereo view of a normal-case pair: red-cyan anaglyph or side-by-side, with the points' parallaxes.

View coordinates are output pixel coordinates of the normal-case images (pixel centres at integers,
:func:`apdesk.qt.image_pane.set_pixel_rect`), also when the shown images are reduced previews. In the
side-by-side mode the right image sits :meth:`StereoView.right_offset` output pixels to the right (its width
plus a small gap), so a point's two markers are at the same height: the rows of a normal-case pair agree.

The parallax table lists every point with ``x′−x″`` (horizontal parallax, the depth signal) and ``y′−y″``
(vertical parallax, the residual of the normal case, ideally 0) in output pixels to 0.01 px; selecting rows
highlights their markers.

Floating mark (:meth:`StereoView.enable_floating_mark`; the geometry and the recording are the business of
:mod:`apdesk.qt.floating_mark` and :mod:`apdesk.matching.floating_mark` — this view only draws and routes events):
the mark is drawn once per eye (:class:`MarkGlyph`): in the anaglyph the left eye's mark in red and the right eye's
in cyan, each composed with *lighten* so it changes only its own eye's channels (through red-cyan glasses each eye
sees its own mark and the two fuse into one mark floating at the parallax); side by side one mark in each image.
With the mark on, the mouse moves it, a left click records it, the wheel changes its parallax (1 px per notch,
Shift 0.1 px; Ctrl+wheel zooms), Up / Down (or + / −) do the same by key (Shift: 0.1 px), A sets it by
correlation and Return records it.

Signals
-------
mode_changed(str)
    ``"anaglyph"`` or ``"side_by_side"`` after the user (or :meth:`StereoView.set_mode`) switched.
mark_hovered(str, float, float)
    The mouse is over image ``side`` (``"left"`` or ``"right"``) at output pixel ``(x, y)`` of that image
    (floating mark on only).
mark_clicked(str, float, float)
    A left click at output pixel ``(x, y)`` of image ``side`` (floating mark on only).
parallax_stepped(float)
    The wheel or a key asks to change the mark's parallax by this many output pixels.
auto_requested()
    The operator asked for the parallax by correlation (key A).
record_requested()
    The operator asked to record the mark where it is (Return / Enter).
"""

from __future__ import annotations

import re
from typing import Any, Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QEvent, QItemSelectionModel, QObject, QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QFont, QPainter, QPalette, QPen
from PySide6.QtWidgets import (QAbstractItemView, QComboBox, QDialog, QHBoxLayout, QHeaderView, QLabel,
                               QSplitter, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from apdesk.export.anaglyph import anaglyph, side_by_side
from apdesk.qt.image_pane import set_pixel_rect
from apdesk.qt.image_tiles import display_uint8
from apdesk.qt.window_layout import resize_within_screen

MODES = ("anaglyph", "side_by_side")
_MODE_LABELS = {"anaglyph": "Anaglyph (red-cyan)", "side_by_side": "Side by side"}
#: Points labelled in the view (all are in the table; selected points are always labelled).
MAX_LABELS = 25
#: Columns between the two images in the side-by-side mode (output pixels).
GAP = 16
#: Vertical parallax above which a table value is flagged [output px].
VERTICAL_PARALLAX_FLAG_PX = 0.5
#: Table headers: id, horizontal parallax p = x′−x″, vertical parallax q = y′−y″ (output px).
HEADERS = ("Point", "x′−x″ px", "y′−y″ px")
_HEADER_TIPS = ("Point id",
                "Horizontal parallax x′−x″ in output pixels (relative depth; offset chosen so the median is 0)",
                "Vertical parallax y′−y″ in output pixels (ideally 0: homologous points share a row)")
_MARKER = "#ffd43b"
_SELECTED = "#ff6b6b"
#: Parallax step of one wheel notch or key press, and with Shift [output px].
PARALLAX_STEP_PX, PARALLAX_FINE_STEP_PX = 1.0, 0.1
#: Colours of the floating mark: per eye in the anaglyph (red = left, cyan = right), one colour side by side.
MARK_LEFT_EYE, MARK_RIGHT_EYE, MARK_SIDE_BY_SIDE = "#ff0000", "#00ffff", "#7CFC00"
#: Half-size of the floating mark on screen [screen px].
MARK_RADIUS = 9


class MarkGlyph(pg.GraphicsObject):
    """One eye's floating mark: a ring with a gap-centred cross and a centre dot, a constant size on screen.

    ``lighten`` composes it with *lighten* (per channel the larger of mark and image): a pure red mark then
    raises only the red channel (the left eye's in a red-cyan anaglyph), a cyan one only green and blue.

    Signals
    -------
    None (drawn only; :class:`StereoView` positions it).
    """

    def __init__(self, colour: str, lighten: bool = False):
        super().__init__()
        self.colour = QColor(colour)
        self.lighten = lighten
        self.setFlag(self.GraphicsItemFlag.ItemIgnoresTransformations, True)
        self.setZValue(20)

    def set_style(self, colour: str, lighten: bool) -> None:
        self.colour, self.lighten = QColor(colour), lighten
        self.update()

    def boundingRect(self) -> QRectF:  # noqa: N802 (Qt override)
        r = MARK_RADIUS + 2
        return QRectF(-r, -r, 2 * r, 2 * r)

    def paint(self, painter: QPainter, *_: Any) -> None:
        if self.lighten:
            painter.setCompositionMode(QPainter.CompositionMode.CompositionMode_Lighten)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, False)
        pen = QPen(self.colour)
        pen.setWidthF(1.6)
        painter.setPen(pen)
        painter.setBrush(Qt.BrushStyle.NoBrush)
        r, gap = float(MARK_RADIUS), 3.0
        painter.drawEllipse(QPointF(0.0, 0.0), r - 2.5, r - 2.5)
        for (x0, y0), (x1, y1) in (((-r, 0), (-gap, 0)), ((gap, 0), (r, 0)), ((0, -r), (0, -gap)), ((0, gap), (0, r))):
            painter.drawLine(QPointF(x0, y0), QPointF(x1, y1))
        painter.setBrush(self.colour)
        painter.drawRect(QRectF(-1.0, -1.0, 2.0, 2.0))


class _MarkViewBox(pg.ViewBox):
    """The stereo view's view box: with a parallax handler the wheel changes the parallax, Ctrl+wheel zooms."""

    def __init__(self, **kwargs: Any):
        super().__init__(**kwargs)
        self.parallax_wheel = None  # callable(notches: float, fine: bool) or None

    def wheelEvent(self, ev: Any, axis: Any = None) -> None:  # noqa: N802 (pyqtgraph override)
        if self.parallax_wheel is None or ev.modifiers() & Qt.KeyboardModifier.ControlModifier:
            super().wheelEvent(ev, axis)
            return
        notches = ev.delta() / 120.0
        if notches:
            self.parallax_wheel(notches, bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier))
        ev.accept()


def format_px(value: float) -> str:
    """A pixel figure to 0.01 px with its sign and a true minus (``−0.00`` prints as ``0.00``)."""
    text = f"{value:+.2f}"
    if text in ("+0.00", "-0.00"):
        return "0.00"
    return text.replace("-", "−")


def natural_key(text: str) -> tuple:
    """Sort key that orders ``M17`` before ``M126`` (digit runs compared as numbers)."""
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part.lower())
                 for part in re.findall(r"\d+|\D+", text))


class _SortedItem(QTableWidgetItem):
    """A table item that sorts by its key (``UserRole``), not by its text."""

    def __init__(self, text: str, key: Any):
        super().__init__(text)
        self.setData(Qt.ItemDataRole.UserRole, key)

    def __lt__(self, other: QTableWidgetItem) -> bool:
        return self.data(Qt.ItemDataRole.UserRole) < other.data(Qt.ItemDataRole.UserRole)


class ParallaxTable(QTableWidget):
    """The points' parallaxes: three compact columns sized to their contents, never clipped."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(0, len(HEADERS), parent)
        self.setHorizontalHeaderLabels(list(HEADERS))
        for c, tip in enumerate(_HEADER_TIPS):
            self.horizontalHeaderItem(c).setToolTip(tip)
        self.horizontalHeaderItem(0).setTextAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter)
        self.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.setAlternatingRowColors(True)
        self.setWordWrap(False)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.verticalHeader().setVisible(False)
        self.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 6)
        header = self.horizontalHeader()
        header.setStretchLastSection(False)
        header.setSectionResizeMode(QHeaderView.ResizeMode.Fixed)
        self.setSortingEnabled(True)
        self._fit_columns([])

    def showEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        self._match_alternate_rows()
        super().showEvent(event)

    def _match_alternate_rows(self) -> None:
        """Alternate rows a shade off the base colour (a palette may set Base but leave AlternateBase light)."""
        palette = self.palette()
        base = palette.color(QPalette.ColorRole.Base)
        dark = base.lightness() < 128
        if (palette.color(QPalette.ColorRole.AlternateBase).lightness() < 128) != dark:
            alternate = base.lighter(118) if dark else base.darker(104)
            palette.setColor(QPalette.ColorRole.AlternateBase, alternate)
            self.setPalette(palette)

    def set_rows(self, rows: Sequence[tuple[str, float, float]]) -> None:
        """Fill with ``(id, x′−x″, y′−y″)`` rows, sorted by id (natural order)."""
        self.setSortingEnabled(False)
        self.clearContents()
        self.setRowCount(len(rows))
        right = Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter
        flag = QColor("#ffa94d")
        for r, (pid, dx, dy) in enumerate(rows):
            self.setItem(r, 0, _SortedItem(pid, natural_key(pid)))
            for c, value in ((1, dx), (2, dy)):
                item = _SortedItem(format_px(value), float(value))
                item.setTextAlignment(right)
                item.setToolTip(f"{value:.4f} px")
                if c == 2 and abs(value) > VERTICAL_PARALLAX_FLAG_PX:
                    item.setForeground(flag)
                self.setItem(r, c, item)
        self.setSortingEnabled(True)
        self.sortItems(0, Qt.SortOrder.AscendingOrder)
        self._fit_columns(rows)

    def _fit_columns(self, rows: Sequence[tuple[str, float, float]]) -> None:
        """Width of each column from its header and widest text (numbers at least ``−9999.99``)."""
        fm, hfm = self.fontMetrics(), self.horizontalHeader().fontMetrics()
        pad = 18
        ids = [pid for pid, _, _ in rows] or ["M000"]
        widths = [max(hfm.horizontalAdvance(HEADERS[0]) + pad + 12, max(fm.horizontalAdvance(i) for i in ids) + pad)]
        for c in (1, 2):
            texts = [format_px(r[c]) for r in rows] + ["−9999.99"]
            widths.append(max(hfm.horizontalAdvance(HEADERS[c]) + pad + 12,
                              max(fm.horizontalAdvance(t) for t in texts) + pad))
        for c, w in enumerate(widths):
            self.setColumnWidth(c, w)
        scroll = self.verticalScrollBar().sizeHint().width()
        self.setFixedWidth(sum(widths) + scroll + 2 * self.frameWidth() + 2)

    def content_width(self) -> int:
        """Width the columns need (without the scroll bar)."""
        return sum(self.columnWidth(c) for c in range(self.columnCount()))


class StereoView(QWidget):
    """Anaglyph / side-by-side viewer of a normal-case pair with parallax labels and table.

    Use :meth:`set_pair` with the two (preview) images, the full output size, and the points as in
    ``normal_case.json`` (``{"id", "left": [x, y], "right": [x, y]}`` in output pixels).
    """

    mode_changed = Signal(str)
    mark_hovered = Signal(str, float, float)
    mark_clicked = Signal(str, float, float)
    parallax_stepped = Signal(float)
    auto_requested = Signal()
    record_requested = Signal()

    def __init__(self, parent: QWidget | None = None, mode: str = "anaglyph"):
        super().__init__(parent)
        self._left: np.ndarray | None = None
        self._right: np.ndarray | None = None
        self._size = (0, 0)
        self._points: list[dict[str, Any]] = []
        self._selected: set[str] = set()
        self.mode = mode if mode in MODES else "anaglyph"

        self.mode_box = QComboBox()
        for m in MODES:
            self.mode_box.addItem(_MODE_LABELS[m], m)
        self.mode_box.setCurrentIndex(MODES.index(self.mode))
        self.mode_box.currentIndexChanged.connect(lambda i: self.set_mode(MODES[i]))
        self.info = QLabel("")
        self.info.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        top = QHBoxLayout()
        top.setContentsMargins(0, 0, 0, 0)
        view_label = QLabel("View:")
        top.addWidget(view_label)
        top.addWidget(self.mode_box)
        top.addSpacing(12)
        top.addWidget(self.info, 1)

        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground("#2b2d31")
        self.graphics.ci.setContentsMargins(2, 2, 2, 2)
        self.viewbox = _MarkViewBox(invertY=True, lockAspect=True, enableMenu=False)
        self.graphics.addItem(self.viewbox)
        self.image_item = pg.ImageItem(axisOrder="row-major")
        self.viewbox.addItem(self.image_item)
        self.markers = pg.ScatterPlotItem(size=9, pen=pg.mkPen(_MARKER, width=1.5), brush=None, symbol="o")
        self.viewbox.addItem(self.markers)
        self.selected_markers = pg.ScatterPlotItem(size=15, pen=pg.mkPen(_SELECTED, width=2.5), brush=None,
                                                   symbol="o")
        self.selected_markers.setZValue(5)
        self.viewbox.addItem(self.selected_markers)
        self._labels: list[pg.TextItem] = []
        # outlines of the canvas (anaglyph) or of both canvases (side by side): equal sizes at a glance
        self.frames = [pg.PlotCurveItem(pen=pg.mkPen("#5c6370", width=1)) for _ in range(2)]
        for frame in self.frames:
            frame.setZValue(2)
            self.viewbox.addItem(frame)

        self.table = ParallaxTable()
        self.table.itemSelectionChanged.connect(self._on_table_selection)
        self.splitter = QSplitter(Qt.Orientation.Horizontal)
        self.splitter.addWidget(self.graphics)
        self.splitter.addWidget(self.table)
        self.splitter.setStretchFactor(0, 1)
        self.splitter.setStretchFactor(1, 0)
        self.splitter.setChildrenCollapsible(False)

        # the floating mark: one glyph per eye, a status line, the routed events
        self.mark_glyphs = (MarkGlyph(MARK_LEFT_EYE, lighten=True), MarkGlyph(MARK_RIGHT_EYE, lighten=True))
        for glyph in self.mark_glyphs:
            glyph.setVisible(False)
            self.viewbox.addItem(glyph, ignoreBounds=True)
        self._mark: tuple[tuple[float, float], tuple[float, float]] | None = None
        self.mark_enabled = False
        self.mark_status = QLabel("")
        self.mark_status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        mono = QFont("monospace")
        mono.setStyleHint(QFont.StyleHint.Monospace)
        self.mark_status.setFont(mono)
        self.mark_status.setVisible(False)
        self.graphics.scene().sigMouseMoved.connect(self._on_mouse_moved)
        self.graphics.scene().sigMouseClicked.connect(self._on_mouse_clicked)
        self.graphics.installEventFilter(self)

        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(4)
        layout.addLayout(top)
        layout.addWidget(self.splitter, 1)
        layout.addWidget(self.mark_status)

    # ---- data --------------------------------------------------------------------------------------
    def set_pair(self, left: np.ndarray | None, right: np.ndarray | None, output_size: Sequence[int],
                 points: Sequence[dict[str, Any]] = ()) -> None:
        """Show a normal-case pair (images of any reduction of ``output_size = (w, h)``)."""
        if left is not None and right is not None and left.shape[:2] != right.shape[:2]:
            raise ValueError(f"the two normal-case images differ in size: {left.shape[:2]} vs {right.shape[:2]}")
        self._left, self._right = left, right
        self._size = (int(output_size[0]), int(output_size[1]))
        self._points = list(points)
        self._selected = set()
        self.table.set_rows(self.parallaxes())
        self._refresh()

    def set_points(self, points: Sequence[dict[str, Any]]) -> None:
        """Replace the points (output pixels, as :meth:`set_pair`) without touching the images or the zoom."""
        self._points = list(points)
        known = {str(p["id"]) for p in self._points}
        self._selected &= known
        self.table.set_rows(self.parallaxes())
        self.select_points(sorted(self._selected))

    def clear(self, message: str = "") -> None:
        self._left = self._right = None
        self._points = []
        self._selected = set()
        self.table.setRowCount(0)
        self.image_item.clear()
        self.markers.clear()
        self.selected_markers.clear()
        for frame in self.frames:
            frame.setData([], [])
        self._clear_labels()
        self.set_floating_mark(None)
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

    def right_offset(self) -> float:
        """Where the right image starts in the side-by-side mode [output px] (its width plus the gap)."""
        w = self._size[0]
        if self._left is None or not w:
            return float(w + GAP)
        scale = self._left.shape[1] / w
        return w * (self._left.shape[1] + self._gap_columns(scale)) / self._left.shape[1]

    def marker_positions(self) -> dict[str, list[tuple[float, float]]]:
        """Per point id the view positions of its markers: left (and right in the side-by-side mode)."""
        shift = self.right_offset()
        out: dict[str, list[tuple[float, float]]] = {}
        for p in self._points:
            spots = [(float(p["left"][0]), float(p["left"][1]))]
            if self.mode == "side_by_side":
                spots.append((float(p["right"][0]) + shift, float(p["right"][1])))
            out[str(p["id"])] = spots
        return out

    def select_points(self, ids: Sequence[str]) -> None:
        """Highlight (and label) these points; the table selection follows."""
        self._selected = {str(i) for i in ids}
        self.table.blockSignals(True)
        self.table.clearSelection()
        model, flags = self.table.selectionModel(), (QItemSelectionModel.SelectionFlag.Select
                                                     | QItemSelectionModel.SelectionFlag.Rows)
        for r in range(self.table.rowCount()):
            if self.table.item(r, 0).text() in self._selected:
                model.select(self.table.model().index(r, 0), flags)
        self.table.blockSignals(False)
        self._refresh_markers()

    def _on_table_selection(self) -> None:
        rows = {i.row() for i in self.table.selectedItems()}
        self._selected = {self.table.item(r, 0).text() for r in rows}
        self._refresh_markers()

    # ---- the floating mark: drawing and routing only ---------------------------------------------------------
    def enable_floating_mark(self, enabled: bool = True) -> None:
        """Route the mouse, wheel and keys to the mark's signals (and show its status line), or stop."""
        self.mark_enabled = bool(enabled)
        self.viewbox.parallax_wheel = self._wheel_parallax if enabled else None
        self.mark_status.setVisible(self.mark_enabled)
        self.graphics.setCursor(Qt.CursorShape.BlankCursor if enabled else Qt.CursorShape.ArrowCursor)
        if not enabled:
            self.set_floating_mark(None)

    def set_floating_mark(self, left_xy: Sequence[float] | None, right_xy: Sequence[float] | None = None) -> None:
        """Draw the mark at output pixel ``left_xy`` of the left image and ``right_xy`` of the right (None hides)."""
        if left_xy is None or right_xy is None:
            self._mark = None
        else:
            self._mark = ((float(left_xy[0]), float(left_xy[1])), (float(right_xy[0]), float(right_xy[1])))
        self._draw_mark()

    def floating_mark_view_positions(self) -> list[tuple[float, float]]:
        """Where the mark's glyphs are in view coordinates: ``[left eye, right eye]`` (empty when hidden)."""
        if self._mark is None:
            return []
        (xl, yl), (xr, yr) = self._mark
        shift = self.right_offset() if self.mode == "side_by_side" else 0.0
        return [(xl, yl), (xr + shift, yr)]

    def set_mark_status(self, text: str) -> None:
        self.mark_status.setText(text)

    def _draw_mark(self) -> None:
        positions = self.floating_mark_view_positions() if self._left is not None else []
        anaglyph = self.mode == "anaglyph"
        for k, glyph in enumerate(self.mark_glyphs):
            if not positions:
                glyph.setVisible(False)
                continue
            colour = (MARK_LEFT_EYE, MARK_RIGHT_EYE)[k] if anaglyph else MARK_SIDE_BY_SIDE
            glyph.set_style(colour, lighten=anaglyph)
            glyph.setPos(*positions[k])
            glyph.setVisible(True)

    def _image_at(self, scene_pos: Any) -> tuple[str, float, float] | None:
        """``(side, x, y)``: the image under a scene position and the output pixel there."""
        if self._left is None:
            return None
        point = self.viewbox.mapSceneToView(scene_pos)
        x, y = float(point.x()), float(point.y())
        if self.mode == "side_by_side" and x > self.right_offset() - 0.5 - GAP / 2:
            return "right", x - self.right_offset(), y
        return "left", x, y

    def _on_mouse_moved(self, scene_pos: Any) -> None:
        if not self.mark_enabled:
            return
        where = self._image_at(scene_pos)
        if where is not None:
            self.mark_hovered.emit(*where)

    def _on_mouse_clicked(self, ev: Any) -> None:
        if not self.mark_enabled or ev.button() != Qt.MouseButton.LeftButton or ev.double():
            return
        where = self._image_at(ev.scenePos())
        if where is not None:
            ev.accept()
            self.mark_clicked.emit(*where)

    def _wheel_parallax(self, notches: float, fine: bool) -> None:
        self.parallax_stepped.emit(notches * (PARALLAX_FINE_STEP_PX if fine else PARALLAX_STEP_PX))

    def eventFilter(self, watched: QObject, event: QEvent) -> bool:  # noqa: N802 (Qt override)
        """Keys of the floating mark on the pictures (the table keeps its own keys)."""
        if watched is self.graphics and self.mark_enabled and event.type() == QEvent.Type.KeyPress:
            key, mods = event.key(), event.modifiers()
            if mods & Qt.KeyboardModifier.ControlModifier:
                return False
            step = PARALLAX_FINE_STEP_PX if mods & Qt.KeyboardModifier.ShiftModifier else PARALLAX_STEP_PX
            if key in (Qt.Key.Key_Up, Qt.Key.Key_Plus, Qt.Key.Key_Equal):
                self.parallax_stepped.emit(step)
                return True
            if key in (Qt.Key.Key_Down, Qt.Key.Key_Minus, Qt.Key.Key_Underscore):
                self.parallax_stepped.emit(-step)
                return True
            if key == Qt.Key.Key_A:
                self.auto_requested.emit()
                return True
            if key in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
                self.record_requested.emit()
                return True
        return super().eventFilter(watched, event)

    # ---- drawing -----------------------------------------------------------------------------------
    @staticmethod
    def _gap_columns(scale: float) -> int:
        return max(1, round(GAP * scale))

    def _clear_labels(self) -> None:
        for item in self._labels:
            self.viewbox.removeItem(item)
        self._labels = []

    def _refresh(self) -> None:
        """Images, frames, markers and labels, then the whole pair in view."""
        if self._left is None or self._right is None:
            self._clear_labels()
            self.image_item.clear()
            self.markers.clear()
            self.selected_markers.clear()
            return
        w, h = self._size
        left, right = display_uint8(self._left), display_uint8(self._right)
        if self.mode == "anaglyph":
            data = anaglyph(left, right)
            set_w = float(w)
        else:
            scale = left.shape[1] / max(w, 1)
            data = side_by_side(left, right, gap=self._gap_columns(scale))
            set_w = w * data.shape[1] / left.shape[1]
        self.image_item.setImage(data, autoLevels=False, levels=(0, 255))
        set_pixel_rect(self.image_item, 0.0, 0.0, set_w, h)
        offsets = [0.0] if self.mode == "anaglyph" else [0.0, self.right_offset()]
        for k, frame in enumerate(self.frames):
            if k < len(offsets):
                x0, x1, y0, y1 = offsets[k] - 0.5, offsets[k] + w - 0.5, -0.5, h - 0.5
                frame.setData([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0])
            else:
                frame.setData([], [])
        self._refresh_markers()
        self._draw_mark()
        self.viewbox.autoRange(padding=0.01, items=[self.image_item])

    def _refresh_markers(self) -> None:
        """The points' markers, labels and the summary line (the images and the zoom stay)."""
        self._clear_labels()
        if self._left is None or self._right is None:
            return
        positions = self.marker_positions()
        xs = [x for spots in positions.values() for x, _ in spots]
        ys = [y for spots in positions.values() for _, y in spots]
        self.markers.setData(xs, ys)
        chosen = [s for pid in self._selected if pid in positions for s in positions[pid]]
        self.selected_markers.setData([x for x, _ in chosen], [y for _, y in chosen])
        font = QFont()
        font.setPointSize(8)
        label_all = len(self._points) <= MAX_LABELS
        for pid, dx, dy in self.parallaxes():
            if not (label_all or pid in self._selected):
                continue
            x, y = positions[pid][0]
            colour = _SELECTED if pid in self._selected else _MARKER
            label = pg.TextItem(f"{pid}  {format_px(dx)}", color=QColor(colour), anchor=(0, 1),
                                fill=pg.mkBrush(0, 0, 0, 150))
            label.setFont(font)
            label.setPos(x + 4, y - 2)
            label.setZValue(6)
            self.viewbox.addItem(label)
            self._labels.append(label)
        if self._points:
            par = np.array([d for _, d, _ in self.parallaxes()])
            vert = np.array([abs(q) for _, _, q in self.parallaxes()])
            span = f"{format_px(par.min())} … {format_px(par.max())}"
            self.info.setText(f"{len(par)} points · x′−x″ {span} px · "
                              f"|y′−y″| ≤ {vert.max():.2f} px")
        else:
            self.info.setText("")


class StereoWindow(QDialog):
    """A resizable window with a :class:`StereoView` (non-modal; opened from the export dialog)."""

    def __init__(self, parent: QWidget | None = None, mode: str = "anaglyph"):
        super().__init__(parent)
        if parent is not None:
            self.setAttribute(Qt.WidgetAttribute.WA_WindowPropagation)
            self.setPalette(parent.palette())
        self.setWindowTitle("Stereo view — normal-case pair")
        self.setWindowFlag(Qt.WindowType.WindowMaximizeButtonHint, True)
        self.view = StereoView(self, mode=mode)
        self.source = QLabel("")
        self.source.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.source.setWordWrap(True)  # a long source line wraps; it never sets the window's width
        layout = QVBoxLayout(self)
        layout.setContentsMargins(8, 8, 8, 8)
        layout.addWidget(self.view, 1)
        layout.addWidget(self.source)
        resize_within_screen(self, 1280, 800)


__all__ = ["StereoView", "StereoWindow", "ParallaxTable", "MarkGlyph", "MODES", "GAP", "format_px", "natural_key",
           "PARALLAX_STEP_PX", "PARALLAX_FINE_STEP_PX"]
