"""The history of the solve: rms, σ₀ and the epipoles against the number of points, as the operator measures.

:class:`SolveHistory` records one :class:`HistoryEntry` per step of the undo history: after every
solve of the workspace, the entry of the undo stack's current index is (re)written (once the stack has
settled: a solve in the GUI thread runs inside the push, before the index moves), so an undo shows the curve of the steps before it and
a redo brings the later ones back; a new edit after an undo drops the steps it discarded. A project
just opened has no history of its own: :meth:`SolveHistory.replay` solves the prefixes of its points
in their stored order (the order they were measured in) with the project's own settings, so a student
opening the paper's example or the demo sees how the solution converged.

:class:`SolveHistoryPlot` draws it with pyqtgraph: the rms of the epipolar residuals and σ₀ (px) on
the left, the epipoles' pixel coordinates on the right, against the number of points used; the replayed prefixes
are dashed, the session's steps solid. An epipole at infinity (or a step without a solution) leaves a
gap, never a NaN on screen.

Signals
-------
SolveHistory.changed()
    The entries changed (a solve, a replay, another project).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, Qt, QTimer, Signal
from PySide6.QtGui import QUndoStack
from PySide6.QtWidgets import QCheckBox, QDockWidget, QHBoxLayout, QLabel, QVBoxLayout, QWidget

from apdesk.core.correlation import MIN_POINTS
from apdesk.project.model import Point
from apdesk.project.solve import solve_with_settings
from apdesk.project.workspace import Workspace
from apdesk.qt.pane_overlays import finite_xy

__all__ = ["HistoryEntry", "entry_of_solution", "SolveHistory", "SolveHistoryPlot", "add_solve_history_dock",
           "MAX_REPLAY_SOLVES", "MAX_REPLAY_POINTS"]

#: A replay solves at most this many prefixes (evenly spread from 8 points to all).
MAX_REPLAY_SOLVES = 40
#: Projects with more points are not replayed (each prefix solve would take too long on the GUI thread).
MAX_REPLAY_POINTS = 2000

#: Colours of the curves.
CURVE_COLOURS = {"rms": "#35d0ff", "sigma0": "#ffb020", "left_x": "#ff6a3d", "left_y": "#ffd43b",
                 "right_x": "#5dff6a", "right_y": "#b197fc"}


def _finite(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class HistoryEntry:
    """One solve: how many points, and the figures that converge.

    Attributes
    ----------
    n_points : int
        Homologous points used (basic points included).
    rms_px, sigma0_px : float or None
        RMS epipolar residual and σ₀ (None: unsolved, or σ₀ without redundancy).
    epipole_left, epipole_right : (x, y) or None
        Pixel epipoles (None: unsolved or at infinity).
    solved : bool
    """

    n_points: int
    rms_px: float | None = None
    sigma0_px: float | None = None
    epipole_left: tuple[float, float] | None = None
    epipole_right: tuple[float, float] | None = None
    solved: bool = False


def entry_of_solution(solution: Any, n_points: int) -> HistoryEntry:
    """The :class:`HistoryEntry` of a solve (a failed one records only its point count)."""
    if solution is None or not bool(solution):
        return HistoryEntry(int(n_points))
    estimate = getattr(solution, "estimate", None)
    sigma0 = _finite(getattr(estimate, "sigma0_px", None)) if estimate is not None else None
    if estimate is not None and int(getattr(estimate, "dof", 0) or 0) <= 0:
        sigma0 = None
    return HistoryEntry(int(n_points), _finite(solution.rms_epipolar_px), sigma0,
                        finite_xy(solution.epipole_left_pixel), finite_xy(solution.epipole_right_pixel), True)


def _prefix_sizes(n: int, count: int = MAX_REPLAY_SOLVES) -> list[int]:
    if n < MIN_POINTS:
        return []
    sizes = sorted({int(round(v)) for v in np.linspace(MIN_POINTS, n, min(count, n - MIN_POINTS + 1))})
    return [s for s in sizes if MIN_POINTS <= s <= n]


def replay_entries(points: Sequence[Point], settings: dict[str, Any]) -> list[HistoryEntry]:
    """Solves of the first k points (in their stored order, k = 8 … n, at most :data:`MAX_REPLAY_SOLVES`).

    Only paired points that enter the solve are counted (check points and one-sided points are kept in
    every prefix but do not count); the solve is :func:`apdesk.project.solve.solve_with_settings`, the
    window's and ``apdesk solve``'s.
    """
    points = list(points)
    counted = [k for k, p in enumerate(points) if p.is_paired and not p.check]
    if len(points) > MAX_REPLAY_POINTS:
        return []
    entries = []
    for size in _prefix_sizes(len(counted)):
        last = counted[size - 1]
        prefix = points[:last + 1]
        solution = solve_with_settings(prefix, settings)
        entries.append(entry_of_solution(solution, size))
    return entries


class SolveHistory(QObject):
    """The solves of a session, one per undo step, and the replay of an opened project.

    Parameters
    ----------
    workspace : Workspace
        Each ``solution_changed`` records an entry; a new project starts a new history.
    undo_stack : QUndoStack
        Its index names the step of a solve.
    """

    changed = Signal()

    def __init__(self, workspace: Workspace, undo_stack: QUndoStack, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        self.undo_stack = undo_stack
        self._by_step: dict[int, HistoryEntry] = {}
        self._replayed: list[HistoryEntry] = []
        self._replay_of: Any = None  # the project the replay was made for
        self._project: Any = workspace.project
        self._pending = False  # a solve not recorded yet
        self._record_timer = QTimer(self)  # a child: it dies with the history (and the window)
        self._record_timer.setSingleShot(True)
        self._record_timer.setInterval(0)
        self._record_timer.timeout.connect(self._record)
        events = workspace.events
        events.solution_changed.connect(self._on_solution)
        events.project_changed.connect(self._on_project)
        # the workspace is plain Python and may outlive the window: stop listening when the history goes
        on_solution, on_project = self._on_solution, self._on_project
        self.destroyed.connect(lambda *_: (events.solution_changed.disconnect(on_solution),
                                           events.project_changed.disconnect(on_project)))

    # ---- the data ----------------------------------------------------------------------
    @property
    def entries(self) -> list[HistoryEntry]:
        """The session's solves up to the current undo step, in the order they were made."""
        self._record()
        index = self.undo_stack.index()
        return [self._by_step[k] for k in sorted(self._by_step) if k <= index]

    @property
    def replayed(self) -> list[HistoryEntry]:
        """The opened project's prefixes (:meth:`replay`), empty until it ran."""
        return list(self._replayed)

    def replay(self) -> list[HistoryEntry]:
        """Solve the prefixes of the project's points as stored (once per project)."""
        project = self.workspace.project
        if self._replay_of is not project:
            self._replay_of = project
            self._replayed = replay_entries(list(project), dict(project.settings))
            self.changed.emit()
        return self.replayed

    def series(self, entries: Sequence[HistoryEntry]) -> dict[str, np.ndarray]:
        """Arrays ``n`` and ``rms``, ``sigma0``, ``left_x``, ``left_y``, ``right_x``, ``right_y`` of ``entries``
        (NaN where a value is missing: the plot leaves those out and a gap in the curve)."""
        def column(get) -> np.ndarray:
            return np.array([np.nan if get(e) is None else get(e) for e in entries], dtype=float)

        return {
            "n": np.array([e.n_points for e in entries], dtype=float),
            "rms": column(lambda e: e.rms_px),
            "sigma0": column(lambda e: e.sigma0_px),
            "left_x": column(lambda e: None if e.epipole_left is None else e.epipole_left[0]),
            "left_y": column(lambda e: None if e.epipole_left is None else e.epipole_left[1]),
            "right_x": column(lambda e: None if e.epipole_right is None else e.epipole_right[0]),
            "right_y": column(lambda e: None if e.epipole_right is None else e.epipole_right[1]),
        }

    # ---- events -----------------------------------------------------------------------------
    def _on_project(self, project: Any) -> None:
        self._project = project
        self._by_step = {}
        self._pending = False
        self._replayed = []
        self._replay_of = None
        self.changed.emit()

    def _on_solution(self, solution: Any) -> None:
        # A solve in the GUI thread runs inside QUndoStack.push() / undo(), before the stack's index moves:
        # the entry is written once the stack has settled (the next event-loop turn, or the next read).
        if not self._pending:
            self._pending = True
            self._record_timer.start()

    def _record(self) -> None:
        if not self._pending:
            return
        self._pending = False
        index, count = self.undo_stack.index(), self.undo_stack.count()
        # steps past the stack's end were discarded by an edit after an undo
        self._by_step = {k: e for k, e in self._by_step.items() if k <= count}
        n_points = self.workspace.used_point_count()
        if n_points == 0:  # nothing measured at this step: nothing to plot
            self._by_step.pop(index, None)
        else:
            self._by_step[index] = entry_of_solution(self.workspace.solution, n_points)
        self.changed.emit()


class SolveHistoryPlot(QWidget):
    """Two small plots of a :class:`SolveHistory` against the number of points.

    Left: rms and σ₀ [px]; right: the pixel coordinates of both epipoles. The project's replayed
    prefixes are dashed (when "as stored" is ticked), the session's solves solid, with a dot per solve.

    Attributes
    ----------
    curves : dict (series, kind) -> PlotDataItem
        ``kind`` is ``"session"`` or ``"replay"``; ``series`` one of :data:`CURVE_COLOURS`.
    """

    def __init__(self, history: SolveHistory, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.history = history
        self.graphics = pg.GraphicsLayoutWidget(self)
        self.graphics.setBackground("#1e1f22")
        self.quality_plot = self.graphics.addPlot(row=0, col=0)
        self.epipole_plot = self.graphics.addPlot(row=0, col=1)
        for plot, title in ((self.quality_plot, "rms, σ₀ [px]"), (self.epipole_plot, "epipoles [px]")):
            plot.setTitle(title, size="8pt")
            plot.setLabel("bottom", "points used")
            plot.showGrid(x=True, y=True, alpha=0.25)
            for side in ("left", "bottom"):
                plot.getAxis(side).enableAutoSIPrefix(False)
            plot.addLegend(offset=(-5, 5), labelTextSize="7pt")
        self.epipole_plot.setXLink(self.quality_plot)
        names = {"rms": "rms", "sigma0": "σ₀", "left_x": "x′0", "left_y": "y′0", "right_x": "x″0",
                 "right_y": "y″0"}
        self.curves: dict[tuple[str, str], pg.PlotDataItem] = {}
        for key, colour in CURVE_COLOURS.items():
            plot = self.quality_plot if key in ("rms", "sigma0") else self.epipole_plot
            solid = pg.mkPen(colour, width=1.6)
            dashed = pg.mkPen(colour, width=1.0, style=Qt.PenStyle.DashLine)
            self.curves[(key, "session")] = plot.plot([], [], pen=solid, symbol="o", symbolSize=4,
                                                      symbolBrush=colour, symbolPen=None, name=names[key])
            self.curves[(key, "replay")] = plot.plot([], [], pen=dashed)
        self.replay_box = QCheckBox("as stored", self)
        self.replay_box.setToolTip("Also show the project's points solved in their stored order (8, 9, … all)")
        self.replay_box.setChecked(True)
        self.replay_box.toggled.connect(lambda _on: self.refresh())
        self.summary = QLabel("", self)
        self.summary.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        bar = QHBoxLayout()
        bar.setContentsMargins(4, 0, 4, 0)
        bar.addWidget(self.summary, 1)
        bar.addWidget(self.replay_box)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addLayout(bar)
        layout.addWidget(self.graphics, 1)
        #: True while the curves lag behind the history (it changed while the plot was hidden).
        self.stale = False
        history.changed.connect(self._on_history_changed)
        self.refresh()

    def showEvent(self, event) -> None:  # Qt override: the replay runs when somebody looks
        super().showEvent(event)
        self.refresh()

    def on_screen(self) -> bool:
        """Shown and not a tab behind another dock (Qt moves those off the window: no visible region)."""
        return self.isVisible() and not self.visibleRegion().isEmpty()

    def catch_up(self) -> None:
        """Redraw when the history changed while the plot was off screen (its dock's tab was raised)."""
        if self.stale and self.on_screen():
            self.refresh()

    def _on_history_changed(self) -> None:
        """Redraw the curves while on screen; off screen (a tab behind the undo history) only note it and
        redraw when shown: twelve ``setData`` per solve cost a click 15-20 ms for nobody to see."""
        if self.on_screen():
            self.refresh()
        else:
            self.stale = True

    def refresh(self) -> None:
        """The curves and the summary line from the history, now."""
        self.stale = False
        replay = self.replay_box.isChecked()
        if replay and self.isVisible():
            self.history.replay()  # once per project; emits changed, which comes back here
        for kind, entries in (("session", self.history.entries),
                              ("replay", self.history.replayed if replay else [])):
            data = self.history.series(entries)
            for key in CURVE_COLOURS:
                keep = np.flatnonzero(np.isfinite(data[key]))
                # only numbers are plotted; consecutive steps are joined, a missing value leaves a gap
                connect = np.append(np.diff(keep) == 1, False)
                self.curves[(key, kind)].setData(data["n"][keep], data[key][keep], connect=connect)
        self.summary.setText(self._summary_text())

    def _summary_text(self) -> str:
        last = next((e for e in reversed(self.history.entries) if e.solved), None)
        if last is None:
            return f"no solution yet ({MIN_POINTS} points needed)"
        text = f"{last.n_points} points: rms {last.rms_px:.3f} px" if last.rms_px is not None else \
            f"{last.n_points} points"
        if last.sigma0_px is not None:
            text += f", σ₀ {last.sigma0_px:.3f} px"
        return text


def add_solve_history_dock(window: Any) -> QDockWidget:
    """The "Solve history" dock of a main window, tabbed with its undo history (``window.history_dock``)."""
    dock = QDockWidget("Solve history", window)
    dock.setObjectName("solveHistoryDock")
    window.solve_history = SolveHistory(window.workspace, window.undo_stack, window)
    plot = SolveHistoryPlot(window.solve_history, dock)
    dock.setWidget(plot)
    # a raised tab is moved back onto the window, not shown anew: its dock says so
    dock.visibilityChanged.connect(lambda visible: plot.catch_up() if visible else None)
    window.addDockWidget(Qt.DockWidgetArea.BottomDockWidgetArea, dock)
    window.tabifyDockWidget(window.history_dock, dock)
    window.history_dock.raise_()
    return dock
