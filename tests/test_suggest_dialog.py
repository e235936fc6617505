"""Tools ▸ Suggest homologous points… in the window (issue 10): the same suggestions as ``apdesk suggest``,
accepted one by one (Enter, one undo step each) or all at once, dropped with Del, never added silently."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest
from PySide6.QtCore import Qt

from apdesk.matching.suggest import SUGGESTED_KEY

sys.path.insert(0, str(Path(__file__).parent))
from merton_subset import merton_with_ties, with_g3  # noqa: E402


@pytest.fixture()
def merton12(tmp_path):
    return merton_with_ties(tmp_path, 8)


def test_the_dialog_lists_what_the_cli_prints_and_accepts_one_undo_step_at_a_time(qtbot, make_main_window,
                                                                                   merton12, tmp_path, capsys):
    from apdesk.cli import main
    from apdesk.qt.app import wait_until_ready

    assert main(["suggest", str(merton12), "--out", str(tmp_path / "s.csv"), "--max", "30", "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)["suggestions"]

    win = make_main_window(persistent=False)
    assert win.open_project(merton12, interactive=False) and wait_until_ready(win, 30)
    before = len(win.project.points)
    win.act_suggest.trigger()
    dialog = win.suggest_dialog
    dialog.count.setValue(30)
    dialog.search()  # with the CLI's count
    qtbot.waitUntil(lambda: not dialog.searching, timeout=30000)
    assert len(dialog.items) == len(cli) == 30
    for row, s in enumerate(cli):  # the same Qt-free function: the same suggestions, in the same order
        assert dialog.items[row].left == pytest.approx(tuple(s["left"]))
        assert dialog.items[row].right == pytest.approx(tuple(s["right"]))
        assert dialog.table.item(row, 0).text() == f"{s['left'][0]:.2f}"
        assert list(dialog.items[row].reasons) == s["reasons"] and dialog.items[row].reason == s["reason"]
    assert len(win.project.points) == before  # nothing added by the search itself
    dialog.grab().save(str(tmp_path / "suggest-dialog.png"))

    first = dialog.items[0]
    dialog.table.setFocus()
    qtbot.keyClick(dialog.table, Qt.Key.Key_Return)  # Enter accepts the selected (first) suggestion
    assert len(win.project.points) == before + 1
    added = win.project.points[-1]
    assert added.left == first.left and added.right == first.right and added.role is None
    assert added.extra.get(SUGGESTED_KEY) is True
    assert len(dialog.items) == 29
    qtbot.keyClick(dialog.table, Qt.Key.Key_Delete)  # Del drops the next one: nothing added
    assert len(win.project.points) == before + 1 and len(dialog.items) == 28
    # the points table marks it
    model = win.table.model()
    flags = [model.index(r, model.columnCount() - 1).data() for r in range(model.rowCount())]
    assert any("suggested" in (f or "") for f in flags)
    # each accepted point is one undo step; Accept all is one more
    win.undo_stack.undo()
    assert len(win.project.points) == before
    ids = dialog.accept_all()
    assert len(ids) == 28 and len(win.project.points) == before + 28
    win.undo_stack.undo()
    assert len(win.project.points) == before


def test_the_selected_suggestion_is_ringed_in_both_photographs(qtbot, make_main_window, merton12, tmp_path):
    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    assert win.open_project(merton12, interactive=False) and wait_until_ready(win, 30)
    win.act_suggest.trigger()
    dialog = win.suggest_dialog
    qtbot.waitUntil(lambda: not dialog.searching and bool(dialog.items), timeout=30000)
    dialog.table.selectRow(2)
    s = dialog.items[2]
    for side, xy in (("left", s.left), ("right", s.right)):
        pane = win.panes[side]
        pane.centre_on(*xy)
        qtbot.wait(50)
        image = pane.view.viewport().grab().toImage()
        p = pane.pixel_to_widget(*xy)
        ring = [image.pixelColor(int(p.x()) + dx, int(p.y()) + dy) for dx, dy in ((9, 0), (-9, 0), (0, 9), (0, -9))]
        assert sum(c.red() > 200 and 120 < c.green() < 220 and c.blue() < 90 for c in ring) >= 3, ring
    win.grab().save(str(tmp_path / "suggest-window.png"))
    dialog.close()


@pytest.mark.parametrize("how", ["Close button", "Escape"])
def test_closing_the_dialog_during_a_search_cancels_it(qtbot, make_main_window, merton12, how):
    """Closing the dialog while its search runs — a real click on Close, or Escape — cancels the search as Cancel
    does: its thread returns well before a full search would, nothing of it is listed or added, no ring stays in
    the photographs, and opening the dialog again searches afresh."""
    import time

    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    assert win.open_project(merton12, interactive=False) and wait_until_ready(win, 30)
    points, steps = len(win.project.points), win.undo_stack.count()
    win.act_suggest.trigger()  # opens the dialog and starts a search
    dialog = win.suggest_dialog
    stopped, finished = [], []
    dialog.search_stopped.connect(stopped.append)
    dialog.finished_search.connect(finished.append)
    assert dialog.searching and dialog.isVisible()
    start = time.perf_counter()
    if how == "Close button":
        from PySide6.QtWidgets import QPushButton

        close = next(b for b in dialog.findChildren(QPushButton) if b.text() == "Close")
        qtbot.mouseClick(close, Qt.MouseButton.LeftButton)
    else:  # to the dialog as the active window, as the operator's key reaches it
        qtbot.waitUntil(dialog.isActiveWindow, timeout=5000)
        qtbot.keyClick(dialog.table, Qt.Key.Key_Escape)
    assert not dialog.isVisible() and not dialog.searching
    qtbot.waitUntil(lambda: bool(stopped), timeout=30000)
    closed_after = time.perf_counter() - start
    assert stopped[0].cancelled and not stopped[0].items
    assert not finished and not dialog.items
    assert len(win.project.points) == points and win.undo_stack.count() == steps
    rings = [item for side in ("left", "right") for item in win.panes[side].viewbox.addedItems
             if type(item).__name__ == "ScatterPlotItem" and item.zValue() == 50]
    assert rings and all(len(item.data) == 0 for item in rings)

    start = time.perf_counter()
    win.act_suggest.trigger()  # shown again: a new, full search
    assert win.suggest_dialog is dialog and dialog.searching
    qtbot.waitUntil(lambda: bool(finished), timeout=30000)
    full = time.perf_counter() - start
    assert finished[0] > 0 and len(dialog.items) == finished[0]
    assert closed_after < 0.7 * full, (closed_after, full)  # stopped at its first check, not run out
    dialog.close()


def test_cancel_stops_a_running_search_promptly_and_the_dialog_stays_usable(qtbot, make_main_window, merton12):
    """Real clicks: Cancel during a search frees the dialog at once, the search thread returns well before a
    full search would, nothing is added (no point, no undo step), and Search / Enter work afterwards."""
    import time

    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    assert win.open_project(merton12, interactive=False) and wait_until_ready(win, 30)
    points, steps = len(win.project.points), win.undo_stack.count()
    win.act_suggest.trigger()  # opens the dialog and starts a search
    dialog = win.suggest_dialog
    stopped, finished = [], []
    dialog.search_stopped.connect(stopped.append)
    dialog.finished_search.connect(finished.append)
    assert dialog.searching and dialog.cancel_button.isEnabled() and not dialog.search_button.isEnabled()
    start = time.perf_counter()
    qtbot.mouseClick(dialog.cancel_button, Qt.MouseButton.LeftButton)
    # free at once
    assert not dialog.searching and dialog.search_button.isEnabled() and not dialog.cancel_button.isEnabled()
    assert "cancelled" in dialog.status.text() and dialog.progress.isHidden()
    qtbot.waitUntil(lambda: bool(stopped), timeout=30000)
    cancelled_after = time.perf_counter() - start
    assert stopped[0].cancelled and not stopped[0].items
    assert not finished and not dialog.items
    assert len(win.project.points) == points and win.undo_stack.count() == steps

    start = time.perf_counter()
    qtbot.mouseClick(dialog.search_button, Qt.MouseButton.LeftButton)  # usable: a full search
    assert dialog.searching
    qtbot.waitUntil(lambda: bool(finished), timeout=30000)
    full = time.perf_counter() - start
    assert finished[0] > 0 and len(dialog.items) == finished[0]
    assert cancelled_after < 0.7 * full, (cancelled_after, full)  # stopped at its first check, not run out
    assert all(s.reasons for s in dialog.items)  # each row says why
    why = dialog.table.item(0, dialog.table.columnCount() - 1)
    assert why.text() and why.toolTip() == dialog.items[0].reason

    dialog.table.setFocus()
    qtbot.keyClick(dialog.table, Qt.Key.Key_Return)  # accepting one by one still works
    assert len(win.project.points) == points + 1 and win.undo_stack.count() == steps + 1
    dialog.close()


def test_a_better_g3_says_so_in_the_list_and_after_accepting(qtbot, make_main_window, tmp_path):
    """Merton with G3 = M304 (its image on the line G0G2): the first rows read "a better G3", the status names
    the weakness, and accepting the first says to make it G3."""
    from apdesk.qt.app import wait_until_ready

    path = merton_with_ties(tmp_path, 8)
    with_g3(path, "M304")
    win = make_main_window(persistent=False)
    assert win.open_project(path, interactive=False) and wait_until_ready(win, 30)
    win.act_suggest.trigger()
    dialog = win.suggest_dialog
    qtbot.waitUntil(lambda: not dialog.searching and bool(dialog.items), timeout=30000)
    assert "restriction a" in dialog.status.text()
    why = dialog.table.item(0, dialog.table.columnCount() - 1)
    assert why.text().startswith("a better G3") and why.toolTip().startswith("a better G3:")
    dialog.table.setFocus()
    qtbot.keyClick(dialog.table, Qt.Key.Key_Return)
    assert "set its role to G3" in dialog.status.text()
    assert win.project.points[-1].role is None  # an ordinary tie point until the operator says otherwise
    dialog.close()


def test_after_enter_and_del_the_ring_marks_the_highlighted_row_which_enter_accepts(qtbot, make_main_window,
                                                                                    merton12):
    """Real keys: after each Enter / Del the rings in both photographs sit on the row now highlighted, and the
    next Enter adds exactly that point; accepted points continue the project's own numbering (M675, ...), so a
    hand-clicked point after them does too."""
    import numpy as np

    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    assert win.open_project(merton12, interactive=False) and wait_until_ready(win, 30)
    expected_id = win.project.next_id()
    win.act_suggest.trigger()
    dialog = win.suggest_dialog
    qtbot.waitUntil(lambda: not dialog.searching and len(dialog.items) > 5, timeout=30000)
    rings = {side: next(item for item in win.panes[side].viewbox.addedItems
                        if type(item).__name__ == "ScatterPlotItem" and item.zValue() == 50)
             for side in ("left", "right")}

    def ringed() -> tuple:
        return tuple(tuple(np.round([rings[side].data["x"][0], rings[side].data["y"][0]], 6))
                     for side in ("left", "right"))

    def highlighted():
        return dialog.items[dialog.table.selectionModel().selectedRows()[0].row()]

    dialog.table.setFocus()
    for key in (Qt.Key.Key_Return, Qt.Key.Key_Delete, Qt.Key.Key_Return, Qt.Key.Key_Delete):
        qtbot.keyClick(dialog.table, key)
        s = highlighted()
        assert ringed() == (tuple(np.round(s.left, 6)), tuple(np.round(s.right, 6))), key
    before = len(win.project.points)
    ringed_now = ringed()
    qtbot.keyClick(dialog.table, Qt.Key.Key_Return)
    added = win.project.points[-1]
    assert len(win.project.points) == before + 1
    assert (tuple(np.round(added.left, 6)), tuple(np.round(added.right, 6))) == ringed_now
    accepted = [p.id for p in win.project.points if p.extra.get(SUGGESTED_KEY)]
    assert accepted[0] == expected_id and all(not pid.startswith("S") for pid in accepted)
    assert win.project.next_id() not in accepted and not win.project.next_id().startswith("S")
    dialog.close()
