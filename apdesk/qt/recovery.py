"""Autosave and crash recovery.

While a project has unsaved changes, :class:`Autosaver` writes it every
``interval_ms`` to a recovery file (atomically, through the normal project writer)
in the recovery directory. A clean save or a deliberate "discard" deletes the file.
When a project is opened and a recovery file newer than it exists, the window offers
to restore it (:func:`find_recovery`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Callable

from PySide6.QtCore import QObject, QTimer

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
    """A recovery file for ``project_path`` that is newer than the project file, if any."""
    candidate = recovery_path(directory, project_path)
    if not candidate.is_file():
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
        self.timer = QTimer(self)
        self.timer.setInterval(interval_ms)
        self.timer.timeout.connect(self.autosave)

    def start(self) -> None:
        self.timer.start()

    def stop(self) -> None:
        self.timer.stop()

    def current_path(self) -> Path:
        return recovery_path(self.directory, self._project().path)

    def autosave(self) -> Path | None:
        """Write the recovery file now if the project is modified; returns its path."""
        if not self._is_modified():
            return None
        from apdesk.io.project_file import save_project  # the atomic writer
        target = self.current_path()
        project = self._project()
        original_path = project.path
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            save_project(project, target)
            self.last_error = None
        except (OSError, ValueError) as exc:
            self.last_error = f"autosave failed: {exc}"
            return None
        finally:
            project.path = original_path  # the recovery copy must not become the document
        return target

    def discard(self, project_path: Path | None = None) -> None:
        """Delete the recovery file (after a clean save or a deliberate discard)."""
        path = recovery_path(self.directory, project_path if project_path is not None else self._project().path)
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            self.last_error = f"could not delete the recovery file {path}: {exc}"
