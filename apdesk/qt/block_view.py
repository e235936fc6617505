"""The workspace on a block: the block overview and the block mode of the main window.

:class:`BlockOverview` draws a :class:`~apdesk.project.block.Block` as the workspace holds it:

* **thumbnails** of the photographs in block order, each with its name and the number of points measured in it
  (the two shown in the panes marked ``L`` / ``R``; a double-click shows the photograph's first pair);
* **the pair graph** (:class:`PairGraph`): the photographs as nodes in a row, each pair to orient an arc coloured
  by its status — green ok, amber needs points, red failed, grey not solved — labelled with its points and rms;
  the shown pair drawn bold; a click on an arc shows that pair;
* **the pair table**: pair, points, rms, σ₀, status — :func:`apdesk.project.block.pair_status` of the workspace's
  solution of every pair, the same lines ``apdesk solve BLOCK`` prints (:func:`~apdesk.project.block.status_text`);
* **Show** a pair (or any two images), **Add pair** (the two shown), **Remove pair**, **Propose pairs** — each edit of
  the pair list one undo step on the window's stack (:mod:`apdesk.commands.block_pairs`).

:class:`BlockMode` is the main window's block mode (one object the window owns): it opens a block (its first pair
in the panes), switches the pair shown without losing the document's modified state, measures the selected point
in the other pane's image with one click (a point measured in image 1 and 2 is measured in image 3 by showing the
pair 2–3: one undo step), and draws in each pane the epipolar lines of the selected point from the block's other
photographs (:meth:`apdesk.project.workspace.Workspace.block_lines`).

Signals
-------
BlockOverview.pair_requested(object)
    ``(left, right)`` image ids the operator asked to show.
BlockOverview.pairs_edited()
    The pair list changed (added, removed, proposed): the document is modified.
PairGraph.pair_clicked(object)
    ``(left, right)`` of the arc clicked.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, QPointF, QRectF, QRunnable, QSize, Qt, QThreadPool, QTimer, Signal
from PySide6.QtGui import (QBrush, QColor, QFont, QIcon, QImage, QPainter, QPainterPath, QPen, QPixmap,
                           QUndoStack)
from PySide6.QtWidgets import (QAbstractItemView, QComboBox, QDockWidget, QHBoxLayout, QHeaderView, QLabel, QListView,
                               QListWidget, QListWidgetItem, QPushButton, QSizePolicy, QSplitter, QTabBar,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from apdesk.commands.block_pairs import (PairListCommand, add_pair_command, propose_pairs_command,
                                         remove_pair_command)
from apdesk.commands.points import MovePointCommand
from apdesk.io.images import image_size
from apdesk.project.block import (PAIR_FAILED, PAIR_NEEDS_POINTS, PAIR_NOT_SOLVED, PAIR_OK, Block, BlockPairProject,
                                  PairKey, PairStatus, pair_label, pairs_of_image, status_text)
from apdesk.project.model import SIDES, Project, ProjectError
from apdesk.project.solve import solve_project
from apdesk.project.workspace import Workspace, other_side
from apdesk.qt.image_pane import emit_from_worker
from apdesk.qt.overlays import EpipolarLineSet
from apdesk.qt.solve_runner import solve_safely

#: The colour of each pair state, in the graph and the table.
STATE_COLORS = {PAIR_OK: QColor("#51cf66"), PAIR_NEEDS_POINTS: QColor("#fcc419"), PAIR_FAILED: QColor("#ff6b6b"),
                PAIR_NOT_SOLVED: QColor("#868e96")}
#: The colour of the epipolar lines from the block's other photographs (none of the pair's own line colours).
BLOCK_LINE_COLOR = QColor("#b197fc")
THUMBNAIL_SIZE = QSize(128, 96)


def thumbnail(path: Path | None, size: QSize = THUMBNAIL_SIZE) -> QPixmap:
    """A small picture of a photograph, decoded at a reduced scale where the format allows; grey when unreadable."""
    pixmap = QPixmap(size)
    pixmap.fill(QColor("#3b3d42"))
    if path is None:
        return pixmap
    try:
        width, height = image_size(path)
    except (OSError, ValueError):
        return pixmap
    reduction = max(1, min(8, int(min(width / size.width(), height / size.height()))))
    flag = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
            8: cv2.IMREAD_REDUCED_COLOR_8}[max(r for r in (1, 2, 4, 8) if r <= reduction)]
    image = cv2.imread(str(path), flag)
    if image is None:
        return pixmap
    scale = min(size.width() / image.shape[1], size.height() / image.shape[0])
    small = cv2.resize(image, (max(1, int(image.shape[1] * scale)), max(1, int(image.shape[0] * scale))),
                       interpolation=cv2.INTER_AREA)
    rgb = np.ascontiguousarray(cv2.cvtColor(small, cv2.COLOR_BGR2RGB))
    qimage = QImage(rgb.data, rgb.shape[1], rgb.shape[0], rgb.strides[0], QImage.Format.Format_RGB888).copy()
    painter = QPainter(pixmap)
    painter.drawImage(QPointF((size.width() - rgb.shape[1]) / 2, (size.height() - rgb.shape[0]) / 2), qimage)
    painter.end()
    return pixmap


class _PairSolveSignals(QObject):
    done = Signal(object, object, object)  # key, stamp, solution


class _PairSolveTask(QRunnable):
    """One pair project (a copy) solved off the GUI thread."""

    def __init__(self, key: PairKey, project: Project, stamp: tuple[int, int]) -> None:
        super().__init__()
        self.key, self.project, self.stamp = key, project, stamp
        self.signals = _PairSolveSignals()

    def run(self) -> None:
        solution = solve_safely(lambda: solve_project(self.project))
        emit_from_worker(self.signals.done, self.key, self.stamp, solution)


class PairSolver(QObject):
    """Solves the block's stale pairs in worker threads (a pair's solve takes tens of ms: never on a click).

    :meth:`request` starts a solve of each stale pair not running yet (a copy of its pair project,
    :meth:`~apdesk.project.workspace.Workspace.pair_solve_job`); the result goes into the workspace unless an edit
    made it stale meanwhile (then the pair is asked for again by whoever still needs it).

    Signals
    -------
    busy_changed(bool)
    """

    busy_changed = Signal(bool)

    def __init__(self, workspace: Workspace, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        self._running: dict[PairKey, _PairSolveTask] = {}

    @property
    def busy(self) -> bool:
        return bool(self._running)

    def is_solving(self, key: PairKey) -> bool:
        return (key[0], key[1]) in self._running

    def request(self, keys) -> None:
        if self.workspace.block is None:
            return
        was_busy = self.busy
        for key in keys:
            key = (key[0], key[1])
            if key in self._running or self.workspace.cached_pair_solution(key) is not None:
                continue
            block = self.workspace.block
            if not all(block.has_image(i) for i in key) or key[0] == key[1]:
                continue
            project, stamp = self.workspace.pair_solve_job(key)
            task = _PairSolveTask(key, project, stamp)
            task.setAutoDelete(False)  # kept in _running until its result is in
            task.signals.done.connect(self._on_done)
            self._running[key] = task
            QThreadPool.globalInstance().start(task)
        if self.busy and not was_busy:
            self.busy_changed.emit(True)

    def _on_done(self, key: PairKey, stamp: tuple[int, int], solution) -> None:
        self._running.pop(key, None)
        if not self.workspace.store_pair_solution(key, stamp, solution):  # kept: pair_solutions_changed
            self.request([key])  # an edit came in between: solve the pair as it is now (nothing if it is gone)
        if not self._running:
            self.busy_changed.emit(False)


class PairGraph(QWidget):
    """The photographs of a block as nodes in a row and its pairs as arcs coloured by status.

    Signals
    -------
    pair_clicked(object)
        ``(left, right)`` of the arc nearest a click (within 8 px).
    """

    pair_clicked = Signal(object)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setMinimumHeight(150)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        self.block: Block | None = None
        self.statuses: dict[PairKey, PairStatus] = {}
        self.shown: PairKey | None = None

    def set_state(self, block: Block | None, statuses: list[PairStatus], shown: PairKey | None) -> None:
        self.block = block
        self.statuses = {s.key: s for s in statuses}
        self.shown = shown
        self.update()

    # ---- geometry ---------------------------------------------------------------------
    def node_positions(self) -> dict[str, QPointF]:
        """Where each photograph's node is drawn (widget pixels)."""
        if self.block is None or not self.block.images:
            return {}
        ids = self.block.image_ids
        margin = 30.0
        step = (self.width() - 2 * margin) / max(1, len(ids) - 1)
        y = self.height() - 42.0
        return {image_id: QPointF(margin + k * step if len(ids) > 1 else self.width() / 2, y)
                for k, image_id in enumerate(ids)}

    def arc_path(self, key: PairKey, nodes: dict[str, QPointF]) -> QPainterPath:
        """The arc of a pair: straight between neighbours, higher the further apart its photographs are."""
        a, b = nodes[key[0]], nodes[key[1]]
        ids = self.block.image_ids if self.block is not None else []
        span = abs(ids.index(key[0]) - ids.index(key[1])) if ids else 1
        path = QPainterPath(a)
        if span <= 1:
            path.lineTo(b)
        else:
            lift = min(self.height() - 70.0, 22.0 * span)
            path.quadTo(QPointF((a.x() + b.x()) / 2, a.y() - 2 * lift), b)
        return path

    def pair_at(self, pos: QPointF, radius: float = 8.0) -> PairKey | None:
        """The pair whose arc passes nearest ``pos`` (within ``radius`` px)."""
        if self.block is None:
            return None
        nodes = self.node_positions()
        best, best_d = None, radius
        for key in self.block.pair_keys:
            path = self.arc_path(key, nodes)
            for t in np.linspace(0.0, 1.0, 41):
                p = path.pointAtPercent(float(t))
                d = math.hypot(p.x() - pos.x(), p.y() - pos.y())
                if d < best_d:
                    best, best_d = key, d
        return best

    # ---- Qt overrides -------------------------------------------------------------------
    def mousePressEvent(self, ev) -> None:  # Qt override
        key = self.pair_at(ev.position())
        if key is not None and ev.button() == Qt.MouseButton.LeftButton:
            self.pair_clicked.emit(key)
        super().mousePressEvent(ev)

    def paintEvent(self, ev) -> None:  # Qt override
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.fillRect(self.rect(), QColor("#1e1f22"))
        if self.block is None:
            return
        nodes = self.node_positions()
        small = QFont()
        small.setPointSizeF(8.0)
        painter.setFont(small)
        for key in self.block.pair_keys:
            status = self.statuses.get(key)
            state = status.state if status is not None else PAIR_NOT_SOLVED
            pen = QPen(STATE_COLORS[state], 6.0 if key == self.shown else 2.5)
            painter.setPen(pen)
            painter.setBrush(Qt.BrushStyle.NoBrush)
            path = self.arc_path(key, nodes)
            painter.drawPath(path)
            if status is not None:
                mid = path.pointAtPercent(0.5)
                text = f"{status.points}" + (f" · {status.rms_px:.2f}" if status.rms_px is not None else "")
                painter.setPen(QColor("#e9ecef"))
                painter.drawText(QRectF(mid.x() - 40, mid.y() - 16, 80, 14), Qt.AlignmentFlag.AlignCenter, text)
        shown = set(self.shown or ())
        for image in self.block.images:
            p = nodes[image.id]
            painter.setPen(QPen(QColor("#fff23a") if image.id in shown else QColor("#adb5bd"), 2.0))
            painter.setBrush(QBrush(QColor("#343a40")))
            painter.drawEllipse(p, 9.0, 9.0)
            painter.setPen(QColor("#f1f3f5"))
            painter.drawText(QRectF(p.x() - 60, p.y() + 12, 120, 14), Qt.AlignmentFlag.AlignCenter,
                             painter.fontMetrics().elidedText(image.name, Qt.TextElideMode.ElideMiddle, 110))
        painter.end()


class BlockOverview(QWidget):
    """Thumbnails, the pair graph and the pair table of the workspace's block (see the module docstring)."""

    pair_requested = Signal(object)
    pairs_edited = Signal()

    COLUMNS = ("Pair", "Points", "rms px", "σ₀ px", "Status")

    def __init__(self, workspace: Workspace, solver: PairSolver | None = None, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        #: Where Add pair, Remove pair and Propose pairs go as undo steps (the window's; ``None``: done at once).
        self.undo_stack: QUndoStack | None = None
        self.solver = solver if solver is not None else PairSolver(workspace, self)
        self._thumbnails: dict[Path | None, QPixmap] = {}

        self.thumbnails = QListWidget()
        self.thumbnails.setViewMode(QListView.ViewMode.IconMode)
        self.thumbnails.setFlow(QListView.Flow.LeftToRight)
        self.thumbnails.setWrapping(False)
        self.thumbnails.setIconSize(THUMBNAIL_SIZE)
        self.thumbnails.setMovement(QListView.Movement.Static)
        self.thumbnails.setFixedHeight(THUMBNAIL_SIZE.height() + 52)
        self.thumbnails.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.thumbnails.itemDoubleClicked.connect(
            lambda item: self.show_image(item.data(Qt.ItemDataRole.UserRole)))
        self.graph = PairGraph()
        self.graph.pair_clicked.connect(self.pair_requested.emit)
        self.table = QTableWidget(0, len(self.COLUMNS))
        self.table.setHorizontalHeaderLabels(self.COLUMNS)
        self.table.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.table.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(0, QHeaderView.ResizeMode.ResizeToContents)
        header.setSectionResizeMode(len(self.COLUMNS) - 1, QHeaderView.ResizeMode.Stretch)
        self.table.cellDoubleClicked.connect(lambda row, _col: self._show_row(row))

        self.show_button = QPushButton("Show pair")
        self.show_button.setToolTip("Show the pair selected in the table in the two panes")
        self.show_button.clicked.connect(lambda: self._show_row(self.table.currentRow()))
        self.left_box, self.right_box = QComboBox(), QComboBox()
        self.show_images_button = QPushButton("Show images")
        self.show_images_button.setToolTip("Show any two photographs of the block in the left and right panes")
        self.show_images_button.clicked.connect(self._show_chosen_images)
        self.add_button = QPushButton("Add pair")
        self.add_button.setToolTip("Orient the two photographs shown as a pair of the block")
        self.add_button.clicked.connect(self.add_shown_pair)
        self.remove_button = QPushButton("Remove pair")
        self.remove_button.clicked.connect(self.remove_selected_pair)
        self.propose_button = QPushButton("Propose pairs")
        self.propose_button.setToolTip("Add the neighbours in the image order and the photographs sharing "
                                       "at least 8 points")
        self.propose_button.clicked.connect(self.propose)
        self.summary = QLabel("")

        choose = QHBoxLayout()
        for widget in (self.show_button, QLabel("or"), self.left_box, self.right_box, self.show_images_button):
            choose.addWidget(widget)
        choose.addStretch(1)
        edit = QHBoxLayout()
        for widget in (self.add_button, self.remove_button, self.propose_button):
            edit.addWidget(widget)
        edit.addStretch(1)
        pictures = QWidget()
        left = QVBoxLayout(pictures)
        left.setContentsMargins(0, 0, 0, 0)
        left.addWidget(self.thumbnails)
        left.addWidget(self.graph, 1)
        pairs = QWidget()
        right = QVBoxLayout(pairs)
        right.setContentsMargins(0, 0, 0, 0)
        right.addWidget(self.table, 1)
        right.addLayout(choose)
        right.addLayout(edit)
        right.addWidget(self.summary)
        self.splitter = QSplitter(Qt.Orientation.Horizontal)
        self.splitter.addWidget(pictures)
        self.splitter.addWidget(pairs)
        self.splitter.setStretchFactor(0, 1)
        self.splitter.setStretchFactor(1, 1)
        self.splitter.setChildrenCollapsible(False)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(self.splitter)

        self._refresh_timer = QTimer(self)
        self._refresh_timer.setSingleShot(True)
        self._refresh_timer.setInterval(0)  # coalesce the edits of one click
        self._refresh_timer.timeout.connect(self.refresh)
        events = workspace.events
        events.block_changed.connect(lambda _block: self.rebuild())
        events.pair_changed.connect(lambda _key: self.schedule_refresh())
        events.pair_solutions_changed.connect(self.schedule_refresh)
        self.rebuild()

    # ---- what is shown ----------------------------------------------------------------
    @property
    def block(self) -> Block | None:
        return self.workspace.block

    def schedule_refresh(self) -> None:
        if not self._refresh_timer.isActive():
            self._refresh_timer.start()

    def rebuild(self) -> None:
        """Another block: thumbnails and image choices anew, then :meth:`refresh`."""
        block = self.block
        self.thumbnails.clear()
        for box in (self.left_box, self.right_box):
            box.clear()
        if block is not None:
            for image in block.images:
                if image.path not in self._thumbnails:
                    self._thumbnails[image.path] = thumbnail(image.path)
                item = QListWidgetItem(QIcon(self._thumbnails[image.path]), image.name)
                item.setData(Qt.ItemDataRole.UserRole, image.id)
                self.thumbnails.addItem(item)
                for box in (self.left_box, self.right_box):
                    box.addItem(image.name, image.id)
        self.refresh()

    def refresh(self) -> None:
        """Statuses, graph, table, thumbnail captions from the workspace now."""
        block = self.block
        statuses = self.workspace.pair_statuses(solve=False)
        self.solver.request([s.key for s in statuses if s.state == PAIR_NOT_SOLVED])
        shown = self.workspace.pair_key
        self.graph.set_state(block, statuses, shown)
        self.table.setRowCount(len(statuses))
        for row, status in enumerate(statuses):
            values = (pair_label(block, status.key), str(status.points),
                      "" if status.rms_px is None else f"{status.rms_px:.3f}",
                      "" if status.sigma0_px is None else f"{status.sigma0_px:.3f}",
                      self._state_text(status))
            for column, value in enumerate(values):
                item = QTableWidgetItem(value)
                item.setData(Qt.ItemDataRole.UserRole, status.key)
                if column == len(values) - 1:
                    item.setForeground(QBrush(STATE_COLORS[status.state]))
                    item.setToolTip(status_text(status))
                if status.key == shown:
                    font = item.font()
                    font.setBold(True)
                    item.setFont(font)
                self.table.setItem(row, column, item)
        if block is not None:
            for row in range(self.thumbnails.count()):
                item = self.thumbnails.item(row)
                image_id = item.data(Qt.ItemDataRole.UserRole)
                mark = ""
                if shown is not None and image_id in shown:
                    mark = "L · " if image_id == shown[0] else "R · "
                item.setText(f"{mark}{block.image(image_id).name}\n{len(block.points_in(image_id))} points")
            counts = {state: sum(1 for s in statuses if s.state == state) for state in STATE_COLORS}
            self.summary.setText(f"{len(block.images)} photographs, {len(block)} points, {len(statuses)} pairs: "
                                 + ", ".join(f"{n} {state}" for state, n in counts.items() if n))
            if shown is not None:
                for box, image_id in ((self.left_box, shown[0]), (self.right_box, shown[1])):
                    box.setCurrentIndex(max(0, box.findData(image_id)))
        else:
            self.summary.setText("")

    def _state_text(self, status: PairStatus) -> str:
        if status.state == PAIR_NOT_SOLVED and self.solver.is_solving(status.key):
            return "solving…"
        return status.state if not status.code or status.state == PAIR_OK else f"{status.state}: {status.message}"

    def status_of(self, key: PairKey) -> PairStatus | None:
        for status in self.workspace.pair_statuses(solve=False):
            if status.key == tuple(key):
                return status
        return None

    # ---- actions ------------------------------------------------------------------------
    def _show_row(self, row: int) -> None:
        item = self.table.item(row, 0) if row >= 0 else None
        if item is not None:
            self.pair_requested.emit(tuple(item.data(Qt.ItemDataRole.UserRole)))

    def show_image(self, image_id: str) -> None:
        """A double-click on a thumbnail: its first pair of the block, else it with its neighbour in the order."""
        block = self.block
        if block is None or not block.has_image(image_id):
            return
        pairs = pairs_of_image(block, image_id)
        if pairs:
            self.pair_requested.emit(pairs[0])
            return
        ids = block.image_ids
        k = ids.index(image_id)
        partner = ids[k + 1] if k + 1 < len(ids) else ids[k - 1]
        self.pair_requested.emit((image_id, partner) if ids.index(partner) > k else (partner, image_id))

    def _show_chosen_images(self) -> None:
        left, right = self.left_box.currentData(), self.right_box.currentData()
        if left is not None and right is not None and left != right:
            self.pair_requested.emit((left, right))

    def add_shown_pair(self) -> None:
        """Add the pair shown in the panes (one undo step)."""
        key = self.workspace.pair_key
        if self.block is not None and key is not None:
            self._edit(add_pair_command, self.block, key)

    def remove_selected_pair(self) -> None:
        """Remove the pair selected in the table (one undo step: undo puts it back in its place)."""
        item = self.table.item(self.table.currentRow(), 0) if self.table.currentRow() >= 0 else None
        if item is not None and self.block is not None:
            self._edit(remove_pair_command, self.block, tuple(item.data(Qt.ItemDataRole.UserRole)))

    def propose(self) -> None:
        """Add the proposed pairs the block does not orient yet (:func:`apdesk.project.block.propose_pairs`;
        one undo step)."""
        if self.block is not None:
            self._edit(propose_pairs_command, self.block)

    def _edit(self, make_command, *args) -> None:
        """Push a pair-list edit on :attr:`undo_stack` (without one: do it); a refusal does nothing."""
        try:
            command = make_command(*args)
        except ProjectError:
            return  # nothing to add (the pair is there already) or to remove
        if self.undo_stack is not None:
            self.undo_stack.push(command)
        else:
            command.redo()
        self.pairs_edited.emit()
        self.refresh()


class BlockMode:
    """The block mode of the main window (see the module docstring); the window owns one.

    Parameters
    ----------
    window : MainWindow
        Uses its ``workspace``, ``panes``, ``undo_stack``, ``set_project``, ``is_modified``, ``mark_dirty``,
        ``push_edit``, ``select_point``, ``show_message`` and the dock area.
    """

    def __init__(self, window) -> None:
        self.window = window
        self.workspace: Workspace = window.workspace
        self.solver = PairSolver(self.workspace, window)
        self.overview = BlockOverview(self.workspace, self.solver)
        self.overview.pair_requested.connect(self.show_pair)
        self.overview.undo_stack = window.undo_stack  # pair-list edits are undo steps (and make it modified)
        self.dock = QDockWidget("Block", window)
        self.dock.setObjectName("blockDock")
        self.dock.setWidget(self.overview)
        self.dock.setVisible(False)
        self._docked = False  # added to the window with the first block: a pair project's layout stays as it was
        self.lines = {side: EpipolarLineSet() for side in SIDES}
        for side, item in self.lines.items():
            pen = pg.mkPen(BLOCK_LINE_COLOR, width=1.6)
            pen.setCosmetic(True)
            item.setPen(pen)
            item.setZValue(10.5)
            window.panes[side].viewbox.addItem(item, ignoreBounds=True)
        self._lines_timer = QTimer(window)
        self._lines_timer.setSingleShot(True)
        self._lines_timer.setInterval(0)
        self._lines_timer.timeout.connect(self.update_lines)
        events = self.workspace.events
        events.block_changed.connect(self._on_block_changed)
        events.selection_changed.connect(lambda *_: self._lines_timer.start())
        events.solution_changed.connect(lambda *_: self._lines_timer.start())
        events.pair_solutions_changed.connect(self._lines_timer.start)
        for pane in window.panes.values():
            pane.image_loaded.connect(lambda *_: self._lines_timer.start())

    @property
    def active(self) -> bool:
        return self.workspace.block is not None

    # ---- the document -------------------------------------------------------------------
    def open_block(self, block: Block, key: PairKey | None = None) -> None:
        """Show ``block`` (a new document: the undo history starts empty), its first pair unless ``key``."""
        if key is None:
            key = block.pair_keys[0] if block.pairs else tuple(block.image_ids[:2])
        if len(key) != 2:
            raise ValueError("a block needs two photographs to show")
        self.window.set_project(BlockPairProject(block, key))

    def show_pair(self, key: PairKey) -> None:
        """Show another pair (or any two photographs) of the block; the block keeps every measurement.

        The undo history is the shown pair's (it starts anew), but the edits of the pair list done so far stay
        undo steps (:meth:`PairListCommand.done_already`); whether the block has unsaved changes is kept.
        """
        block = self.workspace.block
        if block is None:
            return
        key = (str(key[0]), str(key[1]))
        if key == self.workspace.pair_key:
            return
        if not block.has_pair(key) and block.has_pair((key[1], key[0])):
            key = (key[1], key[0])
        modified = self.window.is_modified()
        stack = self.window.undo_stack
        pair_list_edits = [PairListCommand.done_already(stack.command(i)) for i in range(stack.index())
                           if isinstance(stack.command(i), PairListCommand)]
        self.window.set_project(BlockPairProject(block, key))
        for command in pair_list_edits:
            stack.push(command)
        if modified:
            self.window.mark_dirty()
        else:
            stack.setClean()  # saved with these edits
        self.window.show_message(f"Showing {pair_label(block, key)}")

    def _on_block_changed(self, block: Block | None) -> None:
        if block is not None and not self._docked:
            self.window.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.dock)
            self.window.tabifyDockWidget(self.window.points_dock, self.dock)  # beside the points: panes keep height
            self._docked = True
        self.dock.setVisible(block is not None)
        if block is not None:
            self.bring_to_front()
            QTimer.singleShot(0, self.bring_to_front)  # again once the window is shown (the tab bar exists)

    def bring_to_front(self) -> None:
        """The Block tab in front of the Points tab (``raise_`` alone does not, before the window was shown)."""
        self.dock.raise_()
        for bar in self.window.findChildren(QTabBar):
            for index in range(bar.count()):
                if bar.tabText(index) == self.dock.windowTitle():
                    bar.setCurrentIndex(index)
        self.update_lines()

    def title(self) -> str | None:
        """The window title's document part in block mode: ``"strip.apdesk.json — 001.jpg – 002.jpg"``."""
        block = self.workspace.block
        if block is None or self.workspace.pair_key is None:
            return None
        name = block.path.name if block.path else "untitled block"
        return f"{name} — {pair_label(block, self.workspace.pair_key)}"

    # ---- measuring --------------------------------------------------------------------
    def awaited_point(self) -> tuple[str, str] | None:
        """``(point id, side)``: the selected point, measured in the other pane's photograph only, awaits a click."""
        if not self.active or self.workspace.pending is not None:
            return None
        point = self.workspace.selected_point()
        if point is None:
            return None
        for side in SIDES:
            if point.xy(side) is None and point.xy(other_side(side)) is not None:
                return point.id, side
        return None

    def handle_click(self, side: str, xy: tuple[float, float]) -> bool:
        """A click measuring the awaited point in this pane (one undo step); ``False``: not for the block mode."""
        awaited = self.awaited_point()
        if awaited is None or awaited[1] != side:
            return False
        point_id = awaited[0]
        if self.window.push_edit(MovePointCommand, self.workspace.project, point_id, side, xy) is None:
            block = self.workspace.block
            self.window.show_message(f"Point {point_id} measured in {self._image_name(side)} — now in "
                                     f"{len(block.images_of(point_id))} photographs of the block")
        return True

    def banner_text(self) -> str | None:
        """What the banner says while a point awaits its click in the other photograph (``None``: nothing)."""
        awaited = self.awaited_point()
        if awaited is None:
            return None
        point_id, side = awaited
        block = self.workspace.block
        others = len(self.workspace.block_lines(point_id, side, solve=False))
        where = ", ".join(block.image(i).name for i in block.images_of(point_id))
        lines = f" on the violet line{'s' if others > 1 else ''} from the other photographs" if others else ""
        return (f"Click point {point_id} in the {side} image ({self._image_name(side)}){lines} — measured in "
                f"{where}   (Esc: a new point instead)")

    def deselect(self) -> bool:
        """Esc in block mode: forget the awaited point (the next click begins a new one)."""
        if self.awaited_point() is None:
            return False
        self.workspace.select(None)
        return True

    def _image_name(self, side: str) -> str:
        key = self.workspace.pair_key
        return self.workspace.block.image(key[0] if side == "left" else key[1]).name

    # ---- the lines from the other photographs ---------------------------------------------
    def update_lines(self) -> None:
        """In each pane, the selected point's epipolar lines from the block's other photographs (violet)."""
        point = self.workspace.selected_point() if self.active else None
        for side in SIDES:
            if point is not None:  # the pairs not solved since the last edit are solved off the GUI thread
                self.solver.request(self.workspace.block_line_pairs(point.id, side))
            lines = [line for _source, line in self.workspace.block_lines(point.id, side, solve=False)] if point else []
            pane = self.window.panes[side]
            if lines:
                self.lines[side].set_lines(lines, pane.image_rect())
            else:
                self.lines[side].setVisible(False)
        self.window.refresh_banner()
