"""The G3 configuration warning decided by significance against the estimated noise σ₀ (issue 10).

Before, "G3 lies nearly in the plane of G0, G1, G2" was a fixed 0.02 affine units: a G3 of the Merton
pair 0.016–0.026 off the plane got the warning for some sub-pixel draws of the clicks and not for others.
Now the parallax is tested against its own first-order spread (σ₀ with its dof, the covariance of F).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from apdesk.core import critical, optimal
from apdesk.core.stereo import solve_stereo
from apdesk.demo.resources import merton_project_path
from apdesk.io.project_file import load_project

sys.path.insert(0, str(Path(__file__).parent))
from test_coplanar_basis import basis_scene  # noqa: E402


@pytest.mark.parametrize("dof", [1, 4, 13, 40, 500])
def test_the_refusal_limit_is_the_f_quantile(dof):
    alpha = critical.G3_REFUSE_PROBABILITY
    expected = math.sqrt(2.0 * stats.f.ppf(1.0 - alpha, 2, dof))
    assert critical.g3_refuse_limit(dof) == pytest.approx(expected, rel=1e-9)
    assert critical.g3_refuse_limit(0) == math.inf


def test_the_parallax_covariance_matches_its_spread_over_noise_draws():
    """First-order Σ of G3's parallax (σ₀, covariance of F) against 300 seeded re-measurements of one scene."""
    ids, roles, xl0, xr0 = basis_scene(0, noise=0.0, g3_height=1.0)
    rng = np.random.default_rng(11)
    sigma = 0.5
    draws, predicted = [], []
    for _ in range(300):
        xl = xl0 + rng.normal(0, sigma, xl0.shape)
        xr = xr0 + rng.normal(0, sigma, xr0.shape)
        est = optimal.refine_fundamental(xl, xr)
        by_basic = optimal.fundamental_by_points(est, xl, xr, range(4))
        test = critical.g3_plane_test(est.F, est.covariance, est.sigma0_px, est.dof, xl[:4], xr[:4], by_basic)
        draws.append(test.parallax_px)
        predicted.append(test.covariance_px2 / est.sigma0_px ** 2 * sigma ** 2)  # at the true σ
    draws = np.array(draws)
    empirical = np.cov(draws.T)
    model = np.mean(predicted, axis=0)
    for k in range(2):
        assert math.sqrt(model[k, k]) == pytest.approx(math.sqrt(empirical[k, k]), rel=0.2)
    # and the Mahalanobis length about the mean is calibrated: ~95 % within the χ²₂ 95 % radius
    centred = draws - draws.mean(axis=0)
    d2 = np.einsum("ni,ij,nj->n", centred, np.linalg.inv(model), centred)
    assert 0.90 <= np.mean(d2 <= stats.chi2.ppf(0.95, 2)) <= 0.99


def test_coplanar_g3_is_not_significant_and_a_raised_one_is():
    for seed in range(10):
        ids, roles, xl, xr = basis_scene(seed, noise=0.5)
        est = optimal.refine_fundamental(xl, xr)
        flat = critical.g3_plane_test(est.F, est.covariance, est.sigma0_px, est.dof, xl[:4], xr[:4])
        assert not flat.significant, (seed, flat.statistic, flat.limit)
        ids, roles, xl, xr = basis_scene(seed, noise=0.5, g3_height=5.0)
        est = optimal.refine_fundamental(xl, xr)
        raised = critical.g3_plane_test(est.F, est.covariance, est.sigma0_px, est.dof, xl[:4], xr[:4])
        assert raised.significant and raised.statistic >= critical.G3_WEAK_Z, (seed, raised.statistic)


def test_a_g3_one_metre_off_the_plane_is_a_warning_that_states_its_sigma():
    sol = solve_stereo(*basis_scene(0, noise=0.3, g3_height=1.0))
    assert sol, sol.error_message
    finding = sol.diagnosis.issue("g3_in_basic_plane")
    assert finding.severity == "weak" and finding.figure < critical.G3_WEAK_Z
    assert "σ₀" in finding.message and f"{finding.figure:.3g} σ" in finding.message


def _merton_with_g3(g3_id: str):
    project = load_project(merton_project_path())
    points = [p for p in project.points if p.is_paired]
    basic = {p.role: p for p in points if p.role in ("G0", "G1", "G2")}
    others = [p for p in points if not p.role and p.id != g3_id]
    seq = [basic["G0"], basic["G1"], basic["G2"], next(p for p in points if p.id == g3_id)] + others
    return ([p.id for p in seq], ["G0", "G1", "G2", "G3"] + [None] * len(others),
            np.array([p.left for p in seq]), np.array([p.right for p in seq]))


@pytest.mark.parametrize("g3_id", ["M229", "M52"])
@pytest.mark.parametrize("click_sigma", [0.3, 0.5])
def test_a_merton_g3_near_the_old_fixed_limit_keeps_its_verdict_over_click_noise(g3_id, click_sigma):
    """A Merton G3 0.022–0.026 affine units off the plane: the fixed 0.02 limit turns the warning on and off
    with sub-pixel click noise; the significance verdict is the same for every draw."""
    ids, roles, xl, xr = _merton_with_g3(g3_id)
    rng = np.random.default_rng(7)
    old_rule, verdicts = [], []
    for _ in range(20):
        sol = solve_stereo(ids, roles, xl + rng.normal(0, click_sigma, xl.shape),
                           xr + rng.normal(0, click_sigma, xr.shape))
        assert sol, sol.error_message
        transfer = critical.g3_plane_transfer(sol.Z, sol.u_left[3], sol.u_right[3])
        old_rule.append(float(np.hypot(*transfer)) < 0.02)
        finding = sol.diagnosis.issue("g3_in_basic_plane")
        verdicts.append(None if finding is None else finding.severity)
    assert 0 < sum(old_rule) < 20  # the fixed limit flips between draws of the same clicks
    assert len(set(verdicts)) == 1, verdicts


def test_the_merton_demo_and_the_paper_example_keep_their_verdicts():
    project = load_project(merton_project_path())
    points = [p for p in project.points if p.is_paired]
    sol = solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                       [p.right for p in points], exclude=[p.id for p in points if p.check])
    assert sol and sol.diagnosis.issue("g3_in_basic_plane") is None
    from apdesk.demo.build_demo import paper_points  # exact data: the geometric rule, no σ₀ to test against
    points = paper_points()
    sol = solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                       [p.right for p in points])
    assert sol and sol.diagnosis.issue("g3_in_basic_plane") is None
