"""The workspace as the operator meets it: flagged points named, progress/Cancel, undoable images,
scanner resolution, fine-tune feedback, CSV through the menus, table layout (a usability audit)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QTextCursor
from PySide6.QtWidgets import QApplication

from apdesk.commands.points import MovePointCommand
from apdesk.project.model import Project
from apdesk.qt.points_table import COL
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui


@pytest.fixture
def window(make_main_window):
    return make_main_window(persistent=True)


def _wait_solved(qtbot, win):
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)


def _load_points(qtbot, win, points, image=None):
    project = Project()
    project.replace_points(points)
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8) if image is None else image)
    win.fit_all()
    win.refresh_overlays()
    _wait_solved(qtbot, win)


def _move_mouse_to(qtbot, pane, pos):
    """Hover ``pos`` of the pane's viewport, first from elsewhere: a move to where the (global) cursor already is,
    left there by an earlier test, sends no event (order-dependent failures otherwise)."""
    qtbot.mouseMove(pane.view.viewport(), pos + QPoint(9, 7))
    qtbot.wait(40)  # pyqtgraph's mouse rate limit
    qtbot.mouseMove(pane.view.viewport(), pos)


def _mis_clicked(stereo_scene):
    points = list(stereo_scene[0])
    bad = points[9]
    points[9] = replace(bad, right=(bad.right[0], bad.right[1] + 12.0))  # 12 px off its epipolar line
    return points, bad.id


def test_results_panel_names_the_suspicious_point_and_its_link_selects_it(qtbot, window, stereo_scene):
    points, bad = _mis_clicked(stereo_scene)
    _load_points(qtbot, window, points)
    assert window.solution
    model = window.table.source_model
    refit = model.refit_residual(bad)
    text = window.results_panel.text()
    assert f"Suspicious points: {bad} ({refit:.2f} px)" in text
    assert "studentised residual above the 1 % limit" in text
    assert f"for a point of low leverage: a residual above {model.large_threshold:.2f} px" in text
    assert "Mis-click check" not in text  # the check ran
    # a click on the id in the panel selects the point (table and panes)
    view = window.results_panel.view
    found = view.document().find(bad, view.document().find("Suspicious points"))
    assert not found.isNull()
    cursor = QTextCursor(found)
    cursor.setPosition(found.selectionStart() + 1)
    pos = view.cursorRect(cursor).center()
    qtbot.mouseClick(view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    assert window.selected_id == bad and window.table.current_id() == bad
    # mended: the line goes away
    window.undo_stack.push(MovePointCommand(window.project, bad, "right", stereo_scene[0][9].right))
    _wait_solved(qtbot, window)
    assert "Suspicious points" not in window.results_panel.text()


def test_flagged_row_shows_the_re_fitted_residual_and_the_table_reads_well(qtbot, window, stereo_scene):
    points, bad = _mis_clicked(stereo_scene)
    _load_points(qtbot, window, points)
    table = window.table
    model = table.source_model
    row = table.proxy.mapFromSource(model.index(model.row_of(bad), 0)).row()
    flags = table.model().index(row, COL["flags"]).data()
    assert f"{model.refit_residual(bad):.2f} px re-fitted" in flags
    # the notes column holds its text without eating the width of the whole dock
    header = table.horizontalHeader()
    assert not header.stretchLastSection()
    assert table.columnWidth(COL["flags"]) >= table.fontMetrics().horizontalAdvance(flags)
    assert table.columnWidth(COL["flags"]) < 0.5 * table.viewport().width() or table.viewport().width() < 700
    # sortable by residual: a header click puts the worst row first
    x = header.sectionViewportPosition(COL["res_right"]) + 5
    qtbot.mouseClick(header.viewport(), Qt.MouseButton.LeftButton, pos=QPoint(x, 5))
    order = header.sortIndicatorOrder()
    if order == Qt.SortOrder.AscendingOrder:
        qtbot.mouseClick(header.viewport(), Qt.MouseButton.LeftButton, pos=QPoint(x, 5))
    values = [float(table.model().index(r, COL["res_right"]).data() or "nan") for r in range(table.model().rowCount())]
    assert values[0] == pytest.approx(np.nanmax(values)) and table.model().index(0, 0).data() == bad


def test_banded_pyramid_equals_one_resize_and_reports_monotone_progress():
    import cv2

    from apdesk.qt.image_tiles import DisplayPyramid

    rng = np.random.default_rng(3)
    image = rng.integers(0, 65535, (4200, 4300), dtype=np.uint16)  # 16 bit, above the whole-image budget
    seen = []
    pyramid = DisplayPyramid(image, progress=seen.append)
    assert len(pyramid.levels) >= 3
    base = pyramid.base
    whole = cv2.resize(base[:4200 // 4 * 4, :4300 // 4 * 4], (4300 // 4, 4200 // 4), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(pyramid.levels[1][1], whole)
    assert seen[-1] == 1.0 and all(b >= a for a, b in zip(seen, seen[1:])) and len(seen) > 10
    assert 0.3 < seen[len(seen) // 2] < 0.8  # the conversion and the levels share the bar by their work


def test_loading_shows_a_progress_figure(qtbot, window, monkeypatch, tmp_path):
    monkeypatch.setattr("apdesk.io.images.load_image",
                        lambda path: np.full((4600, 4700), 300, np.uint16))  # 16 bit: converted and reduced
    seen = []
    banners = []
    window.panes["left"].load_progress.connect(lambda side, percent, stage: seen.append(
        (percent, window.progress.maximum(), window.cancel_load_button.isVisible())))
    window.panes["left"].load_progress.connect(lambda *_: banners.append(window.banner.text().strip()))
    with qtbot.waitSignal(window.images_ready, timeout=20000):
        window.project.set_image("left", tmp_path / "scan.tif")
    assert seen[0][:2] == (-1, 0)  # decoding: a busy bar, no made-up figure
    assert banners[0] == "Loading the left photograph…   (Cancel in the status bar)"
    assert any(b.startswith("Loading the left photograph… 5") and b.endswith("%   (Cancel in the status bar)")
               for b in banners)
    figures = [p for p, maximum, _ in seen if p >= 0]
    assert figures[-1] == 100 and len(figures) > 10 and figures == sorted(figures)
    assert all(maximum == 100 for p, maximum, _ in seen if p >= 0) and all(visible for *_, visible in seen)
    assert not window.progress.isVisible() and not window.cancel_load_button.isVisible()
    assert window.panes["left"].image_size == (4700, 4600)


def test_cancel_stops_loading_and_leaves_a_clear_message(qtbot, window, monkeypatch, tmp_path):
    import threading

    release = threading.Event()

    def slow_load(path):
        release.wait(10)
        return np.zeros((50, 60), np.uint8)

    monkeypatch.setattr("apdesk.io.images.load_image", slow_load)
    pane = window.panes["right"]
    window.project.set_image("right", tmp_path / "big.tif")
    assert pane.loading and window.cancel_load_button.isVisible() and window.progress.isVisible()
    qtbot.mouseClick(window.cancel_load_button, Qt.MouseButton.LeftButton)
    assert not pane.loading and not window.images_loading()
    assert not window.cancel_load_button.isVisible() and not window.progress.isVisible()
    assert "cancelled" in pane.placeholder.text() and "big.tif" in pane.placeholder.text()
    assert "cancelled" in window.statusBar().currentMessage()
    assert "right photograph" in window.banner.text() and window.banner.text().strip().startswith("Open")
    release.set()  # the worker returns; its late result is dropped
    qtbot.waitUntil(lambda: not pane._abandoned, timeout=5000)
    QApplication.processEvents()
    assert pane.pyramid is None and "cancelled" in pane.placeholder.text()


def _write_png(path, value, size=(64, 48)):
    import cv2

    assert cv2.imwrite(str(path), np.full((size[1], size[0]), value, np.uint8))
    return path


def test_opening_and_dropping_photographs_are_undo_steps(qtbot, window, monkeypatch, tmp_path):
    a, b, c = (_write_png(tmp_path / f"{n}.png", 60 + 40 * k, (64 + k, 48)) for k, n in enumerate("abc"))
    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getOpenFileName", lambda *a_, **k: (str(a), ""))
    with qtbot.waitSignal(window.images_ready, timeout=5000):
        window.act_open_left.trigger()
    assert window.panes["left"].image_size == (64, 48) and window.is_modified()
    assert window.undo_stack.text(0) == "Left photograph: a.png"
    with qtbot.waitSignal(window.images_ready, timeout=5000):
        window.on_files_dropped_on_pane("left", [str(b), str(c)])  # what a drop of two files does
    assert window.project.images == {"left": b, "right": c} and window.undo_stack.count() == 2
    assert window.undo_stack.text(1) == "Open photographs"
    with qtbot.waitSignal(window.images_ready, timeout=5000):
        window.act_undo.trigger()  # one step takes both back
    assert window.project.images["left"] == a and window.project.images.get("right") is None
    assert window.panes["left"].image_size == (64, 48) and window.panes["right"].pyramid is None
    window.act_undo.trigger()
    assert window.project.images.get("left") is None and not window.is_modified()  # back to clean


def test_scanner_resolution_from_the_menu_shows_mm_under_the_cursor(qtbot, window, monkeypatch):
    from apdesk.qt.scanner import scanner_resolution_from_text

    assert scanner_resolution_from_text(" 12,5 µm ") == ("pixel_size_um", 12.5)
    assert scanner_resolution_from_text("2400 DPI") == ("scan_dpi", 2400.0)
    assert scanner_resolution_from_text("") is None
    for bad in ("fast", "-3 um", "nan dpi", "0"):
        with pytest.raises(ValueError):
            scanner_resolution_from_text(bad)
    window.panes["left"].set_image_array(np.full((480, 640), 90, np.uint8))
    window.fit_all()
    assert "Scanner" in " ".join(a.text() for a in window.menuBar().actions()[2].menu().actions())
    monkeypatch.setattr("apdesk.qt.main_window.QInputDialog.getText", lambda *a, **k: ("2540 dpi", True))
    window.act_scanner.trigger()
    assert window.project.settings["scan_dpi"] == 2540.0 and window.scanner_label.text() == "scan 2540 dpi"
    pane = window.panes["left"]
    pos = pane.pixel_to_widget(300.0, 200.0).toPoint()
    x, y = pane.widget_to_pixel(pos)
    _move_mouse_to(qtbot, pane, pos)
    qtbot.waitUntil(lambda: f"{x * 0.01:.3f}" in window.coord_label.text()
                    and f"{y * 0.01:.3f}" in window.coord_label.text(), timeout=2000)
    assert "mm" in window.coord_label.text()
    monkeypatch.setattr("apdesk.qt.main_window.QInputDialog.getText", lambda *a, **k: ("12.5 um", True))
    window.act_scanner.trigger()  # switching unit replaces the dpi
    assert window.project.settings.get("scan_dpi") is None and window.pixel_size_mm() == 0.0125
    monkeypatch.setattr("apdesk.qt.main_window.QInputDialog.getText", lambda *a, **k: ("twelve", True))
    window.act_scanner.trigger()
    assert "not a number" in window.statusBar().currentMessage() and window.pixel_size_mm() == 0.0125
    window.act_undo.trigger()
    assert window.project.settings["scan_dpi"] == 2540.0
    window.act_undo.trigger()
    assert window.pixel_size_mm() is None and window.scanner_label.text() == "" and not window.is_modified()


def _rgb(widget) -> np.ndarray:
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def test_flagged_label_is_white_on_red_and_edge_labels_stay_in_view(qtbot, window, stereo_scene):
    from apdesk.qt.overlays import COLORS

    points, bad = _mis_clicked(stereo_scene)
    points.append(replace(points[5], id="edge", left=(636.0, 240.0), right=None))  # label would leave the view
    _load_points(qtbot, window, points)
    QApplication.processEvents()
    pane = window.panes["right"]
    c = pane.pixel_to_widget(*window.project.point(bad).right)
    rgb = _rgb(pane.view.viewport())
    label_bg = COLORS["flagged"].darker(115)
    box = rgb[int(c.y()) - 18:int(c.y()) - 4, int(c.x()) + 10:int(c.x()) + 40]
    target = np.array([label_bg.red(), label_bg.green(), label_bg.blue()], float)
    assert (np.linalg.norm(box.astype(float) - target, axis=-1) < 30).mean() > 0.3  # the red box
    assert (box.min(axis=-1) > 230).any()  # white text on it
    left = window.panes["left"]
    e = left.pixel_to_widget(636.0, 240.0)
    rgb = _rgb(left.view.viewport())
    grey_box = lambda region: (np.abs(region.astype(int) - 36) < 14).all(axis=-1).mean()  # noqa: E731
    assert e.x() + 10 + 30 > left.view.viewport().width()  # no room on the right ...
    assert grey_box(rgb[int(e.y()) - 16:int(e.y()) - 6, int(e.x()) - 34:int(e.x()) - 14]) > 0.3  # ... so left


def test_a_long_banner_message_is_elided_and_does_not_squeeze_the_docks(qtbot, window, stereo_scene):
    _load_points(qtbot, window, stereo_scene[0])
    QApplication.processEvents()
    width = window.results_dock.width()
    long_text = "No solution: " + "all points lie nearly in one plane — measure points off the plane " * 4
    window.banner.setText(long_text)
    QApplication.processEvents()
    assert window.results_dock.width() == width
    shown = window.banner.shown_lines()  # what QLabel paints: two lines, the second cut
    assert window.banner.text() == long_text and len(shown) == 2 and shown[-1].endswith("…")
    assert len(" ".join(shown)) < len(long_text)
    assert all(window.banner.fontMetrics().horizontalAdvance(line) <= window.banner.width() for line in shown)


def test_fine_tune_shows_its_coefficient_and_refuses_below_the_threshold(qtbot, window, textured_image):
    left = textured_image(640, 480, seed=5)
    shift = (7, -4)  # right = left moved by (7, -4) px
    right = np.roll(np.roll(left, shift[1], axis=0), shift[0], axis=1)
    window.panes["left"].set_image_array(left)
    window.panes["right"].set_image_array(right)
    window.fit_all()
    window.act_fine_tune.trigger()  # toolbar / Edit menu: the Fine-tune dock's box follows; a setting, not an edit
    assert window.refine_panel.enabled_box.isChecked() and "refine_by_correlation" not in window.project.settings
    assert window.undo_stack.count() == 0 and not window.is_modified()
    window.refine_panel.enabled_box.setChecked(False)
    assert not window.act_fine_tune.isChecked()
    window.refine_panel.enabled_box.setChecked(True)  # and the other way round
    assert window.act_fine_tune.isChecked()
    window.project.replace_points([])  # no basic point pending: G0 is measured first
    a = _click(qtbot, window, "left", (300.0, 200.0))
    _click(qtbot, window, "right", (a[0] + shift[0] + 2.4, a[1] + shift[1] - 1.6))
    p = window.project.point(window.selected_id)
    assert p.right == pytest.approx((a[0] + shift[0], a[1] + shift[1]), abs=0.15)  # snapped to the match
    r = float(window.refine_panel.result_label.text().split("correlation ")[1][:4])
    assert r > 0.95 and f"r = {r:.2f}" in window.refine_label.text() and "moved" in window.refine_label.text()
    assert window.statusBar().currentMessage().startswith("Fine-tuned: correlation")
    # a different texture on the right: no match above the threshold; the click is kept and it says so
    window.panes["right"].set_image_array(textured_image(640, 480, seed=99))
    b = _click(qtbot, window, "left", (420.0, 300.0))
    click = _click(qtbot, window, "right", (b[0] + 5.0, b[1] - 3.0))
    p = window.project.point(window.selected_id)
    assert p.right == pytest.approx(click, abs=5e-4)  # kept, as stored: to 1/1000 px (measured_xy)
    assert window.statusBar().currentMessage().startswith("Fine-tune refused:")
    assert "refused" in window.refine_label.text() and "click kept" in window.refine_label.text()
    assert "refused" in window.refine_panel.result_label.text()


def test_point_csv_export_and_import_through_the_file_menu(qtbot, window, stereo_scene, monkeypatch, tmp_path):
    _load_points(qtbot, window, stereo_scene[0])
    path = tmp_path / "points.csv"
    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName", lambda *a, **k: (str(path), ""))
    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getOpenFileName", lambda *a, **k: (str(path), ""))
    window.act_export_csv.trigger()
    assert path.is_file() and "Exported 16 points" in window.statusBar().currentMessage()
    before = window.project.points
    window.set_project(Project())
    window.act_import_csv.trigger()
    _wait_solved(qtbot, window)
    after = window.project.points
    assert [(p.id, p.role, p.check) for p in after] == [(p.id, p.role, p.check) for p in before]
    for p, q in zip(after, before):
        assert p.left == pytest.approx(q.left, abs=1e-6) and p.right == pytest.approx(q.right, abs=1e-6)
    assert window.solution and window.undo_stack.count() == 1  # one undo step
    window.act_undo.trigger()
    assert len(window.project) == 0


def test_undo_history_click_goes_back_to_that_step(qtbot, window, stereo_scene):
    _load_points(qtbot, window, stereo_scene[0][:6])
    window.select_point("6")
    window.act_delete.trigger()  # step 1 (the keys are tested in test_gui_main_window)
    window.select_point("5")
    window.act_check.trigger()  # step 2
    history = window.history_dock.widget()
    assert history.model().rowCount() == 3  # the document's first line + two steps
    first = history.visualRect(history.model().index(0, 0)).center()
    qtbot.mouseClick(history.viewport(), Qt.MouseButton.LeftButton, pos=first)
    assert "6" in window.project and not window.project.point("5").check and not window.is_modified()
    second = history.visualRect(history.model().index(1, 0)).center()
    qtbot.mouseClick(history.viewport(), Qt.MouseButton.LeftButton, pos=second)
    assert "6" not in window.project and not window.project.point("5").check


def test_a_crashed_session_is_offered_to_the_next_window(qtbot, make_main_window, stereo_scene, monkeypatch,
                                                         tmp_path):
    first = make_main_window(persistent=True)
    _load_points(qtbot, first, stereo_scene[0][:6])
    path = tmp_path / "pair.apdesk.json"
    assert first.save_to(path)
    first.select_point("6")
    first.act_delete.trigger()
    assert "6" not in first.project
    assert first.autosaver.autosave() is not None  # the timer's work; then the process "dies":
    first.autosaver.owner.release()  # the kernel drops a dead window's lock on its autosave
    from PySide6.QtCore import QTimer

    from apdesk.qt.recovery import RecoveryDialog

    asked = []

    def restore(looks: int = 0) -> None:  # the recovery dialog (as at start): a real click on Restore
        dialog = QApplication.activeModalWidget()
        if isinstance(dialog, RecoveryDialog):
            asked.append(dialog.label.text() + " " + dialog.list.item(0).text())
            qtbot.mouseClick(dialog.restore_button, Qt.MouseButton.LeftButton)
        elif looks < 250:
            QTimer.singleShot(20, lambda: restore(looks + 1))

    second = make_main_window(persistent=True)  # a new session on the same settings
    QTimer.singleShot(0, restore)
    assert second.open_project(path)
    assert asked and "pair.apdesk.json" in asked[0] and "did not close normally" in asked[0]
    assert "5 points" in asked[0]
    assert "6" not in second.project and len(second.project) == 5 and second.is_modified()
    assert second.windowTitle().startswith("pair.apdesk.json")


def test_a_real_drop_on_a_pane_opens_the_photograph_there(qtbot, window, tmp_path):
    from PySide6.QtCore import QMimeData, QPointF, QUrl
    from PySide6.QtGui import QDragEnterEvent, QDropEvent

    path = _write_png(tmp_path / "dropped.png", 120, (80, 60))
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(path))])
    viewport = window.panes["right"].view.viewport()
    centre = QPointF(viewport.width() / 2, viewport.height() / 2)
    with warnings.catch_warnings():  # PySide6 marks the only QDragEnterEvent constructor deprecated
        warnings.simplefilter("ignore", DeprecationWarning)
        enter = QDragEnterEvent(centre.toPoint(), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                                Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(viewport, enter)
    assert enter.isAccepted()
    drop = QDropEvent(centre, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                      Qt.KeyboardModifier.NoModifier)
    with qtbot.waitSignal(window.images_ready, timeout=5000):
        QApplication.sendEvent(viewport, drop)
    assert window.project.images["right"] == path and window.panes["right"].image_size == (80, 60)
    assert window.project.images.get("left") is None  # dropped on the right pane: the right photograph


def test_dragging_the_background_pans_and_moves_no_point(qtbot, window, stereo_scene):
    _load_points(qtbot, window, stereo_scene[0][:8])
    pane = window.panes["left"]
    pane.viewbox.setRange(xRange=(100, 300), yRange=(100, 250), padding=0)
    QApplication.processEvents()
    (x0, _), (y0, _) = pane.viewbox.viewRange()
    start = pane.pixel_to_widget(150.0, 150.0).toPoint()
    assert pane.markers.hit_test(pane.viewbox.mapViewToScene(QPointF(150.0, 150.0))) is None
    end = start + QPoint(60, 30)
    qtbot.mousePress(pane.view.viewport(), Qt.MouseButton.LeftButton, pos=start)
    for k in range(1, 7):
        qtbot.mouseMove(pane.view.viewport(), start + QPoint(10 * k, 5 * k))
    qtbot.mouseRelease(pane.view.viewport(), Qt.MouseButton.LeftButton, pos=end)
    (x1, _), (y1, _) = pane.viewbox.viewRange()
    px = pane.viewbox.viewPixelSize()
    assert x1 - x0 == pytest.approx(-60 * px[0], rel=0.1) and y1 - y0 == pytest.approx(-30 * px[1], rel=0.1)
    assert window.undo_stack.count() == 0 and window.pending is None


def test_long_crosshair_follows_the_cursor(qtbot, window):
    window.panes["left"].set_image_array(np.full((480, 640), 90, np.uint8))
    window.fit_all()
    window.act_crosshair.setChecked(True)
    pane = window.panes["left"]
    pos = pane.pixel_to_widget(200.0, 120.0).toPoint()
    x, y = pane.widget_to_pixel(pos)
    _move_mouse_to(qtbot, pane, pos)
    qtbot.waitUntil(lambda: pane.crosshair_v.isVisible() and pane.crosshair_v.value() == pytest.approx(x)
                    and pane.crosshair_h.value() == pytest.approx(y), timeout=2000)
    window.act_crosshair.setChecked(False)
    assert not pane.crosshair_v.isVisible()


def test_loupe_caption_gives_the_zoom_and_the_sub_pixel_cursor(qtbot):
    from apdesk.qt.loupe import CAPTION_HEIGHT, Loupe

    loupe = Loupe(radius=5, zoom=8)
    qtbot.addWidget(loupe)
    loupe.show_at(np.full((50, 60), 40, np.uint8), 30.26, 19.71)
    assert loupe.caption() == "×8   x 30.26   y 19.71"
    rgb = _rgb(loupe)
    side = 11 * 8
    strip = rgb[side + 2:side + 2 + CAPTION_HEIGHT, 2:side]
    assert (strip.min(axis=-1) > 180).sum() > 20  # light text drawn in the strip under the patch


def test_labels_of_close_points_do_not_overlap(qtbot, window):
    from apdesk.qt.overlays import Marker

    pane = window.panes["left"]
    pane.set_image_array(np.full((480, 640), 90, np.uint8))
    pane.fit()
    # a cluster: five points within a few screen pixels of each other, one at the top edge
    xy = [(300.0, 200.0), (303.0, 201.0), (299.0, 204.0), (305.0, 198.0), (302.0, 203.0), (320.0, 0.0)]
    pane.set_markers([Marker(x, y, "tie", f"P{k}", f"P{k}") for k, (x, y) in enumerate(xy)])
    rgb = _rgb(pane.view.viewport())  # paints, placing the labels
    boxes = pane.markers._label_boxes
    assert len(boxes) == 6
    viewport = pane.view.viewport().rect()
    inside = [viewport.contains(b.toAlignedRect()) for b in boxes.values()]
    assert all(inside)
    overlapping = [(a, b) for a in boxes for b in boxes if a < b and boxes[a].intersects(boxes[b])]
    assert len(overlapping) <= 1  # four free spots per marker: at most the fifth of a tight cluster collides
    top_left, bottom_right = pane.pixel_to_widget(-0.5, -0.5), pane.pixel_to_widget(639.5, 479.5)
    on_image = [b for b in boxes.values() if b.top() > top_left.y() and b.bottom() < bottom_right.y()]
    assert len(on_image) >= 5
    for box in on_image:  # each box is drawn where it was placed (dark label background over the grey)
        r = box.toAlignedRect().adjusted(2, 2, -2, -2)
        region = rgb[r.top():r.bottom(), r.left():r.right()].astype(int)
        assert (region.max(axis=-1) < 50).mean() > 0.3  # grey 90 darkened (36; 15 where two stack)


def test_points_without_photographs_say_so_instead_of_inviting_clicks(qtbot, window, stereo_scene):
    project = Project()
    project.replace_points(stereo_scene[0])
    window.set_project(project)  # no photograph files: the panes stay empty
    _wait_solved(qtbot, window)
    text = window.banner.text()
    assert "left and right photographs are not shown" in text and "click to add" not in text
    window.panes["left"].set_image_array(np.full((480, 640), 90, np.uint8))
    assert "right photograph is not shown" in window.banner.text()
    window.panes["right"].set_image_array(np.full((480, 640), 90, np.uint8))
    assert "click to add point" in window.banner.text()


def test_ten_points_say_in_the_results_panel_that_mis_clicks_cannot_be_checked(qtbot, window, stereo_scene):
    points, _ = stereo_scene
    _load_points(qtbot, window, points[:10])
    assert window.solution
    note = window.table.source_model.check_note
    assert note.startswith("not enough redundancy to check for mis-clicks") and "(10 points" in note
    text = window.results_panel.text()
    assert f"Mis-click check: N{note[1:]}" in text and "Suspicious points" not in text
    _load_points(qtbot, window, points[:14])  # enough points: the check runs, the note goes
    assert window.solution and window.table.source_model.check_note == ""
    assert "Mis-click check" not in window.results_panel.text()


def test_fine_tune_parameters_are_undo_steps_and_the_dock_follows(qtbot, window):
    from apdesk.qt.refine_ui import ENABLED_KEY, PARAMETERS_KEY

    panel, stack, settings = window.refine_panel, window.undo_stack, window.project.settings
    assert stack.count() == 0 and not window.is_modified()
    panel.patch_box.stepUp()  # 21 -> 23 -> 25: consecutive changes of one box merge into one step
    panel.patch_box.stepUp()
    assert settings[PARAMETERS_KEY]["patch"] == 25 and stack.count() == 1
    assert stack.text(0) == "Fine-tune patch: 25" and window.is_modified()
    panel.search_box.setValue(30)  # another box: another step
    panel.threshold_box.setValue(0.85)
    panel.enabled_box.setChecked(True)  # fine-tune every new click: the operator's setting, no step
    assert stack.count() == 3 and window.act_fine_tune.isChecked() and ENABLED_KEY not in settings

    window.act_undo.trigger()  # the parameters go back; the switch stays
    assert panel.enabled_box.isChecked() and window.act_fine_tune.isChecked()
    assert panel.threshold_box.value() == pytest.approx(0.7) and settings[PARAMETERS_KEY]["threshold"] == 0.7
    window.act_undo.trigger()
    assert panel.search_box.value() == 15 and panel.patch_box.value() == 25
    window.act_undo.trigger()  # the merged step: straight back to 21, no setting left
    assert panel.patch_box.value() == 21 and PARAMETERS_KEY not in settings and not window.is_modified()

    for _ in range(3):
        window.act_redo.trigger()
    assert (panel.patch_box.value(), panel.search_box.value()) == (25, 30)
    assert panel.threshold_box.value() == pytest.approx(0.85) and panel.enabled_box.isChecked()
    assert settings[PARAMETERS_KEY] == {"patch": 25, "search": 30, "threshold": 0.85} and ENABLED_KEY not in settings

    panel.search_box.setValue(31)  # a change back to where it started leaves no step
    panel.search_box.setValue(30)
    assert stack.count() == 3 and settings[PARAMETERS_KEY]["search"] == 30
