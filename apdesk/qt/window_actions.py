"""The main window's actions, menus and tool bar.

:func:`build_actions` makes every ``QAction`` (as ``window.act_*``) and connects it to the
window's slots; :func:`build_menus_and_toolbar` arranges them. One-key shortcuts (and Delete, F2,
Esc) act on the image panes only, so that they keep their meaning in the points table; Ctrl+K
(check point) and Undo / Redo (the platform's keys, :func:`standard_keys`: Ctrl+Z; Ctrl+Y and Ctrl+Shift+Z) work
in the whole window.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QMainWindow, QStyle

from apdesk.qt import settings as prefs
from apdesk.qt.help import SHEET_NAME_PROPERTY, build_help_menu, show_shortcuts_in_tooltips
from apdesk.qt.report_action import export_report
from apdesk.qt.solve_runner import EstimatorChoice
from apdesk.qt.dense_dialog import open_dense_dialog
from apdesk.qt.floating_mark import open_floating_mark
from apdesk.qt.suggest_dialog import open_suggest_dialog
from apdesk.qt.batch_dialog import open_batch_dialog


def make_action(window: QMainWindow, text: str, slot, shortcut=None, checkable: bool = False, tip: str = "",
                icon: QStyle.StandardPixmap | None = None) -> QAction:
    """A ``QAction`` of ``window`` calling ``slot()`` (``slot(checked)`` when ``checkable``)."""
    action = QAction(text, window)
    if shortcut is not None:
        action.setShortcut(QKeySequence(shortcut))
    if icon is not None:
        action.setIcon(window.style().standardIcon(icon))
    action.setCheckable(checkable)
    if tip:
        action.setStatusTip(tip)
        action.setToolTip(tip)
    if checkable:
        action.toggled.connect(slot)
    else:
        action.triggered.connect(lambda _checked=False: slot())
    return action


def standard_keys(key: QKeySequence.StandardKey, *also: str) -> list[QKeySequence]:
    """The platform's bindings of ``key`` in its order (the first is the one menus show), then ``also``.

    ``also`` are the keys users of other platforms type (Ctrl+Y and Ctrl+Shift+Z for Redo): they work
    everywhere, and the menu still shows the platform's own first binding.
    """
    keys = [k for k in QKeySequence.keyBindings(key) if not k.isEmpty()]
    for text in also:
        extra = QKeySequence(text)
        if extra not in keys:
            keys.append(extra)
    return keys


def build_actions(w) -> None:
    """Every action of the main window ``w``, as ``w.act_*``."""
    sp = QStyle.StandardPixmap
    a = lambda *args, **kw: make_action(w, *args, **kw)  # noqa: E731
    w.act_new = a("&New project", w.new_project, QKeySequence.StandardKey.New,
                  tip="Start an empty project (asks to save unsaved changes)")
    w.act_open = a("&Open project…", w.open_project_dialog, QKeySequence.StandardKey.Open,
                   icon=sp.SP_DialogOpenButton, tip="Open a project (.apdesk.json): a pair, or a block of photographs")
    w.act_open_left = a("Open &left image…", lambda: w.open_image_dialog("left"))
    w.act_open_right = a("Open &right image…", lambda: w.open_image_dialog("right"))
    w.act_save = a("&Save", w.save, QKeySequence.StandardKey.Save, icon=sp.SP_DialogSaveButton,
                   tip="Save the project")
    w.act_save_as = a("Save &as…", w.save_as, QKeySequence("Ctrl+Shift+S"))
    w.act_new_block = a("New &block from photographs…", w.new_block_dialog,
                        tip="A block project: many photographs, the pairs to orient, one set of points")
    w.act_import_csv = a("&Import point CSV…", w.import_points_dialog)
    w.act_export_csv = a("&Export point CSV…", w.export_points_dialog)
    w.act_export_normal = a("Export &normal case…", w.open_export_dialog,
                            tip="Export the epipolar (normal-case) pair")
    w.act_export_report = a("Export &report…", lambda: export_report(w),
                            tip="Write the section-4 report of the project (PDF or HTML)")
    w.act_quit = a("&Quit", w.close)
    w.act_quit.setShortcuts(standard_keys(QKeySequence.StandardKey.Quit, "Ctrl+Q"))  # none on some platforms

    w.act_undo = w.undo_stack.createUndoAction(w, "&Undo")
    w.act_undo.setShortcuts(standard_keys(QKeySequence.StandardKey.Undo, "Ctrl+Z"))
    w.act_undo.setIcon(w.style().standardIcon(sp.SP_ArrowBack))
    w.act_redo = w.undo_stack.createRedoAction(w, "&Redo")
    w.act_redo.setShortcuts(standard_keys(QKeySequence.StandardKey.Redo, "Ctrl+Y", "Ctrl+Shift+Z"))
    w.act_redo.setIcon(w.style().standardIcon(sp.SP_ArrowForward))
    for action, name in ((w.act_undo, "Undo"), (w.act_redo, "Redo")):  # their text names the step
        action.setProperty(SHEET_NAME_PROPERTY, name)
    w.act_delete = a("&Delete point", w.delete_selected, QKeySequence.StandardKey.Delete)
    w.act_rename = a("Re&name point…", w.rename_selected, QKeySequence("F2"))
    w.act_check = a("Toggle &check point", w.toggle_check_selected, QKeySequence("Ctrl+K"),
                    tip="Check points are excluded from the solve; their residual is shown")
    w.act_cancel = a("Cancel half-made pair", w.cancel_pending, QKeySequence("Esc"))

    w.act_fit = a("&Fit", w.fit_all, QKeySequence("Ctrl+0"), tip="Show the whole images")
    w.act_one = a("&1:1", w.one_to_one_all, QKeySequence("Ctrl+1"), tip="One image pixel per screen pixel")
    w.act_loupe = a("&Loupe", w.set_loupe, QKeySequence("L"), checkable=True, tip="Magnifier around the cursor")
    w.act_loupe.setChecked(prefs.loupe_on(w.settings))  # as the operator left it
    w.act_loupe_follows = a("Loupe f&ollows the cursor", w.set_loupe_follows, checkable=True,
                            tip="The loupe beside the cursor, never over it; off: parked in a corner of the pane")
    w.act_loupe_follows.setChecked(prefs.loupe_follows(w.settings))
    w.set_loupe_follows(w.act_loupe_follows.isChecked())
    w.act_crosshair = a("Long &crosshair", w.set_long_crosshair, QKeySequence("X"), checkable=True,
                        tip="Full-length crosshair at the cursor")
    w.act_all_lines = a("Show &all epipolar lines", w.set_show_all_lines, QKeySequence("E"), checkable=True,
                        tip="Draw the epipolar line of every point")
    w.act_fine_tune_point = a("&Fine-tune selected point", w.fine_tune_selected, QKeySequence("F"),
                              tip="Refine the selected point by correlation along its epipolar band, in the "
                                  "image clicked last (one undo step; options in the Fine-tune dock)")
    w.act_fine_tune = a("Fine-tune every &new click", w.set_fine_tune, checkable=True,
                        tip="Move the second click of every new pair to its best correlation match "
                            "(remembered; options in the Fine-tune dock)")
    w.act_fine_tune.setChecked(prefs.fine_tune_every_click(w.settings))
    w.act_reset_layout = a("&Reset layout", w.dock_layout.reset,
                           tip="Dock every panel again where it belongs for the window's size")
    w.act_scanner = a("Scanner &resolution…", w.scanner_resolution_dialog,
                      tip="Pixel size (µm) or scan resolution (dpi): the status bar shows coordinates in mm as well")
    w.act_single_photo = a("&Single photograph…", w.open_single_photo,
                           tip="8-parameter transformation / resection of one photograph")
    w.act_floating_mark = a("Measure in s&tereo (floating mark)…", lambda: open_floating_mark(w),
                            tip="The normal-case pair as anaglyph or side by side with a floating mark: "
                                "set its parallax, click to record a homologous point")
    w.act_dense = a("&Dense model…", lambda: open_dense_dialog(w),
                    tip="Dense disparity (SGBM), point cloud and, with control, surface model of the normal-case pair")
    w.act_suggest = a("Su&ggest homologous points…", lambda: open_suggest_dialog(w),
                      tip="Feature matches inside the epipolar band, best first: accept them one by one")
    w.act_batch = a("&Batch products…", lambda: open_batch_dialog(w),
                    tip="The stereo products of many pairs (a LIST.txt or a block) on Dask worker processes")

    w.estimator_choice = EstimatorChoice(w.workspace, w.undo_stack, w)  # Tools ▸ Estimator (a project setting)

    w.addAction(w.act_check)  # window-wide: the banner names Ctrl+K while the points table may have the focus
    for action in (w.act_delete, w.act_rename, w.act_cancel,
                   w.act_loupe, w.act_crosshair, w.act_all_lines, w.act_fine_tune_point):
        action.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
        w.splitter.addAction(action)


def build_menus_and_toolbar(w) -> None:
    """File, Edit, View, Tools and Help menus (``w.recent_menu`` among them) and the tool bar."""
    menu = w.menuBar()
    file_menu = menu.addMenu("&File")
    file_menu.addActions([w.act_new, w.act_new_block, w.act_open])
    w.recent_menu = file_menu.addMenu("Recent &files")
    file_menu.addSeparator()
    file_menu.addActions([w.act_open_left, w.act_open_right])
    file_menu.addSeparator()
    file_menu.addActions([w.act_save, w.act_save_as])
    file_menu.addSeparator()
    file_menu.addActions([w.act_import_csv, w.act_export_csv, w.act_export_normal, w.act_export_report])
    file_menu.addSeparator()
    file_menu.addAction(w.act_quit)

    edit_menu = menu.addMenu("&Edit")
    edit_menu.addActions([w.act_undo, w.act_redo])
    edit_menu.addSeparator()
    edit_menu.addActions([w.act_delete, w.act_rename, w.act_check, w.act_cancel])
    edit_menu.addSeparator()
    edit_menu.addActions([w.act_fine_tune_point, w.act_fine_tune])

    view_menu = menu.addMenu("&View")
    view_menu.addActions([w.act_fit, w.act_one])
    view_menu.addSeparator()
    view_menu.addActions([w.act_loupe, w.act_loupe_follows, w.act_crosshair, w.act_all_lines])
    view_menu.addSeparator()
    view_menu.addAction(w.act_scanner)
    view_menu.addSeparator()
    for dock in (w.points_dock, w.results_dock, w.history_dock, w.refine_dock, w.solve_history_dock):
        view_menu.addAction(dock.toggleViewAction())
    block_toggle = w.block_mode.dock.toggleViewAction()  # View ▸ Block, while a block is shown
    block_toggle.setVisible(w.workspace.block is not None)
    w.workspace.events.block_changed.connect(lambda block: block_toggle.setVisible(block is not None))
    view_menu.addAction(block_toggle)
    view_menu.addAction(w.act_reset_layout)

    tools_menu = menu.addMenu("&Tools")
    tools_menu.addAction(w.act_single_photo)
    w.estimator_choice.add_to(tools_menu)
    tools_menu.addAction(w.act_floating_mark)
    tools_menu.addAction(w.act_dense)
    tools_menu.addAction(w.act_suggest)
    tools_menu.addAction(w.act_batch)

    toolbar = w.addToolBar("Main")
    toolbar.setObjectName("mainToolbar")
    toolbar.setMovable(False)
    toolbar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
    for group in ([w.act_open, w.act_save], [w.act_undo, w.act_redo], [w.act_fit, w.act_one],
                  [w.act_loupe, w.act_crosshair, w.act_all_lines], [w.act_fine_tune]):
        if toolbar.actions():
            toolbar.addSeparator()
        toolbar.addActions(group)
    for action in (w.act_undo, w.act_redo):  # their text names the step: as labels they would shift the bar
        toolbar.widgetForAction(action).setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonIconOnly)

    build_help_menu(w)
    show_shortcuts_in_tooltips(w)  # last: every menu's actions are there
