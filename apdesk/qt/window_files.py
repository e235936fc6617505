"""File handling of the main window: new / open / save, photographs, point CSV, drops, recovery.

:class:`FileHandling` is a part of :class:`apdesk.qt.main_window.MainWindow` (a mixin): it
reads and writes through :mod:`apdesk.io` and changes the document only through
``set_project`` and undo commands. It uses from the window: ``workspace``, ``undo_stack``,
``settings``, ``persistent``, ``autosaver``, ``recent_menu``, ``set_project``,
``show_message``, ``push_edit``, ``is_modified``, ``mark_dirty``, ``mark_saved`` and ``history_dock``.
"""

from __future__ import annotations

import logging
from pathlib import Path

from PySide6.QtWidgets import QFileDialog, QMessageBox

from apdesk.commands.document import SetImageCommand
from apdesk.commands.points import ReplacePointsCommand
from apdesk.demo.resources import installed_resources
from apdesk.export.pipeline import is_protected
from apdesk.io.errors import ImageError
from apdesk.io.images import MAX_IMAGE_PIXELS, image_size
from apdesk.io.points_csv import read_points_csv, write_points_csv
from apdesk.io.project_file import load_document, save_document
from apdesk.io.recovery_files import (RecoveryEntry, orphaned_recoveries, recovery_entry, remove_recovery,
                                      remove_stale_locks)
from apdesk.project.block import Block, block_from_images
from apdesk.project.model import Project
from apdesk.project.workspace import other_side
from apdesk.qt import settings as prefs
from apdesk.qt.export_dialog import documents_dir, open_export_dialog
from apdesk.qt.image_pane import is_image_file
from apdesk.qt.recovery import RecoveryDialog, find_recovery
from apdesk.qt.single_photo import open_single_photo

PROJECT_SUFFIX = ".apdesk.json"
#: Photograph formats whose size :func:`apdesk.io.images.image_size` reads from the header.
HEADER_SIZED_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
IMAGE_FILTER = "Images (*.tif *.tiff *.png *.jpg *.jpeg *.bmp);;All files (*)"


def unopenable_image(path: Path) -> str | None:
    """Why ``path`` cannot be a photograph, judged from its header; ``None`` when it may be one.

    Header checks only (PNG, JPEG, TIFF, BMP sizes; other formats would be decoded here, in the
    GUI thread, so they are only checked to exist); damage further into the file is found by the
    pane's loader.
    """
    if path.suffix.lower() not in HEADER_SIZED_SUFFIXES:
        return None if path.is_file() else "no such image file"
    try:
        width, height = image_size(path)
    except (ImageError, OSError) as exc:
        message = getattr(exc, "message", None) or str(exc)
        return message.removeprefix(f"{path}: ")
    if width * height > MAX_IMAGE_PIXELS:
        return f"{width} x {height} pixels exceeds the limit of {MAX_IMAGE_PIXELS / 1e6:.0f} megapixels"
    return None


log = logging.getLogger(__name__)


def existing_documents_folder() -> Path:
    """The user's Documents folder when it exists, else the home folder.

    A file dialog given a folder that does not exist opens wherever it was last (the new-user run: the bundled
    demo folder, with the demo's file name filled in).
    """
    folder = documents_dir()
    return folder if folder.is_dir() else Path.home()


class FileHandling:
    """The File menu's work, drops on the window and the panes, and crash recovery."""

    #: Folders of bundled data that Save never writes into; ``None``: the installed demo data
    #: (:func:`apdesk.demo.resources.installed_resources`) and apdesk's own folders.
    bundled_folders: tuple[Path, ...] | None = None

    def is_bundled(self, path: Path) -> bool:
        """True if ``path`` lies in apdesk's bundled data (the demo), which is read, never written."""
        return self.is_bundled_folder(Path(path).parent)

    def is_bundled_folder(self, folder: Path) -> bool:
        """True if ``folder`` is, or lies inside, apdesk's bundled data."""
        return is_protected(folder, installed_resources() if self.bundled_folders is None else self.bundled_folders)

    def writable_folder(self) -> Path:
        """Where a dialog that writes a file proposes it: next to the project (else its photographs), unless that
        is apdesk's bundled data, else the home folder; then :func:`existing_documents_folder`."""
        folder = Path(self.last_dir())
        if folder == Path.home() or self.is_bundled_folder(folder):
            return existing_documents_folder()
        return folder

    def ask_file_to_write(self, caption: str, name: str, file_filter: str, suffix: str,
                          ending: str | None = None) -> Path | None:
        """A file dialog for a file to write, proposed as ``name`` in :meth:`writable_folder`; ``None`` if cancelled.

        A file in the bundled demo data is refused before anything else (the dialog opens again in the proposed
        folder), so nobody is asked whether to replace a file that is then not written; a file that exists is
        confirmed after that. ``suffix`` is added to a name that does not end in ``ending`` (default ``suffix``).
        """
        ending = (ending or suffix).lower()
        default = self.writable_folder() / name
        while True:
            chosen, _ = QFileDialog.getSaveFileName(self, caption, str(default), file_filter,
                                                    options=QFileDialog.Option.DontConfirmOverwrite)
            if not chosen:
                return None
            path = Path(chosen)
            if not path.name.lower().endswith(ending):
                path = path.with_name(path.name + suffix)
            if self.is_bundled(path):
                QMessageBox.warning(self, "Choose another folder",
                                    f"{path.parent} holds apdesk's bundled demo data, which is never written: "
                                    f"choose another folder for {path.name}.")
                default = self.writable_folder() / path.name
                continue
            if path.exists():
                answer = QMessageBox.question(self, caption, f"{path.name} already exists in {path.parent}. "
                                              "Replace it?", QMessageBox.StandardButton.Yes |
                                              QMessageBox.StandardButton.No, QMessageBox.StandardButton.No)
                if answer != QMessageBox.StandardButton.Yes:
                    default = path
                    continue
            return path

    @property
    def project(self) -> Project:
        return self.workspace.project

    @property
    def document(self) -> Project | Block:
        """What File ▸ Save writes: the block in block mode (every pair's points), else the project."""
        return self.workspace.block if self.workspace.block is not None else self.workspace.project

    def show_document(self, document: Project | Block) -> None:
        """Show a loaded project, or a block (its first pair in the panes, :mod:`apdesk.qt.block_view`)."""
        if isinstance(document, Block):
            self.block_mode.open_block(document)
        else:
            self.set_project(document)

    # ---- the document ---------------------------------------------------------------------
    def ask_save_changes(self) -> bool:
        """True when it is fine to drop the current document (saved or discarded)."""
        if not self.is_modified():
            return True
        answer = QMessageBox.question(
            self, "Unsaved changes", "The project has unsaved changes. Save them?",
            QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard | QMessageBox.StandardButton.Cancel,
            QMessageBox.StandardButton.Save)
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        if answer == QMessageBox.StandardButton.Discard:
            self.autosaver.discard()
            return True
        return False

    def _read(self, reader, path: Path, failure: str, warn: bool = False):
        """``reader(path)``, or ``None`` after telling the operator why it failed (no traceback)."""
        try:
            return reader(path)
        except (OSError, ValueError) as exc:  # FormatError is a ValueError
            message = getattr(exc, "message", None) or str(exc)
            self.show_message(f"{failure}: {message}")
            if warn:
                QMessageBox.warning(self, failure, f"{path}\n\n{message}")
            return None

    def offer_recovery_at_start(self) -> bool:
        """At start-up: offer every orphaned autosave (any project's, or an untitled one's) for recovery.

        The operator restores one, discards one (after a confirmation) or leaves them for later; nothing is
        deleted unasked. A restored autosave stays (owned by this window) until the project is saved.
        """
        remove_stale_locks(self.autosaver.directory)  # lock files of killed windows whose autosave had gone
        while True:
            entries = orphaned_recoveries(self.autosaver.directory)
            if not entries:
                return False
            dialog = RecoveryDialog(entries, self)
            dialog.exec()
            action, entry = dialog.choice
            if action == "discard" and entry is not None:
                remove_recovery(entry.path)
                continue
            if action != "restore" or entry is None:
                return False
            return self.restore_recovery(entry)

    def restore_recovery(self, entry: RecoveryEntry) -> bool:
        """Make the autosave ``entry`` the document (of its project file, or untitled), unsaved."""
        project = self._read(load_document, entry.path, "The recovery file could not be read", warn=True)
        if project is None:
            return False
        project.path = entry.project_path
        self.show_document(project)
        self.autosaver.claim(entry.path)
        self.mark_dirty()
        name = "an untitled project" if entry.project_path is None else entry.project_path.name
        self.history_dock.set_start(f"Restored the autosave of {name}")
        log.info("restored the autosave %s of %s (%d points)", entry.path, name, len(project))
        self.show_message(f"Restored the unsaved work of {name} ({len(project)} points): save it to keep it")
        return True

    def new_project(self) -> bool:
        """File ▸ New: an empty, untitled project (after asking to save unsaved changes)."""
        if not self.ask_save_changes():
            return False
        self.set_project(Project())
        self.show_message("New project: open the left and right photographs")
        return True

    def open_project_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open project", self.last_dir(),
                                              "apdesk projects (*.apdesk.json *.json);;All files (*)")
        if path:
            self.open_project(Path(path))

    def open_project(self, path: Path | str, interactive: bool = True) -> bool:
        """Open a project file; errors become a message (a dialog when ``interactive``)."""
        path = Path(path)
        if interactive and not self.ask_save_changes():
            return False
        recovered = False
        source = path
        if interactive and self.persistent:
            self.autosaver.owner.release()  # this window's old document gives up its autosave's claim
            candidate = find_recovery(self.autosaver.directory, path)
            entry = recovery_entry(candidate) if candidate is not None else None
            if entry is not None:  # asked as at start: its time and points; Restore, Discard… or Cancel
                dialog = RecoveryDialog([entry], self, keep_text="&Cancel")
                dialog.exec()
                action, _ = dialog.choice
                if action == "restore":
                    source, recovered = candidate, True
                elif action == "discard":
                    remove_recovery(candidate)
                else:
                    self.show_message(f"Not opened: {path.name} has unsaved work in an autosave (kept)")
                    return False
        project = self._read(load_document, source, f"Could not open {path.name}", warn=interactive)
        if project is None:
            return False
        project.path = path.resolve()
        self.show_document(project)
        if recovered:
            self.mark_dirty()
            self.history_dock.set_start(f"Restored the autosave of {path.name}")
        if self.persistent:
            prefs.add_recent_file(self.settings, path)
            self.update_recent_menu()
        log.info("opened %s (%d points%s)", path, len(project), ", recovered from the autosave" if recovered else "")
        self.show_message(f"Opened {path.name}")
        return True

    def save(self) -> bool:
        """Save; an untitled project or one of the bundled demo data asks where (Save As)."""
        if self.document.path is None or self.is_bundled(self.document.path):
            return self.save_as()
        return self.save_to(self.document.path)

    def save_as(self) -> bool:
        """Ask where to save (the demo: as the user's own copy, in Documents or the home folder) and save there."""
        name = self.document.path.name if self.document.path is not None else "untitled" + PROJECT_SUFFIX
        path = self.ask_file_to_write("Save project as", name, "apdesk projects (*.apdesk.json)", PROJECT_SUFFIX,
                                      ending=".json")
        return path is not None and self.save_to(path)

    def save_to(self, path: Path) -> bool:
        """Save atomically (:func:`apdesk.io.project_file.save_document`: the project, or the block); marks the document clean."""
        if self.is_bundled(path):
            message = (f"{Path(path).parent} holds apdesk's bundled demo data, which is never written: "
                       "save the project in another folder (File ▸ Save as…)")
            self.show_message(f"Not saved: {message}")
            QMessageBox.warning(self, "Not saved", message)
            return False
        old_recovery = self.autosaver.current_path()
        try:
            save_document(self.document, path)
            self.project.path = self.document.path  # a pair of a block: its file is the block's
        except (OSError, ValueError) as exc:
            message = getattr(exc, "message", None) or str(exc)
            log.warning("could not save %s: %s", path, message)
            self.show_message(f"Could not save: {message}")
            QMessageBox.warning(self, "Could not save", message)
            return False
        remove_recovery(old_recovery)
        self.autosaver.discard()
        self.mark_saved()
        if self.persistent:
            prefs.add_recent_file(self.settings, path)
            self.update_recent_menu()
        log.info("saved %s (%d points)", path, len(self.project))
        self.show_message(f"Saved {path.name}")
        return True

    def new_block_dialog(self) -> bool:
        """File ▸ New block from photographs: choose the photographs (in order); the neighbours become its pairs."""
        if not self.ask_save_changes():
            return False
        paths, _ = QFileDialog.getOpenFileNames(self, "New block from photographs", self.last_dir(), IMAGE_FILTER)
        return self.new_block([Path(p) for p in paths])

    def new_block(self, paths: list[Path]) -> bool:
        """A new, untitled block of ``paths`` (two or more photographs, in the order of their names)."""
        if len(paths) < 2:
            if paths:
                self.show_message("A block needs two or more photographs")
            return False
        problems = [f"{Path(p).name}: {problem}" for p in paths if (problem := unopenable_image(Path(p)))]
        if problems:
            self.show_message("Not a block: " + "; ".join(problems), 12000)
            return False
        self.block_mode.open_block(block_from_images(sorted(paths, key=str)))
        self.mark_dirty()
        self.show_message(f"New block of {len(paths)} photographs: measure the basic points G0..G3 in the first pair")
        return True

    # ---- photographs and points -------------------------------------------------------------
    def open_image_dialog(self, side: str) -> None:
        path, _ = QFileDialog.getOpenFileName(self, f"Open {side} image", self.last_dir(), IMAGE_FILTER)
        if path:
            self.set_image(side, Path(path))

    def set_image(self, side: str, path: Path | None) -> None:
        """Show another photograph on ``side`` — one undo step (Ctrl+Z brings the old one back).

        A file that is missing, empty, not an image or too large by its header replaces nothing:
        the shown photograph stays and the status bar says why.
        """
        if self.project.images.get(side) == path:
            self.load_side(side)  # same file again: reload it (it may have changed on disk)
            return
        problem = unopenable_image(path) if path is not None else None
        if problem:
            self.show_message(f"{Path(path).name} not opened as the {side} photograph: {problem}", 12000)
            return
        self.workspace.set_pending(None)  # a half-made pair on the old photograph means nothing on the new one
        self.push_edit(SetImageCommand, self.project, side, path)

    def import_points_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import point CSV", self.last_dir(),
                                              "Point CSV (*.csv);;All files (*)")
        if path:
            self.import_points(Path(path))

    def import_points(self, path: Path) -> bool:
        points = self._read(read_points_csv, path, f"Could not import {Path(path).name}")
        if points is None:
            return False
        self.workspace.set_pending(None)
        return self.push_edit(ReplacePointsCommand, self.project, points, f"Import {Path(path).name}") is None

    def export_points_dialog(self) -> None:
        path = self.ask_file_to_write("Export point CSV", "points.csv", "Point CSV (*.csv)", ".csv")
        if path:
            try:
                write_points_csv(path, self.project.points)
            except (OSError, ValueError) as exc:
                self.show_message(f"Could not export: {getattr(exc, 'message', None) or exc}")
                return
            self.show_message(f"Exported {len(self.project)} points to {Path(path).name}")

    def open_export_dialog(self) -> None:
        """File ▸ Export normal case: the workspace's project and its solution (the export solves nothing again)."""
        open_export_dialog(self, self.workspace.solution)

    def open_single_photo(self) -> None:
        """Tools ▸ Single photograph: the tool reads this window's workspace."""
        open_single_photo(self)

    def last_dir(self, name: str = "") -> str:
        """Where a file dialog opens: next to the project, else next to its photographs, else the home folder."""
        candidates = [self.project.path] + [self.project.images.get(side) for side in ("left", "right")]
        base = next((Path(c).parent for c in candidates if c is not None and Path(c).parent.is_dir()), Path.home())
        return str(base / name) if name else str(base)

    def update_recent_menu(self) -> None:
        self.recent_menu.clear()
        entries = prefs.recent_files(self.settings) if self.persistent else []
        for path in entries:
            action = self.recent_menu.addAction(str(path))
            action.triggered.connect(lambda _c=False, p=path: self.open_project(p))
        self.recent_menu.setEnabled(bool(entries))

    # ---- drag and drop ----------------------------------------------------------------------
    def on_files_dropped_on_pane(self, side: str, paths: list) -> None:
        images = [p for p in paths if is_image_file(p)]
        others = [p for p in paths if not is_image_file(p)]
        if len(images) == 1:
            self.set_image(side, Path(images[0]))
        elif images:
            self.undo_stack.beginMacro("Open photographs")  # one undo step for the pair
            self.set_image(side, Path(images[0]))
            self.set_image(other_side(side), Path(images[1]))
            self.undo_stack.endMacro()
        self.open_dropped(others)

    def open_dropped(self, paths: list) -> None:
        """Open dropped files: a project, a point CSV, or images (left first)."""
        for raw in paths:
            path = Path(raw)
            name = path.name.lower()
            if name.endswith(".json"):
                self.open_project(path)
            elif name.endswith(".csv"):
                self.import_points(path)
            elif is_image_file(path):
                side = "left" if self.project.images.get("left") is None else "right"
                self.set_image(side, path)
            else:
                self.show_message(f"{path.name}: not a project, point CSV or image")

    def dragEnterEvent(self, ev) -> None:  # Qt override
        if ev.mimeData().hasUrls():
            ev.acceptProposedAction()

    def dropEvent(self, ev) -> None:  # Qt override
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        if paths:
            ev.acceptProposedAction()
            self.open_dropped(paths)
