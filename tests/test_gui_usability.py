"""Defects of the new-user test: the bundled demo is never written, readable refusals, clicks, shortcuts."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from apdesk.commands.points import MovePointCommand
from apdesk.demo.resources import RESOURCES_ENV, resources_dir

pytestmark = pytest.mark.gui


def _tree_bytes(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def bundled_copy(tmp_path, monkeypatch):
    """A copy of the demo data that apdesk takes for its installed resources (``APDESK_RESOURCES``)."""
    folder = tmp_path / "share" / "apdesk-resources"
    shutil.copytree(resources_dir(), folder)
    monkeypatch.setenv(RESOURCES_ENV, str(folder))
    assert resources_dir() == folder
    return folder


def test_save_of_the_bundled_demo_asks_where_and_never_writes_the_bundled_data(qtbot, make_main_window,
                                                                            bundled_copy, tmp_path, monkeypatch):
    before = _tree_bytes(bundled_copy)
    win = make_main_window(persistent=True)
    assert win.open_project(bundled_copy / "demo.apdesk.json", interactive=False)
    point = win.project.points[4]
    old_xy = point.xy("left")
    win.push_edit(MovePointCommand, win.project, point.id, "left", (old_xy[0] + 15.0, old_xy[1]))
    assert win.is_modified()
    assert win.autosaver.autosave() is not None  # the recovery copy goes elsewhere

    asked = []
    target = tmp_path / "mine" / "my demo.apdesk.json"
    target.parent.mkdir()

    def save_dialog(parent, caption, default, *args, **kwargs):
        asked.append(Path(default))
        return str(target), ""

    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName", save_dialog)
    assert win.save()
    assert _tree_bytes(bundled_copy) == before  # byte-identical: project, photographs, everything
    assert len(asked) == 1 and bundled_copy not in asked[0].parents  # Save acted as Save As, outside the bundle
    assert asked[0].name.endswith(".apdesk.json")
    assert win.project.path == target.resolve() and not win.is_modified()

    from apdesk.io.project_file import load_project
    saved = load_project(target)
    assert saved.point(point.id).xy("left") == (old_xy[0] + 15.0, old_xy[1])
    assert saved.images["left"] == (bundled_copy / "merton" / "001.jpg").resolve()  # photos still found

    # a second Ctrl+S saves to the user's file without asking again
    win.push_edit(MovePointCommand, win.project, point.id, "left", old_xy)
    assert win.save() and len(asked) == 1 and _tree_bytes(bundled_copy) == before


def test_save_as_into_the_bundled_folder_is_refused_with_a_reason(qtbot, make_main_window, bundled_copy,
                                                                 monkeypatch):
    before = _tree_bytes(bundled_copy)
    win = make_main_window(persistent=False)
    assert win.open_project(bundled_copy / "demo.apdesk.json", interactive=False)
    win.push_edit(MovePointCommand, win.project, win.project.points[4].id, "left", (100.0, 100.0))
    warned = []
    monkeypatch.setattr("apdesk.qt.window_files.QFileDialog.getSaveFileName",
                        lambda *a, **k: (str(bundled_copy / "demo.apdesk.json"), ""))
    monkeypatch.setattr("apdesk.qt.window_files.QMessageBox.warning", lambda *a, **k: warned.append(a[2]))
    assert not win.save_as()
    assert _tree_bytes(bundled_copy) == before and win.is_modified()
    assert warned and "bundled" in warned[0]
