"""Shared test setup: Qt runs offscreen; GUI tests get isolated QSettings and a seeded stereo scene."""

from __future__ import annotations

import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _settings_never_in_home(tmp_path_factory):
    """Any QSettings a Qt test creates goes to a temp dir, never the user's config."""
    if "PySide6" in sys.modules:  # only tests that use Qt (pure tests stay Qt-free)
        from PySide6.QtCore import QSettings

        QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope,
                          str(tmp_path_factory.getbasetemp() / "qsettings"))


@pytest.fixture
def isolated_settings(tmp_path):
    """QSettings (INI, user scope) redirected to a temp dir; returns apdesk's settings object."""
    from PySide6.QtCore import QSettings

    from apdesk.qt.settings import app_settings

    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, str(tmp_path / "settings"))
    return app_settings()


def _look_at(C, target):
    forward = (target - C) / np.linalg.norm(target - C)
    right = np.cross(forward, [0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.vstack([right, down, forward])


def make_stereo_scene():
    """Seeded two-camera scene: ``(points, size)`` with 16 exactly projected points.

    The first four points carry the roles G0..G3 (in general position, G3 off the
    plane of the others); image size ``(640, 480)`` px; pixel convention of
    :mod:`apdesk.core.conventions`.
    """
    from apdesk.project.model import BASIC_ROLES, Point

    rng = np.random.default_rng(7)
    size = (640, 480)
    K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
    target = np.array([0.0, 0.0, 10.0])
    cams = []
    for C in (np.array([-1.2, 0.1, 0.0]), np.array([1.3, -0.2, 0.4])):
        cams.append((K @ _look_at(C, target), C))
    X = np.column_stack([rng.uniform(-3, 3, 16), rng.uniform(-2, 2, 16), rng.uniform(8, 12, 16)])
    X[:4] = [[-2.5, -1.5, 9.0], [2.5, -1.2, 10.5], [-2.0, 1.6, 11.0], [1.8, 1.4, 8.2]]
    pts = []
    for i, Xi in enumerate(X):
        xy = []
        for P, C in cams:
            v = P @ (Xi - C)
            xy.append((float(v[0] / v[2]), float(v[1] / v[2])))
        role = BASIC_ROLES[i] if i < 4 else None
        pts.append(Point(str(i + 1), role=role, left=xy[0], right=xy[1]))
    return pts, size


@pytest.fixture
def stereo_scene():
    """See :func:`make_stereo_scene`."""
    return make_stereo_scene()


@pytest.fixture
def textured_image():
    """``make(width, height, seed)`` → a smooth random uint8 texture (grey)."""
    import cv2

    def make(width: int, height: int, seed: int = 1) -> np.ndarray:
        rng = np.random.default_rng(seed)
        noise = rng.integers(0, 256, (height // 8 + 2, width // 8 + 2)).astype(np.uint8)
        img = cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC)
        return (img // 2 + 40).astype(np.uint8)  # mid-grey: overlay colours stand out

    return make


@pytest.fixture
def make_main_window(qtbot, isolated_settings, monkeypatch):
    """``make(persistent=True)`` → a shown :class:`MainWindow` (1400 x 900) on isolated settings.

    Modal questions answer "Discard" unless a test patches them itself; the windows are
    closed without prompts at teardown.
    """
    from PySide6.QtWidgets import QApplication, QMessageBox

    from apdesk.qt.main_window import MainWindow

    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.question",
                        lambda *a, **k: QMessageBox.StandardButton.Discard)
    created = []

    def make(persistent: bool = True):
        win = MainWindow(settings=isolated_settings, persistent=persistent)
        win.resize(1400, 900)
        win.show()
        qtbot.waitExposed(win)
        created.append(win)
        return win

    yield make
    for win in created:
        win.undo_stack.setClean()
        win._dirty = False
        win.close()
        win.deleteLater()
    QApplication.processEvents()


@pytest.fixture
def scene_window(qtbot, make_main_window, stereo_scene):
    """A window (not persistent) showing the 16 points of :func:`make_stereo_scene` on flat 640 x 480 photographs,
    fitted and solved."""
    from apdesk.project.model import Project

    win = make_main_window(persistent=False)
    project = Project()
    project.replace_points(stereo_scene[0])
    win.set_project(project)
    for side in ("left", "right"):
        win.panes[side].set_image_array(np.full((480, 640), 90, np.uint8))
    win.fit_all()
    qtbot.waitUntil(lambda: not win.solving and win.workspace.solution is not None, timeout=5000)
    return win
