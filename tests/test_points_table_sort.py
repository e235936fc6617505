"""Sorting the points table at thousands of rows: one header click is one pass of Python keys, and the
sorted order follows edits (new points go to their place, changed keys move their rows)."""

from __future__ import annotations

import os
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QUndoStack

from apdesk.project.model import Point, Project
from apdesk.project.workspace import Workspace
from apdesk.qt.points_table import COL, PointsTableView

pytestmark = pytest.mark.gui


def _project(n: int, seed: int = 5) -> Project:
    rng = np.random.default_rng(seed)
    xs = rng.integers(0, 400, (n, 4)).astype(float)  # coarse: many equal keys, so stability shows
    project = Project()
    project.replace_points([Point(f"P{k}" if k % 3 else str(k), left=(xs[k, 0], xs[k, 1]),
                                  right=None if k % 17 == 0 else (xs[k, 2], xs[k, 3])) for k in range(n)])
    return project


def _view(qtbot, project: Project) -> PointsTableView:
    view = PointsTableView(Workspace(project), QUndoStack())
    qtbot.addWidget(view)
    view.resize(900, 400)
    view.show()
    qtbot.waitExposed(view)
    return view


def _ids(view) -> list[str]:
    model = view.model()
    return [model.index(r, COL["id"]).data() for r in range(model.rowCount())]


def _expected(project: Project, key, descending: bool = False) -> list[str]:
    """Python's stable sort of the project order by ``key``; missing values lowest."""
    return [p.id for p in sorted(project.points, key=key, reverse=descending)]


def _right_x(p: Point) -> float:
    return -np.inf if p.right is None else p.right[0]


def _header_click(qtbot, view, col: int) -> float:
    header = view.horizontalHeader()
    x = header.sectionViewportPosition(col) + header.sectionSize(col) // 2
    t0 = time.perf_counter()
    qtbot.mouseClick(header.viewport(), Qt.MouseButton.LeftButton, pos=QPoint(x, header.height() // 2))
    return time.perf_counter() - t0


def test_a_header_click_sorts_stably_both_ways_and_back_to_nothing_lost(qtbot):
    project = _project(600)
    view = _view(qtbot, project)
    _header_click(qtbot, view, COL["right_x"])
    order = view.horizontalHeader().sortIndicatorOrder()
    assert _ids(view) == _expected(project, _right_x, order == Qt.SortOrder.DescendingOrder)
    _header_click(qtbot, view, COL["right_x"])
    assert view.horizontalHeader().sortIndicatorOrder() != order
    assert _ids(view) == _expected(project, _right_x, order != Qt.SortOrder.DescendingOrder)
    view.sortByColumn(COL["id"], Qt.SortOrder.AscendingOrder)
    natural = _ids(view)
    assert natural[:4] == ["0", "3", "6", "9"] and natural.index("P1") < natural.index("P2") < natural.index("P10")
    view.sortByColumn(-1, Qt.SortOrder.AscendingOrder)
    assert _ids(view) == [p.id for p in project.points]


def test_the_sorted_order_follows_edits_and_keeps_the_selection(qtbot):
    project = _project(300)
    view = _view(qtbot, project)
    view.sortByColumn(COL["left_x"], Qt.SortOrder.AscendingOrder)
    view.select_point("P7")
    project.add_point(Point("new", left=(200.5, 1.0), right=(1.0, 1.0)))  # a click: to its place
    assert _ids(view) == _expected(project, lambda p: p.left[0])
    project.move_point("P7", "left", (-5.0, 0.0))  # its key changed: first now
    assert _ids(view)[0] == "P7" and _ids(view) == _expected(project, lambda p: p.left[0])
    assert view.selected_ids() == ["P7"]
    project.remove_point("P4")
    project.rename_point("P5", "P5b")
    assert _ids(view) == _expected(project, lambda p: p.left[0])
    view.sortByColumn(COL["id"], Qt.SortOrder.DescendingOrder)
    project.rename_point("P8", "A0")  # descending natural order: every "P…", "new", then "A0", then the numbers
    ids = _ids(view)
    assert ids.index("A0") == sum(i.startswith("P") or i == "new" for i in ids) and view.selected_ids() == ["P7"]


def test_one_header_click_on_20000_rows_is_a_single_pass(qtbot):
    """Was a Python comparison per pair of rows (≈ 2 n log₂ n calls: seconds at 20,000 rows)."""
    project = _project(20000)
    view = _view(qtbot, project)
    _header_click(qtbot, view, COL["left_y"])  # warm-up: column widths, fonts
    seconds = min(_header_click(qtbot, view, col) for col in (COL["right_x"], COL["id"]))
    assert seconds < 1.0, f"one header click took {seconds:.2f} s at 20,000 rows"
