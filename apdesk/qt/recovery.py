"""Autosave and crash recovery.

While a project has unsaved changes, :class:`Autosaver` writes it every
``interval_ms`` to a recovery file (atomically, through the normal project writer)
in the recovery directory (with a description: project file, point count, time) and
holds its owner lock while it lives (:mod:`apdesk.io.recovery_files`). A clean save or a
deliberate "discard" deletes the file. At start-up every orphaned autosave (its window
gone) is offered; when a project is opened and a recovery file newer than it exists, the
window offers to restore it (:func:`find_recovery`).
"""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path
from typing import Callable

from PySide6.QtCore import QObject, Qt, QTimer
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import (QDialog, QDialogButtonBox, QLabel, QListWidget, QListWidgetItem, QMessageBox,
                               QVBoxLayout, QWidget)

from apdesk.io.recovery_files import (OwnerLock, RecoveryEntry, is_orphaned, remove_recovery,
                                      write_recovery)
from apdesk.project.model import Project

#: Autosave period.
AUTOSAVE_INTERVAL_MS = 60_000


def recovery_path(directory: Path, project_path: Path | None) -> Path:
    """The recovery file of a project (``untitled`` for a project never saved)."""
    if project_path is None:
        return directory / "untitled.recovery.apdesk.json"
    resolved = str(Path(project_path).resolve())
    digest = hashlib.sha1(resolved.encode("utf-8")).hexdigest()[:12]
    stem = Path(project_path).name.split(".")[0] or "project"
    return directory / f"{stem}-{digest}.recovery.apdesk.json"


def find_recovery(directory: Path, project_path: Path | None) -> Path | None:
    """A recovery file for ``project_path`` that is newer than the project file, if any.

    The autosave of another window that still runs (it holds the owner lock) is not one.
    """
    candidate = recovery_path(directory, project_path)
    if not candidate.is_file() or not is_orphaned(candidate):
        return None
    if project_path is not None and Path(project_path).is_file():
        if candidate.stat().st_mtime <= Path(project_path).stat().st_mtime:
            return None
    return candidate


class Autosaver(QObject):
    """Write the project to its recovery file periodically while it is modified.

    Parameters
    ----------
    directory : Path
        Where recovery files go.
    project_getter : callable () -> Project
    is_modified : callable () -> bool
    """

    def __init__(self, directory: Path, project_getter: Callable[[], Project],
                 is_modified: Callable[[], bool], interval_ms: int = AUTOSAVE_INTERVAL_MS,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.directory = Path(directory)
        self._project = project_getter
        self._is_modified = is_modified
        self.last_error: str | None = None
        self.owner = OwnerLock()
        self.timer = QTimer(self)
        self.timer.setInterval(interval_ms)
        self.timer.timeout.connect(self.autosave)

    def start(self) -> None:
        self.timer.start()

    def stop(self) -> None:
        """Stop autosaving (the window closes); an owner lock file without its autosave goes too."""
        self.timer.stop()
        self.owner.release()

    def current_path(self) -> Path:
        return recovery_path(self.directory, self._project().path)

    def autosave(self) -> Path | None:
        """Write the recovery file now if the project is modified; returns its path."""
        if not self._is_modified():
            return None
        target = self.current_path()
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self.owner.claim(target)
            write_recovery(self._project(), target)
            self.last_error = None
        except (OSError, ValueError) as exc:
            self.last_error = f"autosave failed: {exc}"
            logging.getLogger(__name__).warning("%s", self.last_error)
            return None
        logging.getLogger(__name__).debug("autosaved %s", target)
        return target

    def claim(self, recovery: Path) -> None:
        """Own ``recovery`` (a restored autosave) so that no other apdesk offers it while this one runs."""
        try:
            self.owner.claim(recovery)
        except OSError as exc:
            self.last_error = f"could not lock the recovery file {recovery}: {exc}"

    def discard(self, project_path: Path | None = None) -> None:
        """Delete the recovery file (after a clean save or a deliberate discard)."""
        path = recovery_path(self.directory, project_path if project_path is not None else self._project().path)
        try:
            remove_recovery(path)
            held = self.owner.recovery  # this path's, or an older name's whose autosave a Save as removed
            if held is not None and not held.exists():
                self.owner.release()  # and its lock file with it
        except OSError as exc:
            self.last_error = f"could not delete the recovery file {path}: {exc}"


class RecoveryDialog(QDialog):
    """At start-up: the orphaned autosaves, newest first; Restore, Discard (after a confirmation) or Later.

    ``choice`` after ``exec()``: ``("restore", entry)``, ``("discard", entry)`` or ``("later", None)``.
    "Later" keeps every autosave for the next start; nothing is ever discarded without being asked. Opening a
    project whose autosave is newer asks with the same dialog, its "Later" named ``keep_text`` ("Cancel": the
    project is not opened and the autosave stays, since editing it again would write over that autosave).
    """

    def __init__(self, entries: list[RecoveryEntry], parent: QWidget | None = None, keep_text: str = "&Later") -> None:
        super().__init__(parent)
        self.setWindowTitle("Recover unsaved work")
        self.entries = list(entries)
        self.choice: tuple[str, RecoveryEntry | None] = ("later", None)
        layout = QVBoxLayout(self)
        many = len(self.entries) > 1
        text = ("apdesk did not close normally; it kept unsaved work in "
                + (f"{len(self.entries)} autosaves. Choose one to restore:" if many else "an autosave:"))
        self.label = QLabel(text)
        self.label.setWordWrap(True)
        layout.addWidget(self.label)
        self.list = QListWidget()
        for entry in self.entries:
            item = QListWidgetItem(entry.describe(), self.list)
            item.setToolTip(str(entry.path if entry.project_path is None else entry.project_path))
        self.list.setCurrentRow(0)
        self.list.itemDoubleClicked.connect(lambda *_: self._choose("restore"))
        layout.addWidget(self.list)
        buttons = QDialogButtonBox()
        self.restore_button = buttons.addButton("&Restore", QDialogButtonBox.ButtonRole.AcceptRole)
        self.discard_button = buttons.addButton("&Discard…", QDialogButtonBox.ButtonRole.DestructiveRole)
        self.later_button = buttons.addButton(keep_text, QDialogButtonBox.ButtonRole.RejectRole)
        self.restore_button.setDefault(True)
        self.restore_button.clicked.connect(lambda: self._choose("restore"))
        self.discard_button.clicked.connect(lambda: self._choose("discard"))
        self.later_button.clicked.connect(self.reject)
        layout.addWidget(buttons)
        self.resize(self._width_for_rows(), 120 + 24 * min(len(self.entries), 8))

    def _width_for_rows(self) -> int:
        """Wide enough for the longest row when the screen allows; beyond that a row is elided in its middle
        (the folder), never cut at its end, and the whole path is in the row's tooltip."""
        self.list.setTextElideMode(Qt.TextElideMode.ElideMiddle)
        self.list.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        metrics = self.list.fontMetrics()
        longest = max((metrics.horizontalAdvance(entry.describe()) for entry in self.entries), default=0)
        wanted = longest + 4 * metrics.averageCharWidth() + 48  # item padding, frame, dialog margins
        screen = self.screen() or QGuiApplication.primaryScreen()
        room = int(0.9 * screen.availableGeometry().width()) if screen is not None else wanted
        return max(480, min(wanted, room))

    def selected(self) -> RecoveryEntry | None:
        row = self.list.currentRow()
        return self.entries[row] if 0 <= row < len(self.entries) else None

    def _choose(self, action: str) -> None:
        entry = self.selected()
        if entry is None:
            return
        if action == "discard":
            answer = QMessageBox.question(
                self, "Discard unsaved work",
                f"Delete the autosave of {entry.describe()}? Its unsaved work is then lost.",
                QMessageBox.StandardButton.Discard | QMessageBox.StandardButton.Cancel,
                QMessageBox.StandardButton.Cancel)
            if answer != QMessageBox.StandardButton.Discard:
                return
        self.choice = (action, entry)
        self.accept()
