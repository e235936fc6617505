"""Solve wiring: every edit of the points re-solves, and the result goes into the workspace.

:class:`SolveRunner` listens to the project's ``points_changed`` / ``settings_changed``
(through :meth:`request`, called by the window), runs the solve in the GUI thread while one
takes under :data:`SOLVE_IN_GUI_MS` and in a worker thread above that (latest request wins;
the views keep the previous solution meanwhile), and hands each result to
:meth:`apdesk.project.workspace.Workspace.set_solution`, whose ``solution_changed`` event
every view follows.

While a worker solves an edit made at rest, the widgets given to :meth:`SolveRunner.hold_repaints` (the
panes' and the table's viewports) wait for its solution, :data:`HOLD_REPAINT_MS` at most, and then paint the
edit and its solution together: one paint per solve instead of one for the edit and one for the solution
(what the GUI thread would paint meanwhile competes with the worker for the two cores and the GIL). The
panes paint first; the table follows one event-loop turn later, also after a solve in the GUI thread (the
panes' pixels reach the screen without waiting for the table's paint, 9 ms at a loaded machine's pace). When
the solve outlasts the hold, the panes show the edit alone and the table waits on for the solution
(:data:`TABLE_WAIT_MS` at most), then paints after the panes again: its paint no longer takes the cores from
the worker in mid-solve, nor goes before the panes' paint of the solution.

The worker starts as soon as the edit's handlers have returned, before the window paints what they changed
elsewhere (the banner's "Solving…", the Undo button, the table's frame): an event posted at high priority,
which Qt delivers ahead of the window's paint request posted earlier in the click, where a zero timer (or a
queued call) came only after that paint pass.

Signals
-------
busy_changed(bool)
    A worker solve started (True) or the last one ended (False).

:class:`EstimatorChoice` is the window's side of the correlation's estimator (the project setting
``estimator`` that ``apdesk solve --estimator`` reads too): two exclusive actions, each change one undo
step saved with the project.
"""

from __future__ import annotations

import ctypes
import os
import time
from typing import Any, Callable

from PySide6.QtCore import QCoreApplication, QEvent, QObject, QRunnable, Qt, QThreadPool, QTimer, Signal
from PySide6.QtGui import QAction, QActionGroup, QUndoStack
from PySide6.QtWidgets import QMenu, QWidget

from apdesk.commands.document import SetSettingCommand
from apdesk.core.stereo import DEFAULT_ESTIMATOR, ESTIMATORS
from apdesk.project.model import Project
from apdesk.project.solve import ESTIMATOR_SETTING, estimator_from_settings
from apdesk.qt.image_pane import emit_from_worker
from apdesk.project.diagnostics import MisclickCheck
from apdesk.project.workspace import SolveJob, Workspace

#: A solve slower than this (ms, with its mis-click check) moves to a worker thread. The worker's round trip
#: (its start, its result queued behind the window's paint pass, the held repaint) costs more than a short
#: solve: a 24-point click on a loaded 2-core machine, whose solve took 5-9 ms, went to the worker at 5 ms
#: and took 52-104 ms instead of 33 ms.
SOLVE_IN_GUI_MS = 15.0
#: A project with more points than this is solved in the worker from its first solve on (a
#: freshly opened 20,000-point project shows its points while the solve and the check run).
WORKER_FROM_POINTS = 1000
#: The held widgets paint an edit after this long (ms) when its worker solve takes longer.
HOLD_REPAINT_MS = 80
#: ... except the ``after`` ones (the table), which wait on for the solution, this long (ms) at most.
TABLE_WAIT_MS = 500


#: The set-threads entry points of the OpenBLAS builds found in wheels: numpy's (scipy-openblas, 64-bit
#: integers, prefixed), OpenCV's and a system library's (plain).
OPENBLAS_SET_THREADS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                        "openblas_set_num_threads64_", "openblas_set_num_threads")


def loaded_openblas_paths() -> list[str]:
    """Paths of the OpenBLAS libraries mapped into this process (Linux: ``/proc/self/maps``; elsewhere none)."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split(maxsplit=5)[-1].strip() for line in maps if "openblas" in line.lower()}
    except OSError:
        return []
    return sorted(path for path in paths if path.startswith("/"))


def limit_blas_threads(threads: int = 1) -> list[str]:
    """Make every OpenBLAS library loaded in this process use ``threads`` threads; returns the ones changed.

    OpenBLAS reads ``OPENBLAS_NUM_THREADS`` only when it is loaded (numpy's import, before the window); this
    sets the same at run time through each library's ``openblas_set_num_threads`` (threadpoolctl's way,
    without the dependency). Libraries without that entry point, and other BLAS (MKL, Accelerate), are left
    as they are.
    """
    changed = []
    for path in loaded_openblas_paths():
        try:
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)  # the one mapped: never a second copy
        except OSError:
            continue
        for name in OPENBLAS_SET_THREADS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter.argtypes = [ctypes.c_int]
                setter.restype = None
                setter(int(threads))
                changed.append(path)
                break
    return changed


class SolverCrash:
    """Stands in for a solution when the solver raised: tests false, says why."""

    error_code = "solver_error"

    def __init__(self, message: str) -> None:
        self.error_message = message

    def __bool__(self) -> bool:
        return False


def solve_safely(solve: Callable[[], Any]) -> Any:
    """``solve()``, or a :class:`SolverCrash` naming the exception (a solver bug must not take the window down)."""
    try:
        return solve()
    except Exception as exc:  # noqa: BLE001 - reported in the banner and the results panel
        return SolverCrash(f"the solver failed: {exc}")


class _SolveSignals(QObject):
    done = Signal(object, float, object)  # solution, milliseconds, MisclickCheck


class _SolveTask(QRunnable):
    """One solve of a captured project state, with its mis-click check, off the GUI thread."""

    def __init__(self, job: SolveJob) -> None:
        super().__init__()
        self.job = job
        self.signals = _SolveSignals()

    def run(self) -> None:
        t0 = time.perf_counter()
        solution = solve_safely(self.job.solve)
        ms = (time.perf_counter() - t0) * 1e3
        check = self.job.check(solution)  # the slow part with thousands of points: not in the GUI thread
        emit_from_worker(self.signals.done, solution, ms, check)


class SolveRunner(QObject):
    """Re-solves the workspace's project on request, in the GUI thread or a worker.

    Parameters
    ----------
    workspace : Workspace
        Its project is solved; results go to :meth:`Workspace.set_solution`.
    """

    busy_changed = Signal(bool)
    #: The event that starts the worker (:meth:`customEvent`), posted at high priority.
    START_EVENT = QEvent.Type(QEvent.registerEventType())

    def __init__(self, workspace: Workspace, parent: QObject | None = None) -> None:
        super().__init__(parent)
        limit_blas_threads(1)  # see the module: the solves are small, a spinning BLAS thread slows the GUI
        self.workspace = workspace
        #: True while solves take longer than SOLVE_IN_GUI_MS (hysteresis: back below half of it).
        self.in_worker = False
        self._task: _SolveTask | None = None
        self._again = False
        self._source: Project | None = None
        self._held: list[QWidget] = []
        self._held_after: list[QWidget] = []
        self._holding = False
        self._after_held = False  # the ``after`` widgets' updates are off (held, or deferred one turn)
        self._hold_timer = QTimer(self)
        self._hold_timer.setSingleShot(True)
        self._hold_timer.timeout.connect(self._release_repaints)
        self._after_timer = QTimer(self)
        self._after_timer.setSingleShot(True)
        self._after_timer.setInterval(0)
        self._after_timer.timeout.connect(self._release_after)
        self._started: _SolveTask | None = None

    def customEvent(self, event: QEvent) -> None:  # Qt override
        if event.type() == self.START_EVENT:
            self._start_task()

    def _start_task(self) -> None:
        """Start the queued worker solve (the click's other handlers have run: they no longer compete)."""
        if self._task is not None and self._started is not self._task:
            self._started = self._task
            QThreadPool.globalInstance().start(self._task)

    def hold_repaints(self, widgets: list[QWidget], after: list[QWidget] | None = None) -> None:
        """The widgets whose repaint waits for a worker solve of an edit made at rest (see the module); those
        ``after`` are released one event-loop turn later (they paint after the first, e.g. the panes)."""
        self._held = list(widgets)
        self._held_after = list(after or [])

    @property
    def holding(self) -> bool:
        """True while the held widgets wait for a solution."""
        return self._holding

    def _hold_repaints(self) -> None:
        if (self._held or self._held_after) and not self._holding:
            self._holding = True
            self._after_timer.stop()
            for widget in self._held + self._held_after:
                widget.setUpdatesEnabled(False)
            self._after_held = bool(self._held_after)
            self._hold_timer.start(HOLD_REPAINT_MS)

    def _release_repaints(self) -> None:
        """The held widgets paint again (re-enabled, each is repainted once, whole); the later ones next turn,
        or, while the worker still solves (the hold ran out), once its solution is in (TABLE_WAIT_MS at most)."""
        self._hold_timer.stop()
        if self._holding:
            self._holding = False
            for widget in self._held:
                widget.setUpdatesEnabled(True)
            self._after_timer.start(TABLE_WAIT_MS if self._task is not None else 0)
        elif self._after_held:  # the solution came after the hold ran out: the table after the panes' paint
            self._after_timer.start(0)

    def _defer_after(self) -> None:
        """The ``after`` widgets paint one event-loop turn after the others (a solve in the GUI thread)."""
        if self._held_after and not self._holding and not self._after_held:
            for widget in self._held_after:
                widget.setUpdatesEnabled(False)
            self._after_held = True
            self._after_timer.start(0)

    def _release_after(self) -> None:
        if not self._holding:
            self._after_held = False
            for widget in self._held_after:
                widget.setUpdatesEnabled(True)

    @property
    def solving(self) -> bool:
        """True while a worker solve is running or queued."""
        return self._task is not None or self._again

    def request(self) -> None:
        """Solve the current points now (fast solves) or in the worker (slow ones)."""
        self._request(at_rest=self._task is None and not self._again)

    def _request(self, at_rest: bool) -> None:
        """``at_rest``: no solve was running (a click, not the next move of a drag): the repaints wait for it."""
        project = self.workspace.project
        if len(project) > WORKER_FROM_POINTS:
            self.in_worker = True
        if not self.in_worker:
            job = SolveJob(project)
            t0 = time.perf_counter()
            solution = solve_safely(job.solve)
            ms = (time.perf_counter() - t0) * 1e3
            check = job.check(solution)
            if at_rest:
                self._defer_after()
            self._apply(solution, ms, check, total_ms=(time.perf_counter() - t0) * 1e3)
            return
        if self._task is not None:
            self._again = True  # solve once more with the newest points when this one ends
            return
        self._source = project
        task = _SolveTask(SolveJob(project))
        task.signals.done.connect(self._on_done)
        self._task = task
        if at_rest:
            self._hold_repaints()
        # once this event's handlers are done (they no longer compete for the GIL), before the window's paint
        QCoreApplication.postEvent(self, QEvent(self.START_EVENT), Qt.EventPriority.HighEventPriority.value)
        self.busy_changed.emit(True)

    def _on_done(self, solution: Any, ms: float, check: MisclickCheck) -> None:
        self._task = None
        if self._source is not self.workspace.project:  # solved a document that is gone
            self._again = True
        else:
            self._apply(solution, ms, check)
        if self._holding or self._after_held:  # the solution is in: one paint shows the edit with it, once the
            self._hold_timer.start(0)  # scenes have passed the solution's changes on (queued, before this timer)
        if self._again:
            self._again = False
            self._request(at_rest=False)
        if not self.solving:
            self.busy_changed.emit(False)

    def _apply(self, solution: Any, ms: float, check: MisclickCheck | None, total_ms: float | None = None) -> None:
        """Hand the result to the workspace; decide where the next solve runs (solve and check time)."""
        busy_ms = ms if total_ms is None else total_ms
        if busy_ms > SOLVE_IN_GUI_MS:
            self.in_worker = True
        elif busy_ms < SOLVE_IN_GUI_MS / 2:
            self.in_worker = False
        self.workspace.set_solution(solution, ms, check)


#: Menu text and status tip of each estimator.
ESTIMATOR_TEXT = {
    "optimal": ("&Optimal (minimum geometric error)",
                "Refine the correlation to the minimum Sampson error of all points, with σ₀ and the epipolar bands"),
    "linear": ("&Linear (the paper's least squares)",
               "The paper's normalised linear least-squares correlation (2.1.3), as printed in section 4"),
}


def project_estimator(project: Project) -> str:
    """The project's estimator setting; an unusable value counts as the default (the solve names it)."""
    try:
        return estimator_from_settings(project.settings)
    except ValueError:
        return DEFAULT_ESTIMATOR


class EstimatorChoice(QObject):
    """Solve ▸ Estimator: optimal or linear, stored in the project (``settings.estimator``).

    Parameters
    ----------
    workspace : Workspace
        Its project's setting is shown and changed; a new project updates the checked action.
    undo_stack : QUndoStack
        Each change is one :class:`~apdesk.commands.document.SetSettingCommand`.

    Attributes
    ----------
    actions : dict estimator -> QAction
    """

    def __init__(self, workspace: Workspace, undo_stack: QUndoStack, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        self.undo_stack = undo_stack
        self.group = QActionGroup(self)
        self.group.setExclusive(True)
        self.actions: dict[str, QAction] = {}
        for name in ESTIMATORS[::-1]:  # optimal first: the default
            text, tip = ESTIMATOR_TEXT[name]
            action = QAction(text, self)
            action.setCheckable(True)
            action.setStatusTip(tip)
            action.setToolTip(tip)
            action.triggered.connect(lambda _checked=False, n=name: self.choose(n))
            self.group.addAction(action)
            self.actions[name] = action
        self._project: Project | None = None
        workspace.events.project_changed.connect(self._follow)
        self._follow(workspace.project)

    def add_to(self, menu: QMenu) -> QMenu:
        """A submenu "Estimator" with both actions in ``menu``."""
        sub = menu.addMenu("&Estimator")
        sub.addActions(list(self.actions.values()))
        return sub

    @property
    def current(self) -> str:
        return project_estimator(self.workspace.project)

    def choose(self, name: str) -> None:
        """Make ``name`` the project's estimator (an undo step; nothing when it is already)."""
        if name not in ESTIMATORS:
            raise ValueError(f"unknown estimator {name!r}")
        project = self.workspace.project
        if project.settings.get(ESTIMATOR_SETTING) == name or (
                name == DEFAULT_ESTIMATOR and ESTIMATOR_SETTING not in project.settings):
            self._sync()
            return
        self.undo_stack.push(SetSettingCommand(project, ESTIMATOR_SETTING, name, f"Estimator: {name}"))

    def _follow(self, project: Project) -> None:
        if self._project is not None:
            self._project.events.settings_changed.disconnect(self._on_setting)
        self._project = project
        project.events.settings_changed.connect(self._on_setting)
        self._sync()

    def _on_setting(self, key: str) -> None:
        if key == ESTIMATOR_SETTING:
            self._sync()

    def _sync(self) -> None:
        self.actions[self.current].setChecked(True)
