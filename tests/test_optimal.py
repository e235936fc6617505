"""The optimal correlation (apdesk.core.optimal) on seeded synthetic scenes with known truth.

Scenes: the test renderer's cameras (tests/render_scene.py) over its hilly terrain, object points
drawn at random, Gaussian noise of known σ on every pixel coordinate. The accuracy figures with
many trials live in bench/bench_optimal.py; these tests are small and fast.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from apdesk.core import correlation, optimal
from apdesk.core.stereo import StereoSolution, solve_stereo
from render_scene import ground_grid, make_terrain, stereo_cameras

TERRAIN = make_terrain(seed=3, texels=64)


def scene(rng, n, kind="oblique", relief=0.0):
    """True pixel pairs ``(xl, xr)`` (n, 2) of random terrain points (raised by up to ``relief`` m) and the true F."""
    cam_l, cam_r = stereo_cameras(kind)
    X = TERRAIN.points(rng.uniform([-40, -30], [40, 30], (n, 2))) + np.outer(rng.uniform(0, relief, n), [0, 0, 1])
    grid = ground_grid(cam_l, cam_r, TERRAIN, n=14)
    F_true = correlation.fundamental_from_pixels(cam_l.project(grid), cam_r.project(grid))
    return cam_l.project(X), cam_r.project(X), F_true


def basic_points_first(xl, xr, g3_rank=None):
    """The pairs reordered G0, G1, G2, G3 first, as an operator picks them: a wide triangle of corner points and
    G3 the first other point by ``g3_rank`` (ascending; default: nearest the triangle's centre)."""
    order = [int(np.argmin(xl[:, 0] + xl[:, 1])), int(np.argmax(xl[:, 0] - xl[:, 1])),
             int(np.argmax(xl[:, 1] - xl[:, 0]))]
    if g3_rank is None:
        g3_rank = np.hypot(*(xl - xl[order].mean(axis=0)).T)
    order.append(next(int(i) for i in np.argsort(g3_rank) if i not in order))
    rest = [i for i in range(len(xl)) if i not in order]
    return xl[order + rest], xr[order + rest]


def noisy(rng, xy, sigma):
    return xy + rng.normal(0.0, sigma, xy.shape)


def held_out_error(F, xl, xr):
    d_left, d_right = correlation.epipolar_distances(F, xl, xr)
    return float(np.sqrt(np.mean(np.r_[d_left, d_right] ** 2)))


def test_the_optimal_estimate_is_closer_to_the_truth_than_the_linear_one():
    rng = np.random.default_rng(11)
    linear, refined = [], []
    for _ in range(40):
        xl, xr, F_true = scene(rng, 120, relief=30.0)
        nl, nr = noisy(rng, xl[:16], 0.8), noisy(rng, xr[:16], 0.8)
        est = optimal.refine_fundamental(nl, nr)
        assert est and est.converged
        linear.append(held_out_error(correlation.fundamental_from_pixels(nl, nr), xl[16:], xr[16:]))
        refined.append(held_out_error(est.F, xl[16:], xr[16:]))
    assert np.mean(refined) < 0.95 * np.mean(linear)
    assert np.median(np.array(refined) / np.array(linear)) < 1.0


def test_rank_two_unit_norm_sign_and_the_cost_goes_down():
    rng = np.random.default_rng(2)
    xl, xr, _ = scene(rng, 30)
    nl, nr = noisy(rng, xl, 1.0), noisy(rng, xr, 1.0)
    est = optimal.refine_fundamental(nl, nr)
    F = est.F
    s = np.linalg.svd(F, compute_uv=False)
    assert s[2] < 1e-12 * s[0]
    assert abs(np.linalg.norm(F) - 1.0) < 1e-12
    assert F.flat[np.argmax(np.abs(F))] > 0
    linear = optimal.assess_fundamental(nl, nr, correlation.fundamental_from_pixels(nl, nr))
    assert est.cost_px2 < linear.cost_px2
    assert np.allclose(est.residuals_px, optimal.sampson_distances(F, nl, nr))
    # the gold standard (reprojection error, H&Z 11.4.1) lands on the same F to well within its uncertainty
    gold = optimal.gold_standard_fundamental(nl, nr)
    assert gold and gold.converged
    assert abs(gold.sigma0_px - est.sigma0_px) < 0.02 * est.sigma0_px
    d_gold = held_out_error(gold.F, xl, xr)
    assert abs(held_out_error(est.F, xl, xr) - d_gold) < 0.05 * d_gold + 0.01


def test_exact_data_keep_the_linear_estimate_digit_for_digit():
    rng = np.random.default_rng(5)
    xl, xr, _ = scene(rng, 20)
    F_lin = correlation.fundamental_from_pixels(xl, xr)
    est = optimal.refine_fundamental(xl, xr, F0=F_lin)
    assert est.iterations == 0 and est.converged
    assert np.array_equal(est.F, F_lin)


def test_sigma0_estimates_the_noise():
    rng = np.random.default_rng(7)
    for sigma in (0.3, 1.0):
        s0 = []
        for _ in range(30):
            xl, xr, _ = scene(rng, 25)
            est = optimal.refine_fundamental(noisy(rng, xl, sigma), noisy(rng, xr, sigma))
            assert est.dof == 25 - 7
            s0.append(est.sigma0_px)
        rms = math.sqrt(np.mean(np.square(s0)))
        assert 0.85 * sigma < rms < 1.15 * sigma, (sigma, rms)


def _aligned(F, ref):
    return F if float(np.sum(F * ref)) >= 0 else -F


def test_the_covariance_of_F_matches_the_monte_carlo_spread():
    rng = np.random.default_rng(13)
    xl, xr, F_true = scene(rng, 40, relief=30.0)
    sigma = 0.5
    draws, predicted, first = [], None, None
    for k in range(200):
        est = optimal.refine_fundamental(noisy(rng, xl, sigma), noisy(rng, xr, sigma))
        assert est
        draws.append(_aligned(est.F, F_true).ravel())
        if k == 0:
            predicted = est.covariance * (sigma / est.sigma0_px) ** 2  # at the true σ
            first = est.F
    draws = np.array(draws)
    empirical = np.cov(draws.T)
    # the covariance lives in the tangent space: orthogonal to F (unit norm) and to ∇det F (rank 2)
    F = first
    U, _, Vt = np.linalg.svd(F)
    grad_det = np.outer(U[:, 2], Vt[2]).ravel()  # ∂ det / ∂F ∝ the cofactor, rank 1 at a rank-2 F
    size = np.sqrt(np.trace(predicted))
    for normal in (F.ravel() / np.linalg.norm(F), grad_det):
        assert np.linalg.norm(predicted @ normal) < 1e-9 * size ** 2
    # the spread along the principal directions of the prediction, and of held-out epipolar distances
    w, V = np.linalg.eigh(predicted)
    top = V[:, -3:]
    ratio = np.diag(top.T @ empirical @ top) / w[-3:]
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    assert 0.7 < np.trace(empirical) / np.trace(predicted) < 1.4


def test_the_band_holds_95_percent_of_held_out_points():
    rng = np.random.default_rng(17)
    inside, total = 0, 0
    sigma = 0.7
    for _ in range(30):
        xl, xr, _ = scene(rng, 90)
        nl, nr = noisy(rng, xl, sigma), noisy(rng, xr, sigma)
        est = optimal.refine_fundamental(nl[:40], nr[:40])
        for i in range(40, 90):
            sd = optimal.epipolar_distance_sigma(est.F, est.covariance, est.sigma0_px, nl[i], "left", nr[i:i + 1])[0]
            line = est.F.T @ np.append(nl[i], 1.0)
            d = abs(line @ np.append(nr[i], 1.0)) / math.hypot(line[0], line[1])
            inside += d <= optimal.BAND_LEVEL_Z * sd
            total += 1
    assert 0.90 <= inside / total <= 0.98, inside / total


def test_the_band_curves_lie_either_side_of_the_line_and_widen_away_from_the_points():
    rng = np.random.default_rng(19)
    xl, xr, _ = scene(rng, 12)
    est = optimal.refine_fundamental(noisy(rng, xl, 0.5), noisy(rng, xr, 0.5))
    band = optimal.epipolar_band(est.F, est.covariance, est.sigma0_px, xl[0], "left", (-0.5, 399.5), (-0.5, 299.5))
    assert band is not None
    centre, lower, upper, sd = band["centre"], band["lower"], band["upper"], band["sigma"]
    line = est.F.T @ np.append(xl[0], 1.0)
    line = line / math.hypot(line[0], line[1])
    assert np.allclose(np.column_stack([centre, np.ones(len(centre))]) @ line, 0.0, atol=1e-9)
    off_lower = np.column_stack([lower, np.ones(len(lower))]) @ line
    off_upper = np.column_stack([upper, np.ones(len(upper))]) @ line
    assert np.allclose(off_upper, optimal.BAND_LEVEL_Z * sd) and np.allclose(off_lower, -optimal.BAND_LEVEL_Z * sd)
    assert np.all(sd > 0) and np.all(np.isfinite(sd))
    # a line that misses the image has no band
    assert optimal.epipolar_band(est.F, est.covariance, est.sigma0_px, xl[0], "left", (1e6, 1e6 + 1), (1e6, 1e6 + 1)) \
        is None


def test_epipoles_at_infinity_are_homogeneous_and_have_no_pixel_covariance():
    rng = np.random.default_rng(23)
    xl, xr, _ = scene(rng, 30, kind="exact_vertical")
    est = optimal.refine_fundamental(noisy(rng, xl, 0.3), noisy(rng, xr, 0.3))
    assert est and np.all(np.isfinite(est.covariance))
    w = np.linalg.svd(est.F)[2][-1]
    assert abs(w[2]) < 0.01  # nearly at infinity (noise)
    # an exactly parallel pair: the epipoles are exactly at infinity
    exact = optimal.refine_fundamental(xl, xr)
    assert exact and optimal.epipole_covariance(exact.F, np.eye(9) * 1e-12, "right") is None
    # an oblique pair has finite epipoles and a positive definite 2 x 2 covariance
    xl, xr, _ = scene(rng, 30)
    est = optimal.refine_fundamental(noisy(rng, xl, 0.3), noisy(rng, xr, 0.3))
    found = optimal.epipole_covariance(est.F, est.covariance, "left")
    assert found is not None and np.all(np.linalg.eigvalsh(found[1]) > 0)


@pytest.mark.parametrize("case", ["too_few", "nan", "coincident", "coplanar", "shape"])
def test_degenerate_input_tests_false_and_never_raises(case):
    rng = np.random.default_rng(29)
    xl, xr, _ = scene(rng, 20)
    if case == "too_few":
        xl, xr = xl[:7], xr[:7]
    elif case == "nan":
        xl = xl.copy()
        xl[3, 0] = np.nan
    elif case == "coincident":
        xl = np.ones_like(xl)
    elif case == "coplanar":  # one homography: the correlation is not determined
        H = np.array([[1.1, 0.02, 5.0], [0.01, 0.95, -3.0], [1e-5, 2e-5, 1.0]])
        h = np.column_stack([xl, np.ones(len(xl))]) @ H.T
        xr = h[:, :2] / h[:, 2:]
    else:
        xr = xr[:, :1]
    for estimate in (optimal.refine_fundamental(xl, xr), optimal.gold_standard_fundamental(xl, xr)):
        assert not estimate and estimate.error_code and estimate.error_message
        assert estimate.F is None
        json.dumps(estimate.summary(), allow_nan=False)


def _solve(xl, xr, estimator):
    n = len(xl)
    return solve_stereo([f"p{i}" for i in range(n)], ["G0", "G1", "G2", "G3"] + [None] * (n - 4), xl, xr,
                        estimator=estimator)


def test_the_solve_uses_the_refined_F_everywhere_and_keeps_the_linear_one_on_request():
    rng = np.random.default_rng(31)
    xl, xr, _ = scene(rng, 24, relief=30.0)
    # basic points as an operator picks them: a wide triangle and G3 off its plane
    xl, xr = basic_points_first(xl, xr)
    nl, nr = noisy(rng, xl, 0.6), noisy(rng, xr, 0.6)
    opt, lin = _solve(nl, nr, "optimal"), _solve(nl, nr, "linear")
    assert opt and lin, (opt.error_message, lin.error_message)
    assert np.array_equal(lin.F, correlation.fundamental_from_pixels(nl, nr))
    assert opt.estimate.method == "optimal" and lin.estimate.method == "linear"
    assert np.allclose(opt.F, opt.estimate.F)
    assert np.array_equal(opt.F_linear, lin.F)
    # Z, the epipoles and the residuals follow the refined F
    assert np.allclose(opt.Z, correlation.correlation_from_fundamental(opt.F, opt.A_v_left, opt.A_v_right))
    d_left, d_right = correlation.epipolar_distances(opt.F, nl, nr)
    assert np.allclose(opt.residual_left_px, d_left) and np.allclose(opt.residual_right_px, d_right)
    assert not np.allclose(opt.Z, lin.Z)
    out = opt.to_json_dict()
    text = json.dumps(out, allow_nan=False)
    assert json.loads(text)["estimator"]["method"] == "optimal"
    assert np.array(out["F_covariance"]).shape == (9, 9)
    assert out["rms_linear_px"] == pytest.approx(lin.rms_epipolar_px)
    bad = _solve(nl, nr, "bundle")
    assert not bad and bad.error_code == "bad_estimator"


def test_a_pair_with_epipoles_at_infinity_solves_with_null_epipole_covariances():
    rng = np.random.default_rng(37)
    xl, xr, _ = scene(rng, 30, kind="exact_vertical", relief=30.0)
    xl, xr = basic_points_first(xl, xr, g3_rank=-(xl[:, 0] - xr[:, 0]))  # G3: the largest parallax
    sol = _solve(xl, xr, "optimal")  # exact: at infinity exactly
    assert sol, sol.error_message
    assert sol.epipole_left_affine is None and sol.epipole_right_affine is None
    out = sol.to_json_dict()
    json.dumps(out, allow_nan=False)
    assert out["epipole_left_pixel_covariance"] is None and out["epipole_right_pixel_covariance"] is None
    assert out["F_covariance"] is not None and out["estimator"]["iterations"] == 0


def test_the_solution_gives_the_band_the_window_draws():
    rng = np.random.default_rng(41)
    xl, xr, _ = scene(rng, 40, relief=30.0)
    xl, xr = basic_points_first(xl, xr)
    xl, xr = noisy(rng, xl, 0.5), noisy(rng, xr, 0.5)
    few, many = _solve(xl[:15], xr[:15], "optimal"), _solve(xl, xr, "optimal")
    assert few and many
    widths = []
    for sol in (few, many):
        band = sol.epipolar_band(xl[20], "left", (-0.5, 399.5), (-0.5, 299.5))
        assert band is not None and band["centre"].shape == band["upper"].shape == (64, 2)
        half = sol.band_half_width_px(xl[20], "left", band["centre"])
        assert np.allclose(np.hypot(*(band["upper"] - band["centre"]).T), half)
        widths.append(float(np.median(half)))
    assert widths[1] < widths[0]  # narrowing as points are added
    assert StereoSolution().epipolar_band((1.0, 2.0), "left", (0, 10), (0, 10)) is None
