"""The correlation fine-tune searches inside the 95 % epipolar band of the solved pair (issue 10).

A rendered, textured terrain pair (tests/render_scene.py) with known cameras: the pair is solved from
12 noisy points, and held-out ground points are fine-tuned from a rough click. The search region is the
band of the anchor's epipolar line (Student's t at σ₀'s dof), so the true partner is found where it is,
and a copy of the patch outside the band is never taken (with nothing inside, the fine-tune refuses).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
import pytest

from apdesk.core.stereo import solve_stereo
from apdesk.matching import refine_by_correlation
from apdesk.qt.refine_ui import RefineSettings, refine_against_anchor

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402

SETTINGS = RefineSettings(enabled=True, patch=21, search=16, threshold=0.7)


@pytest.fixture(scope="module")
def scene():
    terrain = rs.make_terrain(seed=3)
    cam_l, cam_r = rs.stereo_cameras("vertical")  # an aerial pair: patches correlate to < 0.1 px
    images = {"left": rs.render(terrain, cam_l), "right": rs.render(terrain, cam_r)}
    X = rs.ground_grid(cam_l, cam_r, terrain, n=12, margin=30.0)
    true_l, true_r = cam_l.project(X), cam_r.project(X)
    rng = np.random.default_rng(5)
    fit = rng.choice(len(X), 12, replace=False)
    held = np.setdiff1d(np.arange(len(X)), fit)
    fit = fit[rs.operator_basic_order(X[fit])]  # G0..G2 a wide triangle, G3 well off its plane
    xl = true_l[fit] + rng.normal(0, 0.3, (12, 2))
    xr = true_r[fit] + rng.normal(0, 0.3, (12, 2))
    sol = solve_stereo([f"p{i}" for i in range(12)], ["G0", "G1", "G2", "G3"] + [None] * 8, xl, xr)
    assert sol, sol.error_message
    return images, sol, true_l[held], true_r[held]


def _line(sol, anchor):
    from apdesk.core.epipoles import epipolar_line_pixels
    return epipolar_line_pixels(sol.F, np.asarray(anchor, float), "left")


def test_the_true_partner_is_found_inside_the_band(scene):
    images, sol, true_l, true_r = scene
    rng = np.random.default_rng(9)
    errors = []
    for p, q in zip(true_l, true_r):
        click = q + rng.uniform(-6, 6, 2)
        res = refine_against_anchor(images, "left", p, "right", click, settings=SETTINGS, solution=sol)
        if res:
            errors.append(float(np.hypot(*(np.asarray(res.xy) - q))))
    assert len(errors) >= 0.9 * len(true_l)
    assert np.median(errors) < 0.3 and max(errors) < 1.0, errors


def _across(sol, p):
    """Unit normal of the epipolar line of ``p`` in the right image."""
    line = _line(sol, p)
    return np.asarray(line[:2], float) / np.hypot(*line[:2])


def _plant_copy(images, sol, p, q, across_px):
    """The right image with the left patch about ``p`` pasted ``across_px`` across the epipolar line from ``q``."""
    target = np.rint(q + across_px * _across(sol, p)).astype(int)
    right = images["right"].copy()
    cx, cy = np.rint(p).astype(int)
    h = 10  # the template's size: the copy does not cover the true partner's patch
    right[target[1] - h:target[1] + h + 1, target[0] - h:target[0] + h + 1] = \
        images["left"][cy - h:cy + h + 1, cx - h:cx + h + 1]
    return right, target + (p - np.rint(p))


def test_a_repeated_pattern_outside_the_band_is_not_picked(scene):
    images, sol, true_l, true_r = scene
    k = int(np.argmin(np.hypot(*(true_r - np.array([200.0, 150.0])).T)))  # a held-out point near the centre
    p, q = true_l[k], true_r[k]
    half_width = float(sol.band_half_width_px(p, "left", [q])[0])
    assert half_width < 3.0  # 12 points at 0.3 px: a narrow band
    right, copy_xy = _plant_copy(images, sol, p, q, across_px=22.0)  # an exact copy, 22 px off the line
    planted = {"left": images["left"], "right": right}
    click = q + 11.0 * _across(sol, p) + np.array([1.0, 1.0])  # half-way to the copy
    without_band = refine_by_correlation(planted["left"], p, right, click, patch=21, search=16)
    assert without_band and np.hypot(*(np.asarray(without_band.xy) - copy_xy)) < 0.5  # it takes the copy
    res = refine_against_anchor(planted, "left", p, "right", click, settings=SETTINGS, solution=sol)
    assert res, res.message
    assert np.hypot(*(np.asarray(res.xy) - q)) < 0.5  # the band keeps the true partner


def test_with_only_a_copy_outside_the_band_the_fine_tune_refuses(scene):
    images, sol, true_l, true_r = scene
    k = int(np.argmin(np.hypot(*(true_r - np.array([200.0, 150.0])).T)))
    p, q = true_l[k], true_r[k]
    right, copy_xy = _plant_copy(images, sol, p, q, across_px=22.0)
    # wipe the true partner's surroundings: the band holds nothing that matches
    qx, qy = np.rint(q).astype(int)
    right[qy - 11:qy + 12, qx - 11:qx + 12] = np.random.default_rng(1).integers(0, 255, (23, 23), dtype=np.uint8)
    planted = {"left": images["left"], "right": right}
    click = q + 11.0 * _across(sol, p) + np.array([1.0, 1.0])
    assert refine_by_correlation(planted["left"], p, right, click, patch=21, search=16)  # a square window takes it
    res = refine_against_anchor(planted, "left", p, "right", click, settings=SETTINGS, solution=sol)
    assert not res and "inside the epipolar band" in res.message
    assert res.xy == tuple(map(float, click))


def test_the_band_follows_sigma0_and_its_dof(scene):
    images, sol, true_l, true_r = scene
    from apdesk.core import optimal
    est = sol.estimate
    p, q = true_l[0], true_r[0]
    sigma = optimal.epipolar_distance_sigma(sol.F, est.covariance, est.sigma0_px, p, "left", [q])[0]
    assert sol.band_half_width_px(p, "left", [q])[0] == pytest.approx(optimal.band_quantile(est.dof) * sigma)
    assert optimal.band_quantile(est.dof) > optimal.BAND_LEVEL_Z  # Student's t at 5 dof, wider than 1.96


def test_a_wide_band_finds_a_partner_off_the_uncertain_line_where_a_fixed_one_cannot(scene):
    """Few points, an uncertain line: the partner lies 3 px off it but inside its ±5 px band."""
    images, sol, true_l, true_r = scene
    rng = np.random.default_rng(4)
    found, fixed = [], []
    for k in rng.choice(len(true_l), 10, replace=False):
        p, q = true_l[k], true_r[k]
        n = _across(sol, p)
        line = (n[0], n[1], -float(n @ q) + 3.0)  # the line 3 px beside the true partner
        click = q + rng.uniform(-4, 4, 2)
        res = refine_by_correlation(images["left"], p, images["right"], click, epipolar_line=line, patch=21,
                                    search=16, band_half_width=5.0)
        old = refine_by_correlation(images["left"], p, images["right"], click, epipolar_line=line, patch=21,
                                    search=16)
        found.append(float(np.hypot(*(np.asarray(res.xy) - q))) if res else np.inf)
        fixed.append(float(np.hypot(*(np.asarray(old.xy) - q))) if old else np.inf)
    assert np.median(found) < 0.2 and max(found) < 1.0, found
    assert min(fixed) > 1.0  # ±1.5 px of the line, projected onto it: never the partner
