"""Undo commands: do / undo / redo restore the exact model state; drags merge."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest
from PySide6.QtGui import QUndoStack

from apdesk.commands.points import (
    AddPointCommand,
    MovePointCommand,
    RemovePointCommand,
    RemovePointsCommand,
    RenamePointCommand,
    ReplacePointsCommand,
    SetCheckCommand,
    SetObjectXYZCommand,
    SetRoleCommand,
    new_drag_id,
    push_edit,
)
from apdesk.project.model import Point, Project, ProjectError


def snapshot(project):
    """Everything a command may touch, in order (points are frozen dataclasses)."""
    return [(p.id, p.role, p.left, p.right, p.object_xyz, p.check) for p in project.points]


@pytest.fixture
def project():
    pr = Project()
    pr.add_point(Point("g0", role="G0", left=(10.0, 20.0), right=(12.0, 21.0)))
    pr.add_point(Point("12", left=(100.5, 200.25), right=(90.0, 201.0), object_xyz=(1.0, 2.0, 3.0)))
    pr.add_point(Point("13", left=(300.0, 40.0), right=None, check=True))
    return pr


@pytest.fixture
def stack(qapp):
    return QUndoStack()


def roundtrip(stack, project, command, expect_after):
    """Push, check the new state; undo → exact old state; redo → exact new state."""
    before = snapshot(project)
    stack.push(command)
    after = snapshot(project)
    expect_after(project)
    stack.undo()
    assert snapshot(project) == before
    stack.redo()
    assert snapshot(project) == after
    return after


def test_add_point_roundtrip(stack, project):
    cmd = AddPointCommand(project, Point("14", left=(5.0, 6.0)), index=1)
    assert cmd.text() == "Add point 14"

    def check(pr):
        assert [p.id for p in pr.points] == ["g0", "14", "12", "13"]
    roundtrip(stack, project, cmd, check)


def test_add_refuses_duplicate_before_push(stack, project):
    with pytest.raises(ProjectError) as err:
        AddPointCommand(project, Point("12"))
    assert err.value.code == "duplicate_id"
    assert stack.count() == 0
    assert push_edit(stack, AddPointCommand, project, Point("12")) == "a point with id '12' exists already"
    assert stack.count() == 0


def test_remove_restores_old_index_and_attributes(stack, project):
    cmd = RemovePointCommand(project, "12")
    assert cmd.text() == "Delete point 12"

    def check(pr):
        assert "12" not in pr
    roundtrip(stack, project, cmd, check)
    stack.undo()
    assert project.index_of("12") == 1
    assert project.point("12").object_xyz == (1.0, 2.0, 3.0)


def test_remove_several_is_one_step(stack, project):
    def check(pr):
        assert [p.id for p in pr.points] == ["12"]
    roundtrip(stack, project, RemovePointsCommand(project, ["13", "g0"]), check)
    assert stack.count() == 1
    assert stack.text(0) == "Delete 2 points"


def test_move_roundtrip_and_text(stack, project):
    cmd = MovePointCommand(project, "12", "left", (101.0, 202.0))
    assert cmd.text() == "Move point 12 (left)"

    def check(pr):
        assert pr.point("12").left == (101.0, 202.0)
        assert pr.point("12").right == (90.0, 201.0)
    roundtrip(stack, project, cmd, check)
    assert MovePointCommand(project, "13", "right", (1.0, 2.0)).text() == "Place point 13 (right)"


def test_move_rejects_non_finite(project):
    with pytest.raises(ProjectError) as err:
        MovePointCommand(project, "12", "left", (float("nan"), 1.0))
    assert err.value.code == "bad_coordinate"
    with pytest.raises(ProjectError):
        MovePointCommand(project, "12", "middle", (1.0, 1.0))
    with pytest.raises(ProjectError):
        MovePointCommand(project, "nope", "left", (1.0, 1.0))


def test_drag_merges_into_one_step(stack, project):
    drag = new_drag_id()
    for k in range(1, 6):
        stack.push(MovePointCommand(project, "12", "left", (100.5 + k, 200.25 - k), drag_id=drag))
    assert stack.count() == 1
    assert project.point("12").left == (105.5, 195.25)
    stack.undo()
    assert project.point("12").left == (100.5, 200.25)
    stack.redo()
    assert project.point("12").left == (105.5, 195.25)


def test_different_drags_and_sides_do_not_merge(stack, project):
    d1, d2 = new_drag_id(), new_drag_id()
    stack.push(MovePointCommand(project, "12", "left", (1.0, 1.0), drag_id=d1))
    stack.push(MovePointCommand(project, "12", "left", (2.0, 2.0), drag_id=d2))
    stack.push(MovePointCommand(project, "12", "right", (3.0, 3.0), drag_id=d2))
    stack.push(MovePointCommand(project, "12", "right", (4.0, 4.0)))  # no drag id: own step
    assert stack.count() == 4
    stack.undo(); stack.undo(); stack.undo()
    assert project.point("12").left == (1.0, 1.0)
    assert project.point("12").right == (90.0, 201.0)


def test_drag_back_to_start_leaves_no_step(stack, project):
    drag = new_drag_id()
    stack.push(MovePointCommand(project, "12", "left", (150.0, 150.0), drag_id=drag))
    stack.push(MovePointCommand(project, "12", "left", (100.5, 200.25), drag_id=drag))
    assert stack.count() == 0
    assert project.point("12").left == (100.5, 200.25)


def test_live_drag_with_explicit_old_value(stack, project):
    # A view that moved the model itself during the drag passes the start position.
    project.move_point("12", "left", (130.0, 130.0))
    stack.push(MovePointCommand(project, "12", "left", (130.0, 130.0), old_xy=(100.5, 200.25)))
    stack.undo()
    assert project.point("12").left == (100.5, 200.25)


def test_rename_then_undo_of_later_move_finds_point(stack, project):
    stack.push(MovePointCommand(project, "12", "left", (111.0, 222.0)))
    stack.push(RenamePointCommand(project, "12", "A7"))
    stack.push(MovePointCommand(project, "A7", "right", (95.0, 205.0)))
    assert project.point("A7").right == (95.0, 205.0)
    stack.undo()  # the move addressed "A7": it is still there
    assert project.point("A7").right == (90.0, 201.0)
    stack.undo()  # rename back
    assert "A7" not in project and project.point("12").left == (111.0, 222.0)
    stack.undo()  # first move, addressed "12"
    assert project.point("12").left == (100.5, 200.25)
    stack.redo(); stack.redo(); stack.redo()
    assert project.point("A7").right == (95.0, 205.0)
    assert project.index_of("A7") == 1


def test_rename_refusals(project):
    for new, code in (("13", "duplicate_id"), ("  ", "bad_id")):
        with pytest.raises(ProjectError) as err:
            RenamePointCommand(project, "12", new)
        assert err.value.code == code
    assert [p.id for p in project.points] == ["g0", "12", "13"]


def test_ids_that_would_read_as_another_points_basic_role_or_are_too_long_are_refused(stack, project):
    from apdesk.commands.points import MAX_ID_LENGTH

    # "G0" is point g0's role: a tie point named "G0" would label its marker like the basic point.
    for new, code, words in (("G0", "role_name_id", "basic point G0 (point 'g0')"),
                             (" G0 ", "role_name_id", "choose another id"),
                             ("x" * (MAX_ID_LENGTH + 1), "long_id", f"at most {MAX_ID_LENGTH} characters"),
                             ("\t ", "bad_id", "only spaces")):
        message = push_edit(stack, RenamePointCommand, project, "12", new)
        assert message is not None and words in message, (new, message)
        with pytest.raises(ProjectError) as err:
            RenamePointCommand(project, "12", new)
        assert err.value.code == code
    with pytest.raises(ProjectError) as err:
        AddPointCommand(project, Point("G0", left=(1.0, 2.0)))
    assert err.value.code == "role_name_id"
    assert stack.count() == 0 and [p.id for p in project.points] == ["g0", "12", "13"]
    # Allowed: a role name no point holds, 64 characters, and the basic point's own role name.
    for old, new in (("12", "G1"), ("13", "y" * MAX_ID_LENGTH), ("g0", "G0")):
        assert push_edit(stack, RenamePointCommand, project, old, new) is None
    assert [p.id for p in project.points] == ["G0", "G1", "y" * MAX_ID_LENGTH]
    # A basic point added under its own role name is fine.
    assert push_edit(stack, AddPointCommand, project, Point("G2", role="G2", left=(5.0, 5.0))) is None


def test_set_role_roundtrip_and_steal(stack, project):
    def check(pr):
        assert pr.point("12").role == "G1"
    roundtrip(stack, project, SetRoleCommand(project, "12", "G1"), check)
    with pytest.raises(ProjectError) as err:
        SetRoleCommand(project, "13", "G0")
    assert err.value.code == "duplicate_role"

    def check_steal(pr):
        assert pr.point("13").role == "G0" and pr.point("g0").role is None
    roundtrip(stack, project, SetRoleCommand(project, "13", "G0", steal=True), check_steal)


def test_set_check_roundtrip(stack, project):
    cmd = SetCheckCommand(project, "12", True)
    assert cmd.text() == "Mark point 12 as check point"

    def check(pr):
        assert pr.point("12").check is True
    roundtrip(stack, project, cmd, check)


def test_set_object_xyz_roundtrip(stack, project):
    def check(pr):
        assert pr.point("13").object_xyz == (4.0, 5.0, 6.0)
    roundtrip(stack, project, SetObjectXYZCommand(project, "13", [4, 5, 6]), check)
    with pytest.raises(ProjectError):
        SetObjectXYZCommand(project, "13", (1.0, float("inf"), 0.0))


def test_replace_points_is_one_step(stack, project):
    new = [Point(str(k), left=(k, k), right=(k + 1.0, k)) for k in range(1, 30)]

    def check(pr):
        assert len(pr) == 29 and pr.point("5").right == (6.0, 5)
    roundtrip(stack, project, ReplacePointsCommand(project, new), check)
    assert stack.count() == 1 and stack.text(0) == "Import 29 points"
    with pytest.raises(ProjectError):
        ReplacePointsCommand(project, [Point("1"), Point("1")])


def test_events_fire_on_undo(stack, project):
    seen = []
    project.events.points_changed.connect(lambda kind, pid: seen.append((kind, pid)))
    stack.push(RenamePointCommand(project, "12", "X"))
    stack.undo()
    assert seen == [("renamed", "X"), ("renamed", "12")]


def test_undo_history_dock_jumps_to_a_step(qtbot, project):
    from apdesk.qt.undo_view import UndoHistoryDock

    stack = QUndoStack()
    dock = UndoHistoryDock(stack)
    qtbot.addWidget(dock)
    stack.push(MovePointCommand(project, "12", "left", (1.0, 1.0)))
    stack.push(RenamePointCommand(project, "12", "Z"))
    model = dock.undo_view.model()
    assert model.rowCount() == 3
    assert [model.index(r, 0).data() for r in range(3)] == [
        "New project", "Move point 12 (left)", "Rename point 12 to Z"]
    dock.undo_view.setCurrentIndex(model.index(0, 0))  # back to the start
    assert project.point("12").left == (100.5, 200.25) and stack.index() == 0
    assert dock.undo_stack is stack


def test_set_setting_undo_of_a_new_key_removes_it_and_the_project_still_saves(tmp_path):
    import json

    from apdesk.commands.document import SetSettingCommand
    from apdesk.io.project_file import save_project

    project = Project()
    stack = QUndoStack()
    stack.push(SetSettingCommand(project, "pixel_size_um", 12.5))
    assert project.settings["pixel_size_um"] == 12.5
    stack.undo()
    assert "pixel_size_um" not in project.settings  # not a leftover marker object
    save_project(project, tmp_path / "p.apdesk.json")
    assert json.loads((tmp_path / "p.apdesk.json").read_text())["settings"] == {}
    stack.redo()
    assert project.settings["pixel_size_um"] == 12.5
