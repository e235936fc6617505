"""The near-critical-surface finding of noisy data is a decision by significance with an indifference zone (2.3).

``critical.surface_p_value`` tests "the configuration is critical" (σ8 of the design at its noise level); the
solve calls a set critical only when that cannot be rejected at α = 0.01, ok only when it is rejected at
α = 1e-4, and weak ("not decided by these points") between. A ±0.3 px change of the clicks must not move a set
from ok to critical or back: the fixed σ8/σ9 ratios did so for real 10-point Merton subsets (below, the sets and
perturbations of bench/bench_solve_critical_flips.py where the former rule flipped).
"""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core import critical
from apdesk.core.stereo import solve_stereo
from test_core_critical import P_LEFT, P_RIGHT, _cylinder_points, pixels

CONFIG = ("critical_surface", "coplanar_points", "points_on_conic")

#: 10-point subsets of the Merton corners (VGG's coordinates: left x, y, right x, y; the demo's G0..G3 first),
#: bench_solve_critical_flips.merton_sets(10, 40)[k] for k = 1, 3, 7, 10, 31, and the index of the ±0.3 px draw
#: of ``default_rng(10000 + k)`` (10 draws of left, right) that moved the former rule's verdict between ok
#: and critical.
MERTON_10 = {
    1: (0, [[84.722, 454.708, 59.839, 506.364], [945.511, 16.56, 976.181, 38.273], [651.878, 468.958, 664.831, 507.664],
            [370.815, 66.156, 343.962, 67.135], [346.632, 451.429, 339.765, 491.965], [59.23, 343.97, 32.465, 379.33],
            [959.959, 86.162, 1004.332, 111.966], [429.939, 290.643, 423.263, 314.399],
            [906.945, 384.96, 951.48, 424.162], [593.056, 211.972, 597.325, 232.058]]),
    3: (3, [[84.722, 454.708, 59.839, 506.364], [945.511, 16.56, 976.181, 38.273], [651.878, 468.958, 664.831, 507.664],
            [370.815, 66.156, 343.962, 67.135], [736.695, 357.861, 762.044, 392.299],
            [796.362, 140.468, 825.221, 162.877], [461.46, 333.077, 454.072, 359.988],
            [201.982, 388.113, 187.294, 425.878], [557.213, 100.314, 540.402, 109.129],
            [778.558, 335.063, 809.134, 369.069]]),
    7: (0, [[84.722, 454.708, 59.839, 506.364], [945.511, 16.56, 976.181, 38.273], [651.878, 468.958, 664.831, 507.664],
            [370.815, 66.156, 343.962, 67.135], [892.057, 92.451, 927.391, 116.025], [173.569, 143.299, 157.207, 149.267],
            [87.13, 427.859, 62.738, 475.239], [758.27, 149.154, 781.593, 170.699], [725.82, 296.803, 749.879, 326.327],
            [290.707, 368.71, 283.534, 402.498]]),
    10: (7, [[84.722, 454.708, 59.839, 506.364], [945.511, 16.56, 976.181, 38.273], [651.878, 468.958, 664.831, 507.664],
             [370.815, 66.156, 343.962, 67.135], [782.452, 120.8, 805.868, 141.363], [789.116, 176.366, 822.429, 200.964],
             [739.769, 397.329, 765.453, 433.657], [269.223, 450.185, 260.441, 493.435],
             [102.468, 85.183, 80.676, 81.753], [346.482, 194.039, 340.712, 208.955]]),
    31: (6, [[84.722, 454.708, 59.839, 506.364], [945.511, 16.56, 976.181, 38.273], [651.878, 468.958, 664.831, 507.664],
             [370.815, 66.156, 343.962, 67.135], [740.249, 465.753, 765.559, 505.988], [97.294, 378.281, 75.444, 418.462],
             [202.067, 439.064, 187.665, 483.062], [640.31, 232.508, 651.372, 255.213], [78.532, 288.902, 54.654, 315.188],
             [188.304, 440.761, 173.314, 485.972]]),
}


def _roles(n):
    return [f"p{i}" for i in range(n)], ["G0", "G1", "G2", "G3"] + [None] * (n - 4)


def verdict(xl, xr) -> str:
    """The most severe configuration finding of the solve: "critical", "weak" or "ok"."""
    d = solve_stereo(*_roles(len(xl)), xl, xr).diagnosis
    found = [i.severity for i in (d.issues if d is not None else ()) if i.code in CONFIG]
    return "critical" if "critical" in found else "weak" if found else "ok"


def _merton_pair(k):
    draw, rows = MERTON_10[k]
    xy = np.array(rows)
    xl, xr = xy[:, :2], xy[:, 2:]
    rng = np.random.default_rng(10000 + k)
    for _ in range(draw):
        rng.uniform(-.3, .3, xl.shape), rng.uniform(-.3, .3, xr.shape)
    return (xl, xr), (xl + rng.uniform(-.3, .3, xl.shape), xr + rng.uniform(-.3, .3, xr.shape))


@pytest.mark.parametrize("k", sorted(MERTON_10))
def test_a_sub_pixel_change_does_not_move_a_merton_set_between_ok_and_critical(k):
    given, perturbed = _merton_pair(k)
    verdicts = {verdict(*given), verdict(*perturbed)}
    assert verdicts != {"ok", "critical"}, verdicts


def test_the_former_fixed_ratios_did_move_these_sets(monkeypatch):
    monkeypatch.setattr(critical, "SURFACE_RULE", "ratio")
    moved = [k for k in MERTON_10 if {verdict(*_merton_pair(k)[0]), verdict(*_merton_pair(k)[1])} == {"ok", "critical"}]
    assert moved == sorted(MERTON_10)


def _plane_plus_g3(seed, n):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.zeros(n)])
    X[3, 2] = 0.8
    return X


@pytest.mark.parametrize("n", [12, 20])
def test_noisy_cylinders_and_planes_plus_one_are_all_flagged(n):
    rng = np.random.default_rng(n)
    for seed in range(8):
        for X in (_cylinder_points(seed, n), _plane_plus_g3(seed, n)):
            xl, xr = (p + rng.normal(0, 0.3, p.shape) for p in pixels(X))
            assert verdict(xl, xr) != "ok", seed
            p = critical.surface_p_value(xl, xr)
            assert p is not None and p >= critical.SURFACE_OK_P


def test_the_p_value_is_calibrated_on_critical_sets():
    """Under H0 p is uniform: noisy cylinders through both centres, 15 points — few below 0.1, none below 1e-4."""
    rng = np.random.default_rng(5)
    ps = np.array([critical.surface_p_value(*(p + rng.normal(0, 0.3, p.shape) for p in pixels(_cylinder_points(s, 15))))
                   for s in range(60)])
    assert np.all(ps >= critical.SURFACE_OK_P)
    assert 0.0 <= np.mean(ps < 0.1) <= 0.25 and np.mean(ps > 0.5) >= 0.25


@pytest.mark.parametrize("n", [20, 35, 50])
def test_well_spread_noisy_sets_are_ok(n):
    from test_core_critical import general_points

    rng = np.random.default_rng(n)
    for seed in range(10):
        xl, xr = (p + rng.normal(0, 0.3, p.shape) for p in pixels(general_points(seed, n)))
        d = critical.diagnose_configuration(xl, xr)
        assert d.surface_p_value < critical.SURFACE_OK_P
        assert not [i for i in d.issues if i.code in CONFIG]


def test_the_indifference_zone():
    assert critical.surface_noise_severity(0.5) == "critical"
    assert critical.surface_noise_severity(0.011) == "critical"
    assert critical.surface_noise_severity(0.009) == "weak"
    assert critical.surface_noise_severity(2e-4) == "weak"
    assert critical.surface_noise_severity(5e-5) is None
    assert critical.surface_noise_severity(None) is None


def test_exact_data_have_no_p_value():
    assert critical.surface_p_value(*pixels(_cylinder_points(1, 12))) is None
    assert critical.surface_p_value(*pixels(_cylinder_points(1, 8))) is None


def test_the_solve_reads_one_design_for_the_linear_estimate_and_the_surface_test():
    # The solve forms the normalised pixel design and its SVD once (correlation.pixel_design): the linear F from it
    # is the one of fundamental_and_svd_from_checked_pixels bit for bit, the p-value that of the points alone.
    from apdesk.core import correlation

    rng = np.random.default_rng(42)
    for n in (9, 30, 700):  # 700: the SVD of the tall design block by block
        X = rng.uniform(-1.0, 1.0, (n, 3)) + [0.0, 0.0, 5.0]
        a = X[:, :2] / X[:, 2:] * 900 + 480 + rng.normal(0, 0.4, (n, 2))
        b = (X[:, :2] + [0.4, 0.05]) / X[:, 2:] * 900 + 470 + rng.normal(0, 0.4, (n, 2))
        design = correlation.pixel_design(a, b)
        F, (u, s, vt) = correlation.fundamental_and_svd_from_design(design)
        F0, (u0, s0, vt0) = correlation.fundamental_and_svd_from_checked_pixels(
            a, b, normalisation=correlation.hartley_normalisations(a, b))
        assert np.array_equal(F, F0) and np.array_equal(u, u0) and np.array_equal(s, s0) and np.array_equal(vt, vt0)
        p_alone, p_shared = critical.surface_p_value(a, b), critical.surface_p_value(a, b, design=design)
        assert p_alone == p_shared
        assert p_shared is not None and 0.0 <= p_shared <= 1.0
        if n >= 30:  # a general set of enough points: ok (9 points have no power to decide)
            assert p_shared < critical.SURFACE_OK_P
