"""The errors of apdesk: one base class for everything that is the input's fault, one for a cancel.

Every error apdesk raises on purpose — a file it cannot read, a project edit it cannot honour, an
export it cannot write, a configuration the geometry cannot orient — is an :class:`ApdeskError`
with a short machine-readable ``code`` (``"bad_number"``, ``"duplicate_id"``, ...) and a one-line
``message`` for a human that names the place of the problem. The command line reports it with
exit code 2 and, with ``--json``, as ``{"ok": false, "error": {"code": ..., "message": ...}}``; the
window shows ``message``.

Anything else that escapes is a bug in apdesk, not bad input: the command line says so with exit
code 3 and writes the traceback to a log file (see :mod:`apdesk.logs`); the window writes the same log
and shows a message box naming it.

:class:`Cancelled` is neither: the operator asked to stop. It is not an :class:`ApdeskError`, so
``except ApdeskError`` (show the message) never turns a cancel into an error dialog.

Subclasses keep the standard base their callers test for, e.g.
``class FormatError(ApdeskError, ValueError)``.
"""

from __future__ import annotations

#: Exit code of every command that ends in an :class:`ApdeskError` (bad input).
EXIT_BAD_INPUT = 2
#: Exit code of a bug (any other exception).
EXIT_INTERNAL_ERROR = 3
#: Exit code of an interrupt (Ctrl+C, SIGTERM) or a :class:`Cancelled`.
EXIT_INTERRUPTED = 130
#: Exit code when the reader of standard output went away (``apdesk solve … | head``): 128 + SIGPIPE, as a
#: shell reports a command that a closed pipe stopped. Quiet: this is not an error of apdesk or of the input.
EXIT_OUTPUT_CLOSED = 141


def error_line(message: str) -> str:
    """The one line (without newline) a command prints on stderr for bad input: ``apdesk: error: MESSAGE``."""
    return f"apdesk: error: {message}"


class ApdeskError(Exception):
    """Bad input or a request apdesk cannot honour: a ``code`` and a one-line ``message``.

    Parameters
    ----------
    code : str
        Short name of the problem class, e.g. ``"bad_number"``, ``"missing_image"``.
    message : str
        One line for a human, e.g. ``"points.csv: line 7, column left_x: 'abc' is not a number"``.
    """

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message

    def as_dict(self) -> dict[str, str]:
        """The JSON error object ``{"code": ..., "message": ...}``."""
        return {"code": self.code, "message": self.message}


class Cancelled(Exception):
    """The operator cancelled a long operation (not an error: nothing is reported as wrong)."""

    code = "cancelled"

    def __init__(self, message: str = "cancelled"):
        super().__init__(message)
        self.message = message


__all__ = ["ApdeskError", "Cancelled", "EXIT_BAD_INPUT", "EXIT_INTERNAL_ERROR", "EXIT_INTERRUPTED", "EXIT_OUTPUT_CLOSED",
           "error_line"]
