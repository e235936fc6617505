"""The mis-click flags: studentised deletion residuals, not fooled by leverage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from apdesk.io.points_csv import read_points_csv
from apdesk.core.misclick import (MIN_POINTS_TO_CHECK, NOT_ENOUGH_REDUNDANCY, flag_large_residuals,
                                 student_t_cdf, student_t_quantile)

USERTEST = Path(__file__).parent / "fixtures" / "usertest"
MERTON = Path(__file__).resolve().parents[1] / "resources" / "merton" / "merton_points.csv"


def _flags(path: Path):
    points = read_points_csv(path)
    ids = [p.id for p in points]
    flags = flag_large_residuals(np.array([p.left for p in points]), np.array([p.right for p in points]))
    return ids, flags


def _flagged(ids, flags) -> list[str]:
    """Flagged ids, the largest studentised residual first."""
    order = sorted(np.flatnonzero(flags.mask), key=lambda i: -flags.statistic[i])
    return [ids[i] for i in order]


def test_user_test_correct_twelve_points_flag_nothing():
    # Before: M52 (5.2 px) and M200 (3.35 px) were accused; all 44 points give them 0.16-0.28 px.
    ids, flags = _flags(USERTEST / "m12.csv")
    assert flags.checked and flags.reason == ""
    assert not flags.mask.any()


@pytest.mark.parametrize("name", ["m12_mis.csv", "m14_mis.csv", "m16_mis.csv"])
def test_user_test_misclick_of_m200_is_flagged_alone(name):
    # Before: m14_mis / m15_mis flagged G0 (M17) and M52 but not M200.
    ids, flags = _flags(USERTEST / name)
    assert _flagged(ids, flags) == ["M200"]
    k = ids.index("M200")
    # Against the fit of the other points its residual is several px (8 px in y, partly along the line).
    assert flags.residual[k] > 3.0
    assert int(np.argmax(flags.residual)) == k


def test_thirteen_points_with_the_misclick_accuse_nobody_else():
    ids, flags = _flags(USERTEST / "m13_mis.csv")
    assert set(_flagged(ids, flags)) <= {"M200"}


def test_too_little_redundancy_checks_nothing_and_says_so():
    points = read_points_csv(USERTEST / "m12_mis.csv")[:MIN_POINTS_TO_CHECK - 1]
    flags = flag_large_residuals(np.array([p.left for p in points]), np.array([p.right for p in points]))
    assert not flags.checked and not flags.mask.any()
    assert NOT_ENOUGH_REDUNDANCY in flags.reason and f"{len(points)} points" in flags.reason
    assert flags.threshold is None and flags.critical is None
    # The residuals are still given (what the table shows), finite.
    assert np.all(np.isfinite(flags.residual))


def test_clean_merton_subsets_with_basic_points_are_never_accused():
    # The basic points G0..G2 span the image corners: high leverage, large deletion residuals.
    points = read_points_csv(MERTON)
    xl = np.array([p.left for p in points]); xr = np.array([p.right for p in points])
    rng = np.random.default_rng(7)
    for n in (12, 13, 14, 16, 20):
        for _ in range(6):
            idx = np.concatenate([np.arange(4), 4 + rng.choice(len(points) - 4, n - 4, replace=False)])
            flags = flag_large_residuals(xl[idx], xr[idx])
            assert flags.checked and not flags.mask.any(), (n, idx[flags.mask])


def _synthetic(rng, n, noise=0.3):
    X = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-30, 30, n), rng.uniform(80, 140, n)])
    K = np.array([[1000.0, 0, 640], [0, 1000.0, 480], [0, 0, 1]])
    c, s = np.cos(0.12), np.sin(0.12)
    R2 = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    views = []
    for R, t in ((np.eye(3), np.zeros(3)), (R2, np.array([-25.0, 1.0, 3.0]))):
        x = (X @ R.T + t) @ K.T
        views.append(x[:, :2] / x[:, 2:] + rng.normal(0, noise, (n, 2)))
    return views


def test_studentised_residuals_follow_student_t_under_correct_measurements():
    # Gaussian noise: |t| exceeds the two-sided 10 % point of t(n - 9) in about 10 % of points,
    # the high-leverage ones included (the rule is calibrated whatever the leverage).
    rng = np.random.default_rng(3)
    n, exceed, total = 16, 0, 0
    limit = student_t_quantile(0.95, n - 9)
    for _ in range(60):
        xl, xr = _synthetic(rng, n)
        flags = flag_large_residuals(xl, xr, false_alarm=1e-12)  # flags nothing: statistics of all
        t = flags.statistic[np.isfinite(flags.statistic)]
        exceed += int(np.sum(t > limit)); total += t.size
    assert total > 900
    assert 0.06 < exceed / total < 0.14


def test_misclick_in_a_synthetic_scene_and_a_check_point():
    rng = np.random.default_rng(11)
    xl, xr = _synthetic(rng, 20)
    bad = xr.copy()
    bad[5] += [0.0, 7.0]
    flags = flag_large_residuals(xl, bad)
    assert np.flatnonzero(flags.mask).tolist() == [5]
    # A mis-clicked check point (outside the fit) is judged as a prediction.
    used = np.ones(20, bool); used[9] = False
    bad = xr.copy(); bad[9] += [0.0, -7.0]
    flags = flag_large_residuals(xl, bad, used)
    assert np.flatnonzero(flags.mask).tolist() == [9]


def test_degenerate_input_flags_nothing():
    flags = flag_large_residuals(np.zeros((14, 2)), np.zeros((14, 2)))
    assert not flags.checked and not flags.mask.any() and flags.reason
    assert not flag_large_residuals(np.zeros((14, 2)), np.zeros((13, 2))).checked


def test_student_t_quantiles_match_published_tables():
    # Standard t-table values (two-sided 5 % and 1 %).
    assert student_t_quantile(0.975, 1) == pytest.approx(12.706, abs=1e-3)
    assert student_t_quantile(0.975, 5) == pytest.approx(2.571, abs=1e-3)
    assert student_t_quantile(0.995, 10) == pytest.approx(3.169, abs=1e-3)
    assert student_t_quantile(0.995, 30) == pytest.approx(2.750, abs=1e-3)
    assert student_t_cdf(0.0, 4) == pytest.approx(0.5)
    assert student_t_cdf(-2.571, 5) == pytest.approx(0.025, abs=1e-4)
    import scipy.stats as scipy_stats  # a declared test dependency: a broken install fails, not skips
    for dof in (2, 3, 7, 12):
        for p in (0.9, 0.999, 0.99995):
            assert student_t_quantile(p, dof) == pytest.approx(scipy_stats.t.ppf(p, dof), rel=1e-9)
