"""Floating-mark measurement in the stereo view: Tools ▸ Measure in stereo (floating mark)….

:func:`open_floating_mark` opens a :class:`FloatingMarkWindow` on the main window's project: the normal-case pair of
the current solution (the export's pair, :func:`apdesk.export.normal_case_pair.normal_case_pair_from_solution`, and
its parallax model, :func:`apdesk.export.dense_model.parallax_model_of_pair`) shown in a
:class:`~apdesk.qt.stereo_view.StereoView` — anaglyph or side by side — with a floating mark. Reduced previews are
warped off the GUI thread.

:class:`FloatingMark` is the controller between the view's routed events and the Qt-free geometry of
:mod:`apdesk.matching.floating_mark`: the mouse moves the mark, the wheel / keys change its parallax, A sets it by
correlation along the row (at full resolution) — or at every move with "Keep on the surface" —, and a click records it as an ordinary homologous point of the
project — its two positions in the *original* photographs through the inverse homographies — by one
:class:`~apdesk.commands.points.AddPointCommand` on the window's undo stack, so it appears in both image panes, the
points table and the stereo view's table, and Ctrl+Z takes it back. The status line reads the mark continuously
(:func:`apdesk.matching.floating_mark.reading_text`: parallax, both photographs, model ȳ, object X Y Z with five or
more control points).

The pair is the one of the solution when the window was (re)built: what the operator sees is what is recorded.
Recorded points re-solve the project; "Rebuild" takes the new solution (and new control points) into the view.

Signals
-------
FloatingMark.recorded(str)
    The id of a point just recorded.
FloatingMark.read(object)
    The :class:`~apdesk.matching.floating_mark.MarkReading` after every move or parallax change.
FloatingMarkWindow.ready()
    The pair is shown and the mark is live (after a build or rebuild).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from PySide6.QtCore import QObject, QRunnable, Qt, QThreadPool, Signal
from PySide6.QtGui import QUndoStack
from PySide6.QtWidgets import QCheckBox, QDialog, QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

from apdesk.commands.points import AddPointCommand, push_edit
from apdesk.export.dense_model import parallax_model_of_pair
from apdesk.export.normal_case_pair import normal_case_pair_from_solution
from apdesk.export.resample import preview_image
from apdesk.matching.floating_mark import (MarkReading, StereoGeometry, auto_parallax, point_of_mark, read_mark,
                                           reading_text)
from apdesk.project.model import Project
from apdesk.qt.stereo_view import StereoView, format_px
from apdesk.qt.window_layout import resize_within_screen

__all__ = ["FloatingMark", "FloatingMarkWindow", "open_floating_mark", "STEREO_SIDE"]

#: Longest side of the shown (reduced) normal-case images [px].
STEREO_SIDE = 1800

Images = tuple[np.ndarray | None, np.ndarray | None]


def _size(image: np.ndarray) -> tuple[int, int]:
    return int(image.shape[1]), int(image.shape[0])


class FloatingMark(QObject):
    """The floating mark of one :class:`StereoView`: state (position, parallax), reading, auto, recording."""

    recorded = Signal(str)
    read = Signal(object)
    message = Signal(str)

    def __init__(self, view: StereoView, project: Project, undo_stack: QUndoStack, parent: QObject | None = None):
        super().__init__(parent)
        self.view, self.project, self.undo_stack = view, project, undo_stack
        self.geometry: StereoGeometry | None = None
        self.images: Images = (None, None)
        self.xy: tuple[float, float] | None = None
        self.parallax = 0.0
        #: Set the parallax by correlation at every move (the mark stays on the surface where it correlates).
        self.follow_surface = False
        view.mark_hovered.connect(self.move_to)
        view.mark_clicked.connect(self._on_clicked)
        view.parallax_stepped.connect(self.step_parallax)
        view.auto_requested.connect(self.auto)
        view.record_requested.connect(self.record)
        project.events.points_changed.connect(self._on_points_changed)
        self._attached = True

    def detach(self) -> None:
        """Stop following the project (the window closes); once."""
        if self._attached:
            self._attached = False
            self.project.events.points_changed.disconnect(self._on_points_changed)

    def set_geometry(self, geometry: StereoGeometry | None, images: Images = (None, None)) -> None:
        """A (new) pair: the mark starts at the centre of the pair at the median measured parallax (0).

        ``None``: no pair (the window refused one) — the mark is off and records nothing.
        """
        self.geometry, self.images = geometry, images
        if geometry is None:
            self.view.enable_floating_mark(False)
            return
        w, h = geometry.output_size
        if self.xy is None:
            self.xy = ((w - 1) / 2.0, (h - 1) / 2.0)
        self.view.enable_floating_mark(True)
        self._on_points_changed()
        self._update()

    # ---- state ---------------------------------------------------------------------------------------------
    def reading(self) -> MarkReading | None:
        if self.geometry is None or self.xy is None:
            return None
        return read_mark(self.geometry, self.xy[0], self.xy[1], self.parallax)

    def move_to(self, side: str, x: float, y: float) -> None:
        """The mouse at output pixel ``(x, y)`` of image ``side``: the mark's left image follows it."""
        self.xy = (x, y) if side == "left" else (x + self.parallax, y)
        if self.follow_surface and side == "left":
            self._follow()
        self._update()

    def _follow(self) -> None:
        """The parallax by correlation here, kept when none is found (the operator's value stays)."""
        left, right = self.images
        if self.geometry is None or self.xy is None or left is None or right is None:
            return
        match = auto_parallax(self.geometry, left, right, self.xy[0], self.xy[1])
        if match:
            self.parallax = match.parallax

    def step_parallax(self, delta: float) -> None:
        """Change the parallax by ``delta`` output pixels (kept to 1e-6 px: no drift from repeated 0.1 steps)."""
        self.parallax = round(self.parallax + float(delta), 6)
        self._update()

    def set_parallax(self, parallax: float) -> None:
        self.parallax = float(parallax)
        self._update()

    def auto(self) -> bool:
        """Set the parallax by correlation along the mark's row (full-resolution photographs); True if found."""
        left, right = self.images
        if self.geometry is None or self.xy is None or left is None or right is None:
            return False
        match = auto_parallax(self.geometry, left, right, self.xy[0], self.xy[1])
        if match:
            self.parallax = match.parallax
            self._update()
            self.message.emit(f"auto: parallax {format_px(match.parallax)} px ({match.message})")
        else:
            self.message.emit(f"auto: no parallax found — {match.message}")
        return bool(match)

    def record(self) -> str | None:
        """Record the mark as a homologous point (one undo step); its id, or None when refused (message says why)."""
        reading = self.reading()
        if reading is None:
            return None
        if not reading.inside:
            self.message.emit(f"the mark is off the {reading.where_outside(self.geometry)} photograph: "
                              "nothing recorded")
            return None
        point = point_of_mark(reading, self.project.next_id())
        refused = push_edit(self.undo_stack, AddPointCommand, self.project, point)
        if refused:
            self.message.emit(f"not recorded: {refused}")
            return None
        self.message.emit(f"recorded point {point.id} at parallax {format_px(reading.parallax)} px")
        self.recorded.emit(point.id)
        return point.id

    # ---- view --------------------------------------------------------------------------------------------
    def _on_clicked(self, side: str, x: float, y: float) -> None:
        self.move_to(side, x, y)
        self.record()

    def _update(self) -> None:
        reading = self.reading()
        if reading is None:
            self.view.set_floating_mark(None)
            return
        self.view.set_floating_mark(reading.output_left, reading.output_right)
        self.view.set_mark_status(reading_text(reading, self.geometry))
        self.read.emit(reading)

    def view_points(self) -> list[dict[str, Any]]:
        """The project's points measured in both photographs, in output pixels of the current pair."""
        if self.geometry is None:
            return []
        paired = [p for p in self.project.points if p.is_paired]
        if not paired:
            return []
        left = self.geometry.output_of_pixels("left", np.array([p.left for p in paired], float))
        right = self.geometry.output_of_pixels("right", np.array([p.right for p in paired], float))
        return [{"id": p.id, "left": list(map(float, a)), "right": list(map(float, b))}
                for p, a, b in zip(paired, left, right) if np.all(np.isfinite(a)) and np.all(np.isfinite(b))]

    def _on_points_changed(self, *_: Any) -> None:
        if self.geometry is not None:
            self.view.set_points(self.view_points())


class _PreviewSignals(QObject):
    done = Signal(int, object)  # generation, (left, right) previews | message


class _PreviewTask(QRunnable):
    """Both reduced normal-case images, warped with the pair's own homographies."""

    def __init__(self, generation: int, images: Images, pair: Any, max_side: int):
        super().__init__()
        self.generation, self.images, self.pair, self.max_side = generation, images, pair, max_side
        self.signals = _PreviewSignals()

    def run(self) -> None:
        try:
            previews = tuple(preview_image(image, H, self.pair.output_size, self.max_side)[0]
                             for image, H in zip(self.images, (self.pair.H_left, self.pair.H_right)))
            result: Any = previews
        except (ValueError, MemoryError) as exc:
            result = f"no stereo view: {exc}"
        try:
            self.signals.done.emit(self.generation, result)
        except RuntimeError:  # the window is gone
            pass


class FloatingMarkWindow(QDialog):
    """A window with the stereo view of the current pair and its floating mark (non-modal).

    Parameters
    ----------
    project, undo_stack
        The document and the one undo stack recorded points go to.
    solution_of : callable() -> StereoSolution
        The current solution (read at every build).
    images_of : callable() -> (left, right)
        The photographs at full resolution (``None`` while not loaded).
    """

    ready = Signal()

    def __init__(self, project: Project, undo_stack: QUndoStack, solution_of: Callable[[], Any],
                 images_of: Callable[[], Images], parent: QWidget | None = None, mode: str = "anaglyph"):
        super().__init__(parent)
        if parent is not None:
            self.setAttribute(Qt.WidgetAttribute.WA_WindowPropagation)
            self.setPalette(parent.palette())
        self.setWindowTitle("Measure in stereo — floating mark")
        self.setWindowFlag(Qt.WindowType.WindowMaximizeButtonHint, True)
        self.project, self.undo_stack = project, undo_stack
        self._solution_of, self._images_of = solution_of, images_of
        self._generation = 0
        self._tasks: set[_PreviewTask] = set()
        self.pair: Any = None
        self.view = StereoView(self, mode=mode)
        self.mark = FloatingMark(self.view, project, undo_stack, self)
        self.mark.message.connect(self._show_message)

        self.auto_button = QPushButton("Auto parallax (A)")
        self.auto_button.setToolTip("Set the parallax by correlation along the mark's row")
        self.auto_button.clicked.connect(self.mark.auto)
        self.record_button = QPushButton("Record (click / Return)")
        self.record_button.clicked.connect(self.mark.record)
        self.follow_box = QCheckBox("Keep on the surface")
        self.follow_box.setToolTip("Set the parallax by correlation at every move of the mark (over the left image)")
        self.follow_box.toggled.connect(lambda on: setattr(self.mark, "follow_surface", bool(on)))
        self.rebuild_button = QPushButton("Rebuild from the current solution")
        self.rebuild_button.setToolTip("Take the latest solution and control points into the view")
        self.rebuild_button.clicked.connect(self.build)
        hint = QLabel("wheel or ↑/↓: parallax ±1 px (Shift ±0.1) · Ctrl+wheel: zoom · drag: pan")
        hint.setStyleSheet("color: #9aa0a6;")
        hint.setWordWrap(True)  # on two lines where the window is narrow, never widening it
        row = QHBoxLayout()
        for button in (self.auto_button, self.follow_box, self.record_button, self.rebuild_button):
            row.addWidget(button)
        row.addSpacing(12)
        row.addWidget(hint, 1)
        self.frame_label = QLabel("")
        self.note = QLabel("")
        self.note.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(8, 8, 8, 8)
        layout.addLayout(row)
        layout.addWidget(self.view, 1)
        layout.addWidget(self.frame_label)
        layout.addWidget(self.note)
        resize_within_screen(self, 1280, 840)
        self.build()

    def _show_message(self, text: str) -> None:
        self.note.setText(text)

    def _refuse(self, text: str) -> None:
        self._generation += 1
        self.pair = None
        self.view.clear(text)
        self.mark.set_geometry(None)
        self.frame_label.setText("")
        self._show_message(text)

    def build(self) -> None:
        """(Re)build the pair from the current solution and photographs; the view is live after ``ready``."""
        left, right = self._images_of()
        if left is None or right is None:
            self._refuse("Load both photographs to measure in stereo.")
            return
        solution = self._solution_of()
        if not solution:
            reason = getattr(solution, "error_message", "") or "measure G0..G3 and homologous points first"
            self._refuse(f"The pair is not solved yet: {reason}.")
            return
        sizes = _size(left), _size(right)
        pair = normal_case_pair_from_solution(solution, self.project.points, sizes[0], sizes[1])
        if not pair:
            self._refuse(f"No normal-case pair: {pair.error_message}.")
            return
        model = parallax_model_of_pair(pair, self.project.points)
        geometry = StereoGeometry.from_pair(pair, model, *sizes)
        self.pair = pair
        self._generation += 1
        self.view.info.setText("computing the normal-case images…")
        task = _PreviewTask(self._generation, (left, right), pair, STEREO_SIDE)
        task.setAutoDelete(False)
        self._tasks.add(task)
        task.signals.done.connect(lambda generation, result, g=geometry, images=(left, right):
                                  self._on_previews(generation, result, g, images))
        task.signals.done.connect(lambda *_: self._tasks.discard(task))
        QThreadPool.globalInstance().start(task)

    def _on_previews(self, generation: int, result: Any, geometry: StereoGeometry, images: Images) -> None:
        if generation != self._generation:
            return  # a newer build is on its way
        if isinstance(result, str):
            self._refuse(result)
            return
        self.view.set_pair(result[0], result[1], geometry.output_size, [])
        self.mark.set_geometry(geometry, images)
        transform = geometry.parallax_model.object_transform
        if geometry.has_object:
            frame = (f"object coordinates from {len(transform.control_ids)} control points "
                     f"(rms {transform.rms_control:.3g})")
        elif not geometry.has_model:
            frame = f"no model coordinates: {geometry.parallax_model.error_message}"
        else:
            why = f" ({transform.error_message})" if transform is not None else ""
            frame = f"model coordinates ȳ (object coordinates need 5 control points with X, Y, Z){why}"
        self.frame_label.setText(f"Normal case {self.pair.method}, {geometry.output_size[0]} × "
                                 f"{geometry.output_size[1]} px · {frame}")
        self.view.graphics.setFocus()
        self.ready.emit()

    def closeEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        self._generation += 1
        self.mark.detach()
        super().closeEvent(event)


def _pane_images(main_window: Any) -> Images:
    """The photographs of the main window's panes at full resolution (``None`` while not loaded)."""
    out = []
    for side in ("left", "right"):
        pyramid = getattr(main_window.panes[side], "pyramid", None)
        out.append(None if pyramid is None else pyramid.base)
    return out[0], out[1]


def open_floating_mark(main_window: Any) -> FloatingMarkWindow:
    """Open (or raise) the floating-mark window of ``main_window``'s project and undo stack."""
    window = getattr(main_window, "floating_mark_window", None)
    if window is not None and (window.project is not main_window.project or not window.isVisible()):
        window.close()
        window.deleteLater()
        window = None
    if window is None:
        window = FloatingMarkWindow(main_window.project, main_window.undo_stack,
                                    lambda: main_window.workspace.solution, lambda: _pane_images(main_window),
                                    main_window)
        main_window.floating_mark_window = window
        workspace = main_window.workspace

        def on_project_changed(project: Any, window: FloatingMarkWindow = window) -> None:
            """Another document in the main window: this window's project is gone, so it closes."""
            workspace.events.project_changed.disconnect(on_project_changed)
            window.close()

        workspace.events.project_changed.connect(on_project_changed)
    window.show()
    window.raise_()
    window.activateWindow()
    return window
