"""The single-photograph window: control by API and by click, refined orientation against the truth,
residual vectors, bad input, a marker pixel probe, CSV import/export, undoable project section, screenshot."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QImage, QKeySequence, QMouseEvent
from PySide6.QtWidgets import QApplication, QMessageBox

from apdesk.core.resection import simulate_photograph
from apdesk.qt.overlays import COLORS
from apdesk.qt.single_photo import RESIDUAL_COLOR, ControlPoint, SinglePhotoWindow, open_single_photo

pytestmark = pytest.mark.gui

FOCAL = 152.0
FILM = 230.0
SIZE = 920  # px; 230 mm / 920 px = 0.25 mm, exact in the pixel-size box (6 decimals)
PIXEL = FILM / SIZE
PP = ((SIZE - 1) / 2.0, (SIZE - 1) / 2.0)  # the window's default: the image centre


def _film_to_pixels(film):
    film = np.atleast_2d(film)
    return np.column_stack([film[:, 0] / PIXEL + PP[0], -film[:, 1] / PIXEL + PP[1]])


def _ray_on_plane(sim, xy_px, z_plane):
    """Object point on Z = z_plane seen at pixel ``xy_px`` by the true camera."""
    x_f, y_f = (xy_px[0] - PP[0]) * PIXEL, -(xy_px[1] - PP[1]) * PIXEL
    L = sim["truth"][3:]
    ray = sim["M"].T @ np.array([x_f, y_f, -FOCAL])
    return L + (z_plane - L[2]) / ray[2] * ray


def _render(sim, z_plane):
    """The photograph of a grey chequer (100 m squares) on the plane, sky above the horizon."""
    v, u = np.mgrid[0:SIZE, 0:SIZE].astype(float)
    film = np.stack([(u - PP[0]) * PIXEL, -(v - PP[1]) * PIXEL, np.full_like(u, -FOCAL)], axis=-1)
    ray = film @ sim["M"]  # M.T @ film for every pixel
    L = sim["truth"][3:]
    down = ray[..., 2] < -1e-9
    lam = np.where(down, (z_plane - L[2]) / np.where(down, ray[..., 2], -1.0), 0.0)
    X, Y = L[0] + lam * ray[..., 0], L[1] + lam * ray[..., 1]
    chequer = ((np.floor(X / 100.0) + np.floor(Y / 100.0)) % 2).astype(np.uint8)
    image = np.where(down, 70 + 50 * chequer, 150).astype(np.uint8)
    return image


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(2026)
    sim = simulate_photograph(rng, math.radians(18.0), math.radians(35.0), math.radians(-120.0), n_points=9,
                              focal=FOCAL, film_size=FILM)
    z_plane = float(sim["object"][0, 2])
    return sim, _film_to_pixels(sim["image"]), z_plane, _render(sim, z_plane)


@pytest.fixture
def window(qtbot, scene):
    sim, _, _, image = scene
    win = SinglePhotoWindow(None)
    qtbot.addWidget(win)
    win.resize(1400, 860)
    win.show()
    qtbot.waitExposed(win)
    win.set_image(image)
    win.set_camera(FOCAL, PIXEL, PP)
    QApplication.processEvents()
    return win


def _refined_from_text(text):
    """omega, phi, kappa [deg], XL, YL, ZL as the results panel shows them."""
    refined = text.split("Refined", 1)[1]
    angles = [float(re.search(rf"{name}\s+(-?\d+\.\d+)°", refined).group(1)) for name in ("omega", "phi", "kappa")]
    centre = [float(re.search(rf"{name} (-?\d+\.\d+) ±", refined).group(1)) for name in ("XL", "YL", "ZL")]
    return angles, centre


def _assert_matches_truth(win, truth, angle_tol=2e-5, centre_tol=2e-3):
    angles, centre = _refined_from_text(win.results.toPlainText())
    for shown, true in zip(angles, np.degrees(truth[:3])):
        assert abs((shown - true + 180.0) % 360.0 - 180.0) <= angle_tol
    np.testing.assert_allclose(centre, truth[3:], rtol=0, atol=centre_tol)


def _rgb(widget):
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    return buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).copy()


def _near(rgb, colour, tol=60.0):
    target = np.array([colour.red(), colour.green(), colour.blue()], float)
    return np.linalg.norm(rgb.astype(float) - target, axis=-1) < tol


def _send_mouse(widget, kind, pos, button, buttons):
    ev = QMouseEvent(kind, QPointF(pos), QPointF(widget.mapToGlobal(pos)), button, buttons,
                     Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(widget, ev)


def _all_texts(win):
    texts = [win.results.toPlainText(), win.status.text(), win.scale_note.text()]
    for r in range(win.table.rowCount()):
        texts += [win.table.item(r, c).text() for c in range(win.table.columnCount()) if win.table.item(r, c)]
    return "\n".join(texts)


def test_api_and_click_control_give_the_true_orientation(qtbot, window, scene):
    sim, pixels, z_plane, _ = scene
    win = window
    for k in range(len(pixels) - 1):
        win.add_point(tuple(pixels[k]), sim["object"][k], point_id=f"P{k}")
    assert win.solution, win.solution.error_message
    # the last point is measured by a click into the image, its X, Y, Z typed into the table
    target = pixels[-1]
    pos = win.pane.pixel_to_widget(*target).toPoint()
    qtbot.mouseClick(win.pane.view.viewport(), Qt.MouseButton.LeftButton, pos=pos)
    landed = win.pane.widget_to_pixel(pos)
    clicked = win.point(win.selected_id)
    assert clicked is not None and clicked.xyz is None
    np.testing.assert_allclose(clicked.xy, landed, rtol=0, atol=1e-9)
    assert np.hypot(*(np.array(landed) - target)) <= 1.5 * win.pane.viewbox.viewPixelSize()[0] + 1e-9
    assert "type its X, Y, Z" in win.status.text()
    row = win.points.index(clicked)
    XYZ = _ray_on_plane(sim, landed, z_plane)  # where the true camera sees the landed position
    for col, value in zip((3, 4, 5), XYZ):
        win.table.item(row, col).setText(repr(float(value)))
    assert win.point(clicked.id).xyz == pytest.approx(tuple(XYZ))
    assert win.solution and len(win.solution.resection.residuals) == len(pixels)
    assert win.status.text().startswith(f"Oriented from {len(pixels)} control points, rms ")
    _assert_matches_truth(win, sim["truth"])
    assert win.solution.resection.rms_image < 1e-6  # mm: exact data
    assert "nan" not in _all_texts(win).lower()
    # exact data: rounding noise is not magnified into vectors
    assert len(win.residual_item.getData()[0]) == 0 and "no vectors drawn" in win.scale_note.text()
    # editing one coordinate in the table keeps the other two exact (the table rounds them)
    before = win.point("P0").xyz
    win.table.item(0, 3).setText(repr(before[0] + 0.5))
    assert win.point("P0").xyz == (before[0] + 0.5, before[1], before[2])
    win.table.item(0, 4).setText("north")
    assert win.point("P0").xyz is None and win.status.text() == "Point P0: X, Y, Z must be three finite numbers"
    win.table.item(0, 0).setText("P1")
    assert win.points[0].id == "P0" and "already used" in win.status.text()


def test_residual_vectors_are_drawn_from_each_point_along_its_residual(qtbot, window, scene):
    sim, pixels, _, _ = scene
    win = window
    offsets = np.random.default_rng(5).normal(0.0, 0.6, pixels.shape)  # px
    win.set_points([ControlPoint(f"P{k}", tuple(xy), tuple(X))
                    for k, (xy, X) in enumerate(zip(pixels + offsets, sim["object"]))])
    assert win.solution
    res = win.solution.resection.residuals  # film mm, (dx right, dy up)
    xs, ys = win.residual_item.getData()
    assert len(xs) == 2 * len(pixels) and np.isfinite(xs).all() and np.isfinite(ys).all()
    f = win.vector_factor
    assert f > 1.0
    for k, p in enumerate(win.points):
        assert (xs[2 * k], ys[2 * k]) == pytest.approx(p.xy)
        drawn = np.array([xs[2 * k + 1] - xs[2 * k], ys[2 * k + 1] - ys[2 * k]])
        np.testing.assert_allclose(drawn, f * np.array([res[k][0], -res[k][1]]) / PIXEL, rtol=1e-9, atol=1e-9)
    assert f"× {f:g}" in win.scale_note.text()
    # the longest vector is visible in red away from the markers
    win.select(None)
    QApplication.processEvents()
    red = _near(_rgb(win.pane.view.viewport()), RESIDUAL_COLOR, tol=70)
    k = int(np.argmax(np.hypot(*np.asarray(res).T)))
    start = np.array([xs[2 * k], ys[2 * k]])
    end = np.array([xs[2 * k + 1], ys[2 * k + 1]])
    probe = win.pane.pixel_to_widget(*(start + 0.75 * (end - start)))
    u, v = int(probe.x()), int(probe.y())
    assert red[v - 2:v + 3, u - 2:u + 3].any(), "no residual vector pixel within 2 px of the computed vector"


@pytest.mark.parametrize("case", ["three_points", "collinear"])
def test_bad_control_shows_a_message_and_no_nan(window, scene, case):
    sim, pixels, z_plane, _ = scene
    win = window
    if case == "three_points":
        points = [ControlPoint(f"P{k}", tuple(pixels[k]), tuple(sim["object"][k])) for k in range(3)]
    else:  # five points on one image line, hence on one line of the plane
        a, b = np.array([200.0, 300.0]), np.array([700.0, 620.0])
        points = []
        for k, t in enumerate(np.linspace(0.0, 1.0, 5)):
            xy = a + t * (b - a)
            points.append(ControlPoint(f"L{k}", tuple(xy), tuple(_ray_on_plane(sim, xy, z_plane))))
    win.set_points(points)
    assert not win.solution
    message = win.solution.error_message
    assert message and win.status.text() == message
    assert f"Not oriented: {message}" in " ".join(win.results.toPlainText().split())  # wrapped lines
    assert ("at least 4" in message) if case == "three_points" else ("collinear" in message)
    assert "nan" not in _all_texts(win).lower() and "inf" not in _all_texts(win).lower()
    assert len(win.residual_item.getData()[0] if win.residual_item.getData()[0] is not None else []) == 0
    assert not win.horizon_visible or np.isfinite(win.horizon_item.getData()[0]).all()


def test_a_marker_is_drawn_at_its_control_point(qtbot, window, scene):
    sim, pixels, _, _ = scene
    win = window
    win.set_points([ControlPoint(f"P{k}", tuple(xy), tuple(X)) for k, (xy, X) in enumerate(zip(pixels, sim["object"]))])
    win.select(None)
    QApplication.processEvents()
    rgb = _rgb(win.pane.view.viewport())
    r, g, b = (rgb[:, :, k].astype(int) for k in range(3))
    cyan = (b - r > 50) & (g - r > 30)  # "tie" marker colour; image and halo are grey
    assert COLORS["tie"].blue() - COLORS["tie"].red() > 50
    others = [win.pane.pixel_to_widget(*xy) for xy in pixels]
    checked = 0
    for xy in pixels:
        w = win.pane.pixel_to_widget(*xy)
        if sum(np.hypot(w.x() - o.x(), w.y() - o.y()) < 30 for o in others) > 1:
            continue
        u, v = int(w.x()), int(w.y())
        window_mask = cyan[v - 10:v + 11, u - 10:u + 11]
        assert window_mask.sum() > 20, f"no marker at {xy}"
        vv, uu = np.nonzero(window_mask)
        cx, cy = uu.mean() + u - 10 + 0.5, vv.mean() + v - 10 + 0.5  # device pixel centres
        assert math.hypot(cx - w.x(), cy - w.y()) <= 2.0
        checked += 1
    assert checked >= 3


def test_csv_round_trip_through_the_io_module(window, scene, tmp_path):
    sim, pixels, _, image = scene
    win = window
    win.set_points([ControlPoint(f"P{k}", tuple(xy), tuple(X)) for k, (xy, X) in enumerate(zip(pixels, sim["object"]))])
    win.add_point((10.0, 20.0), point_id="unfinished")  # no X, Y, Z: not written
    path = tmp_path / "control.csv"
    win.save_csv(str(path))
    other = SinglePhotoWindow(None)
    other.set_image(image)
    other.set_camera(FOCAL, PIXEL, PP)
    assert other.import_csv(str(path)) == f"{len(pixels)} points imported"
    assert [p.id for p in other.points] == [p.id for p in win.points if p.xyz is not None]
    assert [p.xy for p in other.points] == [p.xy for p in win.points if p.xyz is not None]
    _assert_matches_truth(other, sim["truth"])
    # id,X,Y,Z fills object coordinates by id; a bad file says where
    (tmp_path / "obj.csv").write_text("id,X,Y,Z\nP0,1,2,3\nQ9,4,5,6\n")
    assert other.import_csv(str(tmp_path / "obj.csv")) == "object coordinates of 1 points imported; not measured yet: Q9"
    assert other.point("P0").xyz == (1.0, 2.0, 3.0)
    (tmp_path / "bad.csv").write_text("id,x,y,X,Y,Z\nP0,1,2,3,4,five\n")
    message = other.import_csv(str(tmp_path / "bad.csv"))
    assert "line 2" in message and "column Z" in message
    other.deleteLater()


@pytest.fixture
def workspace(make_main_window, scene):
    """``make()`` -> a main window (conftest's, not persistent) showing the scene's photograph on the left.

    The single-photograph windows opened from them are closed at teardown: a top-level window left on screen
    takes the synthetic mouse events of later tests (hover / crosshair tests failed after these ones).
    """
    made = []

    def make():
        mw = make_main_window(persistent=False)
        mw.panes["left"].set_image_array(scene[3])
        made.append(mw)
        return mw

    yield make
    for mw in made:
        window = getattr(mw, "single_photo_window", None)
        if window is not None:
            window.close()


def test_edits_are_undo_steps_of_the_workspace(qtbot, workspace, scene):
    sim, pixels, _, _ = scene
    mw = workspace()
    win = open_single_photo(mw)
    assert open_single_photo(mw) is win
    assert not mw.is_modified() and "single_photo" not in mw.project.extra_sections  # opening is no edit
    win.set_camera(FOCAL, PIXEL, (PP[0] + 1, PP[1]))
    assert mw.is_modified() and mw.undo_stack.count() == 1
    win.set_camera(FOCAL, PIXEL, (PP[0] + 2, PP[1]))
    win.set_camera(FOCAL, PIXEL, PP)
    assert mw.undo_stack.count() == 2  # consecutive camera edits merge
    assert mw.undo_stack.text(1) == "Single photograph: camera"
    for k in range(5):
        win.add_point(tuple(pixels[k]), sim["object"][k], point_id=f"P{k}")
    assert mw.undo_stack.count() == 7
    assert mw.undo_stack.text(6) == "Single photograph: measure P4"
    section = mw.project.extra_sections["single_photo"]
    assert [p["id"] for p in section["points"]] == [f"P{k}" for k in range(5)]
    mw.undo_stack.undo()
    assert [p.id for p in win.points] == [f"P{k}" for k in range(4)]
    assert len(mw.project.extra_sections["single_photo"]["points"]) == 4
    assert mw.undo_stack.count() == 7  # undo pushed nothing
    mw.undo_stack.redo()
    assert [p.id for p in win.points] == [f"P{k}" for k in range(5)] and win.solution
    mw.undo_stack.setIndex(1)
    assert win.principal_point == (PP[0] + 1, PP[1]) and win.points == []
    mw.undo_stack.setIndex(0)
    assert "single_photo" not in mw.project.extra_sections and win.points == []
    assert not mw.is_modified()
    mw.undo_stack.setIndex(7)
    assert mw.is_modified() and len(win.points) == 5 and win.principal_point == PP
    # the single-photo window has the workspace's Undo (Ctrl+Z) too
    undo = next(a for a in win.actions() if a.shortcut() == QKeySequence(QKeySequence.StandardKey.Undo))
    assert undo.isEnabled() and "measure P4" in undo.text()
    undo.trigger()
    assert mw.undo_stack.index() == 6 and len(win.points) == 4
    # a real drag of a marker is one step
    win.show()
    win.pane.fit()
    QApplication.processEvents()
    start = win.point("P1").xy
    vp = win.pane.view.viewport()
    a = win.pane.pixel_to_widget(*start).toPoint()
    steps = [a + QPoint(dx, dy) for dx, dy in [(4, 0), (10, 3), (18, 6), (26, 9)]]
    _send_mouse(vp, QMouseEvent.Type.MouseButtonPress, a, Qt.MouseButton.LeftButton, Qt.MouseButton.LeftButton)
    for pos in steps:
        qtbot.wait(15)  # pyqtgraph drops mouse moves faster than its rate limit
        _send_mouse(vp, QMouseEvent.Type.MouseMove, pos, Qt.MouseButton.NoButton, Qt.MouseButton.LeftButton)
    _send_mouse(vp, QMouseEvent.Type.MouseButtonRelease, steps[-1], Qt.MouseButton.LeftButton, Qt.MouseButton.NoButton)
    moved = np.array(win.point("P1").xy)
    expected = np.array(win.pane.widget_to_pixel(steps[-1])) - win.pane.widget_to_pixel(a) + start
    assert np.hypot(*(moved - expected)) < 2 * win.pane.viewbox.viewPixelSize()[0] + 1e-9
    assert mw.undo_stack.count() == 7 and mw.undo_stack.text(6) == "Single photograph: move P1"
    assert mw.project.extra_sections["single_photo"]["points"][1]["xy"] == list(moved)
    mw.undo_stack.undo()
    assert win.point("P1").xy == pytest.approx(start)
    # switching photograph takes that side's control points (none here), undoably
    win.side_box.setCurrentText("right")
    assert win.side == "right" and win.points == [] and mw.undo_stack.text(6) == "Single photograph: right photograph"
    mw.undo_stack.undo()
    assert win.side == "left" and win.side_box.currentText() == "left" and len(win.points) == 4
    # another document in the workspace: the window follows it and pushes nothing
    from apdesk.project.model import Point, Project

    other = Project()
    other.add_point(Point("K1", left=tuple(pixels[0]), object_xyz=tuple(sim["object"][0])))
    mw.set_project(other)
    assert win.model.project is other  # told by the workspace's project_changed
    assert [p.id for p in win.points] == ["K1"] and mw.undo_stack.count() == 0 and not mw.is_modified()
    # the workspace's photograph (none here), once the workspace has emptied its panes
    qtbot.waitUntil(lambda: win.pane.pyramid is mw.panes["left"].pyramid, timeout=3000)


def test_screenshot(qtbot, window, scene, tmp_path):
    """A realistic state for a human to look at (kept in $APDESK_SHOTS when set): the photograph and the
    oriented solution are on screen and the PNG written holds the same pixels."""
    sim, pixels, _, _ = scene
    win = window
    offsets = np.random.default_rng(11).normal(0.0, 0.3, pixels.shape)
    win.set_points([ControlPoint(f"P{k}", tuple(xy), tuple(X))
                    for k, (xy, X) in enumerate(zip(pixels + offsets, sim["object"]))])
    win.select("P2")
    QApplication.processEvents()
    shot = win.grab()
    folder = Path(os.environ.get("APDESK_SHOTS") or tmp_path)
    assert shot.save(str(folder / "single_photo.png"))
    assert shot.width() >= 1000
    assert win.solution and win.status.text().startswith(f"Oriented from {len(pixels)} control points")
    # the pane shows the rendered photograph: its grey levels (ground 70 / 120 chequer) fill the view
    rgb = _rgb(win.pane.view.viewport())
    grey = (rgb.max(axis=2) - rgb.min(axis=2)) <= 2
    for level in (70, 120):
        assert (grey & (np.abs(rgb[:, :, 1].astype(int) - level) <= 3)).mean() > 0.2, level  # ~45 % each
    # the written PNG reads back with the grab's size
    back = QImage(str(folder / "single_photo.png"))
    assert (back.width(), back.height()) == (shot.width(), shot.height())


def test_saved_project_reopens_the_single_photo_state(qtbot, workspace, scene, tmp_path):
    sim, pixels, _, _ = scene
    mw = workspace()
    win = open_single_photo(mw)
    win.set_camera(FOCAL, PIXEL, PP)
    for k in range(len(pixels)):
        win.add_point(tuple(pixels[k]), sim["object"][k], point_id=f"P{k}")
    path = tmp_path / "job.apdesk.json"
    assert mw.save_to(path) and not mw.is_modified()
    expected = win.state()
    # a second workspace opens the file: its single-photo window shows the saved state, unmodified
    mw2 = workspace()
    assert mw2.open_project(path, interactive=False)
    win2 = open_single_photo(mw2)
    assert win2.state() == expected and win2.solution
    _assert_matches_truth(win2, sim["truth"])
    assert not mw2.is_modified() and mw2.undo_stack.count() == 0
    # the first workspace opens it too, while its window is open: the window follows
    win.add_point((5.0, 5.0), point_id="extra")
    assert mw.open_project(path, interactive=False)
    qtbot.waitUntil(lambda: win.model.project is mw.project, timeout=3000)
    assert win.point("extra") is None and win.state()["points"] == expected["points"]
