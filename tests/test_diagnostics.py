"""The mis-click check of a solved project (apdesk.project.diagnostics), without Qt."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError, replace
from pathlib import Path

import numpy as np
import pytest

from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, MIN_POINTS_TO_CHECK, NOT_ENOUGH_REDUNDANCY, \
    student_t_quantile
from apdesk.io.points_csv import read_points_csv
from apdesk.io.project_file import load_project
from apdesk.project.diagnostics import MisclickCheck, misclick_check, misclick_check_of_points
from apdesk.project.model import Point, Project
from apdesk.project.solve import solve_project

DEMO = Path(__file__).resolve().parents[1] / "resources" / "demo.apdesk.json"
PAPER_CSV = Path(__file__).resolve().parents[1] / "resources" / "paper" / "paper_points.csv"


def _demo() -> Project:
    return load_project(DEMO)


def _plant(project: Project, index: int, dy: float = 15.0) -> str:
    """Move the right image point of the index-th point by ``dy`` pixels down (a mis-click)."""
    p = project.points[index]
    project.move_point(p.id, "right", (p.right[0], p.right[1] + dy))
    return p.id


def _used(project: Project) -> int:
    return sum(1 for p in project.points if p.is_paired and not p.check)


def _limit(m: int) -> float:
    """Two-sided Šidák limit of Student's t over m points in the fit of the (optimal) solve: 7 parameters."""
    per_point = 1.0 - (1.0 - FALSE_ALARM_PROBABILITY) ** (1.0 / m)
    return student_t_quantile(1 - per_point / 2, m - 7)


def _check(project: Project) -> MisclickCheck:
    solution = solve_project(project)
    assert solution, solution.error_message
    return misclick_check(project, solution)


def test_the_clean_demo_has_no_suspicious_point_and_a_student_limit():
    project = _demo()
    check = _check(project)
    assert check and check.status == "ok" and check.reason == ""
    assert check.suspicious == ()
    # the limit: Student's t over the used points (the demo's six check points are not in the fit)
    assert sum(p.check for p in project.points) == 6
    assert check.limit == pytest.approx(_limit(_used(project)), rel=1e-9)
    assert 0 < check.threshold_px < 2.0  # limit * s: the Merton measurements are sub-pixel


@pytest.mark.parametrize("index", [6, 20, 41, 46])  # 46: a check point of the demo
def test_a_planted_15_px_misclick_is_named_with_its_figures(index):
    project = _demo()
    bad = _plant(project, index)
    check = _check(project)
    assert check.suspicious_ids == (bad,)
    (point,) = check.suspicious
    # re-fitted without it, the point is about as far off its epipolar line as it was moved across it
    assert 5.0 < point.residual_px <= 15.0 + 1.0
    assert point.residual_px > check.threshold_px and point.studentised > check.limit
    assert check.refit_residual(bad) == point.residual_px
    # the limit now counts the points left in the fit (the flagged one set aside)
    expected = _used(project) - (0 if project.point(bad).check else 1)
    assert check.limit == pytest.approx(_limit(expected), rel=1e-9)
    assert check.is_suspicious(bad) and not check.is_suspicious(project.points[0].id)


def test_two_misclicks_worst_first():
    project = _demo()
    small = _plant(project, 10, dy=9.0)
    large = _plant(project, 30, dy=18.0)
    check = _check(project)
    assert check.suspicious_ids == (large, small)
    assert check.suspicious[0].residual_px > check.suspicious[1].residual_px


def test_a_misclicked_check_point_is_judged_as_a_prediction():
    project = _demo()
    bad = _plant(project, 25)
    project.set_check(bad, True)
    solution = solve_project(project)
    used = dict(zip(solution.residual_ids, solution.residual_used.tolist()))
    assert used[bad] is False  # not in the fit ...
    check = misclick_check(project, solution)
    assert check.suspicious_ids == (bad,)  # ... still named
    assert check.limit == pytest.approx(_limit(_used(project)), rel=1e-9)  # nothing set aside from the fit


def test_points_in_one_image_only_are_not_judged_and_change_nothing():
    project = _demo()
    bad = _plant(project, 20)
    before = _check(project)
    project.add_point(Point("only-left", None, (300.0, 200.0), None))
    project.add_point(Point("only-right", None, None, (310.0, 210.0)))
    after = _check(project)
    assert after == before
    assert after.refit_residual("only-left") is None and after.refit_residual("only-right") is None
    assert bad in after.suspicious_ids


def test_too_few_points_say_so_instead_of_flagging():
    project = _demo()
    keep = project.points[:MIN_POINTS_TO_CHECK - 1]
    project.replace_points(keep)
    bad = _plant(project, 7, dy=15.0)
    check = _check(project)
    assert not check and check.status == "not_enough_redundancy"
    assert check.limit is None and check.threshold_px is None and check.suspicious == ()
    assert check.reason.startswith(NOT_ENOUGH_REDUNDANCY) and f"{MIN_POINTS_TO_CHECK} needed" in check.reason
    assert check.refit_residual(bad) is not None  # the residuals are known, only the test is withheld


def test_unsolved_and_failed_solutions_are_not_checked():
    project = _demo()
    assert misclick_check(project, None).status == "not_checked"
    project.replace_points(project.points[:5])
    failed = solve_project(project)
    assert not failed
    check = misclick_check(project, failed)
    assert check.status == "not_checked" and check.limit is None and check.suspicious == ()
    assert json.loads(json.dumps(check.to_json(), allow_nan=False))["status"] == "not_checked"


def test_json_form_is_strict_and_carries_the_same_figures():
    project = _demo()
    bad = _plant(project, 20)
    check = _check(project)
    out = json.loads(json.dumps(check.to_json(), allow_nan=False))
    assert {"status", "limit", "suspicious"} <= set(out)
    assert out["status"] == "ok" and out["limit"] == check.limit  # full precision survives the round trip
    assert out["suspicious"] == [{"id": bad, "residual_px": check.suspicious[0].residual_px,
                                  "studentised": check.suspicious[0].studentised}]
    assert all(isinstance(v, float) and math.isfinite(v) for v in (out["limit"], out["threshold_px"]))


def test_the_result_is_frozen_and_the_point_list_form_agrees():
    project = _demo()
    _plant(project, 20)
    solution = solve_project(project)
    check = misclick_check(project, solution)
    with pytest.raises(FrozenInstanceError):
        check.status = "changed"  # type: ignore[misc]
    assert misclick_check_of_points(project.points, solution) == check


def test_the_paper_example_has_too_few_points_for_the_check():
    points = read_points_csv(PAPER_CSV)
    project = Project()
    project.replace_points(points)
    check = _check(project)
    assert (check.status == "not_enough_redundancy") == (_used(project) < MIN_POINTS_TO_CHECK)


def test_the_check_reads_the_project_coordinates_like_the_table():
    """The table judges the project's current coordinates; a point the solve did not see is not judged."""
    project = _demo()
    solution = solve_project(project)
    extra = Point("late", None, (500.0, 300.0), (505.0, 330.0))
    project.add_point(extra)
    check = misclick_check(project, solution)
    assert check.refit_residual("late") is None
    moved = replace(project.points[20], right=(project.points[20].right[0], project.points[20].right[1] + 15.0))
    project.move_point(moved.id, "right", moved.right)
    assert misclick_check(project, solution).suspicious_ids == (moved.id,)
    assert np.isfinite(check.limit)
