"""Shared helpers of the subcommands: error reporting, the internal-error log and strict JSON output.

Exit codes: 0 success, 2 bad input (an :class:`apdesk.errors.ApdeskError`), 3 an internal error (a bug:
the traceback goes to a log file, see :func:`apdesk.logs.write_internal_error_log`), 130 interrupted or cancelled.
"""

from __future__ import annotations

import argparse
import json
import logging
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
    logging.getLogger("apdesk.cli").info("refused: %s: %s", code, message)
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


def export_inputs_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~apdesk.export.pipeline.ExportInputs` of a PROJECT or of --points/--left/--right.

    For the subcommands that read a stereo pair as ``apdesk export`` does (``export``, ``dense``).
    """
    from pathlib import Path

    from apdesk.export.pipeline import POINT_CSV, ExportInputs
    from apdesk.io.errors import FormatError
    from apdesk.io.points_csv import read_points_csv
    from apdesk.io.project_file import load_project

    if args.project and (args.points or args.left or args.right):
        raise CliError("bad_arguments", "give either a PROJECT or --points/--left/--right, not both")
    if args.project:
        return ExportInputs.from_project(load_project(args.project))
    if not (args.points and args.left and args.right):
        raise CliError("bad_arguments", "give a PROJECT, or all of --points CSV --left IMG --right IMG")
    try:
        points = read_points_csv(args.points)
    except FormatError as exc:  # name the file, as for the images and the project
        raise CliError(exc.code, exc.message if str(args.points) in exc.message else f"{args.points}: {exc.message}") \
            from None
    return ExportInputs(points, Path(args.left), Path(args.right), files=((POINT_CSV, Path(args.points)),))


class Terminated(BaseException):
    """SIGTERM during a run that writes files: unwinds like Ctrl+C so that the unfinished files are removed."""


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


def run_interruptible(run: Any, args: argparse.Namespace, what: str) -> int:
    """``run(args)`` with SIGTERM turned into an unwinding exception; Ctrl+C / SIGTERM report and exit 130.

    The writers' temporary files are removed while the exception unwinds; the report says so for ``args.out``.
    """
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return run(args)
    except (KeyboardInterrupt, Terminated):
        fail("interrupted", f"{what} interrupted; unfinished files removed from {args.out}", args.json)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def write_text(text: str) -> None:
    """Print a report; a console that cannot show a path's characters gets them escaped, not a traceback."""
    try:
        sys.stdout.write(text)
    except UnicodeEncodeError:
        sys.stdout.write(text.encode("ascii", "backslashreplace").decode("ascii"))


def add_pair_arguments(parser: argparse.ArgumentParser) -> None:
    """The inputs and output of a subcommand that reads a stereo pair: ``PROJECT | --points --left --right``, ``--out``."""
    parser.add_argument("project", nargs="?", help="project file (.apdesk.json); or use --points/--left/--right")
    parser.add_argument("--points", metavar="CSV", help="point CSV (id,role,left_x,left_y,right_x,right_y,...)")
    parser.add_argument("--left", metavar="IMG", help="left image (with --points)")
    parser.add_argument("--right", metavar="IMG", help="right image (with --points)")
    parser.add_argument("--out", metavar="DIR", required=True, help="output directory (created if missing)")


def pair_inputs_from_args(args: argparse.Namespace) -> Any:
    """:func:`export_inputs_from_args` after checking ``--out``, with ``--estimator`` over the project's setting."""
    import dataclasses

    if not args.out.strip():  # an empty shell variable would otherwise write into the working directory
        raise CliError("bad_arguments", "--out is empty; name the output directory (e.g. --out .)")
    inputs = export_inputs_from_args(args)
    if getattr(args, "estimator", None):  # --estimator overrides the project's settings.estimator
        inputs = dataclasses.replace(inputs, settings={**inputs.settings, "estimator": args.estimator})
    return inputs


def fail_for_pair_error(exc: Exception, as_json: bool, what: str) -> int | None:
    """Report an expected failure of a pair command (bad input, cancel, memory, I/O) and return exit 2; else None.

    ``ApdeskError`` (CliError, ExportRefused, FormatError, ProjectError, ExportError) with its code; ``ValueError``
    (an image too large for the resampler, a non-finite number) as ``bad_input``; a cancel, ``MemoryError`` and
    ``OSError`` by their names. Anything else is a bug: the caller re-raises it (exit 3, logged).
    """
    from apdesk.export.resample import ExportCancelled

    if isinstance(exc, ApdeskError):
        return fail(exc.code, exc.message, as_json)
    if isinstance(exc, ExportCancelled):
        return fail("cancelled", f"{what} cancelled", as_json)
    if isinstance(exc, ValueError):
        return fail("bad_input", str(exc), as_json)
    if isinstance(exc, MemoryError):
        return fail("out_of_memory", f"not enough memory for the {what} of these images", as_json)
    if isinstance(exc, OSError):
        return fail("io_error", f"{getattr(exc, 'filename', '') or ''}: {exc.strerror or exc}".lstrip(": "), as_json)
    return None
