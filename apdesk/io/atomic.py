"""Atomic file replacement: write a temp file in the target's directory, fsync, ``os.replace``.

On any failure the temp file is removed and the old target (if any) is untouched.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8", newline: str = "\n") -> None:
    """Replace ``path`` by ``text`` atomically.

    Parameters
    ----------
    path : path-like
        Target file. Its directory must exist.
    text : str
        Full new content.
    encoding, newline : str
        Passed to the text writer (``newline="\\n"`` writes LF on every platform).

    Raises
    ------
    OSError
        When the temp file cannot be written or renamed; the old file is then intact.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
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
        with os.fdopen(fd, "w", encoding=encoding, newline=newline) as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except OSError:
            pass
        raise
    _fsync_directory(directory)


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
