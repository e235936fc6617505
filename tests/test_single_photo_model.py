"""The single-photograph model without any window: the file section, the orientation, every edit's undo command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from apdesk.commands import single_photo as commands
from apdesk.core.resection import simulate_photograph
from apdesk.io.project_file import load_project, save_project
from apdesk.project.model import Point, Project
from apdesk.project.single_photo import (SINGLE_PHOTO_SECTION, ControlPoint, SinglePhotoError, SinglePhotoModel,
                                         SinglePhotoState, orientation_report)

FIXTURE = Path(__file__).parent / "fixtures" / "projects" / "single_photo_section.apdesk.json"
PIXEL, PP = 0.25, (459.5, 459.5)


@pytest.fixture(scope="module")
def control():
    """A seeded photograph: control points in pixels with their object coordinates, and the true orientation."""
    rng = np.random.default_rng(2026)
    sim = simulate_photograph(rng, math.radians(18.0), math.radians(35.0), math.radians(-120.0), n_points=9,
                              focal=152.0, film_size=230.0)
    film = sim["image"]
    pixels = np.column_stack([film[:, 0] / PIXEL + PP[0], -film[:, 1] / PIXEL + PP[1]])
    points = tuple(ControlPoint(f"P{k}", tuple(xy), tuple(X)) for k, (xy, X) in enumerate(zip(pixels, sim["object"])))
    return points, sim["truth"]


# ---------------------------------------------------------------- the section in the project file
def test_the_section_of_today_reads_and_writes_back_key_for_key():
    section = json.loads(FIXTURE.read_text())[SINGLE_PHOTO_SECTION]
    state = SinglePhotoState.from_section(section)
    assert state.to_section() == section
    assert json.dumps(state.to_section()) == json.dumps(section)  # same keys in the same order
    assert state.point("unfinished").xyz is None and len(state.usable_points()) == 6
    assert SinglePhotoState.from_section(state.to_section()) == state


def test_a_project_file_of_today_loads_unchanged_and_saves_identically(tmp_path):
    project = load_project(FIXTURE)
    section = project.extra_sections[SINGLE_PHOTO_SECTION]
    model = SinglePhotoModel(project, "right")
    assert model.stored and model.state == SinglePhotoState.from_section(section)
    assert model.state.side == "left"  # the file's side, not the one asked for
    assert project.extra_sections[SINGLE_PHOTO_SECTION] is section  # adopting writes nothing
    out = tmp_path / "again.apdesk.json"
    save_project(project, out)
    assert json.loads(out.read_text()) == json.loads(FIXTURE.read_text())
    assert out.read_text() == FIXTURE.read_text()


def test_an_invalid_section_is_kept_and_the_tool_starts_from_the_project_points():
    project = Project()
    project.add_point(Point("K1", left=(10.0, 20.0), object_xyz=(1.0, 2.0, 3.0)))
    project.add_point(Point("T1", left=(30.0, 40.0)))  # no object coordinates: not a control point
    broken = {"side": "left", "focal_mm": "long", "points": []}
    project.extra_sections[SINGLE_PHOTO_SECTION] = broken
    model = SinglePhotoModel(project, "left", image_size=(101, 51))
    assert not model.stored and [p.id for p in model.state.points] == ["K1"]
    assert model.state.principal_point_px == (50.0, 25.0)  # the image centre (pixel centres at integers)
    assert project.extra_sections[SINGLE_PHOTO_SECTION] is broken
    for bad in ({"focal_mm": 1, "pixel_size_mm": 1, "principal_point_px": [1.0]},
                {"focal_mm": 1, "pixel_size_mm": float("nan"), "principal_point_px": [1, 2]},
                {"focal_mm": 1, "pixel_size_mm": 1, "principal_point_px": [1, 2], "points": [{"id": "a"}]},
                {"focal_mm": 1, "pixel_size_mm": 1, "principal_point_px": [1, 2],
                 "points": [{"id": "a", "xy": [1, 2]}, {"id": "a", "xy": [3, 4]}]},
                ["not", "an", "object"]):
        with pytest.raises(SinglePhotoError):
            SinglePhotoState.from_section(bad)


# ---------------------------------------------------------------- the orientation, headless
def test_the_model_orients_the_photograph_without_a_window(control):
    points, truth = control
    model = SinglePhotoModel()
    model.set_state(SinglePhotoState(focal_mm=152.0, pixel_size_mm=PIXEL, principal_point_px=PP, points=points))
    solution = model.solution
    assert solution and solution.resection is not None
    np.testing.assert_allclose(solution.resection.parameters[3:], truth[3:], atol=2e-3)
    assert all(abs((a - b + math.pi) % (2 * math.pi) - math.pi) < 1e-6
               for a, b in zip(solution.resection.parameters[:3], truth[:3]))
    report = orientation_report(model.state, solution)
    assert report.startswith("Refined: collinearity resection, 9 points") and "nan" not in report.lower()
    empty = SinglePhotoModel()
    assert not empty.solution and empty.solution.error_code == "too_few_points"


# ---------------------------------------------------------------- the undo commands, without any window

@pytest.fixture
def edited(control):
    """A project with two control points of its own, its model, an undo stack, and the model's change count."""
    points, _ = control
    project = Project()
    for p in points[:2]:
        project.add_point(Point(p.id, left=p.xy, object_xyz=p.xyz))
    project.add_point(Point("R1", right=(5.0, 6.0), object_xyz=(7.0, 8.0, 9.0)))
    model = SinglePhotoModel(project, "left", image_size=(920, 920))
    changes = []
    model.changed.connect(lambda: changes.append(model.state))
    return project, model, QUndoStack(), changes


def _round_trip(project, model, stack, command, text):
    """Push ``command``; check redo's state is in the section, undo puts the old state (and section) back."""
    before_state, before_section = model.state, project.extra_sections.get(SINGLE_PHOTO_SECTION)
    assert commands.push_edit(stack, command)
    after = model.state
    assert after != before_state and stack.text(stack.index() - 1) == f"Single photograph: {text}"
    assert project.extra_sections[SINGLE_PHOTO_SECTION] == after.to_section()
    stack.undo()
    assert model.state == before_state and project.extra_sections.get(SINGLE_PHOTO_SECTION) == before_section
    stack.redo()
    assert model.state == after and project.extra_sections[SINGLE_PHOTO_SECTION] == after.to_section()
    return after


def test_every_edit_is_one_undoable_command(edited, control):
    points, _ = control
    project, model, stack, changes = edited
    assert [p.id for p in model.state.points] == ["P0", "P1"] and not model.stored
    # the first edit creates the section; undoing it takes the section out again
    state = _round_trip(project, model, stack, commands.MeasureControlPointCommand(model, (10.0, 20.0)), "measure C1")
    assert state.point("C1") == ControlPoint("C1", (10.0, 20.0), None)
    stack.undo()
    assert SINGLE_PHOTO_SECTION not in project.extra_sections and not model.stored
    stack.redo()
    state = _round_trip(project, model, stack,
                        commands.MeasureControlPointCommand(model, points[2].xy, "P2", points[2].xyz), "measure P2")
    assert state.point("P2").xyz == points[2].xyz
    state = _round_trip(project, model, stack, commands.MoveControlPointCommand(model, "C1", (11.5, 21.5)), "move C1")
    assert state.point("C1").xy == (11.5, 21.5)
    state = _round_trip(project, model, stack, commands.SetObjectCoordinatesCommand(model, "C1", (1.0, 2.0, 3.0)),
                        "object coordinates of C1")
    assert state.point("C1").xyz == (1.0, 2.0, 3.0)
    state = _round_trip(project, model, stack, commands.RenameControlPointCommand(model, "C1", " K9 "),
                        "rename C1 -> K9")
    assert state.point("C1") is None and state.point("K9").xy == (11.5, 21.5)
    assert [p.id for p in state.points] == ["P0", "P1", "K9", "P2"]  # renaming keeps the order
    state = _round_trip(project, model, stack, commands.RemoveControlPointCommand(model, "K9"), "remove K9")
    assert state.point("K9") is None
    state = _round_trip(project, model, stack, commands.SetCameraCommand(model, focal_mm=152.0, pixel_size_mm=PIXEL),
                        "camera")
    assert (state.focal_mm, state.pixel_size_mm, state.principal_point_px) == (152.0, PIXEL, PP)
    assert not model.solution and model.solution.error_code == "too_few_points"  # 3 points: it says why
    state = _round_trip(project, model, stack,
                        commands.ReplaceControlPointsCommand(model, model.state.with_points(points)), "control points")
    assert len(state.usable_points()) == 9 and model.solution
    state = _round_trip(project, model, stack, commands.ChoosePhotographCommand(model, "right", [
        ControlPoint("R1", (5.0, 6.0), (7.0, 8.0, 9.0))], (99.5, 49.5)), "right photograph")
    assert state.side == "right" and [p.id for p in state.points] == ["R1"] and state.principal_point_px == (99.5, 49.5)
    # the whole history back to the start, and forward again
    final = model.state
    stack.setIndex(0)
    assert SINGLE_PHOTO_SECTION not in project.extra_sections and [p.id for p in model.state.points] == ["P0", "P1"]
    stack.setIndex(stack.count())
    assert model.state == final and changes[-1] == final


def test_camera_edits_merge_but_never_into_the_first_edit(edited):
    project, model, stack, _ = edited
    for x in (100.0, 101.0, 102.0, 103.0):
        commands.push_edit(stack, commands.SetCameraCommand(model, principal_point_px=(x, 7.0)))
    assert stack.count() == 2  # the one that created the section, then the three merged
    stack.undo()
    assert model.state.principal_point_px == (100.0, 7.0)
    stack.undo()
    assert model.state.principal_point_px == (459.5, 459.5) and SINGLE_PHOTO_SECTION not in project.extra_sections


def test_an_edit_that_changes_nothing_is_no_step(edited):
    _, model, stack, _ = edited
    assert not commands.push_edit(stack, commands.SetCameraCommand(model, focal_mm=model.state.focal_mm))
    assert not commands.push_edit(stack, commands.MoveControlPointCommand(model, "P0", model.state.point("P0").xy))
    assert stack.count() == 0


def test_refused_edits_say_why(edited):
    _, model, _, _ = edited
    with pytest.raises(SinglePhotoError, match="already used"):
        commands.RenameControlPointCommand(model, "P0", "P1")
    with pytest.raises(SinglePhotoError, match="must not be empty"):
        commands.RenameControlPointCommand(model, "P0", "  ")
    with pytest.raises(SinglePhotoError) as info:
        commands.MoveControlPointCommand(model, "nope", (1.0, 2.0))
    assert info.value.code == "unknown_point"
    with pytest.raises(SinglePhotoError):
        commands.MeasureControlPointCommand(model, (float("nan"), 1.0))


def test_a_command_keeps_to_the_project_it_was_made_for(edited):
    """The model moved on to another project: undo / redo edit the first project's section, unseen."""
    project, model, stack, _ = edited
    commands.push_edit(stack, commands.MeasureControlPointCommand(model, (1.0, 2.0), "A"))
    other = Project()
    model.adopt(other)
    shown = model.state
    stack.undo()
    assert SINGLE_PHOTO_SECTION not in project.extra_sections and model.state == shown
    stack.redo()
    assert [p["id"] for p in project.extra_sections[SINGLE_PHOTO_SECTION]["points"]] == ["P0", "P1", "A"]
    assert model.state == shown and SINGLE_PHOTO_SECTION not in other.extra_sections


def test_a_new_id_continues_the_numbering():
    state = SinglePhotoState(points=(ControlPoint("C1", (0, 0)), ControlPoint("C7", (1, 1)), ControlPoint("X", (2, 2))))
    assert state.fresh_id() == "C8"
    assert SinglePhotoState().fresh_id() == "C1"


def test_residual_vectors_start_at_their_points_and_point_along_the_residual(control):
    from apdesk.project.single_photo import (VECTOR_FRACTION, nice_factor, residual_drawing, residuals_by_id,
                                             vanishing_line_in_view)

    points, _ = control
    noisy = tuple(ControlPoint(p.id, (p.xy[0] + 0.3 * (-1) ** k, p.xy[1] + 0.2 * k % 0.5), p.xyz)
                  for k, p in enumerate(points))
    state = SinglePhotoState(focal_mm=152.0, pixel_size_mm=PIXEL, principal_point_px=PP, points=noisy)
    model = SinglePhotoModel()
    model.set_state(state)
    size = (920, 920)
    drawing = residual_drawing(state, model.solution, size)
    residuals = residuals_by_id(state, model.solution)
    assert drawing.xy.shape == (2 * len(noisy), 2) and drawing.factor == nice_factor(drawing.factor)
    starts, ends = drawing.xy[0::2], drawing.xy[1::2]
    np.testing.assert_allclose(starts, [p.xy for p in noisy])
    for p, d in zip(noisy, ends - starts):
        dx, dy = residuals[p.id]  # film: dy up; pixels: y down
        np.testing.assert_allclose(d, drawing.factor * np.array([dx, -dy]) / PIXEL, atol=1e-9)
    longest = np.hypot(*(ends - starts).T).max()
    diagonal = math.hypot(*size)
    assert VECTOR_FRACTION * diagonal / 2.5 <= longest <= VECTOR_FRACTION * diagonal * (1 + 1e-9)
    assert "Residual vectors ×" in drawing.note and "nan" not in drawing.note
    assert residual_drawing(state, model.solution, None).xy.shape == (0, 2)
    segment = vanishing_line_in_view(state, model.solution, size)
    if segment is not None:  # on the image, the film line M*[0] maps to the plane's infinity
        from apdesk.core.conventions import film_from_pixels

        film = film_from_pixels(segment, PIXEL, PP)
        g = model.solution.fit.M_star[0]
        assert np.allclose(g[0] + film @ g[1:], 0.0, atol=1e-9 * np.abs(g).max() * 1e3)
