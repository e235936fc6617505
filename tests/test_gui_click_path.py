"""What a click completing a pair costs besides the solve, counted in the real window (issue 13, item 5).

* the results panel computes no per-point normal-case table while it is closed; opening one computes it,
  with the numbers of the normal case itself (3.3.1, 3.1.3);
* the solve history's plot, a tab behind the undo history, draws nothing per solve while hidden and shows
  the whole history when raised.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtWidgets import QApplication

import apdesk.qt.results_steps as results_steps
from apdesk.core.normal_case import normal_case_coordinates
from apdesk.project.model import Project
from apdesk.project.solve import solve_project
from apdesk.project.workspace import Workspace
from apdesk.qt.results_panel import ResultsPanel
from apdesk.qt.results_steps import MAX_TABLE_ROWS, DeferredTable, normal_cases_of

pytestmark = pytest.mark.gui

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from bench_gui_hover import scene_points, send_click  # noqa: E402

WIDTH = HEIGHT = 3000


@pytest.fixture
def counted_figures(monkeypatch):
    """Calls of ``normal_case_figures`` (the u_N of every point, what the per-point tables cost)."""
    calls = []
    real = results_steps.normal_case_figures

    def counting(solution, nc):
        calls.append(nc.method)
        return real(solution, nc)

    monkeypatch.setattr(results_steps, "normal_case_figures", counting)
    return calls


def _table_rows(text: str, caption_start: str) -> dict[str, np.ndarray]:
    """The number rows of the opened table whose caption line starts with ``caption_start``."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(caption_start))
    rows = {}
    for line in lines[start + 2:]:  # the caption, then the column heading
        parts = line.split()
        if len(parts) < 2:
            break
        try:
            rows[parts[0]] = np.array([float(v) for v in parts[1:]])
        except ValueError:
            break
    return rows


def test_closed_normal_case_tables_cost_nothing_and_open_with_the_normal_case_numbers(qtbot, counted_figures):
    project = Project()
    project.replace_points(scene_points(2000, WIDTH, HEIGHT))
    workspace = Workspace()
    workspace.set_project(project)
    solution = solve_project(project)
    assert solution
    workspace.set_solution(solution, 1.0)
    panel = ResultsPanel(workspace=workspace)
    qtbot.addWidget(panel)
    panel.show()
    qtbot.waitExposed(panel)
    text = panel.text()
    assert "Section 4 of the paper" in text
    deferred = [q for step in panel.steps for q in step.quantities if isinstance(q, DeferredTable)]
    assert {q.anchor for q in deferred} == {"u_N@3.2", "u_N@3.3", "display@3.3", "model_normal_case@3.2"}
    assert counted_figures == [] and not any(q.built for q in deferred)  # closed: not one u_N computed
    assert "(one row per point)" in text

    panel.set_precision("full")
    panel.toggle("u_N@3.3")
    assert counted_figures == ["3.3"]  # opened: this table, once
    text = panel.text()
    uN = panel.quantity("u_N@3.3")
    assert uN.built and len(uN.rows) == 2000
    shown = _table_rows(text, "▾ uN [3.3] (2000 rows)")
    assert len(shown) == MAX_TABLE_ROWS
    # the numbers are the normal case's: u_N = T u of each point's affine coordinates in the case's frame
    nc = normal_cases_of(solution)["3.3"]
    index = {pid: k for k, pid in enumerate(solution.ids)}
    ids = list(shown)
    rows = [index[pid] for pid in ids]
    left = normal_case_coordinates(nc.T_left, nc.affine_in_frame("left", solution.u_left[rows], solution.A_v_left))
    right = normal_case_coordinates(nc.T_right,
                                    nc.affine_in_frame("right", solution.u_right[rows], solution.A_v_right))
    np.testing.assert_array_equal(np.array([shown[pid] for pid in ids]), np.column_stack([left, right]))
    # the display table of the same case reuses the figures: no second computation
    panel.toggle("display@3.3")
    panel.text()
    assert panel.quantity("display@3.3").built
    assert counted_figures == ["3.3"]


def test_the_hidden_solve_history_draws_nothing_per_solve_and_catches_up_when_raised(qtbot, make_main_window):
    win = make_main_window(persistent=False)
    points = scene_points(40, WIDTH, HEIGHT)
    project = Project()
    project.replace_points(points[:30])
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((HEIGHT, WIDTH), 90, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving and bool(win.solution), timeout=10000)
    plot = win.solve_history_dock.widget()
    win.history_dock.raise_()  # the undo history in front: the plot is a hidden tab
    QApplication.processEvents()
    assert plot.isVisible() and plot.visibleRegion().isEmpty()  # Qt moves a tab behind another off the window
    drawn = []
    curve = plot.curves[("rms", "session")]
    curve.sigPlotChanged.connect(lambda *_: drawn.append(1))
    for p in points[30:]:
        send_click(win.panes["left"], p.left)
        send_click(win.panes["right"], p.right)
        qtbot.waitUntil(lambda: not win.solving, timeout=10000)
        QApplication.processEvents()
    assert len(win.project) == 40
    entries = win.solve_history.entries
    assert len(entries) == 11  # the opened project's step and the ten clicks
    assert drawn == []  # ten solves, no curve drawn for a tab behind another
    win.solve_history_dock.raise_()
    qtbot.waitUntil(lambda: not plot.visibleRegion().isEmpty(), timeout=5000)
    QApplication.processEvents()
    x, y = curve.getData()
    solved = [e for e in win.solve_history.entries if e.solved]
    np.testing.assert_array_equal(x, [e.n_points for e in solved])
    np.testing.assert_array_equal(y, [e.rms_px for e in solved])
