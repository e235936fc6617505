"""The workspace as the operator meets it: flagged points named, progress/Cancel, undoable images,
scanner resolution, fine-tune feedback, CSV through the menus, table layout (GUI-2's audit)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QTextCursor
from PySide6.QtWidgets import QApplication

from apdesk.commands.points import MovePointCommand
from apdesk.project.model import Project
from apdesk.qt.points_table import COL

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


def _click(qtbot, win, side, xy, modifier=Qt.KeyboardModifier.NoModifier):
    pane = win.panes[side]
    pos = pane.pixel_to_widget(*xy).toPoint()
    qtbot.mouseClick(pane.view.viewport(), Qt.MouseButton.LeftButton, modifier, pos=pos)
    return pane.widget_to_pixel(pos)


def _mis_clicked(stereo_scene):
    points = list(stereo_scene[0])
    bad = points[9]
    points[9] = replace(bad, right=(bad.right[0], bad.right[1] + 12.0))  # 12 px off its epipolar line
    return points, bad.id


def test_results_panel_names_the_suspicious_point_and_its_link_selects_it(qtbot, window, stereo_scene):
    points, bad = _mis_clicked(stereo_scene)
    _load_points(qtbot, window, points)
    assert window.solution
    model = window._table.source_model
    refit = model.refit_residual(bad)
    text = window._results.text()
    assert f"Suspicious points: {bad} ({refit:.2f} px)" in text
    assert f"above {model.large_threshold:.2f} px" in text
    # a click on the id in the panel selects the point (table and panes)
    view = window._results.view
    found = view.document().find(bad, view.document().find("Suspicious points"))
    assert not found.isNull()
    cursor = QTextCursor(found)
    cursor.setPosition(found.selectionStart() + 1)
    pos = view.cursorRect(cursor).center()
    qtbot.mouseClick(view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    assert window.selected_id == bad and window._table.current_id() == bad
    # mended: the line goes away
    window.undo_stack.push(MovePointCommand(window.project, bad, "right", stereo_scene[0][9].right))
    _wait_solved(qtbot, window)
    assert "Suspicious points" not in window._results.text()


def test_flagged_row_shows_the_re_fitted_residual_and_the_table_reads_well(qtbot, window, stereo_scene):
    points, bad = _mis_clicked(stereo_scene)
    _load_points(qtbot, window, points)
    table = window._table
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
