"""The ranking of suggested points (issue 10): the first suggestions are those that most strengthen the solution.

Seeded synthetic scenes without images (tests/render_scene.py cameras): the candidates are true projections of
known ground points plus measurement noise, so a suggestion can be "measured" and the pair re-solved, and its
height above the ground plane is known.

- the top k narrow the 95 % band over the image more than k random candidates do (re-solved, not predicted);
- on a near-planar configuration the top ones lie off the plane and say so ("lifts");
- with the measured points in one half of the image the first ones fill the other half ("empty");
- while G3 lies nearly in the plane G0G1G2, the first ones would pass the G3 test in its place, and do;
- the head of the ranking takes the candidates near their current line first (the reliability guard).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from apdesk.core import critical, optimal
from apdesk.core.stereo import solve_stereo
from apdesk.matching.suggest import REASONS, Suggestion, rank_candidates
from apdesk.project.model import Point

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402

SIZE = (800, 600)
CAM_L, CAM_R = rs.stereo_cameras("oblique", size=SIZE)
NOISE_PX = 0.3


def _visible(X: np.ndarray, margin: float = 15.0) -> np.ndarray:
    keep = np.ones(len(X), bool)
    for cam in (CAM_L, CAM_R):
        p = cam.project(X)
        keep &= (p[:, 0] > margin) & (p[:, 0] < SIZE[0] - 1 - margin) & (p[:, 1] > margin) & (
            p[:, 1] < SIZE[1] - 1 - margin)
    return X[keep]


def _ground(rng, n: int, relief: float) -> np.ndarray:
    """Ground points over the plane Z = 0, heights uniform in ±relief (m; the cameras fly ~100 m up)."""
    return _visible(np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-40, 40, n), rng.uniform(-relief, relief, n)]))


def _observe(rng, X):
    return (CAM_L.project(X) + rng.normal(0, NOISE_PX, (len(X), 2)),
            CAM_R.project(X) + rng.normal(0, NOISE_PX, (len(X), 2)))


def _measured(rng, X, basic_order: bool = True) -> list[Point]:
    if basic_order:
        X = X[rs.operator_basic_order(X)]
    xl, xr = _observe(rng, X)
    roles = ["G0", "G1", "G2", "G3"] + [None] * (len(X) - 4)
    return [Point(f"p{i}", r, tuple(a), tuple(b)) for i, (r, a, b) in enumerate(zip(roles, xl, xr))]


def _solve(points):
    return solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                        [p.right for p in points], allow_coplanar_basis=True)


def _mean_band_px(solution, sigma0_px: float, xl, xr) -> float:
    """Mean line part of the 95 % band's half-width at held-out true pairs, at a fixed σ₀ (the geometry's effect)."""
    est = solution.estimate
    _d, _s, g = optimal.pair_distance_sigma(solution.F, est.covariance, est.sigma0_px, xl, xr)
    var = np.einsum("pi,ij,pj->p", g, est.covariance, g) * (sigma0_px / est.sigma0_px) ** 2
    return float(np.mean(optimal.BAND_LEVEL_Z * np.sqrt(var)))


def _with(points, cl, cr, picks):
    return points + [Point(f"c{k}", None, tuple(cl[k]), tuple(cr[k])) for k in picks]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_top_k_narrow_the_band_more_than_k_random_candidates(seed):
    rng = np.random.default_rng(seed)
    points = _measured(rng, _ground(rng, 60, 10.0)[:12])
    sol = _solve(points)
    assert sol and sol.estimate.covariance is not None
    X = _ground(rng, 600, 10.0)
    cl, cr = _observe(rng, X)
    held = _ground(rng, 400, 10.0)
    hl, hr = CAM_L.project(held), CAM_R.project(held)
    ranking = rank_candidates(cl, cr, np.ones(len(cl)), points, sol, SIZE, 30)
    assert len(ranking.order) == 30 and len(set(ranking.order)) == 30
    gains = [r.gain for r in ranking.ranks]
    assert all(0 < g < 1 for g in gains) and all("narrows" in r.reasons for r in ranking.ranks)
    k, sigma0 = 5, sol.estimate.sigma0_px
    before = _mean_band_px(sol, sigma0, hl, hr)
    top = _mean_band_px(_solve(_with(points, cl, cr, ranking.order[:k])), sigma0, hl, hr)
    random = [_mean_band_px(_solve(_with(points, cl, cr, rng.choice(len(cl), k, replace=False))), sigma0, hl, hr)
              for _ in range(20)]
    assert top < before
    assert top < min(random), (top, sorted(random)[:3])  # better than every one of 20 random draws
    # and the predicted narrowing is the re-solved one, to first order
    predicted = 1 - np.prod([1 - g for g in gains[:k]])  # each a share of what the ones before it left
    achieved = 1 - (top / before) ** 2  # variance
    assert achieved == pytest.approx(predicted, abs=0.25)


@pytest.mark.parametrize("seed", [1, 5, 6, 7])
def test_on_a_near_planar_configuration_the_first_suggestions_lift_it(seed):
    """G3 on a hill, the other eleven within ±1 m of the plane: the diagnosis says coplanar; the first
    suggestion lies far off the plane (the candidates span ±10 m), removes most of F's weak variance and says so."""
    rng = np.random.default_rng(seed)
    X = _ground(rng, 60, 1.0)[:12]
    X = X[rs.operator_basic_order(X)]
    X[3, 2] = 10.0  # G3 well off its plane: the G3 warning is not what is weak here
    points = _measured(rng, X, basic_order=False)
    sol = _solve(points)
    assert sol and sol.diagnosis.codes == ["coplanar_points"]  # and nothing about G3
    Xc = _ground(rng, 600, 10.0)
    cl, cr = _observe(rng, Xc)
    ranking = rank_candidates(cl, cr, np.ones(len(cl)), points, sol, SIZE, 10)
    first = ranking.order[0]
    assert abs(Xc[first, 2]) > 6.0  # (four in ten candidates are)
    assert ranking.ranks[0].reasons[0] == "lifts" and ranking.ranks[0].lift > 0.5
    assert "one plane" in ranking.weakness
    # the lift is real: measured, it narrows the band more than the best in-plane candidate would
    in_plane = [k for k in ranking.order if abs(Xc[k, 2]) < 1.0]
    held = _ground(rng, 400, 10.0)
    hl, hr = CAM_L.project(held), CAM_R.project(held)
    s0 = sol.estimate.sigma0_px
    lifted = _mean_band_px(_solve(_with(points, cl, cr, [first])), s0, hl, hr)
    assert lifted < 0.8 * _mean_band_px(sol, s0, hl, hr)
    if in_plane:
        assert lifted < _mean_band_px(_solve(_with(points, cl, cr, in_plane[:1])), s0, hl, hr)
    # a general configuration carries no "lifts"
    general = _measured(rng, _ground(rng, 60, 10.0)[:12])
    g_sol = _solve(general)
    if not g_sol.diagnosis.codes:
        assert not any("lifts" in r.reasons for r in rank_candidates(cl, cr, np.ones(len(cl)), general, g_sol,
                                                                      SIZE, 10).ranks)


def test_a_refused_coplanar_configuration_gets_points_off_its_plane_first():
    """All twelve within ±0.2 m: the solve refuses (coplanar, no covariance); suggest then puts the candidates
    farthest off the measured points' plane first (parallax against their homography)."""
    rng = np.random.default_rng(1)
    points = _measured(rng, _ground(rng, 60, 0.2)[:12])
    sol = solve_stereo([p.id for p in points], [p.role for p in points], [p.left for p in points],
                       [p.right for p in points])
    assert not sol and "coplanar_points" in sol.diagnosis.codes
    Xc = _ground(rng, 600, 10.0)
    cl, cr = _observe(rng, Xc)
    ranking = rank_candidates(cl, cr, np.linspace(1, 0.8, len(cl)), points, sol, SIZE, 20)
    lifting = [r for r in ranking.ranks if "lifts" in r.reasons]
    assert len(lifting) == 5 and ranking.ranks[0].reasons[0] == "lifts"
    assert np.all(np.abs(Xc[ranking.order[:5], 2]) > 5.0)
    assert [r.plane_px for r in lifting] == sorted([r.plane_px for r in lifting], reverse=True)
    assert all(r.gain is None for r in ranking.ranks)


def test_with_the_points_in_one_half_the_first_suggestions_fill_the_other():
    """Eight seeded scenes, the twelve measured points all in the left half of the left image, the candidates
    split evenly: the top ten lie mostly in the empty half, and "empty" means a cell without measured points."""
    shares, early = [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        X = _ground(rng, 300, 10.0)
        points = _measured(rng, X[CAM_L.project(X)[:, 0] < SIZE[0] / 2][:12])
        sol = _solve(points)
        assert sol
        Xc = _ground(rng, 600, 10.0)
        cl, cr = _observe(rng, Xc)
        ranking = rank_candidates(cl, cr, np.ones(len(cl)), points, sol, SIZE, 10)
        in_empty_half = cl[ranking.order, 0] > SIZE[0] / 2
        assert 0.4 < np.mean(cl[:, 0] > SIZE[0] / 2) < 0.6
        shares.append(in_empty_half.mean())
        early.append(in_empty_half[:2].any() and any(r.empty_region for r in ranking.ranks[:2]))
        measured_cells = {(int(p.left[0] * 4 / SIZE[0]), int(p.left[1] * 4 / SIZE[1])) for p in points}
        for k, r in zip(ranking.order, ranking.ranks):
            if r.empty_region:
                assert (int(cl[k, 0] * 4 / SIZE[0]), int(cl[k, 1] * 4 / SIZE[1])) not in measured_cells
    assert np.mean(shares) >= 0.6 and min(shares) >= 0.5, shares
    assert sum(early) >= 7, early


def test_while_g3_is_nearly_in_the_basic_plane_the_first_suggestion_is_a_better_g3():
    rng = np.random.default_rng(3)
    X = _ground(rng, 60, 10.0)[:12]
    X = X[rs.operator_basic_order(X)]
    normal = np.cross(X[1] - X[0], X[2] - X[0])
    normal /= np.linalg.norm(normal)
    X[3] -= ((X[3] - X[0]) @ normal) * normal  # G3 into the plane G0G1G2 (the others keep their relief)
    points = _measured(rng, X, basic_order=False)
    sol = _solve(points)
    assert sol and sol.diagnosis.issue(critical.G3_IN_BASIC_PLANE)
    Xc = _ground(rng, 600, 10.0)
    cl, cr = _observe(rng, Xc)
    ranking = rank_candidates(cl, cr, np.ones(len(cl)), points, sol, SIZE, 10)
    assert "G3" in ranking.weakness
    first, why = ranking.order[0], ranking.ranks[0]
    assert why.reasons[0] == "g3" and why.g3_sigma >= critical.G3_WEAK_Z
    assert abs((Xc[first] - X[0]) @ normal) > 3.0  # truly off the plane (m)
    # made G3 (the old G3 a tie point), the warning is gone
    moved = [Point(p.id, None if p.role == "G3" else p.role, p.left, p.right) for p in points]
    moved.append(Point("new", "G3", tuple(cl[first]), tuple(cr[first])))
    assert not _solve(moved).diagnosis.issue(critical.G3_IN_BASIC_PLANE)


def test_the_reasons_read_as_words():
    s = Suggestion((1, 2), (3, 4), 0.9, 0.1, 1.0, 0.125, rank=1, reasons=("lifts", "empty", "narrows"), lift=0.83,
                   empty_region=True)
    assert s.reason == ("lifts the weak configuration (removes 83 % of the variance of F's weakest directions); "
                        "fills an empty region; narrows the band 12.5 %")
    g3 = Suggestion((1, 2), (3, 4), 0.9, None, None, None, rank=1, reasons=("g3",), g3_sigma=41.2)
    assert g3.reason.startswith("a better G3: 41 σ") and g3.to_json()["reasons"] == ["g3"]
    assert set(REASONS) == {"g3", "lifts", "empty", "narrows"}
    assert Suggestion((1, 2), (3, 4), 0.9, None, None, None).reason == ""


def test_the_head_takes_the_candidates_near_their_line_and_the_others_follow():
    """The reliability guard: while candidates within RELIABLE_SIGMA σ of their current line remain, the next
    pick is one of them (a high-leverage mismatch inside the band goes almost unattenuated into F); then the
    others follow, so nothing inside the band is lost from the list."""
    import apdesk.matching.suggest as suggest

    rng = np.random.default_rng(4)
    points = _measured(rng, _ground(rng, 60, 10.0)[:12])
    sol = _solve(points)
    est = sol.estimate
    cl, cr = _observe(rng, _ground(rng, 200, 10.0))
    d, sigma, _ = optimal.pair_distance_sigma(sol.F, est.covariance, est.sigma0_px, cl, cr)
    inside = np.abs(d) <= optimal.band_quantile(est.dof) * sigma
    cl, cr, z = cl[inside], cr[inside], (np.abs(d) / sigma)[inside]
    near = int(np.sum(z <= suggest.RELIABLE_SIGMA))
    assert 0 < near < len(cl)
    ranking = rank_candidates(cl, cr, np.ones(len(cl)), points, sol, SIZE, len(cl))
    assert sorted(ranking.order) == list(range(len(cl)))
    ranked_z = np.array([r.off_line_sigma for r in ranking.ranks])
    assert ranked_z == pytest.approx(z[ranking.order])
    assert np.all(ranked_z[:near] <= suggest.RELIABLE_SIGMA) and np.all(ranked_z[near:] > suggest.RELIABLE_SIGMA)
