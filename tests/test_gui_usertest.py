"""Defects found by driving the workspace as an operator would (user test), each with its fix's check."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QMessageBox

from apdesk.project.model import Project

pytestmark = pytest.mark.gui


def _window_with_points(make_main_window, stereo_scene):
    win = make_main_window(persistent=True)
    project = Project()
    project.replace_points(stereo_scene[0][:6])
    win.set_project(project)
    win.mark_dirty()
    return win


def test_file_new_asks_to_save_then_starts_an_empty_untitled_project(qtbot, make_main_window, stereo_scene,
                                                                      monkeypatch):
    win = _window_with_points(make_main_window, stereo_scene)
    assert win.act_new in win.menuBar().actions()[0].menu().actions()
    assert win.act_new.shortcut() == QKeySequence(QKeySequence.StandardKey.New)
    asked = []

    def answer(button):
        def ask(*args, **kwargs):
            asked.append(args[1])
            return button
        return ask

    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.question", answer(QMessageBox.StandardButton.Cancel))
    win.act_new.trigger()
    assert asked == ["Unsaved changes"] and len(win.project) == 6  # Cancel keeps the work
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.question", answer(QMessageBox.StandardButton.Discard))
    win.act_new.trigger()
    assert len(win.project) == 0 and win.project.path is None and not win.is_modified()
    assert win.undo_stack.count() == 0
    assert "G0" in win.banner.text() or "Open the left and right" in win.banner.text()


def test_a_photograph_that_cannot_be_loaded_is_explained_readably_in_its_pane(qtbot, make_main_window, tmp_path):
    win = make_main_window(persistent=False)
    pane = win.panes["right"]
    missing = tmp_path / "moved_away" / "002.jpg"
    with qtbot.waitSignal(pane.image_loaded, timeout=5000):
        pane.load_file(missing)
    text = pane.placeholder.text()
    assert pane.pyramid is None and text.startswith("Could not load the right photograph")
    assert text.count("002.jpg") == 1  # the name once (it was "002.jpg: /…/002.jpg: no such image file")
    assert str(missing.parent) in text and "drop another file" in text
    assert pane.placeholder.wordWrap()  # a long reason wraps inside a narrow pane instead of being cut off
    assert pane.load_error is not None and "002.jpg" in pane.load_error


def test_a_truncated_jpeg_leaves_the_pane_empty_with_the_reason(qtbot, make_main_window, tmp_path):
    import cv2

    win = make_main_window(persistent=False)
    pane = win.panes["left"]
    ok, buf = cv2.imencode(".jpg", np.random.default_rng(1).integers(0, 255, (200, 300), np.uint8))
    bad = tmp_path / "truncated.jpg"
    bad.write_bytes(buf.tobytes()[: len(buf) // 3])
    with qtbot.waitSignal(pane.image_loaded, timeout=5000):
        pane.load_file(bad)
    assert pane.pyramid is None and "truncated" in pane.placeholder.text()
    assert pane.placeholder.text().count("truncated.jpg") == 1


def test_the_banner_says_solving_while_a_worker_solve_replaces_the_figures(qtbot, make_main_window, stereo_scene,
                                                                           monkeypatch):
    monkeypatch.setattr("apdesk.qt.solve_runner.SOLVE_IN_GUI_MS", -1.0)  # every solve goes to the worker
    win = make_main_window(persistent=False)
    project = Project()
    project.replace_points(stereo_scene[0][:12])
    win.set_project(project)
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    win.resolve()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert win.banner.text().strip().startswith("Solved from 12 points")
    x, y = stereo_scene[0][11].left
    win.project.move_point("12", "left", (x, y + 30.0))  # an edit: the shown figures are now stale
    assert win.solving and win.banner.text().strip().startswith("Solving… — Solved from 12 points")
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert not win.banner.text().strip().startswith("Solving")


def test_the_pane_message_stays_centred_in_the_pane_after_resizes(qtbot, make_main_window):
    win = make_main_window(persistent=False)  # 1400 x 900 with docks: the panes are narrower than at creation
    for side, pane in win.panes.items():
        assert pane.placeholder.isVisible()
        assert pane.placeholder.geometry() == pane.view.viewport().rect(), side  # was stuck at 640 x 478
    win.resize(1000, 700)
    qtbot.waitUntil(lambda: win.panes["left"].view.viewport().width() < 400, timeout=3000)
    for pane in win.panes.values():
        assert pane.placeholder.geometry() == pane.view.viewport().rect()


@pytest.mark.parametrize("content", [b"", b"not an image at all\n" * 50, "huge"])
def test_an_unopenable_file_dropped_on_a_pane_keeps_the_shown_photograph(qtbot, make_main_window, tmp_path,
                                                                         content):
    import struct
    import zlib

    import cv2

    win = make_main_window(persistent=False)
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), np.full((60, 80), 128, np.uint8))
    win.set_image("right", good)
    qtbot.waitUntil(lambda: not win.images_loading(), timeout=5000)
    assert win.panes["right"].image_size == (80, 60)
    bad = tmp_path / "bad.png"
    if content == "huge":  # a valid header claiming 40000 x 40000 pixels
        chunk = lambda t, d: struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))  # noqa: E731
        content = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 40000, 40000, 8, 0, 0, 0, 0))
                   + chunk(b"IEND", b""))
    bad.write_bytes(content)
    steps = win.undo_stack.count()
    win.on_files_dropped_on_pane("right", [str(bad)])
    qtbot.waitUntil(lambda: not win.images_loading(), timeout=5000)
    assert win.project.images["right"] == good and win.panes["right"].image_size == (80, 60)
    assert win.undo_stack.count() == steps  # nothing to undo: nothing changed
    assert "bad.png not opened as the right photograph" in win._message
    assert str(tmp_path) not in win._message.split(": ", 1)[1]  # the reason, without the path again


def test_clicked_dragged_and_nudged_positions_are_stored_to_a_thousandth_of_a_pixel(qtbot, make_main_window,
                                                                                    tmp_path):
    from apdesk.io.points_csv import read_points_csv, write_points_csv

    win = make_main_window(persistent=False)
    left, right = win.panes["left"], win.panes["right"]
    left.clicked.emit("left", 17.060000000000002, 40.123456)
    right.clicked.emit("right", 20.0004999, 41.9999996)
    assert len(win.project) == 1
    p = win.project.points[0]
    assert p.left == (17.06, 40.123) and p.right == (20.0, 42.0)
    for _ in range(7):  # 0.1 px steps accumulate float noise unless rounded each time
        right.nudge.emit("right", 0.1, 0.0)
    assert win.project.point(p.id).right == (20.7, 42.0)
    left.point_dragged.emit("left", p.id, 30.33333333, 50.66666666, True)
    assert win.project.point(p.id).left == (30.333, 50.667)
    path = tmp_path / "points.csv"
    write_points_csv(path, win.project.points)
    text = path.read_text()
    assert "30.333,50.667" in text and "20.7,42" in text and "0000000" not in text
    assert read_points_csv(path)[0].right == (20.7, 42.0)


def _solve_csv(qtbot, win, path, n=None):
    from apdesk.io.points_csv import read_points_csv

    project = Project()
    project.replace_points(read_points_csv(path)[:n])
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((768, 1024), 90, np.uint8))
    win.resolve()
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    return win.banner.text().strip()


def test_misclick_flags_on_the_user_test_sets(qtbot, make_main_window):
    from pathlib import Path

    from apdesk.core.misclick import NOT_ENOUGH_REDUNDANCY

    fixtures = Path(__file__).parent / "fixtures" / "usertest"
    win = make_main_window(persistent=False)
    # Correct 12 points: M52 and M200 were accused (5.2 / 3.35 px); now nobody.
    banner = _solve_csv(qtbot, win, fixtures / "m12.csv")
    assert banner.startswith("Solved from 12 points") and "suspicious" not in banner
    assert win.suspicious_points() == []
    # M200 mis-clicked by 8 px: it alone is named (G0 = M17 and M52 were, M200 was not).
    banner = _solve_csv(qtbot, win, fixtures / "m14_mis.csv")
    assert [pid for pid, _ in win.suspicious_points()] == ["M200"]
    assert "suspicious: M200 (" in banner
    # 11 points: no check at all, and the banner says so instead of accusing anyone.
    banner = _solve_csv(qtbot, win, fixtures / "m12_mis.csv", n=11)
    assert win.suspicious_points() == [] and NOT_ENOUGH_REDUNDANCY in banner
    assert win.table.source_model.check_note.startswith(NOT_ENOUGH_REDUNDANCY)


def test_rename_refusals_are_explained(qtbot, make_main_window, stereo_scene, monkeypatch):
    win = _window_with_points(make_main_window, stereo_scene)  # "1".."4" are G0..G3, "5", "6" tie points
    answers = []
    # the dialog asks again after a refusal (the reason in its label): then the operator cancels
    monkeypatch.setattr("apdesk.qt.main_window.QInputDialog.getText",
                        lambda *a, **k: (answers.pop(0), True) if answers else ("", False))
    for new, words in (("   ", "empty or only spaces"), ("G1", "basic point G1 (point '2')"),
                       ("z" * 65, "at most 64 characters")):
        win.select_point("5")
        answers.append(new)
        win.act_rename.trigger()
        assert "5" in win.project and words in win._message, (new, win._message)
    win.select_point("5")
    answers.append(" Kirche ")
    win.act_rename.trigger()
    assert "Kirche" in win.project and win.selected_id == "Kirche"


def test_application_names_its_desktop_file_and_uses_the_icon_when_present(qapp, tmp_path):
    from apdesk.qt.app import ICON_PATH, apply_icon, make_application

    app = make_application()
    assert app.desktopFileName() == "apdesk"
    if ICON_PATH.is_file():  # a source checkout
        assert not app.windowIcon().isNull() and not app.windowIcon().pixmap(32, 32).isNull()
    # A wheel install has no packaging/ folder; a broken file is no icon either: no failure.
    assert apply_icon(app, tmp_path / "missing.svg") is False
    (tmp_path / "broken.svg").write_text("not an svg")
    assert apply_icon(app, tmp_path / "broken.svg") is False
