"""Atomic file replacement that loses nothing: to other writers, to kill -9, to a full disk.

:func:`write_text_atomic` replaces a file in four steps:

1. **Clean up after the dead.** Temp files ``.NAME.*.tmp`` that writers of the same file left when they were
   killed, and a stale lock file, are removed (:func:`remove_stale_temp_files`). A writer holds an exclusive
   ``flock`` on its temp file from the moment it creates it until the rename, so a temp file whose lock can be
   taken belongs to a dead process — a live writer's is never touched (whatever its age, pid or host).
2. **Write a temp file** in the target's directory, flush and fsync it.
3. **Commit under the file's lock.** An exclusive ``flock`` on the sidecar ``.NAME.lock`` (holding the pid and
   host of the holder, for the message of whoever waits) serialises the commits of all apdesk processes on
   that file. Under it, when the caller gives the :class:`FileIdentity` the file had when it last read or
   wrote it, the file's identity *now* is compared with it (a compare-and-swap on device, inode, size and
   mtime): another writer in between (another apdesk, an editor) makes the save fail with
   :class:`ConcurrentWriteError` ``file_changed`` — nothing is written, nobody's work is overwritten
   silently. Then ``os.replace`` puts the temp file in place; the lock file is removed on release.
4. **Make the rename durable** (fsync of the directory).

On any failure the temp file and the lock file are removed and the old target (if any) is untouched; a kill -9
at any moment leaves the old or the new file complete, plus at most a temp file and a lock file that the next
save or load removes (step 1).

Writers of apdesk before this version did not lock their temp files: their leftovers are removed like a dead
writer's. Where ``flock`` is not available (Windows), ``msvcrt`` byte-range locks are used; the lock file then
stays after a save (an open file cannot be removed there).
"""

from __future__ import annotations

import errno
import logging
import os
import socket
import stat
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, NamedTuple

from apdesk.io.errors import ConcurrentWriteError

logger = logging.getLogger(__name__)

if os.name == "nt":  # pragma: no cover - no Windows runner
    import msvcrt
else:
    import fcntl

#: How long a save waits for another process's commit on the same file before giving up (seconds). A commit
#: holds the lock only for the compare and the rename (milliseconds); a longer wait means a stuck holder.
LOCK_WAIT_SECONDS = 10.0

TEMP_SUFFIX = ".tmp"
_NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL}
LOCK_SUFFIX = ".lock"


class FileIdentity(NamedTuple):
    """What tells one version of a file from another without reading it.

    An atomic replace gives the file a new inode; a write in place changes the size or mtime.
    """

    device: int
    inode: int
    size: int
    mtime_ns: int

    @classmethod
    def from_stat(cls, status: os.stat_result) -> "FileIdentity":
        return cls(status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns)


def file_identity(path: str | os.PathLike) -> FileIdentity | None:
    """The identity of the file at ``path`` now (links followed); ``None`` when there is none."""
    try:
        return FileIdentity.from_stat(os.stat(path))
    except FileNotFoundError:
        return None


def temp_prefix(path: str | os.PathLike) -> str:
    """Temp files of writers of ``path`` are named ``<temp_prefix><random>.tmp`` in its directory."""
    return f".{Path(path).name}."


def lock_path(path: str | os.PathLike) -> Path:
    """The sidecar lock file of ``path`` (exists only while a commit is under way, or after a kill)."""
    target = Path(path)
    return target.with_name(f".{target.name}{LOCK_SUFFIX}")


# ------------------------------------------------------------------ locks
def _try_lock(fd: int) -> bool | None:
    """Take an exclusive lock on the open file ``fd`` without waiting.

    True: taken; False: another holds one; None: this file system has no locks (some network mounts), so
    nothing can be known about other holders.
    """
    try:
        if os.name == "nt":  # pragma: no cover
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        else:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except (BlockingIOError, PermissionError):
        return False
    except OSError as exc:
        if exc.errno in _NO_LOCKS:
            return None
        raise
    return True


def _is_still(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd`` (and not a newer one, or nothing)."""
    try:
        now = os.stat(path, follow_symlinks=False)
    except OSError:
        return False
    opened = os.fstat(fd)
    return (now.st_dev, now.st_ino) == (opened.st_dev, opened.st_ino)


def _holder(lock: Path) -> str:
    try:
        text = lock.read_text(encoding="utf-8", errors="replace").split()
    except OSError:
        return "another process"
    if len(text) >= 2 and text[0].isdigit():
        return f"process {text[0]} on {text[1]}"
    return "another process"


def _acquire(lock: Path, target: Path) -> int:
    deadline = time.monotonic() + LOCK_WAIT_SECONDS
    pause = 0.001
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        try:
            locked = _try_lock(fd) is not False  # no locks on this file system: commit unserialised
            if locked and _is_still(fd, lock):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
                return fd
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)  # held by another, or a lock file its holder removed meanwhile: try again
        if time.monotonic() >= deadline:
            raise ConcurrentWriteError(
                "file_locked", f"{target}: {_holder(lock)} has been saving this file for more than "
                               f"{LOCK_WAIT_SECONDS:g} s and has not finished; nothing was saved — try again, or "
                               f"save under another name")
        time.sleep(pause)
        pause = min(2 * pause, 0.05)


def _release(fd: int, lock: Path) -> None:
    try:
        os.unlink(lock)  # while still holding it: a waiter that opened this file sees it is gone and retries
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def exclusive_write_lock(path: str | os.PathLike) -> Iterator[None]:
    """Hold the commit lock of ``path`` (the sidecar :func:`lock_path`) for the ``with`` block.

    Waits up to :data:`LOCK_WAIT_SECONDS` for another holder, then raises :class:`ConcurrentWriteError`
    ``file_locked`` naming it (pid and host). A holder killed while holding it frees it at once (the kernel
    drops its ``flock``); its lock file is removed by the next holder or by :func:`remove_stale_temp_files`.

    Raises
    ------
    ConcurrentWriteError
        ``file_locked``.
    OSError
        The lock file cannot be created (a read-only directory: the save could not be written either).
    """
    target = Path(path)
    lock = lock_path(target)
    fd = _acquire(lock, target)
    try:
        yield
    finally:
        _release(fd, lock)


# ------------------------------------------------------------------ clean-up
def _remove_if_abandoned(path: Path) -> bool:
    """Remove ``path`` if it is a regular file whose lock nobody holds (its writer is dead)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOFOLLOW", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode) or _try_lock(fd) is not True or not _is_still(fd, path):
            return False
        os.unlink(path)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def remove_stale_temp_files(path: str | os.PathLike) -> list[Path]:
    """Remove what dead writers of ``path`` left beside it: temp files ``.NAME.*.tmp`` and the lock file.

    Only files nobody holds a lock on are removed: a live writer locks its temp file from creation to rename,
    a committing one the lock file. Best effort and quiet: a folder that cannot be listed or written is left as
    it is (a read-only folder: the reader still reads).

    Returns
    -------
    list of Path
        The files removed.
    """
    target = Path(path)
    directory = target.parent
    prefix = temp_prefix(target)
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    candidates = [directory / name for name in names
                  if name.startswith(prefix) and name.endswith(TEMP_SUFFIX) and len(name) > len(prefix + TEMP_SUFFIX)]
    lock = lock_path(target)
    if lock.name in names:
        candidates.append(lock)
    removed = [candidate for candidate in candidates if _remove_if_abandoned(candidate)]
    if removed:
        logger.info("removed what a dead writer of %s left: %s", target, ", ".join(p.name for p in removed))
    return removed


# ------------------------------------------------------------------ the writer
def _create_live_temp(target: Path, directory: Path) -> tuple[int, str]:
    """A new temp file beside ``target``, locked (so that no clean-up takes it for a dead writer's)."""
    attempts = 0
    while True:
        fd, name = tempfile.mkstemp(prefix=temp_prefix(target), suffix=TEMP_SUFFIX, dir=directory)
        attempts += 1
        # (a file system whose inodes do not hold still would fail the check every time: take the 8th as it is)
        if (_try_lock(fd) is not False and _is_still(fd, Path(name))) or attempts == 8:
            return fd, name
        os.close(fd)  # a clean-up took it in the instant between creation and lock, and removes it


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8", newline: str = "\n",
                      expected: FileIdentity | None = None) -> FileIdentity:
    """Replace ``path`` by ``text`` atomically; refuse when another writer changed it since ``expected``.

    Parameters
    ----------
    path : path-like
        Target file. Its directory must exist.
    text : str
        Full new content.
    encoding, newline : str
        Passed to the text writer (``newline="\\n"`` writes LF on every platform).
    expected : FileIdentity, optional
        The file's identity when the caller last read or wrote it. When given and the file exists with
        another identity at the moment of the commit, nothing is written. ``None``: replace whatever is there
        (a new file, Save As over a file the user chose).

    Returns
    -------
    FileIdentity
        The identity of the file written (pass it as ``expected`` next time).

    Raises
    ------
    ConcurrentWriteError
        ``file_changed`` (another writer since ``expected``), ``file_locked`` (a commit of another process that
        does not end); the old file is then intact.
    OSError
        When the temp file cannot be written or renamed; the old file is then intact.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    remove_stale_temp_files(target)
    fd, tmp_name = _create_live_temp(target, directory)
    try:
        # mkstemp creates 0600; keep the old file's mode, else the usual 0644
        try:
            mode = os.stat(target).st_mode & 0o7777
        except OSError:
            mode = 0o644
        try:
            os.chmod(tmp_name, mode)
        except OSError:
            pass
        with os.fdopen(fd, "w", encoding=encoding, newline=newline, closefd=False) as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        with exclusive_write_lock(target):
            if expected is not None:
                current = file_identity(target)
                if current is not None and current != expected:
                    logger.warning("%s changed on disk since it was read or written here: not replaced", target)
                    raise ConcurrentWriteError(
                        "file_changed", f"{target}: changed on disk since this project was opened or last saved "
                                        f"(by another apdesk window or another program); not saved, so that "
                                        f"neither version is lost — save under another name (Save As) to keep "
                                        f"this one, or reopen the file to see the other")
            os.replace(tmp_name, target)
            written = FileIdentity.from_stat(os.stat(target))
    except BaseException:
        try:
            os.unlink(tmp_name)
        except OSError:
            pass
        raise
    finally:
        os.close(fd)
    _fsync_directory(directory)
    logger.debug("wrote %s atomically (%d characters)", target, len(text))
    return written


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable (POSIX); silently skipped where directories cannot be opened."""
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)
