"""Details an operator trips over: rename to a taken id, Delete's next selection, a stale line after New,
file dialogs' folder."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtWidgets import QApplication, QInputDialog, QLineEdit

from apdesk.project.model import Project

pytestmark = pytest.mark.gui


@pytest.fixture
def window(scene_window):
    return scene_window


def _type_in_rename_dialog(qtbot, texts: list[str], prompts: list[str]) -> None:
    """Answer the rename dialog(s) by typing each of ``texts`` and pressing Enter, as an operator would."""
    pending = list(texts)

    def answer():
        dialog = QApplication.activeModalWidget()
        if not isinstance(dialog, QInputDialog):
            QTimer.singleShot(20, answer)
            return
        prompts.append(dialog.labelText())
        edit = dialog.findChild(QLineEdit)
        edit.selectAll()
        qtbot.keyClicks(edit, pending.pop(0))
        qtbot.keyClick(edit, Qt.Key.Key_Return)
        if pending:
            QTimer.singleShot(20, answer)

    QTimer.singleShot(0, answer)


def test_renaming_to_a_taken_id_asks_again_and_keeps_the_text(qtbot, window):
    window.select_point("7", centre=False)
    prompts: list[str] = []
    _type_in_rename_dialog(qtbot, ["8", "north-tower"], prompts)
    window.act_rename.trigger()
    assert len(prompts) == 2
    assert "8" in prompts[1] and "New id for point 7" in prompts[1]  # why, then the question again
    assert "north-tower" in window.project and "7" not in window.project and "8" in window.project
    assert window.undo_stack.count() == 1


def test_delete_selects_the_next_point_not_a_basic_one(qtbot, window):
    ids = [p.id for p in window.project.points]
    k = ids.index("9")
    window.select_point("9", centre=False)
    window.act_delete.trigger()
    assert "9" not in window.project
    assert window.selected_id == ids[k + 1]
    window.select_point(ids[-1], centre=False)
    window.act_delete.trigger()
    assert window.selected_id == ids[-2]  # the last row: the one before it


def test_file_new_leaves_no_stale_epipolar_line(qtbot, window):
    window._on_hover("left", 200.0, 150.0)
    qtbot.waitUntil(lambda: window.panes["right"].hover_line.isVisible(), timeout=3000)
    window.set_project(Project())
    assert not window.panes["right"].hover_line.isVisible()


def test_file_dialogs_open_next_to_the_photographs_of_an_unsaved_project(qtbot, window, tmp_path):
    photos = tmp_path / "scans"
    photos.mkdir()
    project = Project()
    project.set_image("left", photos / "a.tif")
    window.set_project(project)
    assert Path(window.last_dir()) == photos
    assert Path(window.last_dir("x.csv")) == photos / "x.csv"


def test_the_id_column_grows_with_long_ids(qtbot, window):
    from apdesk.commands.points import RenamePointCommand
    from apdesk.qt.points_table import COL

    table = window.table
    long_id = "gate-north-tower-17"
    needed = table.fontMetrics().horizontalAdvance(long_id)
    assert table.columnWidth(COL["id"]) < needed  # the default width would cut it ("ga…")
    window.push_edit(RenamePointCommand, window.project, "7", long_id)
    assert table.columnWidth(COL["id"]) >= needed + 8
    project = Project()
    from apdesk.project.model import Point
    project.replace_points([Point("x" * 64, left=(1.0, 2.0), right=(3.0, 4.0))])
    window.set_project(project)
    assert table.columnWidth(COL["id"]) <= 260  # capped; the tooltip has the whole id
    source = table.source_model
    assert source.data(source.index(0, COL["id"]), Qt.ItemDataRole.ToolTipRole) == "x" * 64
