"""Collinearity resection from the 8-parameter approximation: seeded synthetic frame cameras."""

import math

import numpy as np
import pytest

from apdesk.core.eight_parameter import approximate_orientation
from apdesk.core.resection import (
    orient_photograph,
    project_collinearity,
    resect,
    scheimpflug_line_on_plane,
    simulate_photograph,
)
from apdesk.core.rotations import rotation_from_opk

F = 152.0


def _plane_mask(obj):
    return np.abs(obj[:, 2] - obj[0, 2]) < 1e-9


def _solve(sim):
    plane = _plane_mask(sim["object"])
    fit, ap = approximate_orientation(sim["image"][plane], sim["object"][plane], F)
    assert ap, ap.error_message
    return ap, resect(sim["image"], sim["object"], F, ap.parameters)


def test_noise_free_terrain_recovery_to_1e6():
    rng = np.random.default_rng(100)
    for _ in range(40):
        sim = simulate_photograph(rng, math.radians(rng.uniform(0, 60)), rng.uniform(-math.pi, math.pi),
                                  rng.uniform(-math.pi, math.pi), n_points=10, relief=300.0, n_on_plane=5)
        ap, res = _solve(sim)
        assert res, res.error_message
        assert np.abs(res.M - sim["M"]).max() < 1e-9
        assert np.abs(res.parameters[3:] - sim["truth"][3:]).max() < 1e-6
        assert res.rms_image < 1e-9


@pytest.mark.parametrize("noise_um", [5.0, 20.0])
def test_approximation_lets_the_resection_converge_from_every_tilt_and_kappa(noise_um):
    """Seeded sweep: tilt 0-60 deg x kappa over all quadrants; the result is the optimum
    (the same minimum as a resection started at the truth)."""
    rng = np.random.default_rng(int(noise_um))
    for tilt_deg in range(0, 61, 6):
        for kappa_deg in range(-180, 180, 45):
            sim = simulate_photograph(rng, math.radians(tilt_deg), math.radians(kappa_deg), rng.uniform(-math.pi, math.pi),
                                      n_points=12, relief=200.0, n_on_plane=6, noise_mm=noise_um / 1000.0)
            ap, res = _solve(sim)
            assert res, f"tilt {tilt_deg} kappa {kappa_deg}: {res.error_message}"
            best = resect(sim["image"], sim["object"], F, sim["truth"])
            assert np.abs(res.M - best.M).max() < 1e-9, (tilt_deg, kappa_deg)
            assert np.abs(res.parameters[3:] - best.parameters[3:]).max() < 1e-6
            assert res.iterations <= 10
            # the answer is near the truth at the noise level: well within 10 sigma
            assert np.all(np.abs(res.parameters[3:] - sim["truth"][3:]) < 10 * res.sigma[3:] + 1e-9)


def test_sigma_matches_the_scatter_of_repeated_noisy_resections():
    rng = np.random.default_rng(77)
    base = simulate_photograph(rng, math.radians(15), 0.4, 1.2, n_points=10, relief=150.0)
    estimates, sigmas = [], []
    for _ in range(150):
        noisy = base["image_true"] + rng.normal(0, 0.01, base["image_true"].shape)
        res = resect(noisy, base["object"], F, base["truth"])
        assert res
        estimates.append(res.parameters)
        sigmas.append(res.sigma)
    scatter = np.std(estimates, axis=0)
    predicted = np.median(sigmas, axis=0)
    assert np.all(scatter / predicted > 0.7) and np.all(scatter / predicted < 1.4), scatter / predicted


def test_residuals_are_observed_minus_computed_and_rms_is_their_mean_length():
    rng = np.random.default_rng(3)
    sim = simulate_photograph(rng, math.radians(10), 0.1, 0.2, n_points=8, relief=100.0, noise_mm=0.01)
    _, res = _solve(sim)
    computed = project_collinearity(sim["object"], res.parameters, F)
    assert np.allclose(res.residuals, sim["image"] - computed, rtol=0, atol=1e-12)
    assert math.isclose(res.rms_image, math.sqrt(np.mean(np.sum(res.residuals**2, axis=1))), rel_tol=1e-9)
    assert math.isclose(res.sigma0, math.sqrt(np.sum(res.residuals**2) / (2 * 8 - 6)), rel_tol=1e-9)


def test_resection_agrees_with_opencv_solvepnp_iterative():
    import cv2  # a dependency (pyproject.toml): fail, never skip
    rng = np.random.default_rng(21)
    sim = simulate_photograph(rng, math.radians(35), 2.0, -2.5, n_points=12, relief=200.0, noise_mm=0.01)
    _, res = _solve(sim)
    flip = np.diag([1.0, -1.0, -1.0])  # image space (y up, z back) -> OpenCV camera (y down, z forward)
    K = np.array([[F, 0, 0], [0, F, 0], [0, 0, 1.0]])
    pts = (sim["image"] * [1.0, -1.0]).astype(np.float64)
    R0 = flip @ rotation_from_opk(*res.parameters[:3])
    ok, rvec, tvec = cv2.solvePnP(sim["object"], pts, K, None, cv2.Rodrigues(R0)[0], -R0 @ res.parameters[3:],
                                  useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    R = cv2.Rodrigues(rvec)[0]
    assert np.abs(flip @ R - res.M).max() < 1e-7
    assert np.abs(-R.T @ tvec.ravel() - res.parameters[3:]).max() < 1e-3


def test_resection_failures_return_a_reason():
    rng = np.random.default_rng(2)
    sim = simulate_photograph(rng, math.radians(10), 0.1, 0.2, n_points=8)
    res = resect(sim["image"][:3], sim["object"][:3], F, sim["truth"])
    assert not res and res.error_code == "too_few_points"
    behind = sim["truth"].copy()
    behind[5] = 0.0  # projection centre below the ground
    res = resect(sim["image"], sim["object"], F, behind)
    assert not res and res.error_code == "points_behind_camera"
    bad = sim["image"].copy()
    bad[0, 0] = np.inf
    res = resect(bad, sim["object"], F, sim["truth"])
    assert not res and res.error_code == "bad_input"
    # all control points on one line in space: the orientation is not determined
    line = np.column_stack([np.linspace(4000, 6000, 6), np.linspace(2000, 4000, 6), np.full(6, 250.0)])
    img = project_collinearity(line, sim["truth"], F)
    res = resect(img, line, F, sim["truth"] + [0.01, 0.01, 0.01, 5, 5, 5])
    assert not res and res.error_code in ("singular", "no_convergence")


def test_orient_photograph_uses_the_plane_points_for_the_approximation_and_all_points_for_the_resection():
    rng = np.random.default_rng(55)
    sim = simulate_photograph(rng, math.radians(22), 1.0, -0.5, n_points=10, relief=200.0, n_on_plane=5, noise_mm=0.005)
    sol = orient_photograph(sim["image"], sim["object"], F)
    assert sol and sol.plane.sum() == 5 and len(sol.resection.residuals) == 10
    assert np.abs(sol.resection.M - sim["M"]).max() < 1e-3
    assert sol.control_plane.horizontal and sol.control_plane.point[2] == 250.0
    marked = np.zeros(10, bool)
    marked[:3] = True  # three marked points span a plane but do not fix 8 parameters
    sol = orient_photograph(sim["image"], sim["object"], F, plane_marked=marked)
    assert not sol and sol.error_code == "too_few_points" and "3 marked" in sol.error_message
    assert orient_photograph(sim["image"], sim["object"], 0.0).error_code == "bad_focal"


def test_scheimpflug_line_is_where_the_plane_meets_the_lens_plane():
    rng = np.random.default_rng(56)
    sim = simulate_photograph(rng, math.radians(30), 0.7, 2.1, n_points=6)
    M, L = sim["M"], sim["truth"][3:]
    point, direction = scheimpflug_line_on_plane(M, L, 250.0)
    for t in (-500.0, 0.0, 800.0):
        X = np.r_[point + t * direction, 250.0]
        assert abs((M @ (X - L))[2]) < 1e-8 * np.linalg.norm(X - L)  # D3 = 0: imaged at infinity
    # parallel to the photograph's horizon direction: the plane's horizontal line perpendicular to the axis
    axis = M.T @ [0.0, 0.0, -1.0]
    assert abs(direction @ axis[:2]) < 1e-9
    assert scheimpflug_line_on_plane(np.eye(3), L, 250.0) is None  # vertical: S at infinity


def test_analytic_jacobian_matches_central_differences():
    from apdesk.core.resection import _design

    rng = np.random.default_rng(90)
    sim = simulate_photograph(rng, math.radians(40), 2.5, -1.0, n_points=7, relief=100.0)
    p = sim["truth"] + [0.01, -0.02, 0.03, 5.0, -4.0, 3.0]
    _, A, _ = _design(sim["object"], p, F, np.zeros(2))
    for j in range(6):
        h = np.zeros(6)
        h[j] = 1e-7 if j < 3 else 1e-4
        numeric = (_design(sim["object"], p + h, F, np.zeros(2))[0] - _design(sim["object"], p - h, F, np.zeros(2))[0]) / (2 * h[j])
        assert np.allclose(A[:, j], numeric, rtol=1e-6, atol=1e-9 * np.abs(A).max())
