"""The epipoles' σ is what repeated measurement gives (Monte Carlo on the Merton demo), or not given at all.

The covariance of F (H&Z Result 5.10) holds at the minimum of the geometric error: the optimal estimate's
epipole σ matches the spread of re-solves from re-noised clicks; for the linear estimate it would have been
25× too small, so none is given (no σ, no band, ``F_covariance`` null).
"""

from __future__ import annotations

import numpy as np

from apdesk.core import optimal
from apdesk.core.stereo import solve_stereo
from apdesk.demo.resources import demo_project_path
from apdesk.io.project_file import load_project


def _demo():
    project = load_project(demo_project_path())
    points = [p for p in project.points if p.is_paired and not p.check]
    return ([p.id for p in points], [p.role for p in points], np.array([p.left for p in points]),
            np.array([p.right for p in points]))


def test_optimal_epipole_sigma_matches_monte_carlo_and_linear_gives_none():
    ids, roles, left, right = _demo()
    sol = solve_stereo(ids, roles, left, right, estimator="optimal")
    e, cov = sol.epipole_uncertainty("left")
    sigma = np.sqrt(np.diag(cov))
    rng = np.random.default_rng(11)
    s0 = sol.estimate.sigma0_px
    draws = []
    for _ in range(80):
        again = solve_stereo(ids, roles, left + rng.normal(0, s0, left.shape), right + rng.normal(0, s0, right.shape),
                             estimator="optimal")
        w = optimal._epipole_pixel(np.asarray(again.F), "left")
        draws.append(w[:2] / w[2])
    spread = np.std(draws, axis=0)
    assert np.all(np.abs(sigma / spread - 1.0) < 0.35), (sigma, spread)

    linear = solve_stereo(ids, roles, left, right, estimator="linear")
    assert linear.estimate.sigma0_px > 0 and linear.estimate.covariance is None
    assert linear.epipole_uncertainty("left") is None
    assert linear.epipolar_band(left[5], "left", (-0.5, 1023.5), (-0.5, 767.5)) is None
