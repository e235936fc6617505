"""Qt's own file dialog opens at a size that shows its columns whole, centred on the window, on the screen.

The new-user run: every file dialog (Open project, Save as, New block from photographs, Export report…) opened at
Qt's 632 × 412 and its Date Modified column read "17 12 2…6 02:29". Each dialog is opened by its real action; a
timer reads the shown dialog and cancels it.
"""

from __future__ import annotations

import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QFileDialog, QTreeView

pytestmark = pytest.mark.gui


def _read_and_cancel(qtbot, open_it) -> dict:
    seen: dict = {}

    def look(tries: int = 0) -> None:
        dialog = QApplication.activeModalWidget()
        if not isinstance(dialog, QFileDialog):
            if tries < 250:
                QTimer.singleShot(20, lambda: look(tries + 1))
            return
        view = dialog.findChild(QTreeView, "treeView")
        model, root = view.model(), view.rootIndex()
        qtbot.waitUntil(lambda: model.rowCount(root) > 0, timeout=5000)  # the folder is listed (in a thread)
        qtbot.wait(100)
        header, metrics = view.header(), view.fontMetrics()
        cut = []  # (column, text) of every cell of Size, Type and Date Modified that is wider than its column
        for row in range(model.rowCount(root)):
            for column in range(1, header.count()):
                text = str(model.index(row, column, root).data() or "")
                if metrics.horizontalAdvance(text) + 6 > header.sectionSize(column):
                    cut.append((column, text, header.sectionSize(column)))
        seen.update(frame=dialog.frameGeometry(), available=dialog.screen().availableGeometry(), cut=cut,
                    rows=model.rowCount(root), parent_centre=dialog.parentWidget().window().frameGeometry().center(),
                    name_width=header.sectionSize(0), view_width=view.viewport().width(),
                    columns_width=header.length())
        dialog.reject()

    QTimer.singleShot(0, look)
    open_it()
    assert seen, "no file dialog was shown"
    return seen


def test_file_dialogs_show_the_date_column_whole_and_lie_on_the_screen(make_main_window, qtbot, tmp_path):
    from apdesk.demo.resources import demo_project_path

    window = make_main_window(persistent=False)
    window.resize(780, 760)  # inside the 800 × 800 test screen
    assert window.open_project(demo_project_path(), interactive=False)
    for action in (window.act_open, window.act_new_block, window.act_import_csv):
        seen = _read_and_cancel(qtbot, action.trigger)
        assert seen["available"].contains(seen["frame"]), seen
        assert seen["frame"].width() >= min(900, seen["available"].width() - 10), seen  # not Qt's 632
        assert seen["rows"] > 0 and not seen["cut"], seen  # "17 12 2…6 02:29", "JSO…ent" before
        assert abs(seen["columns_width"] - seen["view_width"]) <= 2, seen  # the names take the rest of the width
        assert (seen["frame"].center() - seen["parent_centre"]).manhattanLength() < 40, seen
