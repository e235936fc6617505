"""The mis-click check's family-wise false-alarm rate is its nominal α, and a real mis-click is still caught.

Seeded Gaussian scenes (the oblique pair of ``test_optimal.scene`` over raised terrain): every measurement is
the true projection plus N(0, σ²) noise in each coordinate, nothing else. Under that null hypothesis the check
(``flag_large_residuals``, the largest externally studentised residual against the two-sided Šidák limit of
Student's t over the m used points) must flag a point in a fraction α of the scenes: the count of scenes with any
flag is Binomial(trials, α), and the test accepts it within 3.3 standard deviations (two-sided 0.1 %) of α·trials.
The floor in pixels is switched off here (it only ever removes flags), so what is measured is the statistics.
The solve's own path is followed: the optimal estimate first, the check reusing it (``fit``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from apdesk.core import optimal
from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, flag_large_residuals, misclick_limit
from apdesk.core.student_t import student_t_quantile
from test_optimal import noisy, scene


def _flags(xl, xr, alpha, floor_px=0.0):
    est = optimal.refine_fundamental(xl, xr)
    assert est and est.converged
    return flag_large_residuals(xl, xr, estimator="optimal", start=est.F, fit=est, false_alarm=alpha,
                                floor_px=floor_px)


def _within_binomial(count: int, trials: int, alpha: float, z: float = 3.3) -> bool:
    mean = alpha * trials
    return abs(count - mean) <= z * math.sqrt(trials * alpha * (1.0 - alpha))


@pytest.mark.parametrize("n, alpha, trials, sigma", [
    (12, 0.05, 600, 0.5), (50, 0.05, 600, 0.3), (200, 0.05, 300, 1.0),
    pytest.param(50, FALSE_ALARM_PROBABILITY, 1500, 0.5, marks=pytest.mark.slow)])
def test_the_family_wise_false_alarm_rate_is_the_nominal_alpha(n, alpha, trials, sigma):
    rng = np.random.default_rng(4000 + n + int(1000 * alpha))
    alarms = 0
    for _ in range(trials):
        xl, xr, _F = scene(rng, n, relief=30.0)
        flags = _flags(noisy(rng, xl, sigma), noisy(rng, xr, sigma), alpha)
        assert flags.checked
        alarms += bool(flags.mask.any())
    assert _within_binomial(alarms, trials, alpha), (alarms, trials, alpha)


def test_the_limit_is_the_sidak_quantile_of_student_t():
    for m, params in ((12, 7), (50, 7), (2000, 8)):
        per_point = 1.0 - (1.0 - FALSE_ALARM_PROBABILITY) ** (1.0 / m)
        expected = student_t_quantile(1.0 - per_point / 2.0, m - params - 1)
        assert misclick_limit(m, m - params - 1) == pytest.approx(expected, rel=1e-9)  # the quantile's own 1e-12
        # Šidák is a hair below Bonferroni's α/m (the rate is α for independent residuals, not at most α)
        assert expected < student_t_quantile(1.0 - FALSE_ALARM_PROBABILITY / (2.0 * m), m - params - 1)


def test_a_planted_five_pixel_misclick_is_still_caught():
    rng = np.random.default_rng(77)
    caught = others = 0
    trials = 60
    for _ in range(trials):
        xl, xr, F = scene(rng, 50, relief=30.0)
        xl, xr = noisy(rng, xl, 0.5), noisy(rng, xr, 0.5)
        k = int(rng.integers(4, 50))
        line = F.T @ np.array([*xl[k], 1.0])  # the epipolar line of xl[k] in the right image
        xr[k] += 5.0 * line[:2] / np.hypot(line[0], line[1])  # 5 px across it
        flags = _flags(xl, xr, FALSE_ALARM_PROBABILITY, floor_px=1.0)  # the default floor, as the window runs it
        caught += bool(flags.mask[k])
        others += int(flags.mask.sum() - flags.mask[k])
    assert caught >= 0.95 * trials
    assert others <= 2
