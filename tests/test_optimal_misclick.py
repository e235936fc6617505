"""The mis-click check at scale (O(n) per round, constant-time t limit) and on the optimal residuals."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from apdesk.core.misclick import flag_large_residuals
from apdesk.core.student_t import EXACT_QUANTILE_MAX_DOF, student_t_quantile
from apdesk.io.points_csv import read_points_csv
from apdesk.project.diagnostics import misclick_check
from apdesk.project.model import Project
from test_optimal import noisy, scene

USERTEST = Path(__file__).parent / "fixtures" / "usertest"


def synthetic(rng, n, sigma=0.3):
    xl, xr, _ = scene(rng, n, relief=30.0)
    return noisy(rng, xl, sigma), noisy(rng, xr, sigma)


def test_large_dof_quantiles_match_scipy_and_cost_nothing():
    import scipy.stats as scipy_stats

    for dof in (EXACT_QUANTILE_MAX_DOF + 1, 150, 1000, 19_991, 100_000):
        for p in (0.975, 0.999, 1 - 0.01 / (2 * (dof + 9))):
            assert student_t_quantile(p, dof) == pytest.approx(scipy_stats.t.ppf(p, dof), rel=2e-8)
    t0 = time.perf_counter()
    for _ in range(100):
        student_t_quantile(1 - 0.01 / 40_000, 19_991)
    assert time.perf_counter() - t0 < 0.05  # was ~0.1 s per call, growing with dof


def test_twenty_thousand_points_with_one_percent_misclicks_in_well_under_a_second_per_thousand():
    rng = np.random.default_rng(5)
    n = 20_000
    xl, xr = synthetic(rng, n)
    bad = rng.choice(n, 200, replace=False)
    xr[bad, 1] += 12.0  # across the (mostly horizontal) epipolar lines
    t0 = time.perf_counter()
    flags = flag_large_residuals(xl, xr)
    elapsed = time.perf_counter() - t0
    assert elapsed < 0.5  # ~30-40 ms on a loaded 2-core machine; before: over a minute (one refit and two O(dof)
    # quantiles per flagged point)
    found = flags.mask[bad].mean()
    assert found > 0.9
    assert flags.mask.sum() - flags.mask[bad].sum() <= 2  # (almost) nobody else accused


@pytest.mark.parametrize("name", ["m12_mis.csv", "m14_mis.csv", "m16_mis.csv"])
def test_the_optimal_residuals_flag_the_same_misclick(name):
    points = read_points_csv(USERTEST / name)
    ids = [p.id for p in points]
    xl, xr = np.array([p.left for p in points]), np.array([p.right for p in points])
    flags = flag_large_residuals(xl, xr, estimator="optimal")
    assert [ids[i] for i in np.flatnonzero(flags.mask)] == ["M200"]
    assert int(np.argmax(flags.residual)) == ids.index("M200")


def test_clean_points_flag_nothing_with_the_optimal_fit():
    flags = flag_large_residuals(*_usertest("m12.csv"), estimator="optimal")
    assert flags.checked and not flags.mask.any()
    rng = np.random.default_rng(9)
    false_alarms = sum(flag_large_residuals(*synthetic(rng, 40), estimator="optimal").mask.any() for _ in range(40))
    assert false_alarms <= 2


def _usertest(name):
    points = read_points_csv(USERTEST / name)
    return np.array([p.left for p in points]), np.array([p.right for p in points])


def test_the_project_check_follows_the_solve_estimator():
    from apdesk.project.solve import solve_project

    project = Project()
    project.replace_points(read_points_csv(USERTEST / "m14_mis.csv"))
    for estimator in ("optimal", "linear"):
        project.settings["estimator"] = estimator
        solution = solve_project(project)
        assert solution.estimate.method == estimator
        check = misclick_check(project, solution)
        assert [p.id for p in check.suspicious] == ["M200"]


def test_refine_subset_reaches_the_minimum_a_fresh_refinement_of_the_kept_points_reaches():
    from apdesk.core import optimal

    rng = np.random.default_rng(21)
    xl, xr = synthetic(rng, 300, sigma=0.5)
    est = optimal.refine_fundamental(xl, xr)
    keep = np.ones(len(xl), bool)
    keep[rng.choice(len(xl), 40, replace=False)] = False
    cont = optimal.refine_subset(est, keep)
    fresh = optimal.refine_fundamental(xl[keep], xr[keep], F0=est.F)
    assert cont and cont.converged and cont.dof == int(keep.sum()) - 7
    assert cont.sigma0_px == pytest.approx(fresh.sigma0_px, rel=1e-6)
    # the same minimum to the stopping rule (each within 1e-3 σ of it): residuals and covariance agree
    assert np.max(np.abs(cont.residuals_px - fresh.residuals_px)) < 2e-3 * fresh.sigma0_px
    assert np.allclose(cont.covariance, fresh.covariance, rtol=1e-3, atol=1e-6 * np.abs(fresh.covariance).max())
    assert np.array_equal(cont.fitted_coordinates[0:2], xl[keep].T)
    # row-major rows, as refine_fundamental keeps them (column selections come back in Fortran order, and every
    # whole-row operation of the next round on them was several times slower: 52 -> 28 ms at 20,000 points)
    assert cont.fitted_coordinates.flags.c_contiguous and cont.jacobian.T.flags.c_contiguous
    # too few points, or a mask of the wrong length, are refused with a reason
    few = np.zeros(len(xl), bool)
    few[:7] = True
    assert not optimal.refine_subset(est, few) and optimal.refine_subset(est, few).error_code == "too_few_points"
    assert optimal.refine_subset(est, keep[:-1]).error_code == "bad_input"


def test_the_check_after_the_solve_reuses_its_fit_only_for_the_same_points_and_judges_alike():
    from apdesk.core import optimal

    rng = np.random.default_rng(23)
    xl, xr = synthetic(rng, 400, sigma=0.4)
    bad = rng.choice(400, 6, replace=False)
    xr[bad, 1] += 9.0
    est = optimal.refine_fundamental(xl, xr)
    alone = flag_large_residuals(xl, xr, estimator="optimal", start=est.F)
    reused = flag_large_residuals(xl, xr, estimator="optimal", start=est.F, fit=est)
    assert set(np.flatnonzero(reused.mask)) == set(np.flatnonzero(alone.mask)) >= set(bad.tolist())
    assert reused.critical == alone.critical
    judged = np.isfinite(alone.statistic)
    assert np.allclose(reused.statistic[judged], alone.statistic[judged], rtol=1e-4)
    assert np.allclose(reused.residual, alone.residual, atol=1e-4)
    # an estimate of other points (one moved) is not taken for this one
    moved = xr.copy()
    moved[0, 0] += 0.25
    other = flag_large_residuals(xl, moved, estimator="optimal", start=est.F, fit=est)
    fresh = flag_large_residuals(xl, moved, estimator="optimal", start=est.F)
    assert np.array_equal(other.mask, fresh.mask) and np.array_equal(other.statistic, fresh.statistic, equal_nan=True)


def test_the_check_after_a_linear_solve_takes_its_F_when_no_point_is_set_aside():
    """A project set to the linear estimator: the check reuses the solve's linear F for the refit residuals when the
    elimination keeps every point (the F a refit computes: the same figures), never an estimate of other points."""
    from apdesk.core import optimal
    from apdesk.core.correlation import fundamental_from_pixels

    rng = np.random.default_rng(37)
    xl, xr = synthetic(rng, 300, sigma=0.4)
    est = optimal.assess_fundamental(xl, xr, fundamental_from_pixels(xl, xr))
    reused, alone = flag_large_residuals(xl, xr, fit=est), flag_large_residuals(xl, xr)
    assert not alone.mask.any()
    for got, want in ((reused.mask, alone.mask), (reused.statistic, alone.statistic), (reused.residual, alone.residual)):
        assert np.array_equal(got, want)
    assert reused.critical == alone.critical
    bad = xr.copy()
    bad[[3, 50], 1] += 9.0  # set aside: the refit on the kept points, as without the solve's F
    a, b = flag_large_residuals(xl, bad, fit=est), flag_large_residuals(xl, bad)
    assert set(np.flatnonzero(a.mask)) == {3, 50} and np.array_equal(a.residual, b.residual)
    moved = xr.copy()
    moved[0, 0] += 0.25  # not the points of the estimate: ignored
    assert np.array_equal(flag_large_residuals(xl, moved, fit=est).residual, flag_large_residuals(xl, moved).residual)


def test_the_linear_check_ranks_on_rough_rounds_and_judges_as_a_fresh_fit_of_the_kept_points():
    """With thousands of points the linear check's rounds between eliminations are rough (the previous round's
    normalisation and weights, one reweighting); the verdict's statistics are those of a fresh check of the kept
    points (to 1e-9), and it sets aside the same points as before."""
    rng = np.random.default_rng(31)
    xl, xr = synthetic(rng, 2000, sigma=0.4)
    bad = rng.choice(2000, 40, replace=False)
    xr[bad, 1] += 12.0  # across the epipolar lines: 40 > one round's batch of 20
    flags = flag_large_residuals(xl, xr)
    assert set(np.flatnonzero(flags.mask)) == set(bad.tolist())
    keep = ~flags.mask
    fresh = flag_large_residuals(xl[keep], xr[keep])  # nothing left to set aside: one converged fit of those points
    assert not fresh.mask.any()
    assert fresh.critical == pytest.approx(flags.critical, rel=1e-12)
    assert np.allclose(flags.statistic[keep], fresh.statistic, rtol=1e-9, atol=1e-10)
    assert np.allclose(flags.residual, flag_large_residuals(xl, xr, used=keep).residual, rtol=0, atol=1e-9)
