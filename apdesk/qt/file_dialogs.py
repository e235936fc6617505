"""Qt's own file dialog at a size that shows its columns whole.

Where no platform dialog is used (Linux without a desktop portal, e.g. openbox), ``QFileDialog``'s static
functions open Qt's widget dialog at about 632 × 412: its Date Modified column is cut ("17 12 2…6 02:29") and the
folder list shows a handful of rows. :func:`follow_file_dialogs` makes every such dialog of the application
:data:`FILE_DIALOG_SIZE` (or the screen's room, :func:`apdesk.qt.window_layout.resize_within_screen`) as it gets
the focus, centred where it was (on its window). The static functions stay the one way to ask for a file (the
platform's own dialog where there is one; tests patch them).
"""

from __future__ import annotations

from PySide6.QtCore import QRect
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QApplication, QFileDialog, QHeaderView, QTreeView

from apdesk.qt.window_layout import fit_frame, resize_within_screen

#: The size (logical px) a file dialog opens at where the screen has room: every column whole, ~20 rows.
FILE_DIALOG_SIZE = (960, 600)
#: Set on a dialog once it was sized: the operator's own resize afterwards stays.
SIZED_PROPERTY = "apdesk_sized"


def size_file_dialog(dialog: QFileDialog) -> bool:
    """Grow the shown ``dialog`` to :data:`FILE_DIALOG_SIZE` (the screen allowing), about its centre; once."""
    if dialog.property(SIZED_PROPERTY):
        return False
    dialog.setProperty(SIZED_PROPERTY, True)
    frame = dialog.frameGeometry()
    extra = frame.size() - dialog.size()  # the window manager's frame
    size = resize_within_screen(dialog, max(FILE_DIALOG_SIZE[0], dialog.width()),
                                max(FILE_DIALOG_SIZE[1], dialog.height()))
    grown = QRect(0, 0, size.width() + extra.width(), size.height() + extra.height())
    grown.moveCenter(frame.center())
    screen = dialog.screen() or QGuiApplication.primaryScreen()
    if screen is not None:
        grown = fit_frame(grown, screen.availableGeometry())
    dialog.move(grown.topLeft())
    view = dialog.findChild(QTreeView, "treeView")  # the detail view: Name, Size, Type, Date Modified
    if view is not None:
        header = view.header()
        for column in range(1, header.count()):  # as wide as what they show (the folder is listed later)
            header.setSectionResizeMode(column, QHeaderView.ResizeMode.ResizeToContents)
        header.setSectionResizeMode(0, QHeaderView.ResizeMode.Stretch)  # the names get the rest
    return True


def _on_focus_window(_window) -> None:
    dialog = QApplication.activeModalWidget()
    if isinstance(dialog, QFileDialog) and dialog.isVisible():
        size_file_dialog(dialog)


def follow_file_dialogs(app: QApplication) -> None:
    """Size every Qt file dialog of ``app`` as it gets the focus (once per application; a signal, no filter)."""
    if app.property(SIZED_PROPERTY):
        return
    app.setProperty(SIZED_PROPERTY, True)
    app.focusWindowChanged.connect(_on_focus_window)
