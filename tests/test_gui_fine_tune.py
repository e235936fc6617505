"""F fine-tunes the selected point (Hugin's semantics); "fine-tune every new click" is a separate setting."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import Qt
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui

SHIFT = (7, -4)  # the right photograph is the left one moved by (7, -4) px


@pytest.fixture
def window(make_main_window, textured_image):
    win = make_main_window(persistent=False)
    left = textured_image(640, 480, seed=5)
    right = np.roll(np.roll(left, SHIFT[1], axis=0), SHIFT[0], axis=1)
    win.panes["left"].set_image_array(left)
    win.panes["right"].set_image_array(right)
    win.fit_all()
    win.project.replace_points([])
    return win


def _press_f(qtbot, win, side):
    view = win.panes[side].view
    win.activateWindow()
    view.setFocus()
    qtbot.waitUntil(view.hasFocus, timeout=2000)
    qtbot.keyClick(view, Qt.Key.Key_F)


def test_f_refines_the_selected_points_last_click_in_one_undo_step(qtbot, window):
    assert not window.act_fine_tune.isChecked()  # fine-tune of every new click is off
    a = _click(qtbot, window, "left", (300.0, 200.0))
    off = _click(qtbot, window, "right", (a[0] + SHIFT[0] + 2.4, a[1] + SHIFT[1] - 1.6))
    point_id = window.selected_id
    assert window.project.point(point_id).right == pytest.approx(off, abs=1e-3)  # kept as clicked
    steps = window.undo_stack.count()
    _press_f(qtbot, window, "right")
    p = window.project.point(point_id)
    assert p.right == pytest.approx((a[0] + SHIFT[0], a[1] + SHIFT[1]), abs=0.15)  # moved onto the match
    assert p.left == pytest.approx(a, abs=1e-3)  # the template side stays
    assert window.undo_stack.count() == steps + 1
    assert "r = " in window.refine_label.text() and "moved" in window.refine_label.text()
    assert not window.act_fine_tune.isChecked() and "refine_by_correlation" not in window.project.settings
    window.act_undo.trigger()
    assert window.project.point(point_id).right == pytest.approx(off, abs=1e-3)


def test_f_refines_the_left_click_when_the_left_image_was_clicked_last(qtbot, window):
    a = _click(qtbot, window, "right", (310.0, 210.0))
    off = _click(qtbot, window, "left", (a[0] - SHIFT[0] - 1.8, a[1] - SHIFT[1] + 2.2))
    point_id = window.selected_id
    _press_f(qtbot, window, "left")
    p = window.project.point(point_id)
    assert p.left == pytest.approx((a[0] - SHIFT[0], a[1] - SHIFT[1]), abs=0.15) and p.left != pytest.approx(off, abs=1e-3)
    assert p.right == pytest.approx(a, abs=1e-3)


def test_f_without_a_selected_pair_or_without_a_match_changes_nothing(qtbot, window, textured_image):
    _press_f(qtbot, window, "left")
    assert window.undo_stack.count() == 0 and not window.is_modified()
    assert "select a point measured in both photographs" in window.statusBar().currentMessage()
    window.panes["right"].set_image_array(textured_image(640, 480, seed=99))  # nothing to match
    a = _click(qtbot, window, "left", (420.0, 300.0))
    click = _click(qtbot, window, "right", (a[0] + 5.0, a[1] - 3.0))
    steps = window.undo_stack.count()
    _press_f(qtbot, window, "right")
    assert window.undo_stack.count() == steps
    assert window.project.point(window.selected_id).right == pytest.approx(click, abs=1e-3)
    assert "refused" in window.refine_label.text()
