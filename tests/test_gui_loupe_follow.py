"""The loupe beside the cursor (View ▸ Loupe follows the cursor, remembered) or parked in a corner: inside the pane,
never over the point being measured. Real mouse moves over a real window."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QRect, QSize
from PySide6.QtWidgets import QApplication

from apdesk.qt.loupe import FOLLOW_OFFSET, FOLLOWS_BY_DEFAULT, loupe_position

pytestmark = pytest.mark.gui

LOUPE = QSize(191, 207)  # the panes' loupe: (2·10 + 1)·9 + 2 wide, plus the caption


@pytest.mark.parametrize("follow", [True, False])
def test_the_position_is_inside_the_area_and_clear_of_the_cursor(follow):
    rng = np.random.default_rng(7)
    for width, height in [(900, 700), (520, 430), (300, 700), (700, 260), (230, 240), (191, 207), (150, 600)]:
        area = QSize(width, height)
        cursors = [QPoint(int(x), int(y)) for x, y in rng.uniform((0, 0), (width, height), (300, 2))]
        cursors += [QPoint(x, y) for x in (0, width // 2, width - 1) for y in (0, height // 2, height - 1)]
        placed = 0
        for cursor in cursors:
            corner = loupe_position(cursor, LOUPE, area, follow)
            if corner is None:
                continue
            placed += 1
            rect = QRect(corner, LOUPE)
            assert QRect(QPoint(0, 0), area).contains(rect), (area, cursor, rect)
            assert not rect.adjusted(-1, -1, 1, 1).contains(cursor), (area, cursor, rect)
        # room beside every cursor position in one direction at least: never hidden
        fits = width >= LOUPE.width() and height >= LOUPE.height()
        roomy = fits and (width >= 2 * (LOUPE.width() + FOLLOW_OFFSET) or height >= 2 * (LOUPE.height() + FOLLOW_OFFSET)
                 if follow else width >= 2 * LOUPE.width() + 20 or height >= 2 * LOUPE.height() + 20)
        if roomy:
            assert placed == len(cursors), area
        if not fits:
            assert placed == 0


def test_in_a_pane_of_a_small_window_it_always_has_a_place():
    """A pane at 1280×720 has a viewport of about 560×420: the loupe fits beside every cursor position."""
    area = QSize(560, 420)
    for x in range(0, 560, 7):
        for y in range(0, 420, 7):
            assert loupe_position(QPoint(x, y), LOUPE, area, True) is not None
            assert loupe_position(QPoint(x, y), LOUPE, area, False) is not None


def _hover(qtbot, pane, pos: QPoint) -> None:
    """A real mouse move to ``pos`` of the viewport, from a few pixels away (a move to where the cursor is sends
    nothing), and wait until the pane followed it."""
    viewport = pane.view.viewport()
    qtbot.mouseMove(viewport, pos + QPoint(5, 3) if pos.x() < viewport.width() - 8 else pos - QPoint(5, 3))
    qtbot.wait(40)  # pyqtgraph's mouse-move rate limit
    qtbot.mouseMove(viewport, pos)
    x, y = pane.widget_to_pixel(pos)
    qtbot.waitUntil(lambda: pane.loupe.caption().endswith(f"x {x:.2f}   y {y:.2f}"), timeout=3000)


@pytest.fixture
def window(make_main_window):
    win = make_main_window(persistent=True)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((800, 1000), 90, np.uint8))
    for pane in win.panes.values():  # the photograph under the whole viewport: the edges are measurable too
        pane.viewbox.setRange(xRange=(300, 600), yRange=(300, 500), padding=0)
    win.act_loupe.setChecked(True)
    QApplication.processEvents()
    return win


def test_the_loupe_follows_real_mouse_moves_and_never_covers_the_cursor(qtbot, window):
    assert FOLLOWS_BY_DEFAULT and window.act_loupe_follows.isChecked()
    pane = window.panes["left"]
    viewport = pane.view.viewport()
    inside = viewport.rect().adjusted(2, 2, -2, -2)
    assert all(pane.on_image(*pane.widget_to_pixel(p)) for p in (inside.topLeft(), inside.bottomRight()))
    positions = [inside.center(), inside.topLeft(), inside.topRight(), inside.bottomLeft(), inside.bottomRight(),
                 QPoint(inside.center().x(), inside.top()), QPoint(inside.right(), inside.center().y())]
    last = None
    for pos in positions:
        _hover(qtbot, pane, pos)
        loupe = pane.loupe.geometry()
        assert pane.loupe.isVisible()
        assert viewport.rect().contains(loupe), (pos, loupe)
        assert not loupe.adjusted(-1, -1, 1, 1).contains(pos), (pos, loupe)
        gap_x = max(loupe.left() - pos.x(), pos.x() - loupe.right())
        gap_y = max(loupe.top() - pos.y(), pos.y() - loupe.bottom())
        assert max(gap_x, gap_y) <= FOLLOW_OFFSET + 1  # beside the cursor, not somewhere else
        if pos.x() + FOLLOW_OFFSET + loupe.width() <= viewport.width():
            assert loupe.left() > pos.x()  # right of the cursor where there is room ...
        else:
            assert loupe.right() < pos.x()  # ... flipped to its left at the right edge
        if pos.y() + FOLLOW_OFFSET + loupe.height() <= viewport.height():
            assert loupe.top() > pos.y()
        else:
            assert loupe.bottom() < pos.y()  # flipped above it at the bottom edge
        assert loupe != last  # it moved with the cursor
        last = loupe


def test_parked_in_a_corner_it_moves_away_from_the_cursor_and_the_choice_is_remembered(qtbot, window,
                                                                                       make_main_window):
    pane = window.panes["left"]
    viewport = pane.view.viewport()
    window.act_loupe_follows.setChecked(False)
    _hover(qtbot, pane, viewport.rect().center())
    loupe = pane.loupe.geometry()
    assert loupe.top() < 12 and viewport.width() - loupe.right() < 12  # top-right corner
    first = pane.loupe.geometry()
    _hover(qtbot, pane, viewport.rect().center() + QPoint(15, 10))
    assert pane.loupe.geometry() == first  # parked: it stays
    corner = QPoint(first.center().x(), first.center().y())
    assert pane.on_image(*pane.widget_to_pixel(corner))
    _hover(qtbot, pane, corner)
    moved = pane.loupe.geometry()
    assert not moved.contains(corner) and moved.left() < 12  # the top-left corner instead
    second = make_main_window(persistent=True)  # the next session
    assert not second.act_loupe_follows.isChecked()
    assert not any(p.loupe.follows for p in second.panes.values())
    second.act_loupe_follows.setChecked(True)
    third = make_main_window(persistent=True)
    assert third.act_loupe_follows.isChecked() and all(p.loupe.follows for p in third.panes.values())
