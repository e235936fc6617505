"""The workspace on a block: the overview, the pair shown, a point measured in a third photograph by real clicks,
its epipolar lines from the block's other photographs (pixel probes), save and reload, bad files."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from PySide6.QtCore import QPointF, Qt
from PySide6.QtWidgets import QApplication

from apdesk.io.project_file import load_block, save_block
from apdesk.project.block import PAIR_NEEDS_POINTS, PAIR_OK, BlockPairProject, pair_status, solve_pair
from apdesk.qt.block_view import BLOCK_LINE_COLOR

from block_scene import block_cameras, make_block, project
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui


def _rgb_array(widget) -> np.ndarray:
    image = widget.grab().toImage()
    image = image.convertToFormat(image.Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _near_colour(rgb: np.ndarray, colour, tol: float = 50.0) -> np.ndarray:
    target = np.array([colour.red(), colour.green(), colour.blue()], float)
    return np.linalg.norm(rgb.astype(float) - target, axis=-1) < tol


@pytest.fixture
def block_file(tmp_path, textured_image):
    """A 4-photograph block on disk: textured grey photographs, pairs 1-2, 2-3, 3-4; point ``t_far`` is measured
    in img1 and img2 only (its true position in img3 is known: ``block_file.truth``)."""
    block = make_block(4, directory=tmp_path)
    for k, image in enumerate(block.images):
        cv2.imwrite(str(image.path), textured_image(640, 480, seed=k + 1))
    for key in [("img1", "img2"), ("img2", "img3"), ("img3", "img4")]:
        block.add_pair(key)
    # a tie seen in img1..img3, at least 40 px from every other point of img2 and img3 (clicks must not hit them)
    chosen = None
    for p in block.points[4:]:
        if not {"img1", "img2", "img3"} <= set(p.xy):
            continue
        if all(np.hypot(*np.subtract(p.xy[i], q.xy[i])) > 40 for q in block.points if q.id != p.id
               for i in ("img2", "img3") if i in q.xy):
            chosen = p
            break
    assert chosen is not None
    truth = chosen.xy["img3"]
    block.replace_point(replace(chosen, xy={i: xy for i, xy in chosen.xy.items() if i in ("img1", "img2")}))
    path = tmp_path / "block.apdesk.json"
    save_block(block, path)
    return path, chosen.id, truth


def _settle(qtbot, win):
    """Photographs loaded, the shown pair solved, every pair the overview and the lines asked for solved."""
    qtbot.waitUntil(lambda: not win.images_loading(), timeout=10000)
    qtbot.waitUntil(lambda: not win.solving, timeout=10000)
    for _ in range(3):  # a refresh may ask for solves, their results for another refresh
        QApplication.processEvents()
        qtbot.waitUntil(lambda: not win.block_mode.solver.busy, timeout=10000)
    QApplication.processEvents()


def _open(qtbot, make_main_window, path, persistent=False):
    win = make_main_window(persistent=persistent)
    assert win.open_project(path, interactive=False)
    _settle(qtbot, win)
    win.fit_all()
    QApplication.processEvents()
    return win


def test_a_block_opens_with_its_overview_and_every_pair_solved(qtbot, make_main_window, block_file, tmp_path):
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    overview = win.block_mode.overview
    assert win.block_mode.dock.isVisible() and win.workspace.block is not None
    assert not win.block_mode.dock.visibleRegion().isEmpty()  # its tab in front of the points table
    block = win.workspace.block
    assert win.workspace.pair_key == ("img1", "img2") and "img1.png – img2.png" in win.windowTitle()
    assert overview.table.rowCount() == 3 and overview.thumbnails.count() == 4
    for row, key in enumerate(block.pair_keys):
        assert overview.table.item(row, 0).text() == f"{key[0]}.png – {key[1]}.png"
        status = pair_status(block, key, solve_pair(block, key))  # what apdesk solve prints
        assert overview.table.item(row, 1).text() == str(status.points)
        assert overview.table.item(row, 4).text() == PAIR_OK == status.state
    assert overview.thumbnails.item(0).text().startswith("L · img1.png")
    win.block_mode.dock.resize(1400, 420)
    overview.resize(1400, 400)
    overview.grab().save(str(tmp_path / "block-overview.png"))
    rgb = _rgb_array(overview.graph)
    assert _near_colour(rgb, overview.graph.palette().window().color(), 1).mean() < 1  # painted, not blank
    from apdesk.qt.block_view import STATE_COLORS
    assert _near_colour(rgb, STATE_COLORS[PAIR_OK], 40).sum() > 100  # the arcs of the ok pairs


def test_a_click_measures_the_point_in_a_third_photograph_in_one_undo_step(qtbot, make_main_window, block_file):
    path, pid, truth = block_file
    win = _open(qtbot, make_main_window, path)
    block = win.workspace.block
    win.block_mode.show_pair(("img2", "img3"))
    _settle(qtbot, win)
    win.fit_all()
    QApplication.processEvents()
    assert win.workspace.pair_key == ("img2", "img3") and win.project.point(pid).right is None
    win.select_point(pid, centre=False)
    _settle(qtbot, win)
    assert f"Click point {pid} in the right image (img3.png)" in win.banner.text()
    assert "violet line" in win.banner.text()  # the line from img1 (img2's own is the pair's)
    steps = win.undo_stack.count()
    landed = _click(qtbot, win, "right", truth)
    assert win.undo_stack.count() == steps + 1
    assert block.point(pid).xy["img3"] == pytest.approx(landed, abs=5e-4)
    assert np.hypot(*np.subtract(landed, truth)) <= win.panes["right"].viewbox.viewPixelSize()[0] + 1e-9
    assert set(block.point(pid).xy) == {"img1", "img2", "img3"} and win.workspace.pending is None
    win.undo_stack.undo()
    assert set(block.point(pid).xy) == {"img1", "img2"}
    win.undo_stack.redo()
    assert block.point(pid).xy["img3"] == pytest.approx(landed, abs=5e-4)
    # saved, the block holds it; reloaded, it is there
    assert win.is_modified() and win.save_to(path)
    again = load_block(path)
    assert again.point(pid).xy["img3"] == pytest.approx(landed, abs=5e-4)
    assert json.loads(path.read_text())["version"] == 2


def test_a_point_is_shown_with_its_lines_from_the_other_photographs(qtbot, make_main_window, block_file, tmp_path):
    path, pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    win.block_mode.show_pair(("img3", "img4"))  # pid is measured in img1 and img2: in neither pane
    _settle(qtbot, win)
    assert pid not in win.project
    # a point of img1, img2 and img3: in img3 (left pane) its lines from img1 and img2 pass through its marker
    block = win.workspace.block
    shown = next(p.id for p in block if {"img1", "img2", "img3"} <= set(p.xy) and "img4" in p.xy)
    win.fit_all()
    win.select_point(shown, centre=False)
    _settle(qtbot, win)
    qtbot.waitUntil(lambda: win.block_mode.lines["left"].isVisible(), timeout=3000)
    QApplication.processEvents()
    lines = win.workspace.block_lines(shown, "left")
    assert [source for source, _ in lines] == ["img1", "img2"]
    marker = block.point(shown).xy["img3"]
    for _source, (a, b, c) in lines:
        assert abs(a * marker[0] + b * marker[1] + c) < 1e-3  # exact data: through the measured point
    pane = win.panes["left"]
    pane.view.viewport().grab().save(str(tmp_path / "block-lines.png"))
    rgb = _rgb_array(pane.view.viewport())
    mask = _near_colour(rgb, BLOCK_LINE_COLOR, 45)
    markers = [pane.pixel_to_widget(*p.left) for p in win.project if p.left is not None]
    for _source, (a, b, c) in lines:
        checked = 0
        for t in np.linspace(-700, 700, 141):
            x, y = marker[0] - b * t, marker[1] + a * t  # along the line
            if not (0 <= x <= 639 and 0 <= y <= 479):
                continue
            w = pane.pixel_to_widget(x, y)
            if any(abs(w.x() - m.x()) < 70 and abs(w.y() - m.y()) < 22 for m in markers):
                continue  # markers and their labels (placed on any side) cover the line there
            u, v = int(round(w.x() - 0.5)), int(round(w.y() - 0.5))
            assert mask[max(v - 2, 0):v + 3, max(u - 2, 0):u + 3].any(), f"no violet pixel near ({x:.0f}, {y:.0f})"
            checked += 1
        assert checked >= 4
    # and no violet anywhere far from the two lines
    ys, xs = np.nonzero(mask)
    scale = pane.viewbox.viewPixelSize()[0]
    for u, v in list(zip(xs, ys))[::5]:
        x, y = pane.widget_to_pixel(QPointF(u + 0.5, v + 0.5))
        assert min(abs(a * x + b * y + c) for _s, (a, b, c) in lines) <= 2.5 * scale
    # the other pane (img4) shows the lines from img1 and img2 too (img3's is the pair's own orange one)
    assert [source for source, _ in win.workspace.block_lines(shown, "right")] == ["img1", "img2"]
    assert win.block_mode.lines["right"].isVisible()
    win.select_point(None)
    QApplication.processEvents()
    assert not win.block_mode.lines["left"].isVisible()


def test_the_overview_tells_a_pair_that_needs_points_and_shows_it_on_a_click(qtbot, make_main_window, block_file):
    path, _pid, _truth = block_file
    block = load_block(path)
    block.set_measurement("b0", "img4", None)
    save_block(block, path)
    win = _open(qtbot, make_main_window, path)
    overview = win.block_mode.overview
    assert overview.table.item(2, 4).text().startswith(PAIR_NEEDS_POINTS)
    assert "needs points" in overview.summary.text()
    # a real click on the arc of img3 – img4 in the graph shows that pair
    graph = overview.graph
    win.block_mode.dock.resize(1200, 400)
    overview.resize(1200, 380)
    QApplication.processEvents()
    nodes = graph.node_positions()
    mid = graph.arc_path(("img3", "img4"), nodes).pointAtPercent(0.5)
    thumbnails = overview.thumbnails
    item = thumbnails.item(2)  # a double-click on img3 shows its first pair, img2 – img3
    where = thumbnails.visualItemRect(item).center()
    qtbot.mouseClick(thumbnails.viewport(), Qt.MouseButton.LeftButton, pos=where)  # a double-click is press, ...
    qtbot.mouseDClick(thumbnails.viewport(), Qt.MouseButton.LeftButton, pos=where)
    assert win.workspace.pair_key == ("img2", "img3")
    QApplication.processEvents()
    mid = graph.arc_path(("img3", "img4"), graph.node_positions()).pointAtPercent(0.5)
    qtbot.mouseClick(graph, Qt.MouseButton.LeftButton, pos=mid.toPoint())
    assert win.workspace.pair_key == ("img3", "img4")
    # the basic point G0 is measured in img3 only: the banner asks for it in img4, a click measures it there
    _settle(qtbot, win)
    win.fit_all()
    QApplication.processEvents()
    assert "G0" in win.banner.text() and "right" in win.banner.text()
    true_xy = tuple(project(block_cameras(4)[3], np.array([[-0.4, -1.6, 9.0]]))[0])
    landed = _click(qtbot, win, "right", true_xy)
    assert win.workspace.block.point("b0").xy["img4"] == pytest.approx(landed, abs=5e-4)
    qtbot.waitUntil(lambda: overview.table.item(2, 4).text() == PAIR_OK, timeout=5000)


def test_pairs_are_added_and_removed_in_the_overview_and_saved(qtbot, make_main_window, block_file):
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    overview = win.block_mode.overview
    overview.left_box.setCurrentIndex(overview.left_box.findData("img1"))
    overview.right_box.setCurrentIndex(overview.right_box.findData("img4"))
    qtbot.mouseClick(overview.show_images_button, Qt.MouseButton.LeftButton)
    assert win.workspace.pair_key == ("img1", "img4") and isinstance(win.project, BlockPairProject)
    assert overview.table.rowCount() == 3
    qtbot.mouseClick(overview.add_button, Qt.MouseButton.LeftButton)
    assert win.workspace.block.pair_keys[-1] == ("img1", "img4") and overview.table.rowCount() == 4
    overview.table.selectRow(0)
    qtbot.mouseClick(overview.remove_button, Qt.MouseButton.LeftButton)
    assert win.workspace.block.pair_keys == [("img2", "img3"), ("img3", "img4"), ("img1", "img4")]
    assert win.is_modified() and win.save_to(path)
    assert load_block(path).pair_keys == [("img2", "img3"), ("img3", "img4"), ("img1", "img4")]


def test_a_bad_block_file_is_refused_with_its_reason_and_the_open_work_stays(qtbot, make_main_window, block_file,
                                                                              tmp_path):
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    block = win.workspace.block
    bad = tmp_path / "bad.apdesk.json"
    data = json.loads(path.read_text())
    data["points"][0]["xy"]["img9"] = [1, 2]
    bad.write_text(json.dumps(data))
    before = bad.read_bytes()
    assert not win.open_project(bad, interactive=False)
    assert "img9" in win.statusBar().currentMessage() and "points[0]" in win.statusBar().currentMessage()
    assert win.workspace.block is block and bad.read_bytes() == before


def test_leaving_a_block_for_a_pair_project_ends_the_block_mode(qtbot, make_main_window, block_file):
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    root = Path(__file__).resolve().parents[1]
    assert win.open_project(root / "resources" / "paper" / "paper.apdesk.json", interactive=False)
    assert win.workspace.block is None and not win.block_mode.dock.isVisible()
    assert "paper.apdesk.json" in win.windowTitle()


def test_a_modified_block_is_autosaved_whole_and_stays_modified_across_pairs(qtbot, make_main_window, block_file):
    from apdesk.io.project_file import load_document
    from apdesk.project.block import Block

    path, pid, truth = block_file
    win = _open(qtbot, make_main_window, path, persistent=True)
    win.block_mode.show_pair(("img2", "img3"))
    _settle(qtbot, win)
    win.fit_all()
    win.select_point(pid, centre=False)
    _settle(qtbot, win)
    landed = _click(qtbot, win, "right", truth)
    win.block_mode.show_pair(("img3", "img4"))  # another pair: a new undo history, the block still modified
    assert win.undo_stack.count() == 0 and win.is_modified() and win.isWindowModified()
    target = win.autosaver.autosave()
    recovered = load_document(target)
    assert isinstance(recovered, Block) and recovered.point(pid).xy["img3"] == pytest.approx(landed, abs=5e-4)
    assert recovered.pair_keys == win.workspace.block.pair_keys
    assert win.workspace.block.path == path.resolve() and load_block(path).point(pid).xy.keys() == {"img1", "img2"}


def test_a_block_opened_before_the_window_shows_has_its_tab_in_front(qtbot, isolated_settings, block_file):
    from apdesk.qt.main_window import MainWindow

    path, _pid, _truth = block_file
    win = MainWindow(settings=isolated_settings, persistent=False)  # as apdesk BLOCK --screenshot does
    qtbot.addWidget(win)
    win.resize(1400, 900)
    assert win.open_project(path, interactive=False)
    win.show()
    qtbot.waitExposed(win)
    qtbot.waitUntil(lambda: not win.block_mode.dock.visibleRegion().isEmpty(), timeout=3000)
    assert win.points_dock.visibleRegion().isEmpty()


def test_pair_list_edits_are_undo_steps_that_restore_the_pairs_in_their_places(qtbot, make_main_window, block_file):
    """Add pair, Remove pair and Propose pairs by their buttons: each one undo step (Edit ▸ Undo / Redo); a removed
    pair comes back in its place with its own basic points; undoing all of them leaves the block unmodified."""
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    overview, stack, block = win.block_mode.overview, win.undo_stack, win.workspace.block
    original = list(block.pairs)
    start = stack.count()
    overview.left_box.setCurrentIndex(overview.left_box.findData("img1"))
    overview.right_box.setCurrentIndex(overview.right_box.findData("img4"))
    qtbot.mouseClick(overview.show_images_button, Qt.MouseButton.LeftButton)
    assert not win.is_modified() and stack.count() == start
    qtbot.mouseClick(overview.add_button, Qt.MouseButton.LeftButton)
    assert block.pair_keys == [p.key for p in original] + [("img1", "img4")] and win.is_modified()
    qtbot.mouseClick(overview.add_button, Qt.MouseButton.LeftButton)  # there already: no step
    assert stack.count() == start + 1
    overview.table.selectRow(0)
    qtbot.mouseClick(overview.remove_button, Qt.MouseButton.LeftButton)
    qtbot.mouseClick(overview.propose_button, Qt.MouseButton.LeftButton)
    proposed = block.pair_keys[3:]
    assert stack.count() == start + 2 + bool(proposed)
    assert block.pair_keys[:3] == [original[1].key, original[2].key, ("img1", "img4")]
    for _ in range(stack.count() - start):
        assert win.act_undo.isEnabled()
        win.act_undo.trigger()  # Edit ▸ Undo
        QApplication.processEvents()
    assert block.pairs == original  # the removed pair back at index 0, basic points and settings included
    assert not win.is_modified()
    qtbot.waitUntil(lambda: overview.table.rowCount() == len(original), timeout=5000)
    stack.redo()
    stack.redo()
    assert block.pair_keys == [original[1].key, original[2].key, ("img1", "img4")]
    assert win.is_modified()


def test_pair_list_edits_stay_undo_steps_after_another_pair_is_shown(qtbot, make_main_window, block_file):
    """Add pair, then Remove pair, then another pair shown in the panes (its own point history starts): Edit ▸ Undo
    still undoes both pair-list edits, in reverse order, the removed pair back in its place; point edits of the
    pair shown before are not carried over."""
    path, _pid, _truth = block_file
    win = _open(qtbot, make_main_window, path)
    overview, stack, block = win.block_mode.overview, win.undo_stack, win.workspace.block
    original = list(block.pairs)
    overview.left_box.setCurrentIndex(overview.left_box.findData("img1"))
    overview.right_box.setCurrentIndex(overview.right_box.findData("img4"))
    qtbot.mouseClick(overview.show_images_button, Qt.MouseButton.LeftButton)
    qtbot.mouseClick(overview.add_button, Qt.MouseButton.LeftButton)
    overview.table.selectRow(0)
    qtbot.mouseClick(overview.remove_button, Qt.MouseButton.LeftButton)
    assert block.pair_keys == [original[1].key, original[2].key, ("img1", "img4")]
    win.block_mode.show_pair(original[1].key)  # another pair in the panes
    assert win.workspace.pair_key == original[1].key
    assert stack.count() == 2 and win.act_undo.isEnabled()
    win.act_undo.trigger()
    assert block.pair_keys == [p.key for p in original] + [("img1", "img4")]
    win.act_undo.trigger()
    assert block.pairs == original and not win.act_undo.isEnabled()
    win.act_redo.trigger()
    assert block.pair_keys == [p.key for p in original] + [("img1", "img4")]
    assert win.is_modified()
