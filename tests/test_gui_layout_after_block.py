"""A pair project opened after a block gets the photographs' height back.

The new-user run: a block shown (its Block dock tabbed with the Points is taller than the points table), then a
pair project opened — the Block tab went, the bottom docks kept the block's height, and each photograph lost about
120 px of height (the panes 390 px tall instead of 515 at 1600 × 1000). The real window, real project files.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.gui


def _pane_heights(window) -> list[int]:
    return [pane.view.viewport().height() for pane in window.panes.values()]


def _open(window, path, qtbot) -> None:
    from apdesk.qt.app import wait_until_ready

    assert window.open_project(path, interactive=False)
    assert wait_until_ready(window, 30)
    qtbot.wait(300)  # the dock layout settles


def test_the_panes_height_after_a_block_is_the_pair_projects_own(make_main_window, qtbot):
    from apdesk.bundled_data import resources_dir
    from apdesk.demo.resources import demo_project_path

    window = make_main_window(persistent=False)
    window.resize(1400, 760)  # on the 800 × 800 test screen: a window of its height, as the operator's
    _open(window, demo_project_path(), qtbot)
    before = _pane_heights(window)
    points_before = window.points_dock.height()
    _open(window, resources_dir() / "strip" / "strip.apdesk.json", qtbot)
    assert window.block_mode.dock.isVisible()
    during = _pane_heights(window)
    _open(window, demo_project_path(), qtbot)
    assert not window.block_mode.dock.isVisible()
    after = _pane_heights(window)
    assert min(before) > 150, before
    assert all(abs(a - b) <= 2 for a, b in zip(after, before)), (before, during, after)
    assert abs(window.points_dock.height() - points_before) <= 2


def test_a_closed_block_dock_comes_back_from_the_view_menu_and_reset_layout(make_main_window, qtbot):
    """Closing the Block dock (its × button) left no way back while the block was shown: View listed the other docks
    only, and View ▸ Reset layout showed the main docks only."""
    from PySide6.QtCore import Qt
    from PySide6.QtWidgets import QAbstractButton

    from apdesk.bundled_data import resources_dir
    from apdesk.demo.resources import demo_project_path

    window = make_main_window(persistent=False)
    view_menu = next(m.menu() for m in window.menuBar().actions() if m.text() == "&View")
    block_dock = window.block_mode.dock
    toggle = block_dock.toggleViewAction()
    assert toggle in view_menu.actions() and not toggle.isVisible()  # a pair project: no Block entry shown
    _open(window, resources_dir() / "strip" / "strip.apdesk.json", qtbot)
    assert block_dock.isVisible() and toggle.isVisible() and toggle.isChecked()
    close = block_dock.findChild(QAbstractButton, "qt_dockwidget_closebutton")
    qtbot.mouseClick(close, Qt.MouseButton.LeftButton)
    assert not block_dock.isVisible()
    window.act_reset_layout.trigger()
    qtbot.wait(50)
    assert block_dock.isVisible()
    qtbot.mouseClick(close, Qt.MouseButton.LeftButton)
    toggle.trigger()  # View ▸ Block
    assert block_dock.isVisible()
    _open(window, demo_project_path(), qtbot)
    assert not block_dock.isVisible() and not toggle.isVisible()
