"""Recovery files (autosaves) and their owners, without Qt.

A window that autosaves a project writes two files into the recovery directory:

* ``NAME.recovery.apdesk.json`` — the project itself, by the ordinary atomic project writer;
* ``NAME.recovery.apdesk.json.info`` — one JSON object: the project file it belongs to (``null`` for an
  untitled project), the number of points and when it was written.

While the window lives it holds an exclusive ``flock`` on ``NAME.recovery.apdesk.json.owner``. The kernel
drops that lock when the process ends, however it ends (``kill -9`` included), so at start-up a recovery file
whose owner lock can be taken is *orphaned*: its window is gone and its work is offered for recovery. The
autosave of another window that still runs is never offered (nor touched).
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

from apdesk.io.atomic import write_text_atomic
from apdesk.project.model import Project

logger = logging.getLogger(__name__)

#: How every recovery file's name ends.
RECOVERY_SUFFIX = ".recovery.apdesk.json"
INFO_SUFFIX = ".info"
OWNER_SUFFIX = ".owner"


@dataclass(frozen=True)
class RecoveryEntry:
    """One autosave found in the recovery directory.

    Attributes
    ----------
    path : Path
        The recovery file (a complete project file).
    project_path : Path or None
        The project file it belongs to; ``None`` for a project that was never saved.
    points : int or None
        Number of points in it (``None``: not recorded, e.g. written by an older apdesk).
    saved_at : float
        When it was written (seconds since the epoch; the file's modification time).
    """

    path: Path
    project_path: Path | None
    points: int | None
    saved_at: float

    def describe(self) -> str:
        """One line for the operator: which project, when, how many points (then the project's folder)."""
        what = "an untitled project" if self.project_path is None else self.project_path.name
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.saved_at))
        count = "" if self.points is None else f", {self.points} point{'s' if self.points != 1 else ''}"
        where = "" if self.project_path is None else f" — in {self.project_path.parent}"
        return f"{what} — autosaved {when}{count}{where}"


def info_path(recovery: Path) -> Path:
    return recovery.with_name(recovery.name + INFO_SUFFIX)


def owner_path(recovery: Path) -> Path:
    return recovery.with_name(recovery.name + OWNER_SUFFIX)


def write_recovery(project: Project, recovery: Path) -> None:
    """Write ``project`` to ``recovery`` (atomically) and its description next to it; ``project.path`` is kept."""
    from apdesk.io.project_file import save_document  # a pair project or a block

    original_path = project.path
    try:
        recovery.parent.mkdir(parents=True, exist_ok=True)
        save_document(project, recovery)
    finally:
        project.path = original_path  # the recovery copy never becomes the document
    info = {"project": None if original_path is None else str(Path(original_path).resolve()),
            "points": len(project), "saved_at": time.time()}
    write_text_atomic(info_path(recovery), json.dumps(info) + "\n")
    logger.debug("autosaved %d points of %s to %s", len(project), original_path or "an untitled project", recovery)


def remove_recovery(recovery: Path) -> None:
    """Delete a recovery file and its description (the owner lock file is the owner's to remove)."""
    for path in (recovery, info_path(recovery)):
        try:
            path.unlink()
        except FileNotFoundError:
            pass
    logger.debug("autosave %s removed", recovery)


class OwnerLock:
    """The running window's claim on one recovery file (an exclusive ``flock``, released by the kernel on exit)."""

    def __init__(self) -> None:
        self.recovery: Path | None = None
        self._fd: int | None = None

    def claim(self, recovery: Path) -> bool:
        """Own ``recovery`` (releasing any other); False when another live process owns it."""
        recovery = Path(recovery)
        if self.recovery == recovery and self._fd is not None:
            return True
        self.release()
        recovery.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(owner_path(recovery), os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return False
        self._fd, self.recovery = fd, recovery
        return True

    def release(self) -> None:
        """Give up the claim; its lock file goes too when the recovery file is gone (saved or discarded).

        Unlocked before the lock file goes, so that a new claim of the same name finds it free.
        """
        if self._fd is not None:
            os.close(self._fd)
            if self.recovery is not None and not self.recovery.exists():
                owner_path(self.recovery).unlink(missing_ok=True)
        self._fd = self.recovery = None


def is_orphaned(recovery: Path) -> bool:
    """True when no live process holds the owner lock of ``recovery`` (its window is gone)."""
    try:
        fd = os.open(owner_path(recovery), os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:
        return True  # no lock file can be made: nobody can hold one either
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    finally:
        os.close(fd)  # also drops the probe's own lock
    return True


def recovery_entry(recovery: Path) -> RecoveryEntry | None:
    """The autosave ``recovery`` with its description (``None`` when it cannot be read)."""
    try:
        saved_at = recovery.stat().st_mtime
    except OSError:
        return None
    project_path, points = None, None
    try:
        info = json.loads(info_path(recovery).read_text(encoding="utf-8"))
        if isinstance(info.get("project"), str):
            project_path = Path(info["project"])
        if isinstance(info.get("points"), int):
            points = info["points"]
    except (OSError, ValueError, AttributeError):
        pass  # an autosave without (readable) description is still offered, as an untitled project
    return RecoveryEntry(recovery, project_path, points, saved_at)


#: A lock file younger than this is never swept: its window may be between creating and locking it.
STALE_LOCK_AGE_S = 60.0


def remove_stale_locks(directory: Path, min_age_s: float = STALE_LOCK_AGE_S) -> list[Path]:
    """Delete the lock files in ``directory`` that lock nothing: no recovery file beside them, no live owner.

    A window killed after its autosave went (saved under another name, discarded) leaves such a zero-byte
    ``….owner``; nothing else would ever remove it. Returns the files removed.
    """
    removed = []
    try:
        locks = sorted(Path(directory).glob("*" + RECOVERY_SUFFIX + OWNER_SUFFIX))
    except OSError:
        return removed
    for lock in locks:
        recovery = lock.with_name(lock.name[:-len(OWNER_SUFFIX)])
        try:
            if recovery.exists() or time.time() - lock.stat().st_mtime < min_age_s or not is_orphaned(recovery):
                continue
            lock.unlink()
        except OSError:
            continue
        removed.append(lock)
    if removed:
        logger.info("removed %d stale lock file(s) in %s", len(removed), directory)
    return removed


def orphaned_recoveries(directory: Path) -> list[RecoveryEntry]:
    """The autosaves in ``directory`` whose window is gone and that hold work not in their project file.

    Newest first. An autosave older than its project file (saved since) is not offered; it is left alone.
    """
    directory = Path(directory)
    try:
        candidates = sorted(directory.glob("*" + RECOVERY_SUFFIX))
    except OSError:
        return []
    found = []
    for recovery in candidates:
        if not recovery.is_file() or not is_orphaned(recovery):
            continue
        entry = recovery_entry(recovery)
        if entry is None:
            continue
        if entry.project_path is not None:
            try:
                if entry.project_path.stat().st_mtime >= entry.saved_at:
                    continue
            except OSError:
                pass  # the project file is gone: the autosave is all that is left
        found.append(entry)
    if found:
        logger.info("%d autosave(s) of closed windows in %s: %s", len(found), directory,
                    ", ".join(e.path.name for e in found))
    return sorted(found, key=lambda e: e.saved_at, reverse=True)
