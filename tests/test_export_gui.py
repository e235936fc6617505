"""The export dialog and the stereo view (offscreen Qt), opened from the real main window on the demo pair.

Palette and style of the window, a readable parallax table, a default output folder that is never inside the
bundled data, previews that are the exported images, and the whole flow File ▸ Export normal case… → preview →
Export / Cancel, including an unsolved project.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import PySide6  # noqa: E402,F401  (a dependency: fail, never skip)
pytestmark = pytest.mark.gui

from apdesk.io.project_file import load_project  # noqa: E402

SHOTS = os.environ.get("APDESK_SHOTS")  # set to a folder to keep the screenshots for a look


def _demo_path() -> Path:
    from apdesk.demo.resources import demo_project_path

    return demo_project_path()


def _shot(widget, name):
    img = widget.grab().toImage()
    if SHOTS:
        img.save(str(Path(SHOTS) / name))
    return img


@pytest.fixture
def documents(tmp_path, monkeypatch):
    """The user's Documents folder, redirected to a temp dir."""
    docs = tmp_path / "Documents"
    docs.mkdir()
    monkeypatch.setattr("apdesk.qt.export_dialog.documents_dir", lambda: docs)
    return docs


@pytest.fixture
def dark_window(make_main_window, documents, qtbot):
    """The real main window with a dark palette of its own, the demo project open and solved."""
    from PySide6.QtGui import QColor, QPalette

    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    palette = QPalette(win.palette())
    for role, colour in ((QPalette.ColorRole.Window, QColor(43, 45, 49)), (QPalette.ColorRole.Base, QColor(30, 31, 34)),
                         (QPalette.ColorRole.WindowText, QColor(225, 227, 230)),
                         (QPalette.ColorRole.Text, QColor(225, 227, 230)),
                         (QPalette.ColorRole.Button, QColor(43, 45, 49)),
                         (QPalette.ColorRole.ButtonText, QColor(225, 227, 230))):
        palette.setColor(role, colour)
    win.setPalette(palette)
    assert win.open_project(_demo_path(), interactive=False)
    assert wait_until_ready(win, 30)
    return win


def _open_dialog(win, qtbot):
    win.act_export_normal.trigger()
    dlg = win._export_dialog
    qtbot.waitUntil(lambda: dlg.view.image_item.image is not None, timeout=20000)
    return dlg


@pytest.fixture
def dialog(dark_window, qtbot):
    dlg = _open_dialog(dark_window, qtbot)
    yield dlg
    dlg.close()


# ---- 1. one application ---------------------------------------------------------------------------------------
def test_dialog_from_the_window_has_the_windows_palette_and_a_dark_grab(dialog, dark_window):
    from PySide6.QtGui import QPalette

    assert dialog.parent() is dark_window and dialog.pair
    for role in (QPalette.ColorRole.Window, QPalette.ColorRole.Base, QPalette.ColorRole.Text):
        assert dialog.palette().color(role) == dark_window.palette().color(role)
    table = dialog.view.table.palette()
    assert table.color(QPalette.ColorRole.Base) == dark_window.palette().color(QPalette.ColorRole.Base)
    # the window's palette sets Base only: the table's alternate rows follow it (dark), never white rows
    assert table.color(QPalette.ColorRole.AlternateBase).lightness() < 80
    img = _shot(dialog, "export_dialog_anaglyph.png")
    # probe the dialog's background below the verification box: the window's dark grey, not a light default
    box = dialog.check_box.geometry()
    probe = img.pixelColor(box.left() + 5, box.bottom() + 60)
    assert probe.lightness() < 80, probe.name()


# ---- 2. the parallax table ------------------------------------------------------------------------------------
def _table_is_readable(table):
    from PySide6.QtCore import Qt

    assert table.horizontalScrollBarPolicy() == Qt.ScrollBarPolicy.ScrollBarAlwaysOff
    assert table.content_width() <= table.viewport().width(), "columns clipped"
    fm = table.fontMetrics()
    for c in range(table.columnCount()):
        header = table.horizontalHeaderItem(c).text()
        assert table.columnWidth(c) >= table.horizontalHeader().fontMetrics().horizontalAdvance(header) + 8
        for r in range(table.rowCount()):
            assert table.columnWidth(c) >= fm.horizontalAdvance(table.item(r, c).text()) + 8


def test_parallax_table_fits_its_columns_with_two_decimals(dialog, qtbot):
    table = dialog.view.table
    assert table.rowCount() == len(dialog.pair.points) > 8
    _table_is_readable(table)
    by_id = {p["id"]: p for p in dialog.pair.points}
    for r in range(table.rowCount()):
        p = by_id[table.item(r, 0).text()]
        for c, k in ((1, 0), (2, 1)):
            text = table.item(r, c).text().replace("−", "-")
            assert len(text.split(".")[1]) == 2
            assert float(text) == pytest.approx(p["left"][k] - p["right"][k], abs=0.0051)
    ids = [table.item(r, 0).text() for r in range(table.rowCount())]
    numbers = [int(i.lstrip("MG")) for i in ids]
    assert numbers == sorted(numbers)  # natural order: M17 before M126
    table.sortItems(2)
    column = [float(table.item(r, 2).text().replace("−", "-")) for r in range(table.rowCount())]
    assert column == sorted(column)  # sorted as numbers, not as text
    dialog.view.select_points([ids[0], ids[-1]])
    assert {table.item(i.row(), 0).text() for i in table.selectedItems()} == {ids[0], ids[-1]}
    assert len(dialog.view.selected_markers.getData()[0]) == 2
    window = dialog.open_stereo_view()
    qtbot.waitUntil(lambda: window.view.image_item.image is not None, timeout=20000)
    _table_is_readable(window.view.table)


# ---- 3. the default output folder -----------------------------------------------------------------------------
def test_default_output_folder_is_never_inside_the_bundled_data(dialog, documents, dark_window, tmp_path, qtbot):
    from apdesk.demo.resources import resources_dir
    from apdesk.qt.export_dialog import default_output_dir

    default = Path(dialog.out_edit.text())
    assert resources_dir().resolve() not in default.resolve().parents
    assert default == documents / "apdesk" / "demo_normal_case"
    # a project in a user folder exports next to itself; one whose folder cannot be written falls back
    project = load_project(_demo_path())
    project.path = tmp_path / "site" / "survey.apdesk.json"
    (tmp_path / "site").mkdir()
    assert default_output_dir(project) == tmp_path / "site" / "survey_normal_case"
    (tmp_path / "afile").write_text("x")
    project.path = tmp_path / "afile" / "inside.apdesk.json"
    assert default_output_dir(project) == documents / "apdesk" / "inside_normal_case"
    # the folder used last is remembered (QSettings) and offered again
    chosen = tmp_path / "chosen"
    dialog.out_edit.setText(str(chosen))
    dialog.homographies_check.setChecked(True)
    with qtbot.waitSignal(dialog.export_finished, timeout=20000):
        dialog.start_export()
    assert default_output_dir(dark_window.project, dark_window.settings) == chosen
    other = load_project(_demo_path())
    other.path = None
    assert default_output_dir(other, dark_window.settings) == tmp_path / "untitled_normal_case"


# ---- 4. the views show the exported images --------------------------------------------------------------------
def test_side_by_side_rows_agree_and_previews_are_the_exported_images(dialog, qtbot, tmp_path):
    import cv2

    view = dialog.view
    view.set_mode("side_by_side")
    _shot(view, "stereo_view_side_by_side.png")
    positions = view.marker_positions()
    assert len(positions) == len(dialog.pair.points)
    for pid, ((xl, yl), (xr, yr)) in positions.items():
        assert abs(yl - yr) < 1.0, pid  # same height
        assert xr > view.right_offset() - 0.5 > xl
    # both canvases equally wide; the right one starts after the left one and the gap
    w, h = dialog.pair.output_size
    rect = view.image_item.mapRectToParent(view.image_item.boundingRect())
    assert rect.width() == pytest.approx(view.right_offset() + w, rel=1e-9)
    assert rect.height() == pytest.approx(h)
    # what is shown are the pair's images: export them and compare with the preview at its scale
    left_preview, right_preview = view._left, view._right
    out = tmp_path / "export"
    dialog.out_edit.setText(str(out))
    with qtbot.waitSignal(dialog.export_finished, timeout=30000):
        dialog.start_export()
    doc = json.loads((out / "normal_case.json").read_text())
    assert np.allclose(doc["H_left"], dialog.pair.H_left) and np.allclose(doc["H_right"], dialog.pair.H_right)
    for name, preview in (("left_normal.png", left_preview), ("right_normal.png", right_preview)):
        full = cv2.imread(str(out / name), cv2.IMREAD_GRAYSCALE)
        assert (full.shape[1], full.shape[0]) == (w, h)
        small = cv2.resize(full, (preview.shape[1], preview.shape[0]), interpolation=cv2.INTER_AREA)
        grey = cv2.cvtColor(preview, cv2.COLOR_RGB2GRAY) if preview.ndim == 3 else preview
        inside = (small > 0) & (grey > 0)
        assert inside.mean() > 0.3
        diff = np.abs(small.astype(float) - grey.astype(float))[inside]
        assert np.median(diff) < 8, np.median(diff)
    # turning the projective correction off changes the homographies; the preview follows the same pair
    before = dialog.pair.H_left.copy()
    with qtbot.waitSignal(dialog.preview_ready, timeout=20000):
        dialog.correction_check.setChecked(False)
    assert not np.allclose(dialog.pair.H_left, before)
    assert view._size == tuple(dialog.pair.output_size)
    assert [p["id"] for p in view._points] == [p["id"] for p in dialog.pair.points]
    assert view.marker_positions()[dialog.pair.points[0]["id"]][0] == tuple(dialog.pair.points[0]["left"])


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
    assert view.table.rowCount() == 1 and view.table.item(0, 1).text() == "+5.00"
    assert view.table.item(0, 2).text() == "0.00"
    xs, ys = view.markers.getData()
    assert list(xs) == [30.0] and list(ys) == [20.0]
    rect = view.image_item.mapRectToParent(view.image_item.boundingRect())
    assert rect.left() == pytest.approx(-0.5) and rect.width() == pytest.approx(80)
    view.set_mode("side_by_side")
    xs, ys = view.markers.getData()
    assert len(xs) == 2 and xs[1] == pytest.approx(25.0 + view.right_offset()) and ys[0] == ys[1]
    view.select_points(["a"])
    assert len(view.selected_markers.getData()[0]) == 2
    with pytest.raises(ValueError):
        view.set_pair(left, right[:40], (80, 50))


# ---- 5. the whole flow from the window ------------------------------------------------------------------------
def test_export_from_the_window_writes_valid_products(dialog, qtbot, tmp_path):
    dialog.out_edit.setText(str(tmp_path / "out"))
    dialog.view.set_mode("side_by_side")
    _shot(dialog, "export_dialog_side_by_side.png")
    with qtbot.waitSignal(dialog.export_finished, timeout=30000) as blocker:
        dialog.start_export()
        assert dialog.running and dialog.progress.isVisible() and dialog.cancel_button.text() == "Cancel"
    names = sorted(Path(p).name for p in blocker.args[0])
    assert names == ["anaglyph.png", "left_normal.png", "normal_case.json", "right_normal.png"]
    assert all(Path(p).is_file() and Path(p).stat().st_size > 0 for p in blocker.args[0])
    assert dialog.progress.value() == 1000 and not dialog.running and "Wrote 4 files" in dialog.progress_label.text()

    def no_constant(name):
        raise AssertionError(f"{name} in normal_case.json")

    doc = json.loads((tmp_path / "out" / "normal_case.json").read_text(), parse_constant=no_constant)
    assert doc["ok"] and doc["output_size"] == list(dialog.pair.output_size)
    assert doc["vertical_parallax_px"]["max"] < 1.0 and len(doc["points"]) == len(dialog.pair.points)
    assert all(math.isfinite(v) for row in doc["H_left"] + doc["H_right"] for v in row)


def test_cancel_mid_way_leaves_nothing_behind(dialog, qtbot, tmp_path, monkeypatch):
    import apdesk.export.resample as resample

    monkeypatch.setattr(resample, "STRIP_ROWS", 4)
    out = tmp_path / "new" / "cancelled"
    dialog.out_edit.setText(str(out))
    with qtbot.waitSignal(dialog.export_failed, timeout=30000) as blocker:
        dialog.start_export()
        qtbot.waitUntil(lambda: dialog.progress.value() > 0, timeout=10000)
        dialog.cancel_button.click()  # Cancel while running
    assert "cancelled" in blocker.args[0] and not dialog.running
    assert not out.exists() and not (tmp_path / "new").exists()  # not even the folders it created
    assert dialog.export_button.isEnabled() and dialog.cancel_button.text() == "Close"


def test_unsolved_project_shows_a_message_in_the_dialog(make_main_window, documents, qtbot):
    from apdesk.qt.app import wait_until_ready

    win = make_main_window(persistent=False)
    project = load_project(_demo_path())
    for pid in [p.id for p in project.points][6:]:
        project.remove_point(pid)
    project.path = None
    win.set_project(project)
    assert wait_until_ready(win, 30)
    win.act_export_normal.trigger()
    dlg = win._export_dialog
    assert dlg is not None and dlg.isVisible()
    assert not dlg.export_button.isEnabled() and not dlg.stereo_button.isEnabled()
    assert dlg.status.isVisible() and "not solved" in dlg.status.text() and "at least 8" in dlg.status.text()
    assert dlg.view.image_item.image is None
    dlg.start_export()  # refused quietly
    assert not dlg.running
    _shot(dlg, "export_dialog_unsolved.png")
    dlg.close()


def test_the_dialog_follows_the_windows_project(dark_window, qtbot):
    dlg = _open_dialog(dark_window, qtbot)
    assert dark_window._export_dialog is dlg
    dark_window.act_export_normal.trigger()
    assert dark_window._export_dialog is dlg and dlg.isVisible()
    assert dark_window.open_project(_demo_path(), interactive=False)  # a new document object
    dark_window.act_export_normal.trigger()
    assert dark_window._export_dialog is not dlg and dark_window._export_dialog.project is dark_window.project
    dark_window._export_dialog.close()


@pytest.mark.parametrize("in_size, out_size, side",
                         [((1024, 768), (1391, 1105), 900), ((3000, 2001), (3001, 1003), 901)])
def test_preview_stretched_over_the_output_frame_puts_points_where_the_export_does(in_size, out_size, side):
    """The stereo view stretches a preview over the whole output frame; its whole-pixel size has two scales."""
    import cv2

    from apdesk.export.resample import preview_image

    (w, h), (W, Hh) = in_size, out_size
    image = np.zeros((h, w), np.uint8)
    H = np.diag([(W - 1) / (w - 1), (Hh - 1) / (h - 1), 1.0])
    dots = [(x, y) for y in (8, h // 2, h - 9) for x in (8, w // 2, w - 9)]
    for x, y in dots:
        cv2.circle(image, (x, y), 4, 255, -1)
    preview, _ = preview_image(image, H, out_size, side)
    ph, pw = preview.shape
    for x, y in dots:
        X, Y = H[0, 0] * x, H[1, 1] * y  # where the export puts the dot [output px]
        r0, c0 = round((Y + 0.5) * ph / Hh - 0.5), round((X + 0.5) * pw / W - 0.5)
        r_lo, c_lo = max(0, r0 - 8), max(0, c0 - 8)
        win = preview[r_lo:r0 + 9, c_lo:c0 + 9].astype(float)
        rows, cols = np.mgrid[r_lo:r_lo + win.shape[0], c_lo:c_lo + win.shape[1]]
        r, c = (win * rows).sum() / win.sum(), (win * cols).sum() / win.sum()
        # shown at output ((c + 0.5) W / pw - 0.5, (r + 0.5) Hh / ph - 0.5): within a quarter preview pixel
        tol = 0.25 * W / pw
        assert abs((r + 0.5) * Hh / ph - 0.5 - Y) < tol and abs((c + 0.5) * W / pw - 0.5 - X) < tol


def test_side_by_side_grab_shows_each_points_markers_at_one_height(qtbot, monkeypatch):
    """Pixel probe on the rendered view: the two rings of a point are on the same screen rows (±1 px)."""
    from PySide6.QtCore import QPointF

    from apdesk.qt.stereo_view import StereoView

    monkeypatch.setattr("apdesk.qt.stereo_view.MAX_LABELS", 0)  # rings only: the labels are yellow too
    view = StereoView(mode="side_by_side")
    qtbot.addWidget(view)
    view.resize(900, 400)
    view.show()
    qtbot.waitExposed(view)
    grey = np.full((60, 100), 60, np.uint8)
    points = [{"id": "a", "left": [20.0, 12.0], "right": [70.0, 12.0]},
              {"id": "b", "left": [80.0, 45.0], "right": [30.0, 45.2]}]
    view.set_pair(grey, grey, (100, 60), points)
    qtbot.wait(50)
    img = view.graphics.grab().toImage()
    rgb = np.array([[img.pixelColor(x, y).getRgb()[:3] for x in range(img.width())] for y in range(0, img.height())])
    ring = (rgb[..., 0] > 200) & (rgb[..., 1] > 170) & (rgb[..., 2] < 120)  # the yellow markers
    split = view.viewbox.mapViewToDevice(QPointF(view.right_offset() - 8, 0)).x()
    ys, xs = np.nonzero(ring)
    for lo, hi in ((0, rgb.shape[0] * 0.5), (rgb.shape[0] * 0.5, rgb.shape[0])):  # point a (top), point b (bottom)
        rows = (ys >= lo) & (ys < hi)
        left, right = ys[rows & (xs < split)], ys[rows & (xs >= split)]
        assert left.size > 10 and right.size > 10
        assert abs(left.mean() - right.mean()) <= 1.0


def _fd_scale(H, x, y, eps=1e-3):
    """√|det J| of the warp at (x, y) by central differences (independent of the closed form)."""
    from apdesk.core.rectification import apply_homography

    pts = np.array([[x + eps, y], [x - eps, y], [x, y + eps], [x, y - eps]])
    q = apply_homography(H, pts)
    J = np.column_stack([(q[0] - q[1]) / (2 * eps), (q[2] - q[3]) / (2 * eps)])
    return math.sqrt(abs(np.linalg.det(J)))


def test_linear_scale_figures_match_the_jacobian_of_the_warp():
    from apdesk.qt.export_dialog import linear_scale_figures

    assert linear_scale_figures(np.diag([2.0, 2.0, 1.0]), (100, 50)) == pytest.approx((2.0, 2.0, 2.0))
    H = np.array([[1.1, 0.05, 3.0], [-0.02, 0.95, -7.0], [2e-4, -1e-4, 1.0]])
    centre, lo, hi = linear_scale_figures(H, (1024, 768))
    assert centre == pytest.approx(_fd_scale(H, 511.5, 383.5), rel=1e-6)
    corners = [_fd_scale(H, x, y) for x in (-0.5, 1023.5) for y in (-0.5, 767.5)]
    assert lo == pytest.approx(min(corners), rel=1e-6) and hi == pytest.approx(max(corners), rel=1e-6)
    # The image reaching the line at infinity: no figure rather than a meaningless one.
    assert linear_scale_figures(np.array([[1.0, 0, 0], [0, 1, 0], [-2e-3, 0, 1]]), (1024, 768)) is None


def test_distortion_figure_says_scale_at_centre_and_its_range_not_a_bare_ratio(dialog):
    pair = dialog.pair
    text = dialog.figures["distortion"].text()
    (wl, hl), (wr, hr) = dialog._sizes
    c_left = _fd_scale(pair.H_left, (wl - 1) / 2, (hl - 1) / 2)
    c_right = _fd_scale(pair.H_right, (wr - 1) / 2, (hr - 1) / 2)
    assert f"scale at centre {c_left:.2f} / {c_right:.2f}" in text and "across the image" in text
    assert "×" not in text  # the weight ratio (not an enlargement) is only in the tooltip
    assert "weight" in dialog.figures["distortion"].toolTip()


def test_every_verification_figure_is_shown_whole_not_cut_at_the_dialogs_edge(dialog, qtbot):
    """The new-user run saw the Distortion line cut at the right ("… 0.58–2.25 /") on the demo pair."""
    from PySide6.QtCore import Qt

    dialog.show()
    qtbot.waitExposed(dialog)
    qtbot.wait(50)
    for key, label in dialog.figures.items():
        needed = label.fontMetrics().boundingRect(label.contentsRect(), Qt.TextFlag.TextWordWrap, label.text())
        fits_on_one_line = label.fontMetrics().horizontalAdvance(label.text()) <= label.contentsRect().width()
        assert fits_on_one_line or (label.wordWrap() and needed.height() <= label.contentsRect().height()), key
