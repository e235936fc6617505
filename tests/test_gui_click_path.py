"""What a click completing a pair costs besides the solve, counted in the real window (issue 13, item 5).

* the results panel computes no per-point normal-case table while it is closed; opening one computes it,
  with the numbers of the normal case itself (3.3.1, 3.1.3);
* the solve history's plot, a tab behind the undo history, draws nothing per solve while hidden and shows
  the whole history when raised;
* a press right after a zoom (before any paint) picks the marker under it;
* the results panel, a tab behind the points (compact layout), renders nothing per solve and catches up when
  raised;
* loading a photograph rebuilds no marker (5,000 points); the lines follow the new frame;
* a click completing a pair paints the panes only once its solution is in (not the edit alone first), and the
  table once, after them (the worker solves 1,500 points).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtWidgets import QApplication

import apdesk.qt.results_steps as results_steps
from apdesk.core.normal_case import normal_case_coordinates
from apdesk.project.model import Project
from apdesk.project.solve import solve_project
from apdesk.project.workspace import Workspace
from apdesk.qt.results_panel import RENDER_DELAY_MS, ResultsPanel
from apdesk.qt.results_steps import MAX_TABLE_ROWS, DeferredTable, normal_cases_of
from apdesk.qt.window_layout import COMPACT

pytestmark = pytest.mark.gui

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

from bench_gui_hover import PaintProbe, scene_points, send_click, send_mouse  # noqa: E402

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


def test_the_hidden_solve_history_draws_nothing_per_solve_and_catches_up_when_raised(qtbot, pair_window):
    win, new = pair_window(30, extra=10)
    plot = win.solve_history_dock.widget()
    win.history_dock.raise_()  # the undo history in front: the plot is a hidden tab
    QApplication.processEvents()
    assert plot.isVisible() and plot.visibleRegion().isEmpty()  # Qt moves a tab behind another off the window
    drawn = []
    curve = plot.curves[("rms", "session")]
    curve.sigPlotChanged.connect(lambda *_: drawn.append(1))
    for p in new:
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


@pytest.fixture
def pair_window(qtbot, make_main_window):
    """``make(n)``: the window with ``n`` points of the seeded scene on a flat 3000² pair, fitted and solved."""
    def make(n: int, extra: int = 0):
        win = make_main_window(persistent=False)
        points = scene_points(n + extra, WIDTH, HEIGHT)
        project = Project()
        project.replace_points(points[:n])
        win.set_project(project)
        for side in ("left", "right"):
            win.panes[side].set_image_array(np.full((HEIGHT, WIDTH), 90, np.uint8))
        win.fit_all()
        qtbot.waitUntil(lambda: not win.solving and bool(win.solution), timeout=30000)
        QApplication.processEvents()
        for pane in win.panes.values():
            pane.view.viewport().repaint()
        return win, points[n:]

    return make


def test_a_press_right_after_a_zoom_picks_the_marker_under_it(qtbot, pair_window):
    win, _ = pair_window(60)
    pane = win.panes["left"]
    target = next(p for p in win.project if p.role is None)
    x, y = target.left
    view_box = pane.viewbox
    (x0, x1), (y0, y1) = view_box.viewRange()
    w, h = (x1 - x0) / 5, (y1 - y0) / 5
    # zoom 5x onto a spot beside the target: its marker moves across the screen; no event runs, nothing paints
    view_box.setRange(xRange=(x - 0.3 * w, x + 0.7 * w), yRange=(y - 0.4 * h, y + 0.6 * h), padding=0)
    (x0, x1), (y0, y1) = view_box.viewRange()
    rect = view_box.sceneBoundingRect()  # the view box's place on the scene (pyqtgraph: scene = viewport px)
    scene = QPointF(rect.left() + (x - x0) / (x1 - x0) * rect.width(),
                    rect.top() + (y - y0) / (y1 - y0) * rect.height())
    picked = []
    pane.point_clicked.connect(lambda _side, pid: picked.append(pid))
    pos = pane.view.mapFromScene(scene)
    left = Qt.MouseButton.LeftButton
    send_mouse("press", pane.view.viewport(), pos, left, left)
    send_mouse("release", pane.view.viewport(), pos, left, Qt.MouseButton.NoButton)
    assert picked == [target.id]
    assert win.selected_id == target.id and len(win.project) == 60  # selected, nothing measured


def test_an_image_load_rebuilds_no_marker_and_the_lines_follow_the_new_frame(qtbot, pair_window, monkeypatch):
    win, _ = pair_window(5000)
    touched = {"left": 0, "right": 0}
    for side, pane in win.panes.items():
        layer = pane.markers
        real_set, real_update = layer.set_markers, layer.update_markers

        def set_markers(markers, side=side, real=real_set):
            touched[side] += len(markers)
            real(markers)

        def update_markers(changes, side=side, real=real_update):
            touched[side] += len(changes)
            real(changes)

        monkeypatch.setattr(layer, "set_markers", set_markers)
        monkeypatch.setattr(layer, "update_markers", update_markers)
    selected = next(p for p in win.project if p.role is None)
    win.select_point(selected.id, centre=False)
    before = {side: sorted(pane.markers.markers()) for side, pane in win.panes.items()}
    touched.update(left=0, right=0)
    # a smaller right photograph: the markers stay where they are, the selected point's line ends at its frame
    win.panes["right"].set_image_array(np.full((1800, 2400), 120, np.uint8))
    QApplication.processEvents()
    assert touched == {"left": 0, "right": 0}
    assert {side: sorted(pane.markers.markers()) for side, pane in win.panes.items()} == before
    line = win.panes["right"].selected_line
    assert line.line == pytest.approx(win.epipolar_line("left", selected.left))
    (ax, ay), (bx, by) = _segment_of(line)
    for px, py in ((ax, ay), (bx, by)):
        on_x = min(abs(px + 0.5), abs(px - 2399.5)) < 1e-6 and -0.5 - 1e-6 <= py <= 1799.5 + 1e-6
        on_y = min(abs(py + 0.5), abs(py - 1799.5)) < 1e-6 and -0.5 - 1e-6 <= px <= 2399.5 + 1e-6
        assert on_x or on_y, (px, py)


def _first_click_then(qtbot, win, p, order: list) -> None:
    """Click ``p`` in the left pane, wait until the half-made pair is at rest, clear ``order``, click it in the
    right pane (the click that completes the pair)."""
    send_click(win.panes["left"], p.left)
    qtbot.waitUntil(lambda: win.pending is not None and not win.solving, timeout=10000)
    qtbot.wait(50)
    order.clear()
    send_click(win.panes["right"], p.right)


def _segment_of(item):
    """The two end points of a drawn epipolar line item (its curve data)."""
    xs, ys = item.getData()
    return (float(xs[0]), float(ys[0])), (float(xs[-1]), float(ys[-1]))


def test_a_click_completing_a_pair_paints_the_panes_only_with_its_solution_then_the_table(qtbot, pair_window, monkeypatch):
    # a generous wait for the worker: the count is of the mechanism, not of this machine's load
    monkeypatch.setattr("apdesk.qt.solve_runner.HOLD_REPAINT_MS", 5000, raising=False)
    win, new = pair_window(1500, extra=3)
    probes = {side: PaintProbe(pane.view.viewport(), lambda: win.workspace.solution)
              for side, pane in win.panes.items()}
    order: list[str] = []
    recorders = [PaintProbe(win.panes[side].view.viewport(), lambda side=side: order.append(side)) for side in probes]
    recorders.append(PaintProbe(win.table.viewport(), lambda: order.append("table")))
    for p in new:
        send_click(win.panes["left"], p.left)
        qtbot.waitUntil(lambda: win.pending is not None and not win.solving, timeout=10000)
        qtbot.wait(50)
        old = win.workspace.solution
        for probe in probes.values():
            probe.reset()
        order.clear()
        send_click(win.panes["right"], p.right)
        assert win.solving  # 1,500 points: the worker solves
        qtbot.waitUntil(lambda: not win.solving and win.workspace.solution is not old, timeout=10000)
        qtbot.wait(150)
        for side, probe in probes.items():
            # no paint of the edit alone: the first paint shows it with the new solution (a redundant repaint of
            # the same state may follow when that paint was slow)
            assert probe.painted and all(v is win.workspace.solution for v in probe.painted), side
            assert win.panes[side].markers.marker(p.id) is not None
        assert sorted(order[:2]) == ["left", "right"] and order.count("table") == 1  # the panes first, then the table
        assert order.index("table") >= 2
    for probe in [*probes.values(), *recorders]:
        probe.remove()


def test_the_results_panel_tabbed_away_renders_nothing_per_solve_and_catches_up_when_raised(qtbot, pair_window):
    win, new = pair_window(30, extra=4)
    win.resize(1280, 720)  # the compact layout: the Solution is a tab beside the Points
    qtbot.waitUntil(lambda: win.dock_layout.mode == COMPACT
                    and win.results_dock in win.tabifiedDockWidgets(win.points_dock), timeout=5000)
    win.points_dock.raise_()
    panel = win.results_panel
    qtbot.waitUntil(lambda: panel.isVisible() and panel.visibleRegion().isEmpty(), timeout=5000)
    rendered = []
    real = panel.show_workspace
    panel.show_workspace = lambda workspace: (rendered.append(len(workspace.project)), real(workspace))[1]
    for p in new:
        send_click(win.panes["left"], p.left)
        send_click(win.panes["right"], p.right)
        qtbot.waitUntil(lambda: not win.solving, timeout=10000)
        qtbot.wait(RENDER_DELAY_MS + 60)  # past the panel's render delay
    assert len(win.project) == 34
    assert rendered == []  # four solves, no render for a tab behind another
    win.results_dock.raise_()
    qtbot.waitUntil(lambda: rendered == [34], timeout=5000)
    assert panel.view.toPlainText().startswith("Solved with 34 points")


def _openblas_threads() -> dict[str, int]:
    """Thread count of each OpenBLAS library mapped into the process (numpy's, OpenCV's)."""
    import ctypes

    from apdesk.qt.solve_runner import loaded_openblas_paths

    counts = {}
    for path in loaded_openblas_paths():
        library = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads"):
            getter = getattr(library, name, None)
            if getter is not None:
                counts[Path(path).name] = int(getter())
                break
    return counts


def test_the_window_solves_with_one_blas_thread(make_main_window):
    # a second BLAS thread does not speed up an N x 9 solve and spins on the core the GUI thread paints on
    import ctypes

    from apdesk.qt.solve_runner import OPENBLAS_SET_THREADS, loaded_openblas_paths

    np.linalg.svd(np.ones((50, 9)))  # numpy's BLAS is loaded
    paths = loaded_openblas_paths()
    if not paths:
        pytest.skip("no OpenBLAS in this process (another BLAS, or not Linux)")
    for path in paths:  # as the process starts on a machine with two cores or more
        library = ctypes.CDLL(path)
        setter = next(getattr(library, n) for n in OPENBLAS_SET_THREADS if hasattr(library, n))
        setter.argtypes = [ctypes.c_int]
        setter(2)
    assert set(_openblas_threads().values()) == {2}
    make_main_window(persistent=False)
    counts = _openblas_threads()
    assert counts and set(counts.values()) == {1}, counts


def test_a_solve_in_the_gui_thread_paints_the_panes_before_the_table(qtbot, pair_window, monkeypatch):
    # a small project solves in the GUI thread (forced here: a loaded machine could move it to the worker): the
    # panes' paint reaches the screen in one pass, the table's in the next one (it was painted first, in the same)
    monkeypatch.setattr("apdesk.qt.solve_runner.SOLVE_IN_GUI_MS", 1e9)
    win, new = pair_window(24, extra=3)
    order: list[str] = []
    recorders = [PaintProbe(win.panes[side].view.viewport(), lambda side=side: order.append(side))
                 for side in ("left", "right")]
    recorders.append(PaintProbe(win.table.viewport(), lambda: order.append("table")))
    for p in new:
        send_click(win.panes["left"], p.left)
        qtbot.wait(50)
        order.clear()
        old = win.workspace.solution
        send_click(win.panes["right"], p.right)
        assert not win.solving and win.workspace.solution is not old  # solved in the click itself
        qtbot.waitUntil(lambda: "table" in order, timeout=5000)
        qtbot.wait(50)
        assert sorted(order[:2]) == ["left", "right"], order
        assert order.count("table") == 1 and order.index("table") >= 2, order
        assert win.table.source_model.row_of(p.id) is not None
    for recorder in recorders:
        recorder.remove()


def test_the_worker_solve_starts_before_the_window_paints_the_click(qtbot, pair_window, monkeypatch):
    # the banner ("Solving…") and the Undo button repaint after the click: the worker has begun by then
    monkeypatch.setattr("apdesk.qt.solve_runner.HOLD_REPAINT_MS", 5000, raising=False)
    win, new = pair_window(1500, extra=2)
    order: list[str] = []
    real_start = win.solver._start_task
    win.solver._start_task = lambda: (order.append("worker"), real_start())[1]
    banner = PaintProbe(win.banner, lambda: order.append("banner"))
    for p in new:
        _first_click_then(qtbot, win, p, order)
        assert win.solving
        qtbot.waitUntil(lambda: not win.solving, timeout=10000)
        qtbot.wait(50)
        assert "banner" in order and order[0] == "worker", order
        assert order.count("worker") == 1
    banner.remove()


def test_a_short_solve_slowed_by_a_loaded_machine_stays_in_the_click(qtbot, pair_window, monkeypatch):
    # 24 points solve in 2-3 ms, 5-9 ms on a loaded machine: the worker's round trip (start, result queued behind
    # the window's paint pass, held repaint) would cost more than that, so the click solves them itself.
    # The runner's clock says each solve took 9 ms (solve and check): a wall-clock busy wait would make the test
    # depend on how loaded the machine running it is.
    import itertools
    import types

    win, new = pair_window(24, extra=3)
    ticks = itertools.count()
    monkeypatch.setattr("apdesk.qt.solve_runner.time",
                        types.SimpleNamespace(perf_counter=lambda: 0.0045 * next(ticks)))
    for p in new:
        send_click(win.panes["left"], p.left)
        old = win.workspace.solution
        send_click(win.panes["right"], p.right)
        assert not win.solving and win.workspace.solution is not old, "the click left its solve to the worker"
        assert p.id in win.workspace.solution.residual_ids
        assert 4.0 <= win.solve_ms <= 9.0  # the clock above was the one read
        qtbot.wait(20)
    assert not win.solver.in_worker


@pytest.mark.parametrize("n", [24, 1500])
def test_the_table_reads_a_solutions_residuals_after_the_panes_painted_it(qtbot, pair_window, monkeypatch, n):
    # 5,000 points: building the table's residuals took 3 ms of the solution's handlers, before the panes' paint
    import apdesk.qt.points_table as points_table

    monkeypatch.setattr("apdesk.qt.solve_runner.HOLD_REPAINT_MS", 5000, raising=False)
    monkeypatch.setattr("apdesk.qt.solve_runner.SOLVE_IN_GUI_MS", 1e9 if n < 1000 else 15.0)
    win, new = pair_window(n, extra=2)
    order: list[str] = []
    real = points_table.residuals_from_solution
    monkeypatch.setattr(points_table, "residuals_from_solution",
                        lambda solution: (order.append("residuals"), real(solution))[1])
    probes = [PaintProbe(win.panes[side].view.viewport(), lambda side=side: order.append(side))
              for side in ("left", "right")]
    model = win.table.source_model
    for p in new:
        _first_click_then(qtbot, win, p, order)
        qtbot.waitUntil(lambda: not win.solving and "residuals" in order, timeout=10000)
        qtbot.wait(50)
        assert order.count("residuals") == 1, order  # once per solve, when the table painted
        assert {"left", "right"} <= set(order[:order.index("residuals")]), order
        # and they are the solution's
        solution = win.workspace.solution
        k = list(solution.residual_ids).index(p.id)
        assert model.residual(p.id, "left") == pytest.approx(float(solution.residual_left_px[k]))
        row = win.table.proxy.mapFromSource(model.index(model.row_of(p.id), points_table.COL["res_right"]))
        assert row.data() == points_table.format_number(float(solution.residual_right_px[k]), 2)
    for probe in probes:
        probe.remove()


def test_a_solve_longer_than_the_hold_keeps_the_table_waiting_for_its_solution(qtbot, pair_window, monkeypatch):
    # a loaded machine: the worker's solve outlasts the hold (80 ms), the panes show the edit alone; the table does
    # not paint in mid-solve (it took the cores from the worker) and paints after the panes' paint of the solution
    import time as _time

    from apdesk.project.workspace import SolveJob

    monkeypatch.setattr("apdesk.qt.solve_runner.TABLE_WAIT_MS", 10000, raising=False)  # the machine's load aside
    win, new = pair_window(1500, extra=2)
    real_solve = SolveJob.solve
    monkeypatch.setattr(SolveJob, "solve", lambda job: (_time.sleep(0.25), real_solve(job))[1])
    order: list[tuple[str, bool]] = []
    state = {"old": None}
    recorders = [PaintProbe(win.panes[side].view.viewport(),
                            lambda side=side: order.append((side, win.workspace.solution is not state["old"])))
                 for side in ("left", "right")]
    recorders.append(PaintProbe(win.table.viewport(),
                                lambda: order.append(("table", win.workspace.solution is not state["old"]))))
    for p in new:
        send_click(win.panes["left"], p.left)
        qtbot.waitUntil(lambda: win.pending is not None and not win.solving, timeout=10000)
        qtbot.wait(50)
        state["old"] = win.workspace.solution
        order.clear()
        send_click(win.panes["right"], p.right)
        qtbot.waitUntil(lambda: not win.solving and ("table", True) in order, timeout=10000)
        qtbot.wait(100)
        before = [name for name, solved in order if not solved]
        assert sorted(before) == ["left", "right"], order  # the edit shown alone, by the panes only
        after = [name for name, solved in order if solved]
        assert sorted(after[:2]) == ["left", "right"] and after.count("table") == 1 and after.index("table") >= 2, order
    for recorder in recorders:
        recorder.remove()


@pytest.mark.parametrize("n", [24, 1500])
def test_a_click_sets_the_banner_only_when_what_it_says_changes(qtbot, pair_window, n):
    # each setText elides anew (a text measure per word) and each style sheet repolishes the label
    win, new = pair_window(n, extra=2)
    texts: list[str] = []
    real = win.banner.setText
    win.banner.setText = lambda text: (texts.append(text), real(text))[1]
    for p in new:
        send_click(win.panes["left"], p.left)
        qtbot.waitUntil(lambda: win.pending is not None and not win.solving, timeout=10000)
        send_click(win.panes["right"], p.right)
        qtbot.waitUntil(lambda: not win.solving, timeout=10000)
        qtbot.wait(50)
        assert win.banner.text().startswith(f"  Solved from {n + 1 + new.index(p)} points")
    assert texts and all(a != b for a, b in zip(texts, texts[1:])), texts


def test_a_drag_of_a_marker_renders_the_results_panel_once_when_it_ends(qtbot, pair_window):
    # every move of the drag re-solves (24 points: in the GUI thread); the panel rendered every 30 ms of it, 10-30 ms
    # each time, and so took a third to all of the GUI thread while the marker followed the mouse
    win, _ = pair_window(24)
    panel = win.results_panel
    assert panel.on_screen()
    # the pause that ends a drag, longer than any gap between two moves on a loaded machine (the mechanism is
    # under test, not the 200 ms figure)
    delay_ms = 1500
    panel._render_timer.setInterval(delay_ms)
    rendered: list[int] = []
    real = panel.show_workspace
    panel.show_workspace = lambda workspace: (rendered.append(id(workspace.solution)), real(workspace))[1]
    pane = win.panes["left"]
    point = next(p for p in win.project if p.role is None)
    vp = pane.view.viewport()
    start = pane.pixel_to_widget(*point.left).toPoint()
    left = Qt.MouseButton.LeftButton
    send_mouse("press", vp, start, left, left)
    solutions = set()
    for k in range(1, 16):
        send_mouse("move", vp, start + QPoint(2 * k, k), Qt.MouseButton.NoButton, left)
        qtbot.wait(16)  # a 60 Hz mouse
        solutions.add(id(win.workspace.solution))
    send_mouse("release", vp, start + QPoint(30, 15), left, Qt.MouseButton.NoButton)
    moved_to = win.project.point(point.id).left
    assert moved_to != point.left and len(solutions) >= 10  # the point followed, re-solved on the way
    assert rendered == []  # nothing while the drag went on
    qtbot.waitUntil(lambda: bool(rendered), timeout=delay_ms + 5000)
    qtbot.wait(delay_ms + 60)
    assert rendered == [id(win.workspace.solution)]  # once, the drag's last solution
