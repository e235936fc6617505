"""The floating mark in the stereo view, driven by real mouse, wheel and key events (pytest-qt, QTest).

Scene: the shared rendered terrain pair (tests/terrain_scene.py). The truth of a mark is the renderer's: the ray
of the mark's left photograph pixel meets the terrain at a true ground point, whose right pixel the right camera
gives; the true parallax is then the two pixels' column difference in the normal case.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QUndoStack, QWheelEvent
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.matching.floating_mark import read_mark  # noqa: E402
from apdesk.project.model import Project  # noqa: E402
from apdesk.project.solve import solve_points  # noqa: E402
from apdesk.qt.floating_mark import FloatingMarkWindow  # noqa: E402
from apdesk.qt.stereo_view import MARK_RADIUS  # noqa: E402

SIZE = (480, 360)


@pytest.fixture(scope="module")
def scene():
    return ts.terrain_pair(size=SIZE, seed=3)


@pytest.fixture
def stereo(qtbot, scene):
    """``make(mode)`` → a shown floating-mark window on a project of the scene (live: its pair is shown)."""

    def make(mode: str = "anaglyph"):
        project = Project()
        project.replace_points(list(scene.points))
        stack = QUndoStack()
        current = [solve_points(project.points)]  # what the window's solution source returns (a test may re-solve)
        assert current[0]
        window = FloatingMarkWindow(project, stack, lambda: current[0], lambda: (scene.left, scene.right), mode=mode)
        qtbot.addWidget(window)
        # the window's full size: the tolerances below are at its scale (the 800 × 800 test screen would shrink it
        # to the screen, tests/test_gui_dialogs_fit.py)
        window.resize(1280, 840)
        with qtbot.waitSignal(window.ready, timeout=10000):
            window.show()
        qtbot.waitExposed(window)
        window.stack = stack  # keep the undo stack alive with the window
        window.current_solution = current
        return window

    return make


def ground_of_left_pixel(scene, xy: np.ndarray) -> np.ndarray:
    """The terrain point seen at left photograph pixel ``xy``: the ray meets the height field (fixed point)."""
    cam = scene.cameras[0]
    ray = np.linalg.inv(cam.K) @ np.array([xy[0], xy[1], 1.0]) @ cam.R
    Z = 0.0
    for _ in range(60):
        t = (Z - cam.C[2]) / ray[2]
        X, Y = cam.C[0] + t * ray[0], cam.C[1] + t * ray[1]
        Z = float(scene.terrain.height(np.array(X), np.array(Y)))
    return np.array([X, Y, Z])


def truth_at(scene, geometry, x: float, y: float):
    """``(ground point, left pixel, right pixel, parallax)`` of the mark at left output pixel ``(x, y)``."""
    left = geometry.pixels_of_output("left", np.array([[x, y]]))[0]
    X = ground_of_left_pixel(scene, left)
    right = scene.cameras[1].project(X[None])[0]
    right_out = geometry.output_of_pixels("right", right[None])[0]
    return X, left, right, x - right_out[0]


def screen_of(view, x: float, y: float) -> QPoint:
    """The viewport pixel showing view coordinate ``(x, y)``."""
    scene_pos = view.viewbox.mapViewToScene(QPointF(x, y))
    return view.graphics.mapFromScene(scene_pos)


def move_mouse(view, pos: QPoint) -> None:
    """A real mouse move onto viewport pixel ``pos`` (from a neighbour, so that a move event is sent)."""
    viewport = view.graphics.viewport()
    for where in (pos + QPoint(2, 1), pos):
        QTest.mouseMove(viewport, where)
        QTest.qWait(15)  # the move is delivered before the next one


def wheel(view, pos: QPoint, notches: int, modifiers=Qt.KeyboardModifier.NoModifier) -> None:
    """``notches`` real wheel events (120 each, sign = direction) at viewport pixel ``pos``."""
    viewport = view.graphics.viewport()
    step = 120 if notches > 0 else -120
    for _ in range(abs(notches)):
        event = QWheelEvent(QPointF(pos), QPointF(viewport.mapToGlobal(pos)), QPoint(0, 0), QPoint(0, step),
                            Qt.MouseButton.NoButton, modifiers, Qt.ScrollPhase.NoScrollPhase, False)
        QApplication.sendEvent(viewport, event)


def dial_parallax(view, pos: QPoint, target: float) -> None:
    """Turn the wheel to ``target`` from 0 as an operator would: whole pixels, then Shift for tenths."""
    whole = int(np.trunc(target))
    wheel(view, pos, whole)
    tenths = int(round((target - whole) * 10))
    wheel(view, pos, tenths, Qt.KeyboardModifier.ShiftModifier)


def test_mouse_wheel_keys_and_a_click_record_one_homologous_point_where_the_truth_says(stereo, scene, qtbot):
    window = stereo("anaglyph")
    view, mark, project, stack = window.view, window.mark, window.project, window.stack
    geometry = mark.geometry
    assert geometry.has_object
    w, h = geometry.output_size
    pos = screen_of(view, 0.42 * w, 0.55 * h)
    move_mouse(view, pos)
    qtbot.waitUntil(lambda: mark.xy is not None and abs(mark.xy[0] - 0.42 * w) < 2)
    x, y = mark.xy
    X, left_true, right_true, p_true = truth_at(scene, geometry, x, y)
    assert abs(p_true) > 1.0  # the terrain has relief here: the wheel must do something
    dial_parallax(view, pos, p_true)
    assert abs(mark.parallax - round(p_true, 1)) < 1e-9
    # keys: Up / Down a whole pixel, Shift a tenth; the net change is zero
    view.graphics.setFocus()
    before = mark.parallax
    QTest.keyClick(view.graphics, Qt.Key.Key_Up)
    assert mark.parallax == pytest.approx(before + 1.0)
    QTest.keyClick(view.graphics, Qt.Key.Key_Down, Qt.KeyboardModifier.ShiftModifier)
    assert mark.parallax == pytest.approx(before + 0.9)
    QTest.keyClick(view.graphics, Qt.Key.Key_Down)
    QTest.keyClick(view.graphics, Qt.Key.Key_Up, Qt.KeyboardModifier.ShiftModifier)
    assert mark.parallax == pytest.approx(before)
    # the status line reads the model and the object continuously
    status = view.mark_status.text()
    assert "model ȳ" in status and "object X" in status
    reading = read_mark(geometry, x, y, mark.parallax)
    bound = abs(read_mark(geometry, x, y, p_true + 0.5).object_xyz[2] - read_mark(geometry, x, y, p_true).object_xyz[2])
    assert abs(reading.object_xyz[2] - X[2]) <= bound  # the dialled parallax is within 0.05 px of the truth

    n_points, n_steps = len(project), stack.count()
    with qtbot.waitSignal(mark.recorded, timeout=2000) as recorded:
        QTest.mouseClick(view.graphics.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
    pid = recorded.args[0]
    assert len(project) == n_points + 1 and stack.count() == n_steps + 1  # one undo step
    point = project.point(pid)
    assert point.role is None and not point.check
    assert np.allclose(point.left, left_true, atol=2e-3)
    # the parallax was dialled to 0.1 px: the right pixel is off by at most ~0.05 output px
    assert np.hypot(*(np.array(point.right) - right_true)) < 0.08
    # visible in the stereo view's markers and table
    assert pid in view.marker_positions()
    assert pid in [view.table.item(r, 0).text() for r in range(view.table.rowCount())]
    stack.undo()
    assert pid not in project and len(project) == n_points
    assert pid not in view.marker_positions()
    stack.redo()
    assert pid in project


def test_side_by_side_mouse_over_the_right_image_and_return_records(stereo, scene, qtbot):
    window = stereo("side_by_side")
    view, mark, project, stack = window.view, window.mark, window.project, window.stack
    geometry = mark.geometry
    w, h = geometry.output_size
    # first dial a parallax, then move over the right image: the right eye's mark follows the mouse
    left_pos = screen_of(view, 0.5 * w, 0.5 * h)
    move_mouse(view, left_pos)
    wheel(view, left_pos, 3)
    assert mark.parallax == pytest.approx(3.0)
    right_pos = screen_of(view, view.right_offset() + 0.6 * w, 0.4 * h)
    move_mouse(view, right_pos)
    qtbot.waitUntil(lambda: abs(mark.xy[1] - 0.4 * h) < 2)
    glyphs = view.floating_mark_view_positions()
    assert glyphs[1][0] == pytest.approx(view.right_offset() + 0.6 * w, abs=2.0)
    assert glyphs[0][0] - (glyphs[1][0] - view.right_offset()) == pytest.approx(3.0)  # x' - x'' = p
    assert glyphs[0][1] == glyphs[1][1]  # one row
    x, y = mark.xy
    X, left_true, right_true, p_true = truth_at(scene, geometry, x, y)
    dial_parallax(view, right_pos, p_true - 3.0)
    x, y = mark.xy  # the right image stayed under the mouse, the left one moved with the parallax
    X, left_true, right_true, p_true = truth_at(scene, geometry, x, y)
    assert abs(mark.parallax - p_true) < 0.1
    n_steps = stack.count()
    view.graphics.setFocus()
    with qtbot.waitSignal(mark.recorded, timeout=2000) as recorded:
        QTest.keyClick(view.graphics, Qt.Key.Key_Return)
    assert stack.count() == n_steps + 1
    point = project.point(recorded.args[0])
    assert np.allclose(point.left, left_true, atol=2e-3)
    assert np.hypot(*(np.array(point.right) - right_true)) < 0.1


def test_key_a_sets_the_true_parallax_by_correlation(stereo, scene, qtbot):
    window = stereo("anaglyph")
    view, mark = window.view, window.mark
    geometry = mark.geometry
    w, h = geometry.output_size
    errors = []
    for fx, fy in ((0.3, 0.3), (0.6, 0.45), (0.45, 0.7), (0.7, 0.6)):
        pos = screen_of(view, fx * w, fy * h)
        move_mouse(view, pos)
        qtbot.waitUntil(lambda: abs(mark.xy[0] - fx * w) < 2)
        view.graphics.setFocus()
        QTest.keyClick(view.graphics, Qt.Key.Key_A)
        _, _, _, p_true = truth_at(scene, geometry, *mark.xy)
        errors.append(abs(mark.parallax - p_true))
        assert "auto: parallax" in window.note.text()
    assert max(errors) < 0.5 and np.median(errors) < 0.2, errors


def test_a_click_off_the_photographs_records_nothing(stereo, qtbot):
    window = stereo("anaglyph")
    view, mark, project, stack = window.view, window.mark, window.project, window.stack
    geometry = mark.geometry
    w, h = geometry.output_size
    pos = screen_of(view, 0.2 * w, 0.5 * h)
    move_mouse(view, pos)
    wheel(view, pos, int(0.2 * w) + 30)  # the right image of the mark left of the canvas: off the right photograph
    n_points, n_steps = len(project), stack.count()
    QTest.mouseClick(view.graphics.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
    assert len(project) == n_points and stack.count() == n_steps
    assert "off the right photograph" in window.note.text()
    assert "off the right photograph" in view.mark_status.text()


def _grab(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    data = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return data.reshape(h, image.bytesPerLine())[:, : 3 * w].reshape(h, w, 3).copy()


def test_each_eye_sees_only_its_own_mark_in_the_anaglyph(stereo, qtbot, tmp_path):
    window = stereo("anaglyph")
    view, mark = window.view, window.mark
    w, h = mark.geometry.output_size
    move_mouse(view, screen_of(view, 0.5 * w, 0.5 * h))
    mark.set_parallax(40.0)  # the two glyphs well apart
    qtbot.wait(50)
    with_mark = _grab(view.graphics.viewport())
    view.set_floating_mark(None)
    qtbot.wait(50)
    without = _grab(view.graphics.viewport())
    mark.set_parallax(40.0)
    changed = np.any(with_mark != without, axis=2)
    assert changed.any()
    (xl, yl), (xr, yr) = view.floating_mark_view_positions()
    for (x, y), eye in (((xl, yl), "left"), ((xr, yr), "right")):
        s = screen_of(view, x, y)
        box = (slice(s.y() - MARK_RADIUS - 3, s.y() + MARK_RADIUS + 4), slice(s.x() - MARK_RADIUS - 3,
                                                                              s.x() + MARK_RADIUS + 4))
        here = changed[box]
        assert here.sum() > 20, eye
        before, after = without[box][here].astype(int), with_mark[box][here].astype(int)
        if eye == "left":  # only the red channel (the left eye's, through the red filter) is raised
            assert np.all(after[:, 0] >= before[:, 0]) and np.all(after[:, 1:] == before[:, 1:])
        else:  # only green and blue (the right eye's, through the cyan filter)
            assert np.all(after[:, 1:] >= before[:, 1:]) and np.all(after[:, 0] == before[:, 0])
    # nothing else of the picture changed
    assert changed.sum() == sum(changed[slice(screen_of(view, x, y).y() - MARK_RADIUS - 3,
                                              screen_of(view, x, y).y() + MARK_RADIUS + 4),
                                        slice(screen_of(view, x, y).x() - MARK_RADIUS - 3,
                                              screen_of(view, x, y).x() + MARK_RADIUS + 4)].sum()
                                for x, y in ((xl, yl), (xr, yr)))


def main_window_on(make_main_window, scene, qtbot, folder):
    """A main window with the scene's project opened from files, its photographs loaded and solved."""
    _, _, _, path = scene.write(folder)
    main = make_main_window(persistent=False)
    with qtbot.waitSignal(main.images_ready, timeout=20000):
        assert main.open_project(path, interactive=False)
    qtbot.waitUntil(lambda: bool(main.solution), timeout=10000)
    return main


def test_tools_menu_measures_into_the_main_windows_project_panes_and_table(make_main_window, scene, qtbot, tmp_path):
    main = main_window_on(make_main_window, scene, qtbot, tmp_path)
    tools = next(m.menu() for m in main.menuBar().actions() if m.text() == "&Tools")
    assert main.act_floating_mark in tools.actions()
    main.act_floating_mark.trigger()
    window = main.floating_mark_window
    qtbot.waitUntil(lambda: window.mark.geometry is not None, timeout=10000)
    view, mark = window.view, window.mark
    w, h = mark.geometry.output_size
    pos = screen_of(view, 0.55 * w, 0.45 * h)
    move_mouse(view, pos)
    view.graphics.setFocus()
    QTest.keyClick(view.graphics, Qt.Key.Key_A)
    rows, steps = main.table.model().rowCount(), main.undo_stack.count()
    with qtbot.waitSignal(mark.recorded, timeout=2000) as recorded:
        QTest.mouseClick(view.graphics.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
    pid = recorded.args[0]
    assert main.undo_stack.count() == steps + 1
    qtbot.waitUntil(lambda: main.table.model().rowCount() == rows + 1)
    point = main.project.point(pid)
    for side in ("left", "right"):  # a marker in both image panes, where the point is
        assert main.panes[side].marker_xy(pid) == pytest.approx(point.xy(side))
    main.act_undo.trigger()
    assert pid not in main.project
    qtbot.waitUntil(lambda: main.table.model().rowCount() == rows)
    window.close()


def test_rebuild_takes_the_new_solution_and_keeps_the_recorded_points_in_view(stereo, qtbot):
    window = stereo("anaglyph")
    mark, project = window.mark, window.project
    w, h = mark.geometry.output_size
    mark.move_to("left", 0.5 * w, 0.5 * h)
    assert mark.auto()
    pid = mark.record()
    assert pid is not None
    window.current_solution[0] = solve_points(project.points)  # the project re-solved with the new point
    before = mark.geometry
    with qtbot.waitSignal(window.ready, timeout=10000):
        window.rebuild_button.click()
    assert mark.geometry is not before
    assert pid in window.view.marker_positions()
    (xl, yl), (xr, yr) = window.view.marker_positions()[pid][0], mark.geometry.output_of_pixels(
        "right", np.array([project.point(pid).right]))[0]
    assert abs(yl - yr) < 0.01  # the recorded point still has no vertical parallax in the new pair


def test_keep_on_the_surface_sets_the_true_parallax_at_every_move(stereo, scene, qtbot):
    window = stereo("anaglyph")
    view, mark = window.view, window.mark
    geometry = mark.geometry
    w, h = geometry.output_size
    window.follow_box.click()
    assert mark.follow_surface
    errors = []
    for fx, fy in ((0.35, 0.4), (0.55, 0.6), (0.65, 0.35)):
        move_mouse(view, screen_of(view, fx * w, fy * h))
        qtbot.waitUntil(lambda: abs(mark.xy[0] - fx * w) < 2)
        errors.append(abs(mark.parallax - truth_at(scene, geometry, *mark.xy)[3]))
    assert max(errors) < 0.5, errors
    window.follow_box.click()
    before = mark.parallax
    move_mouse(view, screen_of(view, 0.4 * w, 0.5 * h))
    assert mark.parallax == before  # off again: the operator's parallax stays


def test_an_unsolved_project_shows_why_and_records_nothing(qtbot, scene):
    project = Project()
    project.replace_points(list(scene.points)[:3])  # G0..G2 only: nothing to solve
    stack = QUndoStack()
    window = FloatingMarkWindow(project, stack, lambda: solve_points(project.points), lambda: (scene.left, scene.right))
    qtbot.addWidget(window)
    window.show()
    assert "not solved" in window.note.text()
    assert not window.view.mark_enabled and window.mark.geometry is None
    window.record_button.click()
    window.auto_button.click()
    assert len(project) == 3 and stack.count() == 0
    no_images = FloatingMarkWindow(project, stack, lambda: None, lambda: (None, None))
    qtbot.addWidget(no_images)
    assert "Load both photographs" in no_images.note.text()


def test_the_window_closes_when_the_main_window_opens_another_project(make_main_window, scene, qtbot, tmp_path):
    main = main_window_on(make_main_window, scene, qtbot, tmp_path)
    main.act_floating_mark.trigger()
    window = main.floating_mark_window
    assert window.isVisible()
    main.new_project()
    assert not window.isVisible()  # it never records into a project the main window no longer shows
    main.act_floating_mark.trigger()
    assert main.floating_mark_window is not window and main.floating_mark_window.project is main.project
