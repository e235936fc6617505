"""Where the main window's docks go, for the window's size: wide, or compact on a small screen.

*Wide* (a window 1400 px wide or more): the Solution on the right; the Points table at the bottom with the
Undo history, Fine-tune and Solve history tabbed beside it. *Compact* (a smaller window, e.g. 1280 × 720 or a
laptop at 2× scale): the right-hand docks are tabbed with the Points at the bottom, so the two photographs share
the whole width (each pane about 640 px wide at 1280 px instead of about 400), and the bottom area takes about a
third of the height.

:class:`DockLayout` switches when a resize crosses the threshold (only then: an arrangement the operator made by
hand stays until the next crossing) and View ▸ Reset layout applies the arrangement of the current size anew. The
mode is saved with the window's state (``window/layout``), so a restored layout is not re-arranged at start.

The window itself never reaches past the screen (:func:`fit_to_screen`): the first window is
:data:`FIRST_WINDOW_SIZE` where the screen has room for it with the window manager's frame, else it is shrunk to
the screen's available area (a 1280 × 720 screen gets a window that fills it, in the compact layout); a geometry
restored from a larger screen is shrunk and moved onto this one the same way. The tool windows and dialogs
(export, floating mark, stereo view, single photograph, dense model, suggestions, help) open at their own size
only where the screen has room for it (:func:`resize_within_screen`); on a 1024 × 700 screen they take the screen.
"""

from __future__ import annotations

from PySide6.QtCore import QEvent, QMargins, QObject, QPoint, QRect, QSize, Qt, QTimer
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QDockWidget, QMainWindow, QWidget

#: A window narrower than this gets the compact layout (logical px, i.e. after the screen's scale factor). In the
#: wide layout each pane gets (width − SOLUTION_WIDTH − about 14)/2 px: 473 px at 1400, only 413 at 1280, where
#: the compact layout gives about 630. The height does not decide: both layouts stack the same way.
COMPACT_BELOW_WIDTH = 1400
#: Width of the Solution dock on the right in the wide layout, and of the tabbed history beside the points.
SOLUTION_WIDTH = 440
HISTORY_WIDTH = 300
#: Height of the bottom docks: the wide layout's, and the compact layout's share of the window's height.
BOTTOM_HEIGHT = 230
COMPACT_BOTTOM_SHARE = 0.3
#: The smallest bottom area in the compact layout (a table header and five rows).
COMPACT_BOTTOM_MIN = 180
#: How long after the last resize event the layout is decided (a drag of the window's edge is one decision).
SETTLE_MS = 120

#: The first window's size (logical px) on a screen that has room for it and its frame.
FIRST_WINDOW_SIZE = QSize(1600, 1000)
#: Room kept for the window manager's frame (title bar, borders) while the window is not shown yet: Qt knows the
#: real frame only once the window is mapped (openbox: 1 px borders and a title bar of about 22 px).
FRAME_ALLOWANCE = QMargins(4, 32, 4, 4)

WIDE, COMPACT = "wide", "compact"


def fit_frame(frame: QRect, available: QRect) -> QRect:
    """The window frame ``frame`` shrunk to at most ``available``'s size and moved to lie inside ``available``.

    A frame that fits already is returned unchanged (the window manager's placement stays).
    """
    width = min(frame.width(), available.width())
    height = min(frame.height(), available.height())
    x = min(max(frame.x(), available.x()), available.x() + available.width() - width)
    y = min(max(frame.y(), available.y()), available.y() + available.height() - height)
    return QRect(x, y, width, height)


def fit_to_screen(window: QMainWindow) -> bool:
    """Shrink and move ``window`` so that it, with its frame, lies inside its screen's available area.

    Before the window is shown its frame is taken as :data:`FRAME_ALLOWANCE`. True when the window was changed.
    """
    screen = window.screen() or QGuiApplication.primaryScreen()
    if screen is None or window.isMaximized() or window.isFullScreen():
        return False  # the window manager fits those
    available = screen.availableGeometry()
    if window.isVisible() and window.frameGeometry() != window.geometry():
        margins = QMargins(window.geometry().x() - window.frameGeometry().x(),
                           window.geometry().y() - window.frameGeometry().y(),
                           window.frameGeometry().right() - window.geometry().right(),
                           window.frameGeometry().bottom() - window.geometry().bottom())
    else:
        margins = FRAME_ALLOWANCE
    frame = QRect(window.frameGeometry().topLeft(), window.size().grownBy(margins))
    fitted = fit_frame(frame, available)
    if fitted == frame:
        return False
    window.resize(fitted.size().shrunkBy(margins))
    window.move(fitted.topLeft())
    return True


def screen_room(widget: QWidget) -> QSize:
    """The largest size (logical px) a top-level ``widget`` can have with its frame on its screen's available area.

    The screen is the parent window's for a widget not shown yet (a dialog opens on its window's screen). The frame
    is taken as :data:`FRAME_ALLOWANCE`: Qt knows the real one only once the window is mapped.
    """
    screen = _screen_of(widget)
    if screen is None:
        return QSize(16777215, 16777215)
    return screen.availableGeometry().size().shrunkBy(FRAME_ALLOWANCE)


def _screen_of(widget: QWidget):
    parent = widget.parentWidget()
    return (parent.window().screen() if parent is not None else None) or widget.screen() \
        or QGuiApplication.primaryScreen()


def centre_on_screen(widget: QWidget) -> None:
    """Move the top-level ``widget`` (not shown yet) so that it, with its frame, is centred on its screen's area.

    For a tool window that Qt does not place (a ``QMainWindow`` of its own; a dialog Qt centres over its window
    itself): the window manager otherwise cascades it below its parent's title bar, which put a window that fills
    a 1024 × 700 screen 15 px past its bottom edge.
    """
    screen = _screen_of(widget)
    if screen is None:
        return
    available = screen.availableGeometry()
    frame = QRect(QPoint(0, 0), widget.size().grownBy(FRAME_ALLOWANCE))
    frame.moveCenter(available.center())
    widget.move(fit_frame(frame, available).topLeft())  # a window's position is its frame's


def resize_within_screen(widget: QWidget, width: int, height: int) -> QSize:
    """Resize the top-level ``widget`` to ``width × height``, or smaller where its screen has less room.

    Only the size: a dialog is still centred over its window by Qt when shown (which keeps it on the screen once it
    fits). The widget's layout must allow the smaller size — its minimum size wins over this one. Returns the size.
    """
    room = screen_room(widget)
    size = QSize(min(width, room.width()), min(height, room.height()))
    widget.resize(size)
    return size


def layout_for(size: QSize) -> str:
    """``"compact"`` for a window narrower than :data:`COMPACT_BELOW_WIDTH`, else ``"wide"``."""
    return COMPACT if size.width() < COMPACT_BELOW_WIDTH else WIDE


class DockLayout(QObject):
    """Arranges the docks of ``window`` (``points_dock``, ``results_dock``, ``history_dock``, ``refine_dock``,
    ``solve_history_dock``; the block's dock is tabbed with the points by :mod:`apdesk.qt.block_view`).

    Attributes
    ----------
    mode : str or None
        The arrangement applied last (``"wide"`` / ``"compact"``), ``None`` before the first.
    """

    def __init__(self, window: QMainWindow) -> None:
        super().__init__(window)
        self.window = window
        self.mode: str | None = None
        self._height_before_block: int | None = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(SETTLE_MS)
        self._timer.timeout.connect(self.follow_size)
        window.installEventFilter(self)

    def docks(self) -> list[QDockWidget]:
        w = self.window
        return [w.points_dock, w.results_dock, w.history_dock, w.refine_dock, w.solve_history_dock]

    def eventFilter(self, obj, event) -> bool:  # Qt override
        if obj is self.window and event.type() in (QEvent.Type.Resize, QEvent.Type.Show):
            self._timer.start()
        return False

    def follow_size(self) -> None:
        """Apply the arrangement of the window's size when it differs from the one applied last."""
        mode = layout_for(self.window.size())
        if mode != self.mode:
            self.apply(mode)

    def follow_block(self, block) -> None:
        """The bottom docks' height around a block (connect to ``block_changed`` before the block's own dock does).

        The Block dock is tabbed with the Points and needs more height than the points table; when the window goes
        back to a pair project the bottom docks get the height they had before the block, so the photographs get
        theirs back (it stayed the block's).
        """
        points = self.window.points_dock
        if block is not None:
            if self._height_before_block is None:
                self._height_before_block = points.height()
            return
        if self._height_before_block is None:
            return
        height, self._height_before_block = self._height_before_block, None
        # once the Block dock is hidden and the layout has taken it out of the tab group
        QTimer.singleShot(0, lambda: self.window.resizeDocks([points], [height], Qt.Orientation.Vertical))

    def reset(self) -> None:
        """View ▸ Reset layout: the arrangement of the window's size, every dock docked, the main ones shown
        (and the Block dock while a block is shown)."""
        for dock in self.docks():
            dock.setVisible(True)
        block_mode = getattr(self.window, "block_mode", None)
        if block_mode is not None and block_mode.active:
            block_mode.dock.setVisible(True)
        self.apply(layout_for(self.window.size()))

    def apply(self, mode: str) -> None:
        """Dock everything anew in the arrangement ``mode``; the docks shown stay shown, the hidden stay hidden."""
        w = self.window
        docks = self.docks()
        block_dock = getattr(getattr(w, "block_mode", None), "dock", None)
        if block_dock is not None and w.dockWidgetArea(block_dock) != Qt.DockWidgetArea.NoDockWidgetArea:
            docks.append(block_dock)  # docked once a block was shown: tabbed with the points
        else:
            block_dock = None
        visible = {dock: not dock.isHidden() for dock in docks}  # closed by the operator: isHidden (a tab behind
        # another is still not hidden; before the window is shown nothing is)
        for dock in docks:  # from scratch: moving docks between tab groups in place mixes the groups up
            dock.setFloating(False)
            w.removeDockWidget(dock)
        bottom = Qt.DockWidgetArea.BottomDockWidgetArea
        points, results, history = w.points_dock, w.results_dock, w.history_dock
        if mode == WIDE:
            w.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, results)
        w.addDockWidget(bottom, points)
        w.addDockWidget(bottom, history)
        w.splitDockWidget(points, history, Qt.Orientation.Horizontal)
        if mode == COMPACT:
            w.tabifyDockWidget(points, results)
        w.tabifyDockWidget(history, w.refine_dock)
        w.tabifyDockWidget(history, w.solve_history_dock)
        if block_dock is not None:
            w.tabifyDockWidget(points, block_dock)
        for dock, shown in visible.items():
            dock.setVisible(shown)
        points.raise_()
        history.raise_()
        height = BOTTOM_HEIGHT if mode == WIDE else max(COMPACT_BOTTOM_MIN,
                                                        int(COMPACT_BOTTOM_SHARE * w.height()))
        w.resizeDocks([points], [height], Qt.Orientation.Vertical)
        w.resizeDocks([points, history], [max(1, w.width() - HISTORY_WIDTH), HISTORY_WIDTH],
                      Qt.Orientation.Horizontal)
        if mode == WIDE:
            w.resizeDocks([results], [SOLUTION_WIDTH], Qt.Orientation.Horizontal)
        self.mode = mode
        QTimer.singleShot(0, self.share_width)  # once the layout has the new sizes

    def share_width(self) -> None:
        """The two photographs get the same width (the same scale at Fit for a pair of equal size)."""
        splitter = self.window.splitter
        total = sum(splitter.sizes())
        if total > 0:
            splitter.setSizes([total // 2, total - total // 2])
