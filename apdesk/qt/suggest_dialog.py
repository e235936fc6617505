"""Tools ▸ Suggest homologous points…: the suggestions of :mod:`apdesk.matching.suggest`, accepted one by one.

The dialog runs :func:`apdesk.matching.suggest.suggest_points` (the function ``apdesk suggest`` prints) on the
window's photographs, points and current solution off the GUI thread, then lists the suggestions best first
in the ranking of :func:`apdesk.matching.suggest.rank_candidates`, each with its reasons ("Why": a better G3,
lifts a weak configuration, fills an empty region, narrows the band). *Cancel* stops a running search (the
search thread checks between its stages; the dialog is free at once and takes nothing from the cancelled
run). Closing the dialog (Close, Escape, the title bar) while a search runs cancels it the same way. Nothing is
added silently: **Enter** accepts the selected
suggestion — one undo step, an ordinary tie point marked ``suggested`` (``Point.extra``), numbered like the
operator's own points (:meth:`Project.next_id`) — **Del** drops it,
*Accept all* adds the rest as one undo step. A suggestion that has become a duplicate of a point measured
meanwhile is not added (the status line says so).

Signals
-------
SuggestDialog.finished_search(int)
    The search ended with this many suggestions (also after a failure: 0; not after Cancel).
SuggestDialog.search_stopped(object)
    A cancelled search's thread has returned (its :class:`~apdesk.matching.suggest.Suggestions`, ignored): after
    Cancel, and after the dialog was closed during the search.
"""

from __future__ import annotations

import threading
from typing import Any, Callable

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, QRunnable, Qt, QThreadPool, Signal
from PySide6.QtGui import QColor, QKeySequence, QShortcut, QUndoStack
from PySide6.QtWidgets import (QAbstractItemView, QComboBox, QDialog, QHBoxLayout, QLabel, QProgressBar, QPushButton,
                               QSpinBox, QTableWidget, QTableWidgetItem, QVBoxLayout)

from apdesk.commands.points import AddPointCommand
from apdesk.matching.suggest import (DEFAULT_MAX, DUPLICATE_PX, FEATURES, REASONS, Suggestion, Suggestions,
                                     accepted_point, suggest_points)
from apdesk.project.model import Project
from apdesk.qt.window_layout import resize_within_screen

__all__ = ["SuggestDialog", "open_suggest_dialog"]

HEADERS = ("Left x", "Left y", "Right x", "Right y", "NCC", "Off line [px]", "Band ± [px]", "Narrows band", "Why")


class _SearchSignals(QObject):
    done = Signal(int, object)  # generation, Suggestions


class _SearchTask(QRunnable):
    """One search on the thread pool; ``stop`` (a :class:`threading.Event`) set by Cancel ends it early."""

    def __init__(self, generation: int, images: tuple[Any, Any], points: list, solution: Any, count: int,
                 features: str):
        super().__init__()
        self.generation, self.images, self.points = generation, images, points
        self.solution, self.count, self.features = solution, count, features
        self.signals = _SearchSignals()
        self.stop = threading.Event()

    def run(self) -> None:
        result = suggest_points(self.images[0], self.images[1], self.points, self.solution,
                                max_suggestions=self.count, features=self.features, should_stop=self.stop.is_set)
        try:
            self.signals.done.emit(self.generation, result)
        except RuntimeError:  # the dialog is gone
            pass


class SuggestDialog(QDialog):
    """The suggestion list of a project.

    Parameters
    ----------
    project : Project
    undo_stack : QUndoStack
        Where each accepted suggestion becomes one step.
    solution_of : callable
        ``() -> StereoSolution | None``: the window's current solution (its band decides).
    images_of : callable
        ``() -> (left ndarray | None, right ndarray | None)``: the photographs at full resolution.
    show_of : callable, optional
        ``(Suggestion | None) -> None``: show the selected suggestion in the photographs (``None``: nothing).
    """

    finished_search = Signal(int)
    search_stopped = Signal(object)

    def __init__(self, project: Project, undo_stack: QUndoStack, solution_of: Callable[[], Any],
                 images_of: Callable[[], tuple[Any, Any]], parent: Any = None,
                 show_of: Callable[[Suggestion | None], None] | None = None) -> None:
        super().__init__(parent)
        self.show_of = show_of
        self.setWindowTitle("Suggest homologous points")
        self.project, self.undo_stack = project, undo_stack
        self.solution_of, self.images_of = solution_of, images_of
        self.items: list[Suggestion] = []
        self.result: Suggestions | None = None
        self._generation = 0
        self.searching = False
        self._task: _SearchTask | None = None

        self.features = QComboBox()
        self.features.addItems([f.upper() for f in FEATURES])
        self.count = QSpinBox()
        self.count.setRange(1, 2000)
        self.count.setValue(DEFAULT_MAX)
        self.search_button = QPushButton("Search")
        self.search_button.clicked.connect(self.search)
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setToolTip("Stop the running search (nothing is added)")
        self.cancel_button.clicked.connect(self.cancel_search)
        self.cancel_button.setEnabled(False)
        top = QHBoxLayout()
        for widget in (QLabel("Features"), self.features, QLabel("At most"), self.count, self.search_button,
                       self.cancel_button):
            top.addWidget(widget)
        top.addStretch(1)

        self.progress = QProgressBar()
        self.progress.setRange(0, 0)  # busy
        self.progress.hide()
        self.status = QLabel("Search finds feature matches inside the epipolar band, best first.")
        self.status.setWordWrap(True)

        self.table = QTableWidget(0, len(HEADERS))
        self.table.setHorizontalHeaderLabels(HEADERS)
        self.table.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.table.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().setVisible(False)
        self.table.itemSelectionChanged.connect(self._on_selection)

        self.accept_button = QPushButton("Accept (Enter)")
        self.reject_button = QPushButton("Drop (Del)")
        self.accept_all_button = QPushButton("Accept all")
        close = QPushButton("Close")
        self.accept_button.clicked.connect(self.accept_current)
        self.reject_button.clicked.connect(self.drop_current)
        self.accept_all_button.clicked.connect(self.accept_all)
        close.clicked.connect(self.close)
        buttons = QHBoxLayout()
        for widget in (self.accept_button, self.reject_button, self.accept_all_button):
            buttons.addWidget(widget)
        buttons.addStretch(1)
        buttons.addWidget(close)
        for keys, slot in (((Qt.Key.Key_Return,), self.accept_current), ((Qt.Key.Key_Enter,), self.accept_current),
                           ((Qt.Key.Key_Delete,), self.drop_current)):
            shortcut = QShortcut(QKeySequence(keys[0]), self)
            shortcut.setContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
            shortcut.activated.connect(slot)

        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(self.progress)
        layout.addWidget(self.status)
        layout.addWidget(self.table, 1)
        layout.addLayout(buttons)
        resize_within_screen(self, 1100, 460)
        self._update_buttons()

    # ------------------------------------------------------------------ the search
    def search(self) -> None:
        """Start a search off the GUI thread (a running one is superseded: its result is ignored)."""
        left, right = self.images_of()
        if left is None or right is None:
            self.status.setText("Open both photographs first: suggestions come from the images.")
            return
        if self._task is not None:
            self._task.stop.set()  # a superseded search stops too
        self._generation += 1
        self._set_searching(True)
        self.status.setText("Searching… (Cancel stops)")
        task = _SearchTask(self._generation, (left, right), list(self.project.points), self.solution_of(),
                           self.count.value(), FEATURES[self.features.currentIndex()])
        task.signals.done.connect(self._on_done)
        self._task = task
        QThreadPool.globalInstance().start(task)

    def cancel_search(self) -> None:
        """Stop the running search: the dialog is free at once; the thread returns at its next check."""
        if not self.searching or self._task is None:
            return
        self._task.stop.set()
        self._task = None
        self._generation += 1  # whatever the cancelled run still delivers is ignored
        self._set_searching(False)
        self.status.setText("Search cancelled — nothing was added." + (
            f" {len(self.items)} earlier suggestion(s) listed." if self.items else ""))

    def _set_searching(self, on: bool) -> None:
        self.searching = on
        self.progress.setVisible(on)
        self.search_button.setEnabled(not on)
        self.cancel_button.setEnabled(on)

    def _on_done(self, generation: int, result: Suggestions) -> None:
        if generation != self._generation:
            if result.cancelled:
                self.search_stopped.emit(result)
            return
        self._task = None
        self._set_searching(False)
        self.result = result
        self.items = list(result.items)
        self._fill()
        how = ("inside the 95 % epipolar band" if result.method == "band" else
               "from a robust estimate (no band yet: measure G0..G3 and at least 4 more points)")
        weak = f" Weak configuration: {result.weakness} — the first ones lift it." if result.weakness else ""
        self.status.setText(f"{len(self.items)} suggestion(s) {how}, best first — Enter accepts, Del drops.{weak}"
                            if self.items else result.message)
        self.finished_search.emit(len(self.items))

    def _fill(self) -> None:
        self.table.setRowCount(len(self.items))
        for row, s in enumerate(self.items):
            values = (f"{s.left[0]:.2f}", f"{s.left[1]:.2f}", f"{s.right[0]:.2f}", f"{s.right[1]:.2f}",
                      f"{s.score:.2f}", "" if s.epipolar_px is None else f"{s.epipolar_px:.2f}",
                      "" if s.band_px is None else f"{s.band_px:.2f}",
                      "" if s.band_reduction is None else f"{100 * s.band_reduction:.1f} %",
                      ", ".join(REASONS[r] for r in s.reasons))  # the figures: its tooltip
            for col, text in enumerate(values):
                item = QTableWidgetItem(text)
                item.setTextAlignment((Qt.AlignmentFlag.AlignLeft if col == len(values) - 1 else
                                       Qt.AlignmentFlag.AlignRight) | Qt.AlignmentFlag.AlignVCenter)
                if col == len(values) - 1:
                    item.setToolTip(s.reason)
                self.table.setItem(row, col, item)
        self.table.resizeColumnsToContents()
        if self.items:
            self.table.selectRow(0)
        self._update_buttons()

    def _on_selection(self) -> None:
        if self.show_of is not None and self.isVisible():  # a search that ends after Close rings nothing
            rows = self.table.selectionModel().selectedRows()
            self.show_of(self.items[rows[0].row()] if rows and rows[0].row() < len(self.items) else None)

    def closeEvent(self, event: Any) -> None:  # noqa: N802 (Qt override)
        self.cancel_search()  # a closed dialog searches no more (Close, the title bar)
        if self.show_of is not None:
            self.show_of(None)
        super().closeEvent(event)

    def done(self, result: int) -> None:  # Escape (reject) hides the dialog without a close event
        self.cancel_search()
        if self.show_of is not None:
            self.show_of(None)
        super().done(result)

    # ------------------------------------------------------------------ accepting
    def _current_row(self) -> int | None:
        rows = self.table.selectionModel().selectedRows()
        return rows[0].row() if rows else (0 if self.items else None)

    def _is_duplicate(self, s: Suggestion) -> bool:
        for p in self.project.points:
            for side, xy in (("left", s.left), ("right", s.right)):
                other = p.xy(side)
                if other is not None and np.hypot(other[0] - xy[0], other[1] - xy[1]) <= DUPLICATE_PX:
                    return True
        return False

    def _remove_row(self, row: int) -> None:
        # while the row goes the selection passes through the row below it (still at its old index): ring only
        # the row that ends up selected, which the next Enter accepts
        self.table.blockSignals(True)
        try:
            del self.items[row]
            self.table.removeRow(row)
            if self.items:
                self.table.selectRow(min(row, len(self.items) - 1))
        finally:
            self.table.blockSignals(False)
        self._on_selection()
        self._update_buttons()

    def accept_current(self) -> str | None:
        """Add the selected suggestion as a point (one undo step); returns its id (``None`` if nothing was added)."""
        row = self._current_row()
        if row is None:
            return None
        s = self.items[row]
        self._remove_row(row)
        if self._is_duplicate(s):
            self.status.setText("That suggestion is now within "
                                f"{DUPLICATE_PX:g} px of a measured point: not added.")
            return None
        pid = self.project.next_id()  # the operator's own numbering: the next click continues it
        self.undo_stack.push(AddPointCommand(self.project, accepted_point(s, pid)))
        hint = (f" It would make a better G3: set its role to G3 in the points table (Role column)."
                if "g3" in s.reasons else "")
        self.status.setText(f"Added {pid} (suggested) — {len(self.items)} suggestion(s) left.{hint}")
        return pid

    def drop_current(self) -> None:
        row = self._current_row()
        if row is not None:
            self._remove_row(row)
            self.status.setText(f"Dropped — {len(self.items)} suggestion(s) left.")

    def accept_all(self) -> list[str]:
        """Add every listed suggestion that is not a duplicate, as one undo step; returns their ids."""
        fresh = [s for s in self.items if not self._is_duplicate(s)]
        ids = []
        if fresh:
            self.undo_stack.beginMacro(f"Accept {len(fresh)} suggested points")
            for s in fresh:
                ids.append(self.project.next_id())
                self.undo_stack.push(AddPointCommand(self.project, accepted_point(s, ids[-1])))
            self.undo_stack.endMacro()
        self.items = []
        self.table.setRowCount(0)
        self._update_buttons()
        self.status.setText(f"Added {len(fresh)} suggested point(s).")
        return ids

    def _update_buttons(self) -> None:
        for button in (self.accept_button, self.reject_button, self.accept_all_button):
            button.setEnabled(bool(self.items))


def open_suggest_dialog(main_window: Any) -> SuggestDialog:
    """Open (or raise) the suggestion dialog of ``main_window`` and start a search."""
    dialog = getattr(main_window, "suggest_dialog", None)
    if dialog is not None and dialog.project is not main_window.project:
        dialog.close()
        dialog.deleteLater()
        dialog = None
    if dialog is None:
        def images() -> tuple[Any, Any]:
            out = []
            for side in ("left", "right"):
                pyramid = getattr(main_window.panes[side], "pyramid", None)
                out.append(None if pyramid is None else pyramid.base)
            return out[0], out[1]

        marks = {}
        for side in ("left", "right"):  # a ring on the selected suggestion, the dialog's own item
            marks[side] = pg.ScatterPlotItem(size=18, symbol="o", pen=pg.mkPen(QColor(255, 170, 0), width=2),
                                             brush=None, pxMode=True)
            marks[side].setZValue(50)
            main_window.panes[side].viewbox.addItem(marks[side])

        def show(s: Suggestion | None) -> None:
            for side, xy in (("left", None if s is None else s.left), ("right", None if s is None else s.right)):
                marks[side].setData([] if xy is None else [xy[0]], [] if xy is None else [xy[1]])
                if xy is not None:
                    main_window.panes[side].ensure_visible(*xy)

        dialog = SuggestDialog(main_window.project, main_window.undo_stack, lambda: main_window.workspace.solution,
                               images, main_window, show_of=show)
        main_window.suggest_dialog = dialog
    dialog.show()
    dialog.raise_()
    dialog.activateWindow()
    if not dialog.items and not dialog.searching:
        dialog.search()
    else:
        dialog._on_selection()  # shown again: ring the selected suggestion
    return dialog
