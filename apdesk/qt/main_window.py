"""The measurement workspace: two photographs, the points, the live solution.

The window shows one :class:`~apdesk.project.workspace.Workspace` (the project, its current
solution with the mis-click check and configuration findings, the half-made pair, the
selection) and owns the one :class:`QUndoStack`; every edit of the points is an undo command
of :mod:`apdesk.commands.points`. Its parts, each one concern:

* :mod:`apdesk.qt.window_actions` — actions, menus, tool bar;
* :mod:`apdesk.qt.window_files` — new / open / save, photographs, CSV, drops, recovery;
* :mod:`apdesk.qt.solve_runner` — re-solve on every edit (GUI thread or worker) into the workspace;
* :mod:`apdesk.qt.pane_overlays` — markers and epipolar lines, updated narrowly from the workspace;
* :mod:`apdesk.qt.banner` — the guiding banner;
* :mod:`apdesk.qt.window_layout` — where the docks go: wide, or tabbed at the bottom in a small window;
* :mod:`apdesk.qt.scanner` — the scanner resolution (coordinates in mm in the status bar);
* :mod:`apdesk.qt.block_view` — the block mode: a block project's overview dock, the pair shown, measuring in a
  third photograph and the epipolar lines from the block's other photographs (``window.block_mode``).

This module keeps the layout (panes, docks, status bar) and the measuring interaction.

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

import math
import time
from typing import Any

import numpy as np
from PySide6.QtCore import QPointF, QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QFont, QUndoStack
from PySide6.QtWidgets import (QApplication, QDockWidget, QInputDialog, QLabel, QMainWindow, QProgressBar, QSplitter,
                               QToolButton, QVBoxLayout, QWidget)

from apdesk.commands.points import (AddPointCommand, MovePointCommand, RemovePointCommand, RenamePointCommand,
                                    SetCheckCommand, new_drag_id, push_edit)
from apdesk.project.model import SIDES, Project
from apdesk.project.workspace import PendingPair, Workspace, other_side
from apdesk.qt import settings as prefs
from apdesk.qt.activity_log import install_activity_log
from apdesk.qt.banner import BANNER_STYLES, ElidedLabel, banner_state
from apdesk.qt.block_view import BlockMode
from apdesk.qt.file_dialogs import follow_file_dialogs
from apdesk.qt.image_pane import ImagePane
from apdesk.qt.pane_overlays import PaneOverlays, finite_xy
from apdesk.qt.points_table import PointsTableView
from apdesk.qt.recovery import Autosaver
from apdesk.qt.refine_ui import RefineOutcomeLabel, RefinePanel, refine_partner
from apdesk.qt.results_panel import ResultsPanel
from apdesk.qt.solve_history import add_solve_history_dock
from apdesk.qt.scanner import SCANNER_KEYS, ScannerResolution
from apdesk.qt.solve_runner import SolveRunner
from apdesk.qt.undo_view import UndoHistoryDock, start_label
from apdesk.qt.window_actions import build_actions, build_menus_and_toolbar
from apdesk.qt.window_files import FileHandling
from apdesk.qt.window_layout import FIRST_WINDOW_SIZE, WIDE, DockLayout, fit_to_screen

__all__ = ["MainWindow", "PendingPair", "measured_xy"]

#: Measured positions are kept to 1/1000 px (no float noise such as 17.060000000000002 in files).
MEASURED_DECIMALS = 3
#: The Fine-tune dock's settings (undo steps, apdesk.qt.refine_ui); the solve does not use them.
REFINE_KEYS = ("refine_by_correlation", "refine_parameters")


#: Space (px) left and right of each status-bar label's text.
STATUS_LABEL_MARGIN = 6


def coordinate_text(side: str, x: float, y: float) -> str:
    """The status bar's cursor position in pixels: ``"Right  x    759.88  y    213.93 px"``.

    Each coordinate takes 9 characters, what ``-99999.99`` needs: the text keeps its width for every position of a
    20000-px scan (and off it), and leaves the messages room at 1280 px (10 characters left 297 px for 298).
    """
    return f"{side.capitalize():>5}  x {x:9.2f}  y {y:9.2f} px"


def measured_xy(x: float, y: float) -> tuple[float, float]:
    """A clicked / dragged / nudged position as stored: rounded to 1/1000 px.

    Sub-pixel view mapping and repeated nudges leave float noise (``17.060000000000002``);
    rounding where the position enters the model keeps what the operator sees equal to
    what the file holds.
    """
    return round(float(x), MEASURED_DECIMALS), round(float(y), MEASURED_DECIMALS)


class MainWindow(FileHandling, ScannerResolution, QMainWindow):
    """The apdesk main window.

    Parameters
    ----------
    settings : QSettings, optional
        Preferences store (default :func:`apdesk.qt.settings.app_settings`).
    persistent : bool
        Remember layout / recent files and autosave (False for ``--screenshot``).

    Attributes
    ----------
    workspace : Workspace
        What every view reads (``project``, ``solution``, ``pending``, ``selected_id`` are its).

    Signals
    -------
    solved(object)
        The new solution after every re-solve.
    images_ready()
        Both panes finished loading (successfully or not).
    """

    solved = Signal(object)
    images_ready = Signal()

    def __init__(self, settings: QSettings | None = None, persistent: bool = True) -> None:
        super().__init__()
        self.settings = settings if settings is not None else prefs.app_settings()
        self.persistent = persistent
        self.workspace = Workspace()
        self.undo_stack = QUndoStack(self)
        self._dirty = False  # changes outside the undo stack (images, recovered file)
        self._drag_ids: dict[tuple[str, str], int] = {}
        self._nudge: tuple[str, str, int, float] | None = None
        self._hover: tuple[str, float, float] | None = None
        self._message = ""
        self._banner_shown: tuple[str, str] | None = None  # the banner's text and style sheet as last set
        self.refine_panel: RefinePanel | None = None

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
        # fixed height (one line, or two smaller ones): a banner that changes height would shift the panes
        self.banner.setFixedHeight(self.banner.two_line_height(padding=4))
        self.banner.setWordWrap(False)
        central = QWidget()
        layout = QVBoxLayout(central)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addWidget(self.banner)
        layout.addWidget(self.splitter, 1)
        self.setCentralWidget(central)

        self.overlays = PaneOverlays(self.workspace, self.panes)
        self.solver = SolveRunner(self.workspace, self)
        self.solver.busy_changed.connect(lambda _busy: self._update_banner())
        self._build_status_bar()
        self._build_docks()
        self.solver.hold_repaints([pane.view.viewport() for pane in self.panes.values()], after=[self.table.viewport()])
        self.block_mode = BlockMode(self)
        build_actions(self)
        build_menus_and_toolbar(self)
        self.update_recent_menu()
        self._connect_panes()
        self.workspace.events.solution_changed.connect(self._on_solution_changed)
        self.workspace.events.pending_changed.connect(lambda *_: self._update_banner())
        self.workspace.events.selection_changed.connect(self._on_selection_changed)

        self._hover_timer = QTimer(self)
        self._hover_timer.setSingleShot(True)
        self._hover_timer.setInterval(0)  # coalesce all moves queued before the next paint
        self._hover_timer.timeout.connect(self._apply_hover)
        self.autosaver = Autosaver(prefs.recovery_directory(self.settings), lambda: self.document,
                                   self.is_modified, parent=self)
        if persistent:
            self.autosaver.start()
        self.undo_stack.cleanChanged.connect(self._update_title)
        self.activity_log = install_activity_log(self)  # edits, status messages and dialogs, in the log file
        follow_file_dialogs(QApplication.instance())  # Qt's own file dialog at a size that shows its columns
        self.resize(FIRST_WINDOW_SIZE)
        if persistent and prefs.restore_window_layout(self.settings, self):
            self.dock_layout.mode = prefs.saved_layout_mode(self.settings)  # a restored arrangement stays
        fit_to_screen(self)  # the first size, or one restored from a larger screen, never reaches past the screen
        if persistent:
            # the layout of a session with a block shows the Block dock: a pair project has none
            self.block_mode.dock.setVisible(self.workspace.block is not None)
        self.set_project(Project())

    # ------------------------------------------------------------------ the workspace's state
    @property
    def solution(self) -> Any:
        return self.workspace.solution

    @property
    def solve_ms(self) -> float:
        return self.workspace.solve_ms

    @property
    def pending(self) -> PendingPair | None:
        return self.workspace.pending

    @property
    def selected_id(self) -> str | None:
        return self.workspace.selected_id

    @property
    def solving(self) -> bool:
        """True while a worker solve is running or queued."""
        return self.solver.solving

    @property
    def show_all_lines(self) -> bool:
        return self.overlays.show_all_lines

    @property
    def fundamental(self) -> np.ndarray | None:
        """The solved F (pixels, ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``) or ``None``."""
        return self.overlays.fundamental

    def epipolar_line(self, side: str, xy: tuple[float, float]) -> tuple[float, float, float] | None:
        """The epipolar line in the *other* image of the point ``xy`` measured on ``side``."""
        return self.overlays.epipolar_line(side, xy)

    def predicted_partner(self) -> tuple[float, float] | None:
        return self.overlays.predicted_partner()

    def suspicious_points(self) -> list[tuple[str, float]]:
        """Points the mis-click check flags, ``(id, re-fitted residual px)``, worst first."""
        return self.workspace.suspicious_points()

    # ------------------------------------------------------------------ building
    def _build_status_bar(self) -> None:
        bar = self.statusBar()
        self.coord_label = QLabel("")
        mono = QFont("monospace")
        mono.setStyleHint(QFont.StyleHint.Monospace)
        self.coord_label.setFont(mono)
        # as wide as a position in px needs (it grows for mm): at 1280 px the messages keep room left of it
        self.coord_label.setMinimumWidth(self.coord_label.fontMetrics().horizontalAdvance(
            coordinate_text("right", -99999.99, -99999.99)) + 2 * STATUS_LABEL_MARGIN)
        self.solve_label = QLabel("")
        self.band_label = QLabel("")  # the 95 % band of the epipolar line at the cursor
        self.refine_label = RefineOutcomeLabel(self.undo_stack)  # the last correlation fine-tune, for a while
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
        for label in (self.refine_label, self.band_label, self.solve_label, self.scanner_label, self.coord_label):
            label.setContentsMargins(STATUS_LABEL_MARGIN, 0, STATUS_LABEL_MARGIN, 0)  # the texts never run together
        for widget in (self.refine_label, self.band_label, self.solve_label, self.scanner_label, self.progress,
                       self.cancel_load_button, self.coord_label):
            bar.addPermanentWidget(widget)

    def _build_docks(self) -> None:
        self.points_dock = QDockWidget("Points", self)
        self.points_dock.setObjectName("pointsDock")
        self.results_dock = QDockWidget("Solution", self)
        self.results_dock.setObjectName("resultsDock")
        self.refine_dock = QDockWidget("Fine-tune", self)
        self.refine_dock.setObjectName("refineDock")
        self.results_panel = ResultsPanel(workspace=self.workspace)
        self.results_panel.point_activated.connect(lambda pid: self.select_point(pid, centre=True))
        self.results_dock.setWidget(self.results_panel)
        self.table = PointsTableView(self.workspace, self.undo_stack)
        self.table.point_selected.connect(self._on_table_selected)
        self.table.message.connect(self.show_message)
        self.points_dock.setWidget(self.table)
        self.history_dock = UndoHistoryDock(self.undo_stack, self)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.points_dock)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.results_dock)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.history_dock)
        self.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, self.refine_dock)
        self.solve_history_dock = add_solve_history_dock(self)  # rms, σ₀, epipoles against the points
        self.dock_layout = DockLayout(self)  # wide, or compact in a small window (apdesk.qt.window_layout)
        self.dock_layout.apply(WIDE)
        # before the Block dock is added (BlockMode): the pair layout's height is taken while it is still the pair's
        self.workspace.events.block_changed.connect(self.dock_layout.follow_block)

    def _connect_panes(self) -> None:
        for pane in self.panes.values():
            pane.clicked.connect(self._on_pane_clicked)
            pane.click_refused.connect(self.show_message)
            pane.point_clicked.connect(self._on_marker_clicked)
            pane.point_dragged.connect(self._on_point_dragged)
            pane.hovered.connect(self._on_hover)
            pane.hover_left.connect(self._on_hover_left)
            pane.nudge.connect(self._on_nudge)
            pane.cancel.connect(lambda _side: self.cancel_pending())
            pane.files_dropped.connect(self.on_files_dropped_on_pane)
            pane.image_loaded.connect(self._on_image_loaded)
            pane.load_progress.connect(self._update_progress)

    # ------------------------------------------------------------------ the document
    def set_project(self, project: Project) -> None:
        """Show ``project`` (a new document: the undo history starts empty)."""
        old = self.workspace.project
        old.events.points_changed.disconnect(self._on_points_changed)
        old.events.images_changed.disconnect(self._on_images_changed)
        old.events.settings_changed.disconnect(self._on_settings_changed)
        self._dirty = False
        self.undo_stack.clear()
        self.undo_stack.setClean()
        self.workspace.set_project(project)
        block_title = self.block_mode.title()
        self.history_dock.set_start(start_label(project.path) if block_title is None else f"Showing {block_title}")
        if self._hover is not None:  # the old project's hover line and band go with it
            self._on_hover_left(self._hover[0])
        project.events.points_changed.connect(self._on_points_changed)
        project.events.images_changed.connect(self._on_images_changed)
        project.events.settings_changed.connect(self._on_settings_changed)
        self._replace_refine_panel()
        for side in SIDES:
            self.load_side(side)
        self.resolve()
        self.refine_label.setText("")
        self.update_scanner_label()
        self._update_title()

    def _replace_refine_panel(self) -> None:
        self.refine_panel = RefinePanel(self.project, self.undo_stack, every_click=self.act_fine_tune.isChecked())
        self.refine_panel.enabled_box.toggled.connect(self.act_fine_tune.setChecked)  # the action remembers it
        self.refine_dock.setWidget(self.refine_panel)

    def is_modified(self) -> bool:
        return self._dirty or not self.undo_stack.isClean()

    def mark_dirty(self) -> None:
        """Changed outside the undo stack (a photograph, a recovered file)."""
        self._dirty = True
        self._update_title()

    def mark_saved(self) -> None:
        self._dirty = False
        self.undo_stack.setClean()
        self._update_title()

    def _update_title(self, *_: Any) -> None:
        name = self.block_mode.title() or (self.project.path.name if self.project.path else "untitled")
        self.setWindowTitle(f"{name}[*] — apdesk")
        self.setWindowModified(self.is_modified())

    def load_side(self, side: str) -> None:
        self.panes[side].load_file(self.project.images.get(side))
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
        self.load_side(side)

    def _on_settings_changed(self, key: str) -> None:
        if key in REFINE_KEYS:
            return  # undo steps (the undo stack tracks modified); the solve does not use them
        if key in SCANNER_KEYS:  # an undo step, display only: the solve does not depend on it
            self.update_scanner_label()
            return
        self.mark_dirty()  # other settings are not undo steps (yet)
        self.resolve()

    def _on_image_loaded(self, side: str, ok: bool, message: str) -> None:
        self._update_progress()
        if not ok and message == "loading cancelled":
            pass  # cancel_loading says so
        elif not ok:
            self.show_message(f"Could not load the {side} photograph: {message}")
        elif not self.images_loading():
            self.statusBar().clearMessage()
        self.overlays.image_changed(side)  # the lines follow the frame; the markers are drawn anew anyway
        self._update_banner()
        if not self.images_loading():
            self.images_ready.emit()

    # ------------------------------------------------------------------ solving
    def _on_points_changed(self, kind: str, point_id: str | None) -> None:
        self.resolve()

    def resolve(self) -> None:
        """Re-solve the orientation (GUI thread or worker, :class:`SolveRunner`); the views follow the workspace."""
        self.solver.request()
        self._update_banner()  # while a worker solves, the banner says the figures are being replaced

    def _on_solution_changed(self, solution: Any) -> None:
        self._update_banner()
        self.solved.emit(solution)

    def refresh_overlays(self) -> None:
        """Draw every marker and line anew (the panes follow the workspace by themselves)."""
        self.overlays.rebuild()

    # ------------------------------------------------------------------ banner and status
    def refresh_banner(self) -> None:
        """Say anew what the banner says (the workspace changed in a way it does not announce itself)."""
        self._update_banner()

    def _update_banner(self) -> None:
        style, text = banner_state(self.workspace, self.panes, self.fundamental is not None)
        awaited = self.block_mode.banner_text()
        if awaited is not None:
            style, text = "pending", awaited
        if self.solving and style in ("ok", "warn", "error"):
            text = "Solving… — " + text  # a worker solve is running: what follows is the previous state
        shown = ("  " + text, f"#banner {{ {BANNER_STYLES[style]} padding: 4px 10px; }}")
        if shown != self._banner_shown:  # a click announces the same state up to 5 times: the
            self._banner_shown = shown  # elision (a text measure per word) and the style's repolish once
            self.banner.setText(shown[0])
            self.banner.setStyleSheet(shown[1])
        solution = self.solution
        if solution is not None:
            if solution:
                rms = getattr(solution, "rms_epipolar_px", None)
                rms_text = f"rms {rms:.3f} px" if isinstance(rms, (int, float)) and math.isfinite(rms) else ""
                self.solve_label.setText(f"{rms_text}   solve {self.solve_ms:.1f} ms")
            else:
                n = self.workspace.used_point_count()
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
        """The loupe on or off in both panes; remembered across sessions."""
        for pane in self.panes.values():
            pane.set_loupe(enabled)
        if self.persistent:
            prefs.set_loupe_on(self.settings, enabled)

    def set_loupe_follows(self, follows: bool) -> None:
        """The loupe beside the cursor (True) or parked in a pane's corner; remembered across sessions."""
        for pane in self.panes.values():
            pane.set_loupe(pane.loupe_enabled, follows=follows)
        if self.persistent:
            prefs.set_loupe_follows(self.settings, follows)

    def set_long_crosshair(self, enabled: bool) -> None:
        for pane in self.panes.values():
            pane.set_long_crosshair(enabled)

    def set_fine_tune(self, enabled: bool) -> None:
        """Fine-tune every new click on/off: the operator's setting (remembered), no undo step, the project unchanged.

        The Fine-tune dock's box follows (and sets this action in turn).
        """
        if self.refine_panel is not None:
            self.refine_panel.enabled_box.setChecked(bool(enabled))
        if self.persistent:
            prefs.set_fine_tune_every_click(self.settings, enabled)

    def set_show_all_lines(self, enabled: bool) -> None:
        self.overlays.set_show_all_lines(enabled)

    # ------------------------------------------------------------------ hover and coordinates
    def _on_hover(self, side: str, x: float, y: float) -> None:
        self._hover = (side, x, y)
        self._show_coordinates(side, x, y)
        if not self._hover_timer.isActive():
            self._hover_timer.start()

    def _on_hover_left(self, side: str) -> None:
        if self._hover is not None and self._hover[0] == side:
            self._hover = None
            self.panes[other_side(side)].set_hover_line(None)
            self.overlays.set_hover(None)
            self.band_label.setText("")
            self.coord_label.setText("")

    def _apply_hover(self) -> None:
        """Draw the epipolar line of the cursor (or of the marker under it) in the other image."""
        if self._hover is None:
            return
        side, x, y = self._hover
        cursor = (x, y)
        pane = self.panes[side]
        hit = pane.markers.hit_test(pane.viewbox.mapViewToScene(QPointF(x, y)))
        if hit is not None and hit in self.project and self.project.point(hit).xy(side) is not None:
            x, y = self.project.point(hit).xy(side)
        self.panes[other_side(side)].set_hover_line(self.epipolar_line(side, (x, y)))
        self.overlays.set_hover(side, (x, y))
        self.band_label.setText(self.overlays.band_status(side, cursor, (x, y)))

    def _show_coordinates(self, side: str, x: float, y: float) -> None:
        text = coordinate_text(side, x, y)
        size_mm = self.pixel_size_mm()
        if size_mm is not None:
            text += f"   ({x * size_mm:9.3f}, {y * size_mm:9.3f} mm)"
        self.coord_label.setText(text)

    # ------------------------------------------------------------------ measuring
    def _on_pane_clicked(self, side: str, x: float, y: float) -> None:
        self.last_clicked_side = side  # F fine-tunes the selected point there
        xy = measured_xy(x, y)
        if self.block_mode.handle_click(side, xy):  # the selected point of the block, in this photograph
            return
        pending = self.workspace.pending
        if pending is None:
            role = self.project.next_basic_role()
            existing = self.project.basic_point(role) if role else None
            if existing is not None and existing.xy(side) is None:
                self.push_edit(MovePointCommand, self.project, existing.id, side, xy)
                self.select_point(existing.id, centre=False)
                return
            if existing is not None:
                role = None  # G-point measured on this side already: a tie point
            self.workspace.set_pending(PendingPair(side, xy, self.workspace.next_id(), role))
        elif side == pending.side:
            self.workspace.set_pending(PendingPair(side, xy, pending.point_id, pending.role))  # re-place
        else:
            point = pending.point_with(measured_xy(*self._fine_tuned(side, xy)))
            self.workspace.set_pending(None)
            if self.push_edit(AddPointCommand, self.project, point) is None:
                self.select_point(point.id, centre=False)

    def _fine_tuned(self, side: str, click_xy: tuple[float, float]) -> tuple[float, float]:
        """The second click, fine-tuned by correlation when that is switched on."""
        pending = self.workspace.pending
        if pending is None or not self.act_fine_tune.isChecked():
            return click_xy
        result = refine_partner(self, pending.side, pending.xy, side, click_xy)
        xy = finite_xy(getattr(result, "xy", None)) or click_xy
        self.refine_label.show_outcome(result, click_xy, xy)
        return xy

    def fine_tune_selected(self) -> bool:
        """F: refine the selected point by correlation along its epipolar band, as in Hugin (one undo step).

        The point moves in the image clicked last (after measuring a pair: its second click), the patch about
        its position in the other image being the template; the coefficient goes to the status bar. A
        refused match (coefficient below the Fine-tune dock's minimum, no texture) moves nothing.
        """
        point = self.workspace.selected_point()
        if point is None or not point.is_paired:
            self.show_message("Fine-tune: select a point measured in both photographs (click its marker), "
                              "then press F")
            return False
        side = getattr(self, "last_clicked_side", "right")
        anchor = other_side(side)
        before = point.xy(side)
        result = refine_partner(self, anchor, point.xy(anchor), side, before)
        xy = finite_xy(getattr(result, "xy", None)) or before
        self.refine_label.show_outcome(result, before, xy)
        if not result or math.hypot(xy[0] - before[0], xy[1] - before[1]) < 1e-9:
            return False
        return self.push_edit(MovePointCommand, self.project, point.id, side, measured_xy(*xy)) is None

    def push_edit(self, command_cls, *args, **kwargs) -> str | None:
        """Push an undo command; a refusal is shown in the status bar and returned."""
        message = push_edit(self.undo_stack, command_cls, *args, **kwargs)
        if message:
            self.show_message(message)
        return message

    def cancel_pending(self) -> None:
        """Esc: forget a half-made pair."""
        if self.workspace.pending is not None:
            self.workspace.set_pending(None)
            self.show_message("Half-made pair cancelled")
        elif self.block_mode.deselect():
            self.show_message("The next click begins a new point")

    def _on_marker_clicked(self, side: str, point_id: str) -> None:
        pending = self.workspace.pending
        if pending is not None and side != pending.side:
            xy = self.project.point(point_id).xy(side)
            if xy is not None:  # a partner click that landed on a marker: still a partner click
                self._on_pane_clicked(side, *xy)
                return
        self.select_point(point_id, centre=False)

    def _on_point_dragged(self, side: str, point_id: str, x: float, y: float, finished: bool) -> None:
        key = (point_id, side)
        if key not in self._drag_ids:
            self._drag_ids[key] = new_drag_id()
            self.select_point(point_id, centre=False)
        self.push_edit(MovePointCommand, self.project, point_id, side, measured_xy(x, y),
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
        self.push_edit(MovePointCommand, self.project, pid, side, measured_xy(xy[0] + dx, xy[1] + dy),
                       drag_id=drag_id)

    # ------------------------------------------------------------------ selection
    def select_point(self, point_id: str | None, centre: bool = True) -> None:
        """Select a point in both panes and the table; ``centre`` pans to it."""
        self.workspace.select(point_id)
        point = self.workspace.selected_point()
        if point is not None and centre:
            for side in SIDES:
                xy = point.xy(side)
                if xy is not None:
                    self.panes[side].ensure_visible(*xy)

    def _on_selection_changed(self, old_id: str | None, new_id: str | None) -> None:
        self.table.select_point(new_id)

    def _on_table_selected(self, point_id: str) -> None:
        self.select_point(point_id or None, centre=True)

    def delete_selected(self) -> None:
        """Delete the selected point; the point after it (else before it) becomes the selection."""
        if self.selected_id is not None and self.selected_id in self.project:
            index = self.project.index_of(self.selected_id)
            if self.push_edit(RemovePointCommand, self.project, self.selected_id) is None:
                points = self.project.points
                if points:
                    self.select_point(points[min(index, len(points) - 1)].id, centre=False)

    def rename_selected(self) -> None:
        pid = self.selected_id
        if pid is None or pid not in self.project:
            self.show_message("Select a point to rename")
            return
        prompt, typed = f"New id for point {pid}:", pid
        while True:  # a refused id (taken, empty, a basic role's name) asks again, the typed text kept
            new_id, ok = QInputDialog.getText(self, "Rename point", prompt, text=typed)
            if not ok or new_id.strip() == pid:
                return
            refusal = self.push_edit(RenamePointCommand, self.project, pid, new_id)
            if refusal is None:
                self.select_point(new_id.strip(), centre=False)
                return
            prompt, typed = f"{refusal}\n\nNew id for point {pid}:", new_id

    def toggle_check_selected(self) -> None:
        pid = self.selected_id
        if pid is None or pid not in self.project:
            self.show_message("Select a point to mark as check point")
            return
        self.push_edit(SetCheckCommand, self.project, pid, not self.project.point(pid).check)

    # ------------------------------------------------------------------ closing
    def closeEvent(self, ev) -> None:  # Qt override
        if self.persistent and not self.ask_save_changes():
            ev.ignore()
            return
        for pane in self.panes.values():
            pane.cancel_loading()  # a loader still running stops at its next step
        if self.persistent:
            prefs.save_window_layout(self.settings, self, self.dock_layout.mode)
            self.autosaver.stop()
        ev.accept()
