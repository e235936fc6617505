"""The Help menu: Keyboard and mouse (every shortcut, generated from the window's own actions), About.

:func:`shortcut_rows` walks the menu bar, so a new action with a shortcut appears on the sheet without
anyone editing it; the mouse gestures and modifiers that are not actions are listed in
:data:`MOUSE_AND_MODIFIERS`, with the step sizes read from the panes' own constants.
:func:`show_shortcuts_in_tooltips` makes every action's tooltip name its shortcut.
"""

from __future__ import annotations

import html
import platform
from pathlib import Path

import cv2
import numpy as np
import pyqtgraph
import PySide6
import shiboken6
from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QDialog, QDialogButtonBox, QMainWindow, QMenu, QTextBrowser, QVBoxLayout, QWidget

import apdesk
from apdesk.demo.resources import installed_resources
from apdesk.qt.image_pane import NUDGE_FINE_STEP, NUDGE_STEP, WHEEL_ZOOM
from apdesk.qt.recovery import AUTOSAVE_INTERVAL_MS
from apdesk.qt.window_layout import resize_within_screen

#: What the mouse and the modifiers do where no menu action says it: (where, gesture, what it does).
MOUSE_AND_MODIFIERS: tuple[tuple[str, str, str], ...] = (
    ("Image panes", "Click", "Measure: the first click of a pair in one photograph, the second in the other "
                             "(the epipolar line shows where); a click on a marker selects its point"),
    ("Image panes", "Ctrl+Click", "Measure even on or next to an existing marker (instead of selecting it)"),
    ("Image panes", "Drag a marker", "Move that measurement (one undo step); the solve follows live"),
    ("Image panes", "Drag elsewhere", "Pan"),
    ("Image panes", "Wheel", f"Zoom about the cursor (×{WHEEL_ZOOM:g} per notch)"),
    ("Image panes", "Arrow keys", f"Nudge the selected point by {NUDGE_STEP:g} px"),
    ("Image panes", "Shift+Arrow keys", f"Nudge the selected point by {NUDGE_FINE_STEP:g} px"),
    ("Points table", "Double-click / type in a cell", "Edit the id, role, check flag or coordinates"),
    ("Points table", "Click a column header", "Sort by that column"),
    ("Points table", "Delete / Backspace", "Delete the selected points"),
    ("Window", "Drop files", "A project opens; a point CSV is imported; photographs open left, then right "
                             "(dropped on a pane: that side)"),
)


def _plain(text: str) -> str:
    """Menu text without mnemonics and ellipses ("&Open project…" → "Open project")."""
    return text.replace("&&", "\0").replace("&", "").replace("\0", "&").rstrip("…").rstrip(".").strip()


#: The property that names an action on the sheet when its text changes (Undo / Redo name the step they undo).
SHEET_NAME_PROPERTY = "sheet_name"


def on_ordinary_keyboards(key: QKeySequence) -> bool:
    """True unless ``key`` needs a key that ordinary keyboards lack: F13 and above, or a special key.

    The platforms bind Undo to Sun keyboards' F14 and to the ``Undo`` key of a few multimedia keyboards as well
    (X11: Ctrl+Z, F14, Undo); those bindings stay active, but the sheet and the tooltips name only what the
    operator can press on an ordinary keyboard: characters and the keys up to F12 (Esc, Tab, Backspace, Delete,
    Home, the arrows, …), with modifiers.
    """
    return all(key[i].key() < Qt.Key.Key_F13 for i in range(key.count()))


def key_names(action: QAction) -> list[str]:
    """The action's shortcuts as the operator types them here: ordinary keys only, in order, each once."""
    names: list[str] = []
    for key in action.shortcuts():
        if key.isEmpty() or not on_ordinary_keyboards(key):
            continue
        name = key.toString(QKeySequence.SequenceFormat.NativeText)
        if name not in names:
            names.append(name)
    return names


def _key_text(action: QAction) -> str:
    return " / ".join(key_names(action))


def _action_name(action: QAction) -> str:
    """The action's name on the sheet: :data:`SHEET_NAME_PROPERTY` if set, else its menu text."""
    return _plain(str(action.property(SHEET_NAME_PROPERTY) or action.text()))


def _walk(menu: QMenu, path: str):
    for action in menu.actions():
        if action.isSeparator():
            continue
        sub = action.menu()
        if sub is not None:
            yield from _walk(sub, f"{path} ▸ {_plain(sub.title())}")
        else:
            yield path, action


def shortcut_rows(window: QMainWindow) -> list[tuple[str, str, str]]:
    """``(menu path, action, keys)`` for every action of the menu bar that has a shortcut, in menu order."""
    rows = []
    for top in window.menuBar().actions():
        menu = top.menu()
        if menu is None:
            continue
        for path, action in _walk(menu, _plain(menu.title())):
            keys = _key_text(action)
            if keys:
                rows.append((path, _action_name(action), keys))
    return rows


def shortcut_sheet_html(window: QMainWindow) -> str:
    """The Keyboard and mouse sheet as HTML: the actions' shortcuts, then the mouse and the modifiers."""
    out = ["<h3>Keyboard</h3>", "<table cellspacing='0' cellpadding='3'>",
           "<tr><th align='left'>Keys</th><th align='left'>Action</th><th align='left'>Menu</th></tr>"]
    for path, text, keys in shortcut_rows(window):
        out.append(f"<tr><td><b>{html.escape(keys)}</b></td><td>{html.escape(text)}</td>"
                   f"<td>{html.escape(path)}</td></tr>")
    out += ["</table>", "<p>One-key shortcuts (L, X, E, F, Delete, F2, Esc) act while the image panes have "
            "the focus, so that typing in the points table keeps its meaning; the others work everywhere.</p>",
            "<h3>Mouse and modifiers</h3>", "<table cellspacing='0' cellpadding='3'>",
            "<tr><th align='left'>Where</th><th align='left'>Gesture</th><th align='left'>What it does</th></tr>"]
    for where, gesture, what in MOUSE_AND_MODIFIERS:
        out.append(f"<tr><td>{html.escape(where)}</td><td><b>{html.escape(gesture)}</b></td>"
                   f"<td>{html.escape(what)}</td></tr>")
    out.append("</table>")
    out += ["<h3>Unsaved work</h3>",
            f"<p>Unsaved changes are autosaved every {AUTOSAVE_INTERVAL_MS // 1000} s "
            "into a recovery file of their own; the project file changes only when you save. If apdesk does not "
            "close normally, the next start offers the autosave, with its time and point count, to restore.</p>"]
    return "\n".join(out)


def _attributions() -> list[tuple[str, str]]:
    """``(data set, its attribution text)`` of the bundled data, read from the files shipped with it."""
    found = []
    for folder in installed_resources():
        for name, label in (("merton/ATTRIBUTION.md", "Merton College I photographs"),
                            ("paper/README.md", "The paper's numerical example")):
            path = Path(folder) / name
            if path.is_file() and label not in {f[0] for f in found}:
                found.append((label, path.read_text(encoding="utf-8")))
    return found


def about_markdown() -> str:
    """Version, licences of apdesk and of what it is built on, and the bundled data's attributions (Markdown)."""
    versions = (f"Python {platform.python_version()}, PySide6 {PySide6.__version__}, "
                f"pyqtgraph {pyqtgraph.__version__}, numpy {np.__version__}, OpenCV {cv2.__version__}")
    parts = [f"## apdesk {apdesk.__version__}",
             "A measurement workspace for algebro-projective photogrammetry, after G. Brandstätter, "
             "*Fundamentals of Algebro-Projective Photogrammetry* (1996): the orientation of a stereo pair "
             "and its normal case by linear algebra, without interior orientation.",
             "**Licence.** apdesk's code: MIT. The bundled Merton College I photographs: Creative Commons "
             "Attribution 3.0 (CC BY 3.0). Built on Qt for Python (PySide6, LGPLv3), pyqtgraph (MIT), numpy "
             "(BSD-3-Clause), OpenCV (Apache-2.0), tifffile (BSD-3-Clause).",
             versions]
    for _label, text in _attributions():
        parts.append(text.replace("\n# ", "\n### ").replace("# ", "### ", 1) if text.startswith("# ") else text)
    return "\n\n".join(parts)


class HelpDialog(QDialog):
    """A non-modal sheet of rich text (the shortcut sheet, the About box)."""

    def __init__(self, title: str, body: str, parent: QWidget | None = None, size=(720, 640),
                 markdown: bool = False) -> None:
        super().__init__(parent)
        self.setWindowTitle(title)
        layout = QVBoxLayout(self)
        self.browser = QTextBrowser()
        self.browser.setOpenExternalLinks(True)
        if markdown:
            self.browser.setMarkdown(body)
        else:
            self.browser.setHtml(body)
        layout.addWidget(self.browser)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close)
        buttons.rejected.connect(self.close)
        layout.addWidget(buttons)
        resize_within_screen(self, *size)


def _tooltip_with_keys(action: QAction) -> None:
    if not shiboken6.isValid(action):  # a change signalled while the window is being torn down
        return
    keys = _key_text(action)
    tip = action.statusTip() or _plain(action.text())
    if keys and keys not in tip:
        tip = f"{tip} ({keys})"
    if action.toolTip() != tip:  # setToolTip emits changed again: the second call finds nothing to do
        action.setToolTip(tip)


def show_shortcuts_in_tooltips(window: QMainWindow) -> None:
    """Every action of the menu bar gets a tooltip that names its shortcut ("Save the project (Ctrl+S)").

    The tooltip follows the action's text (Undo names the step it undoes).
    """
    for top in window.menuBar().actions():
        menu = top.menu()
        if menu is None:
            continue
        for _path, action in _walk(menu, ""):
            _tooltip_with_keys(action)
            action.changed.connect(lambda a=action: _tooltip_with_keys(a))


def build_help_menu(window: QMainWindow) -> QMenu:
    """Help ▸ Keyboard and mouse (F1), Help ▸ About apdesk; the dialogs are kept as ``window.help_dialogs``."""
    window.help_dialogs = {}

    def show(name: str, title: str, body, markdown: bool = False) -> None:
        dialog = window.help_dialogs.get(name)
        if dialog is None:
            dialog = window.help_dialogs[name] = HelpDialog(title, body(), window, markdown=markdown)
        dialog.show()
        dialog.raise_()

    menu = window.menuBar().addMenu("&Help")
    window.act_shortcuts = QAction("&Keyboard and mouse…", window)
    window.act_shortcuts.setShortcut(QKeySequence(QKeySequence.StandardKey.HelpContents))
    window.act_shortcuts.setStatusTip("Every shortcut, mouse gesture and modifier of the window")
    window.act_shortcuts.triggered.connect(
        lambda: show("shortcuts", "Keyboard and mouse", lambda: shortcut_sheet_html(window)))
    window.act_about = QAction("&About apdesk…", window)
    window.act_about.setStatusTip("Version, licences and the bundled data's attributions")
    window.act_about.setMenuRole(QAction.MenuRole.AboutRole)
    window.act_about.triggered.connect(lambda: show("about", "About apdesk", about_markdown, markdown=True))
    menu.addActions([window.act_shortcuts, window.act_about])
    window.act_shortcuts.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
    window.addAction(window.act_shortcuts)  # F1 wherever the focus is
    return menu
