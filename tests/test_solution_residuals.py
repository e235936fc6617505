"""Epipolar residuals of ``solve_stereo`` against the ground truth of a seeded scene.

The two photographs have different scales (focal lengths 700 and 1400 px), so a residual
measured in the wrong image, or an rms taken over one image only, is off by a factor ~2.
The true epipolar lines are built from the cameras (two points of the ray projected into
the other image), independent of the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core.stereo import solve_stereo


def _look_at(C, target):
    forward = (target - C) / np.linalg.norm(target - C)
    right = np.cross(forward, [0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    return np.vstack([right, np.cross(forward, right), forward])


def _camera(f, C):
    K = np.array([[f, 0.0, 640.0], [0.0, f, 480.0], [0.0, 0.0, 1.0]])
    R = _look_at(C, np.array([0.0, 0.0, 10.0]))
    return K, R, C


def _project(cam, X):
    K, R, C = cam
    v = (np.atleast_2d(X) - C) @ (K @ R).T
    return v[:, :2] / v[:, 2:]


def _ray_points(cam, xy):
    """Two object points on the ray of pixel ``xy`` (depths 5 and 15)."""
    K, R, C = cam
    d = R.T @ np.linalg.solve(K, [xy[0], xy[1], 1.0])
    d = d / d[2] if abs(d[2]) > 1e-12 else d
    return C + 5.0 * d, C + 15.0 * d


def _distance_to_true_line(cam_from, xy_from, cam_to, xy_to):
    """Distance (px) of ``xy_to`` from the true epipolar line of ``xy_from`` in the other photograph."""
    a, b = _project(cam_to, np.array(_ray_points(cam_from, xy_from)))
    n = np.array([-(b - a)[1], (b - a)[0]])
    return abs(np.dot(xy_to - a, n)) / np.linalg.norm(n)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(31)
    left, right = _camera(700.0, np.array([-1.2, 0.1, 0.0])), _camera(1400.0, np.array([1.3, -0.2, 0.4]))
    X = np.column_stack([rng.uniform(-3, 3, 18), rng.uniform(-2, 2, 18), rng.uniform(8, 12, 18)])
    X[:4] = [[-2.5, -1.5, 9.0], [2.5, -1.2, 10.5], [-2.0, 1.6, 11.0], [1.8, 1.4, 8.2]]
    xl, xr = _project(left, X), _project(right, X)
    ids = [f"p{i}" for i in range(len(X))]
    roles = ["G0", "G1", "G2", "G3"] + [None] * (len(X) - 4)
    return left, right, ids, roles, xl, xr


def test_check_point_residuals_are_the_true_distances_in_each_image(scene):
    left, right, ids, roles, xl, xr = scene
    xr = xr.copy()
    xr[-1] += (3.0, 9.0)  # a mis-click in the right photograph of the check point p17
    sol = solve_stereo(ids, roles, xl, xr, exclude=["p17"])
    assert sol, sol.error_message
    assert sol.rms_epipolar_px < 1e-6  # the used points are exact
    d_left, d_right = sol.residual_of("p17")
    true_right = _distance_to_true_line(left, xl[-1], right, xr[-1])
    true_left = _distance_to_true_line(right, xr[-1], left, xl[-1])
    assert true_right > 2.0 and true_right / true_left > 1.5  # the scales differ: a swap would show
    assert abs(d_right - true_right) < 1e-4 and abs(d_left - true_left) < 1e-4
    # the check rms is over both images: sqrt((dl² + dr²) / 2) for one point
    assert sol.rms_excluded_px == pytest.approx(np.sqrt((true_left**2 + true_right**2) / 2), abs=1e-4)


def test_rms_is_over_the_used_points_of_both_images(scene):
    left, right, ids, roles, xl, xr = scene
    rng = np.random.default_rng(5)
    xr = xr + rng.normal(0.0, 0.5, xr.shape) * [[0.0, 1.0]]  # noise across the epipolar lines, right only
    sol = solve_stereo(ids, roles, xl, xr)
    assert sol, sol.error_message
    dl, dr = np.array(sol.residual_left_px), np.array(sol.residual_right_px)
    assert np.all(sol.residual_used) and len(dl) == len(ids)
    assert np.sqrt(np.mean(dl**2)) < 0.75 * np.sqrt(np.mean(dr**2))  # the scales differ by ~2
    assert sol.rms_epipolar_px == pytest.approx(np.sqrt(np.mean(np.r_[dl, dr] ** 2)), rel=1e-12)
