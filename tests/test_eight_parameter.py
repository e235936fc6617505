"""8-parameter transformation and the exterior-orientation approximation (EIGHT-PARAMETER-NOTES.md).

Simulated frame cameras: f = 152 mm, 230 mm format, 1500 m above the plane Z = 250 m.
"""

import math

import numpy as np
import pytest

from apdesk.core.eight_parameter import (
    approximate_orientation,
    coefficients_from_matrix,
    exterior_orientation_from_fit,
    fit_eight_parameters,
    matrix_from_coefficients,
    translation,
)
from apdesk.core.resection import project_collinearity, simulate_photograph
from apdesk.core.rotations import (
    opk_from_rotation,
    rotation_from_opk,
    rotation_x,
    rotation_y,
    rotation_z,
    tilt_from_rotation,
)

F = 152.0


def _random_camera(rng, tilt_range=(0.5, 60.0)):
    return (math.radians(rng.uniform(*tilt_range)), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi))


# ---- rotations -------------------------------------------------------------------------

def test_rotation_convention_is_passive_and_object_to_image():
    # R1(w) rotates the axes: a point on +y seen from axes turned by +w about x has z = -sin w
    w = 0.3
    assert np.allclose(rotation_x(w) @ [0, 1, 0], [0, math.cos(w), -math.sin(w)])
    assert np.allclose(rotation_y(w) @ [1, 0, 0], [math.cos(w), 0, math.sin(w)])
    assert np.allclose(rotation_z(w) @ [1, 0, 0], [math.cos(w), -math.sin(w), 0])
    # the note's legible entries of [39]: first column and third row of R3(k) R2(p) R1(w)
    o, p, k = 0.2, -0.4, 2.5
    M = rotation_from_opk(o, p, k)
    assert np.allclose(M[:, 0], [math.cos(p) * math.cos(k), -math.cos(p) * math.sin(k), math.sin(p)])
    assert np.allclose(M[2], [math.sin(p), -math.sin(o) * math.cos(p), math.cos(o) * math.cos(p)])


@pytest.mark.parametrize("omega", [-170, -100, -30, 0, 45, 120, 179])
@pytest.mark.parametrize("kappa", [-179, -95, -10, 60, 100, 178])
def test_opk_round_trip_every_quadrant(omega, kappa):
    for phi in (-80, -20, 0, 35, 85):
        angles = np.radians([omega, phi, kappa])
        back = opk_from_rotation(rotation_from_opk(*angles))
        assert np.allclose(rotation_from_opk(*back), rotation_from_opk(*angles), rtol=0, atol=1e-13)
        assert np.allclose(back, angles, rtol=0, atol=1e-12)


@pytest.mark.parametrize("phi", [90.0, -90.0])
def test_opk_gimbal_lock_keeps_the_matrix(phi):
    M = rotation_from_opk(0.4, math.radians(phi), 1.1)
    omega, phi_back, kappa = opk_from_rotation(M)
    assert omega == 0.0 and abs(abs(phi_back) - math.pi / 2) < 1e-12
    assert np.allclose(rotation_from_opk(omega, phi_back, kappa), M, rtol=0, atol=1e-12)


# ---- the fit ---------------------------------------------------------------------------

def test_fit_reproduces_a_known_map_and_agrees_with_opencv():
    import cv2  # a dependency (pyproject.toml): fail, never skip
    rng = np.random.default_rng(11)
    sim = simulate_photograph(rng, *_random_camera(rng), n_points=9)
    fit = fit_eight_parameters(sim["image"], sim["object"][:, :2])
    assert fit
    assert fit.rms_plane < 1e-8 and fit.rms_image < 1e-11
    H_cv, _ = cv2.findHomography(sim["image"], sim["object"][:, :2], 0)
    H_cv = H_cv / H_cv[2, 2]
    mine = matrix_from_coefficients(fit.coefficients)  # 1-first
    assert np.allclose(mine[[1, 2, 0]][:, [1, 2, 0]], H_cv, rtol=1e-6, atol=1e-9)


def test_fit_residuals_are_observed_minus_transformed():
    rng = np.random.default_rng(12)
    sim = simulate_photograph(rng, math.radians(25), 0.5, -1.0, n_points=10, noise_mm=0.015)
    fit = fit_eight_parameters(sim["image"], sim["object"][:, :2])
    assert fit and fit.residuals_plane.shape == (10, 2) and fit.residuals_image.shape == (10, 2)
    M = matrix_from_coefficients(fit.coefficients)
    h = np.column_stack([np.ones(10), sim["image"]]) @ M.T
    assert np.allclose(sim["object"][:, :2] - h[:, 1:] / h[:, :1], fit.residuals_plane, rtol=0, atol=1e-9)
    # 15 µm image noise at scale 1:10000 -> decimetres on the ground, a few µm back in the image
    assert 0.02 < fit.rms_plane < 1.0
    assert 0.002 < fit.rms_image < 0.03


@pytest.mark.parametrize(
    "image, plane, code",
    [
        (np.zeros((3, 2)), np.zeros((3, 2)), "too_few_points"),
        (np.array([[0, 0], [1, 1], [2, 2], [3, 3.0]]), np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), "collinear_points"),
        (np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), np.array([[0, 0], [2, 0], [4, 0], [6, 0.0]]), "collinear_points"),
        (np.array([[0, 0], [1, 0], [0, np.nan], [1, 1.0]]), np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), "bad_input"),
    ],
)
def test_fit_failures_say_why(image, plane, code):
    fit = fit_eight_parameters(image, plane)
    assert not fit and fit.error_code == code and fit.error_message


def test_three_collinear_of_four_is_degenerate():
    img = np.array([[0, 0], [1, 0], [2, 0], [0, 1.0]])
    fit = fit_eight_parameters(img, np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]))
    assert not fit and fit.error_code in ("degenerate_configuration", "point_at_infinity")


# ---- the exterior orientation ----------------------------------------------------------

def test_noise_free_recovery_to_1e6_over_random_cameras():
    rng = np.random.default_rng(2026)
    for _ in range(150):
        sim = simulate_photograph(rng, *_random_camera(rng), n_points=int(rng.integers(4, 13)))
        fit, ap = approximate_orientation(sim["image"], sim["object"], F)
        assert ap, ap.error_message
        assert np.abs(ap.M - sim["M"]).max() < 1e-9
        assert np.abs(ap.parameters[3:] - sim["truth"][3:]).max() < 1e-6
        assert abs(ap.tilt - tilt_from_rotation(sim["M"])) < 1e-9
        # angles themselves (not only M), every quadrant of kappa and omega
        d = np.angle(np.exp(1j * (ap.parameters[:3] - sim["truth"][:3])))
        assert np.abs(d).max() < 1e-9


def test_recovered_m_is_object_to_image_not_its_transpose():
    rng = np.random.default_rng(5)
    sim = simulate_photograph(rng, math.radians(30), 1.0, 2.0, n_points=8)
    _, ap = approximate_orientation(sim["image"], sim["object"], F)
    assert np.allclose(ap.M, sim["M"], rtol=0, atol=1e-10)
    assert not np.allclose(ap.M, sim["M"].T, rtol=0, atol=1e-3)
    # and it reprojects with x = -f m1.(X - XL) / m3.(X - XL)
    assert np.allclose(project_collinearity(sim["object"], ap.parameters, F), sim["image"], rtol=0, atol=1e-9)


def test_physical_parameters_reproduce_the_coefficients_by_the_corrected_forward_formulas():
    rng = np.random.default_rng(7)
    for _ in range(20):
        sim = simulate_photograph(rng, *_random_camera(rng), n_points=8)
        fit, ap = approximate_orientation(sim["image"], sim["object"], F)
        p = ap.physical
        a, ap_, d, e, dp, ep, hp = p["alpha"], p["alpha_p"], p["d"], p["e"], p["d_p"], p["e_p"], p["h_p"]
        g = p["f_p"] - dp
        forward = np.array([
            d + hp * (dp * math.cos(a) + ep * math.sin(a)) / g,
            (hp * math.cos(ap_ + a) - d * math.cos(ap_)) / g,
            (hp * math.sin(ap_ + a) - d * math.sin(ap_)) / g,
            e + hp * (-dp * math.sin(a) + ep * math.cos(a)) / g,
            (-hp * math.sin(ap_ + a) - e * math.cos(ap_)) / g,  # [21] with the corrected sign
            (hp * math.cos(ap_ + a) - e * math.sin(ap_)) / g,
            -math.cos(ap_) / g,
            -math.sin(ap_) / g,
        ])
        centred = translation(-fit.plane_centroid) @ fit.M_star @ translation(fit.image_centroid)
        assert np.allclose(forward, coefficients_from_matrix(centred), rtol=1e-9, atol=1e-9)
        # f = f' sin t  and  h = h' sin t  (note [5])
        assert math.isclose(F, p["f_p"] * math.sin(ap.tilt), rel_tol=1e-10)
        assert math.isclose(p["h"], p["h_p"] * math.sin(ap.tilt), rel_tol=1e-10)


@pytest.mark.parametrize("kappa_deg", [-150.0, -45.0, 0.0, 30.0, 120.0, 180.0])
def test_vertical_photograph_uses_the_principal_point_branch(kappa_deg):
    rng = np.random.default_rng(int(kappa_deg) + 500)
    sim = simulate_photograph(rng, 0.0, math.radians(kappa_deg), 0.0, n_points=6)
    fit, ap = approximate_orientation(sim["image"], sim["object"], F)
    assert ap and ap.vertical and ap.tilt == 0.0
    assert np.allclose(ap.M, sim["M"], rtol=0, atol=1e-10)
    assert np.abs(ap.parameters[3:] - sim["truth"][3:]).max() < 1e-6


def test_near_vertical_with_noise_is_anchored_on_the_principal_point():
    rng = np.random.default_rng(9)
    errors = []
    for _ in range(40):
        sim = simulate_photograph(rng, math.radians(rng.uniform(0.0, 2.0)), rng.uniform(-3, 3), rng.uniform(-3, 3),
                                  n_points=12, noise_mm=0.01)
        _, ap = approximate_orientation(sim["image"], sim["object"], F)
        assert ap and ap.anchored
        errors.append(np.hypot(*(ap.parameters[3:5] - sim["truth"][3:5])))
    # the PP-free position is off by metres to kilometres here (notes, section 5); anchored: decimetres
    assert np.median(errors) < 1.0


def test_two_fold_ambiguity_is_resolved_by_the_principal_point():
    # a steep camera (t = 95-110 deg, f = 60 mm) where the obtuse root is the true one
    rng = np.random.default_rng(31)
    for tilt_deg in (97.0, 105.0):
        sim = simulate_photograph(rng, math.radians(tilt_deg), 0.3, 0.9, n_points=10, focal=60.0, height=300.0)
        _, ap = approximate_orientation(sim["image"], sim["object"], 60.0)
        assert ap, ap.error_message
        assert abs(math.degrees(ap.tilt) - tilt_deg) < 1e-7
        assert np.allclose(ap.M, sim["M"], rtol=0, atol=1e-9)
        assert np.linalg.norm(ap.implied_principal_point) < 1e-6
    # the other root (180 deg - t) reproduces the image exactly, with its own principal point far off the format
    sim = simulate_photograph(rng, math.radians(25.0), 0.3, 0.9, n_points=8)
    fit, ap = approximate_orientation(sim["image"], sim["object"], F)
    p = ap.physical
    t2 = math.pi - ap.tilt
    s_ = F * math.tan(t2 / 2.0) - p["d_p"]  # notes, step 10
    pp2 = fit.image_centroid + [
        math.cos(p["alpha_p"]) * s_ + math.sin(p["alpha_p"]) * p["e_p"],
        math.sin(p["alpha_p"]) * s_ - math.cos(p["alpha_p"]) * p["e_p"],
    ]
    assert np.linalg.norm(pp2) > 230.0
    other = exterior_orientation_from_fit(fit, F, 250.0, principal_point=tuple(pp2))
    assert other and abs(other.tilt - t2) < 1e-12
    assert np.allclose(project_collinearity(sim["object"], other.parameters, F, tuple(pp2)), sim["image"], rtol=0, atol=1e-8)
    assert not np.allclose(other.M, sim["M"], rtol=0, atol=1e-2)


def test_focal_inconsistent_with_the_data_fails_cleanly():
    rng = np.random.default_rng(4)
    sim = simulate_photograph(rng, math.radians(40), 0.2, 0.3, n_points=8)
    fit, ap = approximate_orientation(sim["image"], sim["object"], 600.0)  # f' = 152/sin 40 = 236 < 600
    assert fit and not ap and ap.error_code == "focal_inconsistent" and "f'" in ap.error_message


def test_mirrored_film_coordinates_are_flagged():
    rng = np.random.default_rng(8)
    sim = simulate_photograph(rng, math.radians(20), 0.2, 0.3, n_points=8)
    mirrored = sim["image"] * [1.0, -1.0]  # pixel-like y down
    _, ap = approximate_orientation(mirrored, sim["object"], F)
    assert not ap and ap.error_code == "mirrored_image"


def test_control_not_on_one_plane_and_bad_focal():
    rng = np.random.default_rng(8)
    sim = simulate_photograph(rng, math.radians(20), 0.2, 0.3, n_points=8, relief=50.0)
    fit, ap = approximate_orientation(sim["image"], sim["object"], F)
    assert not fit and not ap and ap.error_code == "not_planar"
    sim = simulate_photograph(rng, math.radians(20), 0.2, 0.3, n_points=8)
    fit, ap = approximate_orientation(sim["image"], sim["object"], -1.0)
    assert fit and not ap and ap.error_code == "bad_focal"


def test_gross_control_errors_fail_cleanly_or_give_finite_values():
    rng = np.random.default_rng(61)
    codes = set()
    for _ in range(40):
        sim = simulate_photograph(rng, *_random_camera(rng), n_points=5)
        obj = sim["object"].copy()
        obj[int(rng.integers(5)), :2] += rng.uniform(-5000, 5000, 2)  # one blunder of kilometres
        fit, ap = approximate_orientation(sim["image"], obj, F)
        if ap:
            assert np.all(np.isfinite(ap.parameters)) and np.all(np.isfinite(ap.M))
        else:
            assert ap.error_message
            codes.add(ap.error_code)
    assert codes <= {"mirrored_image", "points_beyond_horizon", "focal_inconsistent", "point_at_infinity"}
    assert codes  # some blunders are caught by the geometry itself


@pytest.mark.parametrize("tilt_deg", [88.5, 90.0, 90.01, 91.5])
def test_horizontal_camera_uses_the_principal_point_form_of_the_tilt(tilt_deg):
    # asin(f / f') loses half the digits at t = 90 deg and rounding may give f' < f by 1e-16
    rng = np.random.default_rng(int(tilt_deg * 100))
    sim = simulate_photograph(rng, math.radians(tilt_deg), 0.3, 0.9, n_points=10, focal=60.0, height=300.0)
    _, ap = approximate_orientation(sim["image"], sim["object"], 60.0)
    assert ap, ap.error_message
    assert abs(math.degrees(ap.tilt) - tilt_deg) < 1e-10
    assert np.abs(ap.parameters[3:] - sim["truth"][3:]).max() < 1e-8
