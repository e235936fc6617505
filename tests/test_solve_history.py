"""The solve history (issue 11): rms, σ₀ and the epipoles against the number of points, from real clicks.

Clicks in the window's panes measure the seeded stereo scene point by point; after every completed pair
the history holds the solve of that undo step (the window's own solution), undo hides the last step and
redo brings it back, and the plotted curves hold exactly the history's numbers. An opened project is
replayed prefix by prefix with the same solve as ``apdesk solve``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from PySide6.QtWidgets import QApplication

from apdesk.core.correlation import MIN_POINTS
from apdesk.demo.resources import paper_project_path
from apdesk.io.project_file import load_project
from apdesk.project.solve import solve_project
from apdesk.qt.overlays import PICK_RADIUS
from apdesk.qt.solve_history import replay_entries
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui


@pytest.fixture
def window(make_main_window, textured_image):
    win = make_main_window(persistent=False)
    for k, side in enumerate(("left", "right")):
        win.panes[side].set_image_array(textured_image(640, 480, seed=k + 1))
    win.fit_all()
    QApplication.processEvents()
    return win


def _apart(win, points, min_device_px: float = 2 * PICK_RADIUS):
    """The points (in order) whose markers lie apart from every earlier one's in both panes."""
    kept = []
    for p in points:
        if all(np.hypot(*(np.subtract(_widget(win, side, p.xy(side)), _widget(win, side, q.xy(side)))))
               > min_device_px for q in kept for side in ("left", "right")):
            kept.append(p)
    return kept


def _widget(win, side, xy):
    w = win.panes[side].pixel_to_widget(*xy)
    return (w.x(), w.y())


def _measure(qtbot, win, point) -> None:
    _click(qtbot, win, "left", point.left)
    _click(qtbot, win, "right", point.right)
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)


@pytest.mark.parametrize("solve_in_gui_ms", [1e9, 0.0], ids=["solves-in-the-gui-thread", "solves-in-a-worker"])
def test_the_history_follows_the_clicks_and_the_undo_history(qtbot, window, stereo_scene, monkeypatch,
                                                             solve_in_gui_ms):
    # a solve in the GUI thread runs inside the undo stack's push (before its index moves), a worker's after it
    monkeypatch.setattr("apdesk.qt.solve_runner.SOLVE_IN_GUI_MS", solve_in_gui_ms)
    win = window
    history = win.solve_history
    plot = win.solve_history_dock.widget()
    win.solve_history_dock.raise_()
    points = _apart(win, stereo_scene[0])  # a click near a marker would pick it instead of measuring
    assert len(points) >= MIN_POINTS + 4
    for k, point in enumerate(points, start=1):
        _measure(qtbot, win, point)
        entries = history.entries
        assert len(entries) == k  # one entry per measured pair (the empty start has nothing to plot)
        last = entries[-1]
        assert last.n_points == k == win.workspace.used_point_count()
        assert last.solved == (k >= MIN_POINTS) == bool(win.solution)
        if last.solved:
            assert last.rms_px == pytest.approx(win.solution.rms_epipolar_px, rel=1e-12)
            assert last.sigma0_px == pytest.approx(win.solution.estimate.sigma0_px, rel=1e-12)
            assert last.epipole_left == pytest.approx(tuple(win.solution.epipole_left_pixel), rel=1e-12)
    # the clicks land on whole screen pixels: the later solves have noise to estimate
    solved = [e for e in history.entries if e.solved]
    assert len(solved) == len(points) - MIN_POINTS + 1
    assert all(e.sigma0_px is not None and e.sigma0_px > 0 for e in solved)
    # the plotted session curves are the history's numbers (the steps without a solution left out)
    x, y = plot.curves[("rms", "session")].getData()
    np.testing.assert_array_equal(x, [e.n_points for e in solved])
    np.testing.assert_array_equal(y, [e.rms_px for e in solved])
    assert plot.summary.text().startswith(f"{len(points)} points: rms {solved[-1].rms_px:.3f} px")
    assert "nan" not in plot.summary.text().lower()
    # undo hides the last step, redo brings it back; a new edit after an undo drops the discarded step
    before = history.entries
    win.undo_stack.undo()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert history.entries == before[:-1]
    assert plot.curves[("rms", "session")].getData()[0][-1] == len(points) - 1
    win.undo_stack.redo()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert history.entries == before
    win.undo_stack.undo()
    win.undo_stack.undo()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    _measure(qtbot, win, points[-1])
    assert [e.n_points for e in history.entries] == list(range(1, len(points) - 1)) + [len(points) - 1]


def test_an_opened_project_is_replayed_in_its_stored_order(qtbot, make_main_window):
    win = make_main_window(persistent=False)
    assert win.open_project(paper_project_path(), interactive=False)
    qtbot.waitUntil(lambda: not win.solving and not win.images_loading(), timeout=20000)
    win.solve_history_dock.raise_()
    qtbot.waitUntil(lambda: len(win.solve_history.replayed) > 0, timeout=5000)
    replayed = win.solve_history.replayed
    project = win.project
    assert [e.n_points for e in replayed] == list(range(MIN_POINTS, len(project) + 1))
    full = solve_project(project)
    assert replayed[-1].rms_px == pytest.approx(full.rms_epipolar_px, abs=1e-12)
    # exact data: every prefix gives the paper's epipoles (the correlation is the same from 8 points on)
    for entry in replayed:
        assert entry.epipole_left == pytest.approx(tuple(full.epipole_left_pixel), rel=1e-6)
        assert entry.epipole_right == pytest.approx(tuple(full.epipole_right_pixel), rel=1e-6)
    x, y = win.solve_history_dock.widget().curves[("left_x", "replay")].getData()
    np.testing.assert_array_equal(x, [e.n_points for e in replayed])
    np.testing.assert_allclose(y, [e.epipole_left[0] for e in replayed], rtol=0, atol=0)


def test_replay_counts_only_points_that_enter_the_solve():
    project = load_project(paper_project_path())
    points = list(project)
    points[9] = type(points[9])(points[9].id, left=points[9].left, right=points[9].right, check=True)
    entries = replay_entries(points, dict(project.settings))
    assert [e.n_points for e in entries] == list(range(MIN_POINTS, len(points)))  # the check point is not counted
    assert all(e.solved and e.rms_px is not None and math.isfinite(e.rms_px) for e in entries)
