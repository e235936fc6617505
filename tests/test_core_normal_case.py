"""Normal-case transformation (section 3) on seeded synthetic stereo pairs.

Properties tested: ``T'ᵀ Z_N T'' ∝ Z`` (3.3.3); no vertical parallax after the transformation
(3.2.3); both methods agree up to one plane projectivity (E32); the model from the normal
case is the true object up to a projectivity fixing G0..G3; all of it with epipoles at or near
infinity, unnormalised Z, centres at infinity; clear failures where no normal case exists.
"""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core import normal_case as nc

BASIC = np.array([[-0.8, -0.7, 0.1], [0.8, -0.6, 0.2], [-0.6, 0.8, 0.0], [0.1, 0.1, 0.9]])


def _rotation(rng, scale):
    a, b, c = rng.normal(0.0, scale, 3)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _camera(R, C, f=1000.0):
    K = np.array([[f, 0, 500], [0, f, 400], [0, 0, 1.0]])
    # looking down the -Z axis of the object
    flip = np.diag([1.0, -1.0, -1.0])
    return K @ R @ flip @ np.column_stack([np.eye(3), -C])


def _project(P, X):
    h = np.column_stack([X, np.ones(len(X))]) @ P.T
    return h[:, :2] / h[:, 2:]


def _image_affine(xy):
    """Affine coordinates w.r.t. the images of G0, G1, G2 (the first three points)."""
    A = np.column_stack([xy[1] - xy[0], xy[2] - xy[0]])
    return np.linalg.solve(A, (xy - xy[0]).T).T


def _object_affine(X):
    B = np.column_stack([BASIC[1] - BASIC[0], BASIC[2] - BASIC[0], BASIC[3] - BASIC[0]])
    return np.linalg.solve(B, (np.atleast_2d(X) - BASIC[0]).T).T


def _correlation(ul, ur):
    a = np.column_stack([np.ones(len(ul)), ul])
    b = np.column_stack([np.ones(len(ur)), ur])
    return np.linalg.svd(np.einsum("ni,nj->nij", a, b).reshape(len(a), 9))[2][-1].reshape(3, 3)


def scene(seed, n=14, rectified=False, base=(0.1, 1.0, 0.0), tilt=0.05, g1_along_base=False,
          noise_px=0.0):
    rng = np.random.default_rng(seed)
    X = np.vstack([BASIC + rng.normal(0, 0.02, (4, 3)), rng.uniform([-1, -1, -0.3], [1, 1, 1],
                                                                     (n - 4, 3))])
    Cl = np.array([-0.5, 0.0, 3.0]) + (0 if rectified else rng.normal(0, 0.1, 3))
    Cr = Cl + np.asarray(base) + (0 if rectified else rng.normal(0, 0.1, 3))
    if g1_along_base:  # the line G0G1 parallel to the base
        X[1] = X[0] + 1.6 * (Cr - Cl) / np.linalg.norm(Cr - Cl)
    Rl = np.eye(3) if rectified else _rotation(rng, tilt)
    Rr = np.eye(3) if rectified else _rotation(rng, tilt)
    Pl, Pr = _camera(Rl, Cl), _camera(Rr, Cr)
    xl, xr = _project(Pl, X), _project(Pr, X)
    if noise_px:
        xl = xl + rng.normal(0, noise_px, xl.shape)
        xr = xr + rng.normal(0, noise_px, xr.shape)
    B = np.column_stack([X[1] - X[0], X[2] - X[0], X[3] - X[0]])
    y = np.linalg.solve(B, (X - X[0]).T).T
    yc = np.linalg.solve(B, np.column_stack([Cl - X[0], Cr - X[0]])).T
    ul, ur = _image_affine(xl), _image_affine(xr)
    return {"ul": ul, "ur": ur, "y": y, "centre_left": yc[0], "centre_right": yc[1],
            "Z": _correlation(ul, ur)}


def _assert_normal(result, s, atol=1e-9):
    """The transformed pair has no vertical parallax and T'ᵀ Z_N T'' ∝ Z."""
    assert result, result.error_message
    uNl = nc.normal_case_coordinates(result.T_left, s["ul"])
    uNr = nc.normal_case_coordinates(result.T_right, s["ur"])
    zN = result.z_N
    np.testing.assert_allclose(uNl[:, 0] + zN * uNl[:, 1], uNr[:, 0] + zN * uNr[:, 1], rtol=0, atol=atol)
    M = result.T_left.T @ nc.normal_case_correlation(zN) @ result.T_right
    Z = s["Z"]
    scale = np.sum(M * Z) / np.sum(Z * Z)
    np.testing.assert_allclose(scale * Z, M, rtol=0, atol=atol * np.abs(M).max())
    # the basic points stay where they are
    np.testing.assert_allclose(uNl[:3], [[0, 0], [1, 0], [0, 1]], rtol=0, atol=1e-12)
    return uNl, uNr


@pytest.mark.parametrize("seed", range(6))
def test_direct_method_makes_epipolar_lines_parallel(seed):
    s = scene(seed)
    _assert_normal(nc.normal_case_direct(s["Z"]), s)


def _vertical_parallax_and_epipolar_rms(result, s):
    uNl = nc.normal_case_coordinates(result.T_left, s["ul"])
    uNr = nc.normal_case_coordinates(result.T_right, s["ur"])
    k = np.hypot(1.0, result.z_N)  # distance between the lines u1 + z_N u2 = c
    vp = ((uNl[:, 0] + result.z_N * uNl[:, 1]) - (uNr[:, 0] + result.z_N * uNr[:, 1])) / k
    a = np.column_stack([np.ones(len(s["ul"])), s["ul"]])
    b = np.column_stack([np.ones(len(s["ur"])), s["ur"]])
    lines = a @ s["Z"]
    d = np.abs(np.sum(lines * b, axis=1)) / np.hypot(lines[:, 1], lines[:, 2])
    return np.sqrt(np.mean(vp**2)), np.sqrt(np.mean(d**2))


@pytest.mark.parametrize("seed", range(4))
def test_direct_method_with_noisy_least_squares_Z(seed):
    # Z from 30 points with 0.5 px noise (LSQ, basic points not exact, det Z != 0): the
    # remaining vertical parallax stays of the order of the epipolar residual
    s = scene(seed, n=30, noise_px=0.5)
    r = nc.normal_case_direct(s["Z"])
    assert r and not r.warning and r.conditioning > nc.WEAK_CONDITIONING
    vp, epi = _vertical_parallax_and_epipolar_rms(r, s)
    assert vp < 4.0 * epi
    assert 1e-5 < r.residual < 0.05


def test_direct_method_warns_when_the_base_nearly_meets_G0G1():
    # base (1, 0.1, 0.05) nearly parallel to G0G1 = (1.6, 0.1, 0.1): weak normal case
    s = scene(0, n=30, base=(1.0, 0.1, 0.05), noise_px=0.5)
    r = nc.normal_case_direct(s["Z"])
    assert r and r.conditioning < nc.WEAK_CONDITIONING
    assert "G0G1" in r.warning and "across the base" in r.warning


@pytest.mark.parametrize("factor", [1.0, -1.0, 1e-6, -3.7e5])
def test_direct_method_is_independent_of_scale_and_sign_of_Z(factor):
    s = scene(11)
    ref = nc.normal_case_direct(s["Z"] / s["Z"][1, 0])
    r = nc.normal_case_direct(factor * s["Z"])
    assert r.z_N == pytest.approx(ref.z_N, rel=1e-10)
    np.testing.assert_allclose(r.T_left, ref.T_left, rtol=0, atol=1e-10)
    np.testing.assert_allclose(r.T_right, ref.T_right, rtol=0, atol=1e-10)
    assert r.tau_left[0] == 1.0


def test_direct_method_on_a_rectified_pair_with_epipoles_at_infinity():
    s = scene(3, rectified=True)
    U, _, Vt = np.linalg.svd(s["Z"])
    assert abs(U[0, -1]) < 1e-9 and abs(Vt[-1, 0]) < 1e-9  # both epipoles at infinity
    _assert_normal(nc.normal_case_direct(s["Z"]), s)


@pytest.mark.parametrize("eps", [1e-4, 1e-7, 1e-10])
def test_direct_method_with_epipoles_near_infinity(eps):
    s = scene(4, rectified=True, base=(0.1, 1.0, eps))
    _assert_normal(nc.normal_case_direct(s["Z"]), s)


def test_normal_case_correlation_is_its_own_normal_case():
    r = nc.normal_case_direct(nc.normal_case_correlation(0.37))
    assert r.z_N == pytest.approx(0.37, abs=1e-14)
    np.testing.assert_allclose(r.T_left, np.eye(3), rtol=0, atol=1e-14)
    np.testing.assert_allclose(r.T_right, np.eye(3), rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_direct_method_recovers_a_synthetic_decomposition(seed):
    # Z built from known (τ', τ'', z_N) with τ'1 = 1 by (3.3.3) gives them back exactly
    rng = np.random.default_rng(seed)
    tl = np.array([1.0, rng.uniform(0.7, 1.4)])
    tr = rng.uniform(0.7, 1.4, 2)
    zN = rng.uniform(-2, 2)
    Z = nc.normal_case_transform(tl).T @ nc.normal_case_correlation(zN) @ nc.normal_case_transform(tr)
    r = nc.normal_case_direct(rng.uniform(-5, 5) * Z)
    assert r.z_N == pytest.approx(zN, abs=1e-12)
    np.testing.assert_allclose(r.tau_left, tl, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.tau_right, tr, rtol=0, atol=1e-12)
    assert r.residual < 1e-13


def test_other_gauge_is_another_valid_normal_case():
    s = scene(5)
    r = nc.normal_case_direct(s["Z"], tau1_left=1.3)
    assert r.tau_left[0] == pytest.approx(1.3)
    _assert_normal(r, s)


@pytest.mark.parametrize("gauge", [None, 0.5, 2.0])
def test_singular_T_is_reported_in_every_gauge(gauge):
    # a Z whose decomposition has τ'2 = 0 (T' singular) has no regular normal case
    Tl = nc.normal_case_transform([1.0, 0.0])
    Tr = nc.normal_case_transform([0.9, 1.2])
    Z = Tl.T @ nc.normal_case_correlation(0.4) @ Tr
    r = nc.normal_case_direct(Z, tau1_left=gauge)
    assert not r and r.error_code == "no_normal_case" and "singular" in r.error_message
    assert r.T_left is None


def test_no_normal_case_when_the_base_meets_the_line_G0G1():
    # G1 on the parallel to the base through G0: the base meets G0G1 (at infinity), z10 = 0
    s = scene(6, g1_along_base=True)
    assert abs(s["Z"][1, 0]) < 1e-12 * np.abs(s["Z"]).max()
    r = nc.normal_case_direct(s["Z"])
    assert not r
    assert r.error_code == "no_normal_case"
    assert "G0G1" in r.error_message
    assert r.T_left is None and r.z_N is None


def test_bad_input_is_reported_not_raised():
    assert nc.normal_case_direct(np.zeros((3, 3))).error_code == "bad_input"
    assert nc.normal_case_direct(np.eye(3)[[1, 0, 2]], tau1_left=0.0).error_code == "bad_input"
    assert nc.normal_case_direct(np.full((3, 3), np.nan)).error_code == "bad_input"


def test_non_finite_input_gives_a_failed_result_not_nan():
    s = scene(2)
    bad = np.array([np.nan, 0.2, 3.0])
    r = nc.normal_case_by_orientation(bad, s["centre_right"], s["ul"][3], s["ur"][3])
    assert not r and r.error_code == "bad_input" and r.z_N is None
    r = nc.normal_case_by_orientation(s["centre_left"], s["centre_right"], [np.inf, 0.1],
                                      s["ur"][3])
    assert not r and r.error_code == "bad_input"
    m = nc.model_from_normal_case(0.2, [0.3, 0.1], [0.35, -0.2], [np.nan, 0.5, 3.5])
    assert not m and m.error_code == "bad_input"
    m = nc.model_from_normal_case(np.nan, [0.3, 0.1], [0.35, -0.2], [-1, 0.5, 3.5])
    assert not m and m.error_code == "bad_input"


def test_tau_from_fourth_point_maps_G3():
    u3, uN3 = np.array([0.31, 0.22]), np.array([0.28, 0.35])
    T = nc.normal_case_transform(nc.tau_from_fourth_point(u3, uN3))
    np.testing.assert_allclose(nc.normal_case_coordinates(T, u3)[0], uN3, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="restriction a"):
        nc.tau_from_fourth_point([0.0, 0.3], uN3)


def test_points_on_the_vanishing_line_are_named():
    T = nc.normal_case_transform([1.5, 0.5])
    # the first row (1, 0.5, -0.5) vanishes at u = (0, 2)
    with pytest.raises(ValueError, match=r"points \[1\]"):
        nc.normal_case_coordinates(T, [[0.1, 0.1], [0.0, 2.0]])
    with pytest.raises(ValueError, match=r"points \[0\] have non-finite"):
        nc.normal_case_coordinates(T, [[np.nan, 0.1], [0.0, 1.0]])


@pytest.mark.parametrize("seed", range(4))
def test_method_32_with_the_true_centres(seed):
    # the true object is one of the relative models, so its centres are a relative orientation
    s = scene(seed)
    r = nc.normal_case_by_orientation(s["centre_left"], s["centre_right"], s["ul"][3], s["ur"][3])
    assert r.method == "3.2"
    _assert_normal(r, s, atol=1e-8)
    assert r.uN3_left[0] == pytest.approx(s["ul"][3, 0], abs=1e-14)  # u'N31 = u'31
    np.testing.assert_allclose(r.mu_N_right, r.mu_N, rtol=0, atol=1e-9)        # μ''_N = μ'_N
    assert abs(r.w_left[0]) < 1e-9 * np.linalg.norm(r.w_left)          # epipole at infinity
    # E32: the two normal cases differ by one plane projectivity
    H, mismatch = nc.normal_plane_projectivity(r, nc.normal_case_direct(s["Z"]))
    assert mismatch < 1e-8
    np.testing.assert_allclose(H[1:, 0], 0.0, rtol=0, atol=1e-9)


def test_method_32_with_a_centre_at_infinity():
    # left image by a parallel projection: its centre is a point at infinity
    rng = np.random.default_rng(21)
    X = np.vstack([BASIC, rng.uniform([-1, -1, -0.3], [1, 1, 1], (10, 3))])
    d = np.array([0.1, -0.05, 1.0])                   # projection direction
    A = np.array([[1.0, 0.1, -0.1], [0.05, 1.0, 0.0]])
    A = A - np.outer(A @ d, d) / (d @ d)              # A d = 0
    xl = X @ A.T
    Pr = _camera(_rotation(rng, 0.05), np.array([0.6, 0.1, 3.0]))
    xr = _project(Pr, X)
    s = {"ul": _image_affine(xl), "ur": _image_affine(xr)}
    s["Z"] = _correlation(s["ul"], s["ur"])
    B = np.column_stack([BASIC[1] - BASIC[0], BASIC[2] - BASIC[0], BASIC[3] - BASIC[0]])
    centre_left = np.r_[0.0, np.linalg.solve(B, d)]   # quasi-homogeneous, c0 = 0
    centre_right = _object_affine(np.array([0.6, 0.1, 3.0]))[0]
    r = nc.normal_case_by_orientation(centre_left, centre_right, s["ul"][3], s["ur"][3])
    _assert_normal(r, s, atol=1e-8)


def test_method_32_reports_a_centre_on_a_basic_plane():
    s = scene(2)
    centre = s["centre_left"].copy()
    centre[2] = 0.0                                   # y03 = 0: on the plane G0 G1 G2
    r = nc.normal_case_by_orientation(centre, s["centre_right"], s["ul"][3], s["ur"][3])
    assert not r and r.error_code == "centre_on_basic_plane"


def _projectively_equal(y, truth, ref=4):
    """y and truth differ by a projectivity fixing G0..G3 (diagonal in barycentric coords)."""
    Yb = np.column_stack([1 - y.sum(1), y])
    Yt = np.column_stack([1 - truth.sum(1), truth])
    mapped = Yb * (Yt[ref] / Yb[ref])
    return mapped[:, 1:] / mapped.sum(1, keepdims=True)


@pytest.mark.parametrize("rectified", [False, True])
def test_model_from_direct_normal_case_is_the_object_up_to_a_projectivity(rectified):
    s = scene(8, rectified=rectified)
    r = nc.normal_case_direct(s["Z"])
    uNl = nc.normal_case_coordinates(r.T_left, s["ul"])
    uNr = nc.normal_case_coordinates(r.T_right, s["ur"])
    yA = 0.3 * s["centre_left"] + 0.7 * s["centre_right"] + np.array([0.0, 0.0, 0.5])
    model = nc.model_from_normal_case(r.z_N, uNl[3], uNr[3], yA)
    assert model, model.error_message
    np.testing.assert_allclose(model.mu_left, model.mu_right, rtol=0, atol=1e-9)  # μ'_N = μ''_N
    y, res = nc.reconstruct_from_normal_case(model, uNl, uNr)
    assert res.max() < 1e-9
    np.testing.assert_allclose(_projectively_equal(y, s["y"]), s["y"], rtol=0, atol=1e-8)


def test_model_from_normal_case_with_a_centre_at_infinity():
    # the gauge point y_A chosen so that the left normal-case bundle is parallel
    s = scene(9)
    r = nc.normal_case_direct(s["Z"])
    uN3l = nc.normal_case_coordinates(r.T_left, s["ul"][3])[0]
    uN3r = nc.normal_case_coordinates(r.T_right, s["ur"][3])[0]
    zN = r.z_N
    # left centre at infinity: Σ Y = 0 for Y ∝ (u30, u31/μ, u32/μ, −1/μ3); pick μ, solve μ3
    m = 0.8
    U = np.r_[1 - uN3l.sum(), uN3l]
    mu3 = 1.0 / (U[0] + (U[1] + U[2]) / m)
    # y_A from the two conditions of (3.3.8) with y_A1 fixed: linear in (y_A2, y_A3)
    yA1 = 0.4
    # Y_A = (1 − Σy, y1, y2, y3): plane  Σ μ_j Y_j = 0 and direction  n1 + z n2 = 0
    Mat = np.array([[m - 1.0, mu3 - 1.0], [zN * m, (uN3l[0] + zN * uN3l[1]) * mu3]])
    rhs = -np.array([1.0 + (m - 1.0) * yA1, m * yA1])
    yA2, yA3 = np.linalg.solve(Mat, rhs)
    model = nc.model_from_normal_case(zN, uN3l, uN3r, [yA1, yA2, yA3])
    assert model, model.error_message
    assert model.centre_left is None and abs(model.centre_left_h[0]) < 1e-12
    uNl = nc.normal_case_coordinates(r.T_left, s["ul"])
    uNr = nc.normal_case_coordinates(r.T_right, s["ur"])
    y, res = nc.reconstruct_from_normal_case(model, uNl, uNr)
    np.testing.assert_allclose(_projectively_equal(y, s["y"]), s["y"], rtol=0, atol=1e-7)


def test_model_from_normal_case_rejects_an_axis_point_in_the_basic_plane():
    model = nc.model_from_normal_case(0.2, [0.3, 0.1], [0.35, -0.2], [0.4, 0.5, 0.0])
    assert not model and model.error_code == "bad_axis_point"


def test_output_affine_transform_frame_of_table_34():
    tau, zN = np.array([0.93, 1.12]), 0.27
    A = nc.output_affine_transform(zN, tau)
    t1, t2 = tau
    delta = zN * (t1 - 1) - (t2 - 1)
    corners = {  # Table 3.4 (E34: unit point with z_N), and the images x of them
        "U1": ((-(t2 - 1) / delta, (t1 - 1) / delta), (1, 0)),
        "unit": (((t2 - 1) * (zN - 1) / delta, (t1 - t2) / delta), (1, 1)),
        "U2": ((zN * (t2 - 1) / delta, -(t2 - 1) / delta), (0, 1)),
    }
    for name, (uN, x) in corners.items():
        got = A @ np.r_[1.0, uN]
        np.testing.assert_allclose(got[1:], x, rtol=0, atol=1e-12, err_msg=name)


def test_output_affine_transform_degenerate_frames_stay_regular():
    A = nc.output_affine_transform(0.3, [1.1, 1.0])   # τ2 = 1: the g_N family is undefined
    assert A[2, 1] == 0.0
    A = nc.output_affine_transform(0.5, [1.2, 1.1])   # δ = 0: g_N parallel to h_N
    assert abs(np.linalg.det(A)) > 0.1
    with pytest.raises(ValueError, match="unknown frame"):
        nc.output_affine_transform(0.3, [1.1, 1.2], frame="nope")


def test_display_table_has_no_vertical_parallax_and_zero_mean_parallax():
    s = scene(10)
    r = nc.normal_case_direct(s["Z"])
    uNl = nc.normal_case_coordinates(r.T_left, s["ul"])
    uNr = nc.normal_case_coordinates(r.T_right, s["ur"])
    t = nc.display_table(nc.output_affine_transform(r.z_N, r.tau_left),
                         nc.output_affine_transform(r.z_N, r.tau_right), uNl, uNr)
    np.testing.assert_allclose(t.X_left[:, 0], t.X_right[:, 0], rtol=0, atol=1e-9)
    assert abs(t.parallax.mean()) < 1e-9
    np.testing.assert_allclose(t.X_left[0], [100.0, 100.0])
    t2 = nc.display_table(np.eye(3), np.eye(3), uNl, uNr, shift=5.0)
    assert t2.shift == 5.0


def _pixel_pair(seed, n=30, noise_px=0.5):
    """Seeded noisy pixels of G0..G3 and n − 4 tie points, as a stereo solve gets them."""
    rng = np.random.default_rng(seed)
    X = np.vstack([BASIC, rng.uniform([-1, -1, -0.3], [1, 1, 1], (n - 4, 3))])
    Cl = np.array([-0.5, 0.0, 3.0]) + rng.normal(0, 0.1, 3)
    Pl, Pr = _camera(_rotation(rng, 0.05), Cl), _camera(_rotation(rng, 0.05), Cl + np.array([0.1, 1.0, 0.0]))
    xl, xr = _project(Pl, X), _project(Pr, X)
    return xl + rng.normal(0, noise_px, xl.shape), xr + rng.normal(0, noise_px, xr.shape)


@pytest.mark.parametrize("method", ["3.3", "3.2"])
def test_bundles_built_on_first_access_equal_the_eager_ones_and_ignore_later_edits(method):
    xl, xr = _pixel_pair(11)
    from apdesk.core.stereo import solve_stereo
    sol = solve_stereo([f"P{i}" for i in range(len(xl))], ["G0", "G1", "G2", "G3"] + [None] * (len(xl) - 4),
                       xl, xr, normal_case_method=method)
    assert sol, sol.error_message
    lazy = sol.normal_case
    again = nc.normal_case_of_pair(sol.F, xl[:4], xr[:4], method, sol.axis_point)
    u3 = [nc.frame_and_u3_from_basic_points(g)[1] for g in (again.basic_left, again.basic_right)]
    for side, A, g in (("left", again.A_v_left, again.basic_left), ("right", again.A_v_right, again.basic_right)):
        np.testing.assert_allclose(u3[0 if side == "left" else 1], np.linalg.solve(A, np.r_[1.0, g[3]])[1:],
                                   rtol=1e-14, atol=1e-15)  # G3's affine image (1.4.1) of the frame
    eager = nc.normal_case_bundles(again, u3[0], u3[1], sol.axis_point)
    assert eager
    lazy.T_left = lazy.T_left * 2.0  # an edit after the solve does not reach the bundles it kept
    model = lazy.model
    for name in ("mu_left", "mu_right", "centre_left_h", "centre_right_h", "M_star_left", "M_star_right"):
        np.testing.assert_array_equal(getattr(model, name), getattr(eager, name))
    assert lazy.model is model  # built once
    lazy.model = None
    assert lazy.model is None

