"""Writing the products of a normal-case export into one directory, all-or-nothing, recoverable after a kill.

:class:`OutputSet` writes every file under a temporary name inside the output directory and makes them visible
under their final names only at :meth:`OutputSet.commit`. Only fixed plain file names are written, so nothing
outside the directory is ever touched.

The commit works like a database's (write-ahead journal, redo or undo on recovery):

1. *Writing.* Every product goes to ``.<stem>.partial-<token><ext>`` and is fsynced. ``<token>`` is
   ``p<pid>-<random>``; the process first creates ``.apdesk-export-<token>.owner`` (pid, host, process start
   time) and holds an exclusive ``flock`` on it for its lifetime, so another process can tell a live export
   from a dead one. Visible state: the old outputs, untouched. A kill here leaves only hidden files of a dead
   owner, which the next export into the directory removes.
2. *Journal* (the commit point). Under an exclusive ``flock`` of the directory (commits into one directory are
   serialised), ``.apdesk-export-<token>.journal`` is written atomically (temporary file, fsync, rename, fsync of
   the directory). It names every product with the identity (inode, size, mtime) of its new file and of the old
   file it replaces. From now on the new set exists completely and durably.
3. *Backups.* Each old file gets a second name ``.<stem>.previous-<token><ext>`` (a hard link: the old file
   stays visible); the old ``normal_case.json`` is then unlinked, so that during the renames no
   ``normal_case.json`` claims a complete export.
4. *Renames.* Each new file is renamed over its final name, ``normal_case.json`` last. Its presence again
   marks a complete export.
5. *Cleanup.* The backups, then the journal are removed; then the owner file.

Recovery (:func:`recover_output_directory`, run by every :class:`OutputSet` before it writes and again before
it commits): for each journal of a dead owner, if every new file is still found (by identity, at its temporary
or its final name), the commit is completed (*redo*: remaining renames, then backups dropped) — the state a
kill anywhere after step 2 leads to; otherwise, or when the journal says the commit was abandoned (a failed
rename reported to the user), the old set is restored from the backups (*undo*). Either way the directory ends
with all old or all new files, never a mix, never neither; then the dead owner's temporary files are removed.
Files of a live export (its owner lock held, or its pid alive on this host with the recorded start time) and
of exports on other hosts are never touched.

A failure reported while committing (a rename refused, the disk full) undoes the commit in-process: the
directory is as it was, and the error names the directory (``no space left on device`` for ``ENOSPC``).

:func:`export_normal_case_pair` is the whole export used by the CLI, the GUI worker and the benchmark.

Test-only hook: with the environment variable ``APDESK_TEST_COMMIT_DELAY=SECONDS`` every step of writing and
committing announces itself on stderr (``apdesk-test-checkpoint <step>``) and then pauses, so that the
fault-injection tests (``tests/test_faults_export.py``) land their ``kill -9`` exactly in a chosen step. It is
never set in normal use.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import os
import re
import secrets
import socket
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterable

import cv2
import numpy as np

from apdesk.errors import ApdeskError
from apdesk.export.anaglyph import anaglyph, side_by_side
from apdesk.export.normal_case_pair import NormalCasePair
from apdesk.export.resample import ExportCancelled, warp_to_normal_case

logger = logging.getLogger(__name__)

#: PNG compression level of every exported PNG (zlib 0-9; 1 = fast, as the benchmark baseline).
PNG_COMPRESSION = 1

IMAGE_FORMATS = ("png", "tif")

NORMAL_CASE_JSON = "normal_case.json"

#: Test-only (see the module docstring): seconds to pause at every write and commit step.
TEST_COMMIT_DELAY_ENV = "APDESK_TEST_COMMIT_DELAY"

#: How long a commit waits for another process's commit into the same directory to finish.
COMMIT_LOCK_TIMEOUT_S = 60.0

#: Hidden files of apdesk versions without owner records are treated as dead only when older than this.
LEGACY_LEFTOVER_AGE_S = 3600.0

#: An owner file younger than this whose record is still empty is being created, not dead.
OWNER_RECORD_GRACE_S = 10.0

_JOURNAL_FORMAT = "apdesk-export-commit"
_CONTROL_PREFIX = ".apdesk-export-"
_TOKEN_PATTERN = r"p\d+-[0-9a-f]{8}"
_LEGACY_TOKEN_PATTERN = r"[0-9a-f]{8}"
_PRODUCT_FILE = re.compile(rf"^\.(?P<stem>.+)\.(?P<kind>partial|previous)-(?P<token>{_TOKEN_PATTERN}|"
                           rf"{_LEGACY_TOKEN_PATTERN})(?P<suffix>\.[^.]*)?$")
_CONTROL_FILE = re.compile(rf"^\.apdesk-export-(?P<token>{_TOKEN_PATTERN})\.(?P<kind>owner|journal|journal\.tmp)$")
_LEGACY_PROBE_FILE = re.compile(r"^\.apdesk-write-test-[A-Za-z0-9_]+$")


class ExportError(ApdeskError):
    """A product could not be written (disk full, permission, bad directory); ``code`` names the class.

    ``errno`` is the operating system's error number when one caused it (``errno.ENOSPC`` for a full disk).
    """

    def __init__(self, code: str, message: str, errno: int | None = None):
        super().__init__(code, message)
        self.errno = errno


def output_names(fmt: str = "png", with_side_by_side: bool = False, homographies_only: bool = False, *,
                 with_normal: bool = True, with_anaglyph: bool = True) -> list[str]:
    """The file names an export writes, in commit order (the JSON last).

    ``with_normal`` / ``with_anaglyph`` ``False`` leave out the two normal-case images / the anaglyph (a batch
    asked for some products only); every file written is the same bytes as in the whole export."""
    if homographies_only:
        return [NORMAL_CASE_JSON]
    names = [f"left_normal.{fmt}", f"right_normal.{fmt}"] if with_normal else []
    if with_anaglyph:
        names.append("anaglyph.png")
    if with_side_by_side:
        names.append(f"side_by_side.{fmt}")
    return names + [NORMAL_CASE_JSON]


# ---------------------------------------------------------------------------------------------------------------
# who owns a hidden file: pid, host, process start time, and a lock held for the owner's lifetime
# ---------------------------------------------------------------------------------------------------------------


def _process_start_time(pid: int) -> int | None:
    """Start time of ``pid`` in clock ticks since boot (``/proc/<pid>/stat`` field 22); None where unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        return int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


def _process_is_running(pid: int, start_time: int | None) -> bool:
    """True when ``pid`` runs on this host and (where known) started at ``start_time``; a zombie is dead."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rsplit(b")", 1)[1].split()
        if fields[0] in (b"Z", b"X"):
            return False
    except (OSError, IndexError):
        return True
    current = _process_start_time(pid)
    return start_time is None or current is None or current == start_time


@dataclass(frozen=True)
class ExportOwner:
    """The process that owns an export's hidden files (recorded in its owner file and journal)."""

    pid: int
    host: str
    start_time: int | None

    @classmethod
    def this_process(cls) -> "ExportOwner":
        return cls(os.getpid(), socket.gethostname(), _process_start_time(os.getpid()))

    def to_json_dict(self) -> dict[str, Any]:
        return {"pid": self.pid, "host": self.host, "start_time": self.start_time}

    @classmethod
    def from_json_dict(cls, obj: Any) -> "ExportOwner | None":
        try:
            start = obj.get("start_time")
            return cls(int(obj["pid"]), str(obj["host"]), None if start is None else int(start))
        except (AttributeError, KeyError, TypeError, ValueError):
            return None

    def is_running(self) -> bool:
        """True unless this owner is known dead; an owner on another host counts as running (it cannot be
        checked from here, and its files are never touched)."""
        if self.host != socket.gethostname():
            return True
        return _process_is_running(self.pid, self.start_time)


def _lock_nonblocking(fd: int) -> bool | None:
    """``flock(LOCK_EX | LOCK_NB)``: True if taken, False if another holds it, None if locks are unsupported."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    except OSError:
        return None


class _DeadOwner:
    """The claimed owner file of a dead export (locked by us until :meth:`release`), or none at all."""

    def __init__(self, path: Path, fd: int | None):
        self.path, self.fd = path, fd

    def release(self) -> None:
        """Remove the owner file (its export is dealt with) and drop the lock."""
        if self.fd is not None:
            _unlink_quietly(self.path)
            os.close(self.fd)
            self.fd = None


def _claim_dead_owner(owner_path: Path) -> _DeadOwner | None:
    """The owner of ``owner_path``'s export if it is dead (its file locked by us), None if it is or may be alive.

    An owner file that does not exist means its export ended: the owner creates it before any other file and
    removes it last.
    """
    try:
        fd = os.open(owner_path, os.O_RDONLY)
    except FileNotFoundError:
        return _DeadOwner(owner_path, None)
    except OSError:
        return None
    try:
        taken = _lock_nonblocking(fd)
        if taken is False:
            os.close(fd)
            return None
        raw = os.pread(fd, 65536, 0)
        try:
            owner = ExportOwner.from_json_dict(json.loads(raw.decode("utf-8")))
        except (UnicodeDecodeError, ValueError):
            owner = None
        if owner is None:  # empty or broken: being created right now, or left by a kill while being created
            young = time.time() - os.fstat(fd).st_mtime < OWNER_RECORD_GRACE_S
            if young or taken is None:
                os.close(fd)
                return None
        elif owner.is_running():  # lock free (or unsupported) yet the process is there: leave it alone
            os.close(fd)
            return None
        return _DeadOwner(owner_path, fd)
    except OSError:
        os.close(fd)
        return None


class _DirectoryLock:
    """An exclusive ``flock`` on the output directory: commits and recoveries into one directory take turns.

    Where the file system has no ``flock`` (some network mounts) the lock is a no-op; the owner locks still
    keep every export's files safe from the others.
    """

    def __init__(self, directory: Path):
        self.directory = directory
        self.fd: int | None = None

    def acquire(self, timeout: float | None) -> bool:
        """Take the lock, waiting up to ``timeout`` seconds (None: do not wait); False if not taken."""
        try:
            fd = os.open(self.directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        except OSError:  # a directory that cannot be opened cannot be locked either
            return True
        deadline = time.monotonic() + (timeout or 0.0)
        while True:
            taken = _lock_nonblocking(fd)
            if taken is not False:
                self.fd = fd
                return True
            if timeout is None or time.monotonic() >= deadline:
                os.close(fd)
                return False
            time.sleep(0.02)

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = None


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _checkpoint(step: str) -> None:
    """Test-only hook (see the module docstring): announce ``step`` on stderr and pause."""
    delay = os.environ.get(TEST_COMMIT_DELAY_ENV)
    if not delay:
        return
    sys.stderr.write(f"apdesk-test-checkpoint {step}\n")
    sys.stderr.flush()
    time.sleep(float(delay))


# ---------------------------------------------------------------------------------------------------------------
# the commit journal and its recovery
# ---------------------------------------------------------------------------------------------------------------


def _identity(path: Path) -> list[int] | None:
    """``[inode, size, mtime_ns]`` of ``path`` (not following a symlink), kept by rename and hard link."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return [st.st_ino, st.st_size, st.st_mtime_ns]


def _journal_path(directory: Path, token: str) -> Path:
    return directory / f"{_CONTROL_PREFIX}{token}.journal"


def _owner_path(directory: Path, token: str) -> Path:
    return directory / f"{_CONTROL_PREFIX}{token}.owner"


def _write_journal(directory: Path, token: str, doc: dict[str, Any]) -> None:
    """Write the journal atomically and durably (temporary name, fsync, rename, fsync of the directory)."""
    final = _journal_path(directory, token)
    tmp = final.with_name(final.name + ".tmp")
    data = (json.dumps(doc, indent=1) + "\n").encode("utf-8")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
    except BaseException:
        _unlink_quietly(tmp)
        raise
    _fsync_directory(directory)


def _read_journal(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != _JOURNAL_FORMAT or not isinstance(doc.get("entries"), list):
        return None
    for entry in doc["entries"]:
        if not isinstance(entry, dict) or not all(isinstance(entry.get(k), str) and entry[k] and "/" not in entry[k]
                                                  for k in ("name", "partial", "backup")):
            return None
    return doc


def _replay_journal(directory: Path, doc: dict[str, Any]) -> str:
    """Complete (``"completed"``) or undo (``"restored"``) the commit a journal describes; idempotent.

    The new set is completed when the journal's decision is ``commit`` and every new file is still found by its
    identity, at its temporary or its final name; otherwise every old file found at its backup name goes back
    to its final name and every new file is removed. A final name that holds neither the old nor the new file
    (put there by someone after the kill) is left as it is. The journal is removed last, so that a kill during
    the replay leaves it for the next replay.
    """
    entries = doc["entries"]
    where_new, where_old = [], []
    for entry in entries:
        final, partial, backup = (directory / entry[k] for k in ("name", "partial", "backup"))
        new, old = entry.get("new"), entry.get("old")
        where_new.append(partial if new and _identity(partial) == new else final if new and _identity(final) == new
                         else None)
        where_old.append(None if not old else backup if _identity(backup) == old else
                         final if _identity(final) == old else None)
    forward = doc.get("decision") == "commit" and all(w is not None for w in where_new)
    for entry, new_at, old_at in zip(entries, where_new, where_old):
        final, partial, backup = (directory / entry[k] for k in ("name", "partial", "backup"))
        now = _identity(final)
        if now is not None and now != entry.get("new") and now != entry.get("old"):
            continue  # someone put another file there since: theirs, never replaced
        if forward:
            if new_at == partial:
                os.replace(partial, final)
        elif old_at == backup:
            os.replace(backup, final)  # atomically over the new file, if that was already in place
        elif new_at == final:
            os.unlink(final)
    _fsync_directory(directory)
    for entry in entries:
        for key in ("backup", "partial"):
            _unlink_quietly(directory / entry[key])
    return "completed" if forward else "restored"


@dataclass
class RecoveryReport:
    """What :func:`recover_output_directory` did.

    ``completed`` / ``restored``: tokens of interrupted commits whose new set was completed / whose old set was
    restored; ``removed``: hidden files of dead exports deleted; ``live``: tokens of running exports (or of
    other hosts, or of undecidable age) whose files were left alone.
    """

    completed: list[str] = field(default_factory=list)
    restored: list[str] = field(default_factory=list)
    removed: list[Path] = field(default_factory=list)
    live: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.completed or self.restored or self.removed)


def recover_output_directory(directory: str | os.PathLike, *, exclude_token: str | None = None,
                             wait: float | None = None) -> RecoveryReport:
    """Finish or undo the interrupted commits of dead exports in ``directory``, then remove their leftovers.

    Parameters
    ----------
    directory : path-like
        An output directory (missing: nothing to do).
    exclude_token : str, optional
        The caller's own export (never treated as someone else's leftover).
    wait : float, optional
        Seconds to wait for a commit of another process into the directory to finish; by default, when another
        commit is running, nothing is done (that process recovers the directory itself).

    Returns
    -------
    RecoveryReport

    Raises
    ------
    ExportError
        ``bad_output`` when an interrupted commit of a dead export cannot be completed or undone (e.g. the
        directory became read-only): committing on top of it could leave a mix.
    """
    directory = Path(directory)
    report = RecoveryReport()
    if not directory.is_dir():
        return report
    lock = _DirectoryLock(directory)
    if not lock.acquire(wait):
        return report
    try:
        _recover_locked(directory, exclude_token, report)
    finally:
        lock.release()
    if report:
        logger.warning("%s: interrupted exports recovered: %d completed, %d restored, %d leftovers removed",
                       directory, len(report.completed), len(report.restored), len(report.removed))
    return report


def _recover_locked(directory: Path, exclude_token: str | None, report: RecoveryReport) -> None:
    groups: dict[str, list[Path]] = {}
    probes: list[Path] = []
    try:
        names = os.listdir(directory)
    except OSError:
        return
    for name in names:
        match = _PRODUCT_FILE.match(name) or _CONTROL_FILE.match(name)
        if match:
            groups.setdefault(match["token"], []).append(directory / name)
        elif _LEGACY_PROBE_FILE.match(name):
            probes.append(directory / name)
    for token, files in sorted(groups.items()):
        if token == exclude_token:
            continue
        if re.fullmatch(_LEGACY_TOKEN_PATTERN, token):
            _recover_legacy_group(directory, token, files, report)
            continue
        owner = _claim_dead_owner(_owner_path(directory, token))
        if owner is None:
            report.live.append(token)
            continue
        try:
            journal = _journal_path(directory, token)
            if journal.exists():
                doc = _read_journal(journal)
                if doc is None:  # unreadable: never guess about someone's outputs; leave every file as it is
                    report.live.append(token)
                    continue
                try:
                    outcome = _replay_journal(directory, doc)
                except OSError as exc:
                    raise ExportError("bad_output", f"{directory}: an interrupted export (process {token}) cannot be "
                                                    f"recovered ({exc.strerror or exc}); fix the directory and export "
                                                    "again", exc.errno) from None
                (report.completed if outcome == "completed" else report.restored).append(token)
                _unlink_quietly(journal)
            for path in files:
                if path.name.endswith(".owner"):
                    continue
                kind = _PRODUCT_FILE.match(path.name)
                if kind and kind["kind"] == "previous" and not (directory / (kind["stem"] + (kind["suffix"] or ""))
                                                                ).exists():
                    _replace_quietly(path, directory / (kind["stem"] + (kind["suffix"] or "")))  # never lose it
                elif _unlink_quietly(path):
                    report.removed.append(path)
            _fsync_directory(directory)
        finally:
            owner.release()
    for probe in probes:
        if _older_than(probe, LEGACY_LEFTOVER_AGE_S) and _unlink_quietly(probe):
            report.removed.append(probe)


def _older_than(path: Path, seconds: float) -> bool:
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return time.time() - max(st.st_mtime, st.st_ctime) > seconds


def _recover_legacy_group(directory: Path, token: str, files: list[Path], report: RecoveryReport) -> None:
    """Leftovers of an apdesk version without journal (token of 8 hex digits, no owner record).

    That version moved every old file to ``.previous-`` first, then renamed the new files, the JSON last. So:
    backups beside a new ``normal_case.json`` (its temporary file gone) mean the commit was complete — drop the
    backups; backups beside the JSON's temporary file mean it was not — put the backups back and remove the new
    files. Only groups untouched for :data:`LEGACY_LEFTOVER_AGE_S` are taken as dead.
    """
    if not all(_older_than(path, LEGACY_LEFTOVER_AGE_S) for path in files):
        report.live.append(token)
        return
    partials, backups = {}, {}
    for path in files:
        match = _PRODUCT_FILE.match(path.name)
        final = match["stem"] + (match["suffix"] or "")
        (partials if match["kind"] == "partial" else backups)[final] = path
    json_committed = NORMAL_CASE_JSON not in partials and (directory / NORMAL_CASE_JSON).exists()
    try:
        if backups and not json_committed:
            for final, backup in backups.items():
                os.replace(backup, directory / final)
        for path in [*partials.values(), *(backups.values() if json_committed else ())]:
            if _unlink_quietly(path):
                report.removed.append(path)
    except OSError as exc:
        raise ExportError("bad_output", f"{directory}: an interrupted export cannot be recovered "
                                        f"({exc.strerror or exc}); fix the directory and export again",
                          exc.errno) from None
    if backups:
        (report.completed if json_committed else report.restored).append(token)
    _fsync_directory(directory)


# ---------------------------------------------------------------------------------------------------------------
# the set of outputs of one export
# ---------------------------------------------------------------------------------------------------------------


def _no_space_error(directory: Path, doing: str, exc: OSError) -> ExportError:
    free = ""
    try:
        st = os.statvfs(directory)
        free = f"; {st.f_bavail * st.f_frsize / 1e6:.1f} MB free"
    except OSError:
        pass
    return ExportError("write_failed", f"{directory}: no space left on device ({doing}{free}); the directory is as "
                                       "it was", errno.ENOSPC)


def _write_error(directory: Path, name: str, exc: OSError) -> ExportError:
    """One clear line for a failed write of product ``name``: the directory and the reason, never a temp name."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return _no_space_error(directory, f"writing {name}", exc)
    return ExportError("write_failed", f"{directory / name}: cannot be written ({exc.strerror or exc})", exc.errno)


class OutputSet:
    """A group of files written into ``directory`` that appear together or not at all (see the module docstring).

    Use as a context manager: leaving the block with an exception removes every temporary file;
    call :meth:`commit` at the end of a successful block. Creating it recovers what dead exports left in the
    directory (:attr:`recovered`).

    ``encoders`` > 0: :meth:`write_image` hands the encoding (and the write and fsync of its file) to that many
    threads of the set and returns at once, so that an image is encoded while the caller makes the next one
    (OpenCV's encoders release the GIL; the bytes are the same). The caller must not change the array afterwards.
    :meth:`commit` first waits for every image and raises the first encoding error (nothing is then committed);
    :meth:`abort` (leaving the block with an exception) waits for them too before it removes the temporary files,
    so that no encoder writes one after it. The batch's tasks use two: the tail of a batch, where one worker
    is idle, and the fsync waits are then filled. Default 0: every image is written before ``write_image``
    returns.
    """

    def __init__(self, directory: str | os.PathLike, *, encoders: int = 0):
        self.directory = Path(directory)
        self._encoders = max(0, int(encoders))
        self._pool: ThreadPoolExecutor | None = None
        self._encoding: list[Future] = []
        if self.directory.exists() and not self.directory.is_dir():
            raise ExportError("bad_output", f"{self.directory}: exists and is not a directory")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ExportError("bad_output", f"{self.directory}: cannot create the output directory "
                                            f"({exc.strerror or exc})") from None
        self.owner = ExportOwner.this_process()
        self._token = f"p{self.owner.pid}-{secrets.token_hex(4)}"
        self._owner_fd: int | None = None
        self._pending: dict[str, Path] = {}
        self.committed: list[Path] = []
        self._claim_ownership()  # a read-only directory is named now, before any work
        try:
            self.recovered = recover_output_directory(self.directory, exclude_token=self._token)
        except BaseException:
            self._release_ownership()
            raise
        _checkpoint("started")

    @property
    def token(self) -> str:
        """``p<pid>-<random>``: the mark of this export's hidden files."""
        return self._token

    def _claim_ownership(self) -> None:
        path = _owner_path(self.directory, self._token)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise _no_space_error(self.directory, "starting the export", exc) from None
            raise ExportError("bad_output", f"{self.directory}: cannot write into the output directory "
                                            f"({exc.strerror or exc})", exc.errno) from None
        self._owner_fd = fd
        try:
            _lock_nonblocking(fd)
            os.write(fd, (json.dumps(self.owner.to_json_dict()) + "\n").encode("utf-8"))
        except OSError as exc:
            self._release_ownership()
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise _no_space_error(self.directory, "starting the export", exc) from None
            raise ExportError("bad_output", f"{self.directory}: cannot write into the output directory "
                                            f"({exc.strerror or exc})", exc.errno) from None

    def _release_ownership(self) -> None:
        if self._owner_fd is not None:
            _unlink_quietly(_owner_path(self.directory, self._token))
            os.close(self._owner_fd)
            self._owner_fd = None

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None or self._pending:
            self.abort()
        self._release_ownership()

    def final_path(self, name: str) -> Path:
        if not name or os.sep in name or (os.altsep and os.altsep in name) or name in (".", ".."):
            raise ValueError(f"not a plain file name: {name!r}")
        return self.directory / name

    def temp_path(self, name: str) -> Path:
        """A temporary path in the directory; it keeps the extension (the encoder is chosen by it)."""
        final = self.final_path(name)
        return final.with_name(f".{final.stem}.partial-{self._token}{final.suffix}")

    def backup_path(self, name: str) -> Path:
        """The second name of the previous file of that name during :meth:`commit` (kept until it is done)."""
        final = self.final_path(name)
        return final.with_name(f".{final.stem}.previous-{self._token}{final.suffix}")

    def write_image(self, name: str, image: np.ndarray, bgr: bool = False) -> None:
        """Write an image (RGB order unless ``bgr``); PNG with :data:`PNG_COMPRESSION`; fsynced (with
        ``encoders``: by one of the set's threads, finished by :meth:`commit`)."""
        tmp = self.temp_path(name)
        self._pending[name] = tmp
        if self._encoders:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self._encoders, thread_name_prefix="apdesk-encode")
            self._encoding.append(self._pool.submit(self._write_image_file, name, tmp, image, bgr))
            return
        self._write_image_file(name, tmp, image, bgr)

    def _write_image_file(self, name: str, tmp: Path, image: np.ndarray, bgr: bool) -> None:
        colour = image.ndim == 3 and image.shape[2] == 3
        try:
            if tmp.suffix in (".tif", ".tiff"):
                # tifffile with deflate: readable without extra codecs (OpenCV would write LZW)
                _encode_tiff(tmp, image[..., ::-1] if colour and bgr else image)
            else:
                if colour and not bgr:
                    image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
                _encode_to_file(tmp, image, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
        except OSError as exc:
            raise _write_error(self.directory, name, exc) from None
        _checkpoint(f"wrote {name}")

    def _finish_encoding(self, *, raise_error: bool = True) -> None:
        """Wait for every image the encoders still work on; then raise the first error (``raise_error``)."""
        error: BaseException | None = None
        for future in self._encoding:
            try:
                future.result()
            except BaseException as exc:  # noqa: BLE001 - raised below, after every encoder has stopped
                error = error or exc
        self._encoding.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if error is not None and raise_error:
            raise error

    def write_json(self, name: str, obj: Any) -> None:
        tmp = self.temp_path(name)
        self._pending[name] = tmp
        # one top-level key per line, each value by the C encoder (indent= would take the pure-Python one: 4x slower)
        lines = (f" {json.dumps(str(k))}: {json.dumps(v, allow_nan=False)}" for k, v in obj.items())
        text = "{\n" + ",\n".join(lines) + "\n}\n"
        try:
            _write_bytes_durably(tmp, text.encode("utf-8"))
        except OSError as exc:
            raise _write_error(self.directory, name, exc) from None
        _checkpoint(f"wrote {name}")

    def write_file(self, name: str, fill: Callable[[BinaryIO], None]) -> None:
        """Write a product by ``fill(fh)`` into a binary file opened here (a stream of any size); fsynced.

        For products that are neither an image nor JSON (a PLY point cloud, a world file, a TIFF with tags).
        """
        tmp = self.temp_path(name)
        self._pending[name] = tmp
        try:
            with open(tmp, "wb") as fh:
                fill(fh)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise _write_error(self.directory, name, exc) from None
        _checkpoint(f"wrote {name}")

    def commit(self, order: Iterable[str] | None = None) -> list[Path]:
        """Make all written files visible under their final names (``order`` first, the rest after, JSON last).

        All or nothing (the protocol of the module docstring): when a step fails the commit is undone and
        :class:`ExportError` is raised — the directory is as it was; a kill at any moment leaves a state that
        :func:`recover_output_directory` completes or undoes.
        """
        self._finish_encoding()
        names = list(order) if order is not None else []
        names += [n for n in self._pending if n not in names]
        names = [n for n in names if n in self._pending]
        names.sort(key=lambda n: n == NORMAL_CASE_JSON)
        for name in names:
            if self.final_path(name).is_dir():
                raise ExportError("bad_output", f"{self.final_path(name)}: is a directory; remove it or choose "
                                                f"another output directory")
        lock = _DirectoryLock(self.directory)
        if not lock.acquire(COMMIT_LOCK_TIMEOUT_S):
            logger.warning("%s: another export holds the directory's commit lock", self.directory)
            raise ExportError("busy_output", f"{self.directory}: another export has been committing into this "
                                             f"directory for {COMMIT_LOCK_TIMEOUT_S:.0f} s; try again")
        try:
            _recover_locked(self.directory, self._token, self.recovered)
            self._refuse_beside_a_pending_commit()
            self._commit_locked(names)
        finally:
            lock.release()
        for name in names:
            del self._pending[name]
            self.committed.append(self.final_path(name))
        self._release_ownership()
        logger.debug("committed %s in %s", ", ".join(names), self.directory)
        return list(self.committed)

    def _refuse_beside_a_pending_commit(self) -> None:
        """A commit of an export that is alive or cannot be judged from here (another host) is unfinished in the
        directory: committing now could let its recovery later put its old files over ours."""
        for token in self.recovered.live:
            journal = _journal_path(self.directory, token)
            if journal.exists():
                doc = _read_journal(journal) or {}
                owner = ExportOwner.from_json_dict(doc.get("owner"))
                who = f"process {owner.pid} on {owner.host}" if owner else f"export {token}"
                raise ExportError("busy_output", f"{self.directory}: an unfinished commit of {who} is in this "
                                                 f"directory ({journal.name}); export elsewhere, or let it finish")

    def _commit_locked(self, names: list[str]) -> None:
        entries = []
        for name in names:
            final, partial, backup = self.final_path(name), self._pending[name], self.backup_path(name)
            entries.append({"name": name, "partial": partial.name, "backup": backup.name,
                            "new": _identity(partial), "old": _identity(final)})
        doc = {"format": _JOURNAL_FORMAT, "version": 1, "owner": self.owner.to_json_dict(), "decision": "commit",
               "entries": entries}
        step = "writing the commit journal"
        try:
            _checkpoint("journal")
            _write_journal(self.directory, self._token, doc)
        except OSError as exc:
            raise self._commit_error(step, exc) from None
        except BaseException:  # Ctrl+C / SIGTERM: nothing visible has changed; no commit without the caller
            _unlink_quietly(_journal_path(self.directory, self._token))
            raise
        try:
            for entry in entries:
                if entry["old"] is not None:
                    step = f"keeping the previous {entry['name']}"
                    _checkpoint(f"backup {entry['name']}")
                    _keep_second_name(self.directory / entry["name"], self.directory / entry["backup"])
            _fsync_directory(self.directory)
            json_entry = entries[-1]
            if json_entry["name"] == NORMAL_CASE_JSON and json_entry["old"] is not None:
                _checkpoint(f"hide {NORMAL_CASE_JSON}")
                _unlink_quietly(self.final_path(NORMAL_CASE_JSON))  # no JSON claims a complete set meanwhile
            for entry in entries:
                step = f"renaming {entry['name']}"
                _checkpoint(f"rename {entry['name']}")
                os.replace(self.directory / entry["partial"], self.directory / entry["name"])
            _fsync_directory(self.directory)
        except BaseException as exc:  # a refused rename, or Ctrl+C / SIGTERM: undo, the directory as it was
            doc["decision"] = "rollback"
            try:  # the decision first (a kill during the undo then goes on undoing); the undo works without it
                _write_journal(self.directory, self._token, doc)
            except OSError:
                pass
            try:
                _replay_journal(self.directory, doc)
                _unlink_quietly(_journal_path(self.directory, self._token))
                _fsync_directory(self.directory)
            except OSError as undo_exc:
                raise ExportError("write_failed", f"{self.directory}: {step} failed and the commit cannot be undone "
                                                  f"now ({undo_exc.strerror or undo_exc}); the next export into "
                                                  "the directory completes or undoes it", undo_exc.errno) from None
            if isinstance(exc, OSError):
                raise self._commit_error(step, exc) from None
            raise
        for entry in entries:  # committed: the rest is cleanup (a kill now is completed by the next run)
            if entry["old"] is not None:
                _checkpoint(f"drop backup {entry['name']}")
                _unlink_quietly(self.directory / entry["backup"])
        _checkpoint("drop journal")
        _unlink_quietly(_journal_path(self.directory, self._token))
        _fsync_directory(self.directory)

    def _commit_error(self, step: str, exc: OSError) -> ExportError:
        logger.warning("%s: commit failed while %s: %s (the directory is as it was)", self.directory, step, exc)
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return _no_space_error(self.directory, step, exc)
        target = self.directory / step.rsplit(" ", 1)[-1] if step.startswith("renaming ") else self.directory
        return ExportError("write_failed", f"{target}: cannot be written ({step}: {exc.strerror or exc}); the "
                                           "directory is as it was", exc.errno)

    def abort(self) -> None:
        """Remove every temporary file not yet committed (once the encoders have stopped writing them)."""
        self._finish_encoding(raise_error=False)
        for tmp in self._pending.values():
            _unlink_quietly(tmp)
        self._pending.clear()


def _keep_second_name(final: Path, backup: Path) -> None:
    """Give the old file a second name (a hard link; renamed where the file system has no hard links)."""
    _unlink_quietly(backup)
    try:
        os.link(final, backup, follow_symlinks=False)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EMLINK, errno.ENOSYS):
            raise
        os.replace(final, backup)


def _unlink_quietly(path: Path) -> bool:
    """Remove ``path`` if it exists; True if it was removed."""
    try:
        path.unlink()
        return True
    except OSError:
        return False


def _replace_quietly(src: Path, dst: Path) -> None:
    try:
        os.replace(src, dst)
    except OSError:
        pass


def _write_bytes_durably(path: Path, data: Any) -> None:
    """Write a new file with ``data`` (bytes or a contiguous buffer) and fsync it."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _encode_tiff(path: Path, image: np.ndarray) -> None:
    """Deflate-compressed TIFF (level 1), RGB or grey, 8/16 bit; fsynced."""
    import tifffile

    colour = image.ndim == 3 and image.shape[2] == 3
    with open(path, "wb") as fh:
        try:
            tifffile.imwrite(fh, np.ascontiguousarray(image), photometric="rgb" if colour else "minisblack",
                             compression="zlib", compressionargs={"level": 1})
        except ValueError as exc:
            raise ExportError("write_failed", f"{path.parent / path.name}: cannot be encoded ({exc})") from None
        fh.flush()
        os.fsync(fh.fileno())


def _encode_to_file(path: Path, image: np.ndarray, params: list[int]) -> None:
    """Encode with OpenCV in memory and write the bytes (a separate function so tests can inject a failure).

    Encoding to memory (``cv2.imencode``) instead of ``cv2.imwrite`` gives the write's own ``OSError`` (with
    ``errno.ENOSPC`` on a full disk) instead of a bare ``False`` and a ``libpng error`` line on stderr.
    """
    try:
        ok, encoded = cv2.imencode(path.suffix, image, params)
    except cv2.error as exc:
        raise ExportError("write_failed", f"{path}: cannot be encoded ({exc})") from None
    if not ok:
        raise ExportError("write_failed", f"{path}: cannot be encoded")
    _write_bytes_durably(path, encoded)


def export_normal_case_pair(
    pair: NormalCasePair,
    out_dir: str | os.PathLike,
    load_left: Callable[[], np.ndarray] | None = None,
    load_right: Callable[[], np.ndarray] | None = None,
    *,
    fmt: str = "png",
    interpolation: str = "linear",
    with_side_by_side: bool = False,
    homographies_only: bool = False,
    progress: Callable[[float, str], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
    extra_json: dict[str, Any] | None = None,
    outputs: "OutputSet | None" = None,
    with_normal: bool = True,
    with_anaglyph: bool = True,
) -> list[Path]:
    """Warp both images into the normal case and write all products into ``out_dir`` atomically.

    Parameters
    ----------
    pair : NormalCasePair
        A verified pair (``bool(pair)`` must be True).
    out_dir : path-like
        Created if missing; an existing directory is written into.
    load_left, load_right : callable() -> ndarray, optional
        Load the input images (RGB or grey, uint8/uint16) when needed; not called with ``homographies_only``.
        The left image is released before the right one is loaded.
    fmt : {"png", "tif"}
        Format of the normal-case images (the anaglyph is always PNG).
    interpolation : {"linear", "cubic", "lanczos"}
    with_side_by_side : bool
        Also write ``side_by_side.<fmt>``.
    homographies_only : bool
        Write only ``normal_case.json``.
    progress : callable(fraction, message), optional
    cancelled : callable() -> bool, optional
        Checked between strips; cancellation raises :class:`apdesk.export.resample.ExportCancelled` and leaves
        no new file behind.
    extra_json : dict, optional
        Merged into ``normal_case.json``.
    with_normal, with_anaglyph : bool
        Write the two normal-case images / the anaglyph (both by default; leaving one out changes no byte of the
        other files).
    outputs : OutputSet, optional
        Write into this set of ``out_dir`` (with other products) and leave its commit to the caller: then all of
        them appear together or not at all. Default: a set of its own, committed here.

    Returns
    -------
    list of Path
        The files written, in commit order (with ``outputs``: their final paths, visible once it is committed).
    """
    if not pair:
        raise ExportError(pair.error_code or "bad_pair", pair.error_message or "the normal case failed its checks")
    if fmt not in IMAGE_FORMATS:
        raise ExportError("bad_format", f"format must be one of {', '.join(IMAGE_FORMATS)}, got {fmt!r}")
    report = progress or (lambda fraction, message: None)
    shared = outputs is not None
    if shared and Path(outputs.directory).expanduser().absolute() != Path(out_dir).expanduser().absolute():
        raise ValueError(f"the output set writes into {outputs.directory}, not {out_dir}")
    doc = pair.to_json_dict()
    if extra_json:
        doc.update(extra_json)
    names = output_names(fmt, with_side_by_side, homographies_only, with_normal=with_normal,
                         with_anaglyph=with_anaglyph)
    with (contextlib.nullcontext(outputs) if outputs is not None else OutputSet(out_dir)) as outputs:
        if not homographies_only:
            if load_left is None or load_right is None:
                raise ExportError("bad_input", "the images are needed unless only the homographies are exported")
            greys, kept, colour = [], [], False
            for k, (side, load, H) in enumerate((("left", load_left, pair.H_left), ("right", load_right, pair.H_right))):
                report(0.45 * k, f"reading the {side} image")
                image = load()
                base = 0.45 * k + 0.05
                out = warp_to_normal_case(image, H, pair.output_size, interpolation,
                                          progress=lambda f, b=base, s=side: report(b + 0.25 * f, f"warping the {s} image"),
                                          cancelled=cancelled)
                del image
                if cancelled is not None and cancelled():
                    raise ExportCancelled("export cancelled")
                report(base + 0.27, f"writing the {side} image")
                is_colour = out.ndim == 3 and out.shape[2] == 3
                if is_colour:  # to OpenCV's order in place: no second full-size copy for writing
                    cv2.cvtColor(out, cv2.COLOR_RGB2BGR, dst=out)
                colour = colour or is_colour
                if with_normal:
                    outputs.write_image(f"{side}_normal.{fmt}", out, bgr=is_colour)
                if with_anaglyph:
                    greys.append(cv2.cvtColor(out, cv2.COLOR_BGR2GRAY) if is_colour else out)
                if with_side_by_side:
                    kept.append(out)
                del out
            if with_anaglyph:
                report(0.9, "writing the anaglyph")
                outputs.write_image("anaglyph.png", anaglyph(greys[0], greys[1], order="BGR"), bgr=True)
            del greys
            if with_side_by_side:
                report(0.95, "writing the side-by-side image")
                outputs.write_image(f"side_by_side.{fmt}", side_by_side(kept[0], kept[1]), bgr=colour)
                del kept
            if cancelled is not None and cancelled():
                raise ExportCancelled("export cancelled")
        outputs.write_json(NORMAL_CASE_JSON, doc)
        written = (outputs.commit(names) if not shared else
                   sorted((outputs.final_path(n) for n in names), key=lambda p: p.name == NORMAL_CASE_JSON))
    report(1.0, "done")
    return written
