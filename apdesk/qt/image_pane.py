"""One photograph on screen: zoom, pan, markers, epipolar lines, loupe, crosshair.

View coordinates of the pane's ViewBox *are* pixel coordinates (x right, y down,
integer = pixel centre, :mod:`apdesk.core.conventions`): the one place that makes it
so is :func:`set_pixel_rect`. The image itself is shown through a
:class:`~apdesk.qt.image_tiles.DisplayPyramid`, so a 20000 x 20000 scan costs a
screen-sized patch per pan/zoom and nothing per mouse move.

Signals (of :class:`ImagePane`)
-------------------------------
clicked(side: str, x: float, y: float)
    Left click on the image, not on a marker (Ctrl+click: always, even on a marker).
click_refused(str)
    Why a left click measured nothing (it landed off the photograph), for the status bar.
point_clicked(side: str, point_id: str)
    Left click on a marker.
point_dragged(side: str, point_id: str, x: float, y: float, finished: bool)
    A marker is being dragged (new position); ``finished`` on release.
hovered(side: str, x: float, y: float)
    The cursor moved over the pane (pixel coordinates, sub-pixel).
hover_left(side: str)
    The cursor left the pane.
nudge(side: str, dx: float, dy: float)
    Arrow key: move the selected point by ``(dx, dy)`` px (0.1 px with Shift).
cancel(side: str)
    Esc pressed in the pane.
files_dropped(side: str, paths: list)
    Files dropped on the pane.
image_loaded(side: str, ok: bool, message: str)
    Asynchronous loading finished (also after :meth:`ImagePane.cancel_loading`).
load_progress(side: str, percent: int, stage: str)
    While loading: percent done (-1 while decoding, when there is no figure yet).
"""

from __future__ import annotations

import math
import os
import threading
from pathlib import Path

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, QPoint, QPointF, QRectF, QRunnable, Qt, QThreadPool, QTimer, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QGraphicsItem, QLabel, QVBoxLayout, QWidget

from apdesk.io import images
from apdesk.qt.image_tiles import PATCH_MARGIN, DisplayPatch, DisplayPyramid
from apdesk.qt.loupe import Loupe, LoupeOverlay
from apdesk.qt.overlays import EpipolarBandItem, EpipolarLineItem, EpipolarLineSet, Marker, MarkerLayer

#: Zoom step of one wheel notch.
WHEEL_ZOOM = 1.2
#: Arrow-key step in pixels (with Shift: the fine step).
NUDGE_STEP = 1.0
NUDGE_FINE_STEP = 0.1
#: At most this long (ms) between a pan/zoom and the display patch that suits it, however long the
#: changes go on (a throttle, not a postponement).
PATCH_REFRESH_MS = 30
#: A new patch is fetched once the view comes within this fraction of its size of the patch's edge
#: (half the margin the patch is cut with), so a steady pan finds the image already there.
PREFETCH_MARGIN = PATCH_MARGIN / 2


def set_pixel_rect(item: pg.ImageItem, x0: float, y0: float, width_px: float, height_px: float) -> None:
    """Place display data so that view coordinates equal pixel coordinates.

    The data (any resolution) is stretched over image pixels ``x0 .. x0+width_px-1``
    and ``y0 .. y0+height_px-1``; pixel ``(i, j)`` then covers ``[i-0.5, i+0.5] x
    [j-0.5, j+0.5]`` in the view, its centre at the integers (OpenCV convention).
    For a whole image of size ``W x H``: ``QRectF(-0.5, -0.5, W, H)``.
    """
    item.setRect(QRectF(x0 - 0.5, y0 - 0.5, float(width_px), float(height_px)))


class _LoadSignals(QObject):
    done = Signal(int, object, str)  # generation, DisplayPyramid | None, error message
    progress = Signal(int, int, str)  # generation, percent (-1: no figure yet), stage


class LoadCancelled(Exception):
    """Raised inside the loader when the operator cancelled (never leaves the task)."""


def emit_from_worker(signal, *args) -> bool:
    """Emit a worker thread's signal; False when its QObject is gone.

    Quitting while a worker runs deletes the signal's QObject under it (PySide raises
    ``RuntimeError: Signal source has been deleted``): there is nobody left to tell, so the
    worker stops quietly instead of printing a traceback.
    """
    try:
        signal.emit(*args)
    except RuntimeError:
        return False
    return True


class _ImageLoadTask(QRunnable):
    """Load an image file and build its display pyramid off the GUI thread.

    Reports ``progress`` as it goes: no figure while the file is decoded (one OpenCV /
    tifffile call), then the percentage of the 8-bit conversion and pyramid levels.
    :meth:`cancel` stops it at the next step; the decoded data is dropped.
    """

    def __init__(self, path: Path, generation: int) -> None:
        super().__init__()
        self.path = path
        self.generation = generation
        self.signals = _LoadSignals()
        self._cancelled = threading.Event()
        self._last_percent = -2

    def cancel(self) -> None:
        self._cancelled.set()

    def _check(self) -> None:
        if self._cancelled.is_set():
            raise LoadCancelled

    def _progress(self, fraction: float) -> None:
        self._check()
        percent = int(fraction * 100)
        if percent != self._last_percent:  # at most 101 signals per image
            self._last_percent = percent
            if not emit_from_worker(self.signals.progress, self.generation, percent, "preparing the display levels"):
                raise LoadCancelled  # the window is gone

    def run(self) -> None:
        try:
            if not emit_from_worker(self.signals.progress, self.generation, -1, "reading and decoding the file"):
                return  # the window is gone
            image = images.load_image(self.path)
            self._check()
            self._progress(0.0)
            pyramid = DisplayPyramid(image, progress=self._progress)
            del image
        except LoadCancelled:
            emit_from_worker(self.signals.done, self.generation, None, "loading cancelled")
            return
        except MemoryError:
            emit_from_worker(self.signals.done, self.generation, None,
                             f"{self.path.name}: not enough memory to load the image")
            return
        except Exception as exc:  # noqa: BLE001 - every failure becomes a message, not a traceback
            message = getattr(exc, "message", None) or str(exc) or type(exc).__name__
            message = message.removeprefix(f"{self.path}: ")  # name it once (the pane shows the folder)
            emit_from_worker(self.signals.done, self.generation, None, f"{self.path.name}: {message}")
            return
        emit_from_worker(self.signals.done, self.generation, pyramid, "")


class _MeasureViewBox(pg.ViewBox):
    """ViewBox with the measuring mouse: click = measure/select, drag a marker = move it,
    drag elsewhere = pan, wheel = zoom about the cursor."""

    def __init__(self, pane: "ImagePane") -> None:
        super().__init__(invertY=True, lockAspect=True, enableMenu=False)
        self._pane = pane
        self._drag_point: str | None = None
        self._drag_origin: tuple[float, float] | None = None

    def mouseClickEvent(self, ev) -> None:  # pyqtgraph override
        if ev.button() == Qt.MouseButton.LeftButton:
            ev.accept()
            force = bool(ev.modifiers() & Qt.KeyboardModifier.ControlModifier)
            self._pane._left_click(ev.scenePos(), force_measure=force)
        else:
            ev.ignore()

    def mouseDragEvent(self, ev, axis=None) -> None:  # pyqtgraph override
        if ev.button() == Qt.MouseButton.LeftButton:
            if ev.isStart():
                self._drag_point = self._pane.markers.hit_test(ev.buttonDownScenePos())
                self._drag_origin = self._pane.marker_xy(self._drag_point) if self._drag_point else None
            if self._drag_point is not None and self._drag_origin is not None:
                ev.accept()
                start = self.mapSceneToView(ev.buttonDownScenePos())
                now = self.mapSceneToView(ev.scenePos())
                x = self._drag_origin[0] + now.x() - start.x()
                y = self._drag_origin[1] + now.y() - start.y()
                finished = ev.isFinish()
                point_id = self._drag_point
                if finished:
                    self._drag_point = None
                self._pane.point_dragged.emit(self._pane.side, point_id, x, y, finished)
                return
        super().mouseDragEvent(ev, axis)


class _PaneGraphicsView(pg.GraphicsView):
    def __init__(self, pane: "ImagePane") -> None:
        super().__init__(background=QColor(38, 40, 44))
        self._pane = pane
        self.setAcceptDrops(True)

    def keyPressEvent(self, ev) -> None:  # Qt override
        key = ev.key()
        step = NUDGE_FINE_STEP if ev.modifiers() & Qt.KeyboardModifier.ShiftModifier else NUDGE_STEP
        moves = {Qt.Key.Key_Left: (-step, 0.0), Qt.Key.Key_Right: (step, 0.0),
                 Qt.Key.Key_Up: (0.0, -step), Qt.Key.Key_Down: (0.0, step)}
        if key in moves:
            self._pane.nudge.emit(self._pane.side, *moves[key])
            ev.accept()
        elif key == Qt.Key.Key_Escape:
            self._pane.cancel.emit(self._pane.side)
            ev.accept()
        else:
            super().keyPressEvent(ev)

    def resizeEvent(self, ev) -> None:  # Qt override
        super().resizeEvent(ev)
        # the viewport has its new size only now (the pane's own resizeEvent comes before it);
        # pyqtgraph calls this from its constructor, before the pane has a placeholder
        placeholder = getattr(getattr(self, "_pane", None), "placeholder", None)
        if placeholder is not None:
            placeholder.setGeometry(self.viewport().rect())

    def leaveEvent(self, ev) -> None:  # Qt override
        self._pane.hover_left.emit(self._pane.side)
        self._pane.show_cursor(None)
        super().leaveEvent(ev)

    def dragEnterEvent(self, ev) -> None:  # Qt override
        if ev.mimeData().hasUrls():
            ev.acceptProposedAction()
        else:
            super().dragEnterEvent(ev)

    def dragMoveEvent(self, ev) -> None:  # Qt override
        if ev.mimeData().hasUrls():
            ev.acceptProposedAction()
        else:
            super().dragMoveEvent(ev)

    def dropEvent(self, ev) -> None:  # Qt override
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        if paths:
            ev.acceptProposedAction()
            self._pane.files_dropped.emit(self._pane.side, paths)
        else:
            super().dropEvent(ev)


class ImagePane(QWidget):
    """A photograph (``side`` = ``"left"`` or ``"right"``) in a zoomable pixel-exact view."""

    clicked = Signal(str, float, float)
    click_refused = Signal(str)
    point_clicked = Signal(str, str)
    point_dragged = Signal(str, str, float, float, bool)
    hovered = Signal(str, float, float)
    hover_left = Signal(str)
    nudge = Signal(str, float, float)
    cancel = Signal(str)
    files_dropped = Signal(str, list)
    image_loaded = Signal(str, bool, str)
    load_progress = Signal(str, int, str)

    def __init__(self, side: str, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.side = side
        self.pyramid: DisplayPyramid | None = None
        self.path: Path | None = None
        self.loading = False
        self.load_error: str | None = None  # why the last file could not be shown
        self._generation = 0
        self._patch: DisplayPatch | None = None
        self._current_task: _ImageLoadTask | None = None
        self._abandoned: set[_ImageLoadTask] = set()  # cancelled, worker still running
        self.load_percent = -1  # of the running load (-1: no figure yet)

        self.view = _PaneGraphicsView(self)
        self.viewbox = _MeasureViewBox(self)
        self.view.setCentralItem(self.viewbox)
        self.viewbox.setMouseEnabled(True, True)
        self.viewbox.disableAutoRange()

        self.image_item = pg.ImageItem(axisOrder="row-major")
        self.image_item.setAutoDownsample(False)
        # the patch is drawn (scaled to the view) into a pixmap of the device once per view: a repaint for a
        # marker, a line or the cursor copies it instead of scaling the patch again (3.5 ms of a pane's 4 ms
        # repaint at fit, 575 x 619 px); a pan, a zoom or a new patch drops it (_drop_image_cache)
        self.image_item.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
        self.viewbox.addItem(self.image_item)

        self.all_lines = EpipolarLineSet()
        self.selected_line = EpipolarLineItem("line_selected", width=1.6, z=11)
        self.hover_line = EpipolarLineItem("line_hover", width=1.6, z=12)
        # the half-made pair's line over the cursor's: the cursor often rests on the first click, and the banner
        # names the green line
        self.pending_line = EpipolarLineItem("line_pending", width=1.6, z=13)
        self.markers = MarkerLayer()
        self._bands: list[EpipolarBandItem] = []  # the bands of the lines (add_band)
        for item in (self.all_lines, self.selected_line, self.pending_line, self.hover_line, self.markers):
            self.viewbox.addItem(item, ignoreBounds=True)

        crosshair_pen = pg.mkPen(QColor(255, 255, 255, 110), width=1)
        self.crosshair_v = pg.InfiniteLine(angle=90, movable=False, pen=crosshair_pen)
        self.crosshair_h = pg.InfiniteLine(angle=0, movable=False, pen=crosshair_pen)
        for line in (self.crosshair_v, self.crosshair_h):
            line.setZValue(30)
            line.setVisible(False)
            self.viewbox.addItem(line, ignoreBounds=True)
        self.long_crosshair = False

        self.title = QLabel(f"{side.capitalize()} photograph")
        self.title.setObjectName("paneTitle")
        self.title.setStyleSheet("#paneTitle { padding: 3px 8px; font-weight: 600; color: #dddddd;"
                                 " background: #2b2d31; }")
        self.placeholder = QLabel(self._empty_text(), self.view)
        self.placeholder.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.placeholder.setWordWrap(True)  # a load error must be readable in a narrow pane
        self.placeholder.setContentsMargins(12, 0, 12, 0)
        self.placeholder.setStyleSheet("color: #9aa0a6; font-size: 13pt; background: transparent;")
        self.placeholder.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents, True)

        self.loupe = Loupe(self.view.viewport())
        self.loupe.overlay_source = self.loupe_overlay  # the loupe draws this pane's lines and bands too
        self.loupe.setVisible(False)
        self.loupe_enabled = False

        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addWidget(self.title)
        layout.addWidget(self.view)

        # throttled, never postponed: started by the first view change, not restarted by the next ones, so
        # while a drag goes on a new patch comes at least every PATCH_REFRESH_MS
        self._patch_timer = QTimer(self)
        self._patch_timer.setSingleShot(True)
        self._patch_timer.setInterval(PATCH_REFRESH_MS)
        self._patch_timer.timeout.connect(self._refresh_patch)
        self.viewbox.sigRangeChanged.connect(self._range_changed)
        self.view.scene().sigMouseMoved.connect(self._mouse_moved)

    # ---- image ---------------------------------------------------------------
    def _empty_text(self) -> str:
        return f"Drop the {self.side} photograph here\nor use File ▸ Open {self.side} image…"

    @property
    def image_size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the shown image, ``None`` when empty."""
        return None if self.pyramid is None else (self.pyramid.width, self.pyramid.height)

    @property
    def displayed_patch(self) -> DisplayPatch | None:
        """The piece of the image on screen now (``None`` when empty)."""
        return self._patch

    def image_rect(self) -> tuple[float, float, float, float]:
        """Pixel box ``(x_min, y_min, x_max, y_max)`` of the image (pixel edges)."""
        w, h = self.image_size or (1, 1)
        return (-0.5, -0.5, w - 0.5, h - 0.5)

    def set_pyramid(self, pyramid: DisplayPyramid | None, path: Path | None = None, fit: bool = True) -> None:
        """Show an image (``None`` clears the pane)."""
        self.pyramid = pyramid
        self.path = path
        self._patch = None
        self.placeholder.setVisible(pyramid is None)
        if pyramid is None:
            self.placeholder.setText(self._empty_text())
            self.image_item.clear()
            self.title.setText(f"{self.side.capitalize()} photograph")
            return
        name = path.name if path else "(image)"
        self.title.setText(f"{self.side.capitalize()}: {name}   {pyramid.width} × {pyramid.height} px")
        if fit:
            self.fit()
        self._refresh_patch()

    def set_image_array(self, image: np.ndarray, path: Path | None = None) -> None:
        """Show an image array (grey or RGB, 8/16 bit) synchronously."""
        self._abandon_task()
        self._generation += 1
        self.loading = False
        self.set_pyramid(DisplayPyramid(image), path)
        self.image_loaded.emit(self.side, True, "")

    def load_file(self, path: Path | str | None) -> None:
        """Load an image file in a worker thread; ``image_loaded`` reports the outcome."""
        self._abandon_task()
        self._generation += 1
        if path is None:
            self.loading = False
            self.set_pyramid(None)
            return
        path = Path(path)
        self.loading = True
        self.load_error = None
        self.load_percent = -1
        self.path = path
        self.placeholder.setText(f"Loading {path.name}…")
        self.placeholder.setVisible(True)
        task = _ImageLoadTask(path, self._generation)
        task.signals.done.connect(self._load_done)
        task.signals.progress.connect(self._load_progress)
        self._current_task = task  # keep the signals object alive
        QThreadPool.globalInstance().start(task)

    def cancel_loading(self) -> bool:
        """Stop the running load (the pane stays empty); True when one was running."""
        if not self.loading:
            return False
        self._abandon_task()
        self._generation += 1  # whatever the worker still delivers is ignored
        self._load_done(self._generation, None, "loading cancelled")
        return True

    def _abandon_task(self) -> None:
        """Tell the running task to stop; keep it alive until its worker returns."""
        task, self._current_task = self._current_task, None
        if task is not None:
            task.cancel()
            self._abandoned.add(task)
            task.signals.done.connect(lambda *_args, t=task: self._abandoned.discard(t))

    def _load_progress(self, generation: int, percent: int, stage: str) -> None:
        if generation != self._generation:
            return
        self.load_percent = percent
        figure = f"  {percent} %" if percent >= 0 else ""
        name = self.path.name if self.path else ""
        self.placeholder.setText(f"Loading {name}…{figure}\n{stage}")
        self.load_progress.emit(self.side, percent, stage)

    def _load_done(self, generation: int, pyramid: DisplayPyramid | None, message: str) -> None:
        if generation != self._generation:
            return  # a newer request superseded this one
        self.loading = False
        self._current_task = None  # finished: its worker has returned
        self.load_error = (message or "unknown error") if pyramid is None else None
        path = self.path
        self.set_pyramid(pyramid, path if pyramid is not None else None)
        if pyramid is None:
            if message == "loading cancelled":
                name = path.name if path else "the image"
                self.placeholder.setText(f"Loading of {name} cancelled\n"
                                         f"(File ▸ Open {self.side} image… or drop it here to try again)")
            else:
                folder = f"\nin {path.parent}" if path is not None else ""
                self.placeholder.setText(f"Could not load the {self.side} photograph:\n{message}{folder}\n\n"
                                         f"(File ▸ Open {self.side} image… or drop another file here)")
        self.image_loaded.emit(self.side, pyramid is not None, message)

    def _drop_image_cache(self) -> None:
        """The photograph's device cache is made anew at the next paint (a new view or a new patch).

        Qt would reuse it itself: it scrolls the cache for a view that only moved, which leaves a seam column
        of wrong pixels at a fractional zoom, and it keeps the old patch's pixels when a new patch only moved
        (a pan at 1:1).
        """
        self.image_item.setCacheMode(QGraphicsItem.CacheMode.NoCache)
        self.image_item.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)

    def _range_changed(self, *args) -> None:
        """A pan or zoom: a new patch now when the view left the patch, else within PATCH_REFRESH_MS.

        Now (before the paint) when part of the view would show no image; soon when the view came within
        :data:`PREFETCH_MARGIN` of the patch's edge or the zoom changed the texel size the view wants. The
        timer is throttled, not postponed: a steady drag gets a new patch every PATCH_REFRESH_MS, so the
        one fetched in the move itself is the exception (a pan faster than the margin).
        """
        self._drop_image_cache()
        if self.pyramid is None or self.pyramid.shows_whole:
            return
        if not self._patch_covers(0.0):
            self._patch_timer.stop()
            self._refresh_patch()
        elif not self._patch_timer.isActive() and self._patch_wanted():
            self._patch_timer.start()

    def _patch_covers(self, grow: float) -> bool:
        """The shown patch covers the view grown by ``grow`` of its size each side (clipped to the image).

        One texel of slack at the far edges: a coarse level drops the image's last ragged block.
        """
        patch = self._patch
        if patch is None:
            return False
        (x0, x1), (y0, y1) = self.viewbox.viewRange()
        gx, gy = grow * (x1 - x0), grow * (y1 - y0)
        ix0, iy0, ix1, iy1 = self.image_rect()
        texel = patch.width_px / max(patch.data.shape[1], 1)
        bx0, by0 = max(x0 - gx, ix0), max(y0 - gy, iy0)
        bx1, by1 = min(x1 + gx, ix1 - texel), min(y1 + gy, iy1 - texel)
        return patch.covers(bx0, by0, bx1, by1) if bx1 > bx0 and by1 > by0 else True

    def _patch_wanted(self) -> bool:
        """A new patch is due: the view is near the patch's edge, or the zoom wants another texel size."""
        if self._patch is None:
            return True
        (x0, x1), _ = self.viewbox.viewRange()
        return not self._patch_covers(PREFETCH_MARGIN) or not self._patch_fits(
            x1 - x0, max(int(self.viewbox.width()), 64))

    def _refresh_patch(self) -> None:
        if self.pyramid is None:
            return
        (x0, x1), (y0, y1) = self.viewbox.viewRange()
        w = max(int(self.viewbox.width()), 64)  # device px of the view area
        h = max(int(self.viewbox.height()), 64)
        if self._patch is not None and (self.pyramid.shows_whole or not self._patch_wanted()):
            return
        patch = self.pyramid.patch_for_view(x0, y0, x1, y1, w, h)
        self._patch = patch
        self.image_item.setImage(patch.data, autoLevels=False, levels=(0, 255))
        set_pixel_rect(self.image_item, patch.x0, patch.y0, patch.width_px, patch.height_px)
        self._drop_image_cache()

    def _patch_fits(self, visible_width: float, screen_width: int) -> bool:
        """The current patch's texel size suits the zoom (within a factor of 2)."""
        texel = self._patch.width_px / max(self._patch.data.shape[1], 1)
        wanted = max(visible_width / screen_width, 1.0)
        return texel <= wanted * 1.01 and (texel >= wanted / 2.0 or texel <= 1.0)

    # ---- navigation ----------------------------------------------------------
    def fit(self) -> None:
        """Show the whole image."""
        x0, y0, x1, y1 = self.image_rect()
        self.viewbox.setRange(QRectF(x0, y0, x1 - x0, y1 - y0), padding=0.01)

    def one_to_one(self) -> None:
        """One image pixel per screen pixel, about the current centre."""
        (x0, x1), (y0, y1) = self.viewbox.viewRange()
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        w, h = self.viewbox.width(), self.viewbox.height()
        self.viewbox.setRange(QRectF(cx - w / 2, cy - h / 2, w, h), padding=0)

    def centre_on(self, x: float, y: float) -> None:
        """Pan (keeping the zoom) so that pixel ``(x, y)`` is in the centre."""
        (x0, x1), (y0, y1) = self.viewbox.viewRange()
        w, h = x1 - x0, y1 - y0
        self.viewbox.setRange(QRectF(x - w / 2, y - h / 2, w, h), padding=0)

    def ensure_visible(self, x: float, y: float) -> None:
        """Pan to ``(x, y)`` only when it is outside the visible area."""
        (x0, x1), (y0, y1) = self.viewbox.viewRange()
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            self.centre_on(x, y)

    # ---- coordinate mapping --------------------------------------------------
    def pixel_to_widget(self, x: float, y: float) -> QPointF:
        """Pixel coordinates → position in ``self.view.viewport()`` (device px, not rounded)."""
        scene = self.viewbox.mapViewToScene(QPointF(x, y))
        return self.view.viewportTransform().map(scene)

    def widget_to_pixel(self, pos: QPointF | QPoint) -> tuple[float, float]:
        """Position in the viewport → pixel coordinates (sub-pixel)."""
        inverse, _ = self.view.viewportTransform().inverted()
        p = self.viewbox.mapSceneToView(inverse.map(QPointF(pos)))
        return (p.x(), p.y())

    def marker_xy(self, point_id: str | None) -> tuple[float, float] | None:
        for m in self.markers.markers():
            if m.point_id == point_id:
                return (m.x, m.y)
        return None

    # ---- interaction ---------------------------------------------------------
    def _left_click(self, scene_pos: QPointF, force_measure: bool = False) -> None:
        if self.pyramid is None:
            return
        self.view.setFocus()
        hit = None if force_measure else self.markers.hit_test(scene_pos)
        if hit is not None:
            self.point_clicked.emit(self.side, hit)
            return
        p = self.viewbox.mapSceneToView(scene_pos)
        if not self.on_image(p.x(), p.y()):
            self.click_refused.emit(f"({p.x():.1f}, {p.y():.1f}) is outside the {self.side} photograph: "
                                    "nothing measured")
            return
        self.clicked.emit(self.side, p.x(), p.y())

    def on_image(self, x: float, y: float) -> bool:
        """True if pixel ``(x, y)`` lies on the photograph (:meth:`image_rect`, edges included)."""
        x_min, y_min, x_max, y_max = self.image_rect()
        return math.isfinite(x) and math.isfinite(y) and x_min <= x <= x_max and y_min <= y <= y_max

    def _mouse_moved(self, scene_pos: QPointF) -> None:
        if self.pyramid is None or not self.viewbox.sceneBoundingRect().contains(scene_pos):
            return
        p = self.viewbox.mapSceneToView(scene_pos)
        x, y = p.x(), p.y()
        if not self.on_image(x, y):
            self.show_cursor(None)
            self.hover_left.emit(self.side)  # off the photograph: nothing to measure there
            return
        self.show_cursor((x, y))
        self.hovered.emit(self.side, x, y)

    def show_cursor(self, xy: tuple[float, float] | None) -> None:
        """Update the long crosshair and the loupe for the cursor at ``xy`` (``None``: away)."""
        show_cross = self.long_crosshair and xy is not None
        self.crosshair_v.setVisible(show_cross)
        self.crosshair_h.setVisible(show_cross)
        if show_cross:
            self.crosshair_v.setPos(xy[0])
            self.crosshair_h.setPos(xy[1])
        show_loupe = self.loupe_enabled and xy is not None and self.pyramid is not None
        self.loupe.setVisible(show_loupe)
        if show_loupe:
            self._place_loupe(xy)
            self.loupe.show_at(self.pyramid.base, xy[0], xy[1], self.markers.markers())

    def _place_loupe(self, xy: tuple[float, float]) -> None:
        """Beside the cursor (following it) or in a corner, never over it (:func:`apdesk.qt.loupe.loupe_position`)."""
        if not self.loupe.place_clear_of(self.pixel_to_widget(*xy).toPoint(), self.view.viewport().size()):
            self.loupe.setVisible(False)  # a pane too small to show it clear of the cursor

    def set_loupe(self, enabled: bool, follows: bool | None = None) -> None:
        """Loupe on/off; ``follows``: beside the cursor (True) or parked in a corner (False), unchanged if None."""
        self.loupe_enabled = bool(enabled)
        if follows is not None:
            self.loupe.follows = bool(follows)
        if not enabled:
            self.loupe.setVisible(False)

    def set_long_crosshair(self, enabled: bool) -> None:
        self.long_crosshair = bool(enabled)
        if not enabled:
            self.crosshair_v.setVisible(False)
            self.crosshair_h.setVisible(False)

    # ---- overlays ------------------------------------------------------------
    def set_markers(self, markers: list[Marker]) -> None:
        self.markers.set_markers(markers)

    def set_hover_line(self, line) -> None:
        self.hover_line.set_line(line, self.image_rect())
        self._loupe_follows_lines()

    def set_selected_line(self, line) -> None:
        self.selected_line.set_line(line, self.image_rect())
        self._loupe_follows_lines()

    def set_pending_line(self, line) -> None:
        self.pending_line.set_line(line, self.image_rect())
        self._loupe_follows_lines()

    def add_band(self, band: EpipolarBandItem) -> None:
        """Show a 95 % band item over the photograph (and in the loupe); its owner sets it."""
        self._bands.append(band)
        self.viewbox.addItem(band, ignoreBounds=True)

    def _loupe_follows_lines(self) -> None:
        if self.loupe.isVisible():
            self.loupe.update()  # repainted with the lines (and the bands set with them) as they are then

    def loupe_overlay(self) -> LoupeOverlay:
        """The epipolar lines and 95 % bands this pane shows now, read from its own items, for the loupe."""
        lines = tuple((item.kind, item.line) for item in (self.selected_line, self.pending_line, self.hover_line)
                      if item.isVisible() and item.line is not None)
        band_items = sorted((item for item in self._bands if item.isVisible() and item.band is not None),
                            key=lambda item: item.zValue())
        bands = tuple((item.kind, np.asarray(item.band["lower"], dtype=float).reshape(-1, 2),
                       np.asarray(item.band["upper"], dtype=float).reshape(-1, 2)) for item in band_items)
        return LoupeOverlay(lines, bands, self.image_rect())

    def set_all_lines(self, lines) -> None:
        if lines is None:
            self.all_lines.setVisible(False)
        else:
            self.all_lines.set_lines(lines, self.image_rect())



def is_image_file(path: str | os.PathLike) -> bool:
    """True for the photograph formats apdesk opens (by extension)."""
    return Path(path).suffix.lower() in {".tif", ".tiff", ".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm"}
