"""The floating mark's geometry (Qt-free): normal-case position + x-parallax → both photographs, model, object.

Scene: the shared rendered terrain pair (tests/terrain_scene.py: near-vertical aerial pair, six control points).
The truth is the renderer's: a ground point's true pixels come from its cameras, its true height from the terrain.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.export.dense_model import parallax_model_of_pair  # noqa: E402
from apdesk.export.normal_case_pair import normal_case_pair_from_solution  # noqa: E402
from apdesk.matching.floating_mark import (StereoGeometry, auto_parallax, point_of_mark, read_mark,  # noqa: E402
                                           read_marks)
from apdesk.project.model import Point  # noqa: E402
from apdesk.project.solve import solve_points  # noqa: E402

SIZE = (480, 360)


def geometry_of(points, size=SIZE):
    solution = solve_points(list(points))
    assert solution, solution.error_message
    pair = normal_case_pair_from_solution(solution, points, size, size)
    assert pair, pair.error_message
    return StereoGeometry.from_pair(pair, parallax_model_of_pair(pair, points), size, size)


@pytest.fixture(scope="module")
def scene():
    return ts.terrain_pair(size=SIZE, seed=3)


@pytest.fixture(scope="module")
def geometry(scene):
    return geometry_of(scene.points)


def ground_truth(scene, n=25, margin=30):
    """Ground points on a grid over the overlap, their true pixels in both photographs (``margin`` px inside)."""
    XY = np.stack(np.meshgrid(np.linspace(-45, 45, n), np.linspace(-35, 35, n)), -1).reshape(-1, 2)
    X = scene.terrain.points(XY)
    left, right = (cam.project(X) for cam in scene.cameras)
    keep = np.ones(len(X), bool)
    for xy in (left, right):
        keep &= (xy[:, 0] > margin) & (xy[:, 0] < SIZE[0] - 1 - margin)
        keep &= (xy[:, 1] > margin) & (xy[:, 1] < SIZE[1] - 1 - margin)
    return X[keep], left[keep], right[keep]


def true_marks(geometry, left, right):
    """Left output pixels and true parallaxes of homologous photograph pixels (and their vertical parallax)."""
    out_l, out_r = geometry.output_of_pixels("left", left), geometry.output_of_pixels("right", right)
    return out_l, out_l[:, 0] - out_r[:, 0], out_l[:, 1] - out_r[:, 1]


def height_per_half_pixel(scene, geometry, X):
    """The truth's height equivalent of 0.5 px of parallax: 0.5 / |∂p/∂Z| from the cameras (finite difference)."""
    dZ = 0.05
    up = X + [0.0, 0.0, dZ]
    _, p0, _ = true_marks(geometry, *(cam.project(X) for cam in scene.cameras))
    _, p1, _ = true_marks(geometry, *(cam.project(up) for cam in scene.cameras))
    return 0.5 * dZ / np.abs(p1 - p0)


def test_marks_at_true_parallax_land_on_the_true_pixels_and_reproduce_the_terrain(scene, geometry):
    assert geometry.has_model and geometry.has_object
    X, left, right = ground_truth(scene)
    assert len(X) > 300
    out_l, p, vertical = true_marks(geometry, left, right)
    assert np.abs(vertical).max() < 1e-3  # the truth shares rows (the points are given to 1e-4 px)
    r = read_marks(geometry, out_l[:, 0], out_l[:, 1], p)
    assert r["inside"].all()
    assert np.abs(r["left_xy"] - left).max() < 1e-6
    assert np.abs(r["right_xy"] - right).max() < 1e-3
    bound = height_per_half_pixel(scene, geometry, X)
    assert 0.05 < np.median(bound) < 1.0  # a real bound: about 0.17 m at 100 m flying height, 26 m base
    dZ = np.abs(r["object"][:, 2] - X[:, 2])
    assert np.all(dZ <= bound), f"worst |dZ| {dZ.max():.3g} m, bound {bound[np.argmax(dZ)]:.3g} m"
    assert np.abs(r["object"][:, :2] - X[:, :2]).max() < 1e-3
    # and the bound discriminates: one pixel of parallax off the truth is outside it everywhere
    off = read_marks(geometry, out_l[:, 0], out_l[:, 1], p + 1.0)["object"][:, 2]
    assert np.all(np.abs(off - X[:, 2]) > bound)


def test_a_mark_reads_the_model_without_control_and_the_object_with_five(scene):
    no_control = [Point(q.id, q.role, q.left, q.right) for q in scene.points]
    geometry = geometry_of(no_control)
    X, left, right = ground_truth(scene, n=5)
    out_l, p, _ = true_marks(geometry, left, right)
    reading = read_mark(geometry, out_l[0, 0], out_l[0, 1], p[0])
    assert reading.model is not None and reading.object_xyz is None
    assert geometry.has_model and not geometry.has_object
    five = [q if q.id in scene.control_ids[:5] else Point(q.id, q.role, q.left, q.right) for q in scene.points]
    geometry5 = geometry_of(five)
    reading5 = read_mark(geometry5, out_l[0, 0], out_l[0, 1], p[0])
    assert reading5.object_xyz is not None
    assert np.allclose(reading5.object_xyz, X[0], atol=0.05)  # five points fit exactly: no redundancy
    assert np.allclose(reading5.model, reading.model, atol=1e-9)  # the same model, only the frame added


def test_a_mark_off_a_photograph_is_not_recorded(geometry):
    w, h = geometry.output_size
    reading = read_mark(geometry, -50.0, h / 2, 0.0)
    assert not reading.inside
    assert "left" in reading.where_outside(geometry)
    with pytest.raises(ValueError, match="off a photograph"):
        point_of_mark(reading, "M1")
    inside = read_mark(geometry, w / 2, h / 2, 0.0)
    point = point_of_mark(inside, "M1")
    assert point.left == tuple(round(v, 3) for v in inside.left_xy)
    assert point.right == tuple(round(v, 3) for v in inside.right_xy)


def test_auto_parallax_finds_the_true_parallax_on_textured_terrain(scene, geometry):
    X, left, right = ground_truth(scene, n=12, margin=45)
    out_l, p, _ = true_marks(geometry, left, right)
    errors = []
    for (x, y), truth in zip(out_l, p):
        match = auto_parallax(geometry, scene.left, scene.right, x, y)
        assert match, match.message
        assert match.score > 0.8
        errors.append(match.parallax - truth)
    errors = np.abs(errors)
    assert np.median(errors) < 0.15, errors
    assert np.quantile(errors, 0.95) < 0.5, errors


def test_auto_parallax_refuses_flat_grey(geometry):
    flat = np.full((SIZE[1], SIZE[0]), 128, np.uint8)
    w, h = geometry.output_size
    match = auto_parallax(geometry, flat, flat, w / 2, h / 2)
    assert not match
    assert "texture" in match.message
    assert np.isfinite(match.parallax)


def test_points_recorded_at_true_parallax_reproduce_the_terrain_through_the_projects_solve(scene, geometry):
    """The recorded points (as stored, to 1/1000 px) solved with the project as ``apdesk solve`` does."""
    X, left, right = ground_truth(scene, n=11)
    out_l, p, _ = true_marks(geometry, left, right)
    recorded = [point_of_mark(read_mark(geometry, x, y, pk), f"M{k}") for k, ((x, y), pk) in enumerate(zip(out_l, p))]
    solution = solve_points(list(scene.points) + recorded)
    assert solution and solution.object_transform
    obj = np.array([solution.object_transform.object_xyz[q.id] for q in recorded])
    bound = height_per_half_pixel(scene, geometry, X)
    dZ = np.abs(obj[:, 2] - X[:, 2])
    assert np.median(dZ) <= np.median(bound) and np.all(dZ <= bound), (np.median(dZ), np.median(bound))


def test_the_status_line_never_shows_nan(geometry):
    from apdesk.matching.floating_mark import MarkReading, reading_text

    H_inv = geometry.H_left_inv  # a mark on the left image's vanishing line maps to infinity
    x = 10.0
    y = -(H_inv[2, 0] * x + H_inv[2, 2]) / H_inv[2, 1]
    reading = read_mark(geometry, x, y, 0.0)
    text = reading_text(reading, geometry)
    assert "nan" not in text.lower() and "inf" not in text.lower()
    assert not reading.inside and "off the left" in text
    far = MarkReading((0.0, 0.0), (0.0, 0.0), 0.0, (float("nan"), 1.0), (2.0, 3.0), False)
    assert "left —" in reading_text(far)
