"""Dense disparity, point cloud and surface model (apdesk/export/dense.py) on the rendered terrain pair.

Ground truth: the seeded terrain of :mod:`terrain_scene` (heights Z(X, Y), the two cameras, the control points).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import plyfile
import pytest
import tifffile

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.export.dense import (CELL_PER_GSD, DENSE_JSON, DISPARITY_NAMES, MASK_VALID, NODATA, SURFACE_NAMES,  # noqa: E402
                                 DenseOptions, disparity_range, load_dense_products, nice_cell, run_dense)
from apdesk.export.pipeline import ExportInputs, ExportRefused  # noqa: E402
from apdesk.export.resample import ExportCancelled, warp_to_normal_case  # noqa: E402
from apdesk.io.images import image_size, load_image  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    return ts.terrain_pair()


@pytest.fixture(scope="module")
def dense_run(scene, tmp_path_factory):
    """One dense run with control (object frame) into a fresh folder: (scene, folder, result)."""
    folder = tmp_path_factory.mktemp("dense")
    csv, left, right, _ = scene.write(folder / "in")
    inputs = ExportInputs(scene.points, left, right)
    result = run_dense(inputs, DenseOptions(), folder / "out", image_size=image_size, load_image=load_image)
    return scene, folder / "out", result


def _true_footprint_cells(scene, summary, margin=8.0):
    """Cells of the surface model whose true ground point is seen in both photographs (``margin`` px inside)."""
    cols, rows = summary["dsm"]["size"]
    x0, y0 = summary["dsm"]["upper_left_centre"]
    cell = summary["cell"]
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    X, Y = x0 + cc * cell, y0 - rr * cell
    XYZ = np.column_stack([X.ravel(), Y.ravel(), scene.terrain.height(X, Y).ravel()])
    seen = np.ones(len(XYZ), bool)
    for cam in scene.cameras:
        p = cam.project(XYZ)
        w, h = cam.size
        seen &= (p[:, 0] >= margin) & (p[:, 0] <= w - 1 - margin) & (p[:, 1] >= margin) & (p[:, 1] <= h - 1 - margin)
    return seen.reshape(rows, cols), XYZ.reshape(rows, cols, 3)


def test_surface_model_heights_agree_with_the_terrain_within_half_a_pixel_of_parallax(dense_run):
    scene, out, result = dense_run
    summary = result.summary
    assert summary["frame"] == "object" and summary["coverage"] >= 0.9
    products = load_dense_products(out)
    seen, truth = _true_footprint_cells(scene, summary)
    filled = np.isfinite(products.dsm)
    assert (filled & seen).sum() >= 0.9 * seen.sum()  # >= 90 % of the overlap has a height
    cells = filled & seen
    dz = products.dsm[cells] - truth[cells][:, 2]
    # the height equivalent of 0.5 px of parallax at each cell (exact derivative of the parallax model)
    model = result.plan.work_model
    xy, p = model.parallax_of_points(truth[cells])
    bound = np.median(0.5 * np.abs(model.height_per_parallax(xy, p)))
    assert np.median(np.abs(dz)) <= bound, (np.median(np.abs(dz)), bound)
    assert np.median(np.abs(dz)) < 0.5 * bound  # measured: ~0.1 m against a bound of ~0.55 m


def test_ply_opens_in_plyfile_and_its_points_are_the_disparity_through_the_recorded_matrix(dense_run):
    scene, out, result = dense_run
    ply = plyfile.PlyData.read(str(out / "points.ply"))
    assert ply.text is False and ply.byte_order == "<"
    vertex = ply["vertex"]
    assert [p.name for p in vertex.properties] == ["x", "y", "z", "red", "green", "blue"]
    assert [vertex[n].dtype for n in ("x", "red")] == [np.dtype("<f8"), np.dtype("u1")]
    disparity = tifffile.imread(out / "disparity.tif")
    assert disparity.dtype == np.float32
    rows, cols = np.nonzero(disparity != NODATA)
    assert len(vertex) == len(rows) == result.summary["points"]
    summary = json.loads((out / DENSE_JSON).read_text())
    m = np.asarray(summary["parallax_to_points"])
    h = np.column_stack([np.ones(len(rows)), cols, rows, disparity[rows, cols]]) @ m.T
    expected = h[:, 1:] / h[:, :1]
    got = np.column_stack([vertex["x"], vertex["y"], vertex["z"]])
    assert np.allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())
    # the colours are the left normal-case image's at the same pixels
    H = np.asarray(summary["normal_case"]["H_left"])
    sx, sy = summary["disparity"]["scale"]
    S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1]])
    warped = warp_to_normal_case(scene.left, S @ H, tuple(summary["disparity"]["size"]))
    rgb = np.column_stack([vertex["red"], vertex["green"], vertex["blue"]])
    assert np.array_equal(rgb, warped[rows, cols])
    mask = cv2.imread(str(out / "disparity_mask.png"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(mask == MASK_VALID, disparity != NODATA)


def test_the_disparity_is_the_true_parallax_of_the_terrain(dense_run):
    """Every valid pixel's parallax against the truth: the ground point seen there, projected into the right image."""
    scene, out, result = dense_run
    products = load_dense_products(out)
    points = np.array([products.point_at_disparity_pixel(c, r) for r, c in
                       np.argwhere(np.isfinite(products.disparity))[::50]])
    dz = points[:, 2] - scene.terrain.height(points[:, 0], points[:, 1])
    assert np.median(np.abs(dz)) < 0.3 and np.mean(np.abs(dz) < 1.0) > 0.95


def test_dense_json_says_frame_and_derivation_and_the_world_file_places_the_grid(dense_run):
    scene, out, result = dense_run
    summary = json.loads((out / DENSE_JSON).read_text())
    for key in ("ok", "frame", "points", "coverage", "cell", "nodata", "disparity", "parallax_to_points",
                "derivation", "object_transform", "dsm", "inputs"):
        assert key in summary
    assert summary["nodata"] == NODATA and "1.5" in summary["derivation"] and "2.3.4" in summary["derivation"]
    assert summary["cell"] == nice_cell(CELL_PER_GSD * summary["ground_sampling_distance"])
    assert sorted(p.name for p in out.iterdir()) == sorted(DISPARITY_NAMES + SURFACE_NAMES + [DENSE_JSON])
    tfw = [float(v) for v in (out / "dsm.tfw").read_text().split()]
    assert tfw[:4] == [summary["cell"], 0.0, 0.0, -summary["cell"]]
    assert tfw[4:] == pytest.approx(summary["dsm"]["upper_left_centre"])
    with tifffile.TiffFile(out / "dsm.tif") as tif:
        assert tif.pages[0].tags[42113].value == f"{NODATA:g}"
    lo, hi = summary["disparity"]["measured_parallax_range"]
    first, count = summary["disparity"]["min_disparity"], summary["disparity"]["num_disparities"]
    assert first < lo and first + count - 1 > hi and count % 16 == 0


def test_without_control_the_model_frame_has_no_surface_model(scene, tmp_path):
    csv, left, right, _ = scene.write(tmp_path / "in", with_control=False)
    from apdesk.io.points_csv import read_points_csv

    inputs = ExportInputs(read_points_csv(csv), left, right)
    result = run_dense(inputs, DenseOptions(max_pixels=20_000), tmp_path / "out", image_size=image_size,
                       load_image=load_image)
    assert result.summary["frame"] == "model" and result.summary["cell"] is None
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(DISPARITY_NAMES + [DENSE_JSON])
    w, h = result.summary["disparity"]["size"]
    assert w * h <= 20_000 and result.summary["points"] > 0.8 * w * h * result.summary["coverage"]


def test_reduced_scale_keeps_the_heights(scene, tmp_path):
    """--max-pixels: the parallax model follows the scale (pixel centres), heights stay true."""
    csv, left, right, _ = scene.write(tmp_path / "in")
    result = run_dense(ExportInputs(scene.points, left, right), DenseOptions(max_pixels=15_000, cell=1.0),
                       tmp_path / "out", image_size=image_size, load_image=load_image)
    products = load_dense_products(tmp_path / "out")
    assert result.summary["cell"] == 1.0
    seen, truth = _true_footprint_cells(scene, result.summary)
    cells = np.isfinite(products.dsm) & seen
    assert cells.sum() >= 0.85 * seen.sum()
    assert np.median(np.abs(products.dsm[cells] - truth[cells][:, 2])) < 0.4


def test_strips_give_the_same_disparity_as_one_piece(scene, tmp_path):
    """Tiling with overlapping rows: 40-row strips agree with the one-strip result almost everywhere."""
    csv, left, right, _ = scene.write(tmp_path / "in")
    inputs = ExportInputs(scene.points, left, right)
    whole = run_dense(inputs, DenseOptions(strip_rows=4096), tmp_path / "a", image_size=image_size,
                      load_image=load_image)
    strips = run_dense(inputs, DenseOptions(strip_rows=40, overlap_rows=24), tmp_path / "b", image_size=image_size,
                       load_image=load_image)
    a, b = (tifffile.imread(tmp_path / name / "disparity.tif") for name in ("a", "b"))
    both = (a != NODATA) & (b != NODATA)
    assert both.sum() > 0.95 * max((a != NODATA).sum(), 1)
    assert np.mean(np.abs(a[both] - b[both]) <= 0.25) > 0.97
    assert abs(whole.summary["points"] - strips.summary["points"]) < 0.02 * whole.summary["points"]


def test_cancel_leaves_the_previous_set_untouched(dense_run, tmp_path):
    scene, out, _ = dense_run
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = []

    def cancelled():
        calls.append(1)
        return len(calls) > 3

    left, right = out.parent / "in" / "left.png", out.parent / "in" / "right.png"
    with pytest.raises(ExportCancelled):
        run_dense(ExportInputs(scene.points, left, right), DenseOptions(cell=2.0), out, image_size=image_size,
                  load_image=load_image, cancelled=cancelled)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_cell_far_too_small_is_refused_and_nothing_is_written(scene, tmp_path):
    csv, left, right, _ = scene.write(tmp_path / "in")
    with pytest.raises(ExportRefused) as err:
        run_dense(ExportInputs(scene.points, left, right), DenseOptions(cell=1e-4), tmp_path / "out",
                  image_size=image_size, load_image=load_image)
    assert err.value.code == "bad_arguments" and "--cell" in err.value.message
    assert not any(p.name for p in (tmp_path / "out").iterdir())


def test_disparity_range_covers_the_measured_parallaxes_with_a_margin():
    first, count = disparity_range(np.array([-3.2, 10.7]), 8.0)
    assert first <= -3.2 - 8 and first + count - 1 >= 10.7 + 8 and count % 16 == 0
    first, count = disparity_range(np.array([0.0, 200.0]), 8.0)
    assert first <= -30 and first + count - 1 >= 230  # 15 % of the range when that is larger
