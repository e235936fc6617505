"""Persistent preferences of the workspace (QSettings): window layout, recent files, the loupe (on, placement),
fine-tune of every new click.

All settings go through :func:`app_settings`, an INI file in the user's config
directory (organisation / application ``apdesk``). Tests redirect it with
``QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, tmpdir)``.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QByteArray, QSettings
from PySide6.QtWidgets import QMainWindow

from apdesk.qt.loupe import FOLLOWS_BY_DEFAULT

ORGANISATION = "apdesk"
APPLICATION = "apdesk"
#: Number of entries in File ▸ Recent files.
RECENT_MAX = 10


def app_settings() -> QSettings:
    """The settings store of apdesk (INI format, user scope)."""
    return QSettings(QSettings.Format.IniFormat, QSettings.Scope.UserScope, ORGANISATION, APPLICATION)


def recovery_directory(settings: QSettings) -> Path:
    """Directory for autosave / recovery files: next to the settings file."""
    return Path(settings.fileName()).resolve().parent / "recovery"


def _as_list(value) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value] if value else []
    return [str(v) for v in value]


def recent_files(settings: QSettings) -> list[Path]:
    """Recently opened project files that still exist, newest first."""
    return [Path(p) for p in _as_list(settings.value("recent/files")) if Path(p).is_file()]


def add_recent_file(settings: QSettings, path: Path | str) -> list[Path]:
    """Put ``path`` first in the recent-files list (no duplicates, at most RECENT_MAX)."""
    path = str(Path(path).resolve())
    entries = [p for p in _as_list(settings.value("recent/files")) if p != path]
    entries = [path] + entries[:RECENT_MAX - 1]
    settings.setValue("recent/files", entries)
    return [Path(p) for p in entries]


def _flag(settings: QSettings, key: str, default: bool) -> bool:
    """A stored on/off choice (the INI file holds ``true`` / ``false`` as text)."""
    value = settings.value(key, default)
    return value if isinstance(value, bool) else str(value).lower() in ("true", "1")


def loupe_follows(settings: QSettings) -> bool:
    """View ▸ Loupe follows the cursor (default :data:`apdesk.qt.loupe.FOLLOWS_BY_DEFAULT`)."""
    return _flag(settings, "view/loupe_follows", FOLLOWS_BY_DEFAULT)


def set_loupe_follows(settings: QSettings, follows: bool) -> None:
    settings.setValue("view/loupe_follows", bool(follows))


def loupe_on(settings: QSettings) -> bool:
    """View ▸ Loupe (L): on or off, as the operator left it (off for a new user)."""
    return _flag(settings, "view/loupe", False)


def set_loupe_on(settings: QSettings, on: bool) -> None:
    settings.setValue("view/loupe", bool(on))


def fine_tune_every_click(settings: QSettings) -> bool:
    """Edit ▸ Fine-tune every new click: the operator's way of measuring, not the project's (off for a new user)."""
    return _flag(settings, "measure/fine_tune_every_click", False)


def set_fine_tune_every_click(settings: QSettings, on: bool) -> None:
    settings.setValue("measure/fine_tune_every_click", bool(on))


def save_window_layout(settings: QSettings, window: QMainWindow, layout_mode: str | None = None) -> None:
    """Geometry and dock state, and which arrangement (:mod:`apdesk.qt.window_layout`) the state is of."""
    settings.setValue("window/geometry", window.saveGeometry())
    settings.setValue("window/state", window.saveState())
    if layout_mode:
        settings.setValue("window/layout", layout_mode)


def saved_layout_mode(settings: QSettings) -> str | None:
    """The arrangement the saved dock state is of (``"wide"`` / ``"compact"``), ``None`` if not known."""
    value = settings.value("window/layout")
    return value if value in ("wide", "compact") else None


def restore_window_layout(settings: QSettings, window: QMainWindow) -> bool:
    """Restore geometry and dock layout; False when nothing (valid) was stored."""
    geometry = settings.value("window/geometry")
    state = settings.value("window/state")
    ok = False
    if isinstance(geometry, QByteArray) and not geometry.isEmpty():
        ok = window.restoreGeometry(geometry)
    if isinstance(state, QByteArray) and not state.isEmpty():
        ok = window.restoreState(state) and ok
    return ok
