"""Points table: edits through the undo stack, refusals, sorting, selection sync, residuals."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
from types import SimpleNamespace

import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QUndoStack

from apdesk.project.model import Point, Project
from apdesk.project.workspace import Workspace
from apdesk.qt.points_table import COL, ID_ROLE, PointsTableView, residuals_from_solution


class FakeSolution(SimpleNamespace):
    """Stands in for a StereoSolution: truthy, with per-id residuals in pixels."""

    def __bool__(self):
        return getattr(self, "ok", True)


@pytest.fixture
def setup(qtbot):
    project = Project()
    for k, (x, y) in enumerate([(10, 20), (300, 40), (55.5, 60.25), (70, 80), (90, 95)], start=1):
        project.add_point(Point(str(k * 5 if k != 3 else 100), left=(x, y), right=(x + 3.0, y - 1.0)))
    project.add_point(Point("7", left=(1.0, 2.0)))
    stack = QUndoStack()
    view = PointsTableView(Workspace(project), stack)
    qtbot.addWidget(view)
    view.resize(900, 300)
    return project, stack, view


def cell(view, row, col, role=Qt.ItemDataRole.DisplayRole):
    return view.model().index(row, col).data(role)


def column(view, col):
    return [cell(view, r, col) for r in range(view.model().rowCount())]


def test_rows_follow_project_events(setup):
    project, stack, view = setup
    assert column(view, COL["id"]) == ["5", "10", "100", "20", "25", "7"]
    assert cell(view, 2, COL["left_x"]) == "55.50" and cell(view, 2, COL["left_y"]) == "60.25"
    assert cell(view, 5, COL["right_x"]) == ""  # not measured on the right
    project.add_point(Point("8", right=(4.0, 4.0)), index=0)
    assert column(view, COL["id"])[0] == "8"
    project.remove_point("100")
    assert "100" not in column(view, COL["id"])
    project.move_point("5", "left", (11.0, 21.0))
    assert cell(view, 1, COL["left_x"]) == "11.00"


def test_edit_coordinate_goes_through_undo(setup):
    project, stack, view = setup
    model = view.model()
    assert model.setData(model.index(0, COL["left_x"]), "12.75")
    assert project.point("5").left == (12.75, 20.0)
    assert stack.count() == 1 and stack.text(0) == "Move point 5 (left)"
    stack.undo()
    assert project.point("5").left == (10.0, 20.0)
    assert cell(view, 0, COL["left_x"]) == "10.00"
    # The editor gets the full value, not the rounded display.
    project.move_point("5", "left", (10.123456, 20.0))
    assert float(cell(view, 0, COL["left_x"], Qt.ItemDataRole.EditRole)) == 10.123456


def test_invalid_input_refused_with_message(setup, qtbot):
    project, stack, view = setup
    model = view.model()
    messages = []
    view.message.connect(messages.append)
    assert not model.setData(model.index(0, COL["left_y"]), "abc")
    assert not model.setData(model.index(0, COL["left_y"]), "nan")
    assert not model.setData(model.index(0, COL["id"]), "10")     # duplicate id
    assert not model.setData(model.index(0, COL["role"]), "G7")
    assert not model.setData(model.index(5, COL["right_x"]), "5")  # no right position yet
    assert stack.count() == 0
    assert project.point("5").left == (10.0, 20.0)
    assert len(messages) == 5
    assert "not a number" in messages[0] and "exists already" in messages[2]
    assert "measure it in the right image" in messages[4]


def test_rename_role_and_check_via_table(setup):
    project, stack, view = setup
    model = view.model()
    assert model.setData(model.index(0, COL["id"]), "A1")
    assert "A1" in project and cell(view, 0, COL["id"]) == "A1"
    assert model.setData(model.index(0, COL["role"]), "g0")
    assert project.point("A1").role == "G0"
    assert model.setData(model.index(1, COL["flags"]), Qt.CheckState.Checked.value, Qt.ItemDataRole.CheckStateRole)
    assert project.point("10").check
    assert cell(view, 1, COL["flags"]) == "check"
    assert stack.count() == 3
    for _ in range(3):
        stack.undo()
    assert [p.id for p in project.points][0] == "5" and project.point("5").role is None
    assert not project.point("10").check


def residual_solution(values, ok=True):
    """The residual fields of a StereoSolution (apdesk.core.stereo)."""
    return FakeSolution(ok=ok, residual_ids=list(values),
                        residual_left_px=np.array([v[0] for v in values.values()], dtype=float),
                        residual_right_px=np.array([v[1] for v in values.values()], dtype=float))


def test_residuals_shown_never_nan_and_flagged(setup):
    project, stack, view = setup
    sol = residual_solution({"5": (0.2, 0.3), "10": (0.25, 0.2), "100": (0.3, 0.35), "20": (6.5, 0.1),
                             "25": (float("nan"), 0.22)})
    view.source_model.workspace.set_solution(sol)
    assert column(view, COL["res_left"]) == ["0.20", "0.25", "0.30", "6.50", "", ""]
    assert "nan" not in " ".join(column(view, COL["res_left"]) + column(view, COL["res_right"])).lower()
    assert "large residual" not in column(view, COL["flags"])  # 5 points: too few to judge
    view.source_model.workspace.set_solution(None)
    assert column(view, COL["res_left"]) == [""] * 6 and "large residual" not in column(view, COL["flags"])
    view.source_model.workspace.set_solution(residual_solution({"5": (1.0, 1.0)}, ok=False))
    assert column(view, COL["res_left"]) == [""] * 6


def test_sort_by_residual_is_numeric_and_ids_natural(setup):
    project, stack, view = setup
    view.source_model.workspace.set_solution(residual_solution({"5": (10.0, 0), "10": (9.0, 0), "100": (0.5, 0), "20": (2.0, 0),
                                         "25": (100.0, 0)}))
    view.sortByColumn(COL["res_left"], Qt.SortOrder.DescendingOrder)
    assert column(view, COL["id"]) == ["25", "5", "10", "20", "100", "7"]  # unsolved last
    view.sortByColumn(COL["id"], Qt.SortOrder.AscendingOrder)
    assert column(view, COL["id"]) == ["5", "7", "10", "20", "25", "100"]
    # Sorting follows edits (dynamic sort): a renamed point moves to its place.
    view.model().setData(view.model().index(0, COL["id"]), "30")
    assert column(view, COL["id"]) == ["7", "10", "20", "25", "30", "100"]


def test_selection_sync_without_feedback(setup, qtbot):
    project, stack, view = setup
    emitted = []
    view.point_selected.connect(emitted.append)
    view.select_point("20")
    assert view.selected_ids() == ["20"] and emitted == []
    view.sortByColumn(COL["left_x"], Qt.SortOrder.DescendingOrder)
    view.select_point("100")
    assert view.selected_ids() == ["100"] and emitted == []
    # A user click on a row emits the id exactly once.
    row = next(r for r in range(6) if cell(view, r, COL["id"]) == "10")
    rect = view.visualRect(view.model().index(row, COL["role"]))
    view.show()
    qtbot.mouseClick(view.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    assert emitted == ["10"]
    view.select_point(None)
    assert view.selected_ids() == [] and emitted == ["10"]
    # Selection survives an import (model reset).
    view.select_point("25")
    project.replace_points(project.points[::-1])
    assert view.selected_ids() == ["25"] and emitted == ["10"]


def test_delete_key_removes_selection_in_one_step(setup, qtbot):
    project, stack, view = setup
    view.show()
    view.select_point("10")
    qtbot.keyClick(view, Qt.Key.Key_Delete)
    assert "10" not in project and stack.count() == 1
    stack.undo()
    assert project.index_of("10") == 1


def _solve(points):
    from apdesk.core.stereo import solve_stereo

    return solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                        [p.right for p in points], exclude=[p.id for p in points if p.check])


def test_misclick_flagged_in_a_real_solve(qtbot):
    from apdesk.commands.points import MovePointCommand
    from apdesk.core.epipoles import epipolar_line_pixels
    from apdesk.demo.resources import merton_points_csv_path
    from apdesk.io.points_csv import read_points_csv
    from apdesk.project.solve import solve_project

    points = read_points_csv(merton_points_csv_path())
    check = points[30]
    project = Project()
    project.replace_points([Point(p.id, p.role, p.left, p.right, check=p is check) for p in points])
    stack = QUndoStack()
    view = PointsTableView(Workspace(project), stack)
    qtbot.addWidget(view)
    model = view.source_model
    clean = solve_project(project)
    assert clean, clean.error_message
    view.source_model.workspace.set_solution(clean)
    assert not any(model.is_large(p.id) for p in points)  # the clean measurement: no alarm
    # A 4 px mis-click across the epipolar line of a point (along it, it is invisible).
    bad = points[20]
    a, b, _ = epipolar_line_pixels(clean.F, bad.left, "left")
    stack.push(MovePointCommand(project, bad.id, "right", (bad.right[0] + 4.0 * a, bad.right[1] + 4.0 * b)))
    solution = solve_project(project)
    view.source_model.workspace.set_solution(solution)
    assert [p.id for p in points if model.is_large(p.id)] == [bad.id]
    row = model.row_of(bad.id)
    residuals = residuals_from_solution(solution)
    assert set(residuals) == {p.id for p in points}
    assert float(cell(view, row, COL["res_right"])) == pytest.approx(residuals[bad.id][1], abs=0.005)
    # The flag shows the number it judged (re-fitted without the point), not the full-fit residual.
    refit = model.refit_residual(bad.id)
    assert refit > model.large_threshold and refit > max(residuals[bad.id])  # its own fit hides part of it
    assert cell(view, row, COL["flags"]) == (f"large residual: {refit:.2f} px re-fitted "
                                             f"(limit {model.large_threshold:.2f})")
    assert model.suspicious_points() == [(bad.id, refit)]
    assert cell(view, row, COL["res_right"], Qt.ItemDataRole.BackgroundRole) is not None
    tip = cell(view, row, COL["flags"], Qt.ItemDataRole.ToolTipRole)
    assert "mis-click" in tip and "from the correlation of the other points" in tip
    assert "check" in cell(view, model.row_of(check.id), COL["flags"])
    stack.undo()
    view.source_model.workspace.set_solution(solve_project(project))
    assert not any(model.is_large(p.id) for p in points)
