"""A session that showed a block leaves no empty Block dock over the next session's pair projects."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtWidgets import QApplication

pytestmark = pytest.mark.gui

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


def test_the_remembered_layout_of_a_block_session_shows_no_block_dock_for_a_pair(qtbot, make_main_window):
    first = make_main_window(persistent=True)
    assert first.open_project(RESOURCES / "strip" / "strip.apdesk.json", interactive=False)
    QApplication.processEvents()
    assert first.block_mode.dock.isVisible()
    first.close()  # saves the window layout (the Block dock in front)
    second = make_main_window(persistent=True)  # the next session, same settings
    assert not second.block_mode.dock.isVisible()
    assert second.open_project(RESOURCES / "demo.apdesk.json", interactive=False)
    QApplication.processEvents()
    assert not second.block_mode.dock.isVisible() and second.points_dock.isVisible()
