"""The export dialog and the stereo view (offscreen Qt): figures, preview, export in a worker, Cancel."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("PySide6")
pytestmark = pytest.mark.gui

from apdesk.io.project_file import load_project  # noqa: E402

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
SHOTS = os.environ.get("APDESK_SHOTS")  # set to a folder to keep the screenshots for a look


class _Window:
    """What the dialog needs of the main window."""

    def __init__(self, project):
        self.project, self.solution = project, None


@pytest.fixture
def dialog(qtbot):
    from apdesk.qt.export_dialog import ExportDialog

    project = load_project(RESOURCES / "merton" / "merton.apdesk.json")
    dlg = ExportDialog(project, None)
    qtbot.addWidget(dlg)
    dlg.show()
    qtbot.waitUntil(lambda: dlg.view.image_item.image is not None, timeout=20000)
    return dlg


def _shot(widget, name):
    img = widget.grab().toImage()
    if SHOTS:
        img.save(str(Path(SHOTS) / name))
    return img


def test_dialog_shows_the_verified_pair_and_a_preview(dialog):
    assert dialog.pair and dialog.export_button.isEnabled()
    assert "Vertical parallax" in dialog.status.text() and "px rms" in dialog.status.text()
    img = _shot(dialog, "export_dialog.png")
    # the preview area holds the anaglyph: red and cyan pixels both present in the view
    view = dialog.view.graphics.grab().toImage()
    w, h = view.width(), view.height()
    reds = cyans = 0
    for y in range(0, h, 7):
        for x in range(0, w, 7):
            c = view.pixelColor(x, y)
            if c.red() > c.green() + 40:
                reds += 1
            elif c.green() > c.red() + 40 and abs(c.green() - c.blue()) < 30:
                cyans += 1
    assert reds > 20 and cyans > 20
    assert img.width() > 600
    dialog.view.set_mode("side_by_side")
    _shot(dialog.view, "stereo_side_by_side.png")
    par = dialog.view.parallaxes()
    assert len(par) == len(dialog.pair.points) and max(abs(v) for _, _, v in par) < 1.0


def test_method_change_recomputes(dialog, qtbot):
    with qtbot.waitSignal(dialog.preview_ready, timeout=20000):
        dialog.method_box.setCurrentIndex(1)
    assert dialog.pair and dialog.pair.method == "3.2"


def test_export_runs_in_a_worker_and_writes_the_products(dialog, qtbot, tmp_path):
    dialog.out_edit.setText(str(tmp_path / "out"))
    with qtbot.waitSignal(dialog.export_finished, timeout=60000) as blocker:
        dialog.start_export()
        assert dialog.running
    names = sorted(Path(p).name for p in blocker.args[0])
    assert names == ["anaglyph.png", "left_normal.png", "normal_case.json", "right_normal.png"]
    assert dialog.progress.value() == 1000 and not dialog.running


def test_cancel_leaves_nothing_behind(dialog, qtbot, tmp_path, monkeypatch):
    import apdesk.export.resample as resample

    monkeypatch.setattr(resample, "STRIP_ROWS", 8)
    out = tmp_path / "cancelled"
    dialog.out_edit.setText(str(out))
    with qtbot.waitSignal(dialog.export_failed, timeout=60000) as blocker:
        dialog.start_export()
        dialog.cancel_button.click()  # Cancel while running
    assert "cancelled" in blocker.args[0]
    assert not out.exists() or list(out.iterdir()) == []


def test_open_export_dialog_from_a_window(qtbot):
    from PySide6.QtWidgets import QWidget

    from apdesk.qt.export_dialog import open_export_dialog

    class Win(QWidget):
        pass

    win = Win()
    qtbot.addWidget(win)
    win.project = load_project(RESOURCES / "merton" / "merton.apdesk.json")
    win.solution = None
    dlg = open_export_dialog(win)
    assert dlg is not None and dlg.pair
    assert open_export_dialog(win) is dlg
    dlg.close()


def test_stereo_view_places_markers_at_output_pixels(qtbot):
    from apdesk.qt.stereo_view import StereoView

    view = StereoView()
    qtbot.addWidget(view)
    left = np.zeros((50, 80), np.uint8)
    left[20, 30] = 255
    right = np.zeros((50, 80), np.uint8)
    right[20, 25] = 255
    view.set_pair(left, right, (80, 50), [{"id": "a", "left": [30.0, 20.0], "right": [25.0, 20.0]}])
    assert view.parallaxes() == [("a", 5.0, 0.0)]
    assert view.table.rowCount() == 1 and view.table.item(0, 1).data(0) == 5.0
    xs, ys = view.markers.getData()
    assert list(xs) == [30.0] and list(ys) == [20.0]
    rect = view.image_item.mapRectToParent(view.image_item.boundingRect())
    assert rect.left() == pytest.approx(-0.5) and rect.width() == pytest.approx(80)
    view.set_mode("side_by_side")
    xs, _ = view.markers.getData()
    assert len(xs) == 2 and xs[1] > 80
