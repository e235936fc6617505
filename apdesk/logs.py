"""The internal-error log: where a bug's traceback goes, for the command line and the window alike.

A bug (any exception that is not an :class:`apdesk.errors.ApdeskError`) is never shown as a traceback: the
command line prints one line naming the log file (:func:`apdesk.cli._common.report_internal_error`, exit
code 3); the window shows a message box naming it (:func:`apdesk.qt.app.internal_error_dialogs`). Qt-free,
standard library only, so every layer may import it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: Overrides the directory of the internal-error logs (default: :func:`log_directory`).
LOG_DIR_ENV = "APDESK_LOG_DIR"


def log_directory() -> Path:
    """Where internal-error logs go: ``$APDESK_LOG_DIR``, else the user's state directory.

    ``$XDG_STATE_HOME/apdesk`` (default ``~/.local/state/apdesk``) on Linux and other POSIX systems,
    ``~/Library/Logs/apdesk`` on macOS, ``%LOCALAPPDATA%\\apdesk\\logs`` on Windows.
    """
    override = os.environ.get(LOG_DIR_ENV)
    if override:
        return Path(override)
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA")
        return (Path(base) if base else Path.home() / "AppData" / "Local") / "apdesk" / "logs"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Logs" / "apdesk"
    state = os.environ.get("XDG_STATE_HOME")
    return (Path(state) if state and os.path.isabs(state) else Path.home() / ".local" / "state") / "apdesk"


def write_internal_error_log(exc: BaseException, argv: list[str]) -> Path | None:
    """Write the traceback of ``exc`` (and the command line, version, Python) to a new log file.

    The file appears complete or not at all (written under a temporary name, then renamed). Tries
    :func:`log_directory`, then the system's temporary directory; returns the file written, or ``None`` when
    neither can be written.
    """
    import datetime  # only when a bug happened: every command's start-up imports this module
    import tempfile
    import traceback

    from apdesk import __version__

    now = datetime.datetime.now()
    text = "".join([
        f"apdesk {__version__} internal error at {now.isoformat(timespec='seconds')}\n",
        f"command line: apdesk {' '.join(argv)}\n",
        f"python {sys.version.split()[0]} on {sys.platform}\n\n",
        *traceback.format_exception(type(exc), exc, exc.__traceback__),
    ])
    stem = f"internal-error-{now:%Y%m%d-%H%M%S}-{os.getpid()}"
    for directory in (log_directory(), Path(tempfile.gettempdir()) / "apdesk"):
        try:
            directory.mkdir(parents=True, exist_ok=True)
            return _write_new_file(directory, stem, text)
        except OSError:
            continue
    return None


def _write_new_file(directory: Path, stem: str, text: str) -> Path:
    """``directory/STEM.log`` (``STEM-2.log`` ... when taken, e.g. two errors in one second), whole or not at all."""
    import tempfile

    fd, tmp_name = tempfile.mkstemp(prefix=f".{stem}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        for n in range(1, 1000):
            path = directory / (f"{stem}.log" if n == 1 else f"{stem}-{n}.log")
            try:
                os.link(tmp_name, path)  # fails if the name is taken: an earlier log is never replaced
            except FileExistsError:
                continue
            except OSError:  # a file system without hard links: rename onto a name not taken
                if path.exists():
                    continue
                os.replace(tmp_name, path)
            return path
        raise FileExistsError(f"{directory}: too many logs named {stem}")
    finally:
        Path(tmp_name).unlink(missing_ok=True)


#: The rotating log every run writes (INFO; DEBUG with ``--debug``), in :func:`log_directory`.
LOG_FILE_NAME = "apdesk.log"
LOG_FILE_BYTES = 1_000_000
LOG_FILE_BACKUPS = 3
#: The ``--debug`` option, accepted anywhere on the command line (``apdesk --debug solve ...``).
DEBUG_OPTION = "--debug"


def configure_logging(debug: bool = False) -> Path | None:
    """Send the ``apdesk`` loggers to the rotating log file (and, with ``debug``, to stderr at DEBUG level).

    Every module logs to ``logging.getLogger(__name__)``; without this call nothing is written anywhere (the
    library use of apdesk stays silent). Returns the log file, or ``None`` when it cannot be opened (a read-only
    home: the run goes on without a file; with ``debug`` stderr says so).
    """
    import logging
    import logging.handlers

    logger = logging.getLogger("apdesk")
    logger.setLevel(logging.DEBUG if debug else logging.INFO)
    for handler in list(logger.handlers):  # called again (tests, the GUI after the CLI): no doubled lines
        if getattr(handler, "apdesk_handler", False):
            logger.removeHandler(handler)
            handler.close()
    formatter = logging.Formatter("%(asctime)s %(process)d %(levelname)s %(name)s: %(message)s")
    path: Path | None = log_directory() / LOG_FILE_NAME
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        file_handler = logging.handlers.RotatingFileHandler(path, maxBytes=LOG_FILE_BYTES,
                                                            backupCount=LOG_FILE_BACKUPS, encoding="utf-8")
    except OSError as exc:
        file_handler, path = None, None
        if debug:
            sys.stderr.write(f"apdesk: no log file ({exc}); logging to stderr only\n")
    handlers = [file_handler] if file_handler is not None else []
    if debug:
        handlers.append(logging.StreamHandler(sys.stderr))
    for handler in handlers:
        handler.apdesk_handler = True
        handler.setFormatter(formatter)
        logger.addHandler(handler)
    logger.propagate = False
    return path
