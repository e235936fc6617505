"""Tools ▸ Dense model…: the dialog runs the dense model off the GUI thread, cancels cleanly, shows the result and
reads the height under the mouse (real mouse-move events on the view's viewport)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtTest import QTest

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.export.dense import DENSE_JSON, DISPARITY_NAMES, SURFACE_NAMES, DenseOptions, run_dense  # noqa: E402
from apdesk.io.project_file import load_project  # noqa: E402
from apdesk.qt.dense_dialog import VIEW_DISPARITY, VIEW_HILLSHADE, DenseDialog  # noqa: E402

#: Where the screenshots go when set (looked at by hand; not needed by the assertions).
SHOTS = os.environ.get("APDESK_TEST_SCREENSHOTS")


@pytest.fixture(scope="module")
def project_file(tmp_path_factory):
    return ts.terrain_pair().write(tmp_path_factory.mktemp("terrain"))[3]


def _dialog(qtbot, project_file, out):
    dialog = DenseDialog(load_project(project_file))
    qtbot.addWidget(dialog)
    dialog.out_edit.setText(str(out))
    dialog.show()
    qtbot.waitExposed(dialog)
    return dialog


def _screen_of(view, col, row) -> QPoint:
    scene_point = view.viewbox.mapViewToScene(QPointF(col, row))
    return view.graphics.mapFromScene(scene_point)


def test_run_shows_the_hillshade_and_hover_reads_the_height_of_the_cell(qtbot, project_file, tmp_path):
    dialog = _dialog(qtbot, project_file, tmp_path / "out")
    with qtbot.waitSignal(dialog.dense_finished, timeout=60000) as done:
        QTest.mouseClick(dialog.run_button, Qt.MouseButton.LeftButton)
    assert [Path(p).name for p in done.args[0]] == DISPARITY_NAMES + SURFACE_NAMES + [DENSE_JSON]
    view = dialog.result_view
    assert view.view_box.currentText() == VIEW_HILLSHADE and "object coordinates" in view.readout.text()
    products = view.products
    rows, cols = np.nonzero(np.isfinite(products.dsm))
    r, c = int(np.median(rows)), int(np.median(cols))
    r, c = next((rr, cc) for rr, cc in zip(rows, cols) if abs(rr - r) + abs(cc - c) < 3)
    if SHOTS:
        dialog.grab().save(str(Path(SHOTS) / "dense-dialog-hillshade.png"))
    QTest.mouseMove(view.graphics.viewport(), _screen_of(view, c, r))
    qtbot.waitUntil(lambda: "height Z" in view.readout.text(), timeout=2000)
    shown = float(view.readout.text().split("height Z")[1].split()[0])
    # the cell under the mouse (±1 cell for the rounding of the screen position)
    near = products.dsm[max(0, r - 1):r + 2, max(0, c - 1):c + 2]
    assert np.nanmin(near) - 1e-3 <= shown <= np.nanmax(near) + 1e-3
    view.view_box.setCurrentText(VIEW_DISPARITY)
    qtbot.wait(50)  # the view box applies its new range on the next event loop turn
    h, w = products.disparity.shape
    QTest.mouseMove(view.graphics.viewport(), _screen_of(view, w // 2, h // 2))
    qtbot.waitUntil(lambda: "parallax" in view.readout.text(), timeout=2000)
    assert "X " in view.readout.text() and "Z " in view.readout.text()
    if SHOTS:
        dialog.grab().save(str(Path(SHOTS) / "dense-dialog-disparity.png"))


def test_cancel_leaves_nothing_behind_and_says_so(qtbot, project_file, tmp_path, monkeypatch):
    out = tmp_path / "out"
    dialog = _dialog(qtbot, project_file, out)
    dialog.options = lambda: DenseOptions(strip_rows=16, overlap_rows=8)  # many small strips

    def slow_run_dense(*args, progress, **kw):  # a slow machine: every progress step takes 50 ms
        def slow(fraction, message):
            time.sleep(0.05)
            progress(fraction, message)
        return run_dense(*args, progress=slow, **kw)

    monkeypatch.setattr("apdesk.qt.dense_dialog.run_dense", slow_run_dense)
    with qtbot.waitSignal(dialog.dense_failed, timeout=60000) as failed:
        dialog.start()
        qtbot.waitUntil(lambda: dialog.progress.value() > 0, timeout=30000)
        QTest.mouseClick(dialog.cancel_button, Qt.MouseButton.LeftButton)
    assert "cancelled" in failed.args[0] and "nothing was written" in failed.args[0]
    assert not dialog.running and dialog.cancel_button.text() == "Close"
    assert not out.exists() or not [p for p in out.iterdir()]


def test_an_output_folder_that_is_an_input_is_refused_before_any_work(qtbot, project_file):
    dialog = _dialog(qtbot, project_file, project_file.parent)
    (project_file.parent / "points.ply").write_bytes(b"not a cloud")
    project = load_project(project_file)
    project.images["left"] = project_file.parent / "points.ply"  # an input under a product's name
    dialog.project = project
    with qtbot.waitSignal(dialog.dense_failed, timeout=2000) as failed:
        dialog.start()
    assert "input" in failed.args[0] and not dialog.running
    assert (project_file.parent / "points.ply").read_bytes() == b"not a cloud"


def test_the_tools_menu_opens_the_dialog_on_the_window_project(make_main_window, project_file, qtbot):
    main = make_main_window(persistent=False)
    with qtbot.waitSignal(main.images_ready, timeout=20000):
        assert main.open_project(project_file, interactive=False)
    tools = next(m.menu() for m in main.menuBar().actions() if m.text() == "&Tools")
    assert main.act_dense in tools.actions()
    main.act_dense.trigger()
    dialog = main.dense_dialog
    assert dialog.isVisible() and dialog.project is main.project
    dialog.close()
