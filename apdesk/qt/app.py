"""Start the workspace: ``apdesk [PROJECT] [--demo] [--screenshot PNG] [--select ID]``.

``--screenshot`` renders the real main window offscreen at a fixed size
(:data:`SCREENSHOT_SIZE`), waits until the images are loaded and the solve is shown,
writes the PNG and exits 0. When the workspace cannot start or render (no display, no such
project, images that do not load) it says so in one line and returns 2, like any bad input of the
command line. With no project it shows the bundled demo. A bug inside the running window (an exception
in a slot or event handler) writes its traceback to a log file and shows a message box naming it
(:class:`InternalErrorDialogs`); the window keeps running.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import traceback
from pathlib import Path
from types import TracebackType
from typing import Any, Callable

from apdesk.bundled_data import package_path
from apdesk.errors import EXIT_BAD_INPUT, ApdeskError, error_line
from apdesk.logs import write_internal_error_log

#: Size of ``--screenshot`` renderings (device pixels).
SCREENSHOT_SIZE = (1600, 1000)
#: How long ``--screenshot`` waits for the images.
SCREENSHOT_TIMEOUT_S = 120.0
#: The desktop entry's name (``apdesk.desktop``): window managers match windows to it.
DESKTOP_FILE_NAME = "apdesk"
#: The application icon, package data of ``apdesk.qt`` found through importlib.resources (PNG renderings beside
#: it: packaging/make_icons.py).
ICON_PATH = package_path("qt", "icons", "apdesk.svg")


class WorkspaceStartError(ApdeskError):
    """The workspace cannot start or render its screenshot (code ``"gui_error"``)."""

    def __init__(self, message: str):
        super().__init__("gui_error", message)


def apply_style(app) -> None:
    """Fusion style with a dark palette: photographs read best on a neutral dark grey."""
    from PySide6.QtGui import QColor, QPalette

    app.setStyle("Fusion")
    palette = QPalette()
    base, window, text = QColor(30, 31, 34), QColor(43, 45, 49), QColor(225, 227, 230)
    roles = {
        QPalette.ColorRole.Window: window, QPalette.ColorRole.WindowText: text,
        QPalette.ColorRole.Base: base, QPalette.ColorRole.AlternateBase: QColor(38, 40, 44),
        QPalette.ColorRole.ToolTipBase: window, QPalette.ColorRole.ToolTipText: text,
        QPalette.ColorRole.Text: text, QPalette.ColorRole.Button: window,
        QPalette.ColorRole.ButtonText: text, QPalette.ColorRole.BrightText: QColor(255, 80, 80),
        QPalette.ColorRole.Highlight: QColor(42, 110, 187), QPalette.ColorRole.HighlightedText: QColor(255, 255, 255),
        QPalette.ColorRole.Link: QColor(90, 170, 255), QPalette.ColorRole.PlaceholderText: QColor(140, 140, 140),
    }
    for role, color in roles.items():
        palette.setColor(role, color)
    for role in (QPalette.ColorRole.Text, QPalette.ColorRole.ButtonText, QPalette.ColorRole.WindowText):
        palette.setColor(QPalette.ColorGroup.Disabled, role, QColor(120, 120, 120))
    app.setPalette(palette)


def make_application():
    """The QApplication (created once), named for QSettings."""
    from PySide6.QtWidgets import QApplication

    from apdesk.qt.settings import APPLICATION, ORGANISATION

    app = QApplication.instance()
    if app is None:
        app = QApplication([sys.argv[0] if sys.argv else "apdesk"])
        apply_style(app)
    app.setOrganizationName(ORGANISATION)
    app.setApplicationName(APPLICATION)
    app.setDesktopFileName(DESKTOP_FILE_NAME)
    apply_icon(app)
    return app


def apply_icon(app, path: Path = ICON_PATH) -> bool:
    """Set the window icon from ``path`` when it is readable; False (and no icon) otherwise."""
    from PySide6.QtGui import QIcon

    try:
        if not path.is_file():
            return False
    except OSError:
        return False
    icon = QIcon(str(path))
    if icon.isNull() or icon.pixmap(32, 32).isNull():  # no SVG support, or not an image
        return False
    app.setWindowIcon(icon)
    return True


def wait_until_ready(window, timeout_s: float = SCREENSHOT_TIMEOUT_S) -> bool:
    """Process events until both panes finished loading and the solve is shown; False on timeout."""
    from PySide6.QtWidgets import QApplication

    deadline = time.monotonic() + timeout_s
    while window.images_loading() or window.solving:
        if time.monotonic() > deadline:
            return False
        QApplication.processEvents()
        time.sleep(0.005)
    for _ in range(5):
        QApplication.processEvents()
    return True


def render_screenshot(window, path: Path, select: str | None = None) -> str | None:
    """Fit, select, render the window to ``path``; returns an error message or ``None``."""
    from PySide6.QtWidgets import QApplication

    if not wait_until_ready(window):
        return "the images did not load in time"
    for side, pane in window.panes.items():
        if pane.load_error:
            return f"the {side} photograph could not be loaded: {pane.load_error}"
    window.fit_all()
    if select:
        if select not in window.project:
            return f"--select: no point with id {select!r} in the project"
        window.select_point(select, centre=True)
    for _ in range(5):
        QApplication.processEvents()
    image = window.grab()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    if not image.save(str(tmp), "PNG"):
        return f"could not write {path}"
    os.replace(tmp, path)
    return None


class InternalErrorDialogs:
    """While installed (``with``), an exception escaping a Qt slot or event handler is reported as a bug.

    Qt calls :data:`sys.excepthook` for an exception raised in a Python slot, timer or event handler and then
    carries on. This hook writes the traceback to a log file (:func:`apdesk.logs.write_internal_error_log`)
    instead of the terminal and shows one message box naming the log, then the window keeps running. It never
    shows a second box while one is open (a bug repeating from a timer or a paint handler): a different error
    meanwhile gets its own log, the same error again (same type, same frames) is neither logged nor shown again.
    ``KeyboardInterrupt`` and ``SystemExit`` go to the hook that was installed before.

    Parameters
    ----------
    parent : QWidget, optional
        The message box's parent (the main window).
    keep_work : callable () -> str, optional
        Called before the box is shown to keep the operator's work (the autosave); returns the sentence that
        says where it is.
    """

    def __init__(self, parent: Any = None, keep_work: Callable[[], str] | None = None):
        self.parent = parent
        self.keep_work = keep_work
        #: The log files written, in order.
        self.logs: list[Path] = []
        self._previous: Callable[..., Any] = sys.excepthook
        self._showing = False
        self._seen: set[tuple[Any, ...]] = set()

    def __enter__(self) -> "InternalErrorDialogs":
        self._previous = sys.excepthook
        sys.excepthook = self.handle
        return self

    def __exit__(self, *exc_info: Any) -> None:
        if sys.excepthook == self.handle:
            sys.excepthook = self._previous

    def handle(self, exc_type: type[BaseException], exc: BaseException, tb: TracebackType | None) -> None:
        """The :data:`sys.excepthook`: log, then show the box unless one is open already."""
        if not issubclass(exc_type, Exception):
            self._previous(exc_type, exc, tb)
            return
        fingerprint = (exc_type, *((frame.filename, frame.lineno) for frame in traceback.extract_tb(tb)))
        if fingerprint in self._seen:
            return
        self._seen.add(fingerprint)
        logging.getLogger(__name__).error("internal error in the window", exc_info=(exc_type, exc, tb))
        log = write_internal_error_log(exc.with_traceback(tb), sys.argv[1:])
        if log is not None:
            self.logs.append(log)
        if self._showing:
            return
        self._showing = True
        try:
            self._show(exc_type.__name__, log)
        except Exception as failure:  # the report itself failed: one line, never a traceback
            where = f"the log is at {log}" if log is not None else "no log could be written"
            sys.stderr.write(f"apdesk: internal error ({exc_type.__name__}); {where}; "
                             f"the error report failed too ({type(failure).__name__})\n")
        finally:
            self._showing = False

    def _show(self, error_name: str, log: Path | None) -> None:
        from PySide6.QtWidgets import QMessageBox

        where = f"The log is at {log} — please report it." if log is not None else "No log could be written."
        kept = self.keep_work() if self.keep_work is not None else ""
        box = QMessageBox(QMessageBox.Icon.Critical, "apdesk — internal error",
                          f"apdesk hit an internal error (a bug in apdesk, not a problem of your data): {error_name}.",
                          QMessageBox.StandardButton.Ok, self.parent)
        box.setInformativeText(" ".join(filter(None, [where, kept, "apdesk keeps running; to be safe, save your "
                                                                   "work and restart it."])))
        box.exec()


def keep_work_in_the_autosave(window: Any) -> str:
    """Write the window's autosave now (after a bug); the sentence that says where the work is."""
    autosaver = window.autosaver
    try:
        if not window.is_modified():
            return "You have no unsaved changes."
        path = autosaver.autosave()
    except Exception as exc:  # the project itself may be what the bug broke
        return f"The autosave failed too ({type(exc).__name__}); use File ▸ Save As to keep your work."
    if path is None:
        return f"The {autosaver.last_error or 'autosave failed'}; use File ▸ Save As to keep your work."
    return f"Your work is kept in the autosave ({path})."


def _project_path(args: Any) -> tuple[Path | None, str | None]:
    if getattr(args, "project", None):
        return Path(args.project), None
    if getattr(args, "demo", False) or getattr(args, "screenshot", None):
        try:
            from apdesk.demo.resources import demo_project_path
            return demo_project_path(), None
        except (ImportError, FileNotFoundError) as exc:
            return None, f"the demo project is not available: {exc}"
    return None, None


def _no_display() -> bool:
    """True on Linux without an X11 / Wayland display and no explicit Qt platform (Qt would abort)."""
    return (sys.platform.startswith("linux") and not os.environ.get("QT_QPA_PLATFORM")
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"))


def run_gui(args: Any) -> int:
    """Entry point of ``apdesk`` without a subcommand (see the module docstring)."""
    try:
        return _start_workspace(args)
    except WorkspaceStartError as exc:
        sys.stderr.write(error_line(exc.message) + "\n")
        return EXIT_BAD_INPUT


def _start_workspace(args: Any) -> int:
    screenshot = getattr(args, "screenshot", None)
    if screenshot:
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    elif _no_display():
        raise WorkspaceStartError("no display to open the workspace on (DISPLAY / WAYLAND_DISPLAY unset); "
                      "use --screenshot PNG for a headless rendering, or the subcommands (apdesk solve --help)")
    project_path, problem = _project_path(args)
    if problem:
        raise WorkspaceStartError(problem)
    if project_path is not None and not project_path.is_file():
        raise WorkspaceStartError(f"{project_path}: no such project file")

    app = make_application()
    from apdesk.qt.main_window import MainWindow

    window = MainWindow(persistent=not screenshot)
    if screenshot:
        window.resize(*SCREENSHOT_SIZE)
        window.setFixedSize(*SCREENSHOT_SIZE)
    else:
        window.show()  # every question at start (an autosave to recover, a file that cannot be read) over the window
    if project_path is not None and not window.open_project(project_path, interactive=not screenshot):
        if screenshot:
            raise WorkspaceStartError(f"could not open {project_path}: {window.statusBar().currentMessage()}")
    if project_path is None and not screenshot:
        window.offer_recovery_at_start()
    window.show()
    if screenshot:
        message = render_screenshot(window, Path(screenshot), getattr(args, "select", None))
        window.close()
        if message:
            raise WorkspaceStartError(message)
        print(f"wrote {screenshot}")
        return 0
    if getattr(args, "select", None):
        window.select_point(args.select)
    with InternalErrorDialogs(window, keep_work=lambda: keep_work_in_the_autosave(window)):
        return int(app.exec())
