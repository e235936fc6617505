"""Errors of the file layer: each carries a short machine-readable ``code``.

The CLI maps them to ``{"ok": false, "error": {"code": ..., "message": ...}}``;
the GUI shows ``message``. Messages name the place of the problem (file, line,
column) so that a user can fix a hand-written file.
"""

from __future__ import annotations

from apdesk.errors import ApdeskError


class FormatError(ApdeskError, ValueError):
    """A file that cannot be read or written as the format requires.

    Parameters
    ----------
    code : str
        Short name of the problem class, e.g. ``"bad_number"``, ``"duplicate_id"``.
    message : str
        One line for a human, e.g. ``"line 7, column left_x: 'abc' is not a number"``.
    line : int, optional
        1-based line number in the file, when the problem has one.
    column : str, optional
        Column (CSV header name) or JSON key of the problem.
    """

    def __init__(self, code: str, message: str, line: int | None = None, column: str | None = None):
        super().__init__(code, message)
        self.line = line
        self.column = column


class ImageError(FormatError):
    """An image that cannot be loaded: missing, unreadable, truncated, unsupported or too large."""


class ConcurrentWriteError(FormatError):
    """A save refused so that another writer's work is not overwritten; nothing was written, the file is intact.

    Codes: ``file_changed`` (the file changed on disk since it was loaded or last saved: another apdesk
    process or another program wrote it — the caller may save under another name, or reload), ``file_locked``
    (another process's commit on the file did not end in time; its pid and host are in the message).
    """
