"""The Qt-free workspace model: solution and diagnostics derived once, selection and half-made pair with events."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

from apdesk.io.project_file import load_project
from apdesk.project.diagnostics import misclick_check
from apdesk.project.model import Point, Project
from apdesk.project.solve import solve_project
from apdesk.project.workspace import PendingPair, SolveJob, Workspace


def _demo_project() -> Project:
    from apdesk.demo.resources import demo_project_path

    return load_project(demo_project_path())


def _planted(project: Project) -> str:
    bad = [p for p in project if p.is_paired and not p.role and not p.check][5]
    project.move_point(bad.id, "right", (bad.right[0], bad.right[1] + 15.0))
    return bad.id


def test_set_solution_derives_the_mis_click_check_once_and_tells_every_listener():
    project = _demo_project()
    bad = _planted(project)
    ws = Workspace(project)
    heard = []
    ws.events.solution_changed.connect(lambda s: heard.append((s, ws.suspicious_points())))
    solution = ws.solve()
    assert solution and heard and heard[0][0] is solution
    check = misclick_check(project, solution)
    assert ws.misclick == check and [pid for pid, _ in ws.suspicious_points()] == [bad]
    assert ws.is_suspicious(bad) and ws.refit_residual(bad) == check.suspicious[0].residual_px
    assert heard[0][1] == ws.suspicious_points()
    ws.set_solution(None)
    assert ws.suspicious_points() == [] and not ws.is_suspicious(bad) and ws.refit_residual(bad) is None


def test_a_solve_job_gives_what_solve_project_and_the_check_give_and_ignores_later_edits():
    project = _demo_project()
    bad = _planted(project)
    job = SolveJob(project)
    project.move_point(bad, "right", None)  # an edit after the job captured the points
    solution = job.solve()
    reference = Project(settings=dict(project.settings))
    reference.replace_points(job.points)
    expected = solve_project(reference)
    assert solution.rms_epipolar_px == expected.rms_epipolar_px
    assert job.check(solution) == misclick_check(reference, expected)
    assert job.check(solution).suspicious_ids == (bad,)


def test_selection_follows_renames_and_deletions_and_the_pair_has_events():
    project = Project()
    project.replace_points([Point("1", left=(1.0, 2.0), right=(3.0, 4.0)), Point("2", left=(5.0, 6.0))])
    ws = Workspace(project)
    selections, pairs = [], []
    ws.events.selection_changed.connect(lambda old, new: selections.append((old, new)))
    ws.events.pending_changed.connect(lambda old, new: pairs.append((old, new)))
    ws.select("1")
    project.rename_point("1", "A")
    assert ws.selected_id == "A" and selections == [(None, "1"), ("1", "A")]
    project.remove_point("A")
    assert ws.selected_id is None and selections[-1] == ("A", None)
    ws.select("nope")
    assert ws.selected_id is None and len(selections) == 3
    pair = PendingPair("left", (7.0, 8.0), ws.next_id(), None)
    ws.set_pending(pair)
    assert pairs == [(None, pair)] and pair.other == "right"
    assert pair.point_with((9.0, 10.0)) == Point(pair.point_id, left=(7.0, 8.0), right=(9.0, 10.0))
    ws.set_pending(replace(pair))  # the same pair again: no event
    assert len(pairs) == 1


def test_next_id_is_recomputed_after_every_edit():
    project = Project()
    project.add_point(Point("M7", left=(1.0, 1.0)))
    ws = Workspace(project)
    assert ws.next_id() == "M8"
    project.add_point(Point("M8", left=(2.0, 2.0)))
    assert ws.next_id() == "M9"
    ws.set_project(Project())
    assert ws.next_id() == "1"


def test_the_workspace_loads_no_qt():
    code = ("import sys, apdesk.project.workspace as w; w.Workspace(); "
            "print(sorted(m for m in sys.modules if m.startswith(('PySide6', 'pyqtgraph'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.strip() == "[]"
