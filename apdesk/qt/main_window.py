"""The measurement workspace: two photographs, the points, the live solution.

The window owns the one :class:`QUndoStack`; every edit of the points is an undo
command of :mod:`apdesk.commands.points`. The project's ``points_changed`` event
re-solves the orientation at once (``solve_project`` takes well under a millisecond
for a few hundred points, so it runs in the GUI thread) and the result goes to the
results panel, the table and the overlays (epipolar lines, epipoles, flags).

Measuring flow
--------------
1. Basic points G0..G3, guided by the banner ("Click G0 in the left image").
2. Homologous points: click in one image, then in the other; ids come from
   ``Project.next_id()``. While the pair is half-made, the other image shows the
   epipolar line of the first click and the predicted partner position. Esc cancels.
A click on a marker selects the point (Ctrl+click measures there anyway); dragging a
marker moves it (one undo step per drag); arrow keys nudge the selected point
(Shift: 0.1 px).
"""

from __future__ import annotations

import copy
import importlib
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PySide6.QtCore import QObject, QPointF, QRunnable, QSettings, QSize, Qt, QThreadPool, QTimer, Signal
from PySide6.QtGui import QAction, QFont, QKeySequence, QUndoStack
from PySide6.QtWidgets import (QDockWidget, QFileDialog, QInputDialog, QLabel, QMainWindow, QMessageBox,
                               QProgressBar, QSizePolicy, QSplitter, QStyle, QToolButton, QUndoView, QVBoxLayout,
                               QWidget)

from apdesk.commands.document import SetImageCommand, SetSettingCommand
from apdesk.commands.points import (AddPointCommand, MovePointCommand, RemovePointCommand, RenamePointCommand,
                                    SetCheckCommand, new_drag_id, push_edit)
from apdesk.core.misclick import MIN_POINTS_TO_CHECK, NOT_ENOUGH_REDUNDANCY
from apdesk.project.model import SIDES, Point, Project
from apdesk.qt import settings as prefs
from apdesk.qt.image_pane import ImagePane, is_image_file
from apdesk.qt.overlays import Marker, predict_partner
from apdesk.qt.recovery import Autosaver, find_recovery

#: Points needed for a solution (basic points included) and the recommended number
#: (from which on the mis-click check runs).
MIN_POINTS = 8
RECOMMENDED_POINTS = MIN_POINTS_TO_CHECK
#: Measured positions are kept to 1/1000 px (no float noise such as 17.060000000000002 in files).
MEASURED_DECIMALS = 3
PROJECT_SUFFIX = ".apdesk.json"
#: Project settings of the scanner resolution (display only: coordinates in mm).
SCANNER_KEYS = ("pixel_size_um", "scan_dpi")
#: The Fine-tune dock's settings (undo steps, apdesk.qt.refine_ui); the solve does not use them.
REFINE_KEYS = ("refine_by_correlation", "refine_parameters")
#: A solve slower than this (ms) moves to a worker thread.
SOLVE_IN_GUI_MS = 5.0
#: Photograph formats whose size :func:`apdesk.io.images.image_size` reads from the header.
HEADER_SIZED_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
IMAGE_FILTER = "Images (*.tif *.tiff *.png *.jpg *.jpeg *.bmp);;All files (*)"

_BANNER_STYLES = {
    "guide": "background: #1f4e79; color: white;",
    "pending": "background: #2e6b34; color: white;",
    "ok": "background: #263238; color: #c8e6c9;",
    "warn": "background: #8a5a00; color: white;",
    "error": "background: #8b1e1e; color: white;",
}


def format_scalar(value: float) -> str:
    """A setting value without trailing zeros (``12.5``, ``2400``)."""
    return f"{float(value):.6g}"


def scanner_resolution_from_text(text: str) -> tuple[str, float] | None:
    """Parse the scanner resolution typed by the operator.

    ``"12.5"``, ``"12.5 µm"``, ``"12.5 um"`` → ``("pixel_size_um", 12.5)``;
    ``"2400 dpi"`` → ``("scan_dpi", 2400.0)``; ``""`` → ``None`` (no resolution).

    Raises
    ------
    ValueError
        With a message naming the problem (not a number, not positive, unknown unit).
    """
    t = text.strip().lower().replace(",", ".")
    if not t:
        return None
    key = "pixel_size_um"
    for unit, unit_key in (("dpi", "scan_dpi"), ("µm", "pixel_size_um"), ("um", "pixel_size_um"),
                           ("μm", "pixel_size_um")):
        if t.endswith(unit):
            t, key = t[: -len(unit)].strip(), unit_key
            break
    try:
        value = float(t)
    except ValueError:
        raise ValueError(f"{text.strip()!r} is not a number of µm or dpi") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text.strip()!r}: the resolution must be a positive number")
    return key, value


def other_side(side: str) -> str:
    return "right" if side == "left" else "left"


@dataclass
class PendingPair:
    """A half-made homologous pair: measured on ``side`` only, not in the project yet."""

    side: str
    xy: tuple[float, float]
    point_id: str
    role: str | None


def _solve(project: Project):
    """``solve_project`` of FORMATS, or ``None`` when that module is not available."""
    try:
        from apdesk.project.solve import solve_project
    except ModuleNotFoundError:
        return None
    return solve_project(project)


def _optional(module: str, name: str):
    """An attribute of a module of another engineer, ``None`` when (not yet) present."""
    try:
        return getattr(importlib.import_module(module), name)
    except ModuleNotFoundError:
        return None
    except AttributeError:
        return None


def measured_xy(x: float, y: float) -> tuple[float, float]:
    """A clicked / dragged / nudged position as stored: rounded to 1/1000 px.

    Sub-pixel view mapping and repeated nudges leave float noise (``17.060000000000002``);
    rounding where the position enters the model keeps what the operator sees equal to
    what the file holds.
    """
    return round(float(x), MEASURED_DECIMALS), round(float(y), MEASURED_DECIMALS)


def _finite_xy(value: Any) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        x, y = float(value[0]), float(value[1])
    except (TypeError, ValueError, IndexError):
        return None
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None


def _unopenable_image(path: Path) -> str | None:
    """Why ``path`` cannot be a photograph, judged from its header; ``None`` when it may be one.

    Header checks only (PNG, JPEG, TIFF, BMP sizes; other formats would be decoded here, in the
    GUI thread, so they are only checked to exist); damage further into the file is found by the
    pane's loader.
    """
    from apdesk.io.errors import ImageError  # FORMATS
    from apdesk.io.images import MAX_IMAGE_PIXELS, image_size

    if path.suffix.lower() not in HEADER_SIZED_SUFFIXES:
        return None if path.is_file() else "no such image file"
    try:
        width, height = image_size(path)
    except (ImageError, OSError) as exc:
        message = getattr(exc, "message", None) or str(exc)
        return message.removeprefix(f"{path}: ")
    if width * height > MAX_IMAGE_PIXELS:
        return f"{width} x {height} pixels exceeds the limit of {MAX_IMAGE_PIXELS / 1e6:.0f} megapixels"
    return None


class ElidedLabel(QLabel):
    """A one-line label that never widens its layout: too long a text ends in "…".

    :meth:`text` is the full text (also the tooltip); the label paints the part that fits.
    """

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._full = ""
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)

    def setText(self, text: str) -> None:  # Qt override
        self._full = text
        self.setToolTip(text.strip())
        self._elide()

    def text(self) -> str:  # Qt override
        return self._full

    def minimumSizeHint(self) -> QSize:  # Qt override
        return QSize(0, super().minimumSizeHint().height())

    def resizeEvent(self, ev) -> None:  # Qt override
        super().resizeEvent(ev)
        self._elide()

    def _elide(self) -> None:
        width = self.contentsRect().width() - 24  # the style sheet's side padding
        shown = self.fontMetrics().elidedText(self._full, Qt.TextElideMode.ElideRight, max(width, 0))
        QLabel.setText(self, shown)


class _SolverCrash:
    """Stands in for a solution when the solver raised: tests false, says why."""

    error_code = "solver_error"

    def __init__(self, message: str) -> None:
        self.error_message = message

    def __bool__(self) -> bool:
        return False


def _snapshot(project: Project) -> Project:
    """A detached copy of what the solve reads (points are immutable; settings copied)."""
    copy_ = Project(images=dict(project.images), settings=copy.deepcopy(project.settings))
    copy_.replace_points(project.points)
    return copy_


class _SolveSignals(QObject):
    done = Signal(object, float)  # solution, milliseconds


class _SolveTask(QRunnable):
    """One solve of a project snapshot off the GUI thread."""

    def __init__(self, project: Project, solve) -> None:
        super().__init__()
        self.project = project
        self.solve = solve
        self.signals = _SolveSignals()

    def run(self) -> None:
        t0 = time.perf_counter()
        solution = self.solve(self.project)
        self.signals.done.emit(solution, (time.perf_counter() - t0) * 1e3)


class MainWindow(QMainWindow):
    """The apdesk main window.

    Parameters
    ----------
    settings : QSettings, optional
        Preferences store (default :func:`apdesk.qt.settings.app_settings`).
    persistent : bool
        Remember layout / recent files and autosave (False for ``--screenshot``).

    Signals
    -------
    solved(object)
        The new solution after every re-solve (``None`` without a solver).
    images_ready()
        Both panes finished loading (successfully or not).
    """

    solved = Signal(object)
    images_ready = Signal()

    def __init__(self, settings: QSettings | None = None, persistent: bool = True) -> None:
        super().__init__()
        self.settings = settings if settings is not None else prefs.app_settings()
        self.persistent = persistent
        self.project = Project()
        self.undo_stack = QUndoStack(self)
        self.solution: Any = None
        self.solve_ms: float = 0.0
        self.selected_id: str | None = None
        self.pending: PendingPair | None = None
        self.show_all_lines = False
        self._dirty = False  # changes outside the undo stack (images, recovered file)
        self._drag_ids: dict[tuple[str, str], int] = {}
        self._nudge: tuple[str, str, int, float] | None = None
        self._hover: tuple[str, float, float] | None = None
        self._table = None
        self._results = None
        self._solve_in_worker = False
        self._solve_task: _SolveTask | None = None
        self._solve_again = False
        self._solve_source: Project | None = None
        self.refine_panel = None
        self._message = ""

        self.setWindowTitle("apdesk")
        self.setAcceptDrops(True)
        self.setDockOptions(QMainWindow.DockOption.AnimatedDocks | QMainWindow.DockOption.AllowTabbedDocks)

        self.panes = {side: ImagePane(side) for side in SIDES}
        self.splitter = QSplitter(Qt.Orientation.Horizontal)
        for side in SIDES:
            self.splitter.addWidget(self.panes[side])
        self.splitter.setChildrenCollapsible(False)
        self.splitter.setSizes([1, 1])

        self.banner = ElidedLabel()
        self.banner.setObjectName("banner")
        font = QFont()
        font.setPointSizeF(12.5)
        font.setBold(True)
        self.banner.setFont(font)
        # one line, fixed height: a banner that re-wraps would shift the panes under the cursor
        self.banner.setFixedHeight(34)
        self.banner.setWordWrap(False)

        central = QWidget()
        layout = QVBoxLayout(central)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addWidget(self.banner)
        layout.addWidget(self.splitter, 1)
        self.setCentralWidget(central)

        self._build_status_bar()
        self._build_docks()
        self._build_actions()
        self._build_menus_and_toolbar()
        self._connect_panes()

        self._hover_timer = QTimer(self)
        self._hover_timer.setSingleShot(True)
        self._hover_timer.setInterval(0)  # coalesce all moves queued before the next paint
        self._hover_timer.timeout.connect(self._apply_hover)

        self.autosaver = Autosaver(prefs.recovery_directory(self.settings), lambda: self.project,
                                   self.is_modified, parent=self)
        if persistent:
            self.autosaver.start()
        self.undo_stack.cleanChanged.connect(self._update_title)
        self.resize(1600, 1000)
        if persistent:
            prefs.restore_window_layout(self.settings, self)
        self.set_project(Project())

    # ------------------------------------------------------------------ building
    def _build_status_bar(self) -> None:
        bar = self.statusBar()
        self.coord_label = QLabel("")
        self.coord_label.setMinimumWidth(420)
        mono = QFont("monospace")
        mono.setStyleHint(QFont.StyleHint.Monospace)
        self.coord_label.setFont(mono)
        self.solve_label = QLabel("")
        self.refine_label = QLabel("")  # the last correlation fine-tune
        self.scanner_label = QLabel("")
        self.scanner_label.setToolTip("Scanner resolution (View ▸ Scanner resolution…)")
        self.progress = QProgressBar()
        self.progress.setRange(0, 0)  # busy until the loader has a figure (decoding)
        self.progress.setMaximumWidth(180)
        self.progress.setFormat("loading %p %")
        self.progress.setVisible(False)
        self.cancel_load_button = QToolButton()
        self.cancel_load_button.setText("Cancel")
        self.cancel_load_button.setToolTip("Stop loading the photographs")
        self.cancel_load_button.clicked.connect(self.cancel_loading)
        self.cancel_load_button.setVisible(False)
        bar.addPermanentWidget(self.refine_label)
        bar.addPermanentWidget(self.solve_label)
        bar.addPermanentWidget(self.scanner_label)
        bar.addPermanentWidget(self.progress)
        bar.addPermanentWidget(self.cancel_load_button)
        bar.addPermanentWidget(self.coord_label)

    def _build_docks(self) -> None:
        self.points_dock = QDockWidget("Points", self)
        self.points_dock.setObjectName("pointsDock")
        self.results_dock = QDockWidget("Solution", self)
        self.results_dock.setObjectName("resultsDock")
        self.refine_dock = QDockWidget("Fine-tune", self)
        self.refine_dock.setObjectName("refineDock")
        results_cls = _optional("apdesk.qt.results_panel", "ResultsPanel")
        if results_cls is not None:
            self._results = results_cls()
            if hasattr(self._results, "point_activated"):
                self._results.point_activated.connect(lambda pid: self.select_point(pid, centre=True))
            self.results_dock.setWidget(self._results)
        else:
            self.results_dock.setWidget(QLabel("  (results panel not available)"))
        history_cls = _optional("apdesk.qt.undo_view", "UndoHistoryDock")
        if history_cls is not None:
            self.history_dock = history_cls(self.undo_stack, self)
        else:
            self.history_dock = QDockWidget("Undo history", self)
            self.history_dock.setObjectName("historyDock")
            self.history_dock.setWidget(QUndoView(self.undo_stack))
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.points_dock)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.results_dock)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.history_dock)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.refine_dock)
        self.splitDockWidget(self.points_dock, self.history_dock, Qt.Orientation.Horizontal)
        self.tabifyDockWidget(self.history_dock, self.refine_dock)
        self.history_dock.raise_()
        self.resizeDocks([self.points_dock, self.history_dock], [1000, 260], Qt.Orientation.Horizontal)
        self.resizeDocks([self.points_dock], [230], Qt.Orientation.Vertical)
        self.resizeDocks([self.results_dock], [440], Qt.Orientation.Horizontal)

    def _action(self, text: str, slot, shortcut=None, checkable: bool = False, tip: str = "",
                icon: QStyle.StandardPixmap | None = None) -> QAction:
        action = QAction(text, self)
        if shortcut is not None:
            action.setShortcut(QKeySequence(shortcut))
        if icon is not None:
            action.setIcon(self.style().standardIcon(icon))
        action.setCheckable(checkable)
        if tip:
            action.setStatusTip(tip)
            action.setToolTip(tip)
        if checkable:
            action.toggled.connect(slot)
        else:
            action.triggered.connect(lambda _checked=False: slot())
        return action

    def _build_actions(self) -> None:
        sp = QStyle.StandardPixmap
        self.act_new = self._action("&New project", self.new_project, QKeySequence.StandardKey.New,
                                    tip="Start an empty project (asks to save unsaved changes)")
        self.act_open = self._action("&Open project…", self.open_project_dialog, QKeySequence.StandardKey.Open,
                                     icon=sp.SP_DialogOpenButton, tip="Open a project (.apdesk.json)")
        self.act_open_left = self._action("Open &left image…", lambda: self.open_image_dialog("left"))
        self.act_open_right = self._action("Open &right image…", lambda: self.open_image_dialog("right"))
        self.act_save = self._action("&Save", self.save, QKeySequence.StandardKey.Save,
                                     icon=sp.SP_DialogSaveButton, tip="Save the project")
        self.act_save_as = self._action("Save &as…", self.save_as, QKeySequence("Ctrl+Shift+S"))
        self.act_import_csv = self._action("&Import point CSV…", self.import_points_dialog)
        self.act_export_csv = self._action("&Export point CSV…", self.export_points_dialog)
        self.act_export_normal = self._action("Export &normal case…", self.open_export_dialog,
                                              tip="Export the epipolar (normal-case) pair")
        self.act_quit = self._action("&Quit", self.close, QKeySequence.StandardKey.Quit)

        self.act_undo = self.undo_stack.createUndoAction(self, "&Undo")
        self.act_undo.setShortcut(QKeySequence("Ctrl+Z"))
        self.act_undo.setIcon(self.style().standardIcon(sp.SP_ArrowBack))
        self.act_redo = self.undo_stack.createRedoAction(self, "&Redo")
        self.act_redo.setShortcut(QKeySequence("Ctrl+Shift+Z"))
        self.act_redo.setIcon(self.style().standardIcon(sp.SP_ArrowForward))
        self.act_delete = self._action("&Delete point", self.delete_selected, QKeySequence.StandardKey.Delete)
        self.act_rename = self._action("Re&name point…", self.rename_selected, QKeySequence("F2"))
        self.act_check = self._action("Toggle &check point", self.toggle_check_selected, QKeySequence("Ctrl+K"),
                                      tip="Check points are excluded from the solve; their residual is shown")
        self.act_cancel = self._action("Cancel half-made pair", self.cancel_pending, QKeySequence("Esc"))

        self.act_fit = self._action("&Fit", self.fit_all, QKeySequence("Ctrl+0"), tip="Show the whole images")
        self.act_one = self._action("&1:1", self.one_to_one_all, QKeySequence("Ctrl+1"),
                                    tip="One image pixel per screen pixel")
        self.act_loupe = self._action("&Loupe", self.set_loupe, QKeySequence("L"), checkable=True,
                                      tip="Magnifier around the cursor")
        self.act_crosshair = self._action("Long &crosshair", self.set_long_crosshair, QKeySequence("X"),
                                          checkable=True, tip="Full-length crosshair at the cursor")
        self.act_all_lines = self._action("Show &all epipolar lines", self.set_show_all_lines, QKeySequence("E"),
                                          checkable=True, tip="Draw the epipolar line of every point")
        self.act_fine_tune = self._action("&Fine-tune by correlation", self.set_fine_tune, QKeySequence("F"),
                                          checkable=True,
                                          tip="Move the second click of a pair to the best correlation match "
                                              "(options in the Fine-tune dock)")
        self.act_scanner = self._action("Scanner &resolution…", self.scanner_resolution_dialog,
                                        tip="Pixel size (µm) or scan resolution (dpi): the status bar "
                                            "shows coordinates in mm as well")
        self.act_single_photo = self._action("&Single photograph…", self.open_single_photo,
                                             tip="8-parameter transformation / resection of one photograph")

        # One-key shortcuts act on the image panes only, so that typing, Delete, F2 and
        # Esc keep their meaning in the points table and its editors.
        for action in (self.act_delete, self.act_rename, self.act_check, self.act_cancel,
                       self.act_loupe, self.act_crosshair, self.act_all_lines, self.act_fine_tune):
            action.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
            self.splitter.addAction(action)

    def _build_menus_and_toolbar(self) -> None:
        menu = self.menuBar()
        file_menu = menu.addMenu("&File")
        file_menu.addActions([self.act_new, self.act_open])
        self.recent_menu = file_menu.addMenu("Recent &files")
        file_menu.addSeparator()
        file_menu.addActions([self.act_open_left, self.act_open_right])
        file_menu.addSeparator()
        file_menu.addActions([self.act_save, self.act_save_as])
        file_menu.addSeparator()
        file_menu.addActions([self.act_import_csv, self.act_export_csv, self.act_export_normal])
        file_menu.addSeparator()
        file_menu.addAction(self.act_quit)
        self._update_recent_menu()

        edit_menu = menu.addMenu("&Edit")
        edit_menu.addActions([self.act_undo, self.act_redo])
        edit_menu.addSeparator()
        edit_menu.addActions([self.act_delete, self.act_rename, self.act_check, self.act_cancel])
        edit_menu.addSeparator()
        edit_menu.addAction(self.act_fine_tune)

        view_menu = menu.addMenu("&View")
        view_menu.addActions([self.act_fit, self.act_one])
        view_menu.addSeparator()
        view_menu.addActions([self.act_loupe, self.act_crosshair, self.act_all_lines])
        view_menu.addSeparator()
        view_menu.addAction(self.act_scanner)
        view_menu.addSeparator()
        for dock in (self.points_dock, self.results_dock, self.history_dock, self.refine_dock):
            view_menu.addAction(dock.toggleViewAction())

        tools_menu = menu.addMenu("&Tools")
        tools_menu.addAction(self.act_single_photo)

        toolbar = self.addToolBar("Main")
        toolbar.setObjectName("mainToolbar")
        toolbar.setMovable(False)
        toolbar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
        toolbar.addActions([self.act_open, self.act_save])
        toolbar.addSeparator()
        toolbar.addActions([self.act_undo, self.act_redo])
        toolbar.addSeparator()
        toolbar.addActions([self.act_fit, self.act_one])
        toolbar.addSeparator()
        toolbar.addActions([self.act_loupe, self.act_crosshair, self.act_all_lines])
        toolbar.addSeparator()
        toolbar.addAction(self.act_fine_tune)

    def _connect_panes(self) -> None:
        for pane in self.panes.values():
            pane.clicked.connect(self._on_pane_clicked)
            pane.point_clicked.connect(self._on_marker_clicked)
            pane.point_dragged.connect(self._on_point_dragged)
            pane.hovered.connect(self._on_hover)
            pane.hover_left.connect(self._on_hover_left)
            pane.nudge.connect(self._on_nudge)
            pane.cancel.connect(lambda _side: self.cancel_pending())
            pane.files_dropped.connect(self._on_files_dropped_on_pane)
            pane.image_loaded.connect(self._on_image_loaded)
            pane.load_progress.connect(self._update_progress)

    # ------------------------------------------------------------------ project
    def set_project(self, project: Project) -> None:
        """Show ``project`` (a new document: the undo history starts empty)."""
        old = self.project
        old.events.points_changed.disconnect(self._on_points_changed)
        old.events.images_changed.disconnect(self._on_images_changed)
        old.events.settings_changed.disconnect(self._on_settings_changed)
        self.project = project
        self.pending = None
        self.selected_id = None
        self._dirty = False
        self.undo_stack.clear()
        self.undo_stack.setClean()
        project.events.points_changed.connect(self._on_points_changed)
        project.events.images_changed.connect(self._on_images_changed)
        project.events.settings_changed.connect(self._on_settings_changed)
        self._rebuild_table()
        for side in SIDES:
            self._load_side(side)
        self.resolve()
        self.refine_label.setText("")
        self._update_scanner_label()
        self._update_title()

    def _rebuild_table(self) -> None:
        table_cls = _optional("apdesk.qt.points_table", "PointsTableView")
        old = self._table
        if table_cls is None:
            self.points_dock.setWidget(QLabel("  (points table not available)"))
            self._table = None
        else:
            self._table = table_cls(self.project, self.undo_stack)
            self._table.point_selected.connect(self._on_table_selected)
            if hasattr(self._table, "message"):
                self._table.message.connect(self.show_message)
            self.points_dock.setWidget(self._table)
        if old is not None:
            detach = getattr(old, "detach", None)
            if callable(detach):
                detach()
            old.deleteLater()
        panel_cls = _optional("apdesk.qt.refine_ui", "RefinePanel")
        self.refine_panel = panel_cls(self.project, self.undo_stack) if panel_cls is not None else None
        self.act_fine_tune.setEnabled(self.refine_panel is not None)
        if self.refine_panel is not None:
            self.refine_panel.enabled_box.toggled.connect(self._sync_fine_tune_action)
            self._sync_fine_tune_action(self.refine_panel.enabled_box.isChecked())
        self.refine_dock.setWidget(self.refine_panel if self.refine_panel is not None
                                   else QLabel("  (correlation fine-tune not available)"))

    def is_modified(self) -> bool:
        return self._dirty or not self.undo_stack.isClean()

    def _set_dirty(self) -> None:
        self._dirty = True
        self._update_title()

    def _update_title(self, *_: Any) -> None:
        name = self.project.path.name if self.project.path else "untitled"
        self.setWindowTitle(f"{name}[*] — apdesk")
        self.setWindowModified(self.is_modified())

    def _load_side(self, side: str) -> None:
        path = self.project.images.get(side)
        pane = self.panes[side]
        if path is None:
            pane.load_file(None)
        else:
            pane.load_file(path)
        self._update_progress()

    def images_loading(self) -> bool:
        return any(p.loading for p in self.panes.values())

    def _update_progress(self, *_: Any) -> None:
        """Progress bar (a figure once the loaders have one) and Cancel while images load."""
        loading = [pane for pane in self.panes.values() if pane.loading]
        self.progress.setVisible(bool(loading))
        self.cancel_load_button.setVisible(bool(loading))
        if not loading:
            return
        percents = [pane.load_percent for pane in loading]
        if all(p < 0 for p in percents):
            self.progress.setRange(0, 0)  # decoding: no figure to give
        else:
            self.progress.setRange(0, 100)
            self.progress.setValue(int(sum(max(p, 0) for p in percents) / len(percents)))
        parts = []
        for pane in loading:
            name = pane.path.name if pane.path else pane.side
            figure = f" {pane.load_percent} %" if pane.load_percent >= 0 else " (reading)"
            parts.append(f"{pane.side} {name}{figure}")
        self.show_message("Loading " + ", ".join(parts) + " — Cancel stops", 0)
        self._update_banner()

    def cancel_loading(self) -> None:
        """Stop loading the photographs (the panes stay empty; the project keeps the paths)."""
        cancelled = [side for side, pane in self.panes.items() if pane.cancel_loading()]
        if cancelled:
            self.show_message(f"Loading of the {' and '.join(cancelled)} photograph"
                              f"{'s' if len(cancelled) > 1 else ''} cancelled")

    def _on_images_changed(self, side: str) -> None:
        # modified through the undo stack (SetImageCommand): undoing back to clean is clean
        self._load_side(side)

    def _on_settings_changed(self, key: str) -> None:
        if key in REFINE_KEYS:
            return  # undo steps (the undo stack tracks modified); the solve does not use them
        if key not in SCANNER_KEYS:  # the scanner resolution is an undo step; others are not (yet)
            self._set_dirty()
        if key in SCANNER_KEYS:
            self._update_scanner_label()
            return  # display only: the solve does not depend on it
        self.resolve()

    def _on_image_loaded(self, side: str, ok: bool, message: str) -> None:
        self._update_progress()
        if not ok and message == "loading cancelled":
            pass  # cancel_loading says so
        elif not ok:
            self.show_message(f"Could not load the {side} photograph: {message}")
        elif not self.images_loading():
            self.statusBar().clearMessage()
        self.refresh_overlays()
        self._update_banner()
        if not self.images_loading():
            self.images_ready.emit()

    # ------------------------------------------------------------------ solving
    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        if self.selected_id is not None and self.selected_id not in self.project:
            self.selected_id = point_id if kind == "renamed" else None
        self.resolve()

    def resolve(self) -> None:
        """Re-solve the orientation and push the result to every view.

        In the GUI thread while a solve takes under :data:`SOLVE_IN_GUI_MS`; above that
        in a worker (latest request wins, the views keep the previous solution meanwhile).
        """
        if not self._solve_in_worker:
            t0 = time.perf_counter()
            solution = self._solve_safely(self.project)
            self._apply_solution(solution, (time.perf_counter() - t0) * 1e3)
            return
        if self._solve_task is not None:
            self._solve_again = True  # solve once more with the newest points when this one ends
        else:
            self._solve_source = self.project
            task = _SolveTask(_snapshot(self.project), self._solve_safely)
            task.signals.done.connect(self._on_solve_done)
            self._solve_task = task
            QThreadPool.globalInstance().start(task)
        self._update_banner()  # the banner says the figures shown are being replaced

    @staticmethod
    def _solve_safely(project: Project):
        try:
            return _solve(project)
        except Exception as exc:  # noqa: BLE001 - a solver bug must not take the window down
            return _SolverCrash(f"the solver failed: {exc}")

    def _on_solve_done(self, solution: Any, ms: float) -> None:
        self._solve_task = None
        if self._solve_source is not self.project:  # solved a document that is gone
            self._solve_again = True
        else:
            self._apply_solution(solution, ms)
        if self._solve_again:
            self._solve_again = False
            self.resolve()

    @property
    def solving(self) -> bool:
        """True while a worker solve is running or queued."""
        return self._solve_task is not None or self._solve_again

    def _apply_solution(self, solution: Any, ms: float) -> None:
        self.solution = solution
        self.solve_ms = ms
        # hysteresis: go to the worker above SOLVE_IN_GUI_MS, come back below half of it
        if ms > SOLVE_IN_GUI_MS:
            self._solve_in_worker = True
        elif ms < SOLVE_IN_GUI_MS / 2:
            self._solve_in_worker = False
        if self._table is not None and hasattr(self._table, "set_solution"):
            self._table.set_solution(solution)  # first: the panel names the points it flags
        if self._results is not None and solution is not None:
            n_points = sum(1 for p in self.project if p.is_paired and not p.check)
            if n_points == 0 and hasattr(self._results, "clear"):
                self._results.clear()  # nothing measured yet: no "failure" to report
            else:
                model = getattr(self._table, "source_model", None)
                if callable(getattr(model, "suspicious_points", None)):
                    self._results.show_solution(solution, n_points, suspicious=self.suspicious_points(),
                                                threshold=getattr(model, "large_threshold", None),
                                                check_note=getattr(model, "check_note", "") or "")
                else:
                    self._results.show_solution(solution, n_points)
        self.refresh_overlays()
        self._update_banner()
        self.solved.emit(solution)

    @property
    def fundamental(self) -> np.ndarray | None:
        """The solved F (pixels, ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``) or ``None``."""
        if not self.solution:
            return None
        F = getattr(self.solution, "F", None)
        if F is None:
            return None
        F = np.asarray(F, dtype=float)
        return F if F.shape == (3, 3) and np.all(np.isfinite(F)) else None

    def epipolar_line(self, side: str, xy: tuple[float, float]) -> tuple[float, float, float] | None:
        """The epipolar line in the *other* image of the point ``xy`` measured on ``side``."""
        F = self.fundamental
        if F is None:
            return None
        from apdesk.core.epipoles import epipolar_line_pixels  # CORE-A
        a, b, c = (float(v) for v in epipolar_line_pixels(F, xy, side))
        return None if a == 0.0 and b == 0.0 else (a, b, c)

    def _epipole_pixel(self, side: str) -> tuple[float, float] | None:
        """The epipole of ``side`` in pixels; ``None`` at infinity (nothing drawn) or unsolved."""
        if not self.solution:
            return None
        return _finite_xy(getattr(self.solution, f"epipole_{side}_pixel", None))

    def suspicious_points(self) -> list[tuple[str, float]]:
        """Points flagged for a large residual, ``(id, re-fitted residual px)``, worst first."""
        model = getattr(self._table, "source_model", None)
        suspicious = getattr(model, "suspicious_points", None)
        return list(suspicious()) if callable(suspicious) and self.solution else []

    def _is_flagged(self, point_id: str) -> bool:
        if self._table is None:
            return False
        model = getattr(self._table, "source_model", None)
        is_large = getattr(model, "is_large", None)
        return bool(is_large(point_id)) if callable(is_large) else False

    # ------------------------------------------------------------------ overlays
    def refresh_overlays(self) -> None:
        """Markers, selected-point lines, all lines, pending line and prediction."""
        for side in SIDES:
            self.panes[side].set_markers(self._markers_for(side))
        sel = self.project.point(self.selected_id) if self.selected_id in self.project else None
        for side in SIDES:
            other = other_side(side)
            line = None
            if sel is not None and sel.xy(other) is not None:
                line = self.epipolar_line(other, sel.xy(other))
            self.panes[side].set_selected_line(line)
            pending_line = None
            if self.pending is not None and self.pending.side == other:
                pending_line = self.epipolar_line(other, self.pending.xy)
            self.panes[side].set_pending_line(pending_line)
            if self.show_all_lines and self.fundamental is not None:
                pts = [p.xy(other) for p in self.project if p.xy(other) is not None]
                lines = [self.epipolar_line(other, xy) for xy in pts]
                self.panes[side].set_all_lines([l for l in lines if l is not None])
            else:
                self.panes[side].set_all_lines(None)

    def _markers_for(self, side: str) -> list[Marker]:
        markers = []
        for p in self.project:
            xy = p.xy(side)
            if xy is None:
                continue
            kind = "basic" if p.role else ("check" if p.check else "tie")
            label = p.id if not p.role or p.role == p.id else f"{p.role} · {p.id}"
            markers.append(Marker(xy[0], xy[1], kind, label, p.id, p.id == self.selected_id,
                                  self._is_flagged(p.id)))
        if self.pending is not None:
            name = self.pending.role or self.pending.point_id
            if self.pending.side == side:
                markers.append(Marker(*self.pending.xy, "pending", f"{name} ?"))
            else:
                predicted = self.predicted_partner()
                if predicted is not None:
                    markers.append(Marker(*predicted, "predicted", f"{name} predicted"))
        epipole = self._epipole_pixel(side)
        if epipole is not None:
            markers.append(Marker(*epipole, "epipole", "epipole"))
        return markers

    def predicted_partner(self) -> tuple[float, float] | None:
        """Where the partner of the half-made pair is expected in the other image."""
        if self.pending is None:
            return None
        side, other = self.pending.side, other_side(self.pending.side)
        pairs = [(p.xy(side), p.xy(other)) for p in self.project if p.is_paired]
        line = self.epipolar_line(side, self.pending.xy)
        if len(pairs) < 3:
            return None
        src = np.array([a for a, _ in pairs])
        dst = np.array([b for _, b in pairs])
        return predict_partner(self.pending.xy, src, dst, line)

    # ------------------------------------------------------------------ hover
    def _on_hover(self, side: str, x: float, y: float) -> None:
        self._hover = (side, x, y)
        self._show_coordinates(side, x, y)
        if not self._hover_timer.isActive():
            self._hover_timer.start()

    def _on_hover_left(self, side: str) -> None:
        if self._hover is not None and self._hover[0] == side:
            self._hover = None
            self.panes[other_side(side)].set_hover_line(None)
            self.coord_label.setText("")

    def _apply_hover(self) -> None:
        """Draw the epipolar line of the cursor (or of the marker under it) in the other image."""
        if self._hover is None:
            return
        side, x, y = self._hover
        pane = self.panes[side]
        hit = pane.markers.hit_test(pane.viewbox.mapViewToScene(QPointF(x, y)))
        if hit is not None and hit in self.project and self.project.point(hit).xy(side) is not None:
            x, y = self.project.point(hit).xy(side)
        self.panes[other_side(side)].set_hover_line(self.epipolar_line(side, (x, y)))

    def pixel_size_mm(self) -> float | None:
        """The scanner's pixel size in mm from the project settings, ``None`` when not set."""
        um = self.project.settings.get("pixel_size_um")
        dpi = self.project.settings.get("scan_dpi")
        if isinstance(um, (int, float)) and math.isfinite(um) and um > 0:
            return float(um) / 1000.0
        if isinstance(dpi, (int, float)) and math.isfinite(dpi) and dpi > 0:
            return 25.4 / float(dpi)
        return None

    def _update_scanner_label(self) -> None:
        um = self.project.settings.get("pixel_size_um")
        dpi = self.project.settings.get("scan_dpi")
        size_mm = self.pixel_size_mm()
        if size_mm is None:
            self.scanner_label.setText("")
        elif isinstance(um, (int, float)) and um > 0:
            self.scanner_label.setText(f"scan {format_scalar(um)} µm/px")
        else:
            self.scanner_label.setText(f"scan {format_scalar(dpi)} dpi")

    def scanner_resolution_dialog(self) -> None:
        """Ask for the pixel size (µm) or the scan resolution (dpi); one undo step."""
        current = ""
        if isinstance(self.project.settings.get("pixel_size_um"), (int, float)):
            current = f"{format_scalar(self.project.settings['pixel_size_um'])} µm"
        elif isinstance(self.project.settings.get("scan_dpi"), (int, float)):
            current = f"{format_scalar(self.project.settings['scan_dpi'])} dpi"
        text, ok = QInputDialog.getText(
            self, "Scanner resolution",
            "Pixel size in µm (e.g. 12.5) or scan resolution in dpi (e.g. 2400 dpi).\n"
            "Empty: none. Only the display uses it (coordinates in mm); the solve works in pixels.",
            text=current)
        if ok:
            self.set_scanner_resolution(text)

    def set_scanner_resolution(self, text: str) -> bool:
        """Set the scanner resolution from ``"12.5 µm"`` / ``"2400 dpi"`` / ``""`` (undoable)."""
        try:
            parsed = scanner_resolution_from_text(text)
        except ValueError as exc:
            self.show_message(f"Scanner resolution not changed: {exc}")
            return False
        values = dict.fromkeys(SCANNER_KEYS)
        if parsed is not None:
            values[parsed[0]] = parsed[1]
        if all(self.project.settings.get(k) == v for k, v in values.items()):
            return True
        self.undo_stack.beginMacro("Scanner resolution: " + (text.strip() or "none"))
        for key, value in values.items():
            if self.project.settings.get(key) != value:
                self.undo_stack.push(SetSettingCommand(self.project, key, value))
        self.undo_stack.endMacro()
        return True

    def _show_coordinates(self, side: str, x: float, y: float) -> None:
        text = f"{side.capitalize():>5}  x {x:10.2f}  y {y:10.2f} px"
        size_mm = self.pixel_size_mm()
        if size_mm is not None:
            text += f"   ({x * size_mm:9.3f}, {y * size_mm:9.3f} mm)"
        self.coord_label.setText(text)

    # ------------------------------------------------------------------ measuring
    def _on_pane_clicked(self, side: str, x: float, y: float) -> None:
        xy = measured_xy(x, y)
        if self.pending is None:
            role = self.project.next_basic_role()
            existing = self.project.basic_point(role) if role else None
            if existing is not None:
                if existing.xy(side) is None:
                    self._push_edit(MovePointCommand, self.project, existing.id, side, xy)
                    self.select_point(existing.id, centre=False)
                    self._update_banner()
                    return
                role = None  # G-point measured on this side already: a tie point
            self.pending = PendingPair(side, xy, self.project.next_id(), role)
        elif side == self.pending.side:
            self.pending.xy = xy  # re-place the first click
        else:
            partner = measured_xy(*self._fine_tuned(side, xy))
            left, right = (self.pending.xy, partner) if self.pending.side == "left" else (partner, self.pending.xy)
            point = Point(self.pending.point_id, role=self.pending.role, left=left, right=right)
            self.pending = None
            if self._push_edit(AddPointCommand, self.project, point) is None:
                self.select_point(point.id, centre=False)
                self._update_banner()
                return
        self.refresh_overlays()
        self._update_banner()

    def _fine_tuned(self, side: str, click_xy: tuple[float, float]) -> tuple[float, float]:
        """The second click, fine-tuned by correlation when that is switched on (GUI-B's hook)."""
        refine = _optional("apdesk.qt.refine_ui", "refine_partner")
        settings_cls = _optional("apdesk.qt.refine_ui", "RefineSettings")
        if refine is None or settings_cls is None or self.pending is None \
                or not settings_cls.of_project(self.project).enabled:
            return click_xy
        result = refine(self, self.pending.side, self.pending.xy, side, click_xy)
        xy = _finite_xy(getattr(result, "xy", None)) or click_xy
        self._show_refine_outcome(result, click_xy, xy)
        return xy

    def _show_refine_outcome(self, result: Any, click_xy: tuple[float, float], xy: tuple[float, float]) -> None:
        """Keep the last fine-tune's coefficient in the status bar (green accepted, amber refused)."""
        score = getattr(result, "score", None)
        r = f"r = {score:.2f}" if isinstance(score, float) and math.isfinite(score) else "no correlation"
        if bool(result):
            moved = math.hypot(xy[0] - click_xy[0], xy[1] - click_xy[1])
            self.refine_label.setText(f"fine-tune {r}, moved {moved:.1f} px")
            self.refine_label.setStyleSheet("color: #8ce99a;")
        else:
            self.refine_label.setText(f"fine-tune refused ({r}): click kept")
            self.refine_label.setStyleSheet("color: #ffc078; font-weight: 600;")
        self.refine_label.setToolTip(str(getattr(result, "message", "")))

    def _push_edit(self, command_cls, *args, **kwargs) -> str | None:
        message = push_edit(self.undo_stack, command_cls, *args, **kwargs)
        if message:
            self.show_message(message)
        return message

    def cancel_pending(self) -> None:
        """Esc: forget a half-made pair."""
        if self.pending is not None:
            self.pending = None
            self.refresh_overlays()
            self._update_banner()
            self.show_message("Half-made pair cancelled")

    def _on_marker_clicked(self, side: str, point_id: str) -> None:
        if self.pending is not None and side != self.pending.side:
            p = self.project.point(point_id)
            xy = p.xy(side)
            if xy is not None:  # a partner click that landed on a marker: still a partner click
                self._on_pane_clicked(side, *xy)
                return
        self.select_point(point_id, centre=False)

    def _on_point_dragged(self, side: str, point_id: str, x: float, y: float, finished: bool) -> None:
        key = (point_id, side)
        if key not in self._drag_ids:
            self._drag_ids[key] = new_drag_id()
            self.select_point(point_id, centre=False)
        self._push_edit(MovePointCommand, self.project, point_id, side, measured_xy(x, y),
                        drag_id=self._drag_ids[key])
        if finished:
            self._drag_ids.pop(key, None)

    def _on_nudge(self, side: str, dx: float, dy: float) -> None:
        pid = self.selected_id
        if pid is None or pid not in self.project:
            return
        xy = self.project.point(pid).xy(side)
        if xy is None:
            return
        now = time.monotonic()
        if self._nudge is not None and self._nudge[:2] == (pid, side) and now - self._nudge[3] < 1.5:
            drag_id = self._nudge[2]
        else:
            drag_id = new_drag_id()
        self._nudge = (pid, side, drag_id, now)
        self._push_edit(MovePointCommand, self.project, pid, side, measured_xy(xy[0] + dx, xy[1] + dy),
                        drag_id=drag_id)

    # ------------------------------------------------------------------ selection
    def select_point(self, point_id: str | None, centre: bool = True) -> None:
        """Select a point in both panes and the table; ``centre`` pans to it."""
        if point_id is not None and point_id not in self.project:
            point_id = None
        self.selected_id = point_id
        if self._table is not None:
            self._table.select_point(point_id)
        if point_id is not None and centre:
            p = self.project.point(point_id)
            for side in SIDES:
                xy = p.xy(side)
                if xy is not None:
                    self.panes[side].ensure_visible(*xy)
        self.refresh_overlays()

    def _on_table_selected(self, point_id: str) -> None:
        self.select_point(point_id or None, centre=True)

    def delete_selected(self) -> None:
        if self.selected_id is not None and self.selected_id in self.project:
            self._push_edit(RemovePointCommand, self.project, self.selected_id)

    def rename_selected(self) -> None:
        pid = self.selected_id
        if pid is None or pid not in self.project:
            self.show_message("Select a point to rename")
            return
        new_id, ok = QInputDialog.getText(self, "Rename point", f"New id for point {pid}:", text=pid)
        if ok and new_id.strip() != pid:  # an empty / spaces-only id is refused with a message
            if self._push_edit(RenamePointCommand, self.project, pid, new_id) is None:
                self.select_point(new_id.strip(), centre=False)

    def toggle_check_selected(self) -> None:
        pid = self.selected_id
        if pid is None or pid not in self.project:
            self.show_message("Select a point to mark as check point")
            return
        self._push_edit(SetCheckCommand, self.project, pid, not self.project.point(pid).check)

    # ------------------------------------------------------------------ banner
    def _banner_state(self) -> tuple[str, str]:
        loading = [s for s in SIDES if self.panes[s].loading]
        if loading and self.pending is None:
            figures = [self.panes[s].load_percent for s in loading]
            figure = f" {int(sum(max(f, 0) for f in figures) / len(figures))} %" if max(figures) >= 0 else ""
            which = " and ".join(loading)
            return "guide", (f"Loading the {which} photograph{'s' if len(loading) > 1 else ''}…{figure}"
                             "   (Cancel in the status bar)")
        missing = [s for s in SIDES if self.panes[s].pyramid is None and not self.panes[s].loading]
        if missing and not self.project.points:
            which = " and ".join(missing)
            return "guide", (f"Open the {which} photograph{'s' if len(missing) > 1 else ''} "
                             "(File ▸ Open … image, or drop the files on the panes)")
        if missing and self.pending is None:  # points, but nothing to click on
            which = " and ".join(missing)
            plural = "s are" if len(missing) > 1 else " is"
            return "warn", (f"The {which} photograph{plural} not shown — open {'them' if len(missing) > 1 else 'it'} "
                            "(File ▸ Open … image, or drop on the pane) to measure; the solution uses the "
                            "stored points")
        if self.pending is not None:
            name = self.pending.role or f"point {self.pending.point_id}"
            hint = " — it lies on the green line" if self.fundamental is not None else ""
            return "pending", f"Now click {name} in the {other_side(self.pending.side)} image{hint}   (Esc cancels)"
        role = self.project.next_basic_role()
        if role is not None:
            existing = self.project.basic_point(role)
            side = "left"
            if existing is not None:
                side = "right" if existing.left is not None else "left"
            return "guide", f"Click basic point {role} in the {side} image"
        used = [p for p in self.project if p.is_paired and not p.check]
        n = len(used)
        next_id = self.project.next_id()
        if n < MIN_POINTS:
            more = MIN_POINTS - n
            return "guide", (f"Click point {next_id} in one image, then in the other — {more} more "
                             f"needed for a solution ({RECOMMENDED_POINTS}+ recommended)")
        if self.solution is None:
            return "warn", f"{n} points measured — the solver is not available in this build"
        if not self.solution:
            message = getattr(self.solution, "error_message", "") or "the orientation could not be solved"
            return "error", f"No solution: {message}"
        rms = getattr(self.solution, "rms_epipolar_px", None)
        rms_text = f"rms {float(rms):.2f} px" if isinstance(rms, (int, float)) and math.isfinite(rms) else "solved"
        suspicious = self.suspicious_points()
        if suspicious:
            names = ", ".join(f"{pid} ({r:.1f} px)" if math.isfinite(r) else pid for pid, r in suspicious[:4])
            more = f" and {len(suspicious) - 4} more" if len(suspicious) > 4 else ""
            return "warn", (f"Solved from {n} points, {rms_text} — suspicious: {names}{more}; "
                            "re-measure or make it a check point (Ctrl+K)")
        if n < RECOMMENDED_POINTS:
            return "warn", (f"Solved from {n} points, {rms_text} — {NOT_ENOUGH_REDUNDANCY}: measure at least "
                            f"{RECOMMENDED_POINTS - n} more (next: {next_id})")
        note = getattr(getattr(self._table, "source_model", None), "check_note", "")
        if isinstance(note, str) and note:
            return "warn", f"Solved from {n} points, {rms_text} — {note} (next: {next_id})"
        return "ok", f"Solved from {n} points, {rms_text} — click to add point {next_id}"

    def _update_banner(self) -> None:
        style, text = self._banner_state()
        if self.solving and style in ("ok", "warn", "error"):
            text = "Solving… — " + text  # a worker solve is running: what follows is the previous state
        self.banner.setText("  " + text)
        self.banner.setStyleSheet(f"#banner {{ {_BANNER_STYLES[style]} padding: 4px 10px; }}")
        if self.solution is not None:
            if self.solution:
                rms = getattr(self.solution, "rms_epipolar_px", None)
                rms_text = f"rms {rms:.3f} px" if isinstance(rms, (int, float)) and math.isfinite(rms) else ""
                self.solve_label.setText(f"{rms_text}   solve {self.solve_ms:.1f} ms")
            else:
                n = sum(1 for p in self.project if p.is_paired and not p.check)
                self.solve_label.setText(f"not solved ({n} point{'' if n == 1 else 's'})" if n else "")

    def show_message(self, text: str, timeout_ms: int = 6000) -> None:
        self._message = text
        self.statusBar().showMessage(text, timeout_ms)

    # ------------------------------------------------------------------ view
    def fit_all(self) -> None:
        for pane in self.panes.values():
            pane.fit()

    def one_to_one_all(self) -> None:
        for pane in self.panes.values():
            pane.one_to_one()

    def set_loupe(self, enabled: bool) -> None:
        for pane in self.panes.values():
            pane.set_loupe(enabled)

    def set_long_crosshair(self, enabled: bool) -> None:
        for pane in self.panes.values():
            pane.set_long_crosshair(enabled)

    def set_fine_tune(self, enabled: bool) -> None:
        """Switch the correlation fine-tune on/off (the Fine-tune dock's box, saved in the project)."""
        if self.refine_panel is not None and self.refine_panel.enabled_box.isChecked() != bool(enabled):
            self.refine_panel.enabled_box.setChecked(bool(enabled))

    def _sync_fine_tune_action(self, enabled: bool) -> None:
        self.act_fine_tune.blockSignals(True)
        self.act_fine_tune.setChecked(bool(enabled))
        self.act_fine_tune.blockSignals(False)

    def set_show_all_lines(self, enabled: bool) -> None:
        self.show_all_lines = bool(enabled)
        self.refresh_overlays()

    # ------------------------------------------------------------------ files
    def _ask_save_changes(self) -> bool:
        """True when it is fine to drop the current document (saved or discarded)."""
        if not self.is_modified():
            return True
        answer = QMessageBox.question(
            self, "Unsaved changes", "The project has unsaved changes. Save them?",
            QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard | QMessageBox.StandardButton.Cancel,
            QMessageBox.StandardButton.Save)
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        if answer == QMessageBox.StandardButton.Discard:
            self.autosaver.discard()
            return True
        return False

    def _read(self, reader, path: Path, failure: str, warn: bool = False):
        """``reader(path)``, or ``None`` after telling the operator why it failed (no traceback)."""
        try:
            return reader(path)
        except (OSError, ValueError) as exc:  # FormatError is a ValueError
            message = getattr(exc, "message", None) or str(exc)
            self.show_message(f"{failure}: {message}")
            if warn:
                QMessageBox.warning(self, failure, f"{path}\n\n{message}")
            return None

    def offer_untitled_recovery(self) -> bool:
        """At start-up: restore the autosave of an untitled project lost in a crash (asks first)."""
        candidate = find_recovery(self.autosaver.directory, None)
        if candidate is None:
            return False
        answer = QMessageBox.question(
            self, "Recover unsaved work",
            f"apdesk found an unsaved, untitled project from {time.ctime(candidate.stat().st_mtime)} "
            "(the program did not close normally). Restore it?")
        if answer != QMessageBox.StandardButton.Yes:
            candidate.unlink(missing_ok=True)
            return False
        from apdesk.io.project_file import load_project  # FORMATS
        project = self._read(load_project, candidate, "The recovery file could not be read")
        if project is None:
            return False
        project.path = None
        self.set_project(project)
        self._set_dirty()
        return True

    def new_project(self) -> bool:
        """File ▸ New: an empty, untitled project (after asking to save unsaved changes)."""
        if not self._ask_save_changes():
            return False
        self.set_project(Project())
        self.show_message("New project: open the left and right photographs")
        return True

    def open_project_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open project", self._last_dir(),
                                              "apdesk projects (*.apdesk.json *.json);;All files (*)")
        if path:
            self.open_project(Path(path))

    def open_project(self, path: Path | str, interactive: bool = True) -> bool:
        """Open a project file; errors become a message (a dialog when ``interactive``)."""
        path = Path(path)
        if interactive and not self._ask_save_changes():
            return False
        from apdesk.io.project_file import load_project  # FORMATS
        recovered = False
        source = path
        if interactive and self.persistent:
            candidate = find_recovery(self.autosaver.directory, path)
            if candidate is not None:
                answer = QMessageBox.question(
                    self, "Recover unsaved changes",
                    f"apdesk found unsaved changes of {path.name} from {time.ctime(candidate.stat().st_mtime)} "
                    "(the program did not close normally). Restore them?")
                if answer == QMessageBox.StandardButton.Yes:
                    source, recovered = candidate, True
                else:
                    candidate.unlink(missing_ok=True)
        project = self._read(load_project, source, f"Could not open {path.name}", warn=interactive)
        if project is None:
            return False
        project.path = path.resolve()
        self.set_project(project)
        if recovered:
            self._set_dirty()
        if self.persistent:
            prefs.add_recent_file(self.settings, path)
            self._update_recent_menu()
        self.show_message(f"Opened {path.name}")
        return True

    def save(self) -> bool:
        if self.project.path is None:
            return self.save_as()
        return self.save_to(self.project.path)

    def save_as(self) -> bool:
        path, _ = QFileDialog.getSaveFileName(self, "Save project as", self._last_dir("untitled" + PROJECT_SUFFIX),
                                              "apdesk projects (*.apdesk.json)")
        if not path:
            return False
        if not path.endswith(".json"):
            path += PROJECT_SUFFIX
        return self.save_to(Path(path))

    def save_to(self, path: Path) -> bool:
        """Save atomically (FORMATS' writer); marks the document clean."""
        from apdesk.io.project_file import save_project  # FORMATS
        old_recovery = self.autosaver.current_path()
        try:
            save_project(self.project, path)
        except (OSError, ValueError) as exc:
            message = getattr(exc, "message", None) or str(exc)
            self.show_message(f"Could not save: {message}")
            QMessageBox.warning(self, "Could not save", message)
            return False
        old_recovery.unlink(missing_ok=True)
        self.autosaver.discard()
        self._dirty = False
        self.undo_stack.setClean()
        self._update_title()
        if self.persistent:
            prefs.add_recent_file(self.settings, path)
            self._update_recent_menu()
        self.show_message(f"Saved {path.name}")
        return True

    def open_image_dialog(self, side: str) -> None:
        path, _ = QFileDialog.getOpenFileName(self, f"Open {side} image", self._last_dir(), IMAGE_FILTER)
        if path:
            self.set_image(side, Path(path))

    def set_image(self, side: str, path: Path | None) -> None:
        """Show another photograph on ``side`` — one undo step (Ctrl+Z brings the old one back).

        A file that is missing, empty, not an image or too large by its header replaces nothing:
        the shown photograph stays and the status bar says why.
        """
        if self.project.images.get(side) == path:
            self._load_side(side)  # same file again: reload it (it may have changed on disk)
            return
        problem = _unopenable_image(path) if path is not None else None
        if problem:
            self.show_message(f"{Path(path).name} not opened as the {side} photograph: {problem}", 12000)
            return
        self.pending = None  # a half-made pair on the old photograph means nothing on the new one
        self._push_edit(SetImageCommand, self.project, side, path)

    def import_points_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import point CSV", self._last_dir(),
                                              "Point CSV (*.csv);;All files (*)")
        if path:
            self.import_points(Path(path))

    def import_points(self, path: Path) -> bool:
        from apdesk.commands.points import ReplacePointsCommand
        from apdesk.io.points_csv import read_points_csv  # FORMATS
        points = self._read(read_points_csv, path, f"Could not import {Path(path).name}")
        if points is None:
            return False
        self.pending = None
        return self._push_edit(ReplacePointsCommand, self.project, points, f"Import {Path(path).name}") is None

    def export_points_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export point CSV", self._last_dir("points.csv"),
                                              "Point CSV (*.csv)")
        if path:
            from apdesk.io.points_csv import write_points_csv  # FORMATS
            try:
                write_points_csv(path, self.project.points)
            except (OSError, ValueError) as exc:
                self.show_message(f"Could not export: {getattr(exc, 'message', None) or exc}")
                return
            self.show_message(f"Exported {len(self.project)} points to {Path(path).name}")

    def open_export_dialog(self) -> None:
        opener = _optional("apdesk.qt.export_dialog", "open_export_dialog")
        if opener is None:
            self.show_message("The normal-case export is not available in this build")
            return
        opener(self)

    def open_single_photo(self) -> None:
        opener = _optional("apdesk.qt.single_photo", "open_single_photo")
        if opener is None:
            self.show_message("The single-photograph tool is not available in this build")
            return
        opener(self)

    def _last_dir(self, name: str = "") -> str:
        base = self.project.path.parent if self.project.path else Path.home()
        return str(base / name) if name else str(base)

    def _update_recent_menu(self) -> None:
        self.recent_menu.clear()
        entries = prefs.recent_files(self.settings) if self.persistent else []
        for path in entries:
            action = self.recent_menu.addAction(str(path))
            action.triggered.connect(lambda _c=False, p=path: self.open_project(p))
        self.recent_menu.setEnabled(bool(entries))

    # ------------------------------------------------------------------ drag and drop
    def _on_files_dropped_on_pane(self, side: str, paths: list) -> None:
        images = [p for p in paths if is_image_file(p)]
        others = [p for p in paths if not is_image_file(p)]
        if len(images) == 1:
            self.set_image(side, Path(images[0]))
        elif images:
            self.undo_stack.beginMacro("Open photographs")  # one undo step for the pair
            self.set_image(side, Path(images[0]))
            self.set_image(other_side(side), Path(images[1]))
            self.undo_stack.endMacro()
        self.open_dropped(others)

    def open_dropped(self, paths: list) -> None:
        """Open dropped files: a project, a point CSV, or images (left first)."""
        for raw in paths:
            path = Path(raw)
            name = path.name.lower()
            if name.endswith(".json"):
                self.open_project(path)
            elif name.endswith(".csv"):
                self.import_points(path)
            elif is_image_file(path):
                side = "left" if self.project.images.get("left") is None else "right"
                self.set_image(side, path)
            else:
                self.show_message(f"{path.name}: not a project, point CSV or image")

    def dragEnterEvent(self, ev) -> None:  # Qt override
        if ev.mimeData().hasUrls():
            ev.acceptProposedAction()

    def dropEvent(self, ev) -> None:  # Qt override
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        if paths:
            ev.acceptProposedAction()
            self.open_dropped(paths)

    # ------------------------------------------------------------------ closing
    def closeEvent(self, ev) -> None:  # Qt override
        if self.persistent and not self._ask_save_changes():
            ev.ignore()
            return
        if self.persistent:
            prefs.save_window_layout(self.settings, self)
            self.autosaver.stop()
        ev.accept()
