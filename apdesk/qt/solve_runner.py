"""Solve wiring: every edit of the points re-solves, and the result goes into the workspace.

:class:`SolveRunner` listens to the project's ``points_changed`` / ``settings_changed``
(through :meth:`request`, called by the window), runs the solve in the GUI thread while one
takes under :data:`SOLVE_IN_GUI_MS` and in a worker thread above that (latest request wins;
the views keep the previous solution meanwhile), and hands each result to
:meth:`apdesk.project.workspace.Workspace.set_solution`, whose ``solution_changed`` event
every view follows.

Signals
-------
busy_changed(bool)
    A worker solve started (True) or the last one ended (False).
"""

from __future__ import annotations

import time
from typing import Any, Callable

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from apdesk.project.model import Project
from apdesk.qt.image_pane import emit_from_worker
from apdesk.project.diagnostics import MisclickCheck
from apdesk.project.workspace import SolveJob, Workspace

#: A solve slower than this (ms) moves to a worker thread.
SOLVE_IN_GUI_MS = 5.0
#: A project with more points than this is solved in the worker from its first solve on (a
#: freshly opened 20,000-point project shows its points while the solve and the check run).
WORKER_FROM_POINTS = 1000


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

    def __init__(self, workspace: Workspace, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.workspace = workspace
        #: True while solves take longer than SOLVE_IN_GUI_MS (hysteresis: back below half of it).
        self.in_worker = False
        self._task: _SolveTask | None = None
        self._again = False
        self._source: Project | None = None

    @property
    def solving(self) -> bool:
        """True while a worker solve is running or queued."""
        return self._task is not None or self._again

    def request(self) -> None:
        """Solve the current points now (fast solves) or in the worker (slow ones)."""
        project = self.workspace.project
        if len(project) > WORKER_FROM_POINTS:
            self.in_worker = True
        if not self.in_worker:
            job = SolveJob(project)
            t0 = time.perf_counter()
            solution = solve_safely(job.solve)
            ms = (time.perf_counter() - t0) * 1e3
            check = job.check(solution)
            self._apply(solution, ms, check, total_ms=(time.perf_counter() - t0) * 1e3)
            return
        if self._task is not None:
            self._again = True  # solve once more with the newest points when this one ends
            return
        self._source = project
        task = _SolveTask(SolveJob(project))
        task.signals.done.connect(self._on_done)
        self._task = task
        QThreadPool.globalInstance().start(task)
        self.busy_changed.emit(True)

    def _on_done(self, solution: Any, ms: float, check: MisclickCheck) -> None:
        self._task = None
        if self._source is not self.workspace.project:  # solved a document that is gone
            self._again = True
        else:
            self._apply(solution, ms, check)
        if self._again:
            self._again = False
            self.request()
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
