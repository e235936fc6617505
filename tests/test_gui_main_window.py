"""The main window: guided measuring by clicks, undo/redo, drags, keys, files, recovery, screenshot."""

from __future__ import annotations

from argparse import Namespace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt, QTimer
from PySide6.QtGui import QImage, QKeySequence, QMouseEvent
from PySide6.QtWidgets import QApplication, QMessageBox

from apdesk.project.model import Project
from apdesk.qt.main_window import MainWindow
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui


@pytest.fixture
def window(make_main_window, textured_image):
    win = make_main_window(persistent=True)
    for k, side in enumerate(("left", "right")):
        win.panes[side].set_image_array(textured_image(640, 480, seed=k + 1))
    win.fit_all()
    QApplication.processEvents()
    return win


def _tolerance(win, side):
    return win.panes[side].viewbox.viewPixelSize()[0] + 1e-9


def _load_points(win, points):
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    for k, side in enumerate(("left", "right")):  # set_project cleared the (file-less) panes
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    win.fit_all()
    win.refresh_overlays()


def _wait_solved(qtbot, win):
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)


def _send_mouse(widget, kind, pos, button, buttons):
    ev = QMouseEvent(kind, QPointF(pos), QPointF(widget.mapToGlobal(pos)), button, buttons,
                     Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(widget, ev)


def test_guided_clicks_build_basic_and_homologous_points(qtbot, window, stereo_scene):
    points = []
    for p in stereo_scene[0]:  # a click within a marker's pick radius selects it: keep clicks apart
        if all(np.hypot(*np.subtract(p.left, q.left)) > 20 and np.hypot(*np.subtract(p.right, q.right)) > 20
               for q in points):
            points.append(p)
    assert len(points) >= 12
    assert "G0" in window.banner.text() and "left" in window.banner.text()
    for i, p in enumerate(points):
        landed_left = _click(qtbot, window, "left", p.left)
        assert window.pending is not None and "right image" in window.banner.text()
        landed_right = _click(qtbot, window, "right", p.right)
        assert window.pending is None
        made = window.project.point(str(i + 1))  # ids auto-increment from project.next_id()
        assert made.role == p.role
        assert made.left == pytest.approx(landed_left, abs=5e-4)  # stored to 1/1000 px
        assert made.right == pytest.approx(landed_right, abs=5e-4)
        assert made.left == pytest.approx(p.left, abs=_tolerance(window, "left"))
        if i == 3:
            assert "needed for a solution" in window.banner.text()
    assert [q.role for q in window.project.points[:5]] == ["G0", "G1", "G2", "G3", None]
    _wait_solved(qtbot, window)
    assert window.solution
    # click quantisation only (< 1 device px, ~0.5 image px): the live solve must see it
    assert window.solution.rms_epipolar_px < 1.0
    assert f"Solved from {len(points)} points" in window.banner.text()
    assert window.undo_stack.count() == len(points)  # one undo step per pair


def test_undo_redo_of_a_click_pair(qtbot, window, stereo_scene):
    p = stereo_scene[0][0]
    _click(qtbot, window, "left", p.left)
    _click(qtbot, window, "right", p.right)
    assert "1" in window.project
    window.act_undo.trigger()
    assert len(window.project) == 0 and window.undo_stack.canRedo()
    window.act_redo.trigger()
    assert window.project.point("1").role == "G0"
    assert window.act_undo.shortcut().toString() == "Ctrl+Z"
    assert window.act_redo.shortcut() == QKeySequence.keyBindings(QKeySequence.StandardKey.Redo)[0]  # the platform's
    assert {"Ctrl+Y", "Ctrl+Shift+Z"} <= {k.toString() for k in window.act_redo.shortcuts()}


def test_drag_moves_a_point_in_one_undo_step(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0][:6])
    pid, side = "5", "left"
    start = window.project.point(pid).left
    pane = window.panes[side]
    vp = pane.view.viewport()
    a = pane.pixel_to_widget(*start).toPoint()
    steps = [a + QPoint(dx, dy) for dx, dy in [(4, 0), (12, 3), (25, 6), (40, 10)]]
    _send_mouse(vp, QMouseEvent.Type.MouseButtonPress, a, Qt.MouseButton.LeftButton, Qt.MouseButton.LeftButton)
    for pos in steps:
        qtbot.wait(15)  # pyqtgraph drops mouse moves faster than its rate limit (100 Hz)
        _send_mouse(vp, QMouseEvent.Type.MouseMove, pos, Qt.MouseButton.NoButton, Qt.MouseButton.LeftButton)
    _send_mouse(vp, QMouseEvent.Type.MouseButtonRelease, steps[-1], Qt.MouseButton.LeftButton,
                Qt.MouseButton.NoButton)
    moved = window.project.point(pid).left
    expected = np.array(pane.widget_to_pixel(steps[-1])) - pane.widget_to_pixel(a) + start
    assert moved == pytest.approx(tuple(expected), abs=2 * _tolerance(window, side))
    assert window.undo_stack.count() == 1  # the whole drag is one step
    assert window.selected_id == pid
    window.act_undo.trigger()
    assert window.project.point(pid).left == pytest.approx(start)


def test_escape_cancels_a_half_made_pair(qtbot, window, stereo_scene):
    p = stereo_scene[0][0]
    _click(qtbot, window, "left", p.left)
    assert window.pending is not None
    qtbot.keyClick(window.panes["left"].view, Qt.Key.Key_Escape)
    assert window.pending is None and len(window.project) == 0
    assert "G0" in window.banner.text()


def test_arrow_keys_nudge_the_selected_point(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0][:6])
    window.select_point("6")
    x, y = window.project.point("6").right
    view = window.panes["right"].view
    qtbot.keyClick(view, Qt.Key.Key_Right)
    qtbot.keyClick(view, Qt.Key.Key_Right)
    qtbot.keyClick(view, Qt.Key.Key_Down, Qt.KeyboardModifier.ShiftModifier)
    assert window.project.point("6").right == pytest.approx((x + 2.0, y + 0.1), abs=5e-4)  # 1/1000 px
    assert window.undo_stack.count() == 1  # a run of nudges is one step
    window.act_undo.trigger()
    assert window.project.point("6").right == pytest.approx((x, y))


def test_marker_click_selects_point_in_table(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0][:8])
    _click(qtbot, window, "right", window.project.point("7").right)
    assert window.selected_id == "7" and window.pending is None
    table = window.table
    if table is not None:
        assert table.selected_ids() == ["7"]
        table.point_selected.emit("3")
        assert window.selected_id == "3"


def test_half_made_pair_shows_its_epipolar_line_and_predicted_partner(qtbot, window, stereo_scene):
    points = stereo_scene[0]
    _load_points(window, points[:-1])
    _wait_solved(qtbot, window)
    assert window.solution
    last = points[-1]
    window.panes["left"].clicked.emit("left", *last.left)  # exact sub-pixel click
    item = window.panes["right"].pending_line
    assert item.isVisible()
    a, b, c = item.line
    assert abs(a * last.right[0] + b * last.right[1] + c) < 1e-3
    predicted = window.predicted_partner()
    assert predicted is not None
    assert abs(a * predicted[0] + b * predicted[1] + c) < 1e-6  # on the line
    assert np.hypot(*(np.subtract(predicted, last.right))) < 15.0
    window.panes["right"].clicked.emit("right", *last.right)
    assert window.project.point(last.id).right == pytest.approx(last.right, abs=5e-4)  # 1/1000 px


def test_hover_draws_the_line_in_the_other_pane(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0])
    _wait_solved(qtbot, window)
    pane = window.panes["left"]
    pos = pane.pixel_to_widget(300.0, 200.0).toPoint()
    geometry = pane.view.geometry()
    # first elsewhere: an earlier test may have left the (global) cursor exactly on pos, and a move to where the
    # cursor already is sends no event (this test failed after test_gui_workspace's in reverse order)
    hover = window.panes["right"].hover_line
    qtbot.mouseMove(pane.view.viewport(), pos + QPoint(9, 7))
    qtbot.waitUntil(hover.isVisible, timeout=2000)
    qtbot.wait(40)  # pyqtgraph's mouse rate limit
    xy = pane.widget_to_pixel(pos)
    expected = window.epipolar_line("left", xy)
    qtbot.mouseMove(pane.view.viewport(), pos)
    qtbot.waitUntil(lambda: np.allclose(hover.line, expected, rtol=0, atol=1e-6), timeout=2000)
    assert hover.isVisible()
    assert pane.view.geometry() == geometry  # hovering must not shift the layout
    assert "x" in window.coord_label.text() and f"{xy[0]:.2f}" in window.coord_label.text()
    off = pane.pixel_to_widget(300.0, -40.0).toPoint()  # above the photograph, still in the pane
    qtbot.wait(15)  # pyqtgraph's mouse rate limit
    qtbot.mouseMove(pane.view.viewport(), off)
    qtbot.waitUntil(lambda: not window.panes["right"].hover_line.isVisible(), timeout=2000)
    assert window.coord_label.text() == ""


def test_edit_actions_delete_rename_check(qtbot, window, stereo_scene, monkeypatch):
    _load_points(window, stereo_scene[0][:6])
    window.select_point("5")
    window.act_check.trigger()
    assert window.project.point("5").check
    monkeypatch.setattr("apdesk.qt.main_window.QInputDialog.getText", lambda *a, **k: ("A5", True))
    window.act_rename.trigger()
    assert "A5" in window.project and window.selected_id == "A5"
    window.act_delete.trigger()
    assert "A5" not in window.project
    for _ in range(3):
        window.act_undo.trigger()
    assert window.project.point("5").check is False


def test_save_load_round_trip_and_recent_files(qtbot, window, stereo_scene, tmp_path, isolated_settings):
    _load_points(window, stereo_scene[0])
    window.project.set_image("left", tmp_path / "l.png")
    path = tmp_path / "pair.apdesk.json"
    assert window.save_to(path)
    assert not window.is_modified()
    saved = window.project.points
    window.set_project(Project())
    assert window.open_project(path, interactive=False)
    assert window.project.points == saved
    assert not window.is_modified()  # opening is no edit
    assert window.project.images["left"] == (tmp_path / "l.png").resolve()
    from apdesk.qt.settings import recent_files
    assert recent_files(isolated_settings)[0] == path.resolve()


def test_close_with_unsaved_changes_asks(qtbot, window, stereo_scene, monkeypatch):
    p = stereo_scene[0][0]
    _click(qtbot, window, "left", p.left)
    _click(qtbot, window, "right", p.right)
    asked = []

    def answer(*args, **kwargs):
        asked.append(args[1])
        return QMessageBox.StandardButton.Cancel

    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.question", answer)
    assert window.close() is False
    assert asked == ["Unsaved changes"] and window.isVisible()


def test_autosave_and_recovery_offer(qtbot, window, stereo_scene, tmp_path, monkeypatch):
    _load_points(window, stereo_scene[0][:5])
    path = tmp_path / "pair.apdesk.json"
    assert window.save_to(path)
    _click(qtbot, window, "left", (600.0, 50.0))
    _click(qtbot, window, "right", (610.0, 55.0))
    assert window.is_modified()
    recovery = window.autosaver.autosave()
    assert recovery is not None and recovery.is_file()
    assert window.project.path == path.resolve()  # the recovery copy did not become the document
    window.undo_stack.setClean()
    from apdesk.qt.recovery import RecoveryDialog

    def restore(looks: int = 0) -> None:  # the recovery question (the dialog of the start): a click on Restore
        dialog = QApplication.activeModalWidget()
        if isinstance(dialog, RecoveryDialog):
            qtbot.mouseClick(dialog.restore_button, Qt.MouseButton.LeftButton)
        elif looks < 250:
            QTimer.singleShot(20, lambda: restore(looks + 1))

    QTimer.singleShot(0, restore)
    assert window.open_project(path)
    assert len(window.project) == 6 and window.is_modified()
    assert window.project.path == path.resolve()
    assert window.save()
    assert not recovery.exists()


def test_screenshot_renders_the_demo(qtbot, tmp_path, isolated_settings):
    from apdesk.qt.app import SCREENSHOT_SIZE, run_gui

    png = tmp_path / "shot.png"
    code = run_gui(Namespace(project=None, demo=True, screenshot=str(png), select="M452"))
    assert code == 0
    image = QImage(str(png))
    assert (image.width(), image.height()) == SCREENSHOT_SIZE
    assert run_gui(Namespace(project=str(tmp_path / "missing.apdesk.json"), demo=False,
                             screenshot=str(png), select=None)) == 2


def test_show_all_lines_draws_one_segment_per_point(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0])
    _wait_solved(qtbot, window)
    window.act_all_lines.setChecked(True)
    item = window.panes["right"].all_lines
    assert item.isVisible()
    x, y = item.getData()
    assert len(x) == 2 * len(window.project)
    for k, p in enumerate(window.project):  # segment k is the line of point k's left position
        a, b, c = window.epipolar_line("left", p.left)
        assert abs(a * x[2 * k] + b * y[2 * k] + c) < 1e-6
    window.act_all_lines.setChecked(False)
    assert not item.isVisible()


def test_dropping_files_sets_images_and_imports_points(qtbot, window, stereo_scene, tmp_path):
    from PySide6.QtCore import QMimeData, QUrl
    from PySide6.QtGui import QDragEnterEvent, QDropEvent

    import cv2
    from apdesk.io.points_csv import write_points_csv

    image = tmp_path / "right.png"
    cv2.imwrite(str(image), np.full((60, 80), 128, np.uint8))
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(image))])
    vp = window.panes["right"].view.viewport()
    enter = QDragEnterEvent(QPointF(20, 20), Qt.DropAction.CopyAction, mime, Qt.MouseButton.NoButton,
                            Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(vp, enter)
    assert enter.isAccepted()
    drop = QDropEvent(QPointF(20, 20), Qt.DropAction.CopyAction, mime, Qt.MouseButton.NoButton,
                      Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(vp, drop)
    assert window.project.images["right"] == image
    qtbot.waitUntil(lambda: not window.images_loading(), timeout=5000)
    assert window.panes["right"].image_size == (80, 60)
    csv = tmp_path / "points.csv"
    write_points_csv(csv, stereo_scene[0][:5])
    window.open_dropped([str(csv)])
    assert [p.id for p in window.project] == ["1", "2", "3", "4", "5"]
    window.act_undo.trigger()  # the import is one undo step
    assert len(window.project) == 0


def test_window_layout_is_remembered(qtbot, isolated_settings):
    from apdesk.qt.settings import restore_window_layout, save_window_layout

    first = MainWindow(settings=isolated_settings, persistent=False)
    first.resize(734, 577)  # inside the offscreen screen (restoreGeometry clamps to it)
    first.results_dock.hide()
    save_window_layout(isolated_settings, first)
    second = MainWindow(settings=isolated_settings, persistent=False)
    assert restore_window_layout(isolated_settings, second)
    assert second.size().width() == 734 and second.results_dock.isHidden()
    for win in (first, second):
        win.deleteLater()


def test_slow_solves_move_to_a_worker_and_still_arrive(qtbot, window, stereo_scene, monkeypatch):
    monkeypatch.setattr("apdesk.qt.solve_runner.SOLVE_IN_GUI_MS", -1.0)  # every solve counts as slow
    _load_points(window, stereo_scene[0][:12])
    _wait_solved(qtbot, window)
    assert window.solver.in_worker
    window.project.move_point("12", "left", (10.0, 10.0))  # a gross error, solved in the worker
    window.project.move_point("12", "left", stereo_scene[0][11].left)  # queued behind it: latest wins
    assert window.solving
    _wait_solved(qtbot, window)
    assert window.solution and window.solution.rms_epipolar_px < 1e-6


def test_ctrl_click_measures_even_on_a_marker(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0][:8])
    pane = window.panes["left"]
    pos = pane.pixel_to_widget(*window.project.point("6").left).toPoint()
    qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, pos)
    assert window.pending is not None and window.pending.point_id == "9"


def test_pane_keys_delete_and_toggle_the_selected_point(qtbot, window, stereo_scene):
    _load_points(window, stereo_scene[0][:8])
    window.select_point("8")
    view = window.panes["left"].view
    view.setFocus()
    qtbot.keyClick(view, Qt.Key.Key_K, Qt.KeyboardModifier.ControlModifier)
    assert window.project.point("8").check
    qtbot.keyClick(view, Qt.Key.Key_Delete)
    assert "8" not in window.project


def test_status_bar_shows_mm_with_a_scanner_resolution(qtbot, window):
    window.project.set_setting("pixel_size_um", 12.5)
    window._show_coordinates("left", 1000.0, 80.0)
    text = window.coord_label.text()
    assert "1000.00" in text and "12.500" in text and "1.000 mm" in text


def test_untitled_recovery_is_offered_at_start(qtbot, window, stereo_scene, monkeypatch):
    _load_points(window, stereo_scene[0][:5])
    window.mark_dirty()
    assert window.autosaver.autosave() is not None
    window.set_project(Project())
    assert not window.offer_recovery_at_start()  # this window owns that autosave: not an orphan
    window.autosaver.owner.release()  # as the kernel does when the process dies
    monkeypatch.setattr("apdesk.qt.window_files.RecoveryDialog.exec",
                        lambda dialog: dialog.restore_button.click())
    assert window.offer_recovery_at_start()
    assert len(window.project) == 5 and window.is_modified() and window.project.path is None


def test_screenshot_refuses_a_project_whose_photographs_are_missing(qtbot, tmp_path, stereo_scene):
    from apdesk.io.project_file import save_project
    from apdesk.qt.app import run_gui

    project = Project()
    project.replace_points(stereo_scene[0])
    project.set_image("left", tmp_path / "gone.png")
    path = tmp_path / "p.apdesk.json"
    save_project(project, path)
    png = tmp_path / "shot.png"
    assert run_gui(Namespace(project=str(path), demo=False, screenshot=str(png), select=None)) == 2
    assert not png.exists()


def test_tools_open_the_export_and_single_photo_windows(qtbot, window, stereo_scene):
    from apdesk.qt.export_dialog import ExportDialog
    from apdesk.qt.single_photo import SinglePhotoWindow

    _load_points(window, stereo_scene[0])
    _wait_solved(qtbot, window)
    assert getattr(window, "_export_dialog", None) is None and getattr(window, "single_photo_window", None) is None
    window.act_export_normal.trigger()
    window.act_single_photo.trigger()
    qtbot.waitUntil(lambda: window._export_dialog is not None and window._export_dialog.isVisible(), timeout=3000)
    qtbot.waitUntil(lambda: window.single_photo_window is not None and window.single_photo_window.isVisible(),
                    timeout=3000)
    assert isinstance(window._export_dialog, ExportDialog)
    assert isinstance(window.single_photo_window, SinglePhotoWindow)
    for w in (window._export_dialog, window.single_photo_window):
        w.close()


def test_a_failed_solve_is_a_message_in_the_banner_not_a_dialog(qtbot, window, stereo_scene, monkeypatch):
    from dataclasses import replace

    def no_dialog(*args, **kwargs):
        raise AssertionError("no modal dialog on a failed solve")

    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.warning", no_dialog)
    points = list(stereo_scene[0][:10])
    g0, g1 = points[0], points[1]
    mid = lambda a, b: ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)  # noqa: E731
    points[2] = replace(points[2], left=mid(g0.left, g1.left), right=mid(g0.right, g1.right))  # G2 on G0-G1
    _load_points(window, points)
    _wait_solved(qtbot, window)
    assert not window.solution
    text = window.banner.text()
    assert text.strip().startswith("No solution:") and "nan" not in text.lower()
    assert "#8b1e1e" in window.banner.styleSheet()


def test_a_mis_click_is_flagged_on_its_markers(qtbot, window, stereo_scene):
    from dataclasses import replace

    points = list(stereo_scene[0])
    bad = points[9]
    points[9] = replace(bad, right=(bad.right[0], bad.right[1] + 12.0))  # a mis-click, 12 px off its line
    _load_points(window, points)
    _wait_solved(qtbot, window)
    assert window.solution
    flagged = {m.point_id for m in window.panes["right"].markers.markers() if m.flagged}
    assert bad.id in flagged and len(flagged) <= 3
