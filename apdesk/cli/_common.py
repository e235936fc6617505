"""Shared helpers of the subcommands: error reporting, the internal-error log and strict JSON output.

Exit codes: 0 success, 2 bad input (an :class:`apdesk.errors.ApdeskError`), 3 an internal error (a bug:
the traceback goes to a log file, see :func:`apdesk.logs.write_internal_error_log`), 130 interrupted or cancelled.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from apdesk.errors import EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, ApdeskError, error_line
from apdesk.logs import write_internal_error_log

EXIT_OK = 0


class CliError(ApdeskError):
    """Bad input found by the command line itself: reported as exit code 2 with a code and a one-line message."""


def to_jsonable(obj: Any) -> Any:
    """numpy arrays / scalars → lists / floats; non-finite floats are a bug, so refuse them."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        if not math.isfinite(value):
            raise ValueError("non-finite number in output")
        return value
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def print_json(obj: Any) -> None:
    """Print exactly one JSON object (``allow_nan=False``: NaN never reaches the output)."""
    sys.stdout.write(json.dumps(to_jsonable(obj), allow_nan=False) + "\n")


def fail(code: str, message: str, as_json: bool, exit_code: int = EXIT_BAD_INPUT, **extra: Any) -> int:
    """Report an error — one line on stderr, or with ``as_json`` one error object on stdout — and return ``exit_code``.

    ``extra`` keys are added to the JSON error object next to ``code`` and ``message``.
    """
    if as_json:
        print_json({"ok": False, "error": {"code": code, "message": message, **extra}})
    else:
        sys.stderr.write(error_line(message) + "\n")
    return exit_code


def report_internal_error(exc: BaseException, argv: list[str], as_json: bool) -> int:
    """A bug escaped: say so in one line (where the traceback is), never a traceback here; exit code 3."""
    log = write_internal_error_log(exc, argv)
    where = f"the traceback is in {log}" if log is not None else "no log could be written"
    message = (f"internal error (a bug in apdesk, not a problem of your input): {type(exc).__name__}; "
               f"{where}; please report it")
    extra = {"log": str(log)} if log is not None else {}
    try:
        return fail("internal_error", message, as_json, exit_code=EXIT_INTERNAL_ERROR, **extra)
    except Exception:  # the report itself failed (a closed stream): the exit code still tells
        return EXIT_INTERNAL_ERROR


def add_estimator_argument(parser: argparse.ArgumentParser) -> None:
    """``--estimator linear|optimal`` (default: the project's settings.estimator, else optimal)."""
    parser.add_argument("--estimator", choices=("linear", "optimal"), default=None,
                        help="the correlation's estimator: optimal (minimum geometric error of all points, the "
                             "default) or linear (the paper's least squares); default: the project's "
                             "settings.estimator, else optimal")
