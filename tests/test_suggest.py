"""Suggested homologous points (issue 10): OpenCV features kept by the band, refined by NCC, ordered by
the predicted narrowing of the band; never a duplicate of a measured point, never accepted silently.

A rendered, textured terrain pair with known cameras (tests/render_scene.py): the true epipolar line of
every suggestion is known.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from apdesk.core import optimal
from apdesk.core.stereo import solve_stereo
from apdesk.matching.suggest import (DUPLICATE_PX, SUGGESTED_KEY, accepted_point, fresh_ids, suggest_points)
from apdesk.project.model import Point

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402


def _true_fundamental(cam_l, cam_r) -> np.ndarray:
    """``xlᵀ F xr = 0`` from the cameras (H&Z 9.2.2)."""
    P1 = cam_l.K @ cam_l.R @ np.hstack([np.eye(3), -cam_l.C[:, None]])
    P2 = cam_r.K @ cam_r.R @ np.hstack([np.eye(3), -cam_r.C[:, None]])
    e2 = P2 @ np.append(cam_l.C, 1.0)
    skew = np.array([[0, -e2[2], e2[1]], [e2[2], 0, -e2[0]], [-e2[1], e2[0], 0]])
    return (skew @ P2 @ np.linalg.pinv(P1)).T


def _distance_to_true_line(F, xl, xr):
    line = np.column_stack([xl, np.ones(len(xl))]) @ F
    return np.abs(np.einsum("ij,ij->i", line, np.column_stack([xr, np.ones(len(xr))]))) / np.hypot(*line[:, :2].T)


@pytest.fixture(scope="module")
def pair():
    terrain = rs.make_terrain(seed=3)
    cam_l, cam_r = rs.stereo_cameras("vertical", size=(480, 360))
    images = rs.render(terrain, cam_l), rs.render(terrain, cam_r)
    X = rs.ground_grid(cam_l, cam_r, terrain, n=12, margin=30.0)
    return images, cam_l, cam_r, X


def _measured(cam_l, cam_r, X, n, seed=5):
    """``n`` measured points (0.3 px clicks): G0..G2 a wide triangle, G3 farthest off its plane."""
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(X), n, replace=False)
    pick = pick[rs.operator_basic_order(X[pick])]
    xl = cam_l.project(X[pick]) + rng.normal(0, 0.3, (n, 2))
    xr = cam_r.project(X[pick]) + rng.normal(0, 0.3, (n, 2))
    roles = ["G0", "G1", "G2", "G3"] + [None] * (n - 4)
    return [Point(f"p{i}", r, tuple(a), tuple(b)) for i, (r, a, b) in enumerate(zip(roles, xl, xr))]


def _solve(points):
    return solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                        [p.right for p in points])


def test_g0_g3_and_eight_points_give_many_suggestions_on_their_true_lines(pair):
    (left, right), cam_l, cam_r, X = pair
    points = _measured(cam_l, cam_r, X, 12)
    sol = _solve(points)
    assert sol and sol.estimate.covariance is not None
    out = suggest_points(left, right, points, sol, max_suggestions=300)
    assert out and out.method == "band", out.message
    assert len(out) >= 100, out.counts
    xl = np.array([s.left for s in out.items])
    xr = np.array([s.right for s in out.items])
    d = _distance_to_true_line(_true_fundamental(cam_l, cam_r), xl, xr)
    assert np.mean(d <= 1.0) >= 0.98, np.sort(d)[-10:]
    # inside the band of the current solution, and none a duplicate of a measured point
    assert all(s.epipolar_px <= s.band_px + 1e-9 for s in out.items)
    for side, pts in (("left", xl), ("right", xr)):
        measured = np.array([getattr(p, side) for p in points])
        nearest = np.min(np.hypot(*(pts[:, None, :] - measured[None, :, :]).transpose(2, 0, 1)), axis=1)
        assert nearest.min() > DUPLICATE_PX
    # nor of each other
    gaps = np.hypot(*(xl[:, None, :] - xl[None, :, :]).transpose(2, 0, 1)) + np.eye(len(xl)) * 1e9
    assert gaps.min() > DUPLICATE_PX


def test_the_first_suggestions_narrow_the_band_most(pair):
    """The predicted narrowing (Sherman-Morrison on Σ_p) is what a re-solve with the point measured gives."""
    (left, right), cam_l, cam_r, X = pair
    points = _measured(cam_l, cam_r, X, 12)
    sol = _solve(points)
    out = suggest_points(left, right, points, sol, max_suggestions=40)
    gains = [s.band_reduction for s in out.items]
    assert all(g is not None and 0 <= g <= 1 for g in gains)
    assert gains[0] >= max(gains[5:])  # greedy: the first is the most useful
    # measure the first (its suggested position) vs the last, re-solve: the line variance at the probe pairs
    probes_l = np.array([s.left for s in out.items])
    probes_r = np.array([s.right for s in out.items])

    def line_variance(extra):
        s2 = _solve(points + [Point("new", None, extra.left, extra.right)])
        est = s2.estimate
        _d, _s, g = optimal.pair_distance_sigma(s2.F, est.covariance, est.sigma0_px, probes_l, probes_r)
        # at the old σ₀: the prediction is about the geometry of the new point, not a new noise estimate
        return float(np.einsum("pi,ij,pj->", g, est.covariance, g)) * (sol.estimate.sigma0_px / est.sigma0_px) ** 2

    assert line_variance(out.items[0]) < line_variance(out.items[-1])


def test_before_the_band_a_robust_estimate_keeps_the_matches(pair):
    (left, right), cam_l, cam_r, X = pair
    rng = np.random.default_rng(2)
    pick = rng.choice(len(X), 5, replace=False)  # five points measured, no solution yet
    points = [Point(f"p{i}", None, tuple(a), tuple(b))
              for i, (a, b) in enumerate(zip(cam_l.project(X[pick]), cam_r.project(X[pick])))]
    out = suggest_points(left, right, points, None, max_suggestions=150)
    assert out and out.method == "usac" and "at least 8 points" in out.message
    xl = np.array([s.left for s in out.items])
    xr = np.array([s.right for s in out.items])
    d = _distance_to_true_line(_true_fundamental(cam_l, cam_r), xl, xr)
    assert len(out) >= 100 and np.mean(d <= 1.0) >= 0.98
    assert all(s.band_px is None and s.band_reduction is None for s in out.items)


def test_an_accepted_suggestion_is_an_ordinary_point_marked_suggested():
    ids = fresh_ids(["S1", "p3", "S3"], 3)
    assert ids == ["S2", "S4", "S5"]
    from apdesk.matching.suggest import Suggestion
    p = accepted_point(Suggestion((1.5, 2.5), (3.5, 4.5), 0.9, 0.1, 1.0, 0.2), "S2")
    assert p.id == "S2" and p.role is None and p.left == (1.5, 2.5) and p.right == (3.5, 4.5)
    assert p.extra == {SUGGESTED_KEY: True} and not p.check


def test_bad_input_says_why():
    grey = np.zeros((50, 60), np.uint8)
    assert not suggest_points(grey, None, [])
    flat = suggest_points(grey, grey, [])
    assert not flat and "too few" in flat.message
    assert "unknown features" in suggest_points(grey, grey, [], features="surf").message
