"""Reading a whole text file of the hand-editable formats: regular files only, bounded in size.

Every text reader (point CSV, control-point CSV, project file) comes through :func:`read_regular_file`:

* Anything that is not a regular file is refused *before* it is opened for reading: a named pipe (FIFO) would
  block the reader until some writer comes (forever, in a script), a device such as ``/dev/zero`` never ends, a
  directory has no text. The path is checked with ``os.stat``, then opened with ``O_NONBLOCK`` (opening a FIFO
  does not wait) and checked again with ``fstat`` on what was opened, so that a file swapped for a pipe between
  the two steps is refused too. Pipes such as ``/dev/stdin`` are therefore not read: give a file.
* A loop of symbolic links is named as such (not "no such file").
* Files beyond :data:`MAX_TEXT_FILE_BYTES` are refused (``file_too_large``) instead of exhausting the memory.

The ``os.stat_result`` of the opened file comes back with the bytes: the project file layer keeps the file's
identity as of the load to notice another writer at the next save (:mod:`apdesk.io.atomic`).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from apdesk.io.errors import FormatError

#: Largest point CSV / project file read (256 MiB: several million points).
MAX_TEXT_FILE_BYTES = 256 * 1024 * 1024

# O_NONBLOCK: opening a FIFO returns at once instead of waiting for a writer (POSIX; Windows has no FIFOs).
_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOCTTY", 0)


def _what_it_is(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _require_regular(status: os.stat_result, path: Path) -> None:
    if stat.S_ISREG(status.st_mode):
        return
    kind = _what_it_is(status.st_mode)
    if kind == "a directory":
        raise FormatError("unreadable_file", f"{path}: is a directory, not a file")
    raise FormatError("unreadable_file", f"{path}: is {kind}, not a regular file; give a file (pipes and devices "
                                         f"are not read)")


def _os_error(exc: OSError, path: Path) -> FormatError:
    if isinstance(exc, FileNotFoundError):
        return FormatError("file_not_found", f"{path}: no such file")
    if exc.errno == errno.ELOOP:
        return FormatError("unreadable_file", f"{path}: a loop of symbolic links (the link leads, through links, "
                                              f"back to itself)")
    if isinstance(exc, IsADirectoryError):
        return FormatError("unreadable_file", f"{path}: is a directory, not a file")
    return FormatError("unreadable_file", f"{path}: cannot be read ({exc.strerror or exc})")


def check_regular_file(path: str | os.PathLike) -> os.stat_result:
    """The status of ``path`` if it is a regular file (links followed), else ``FormatError``.

    Codes: ``file_not_found``, ``unreadable_file`` (a directory, FIFO, device or socket; a loop of symbolic
    links; no permission to look).
    """
    path = Path(path)
    try:
        status = os.stat(path)
    except OSError as exc:
        raise _os_error(exc, path) from None
    _require_regular(status, path)
    return status


def read_regular_file(path: str | os.PathLike, limit: int | None = None) -> tuple[bytes, os.stat_result]:
    """The bytes of the regular file ``path`` and the status of what was read.

    Parameters
    ----------
    path : path-like
        The file.
    limit : int, optional
        Largest size read; defaults to :data:`MAX_TEXT_FILE_BYTES` (read at call time).

    Raises
    ------
    FormatError
        ``file_not_found``, ``unreadable_file`` (not a regular file, a symbolic-link loop, no permission, an I/O
        error), ``file_too_large``.
    """
    path = Path(path)
    if limit is None:
        limit = MAX_TEXT_FILE_BYTES
    check_regular_file(path)
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except OSError as exc:
        raise _os_error(exc, path) from None
    try:
        status = os.fstat(fd)
        _require_regular(status, path)  # what was opened, not only what the name showed a moment before
        with os.fdopen(fd, "rb", closefd=False) as fh:
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise _os_error(exc, path) from None
    finally:
        os.close(fd)
    if len(raw) > limit:
        raise FormatError("file_too_large", f"{path}: larger than {limit // (1024 * 1024)} MiB; not a point or "
                                            f"project file")
    return raw, status


def read_bytes_bounded(path: str | os.PathLike, limit: int | None = None) -> bytes:
    """The bytes of ``path`` (see :func:`read_regular_file`)."""
    return read_regular_file(path, limit)[0]
