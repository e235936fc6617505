"""Command line: ``apdesk`` (the GUI) and its headless subcommands.

``apdesk [PROJECT] [--demo] [--screenshot PNG] [--select ID]`` opens the workspace;
``apdesk solve|export|resect|rectify ...`` run headless. Each subcommand lives in
``apdesk/cli/<name>.py`` and provides ``register(subparsers)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from apdesk import __version__
from apdesk.cli._common import EXIT_BAD_INPUT, fail

SUBCOMMANDS = ("solve", "export", "resect", "rectify")


class ArgumentError(Exception):
    """argparse found the command line malformed (reported once, by :func:`main`)."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser
        self.message = message


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of exiting, so ``--json`` can report the error as JSON.

    Subparsers inherit the class (``add_subparsers`` uses ``type(self)``).
    """

    def error(self, message: str):  # type: ignore[override]
        raise ArgumentError(self, message)


def _subcommand_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="apdesk", description="Algebro-projective photogrammetry workspace")
    parser.add_argument("--version", action="version", version=f"apdesk {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"apdesk.cli.{name}")
        except ModuleNotFoundError as exc:  # a subcommand not built (yet) in this checkout
            if exc.name == f"apdesk.cli.{name}":
                continue
            raise
        module.register(sub)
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
    parser.add_argument("--version", action="version", version=f"apdesk {__version__}")
    return parser


EXIT_INTERRUPTED = 130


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
    argv = list(sys.argv[1:] if argv is None else argv)
    _tolerant_streams()
    try:
        if argv and argv[0] in SUBCOMMANDS:
            args = _subcommand_parser().parse_args(argv)
            try:
                return int(args.run(args) or 0)
            except KeyboardInterrupt:
                sys.stderr.write(f"apdesk {argv[0]}: interrupted\n")
                return EXIT_INTERRUPTED
        args = _gui_parser().parse_args(argv)
    except ArgumentError as exc:
        where = exc.parser.prog.removeprefix("apdesk").strip()
        message = f"{where}: {exc.message}" if where else exc.message
        if "--json" not in argv:
            exc.parser.print_usage(sys.stderr)
        return fail("bad_arguments", message, as_json="--json" in argv)
    try:
        from apdesk.qt.app import run_gui
    except ImportError as exc:  # Qt missing or broken: say so, no traceback
        return fail("no_gui", f"the desktop workspace cannot start: {exc}", as_json=False)
    return int(run_gui(args) or 0)


__all__ = ["main", "EXIT_BAD_INPUT"]
