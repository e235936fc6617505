"""The single-photograph tool's file dialogs open where the user works, never in the working directory.

Real dialogs: each test opens the tool's own QFileDialog through its button's slot and reads, from the dialog
on screen, the folder and the file name it proposes.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QApplication, QDialog, QFileDialog, QLineEdit

from apdesk.demo.resources import demo_project_path
from apdesk.qt.single_photo import open_single_photo

pytestmark = pytest.mark.gui


def _run_dialog(qtbot, open_it, answer: Path | None = None) -> tuple[Path, str]:
    """Open a file dialog with ``open_it()``; return (its folder, its file-name field); choose ``answer`` or cancel."""
    seen: dict = {"looks": 0}

    def look() -> None:
        shown = [w for w in QApplication.topLevelWidgets() if isinstance(w, QFileDialog) and w.isVisible()]
        if not shown:
            seen["looks"] += 1
            if seen["looks"] < 250:  # 5 s
                QTimer.singleShot(20, look)
            return
        dialog = shown[0]
        seen["folder"] = Path(dialog.directory().absolutePath())
        field = dialog.findChild(QLineEdit, "fileNameEdit")  # Qt's own (non-native) dialog
        seen["name"] = field.text() if field is not None else ""
        if answer is None:
            dialog.reject()
            return
        # as the operator does: the whole path typed into the file-name field, then Open. (Was selectFile() and
        # done(Accepted): the dialog moves to the path's folder asynchronously and may empty the field when the
        # folder is listed, so about one run in four answered a name in the old folder, or none and hung.)
        field.setText(str(answer))
        dialog.accept()
        if dialog.isVisible():  # refused: never leave a modal dialog open
            seen["refused"] = dialog.selectedFiles()
            dialog.reject()

    QTimer.singleShot(20, look)
    open_it()
    assert "folder" in seen, "no file dialog was shown"
    assert "refused" not in seen, seen
    return seen["folder"], seen["name"]


@pytest.fixture
def saved_workspace(make_main_window, tmp_path, textured_image):
    mw = make_main_window(persistent=False)
    mw.panes["left"].set_image_array(textured_image(320, 240, seed=3))
    (tmp_path / "site").mkdir()
    assert mw.save_to(tmp_path / "site" / "site.apdesk.json")
    yield mw
    window = getattr(mw, "single_photo_window", None)
    if window is not None:
        window.close()


def test_imports_open_next_to_the_project_then_where_the_user_last_chose(qtbot, saved_workspace, tmp_path,
                                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)  # the working directory is where the old dialogs opened
    tool = open_single_photo(saved_workspace)
    folder, _ = _run_dialog(qtbot, tool.import_dialog)
    assert folder == tmp_path / "site"
    elsewhere = tmp_path / "survey"
    elsewhere.mkdir()
    (elsewhere / "control.csv").write_text("id,x,y,X,Y,Z\n")
    _run_dialog(qtbot, tool.import_dialog, answer=elsewhere / "control.csv")
    folder, _ = _run_dialog(qtbot, tool.import_fiducials_dialog)
    assert folder == elsewhere
    folder, name = _run_dialog(qtbot, tool.save_dialog)
    assert folder == elsewhere and name == "control.csv"


def test_a_save_from_the_demo_never_proposes_the_bundled_data(qtbot, make_main_window, monkeypatch, tmp_path):
    documents = tmp_path / "Documents"
    documents.mkdir()
    monkeypatch.setattr("apdesk.qt.single_photo.documents_dir", lambda: documents)
    mw = make_main_window(persistent=False)
    assert mw.open_project(demo_project_path(), interactive=False)
    tool = open_single_photo(mw)
    try:
        folder, _ = _run_dialog(qtbot, tool.import_dialog)
        assert folder == Path(demo_project_path()).parent  # reading the demo's own files is fine
        folder, name = _run_dialog(qtbot, tool.save_dialog)
        assert folder == documents and name == "control.csv"
    finally:
        tool.close()
