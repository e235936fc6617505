"""Command line: ``apdesk`` (the GUI) and its headless subcommands.

``apdesk [PROJECT] [--demo] [--screenshot PNG] [--select ID]`` opens the workspace;
``apdesk solve|export|resect|rectify|dense|batch|report|suggest ...`` run headless. Each subcommand lives in
``apdesk/cli/<name>.py`` and provides ``register(subparsers)`` and ``run(args) -> int``; a run imports only
the module of its own subcommand (``apdesk --help`` names them all without importing any).

Exit codes (see :mod:`apdesk.cli._common`): 0 success; 2 bad input — every
:class:`apdesk.errors.ApdeskError`, one line on stderr or, with ``--json``, one
``{"ok": false, "error": {"code", "message"}}`` object; 3 an internal error (a bug): one line
saying where the log with the traceback is (``"code": "internal_error"`` with ``--json``);
130 interrupted or cancelled; 141 (quietly) when the reader of standard output went away, as in
``apdesk solve PROJECT | head``.
"""

from __future__ import annotations

import argparse
import difflib
import logging
import os
import select
import sys
import time
from pathlib import Path

from types import ModuleType
from typing import Callable, Iterable

from apdesk import __version__
from apdesk.cli._common import fail, report_internal_error
from apdesk.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OUTPUT_CLOSED, ApdeskError, Cancelled
from apdesk.logs import DEBUG_OPTION, LOG_FILE_NAME, configure_logging

log = logging.getLogger(__name__)


# One loader per subcommand: a run imports only the module of the subcommand it runs (start-up time), plainly.
def _solve() -> ModuleType:
    from apdesk.cli import solve

    return solve


def _export() -> ModuleType:
    from apdesk.cli import export

    return export


def _resect() -> ModuleType:
    from apdesk.cli import resect

    return resect


def _rectify() -> ModuleType:
    from apdesk.cli import rectify

    return rectify


def _dense() -> ModuleType:
    from apdesk.cli import dense

    return dense


def _batch() -> ModuleType:
    from apdesk.cli import batch

    return batch


def _report() -> ModuleType:
    from apdesk.cli import report

    return report


def _suggest() -> ModuleType:
    from apdesk.cli import suggest

    return suggest


#: The headless subcommands, in the order ``--help`` lists them, each with the loader of its module.
SUBCOMMAND_MODULES: dict[str, Callable[[], ModuleType]] = {
    "solve": _solve, "export": _export, "resect": _resect, "rectify": _rectify, "dense": _dense, "batch": _batch,
    "report": _report, "suggest": _suggest}
SUBCOMMANDS = tuple(SUBCOMMAND_MODULES)


class ArgumentError(ApdeskError):
    """argparse found the command line malformed (reported once, by :func:`main`, code ``"bad_arguments"``)."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__("bad_arguments", message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of exiting, so ``--json`` can report the error as JSON.

    Subparsers inherit the class (``add_subparsers`` uses ``type(self)``).
    """

    def error(self, message: str):  # type: ignore[override]
        raise ArgumentError(self, message)


def _subcommand_parser(commands: Iterable[str] = SUBCOMMANDS) -> argparse.ArgumentParser:
    """The parser of the headless ``commands`` (default all); only their modules are imported."""
    parser = _Parser(prog="apdesk", description="Algebro-projective photogrammetry workspace")
    parser.add_argument("--version", action="version", version=f"apdesk {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in commands:
        SUBCOMMAND_MODULES[name]().register(sub)
    return parser


def _gui_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="apdesk",
        description="Algebro-projective photogrammetry workspace. "
        f"Headless subcommands: {', '.join(SUBCOMMANDS)} (see 'apdesk solve --help').",
    )
    parser.add_argument("project", nargs="?", help="project file (.apdesk.json) to open")
    parser.add_argument("--demo", action="store_true", help="open the bundled demo project")
    parser.add_argument("--screenshot", metavar="PNG", help="render the main window offscreen to PNG and exit")
    parser.add_argument("--select", metavar="ID", help="with --screenshot: select this point first")
    parser.add_argument(DEBUG_OPTION, action="store_true",
                        help="(anywhere on the command line, subcommands too) log every step to stderr and to "
                             f"the rotating log file {LOG_FILE_NAME} in the user's state folder")
    parser.add_argument("--version", action="version", version=f"apdesk {__version__}")
    return parser


def _tolerant_streams() -> None:
    """A console that cannot show a character (an ASCII locale, a µ or ± in a report) gets an escape, not a crash."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors="backslashreplace")
            except (ValueError, OSError):  # a detached or closed stream: leave it
                pass


def main(argv: list[str] | None = None) -> int:
    """Run ``apdesk`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = DEBUG_OPTION in argv
    argv = [a for a in argv if a != DEBUG_OPTION]
    as_json = "--json" in argv
    _tolerant_streams()
    configure_logging(debug)
    started = time.monotonic()
    log.info("apdesk %s started: %s", __version__, " ".join(argv) or "(the workspace)")
    code = None
    try:
        code = _run(argv, as_json)
        return code
    finally:
        log.info("exit %s after %.2f s", code if code is not None else "on a signal", time.monotonic() - started)


def _run(argv: list[str], as_json: bool) -> int:
    try:
        return _dispatch(argv)
    except ArgumentError as exc:
        where = exc.parser.prog.removeprefix("apdesk").strip()
        if not as_json:
            exc.parser.print_usage(sys.stderr)
        return fail(exc.code, f"{where}: {exc.message}" if where else exc.message, as_json)
    except ApdeskError as exc:
        return fail(exc.code, exc.message, as_json)
    except (Cancelled, KeyboardInterrupt) as exc:
        prog = " ".join(["apdesk", *argv[:1]]) if argv and argv[0] in SUBCOMMANDS else "apdesk"
        what = "cancelled" if isinstance(exc, Cancelled) else "interrupted"
        if as_json:
            return fail(what, f"{prog}: {what}", as_json, exit_code=EXIT_INTERRUPTED)
        sys.stderr.write(f"{prog}: {what}\n")
        return EXIT_INTERRUPTED
    except BrokenPipeError as exc:
        if _stdout_reader_gone():
            return _quiet_exit_on_closed_output()
        log.error("internal error", exc_info=exc)  # another pipe (an output FIFO's reader left): as any bug
        return report_internal_error(exc, argv, as_json)
    except Exception as exc:  # a bug: the traceback goes to a log file, never to the terminal
        log.error("internal error", exc_info=exc)
        return report_internal_error(exc, argv, as_json)


def _stdout_reader_gone() -> bool:
    """True when standard output is a pipe or socket whose reading end is closed (poll reports an error on it)."""
    try:
        poller = select.poll()
        poller.register(sys.__stdout__.fileno(), select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _fd, events in poller.poll(0))
    except (AttributeError, ValueError, OSError):  # no poll (Windows) or no usable stdout: trust the exception
        return True


def _quiet_exit_on_closed_output() -> int:
    """Stop as a command stopped by SIGPIPE does: no message, no log of a bug, exit 141.

    Standard output is pointed at the null device first, so the interpreter's final flush of what is still
    buffered cannot fail a second time.
    """
    log.info("the reader of standard output went away: stopped")
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.__stdout__.fileno())
        os.close(devnull)
    except (AttributeError, ValueError, OSError):
        pass
    return EXIT_OUTPUT_CLOSED


def mistyped_subcommand(word: str) -> str | None:
    """The subcommand ``word`` was probably meant to be (``"sovle"`` → ``"solve"``), or ``None``.

    Only for a bare word that is not an existing file: a project path is never second-guessed.
    """
    if not word or word.startswith("-") or "/" in word or "." in word or Path(word).exists():
        return None
    close = difflib.get_close_matches(word.lower(), SUBCOMMANDS, n=1, cutoff=0.6)
    return close[0] if close else None


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] in SUBCOMMANDS:
        args = _subcommand_parser([argv[0]]).parse_args(argv)
        return int(args.run(args) or 0)
    meant = mistyped_subcommand(argv[0]) if argv else None
    if meant is not None:
        raise ApdeskError("unknown_command", f"'{argv[0]}' is neither a subcommand nor a project file: "
                                             f"did you mean 'apdesk {meant}'? (subcommands: {', '.join(SUBCOMMANDS)})")
    args = _gui_parser().parse_args(argv)
    try:
        from apdesk.qt.app import run_gui  # the GUI entry point: the one place the command line imports Qt
    except ImportError as exc:  # Qt missing or broken: say so, no traceback
        return fail("no_gui", f"the desktop workspace cannot start: {exc}", as_json=False)
    return int(run_gui(args) or 0)


__all__ = ["main", "EXIT_BAD_INPUT"]
