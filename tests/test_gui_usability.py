"""Defects of the new-user test: the bundled demo is never written, readable refusals, clicks, shortcuts."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from apdesk.commands.points import MovePointCommand
from apdesk.demo.resources import RESOURCES_ENV, resources_dir

pytestmark = pytest.mark.gui


def _tree_bytes(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def bundled_copy(tmp_path, monkeypatch):
    """A copy of the demo data that apdesk takes for its installed resources (``APDESK_RESOURCES``)."""
    folder = tmp_path / "share" / "apdesk-resources"
    shutil.copytree(resources_dir(), folder)
    monkeypatch.setenv(RESOURCES_ENV, str(folder))
    assert resources_dir() == folder
    return folder


def test_save_of_the_bundled_demo_asks_where_and_never_writes_the_bundled_data(qtbot, make_main_window,
                                                                            bundled_copy, tmp_path, monkeypatch):
    before = _tree_bytes(bundled_copy)
    win = make_main_window(persistent=True)
    assert win.open_project(bundled_copy / "demo.apdesk.json", interactive=False)
    point = win.project.points[4]
    old_xy = point.xy("left")
    win.push_edit(MovePointCommand, win.project, point.id, "left", (old_xy[0] + 15.0, old_xy[1]))
    assert win.is_modified()
    assert win.autosaver.autosave() is not None  # the recovery copy goes elsewhere

    asked = []
    target = tmp_path / "mine" / "my demo.apdesk.json"
    target.parent.mkdir()

    def save_dialog(parent, caption, default, *args, **kwargs):
        asked.append(Path(default))
        return str(target), ""

    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName", save_dialog)
    assert win.save()
    assert _tree_bytes(bundled_copy) == before  # byte-identical: project, photographs, everything
    assert len(asked) == 1 and bundled_copy not in asked[0].parents  # Save acted as Save As, outside the bundle
    assert asked[0].name.endswith(".apdesk.json")
    assert win.project.path == target.resolve() and not win.is_modified()

    from apdesk.io.project_file import load_project
    saved = load_project(target)
    assert saved.point(point.id).xy("left") == (old_xy[0] + 15.0, old_xy[1])
    assert saved.images["left"] == (bundled_copy / "merton" / "001.jpg").resolve()  # photos still found

    # a second Ctrl+S saves to the user's file without asking again
    win.push_edit(MovePointCommand, win.project, point.id, "left", old_xy)
    assert win.save() and len(asked) == 1 and _tree_bytes(bundled_copy) == before


def test_save_as_into_the_bundled_folder_is_refused_with_a_reason(qtbot, make_main_window, bundled_copy,
                                                                 monkeypatch):
    before = _tree_bytes(bundled_copy)
    win = make_main_window(persistent=False)
    assert win.open_project(bundled_copy / "demo.apdesk.json", interactive=False)
    win.push_edit(MovePointCommand, win.project, win.project.points[4].id, "left", (100.0, 100.0))
    warned, answers, asked = [], [str(bundled_copy / "demo.apdesk.json"), ""], []

    def dialog(parent, caption, default, *args, **kwargs):
        asked.append(Path(default))
        return answers.pop(0), ""

    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName", dialog)
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.warning", lambda *a, **k: warned.append(a[2]))
    assert not win.save_as()  # refused, then the dialog opens again outside the bundle: cancelled there
    assert _tree_bytes(bundled_copy) == before and win.is_modified()
    assert warned and "bundled" in warned[0]
    assert len(asked) == 2 and all(bundled_copy not in a.parents for a in asked)


# ---- 2. a refused export says why once, readably, and where to look ----------------------------------------------
def _noisy_merton(tmp_path: Path) -> Path:
    """The Merton pair with 2 px of seeded noise on every tie point's right row: solved, no point stands out."""
    import numpy as np

    from apdesk.demo.resources import merton_project_path
    from apdesk.io.project_file import load_project, save_project

    project = load_project(merton_project_path())
    rng = np.random.default_rng(0)
    for p in project.points:
        if p.is_paired and not p.role:
            project.move_point(p.id, "right", (p.right[0], p.right[1] + rng.normal(0.0, 2.0)))
    path = tmp_path / "noisy" / "merton.apdesk.json"
    path.parent.mkdir()
    save_project(project, path)
    return path


def _largest_vertical_parallax(path: Path, count: int = 3) -> list[tuple[str, float]]:
    """The points with the largest vertical parallax in the normal case, computed without a limit."""
    from apdesk.export.normal_case_pair import normal_case_pair_from_solution
    from apdesk.export.pipeline import ExportInputs, solve_inputs
    from apdesk.io.images import image_size
    from apdesk.io.project_file import load_project
    from apdesk.project.diagnostics import misclick_check_of_points

    inputs = ExportInputs.from_project(load_project(path))
    solution = solve_inputs(inputs)
    assert solution and not misclick_check_of_points(inputs.points, solution).suspicious  # no culprit named
    pair = normal_case_pair_from_solution(solution, inputs.points, image_size(inputs.left_image),
                                          image_size(inputs.right_image), max_vertical_parallax=1e9)
    assert pair and pair.vertical_parallax_px["rms"] > 1.0  # the default limit refuses it
    rows = sorted(((p["id"], abs(p["left"][1] - p["right"][1])) for p in pair.points), key=lambda r: -r[1])
    return rows[:count]


def _names_the_largest(message: str, largest: list[tuple[str, float]]) -> None:
    assert "largest vertical parallax" in message
    positions = [message.index(f"{pid} {value:.2f} px") for pid, value in largest]
    assert positions == sorted(positions)  # worst first


def test_cli_refusal_without_a_suspicious_point_names_the_largest_vertical_parallaxes(capsys, tmp_path):
    import json

    from apdesk.cli import main

    path = _noisy_merton(tmp_path)
    largest = _largest_vertical_parallax(path)
    rc = main(["export", str(path), "--out", str(tmp_path / "out"), "--homographies-only", "--json"])
    err = json.loads(capsys.readouterr().out)["error"]
    assert rc == 2 and err["code"] == "vertical_parallax"
    message = err["message"]
    assert message.lower().count("no normal-case export") == 1 and "no export" not in message.lower()
    _names_the_largest(message, largest)
    rc = main(["export", str(path), "--out", str(tmp_path / "out"), "--homographies-only"])
    assert rc == 2 and message in capsys.readouterr().err  # the plain CLI line says the same


def test_dialog_refusal_has_a_readable_title_and_says_no_export_once(qtbot, make_main_window, tmp_path, capsys,
                                                                    monkeypatch):
    import json

    from apdesk.cli import main
    from apdesk.qt.app import wait_until_ready

    monkeypatch.setattr("apdesk.qt.export_dialog.documents_dir", lambda: tmp_path / "Documents")
    path = _noisy_merton(tmp_path)
    largest = _largest_vertical_parallax(path)
    main(["export", str(path), "--out", str(tmp_path / "out"), "--homographies-only", "--json"])
    cli_message = json.loads(capsys.readouterr().out)["error"]["message"]

    win = make_main_window(persistent=False)
    assert win.open_project(path, interactive=False) and wait_until_ready(win, 30)
    win.act_export_normal.trigger()
    dialog = win._export_dialog
    qtbot.waitUntil(lambda: dialog.status.isVisible() and bool(dialog.status.text()), timeout=20000)
    text = dialog.status.text()
    assert not dialog.export_button.isEnabled()
    assert text.lower().count("no export") + text.lower().count("no normal-case export") == 1
    assert text.lower().rstrip(".") == cli_message.lower().rstrip(".")  # the CLI's words
    _names_the_largest(text, largest)
    header = dialog.view.info.text()
    assert "vertical_parallax" not in header and "_" not in header and "Vertical parallax" in header
    dialog.close()


# ---- 3. a click outside the photograph measures nothing ------------------------------------------------------------
def test_a_real_click_outside_the_photograph_measures_nothing_and_says_so(qtbot, make_main_window):
    import numpy as np
    from PySide6.QtCore import Qt

    from apdesk.project.model import Project

    win = make_main_window(persistent=False)
    win.set_project(Project())
    pane = win.panes["left"]
    width, height = 640, 480
    pane.set_image_array(np.full((height, width), 90, np.uint8))
    win.fit_all()
    pane.viewbox.scaleBy((2.0, 2.0))  # zoomed out: the dark margin shows on every side
    qtbot.wait(50)
    viewport = pane.view.viewport()
    for xy in [(width / 2, -20.0), (-20.0, height / 2), (width + 15.0, height / 2), (width / 2, height + 0.0)]:
        pos = pane.pixel_to_widget(*xy).toPoint()
        assert viewport.rect().contains(pos)
        x, y = pane.widget_to_pixel(pos)
        assert not (-0.5 <= x <= width - 0.5 and -0.5 <= y <= height - 0.5)  # really off the photograph
        qtbot.mouseClick(viewport, Qt.MouseButton.LeftButton, pos=pos)
        assert win.pending is None and len(win.project) == 0 and win.undo_stack.count() == 0
        message = win.statusBar().currentMessage()
        assert "outside the left photograph" in message and "nothing measured" in message
    # a click on the photograph still measures (the first basic point, half-made)
    pos = pane.pixel_to_widget(width / 2, height / 2).toPoint()
    qtbot.mouseClick(viewport, Qt.MouseButton.LeftButton, pos=pos)
    assert win.pending is not None and win.pending.side == "left"


# ---- 4. the banner's Ctrl+K and the usual Redo keys work wherever the focus is -------------------------------------
def test_ctrl_k_and_redo_keys_work_with_the_points_table_focused(qtbot, make_main_window, stereo_scene):
    from PySide6.QtCore import Qt

    from apdesk.project.model import Project

    win = make_main_window(persistent=False)
    project = Project()
    project.replace_points(stereo_scene[0][:8])
    win.set_project(project)
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    win.activateWindow()
    win.select_point("7", centre=False)
    table = win.table
    table.setFocus()
    qtbot.waitUntil(table.hasFocus, timeout=2000)
    ctrl = Qt.KeyboardModifier.ControlModifier
    qtbot.keyClick(table, Qt.Key.Key_K, ctrl)
    assert win.project.point("7").check  # the banner's "make it a check point (Ctrl+K)"
    assert table.hasFocus()
    qtbot.keyClick(table, Qt.Key.Key_Z, ctrl)
    assert not win.project.point("7").check
    qtbot.keyClick(table, Qt.Key.Key_Y, ctrl)  # Ctrl+Y redoes ...
    assert win.project.point("7").check
    qtbot.keyClick(table, Qt.Key.Key_Z, ctrl)
    qtbot.keyClick(table, Qt.Key.Key_Z, ctrl | Qt.KeyboardModifier.ShiftModifier)  # ... as Ctrl+Shift+Z does
    assert win.project.point("7").check
    # the one-key shortcuts stay the panes' own: Delete in the table deletes through the table, F2 edits there
    assert win.act_delete.shortcutContext() == Qt.ShortcutContext.WidgetWithChildrenShortcut
    assert win.act_check.shortcutContext() == Qt.ShortcutContext.WindowShortcut


# ---- 5. a long banner is shown whole on two lines, at the banner's constant height ---------------------------------
def test_a_long_banner_wraps_to_two_lines_and_keeps_its_height(qtbot, make_main_window, stereo_scene):
    import numpy as np
    from PySide6.QtWidgets import QApplication

    from apdesk.core.misclick import NOT_ENOUGH_REDUNDANCY
    from apdesk.project.model import Project

    win = make_main_window(persistent=False)
    win.resize(1100, 800)
    project = Project()
    project.replace_points(stereo_scene[0][:8])  # solved, but too few points for the mis-click check
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    QApplication.processEvents()
    banner = win.banner
    text = banner.text()
    assert NOT_ENOUGH_REDUNDANCY in text and "(next: " in text
    qtbot.waitUntil(lambda: len(banner.shown_lines()) == 2, timeout=3000)  # re-wrapped once the resize settled
    height, pane_top = banner.height(), win.panes["left"].mapTo(win, win.panes["left"].rect().topLeft()).y()
    shown = banner.shown_lines()
    assert len(shown) == 2 and " ".join(line.strip() for line in shown) == text.strip()  # every word shown
    assert all(banner.fontMetrics().horizontalAdvance(line) <= banner.contentsRect().width() for line in shown)
    assert 2 * banner.fontMetrics().lineSpacing() <= banner.contentsRect().height()  # both lines fit in height
    banner.setText("  Click basic point G0 in the left image")
    QApplication.processEvents()
    assert banner.shown_lines() == ["  Click basic point G0 in the left image"]
    assert banner.height() == height  # the panes below do not move when the text changes
    assert win.panes["left"].mapTo(win, win.panes["left"].rect().topLeft()).y() == pane_top
