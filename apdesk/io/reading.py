"""Reading a whole text file of the hand-editable formats, bounded in size.

A point CSV or project file is read into memory at once; :func:`read_bytes_bounded` refuses
files beyond :data:`MAX_TEXT_FILE_BYTES` (and endless devices such as ``/dev/zero``, whose
size the file system does not know) with a clear :class:`FormatError` instead of exhausting
the memory. Pipes (``/dev/stdin``) still work.
"""

from __future__ import annotations

from pathlib import Path

from apdesk.io.errors import FormatError

#: Largest point CSV / project file read (256 MiB: several million points).
MAX_TEXT_FILE_BYTES = 256 * 1024 * 1024


def read_bytes_bounded(path: Path, limit: int | None = None) -> bytes:
    """The bytes of ``path``; ``FormatError`` ``file_not_found``, ``unreadable_file`` or ``file_too_large``.

    ``limit`` defaults to :data:`MAX_TEXT_FILE_BYTES` (read at call time).
    """
    if limit is None:
        limit = MAX_TEXT_FILE_BYTES
    try:
        with open(path, "rb") as fh:
            raw = fh.read(limit + 1)
    except FileNotFoundError:
        raise FormatError("file_not_found", f"{path}: no such file") from None
    except IsADirectoryError:
        raise FormatError("unreadable_file", f"{path}: is a directory, not a file") from None
    except OSError as exc:
        raise FormatError("unreadable_file", f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(raw) > limit:
        raise FormatError("file_too_large", f"{path}: larger than {limit // (1024 * 1024)} MiB; not a point or "
                                            f"project file")
    return raw
