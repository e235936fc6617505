"""Model and object points from output pixels and x-parallax (core/parallax.py) on the rendered terrain pair."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.core.parallax import (model_from_parallax, parallax_from_output_pixels, parallax_model,  # noqa: E402
                                  right_pixels_from_parallax)
from apdesk.export.dense_model import parallax_model_of_pair  # noqa: E402
from apdesk.export.normal_case_pair import normal_case_pair_from_solution, solve_points  # noqa: E402
from apdesk.project.model import Point  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    return ts.terrain_pair()


def _pair(points, size, method=None):
    solution = solve_points(points)
    assert solution, solution.error_message
    pair = normal_case_pair_from_solution(solution, points, size, size, method=method)
    assert pair, pair.error_message
    return pair


@pytest.mark.parametrize("method", ["3.3", "3.2"])
def test_the_projectivity_Q_is_the_intersection_2_3_4_of_the_parallax_equation(scene, method):
    pair = _pair(scene.points, scene.cameras[0].size, method)
    model = parallax_model_of_pair(pair)
    assert model and model.frame == "model"
    rng = np.random.default_rng(3)
    w, h = pair.output_size
    xy = rng.uniform([0, 0], [w, h], (500, 2))
    p = rng.uniform(-20, 20, 500)
    exact, residual = model_from_parallax(pair.normal_case.model, pair.M_left, pair.M_right, xy, p)
    assert np.max(residual) < 1e-9  # the rows are common epipolar lines: the rays meet
    fast = model.model_points(xy, p)
    scale = np.abs(exact).max()
    assert np.max(np.abs(fast - exact)) < 1e-9 * scale
    back_xy, back_p = model.parallax_of_points(fast)
    assert np.allclose(back_xy, xy, atol=1e-6) and np.allclose(back_p, p, atol=1e-6)


def test_with_control_the_tie_points_land_on_their_true_object_coordinates(scene):
    pair = _pair(scene.points, scene.cameras[0].size)
    model = parallax_model_of_pair(pair, scene.points)
    assert model.frame == "object", model.object_transform.error_message
    ties = [q for q in pair.points if str(q["id"]).startswith("T")]
    left = np.array([q["left"] for q in ties])
    right = np.array([q["right"] for q in ties])
    p, vertical = parallax_from_output_pixels(left, right)
    assert np.max(np.abs(vertical)) < 1e-3
    XYZ = model.points(left, p)
    truth = np.array([scene.truth[str(q["id"])] for q in ties])
    assert np.max(np.abs(XYZ - truth)) < 5e-3  # metres; pixels were rounded to 1e-4


def test_height_per_parallax_is_the_derivative_of_the_object_height(scene):
    pair = _pair(scene.points, scene.cameras[0].size)
    model = parallax_model_of_pair(pair, scene.points)
    xy = np.array([[100.0, 80.0], [250.0, 150.0], [300.0, 40.0]])
    p = np.array([-3.0, 0.5, 4.0])
    d = 1e-4
    numeric = (model.points(xy, p + d)[:, 2] - model.points(xy, p - d)[:, 2]) / (2 * d)
    assert np.allclose(model.height_per_parallax(xy, p), numeric, rtol=1e-5)
    # a pixel of parallax is worth the flying height over the base times the ground pixel: ~ H / (B f) * H
    assert 0.1 < np.median(np.abs(numeric)) < 2.0


def test_the_right_pixel_of_the_parallax_equation_keeps_the_row():
    xy = np.array([[10.0, 20.0], [5.5, -3.0]])
    assert np.array_equal(right_pixels_from_parallax(xy, [2.0, -1.5]), [[8.0, 20.0], [7.0, -3.0]])


def test_fewer_than_five_control_points_stay_in_the_model_frame_and_say_why(scene):
    kept = {"C0", "C1", "C2", "C3"}
    points = [q if q.object_xyz is None or q.id in kept else Point(q.id, q.role, q.left, q.right)
              for q in scene.points]
    pair = _pair(points, scene.cameras[0].size)
    model = parallax_model_of_pair(pair, points)
    assert model and model.frame == "model"
    assert model.object_transform is not None and not model.object_transform
    assert model.object_transform.error_code == "too_few_control"


def test_a_degenerate_box_is_refused_not_a_nan(scene):
    pair = _pair(scene.points, scene.cameras[0].size)
    bad = parallax_model(pair.normal_case.model, pair.M_left, pair.M_right, (0, 0, 10, 10), (3.0, 3.0))
    assert not bad and bad.error_code == "bad_input"
    none = parallax_model(None, pair.M_left, pair.M_right, (0, 0, 10, 10), (0, 1))
    assert not none and none.error_code == "no_bundles"


def test_points_of_rows_is_the_projectivity_of_every_selected_pixel(scene):
    pair = _pair(scene.points, scene.cameras[0].size)
    model = parallax_model_of_pair(pair, scene.points)
    rng = np.random.default_rng(5)
    parallax = rng.uniform(-10, 10, (7, 40)).astype(np.float32)
    valid = rng.random((7, 40)) < 0.7
    xyz, flat = model.points_of_rows(parallax, 30, valid)
    rows, cols = np.nonzero(valid)
    assert np.array_equal(flat, rows * 40 + cols)
    expected = model.points(np.column_stack([cols, rows + 30]), parallax[valid])
    assert np.allclose(xyz, expected, rtol=1e-12, atol=1e-9)
