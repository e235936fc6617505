"""Correlation Z, fundamental matrix F, epipoles and epipolar lines (section 2.1–2.2, item c).

Also holds the seeded synthetic stereo scene used by the other core tests.
"""

import numpy as np
import pytest

from apdesk.core import affine, correlation, epipoles
from apdesk.demo import paper_example as pe

# ---------------------------------------------------------------- synthetic scenes


def rotation(omega, phi, kappa):
    """``R3(κ) R2(φ) R1(ω)`` (object → camera)."""
    co, so, cp, sp, ck, sk = np.cos(omega), np.sin(omega), np.cos(phi), np.sin(phi), np.cos(kappa), np.sin(kappa)
    R1 = np.array([[1, 0, 0], [0, co, so], [0, -so, co]])
    R2 = np.array([[cp, 0, -sp], [0, 1, 0], [sp, 0, cp]])
    R3 = np.array([[ck, sk, 0], [-sk, ck, 0], [0, 0, 1]])
    return R3 @ R2 @ R1


def camera_matrix(K, R, C):
    return K @ np.column_stack([R, -R @ C])


def project(P, X):
    h = np.column_stack([X, np.ones(len(X))]) @ P.T
    return h[:, :2] / h[:, 2:]


def fundamental_truth(P_left, P_right, C_left):
    """Ground-truth F in apdesk's convention (xlᵀ F xr = 0), unit norm."""
    e_r = P_right @ np.r_[C_left, 1.0]
    ex = np.array([[0, -e_r[2], e_r[1]], [e_r[2], 0, -e_r[0]], [-e_r[1], e_r[0], 0]])
    F_cv = ex @ P_right @ np.linalg.pinv(P_left)
    F = F_cv.T
    return F / np.linalg.norm(F)


def make_scene(rng, n_points=30, normal=False, baseline=1.2):
    """A seeded stereo pair: cameras ~5 units from a point cloud, K with f = 900 px.

    Returns a dict with X (N, 3) (the first four are the basic points G0..G3), pixel
    coordinates xl, xr (N, 2), camera matrices, centres, ground-truth F. With
    ``normal=True`` both cameras share R and the base is parallel to the image x axis:
    the epipoles are at infinity.
    """
    K = np.array([[900.0, 0.0, 640.0], [0.0, 900.0, 480.0], [0.0, 0.0, 1.0]])
    basic = np.array([[-1.0, -0.8, 0.0], [1.1, -0.9, 0.1], [-0.9, 1.0, -0.1], [-0.6, -0.4, 1.3]])
    basic += rng.normal(0, 0.05, basic.shape)
    others = rng.uniform([-1.2, -1.0, -0.6], [1.2, 1.0, 1.2], (n_points - 4, 3))
    X = np.vstack([basic, others])
    C_l = np.array([-baseline / 2, 0.0, 5.0]) + (0 if normal else rng.normal(0, 0.1, 3))
    if normal:
        R_l = rotation(np.pi, 0.0, 0.0)  # looking down -z
        R_r = R_l
        C_r = C_l + np.array([baseline, 0.0, 0.0])
    else:
        R_l = rotation(np.pi + rng.normal(0, 0.05), 0.08 + rng.normal(0, 0.03), rng.normal(0, 0.05))
        R_r = rotation(np.pi + rng.normal(0, 0.05), -0.08 + rng.normal(0, 0.03), rng.normal(0, 0.05))
        C_r = C_l + np.array([baseline, 0.0, 0.0]) + rng.normal(0, 0.1, 3)
    P_l, P_r = camera_matrix(K, R_l, C_l), camera_matrix(K, R_r, C_r)
    return {
        "X": X, "xl": project(P_l, X), "xr": project(P_r, X), "P_left": P_l, "P_right": P_r,
        "C_left": C_l, "C_right": C_r, "F": fundamental_truth(P_l, P_r, C_l),
    }


def scene_affine(scene, xl=None, xr=None):
    """Image affine coordinates of a scene (frame from the images of G0, G1, G2 = points 0..2)."""
    xl = scene["xl"] if xl is None else xl
    xr = scene["xr"] if xr is None else xr
    ul = affine.image_affine_from_pixels(xl, *xl[:3])
    ur = affine.image_affine_from_pixels(xr, *xr[:3])
    A_l = affine.image_affine_transform(*xl[:3])
    A_r = affine.image_affine_transform(*xr[:3])
    return ul, ur, A_l, A_r


def same_up_to_scale(A, B):
    a = A / np.linalg.norm(A)
    b = B / np.linalg.norm(B)
    return min(np.abs(a - b).max(), np.abs(a + b).max())


# ---------------------------------------------------------------- section 4 item c

Z_ITEM_C = np.array([
    [0.00000000, -0.97340074, -0.13114018],
    [1.00000000, -0.02659926, 0.07973035],
    [0.13112327, -0.08096187, 0.00001691],
])
TOL8 = 1.5e-8


def _paper_points(ids=pe.CORRELATION_POINTS):
    left, right = pe.image_affine()
    return np.array([left[i] for i in ids]), np.array([right[i] for i in ids])


@pytest.mark.parametrize("method", ["8x8", "5x5"])
def test_item_c_correlation_exact_routes(method):
    ul, ur = _paper_points()
    Z = correlation.correlation_from_eight_points(ul, ur, method=method)
    assert np.abs(Z - Z_ITEM_C).max() < TOL8
    assert abs(np.linalg.det(Z)) < 1e-12  # printed det(Z) = 0.0000000000
    # (2.2.2): the basic points fix z00, z01, z02
    assert Z[0, 0] == 0.0 or abs(Z[0, 0]) < 1e-15
    assert abs(Z[0, 1] + 1 + Z[1, 1]) < 1e-14 and abs(Z[0, 2] + Z[2, 0] + Z[2, 2]) < 1e-14


def test_item_c_least_squares_route_equals_exact_routes():
    ul, ur = _paper_points()
    assert np.abs(correlation.correlation_from_points(ul, ur) - Z_ITEM_C).max() < TOL8
    # all 14 points: still the same Z for exact data
    ids = [i for i in pe.OBJECT_XYZ]
    ul14, ur14 = _paper_points(ids)
    assert np.abs(correlation.correlation_from_points(ul14, ur14) - Z_ITEM_C).max() < TOL8


def test_item_c_every_point_satisfies_Z():
    ids = list(pe.OBJECT_XYZ)
    ul, ur = _paper_points(ids)
    rows = correlation.correlation_design_rows(ul, ur)
    assert np.abs(rows @ Z_ITEM_C.reshape(9)).max() < 1e-7  # 8-decimal Z


def test_table_2_2_rows_of_the_basic_points():
    ul, ur = _paper_points()
    A8, a = correlation.design_matrix_eight(ul, ur)
    rows = [0, 3, 4]  # points 1, 4, 5 = G0, G1, G2
    A8, a = A8[rows], a[rows]
    assert np.allclose(A8, [[1, 0, 0, 0, 0, 0, 0, 0], [1, 1, 0, 1, 0, 0, 0, 0], [1, 0, 1, 0, 0, 1, 0, 1]], rtol=0, atol=1e-12)
    assert np.allclose(a, [0, -1, 0], rtol=0, atol=1e-12)


def test_item_c_epipoles():
    w_l, w_r = epipoles.epipoles_from_correlation(Z_ITEM_C)
    assert np.abs(w_l - [1.0, 1.64746, -12.56421]).max() < 1.5e-5
    assert np.abs(w_r - [1.0, 1.61706, -12.00280]).max() < 1.5e-5
    # the epipoles are the images of the other centre (item b: O'' in P', O' in P'')
    left, right = pe.image_affine()
    ul, ur = _paper_points()
    Z = correlation.correlation_from_eight_points(ul, ur)
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    assert np.allclose(w_l[1:], left["O''"], rtol=0, atol=1e-9)
    assert np.allclose(w_r[1:], right["O'"], rtol=0, atol=1e-9)


def test_closed_form_epipoles_E18_E19_match_svd():
    ul, ur = _paper_points()
    Z = correlation.correlation_from_eight_points(ul, ur)
    cl, cr = epipoles.epipoles_closed_form(Z)
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    assert np.allclose(cl, w_l[1:], rtol=0, atol=1e-10) and np.allclose(cr, w_r[1:], rtol=0, atol=1e-10)
    # the corrected forms written in the (2.2.3) parameters
    z11, z12, z20, z21, z22 = Z[1, 1], Z[1, 2], Z[2, 0], Z[2, 1], Z[2, 2]
    D = z11 * z22 - z12 * z21
    assert np.allclose(cl, [(z22 * (1 + z11) - z21 * (z20 + z22)) / D, (z11 * (z20 + z22) - z12 * (1 + z11)) / D])
    assert np.allclose(cr, [(z12 * z20 - z22) / D, (z21 - z11 * z20) / D])
    # the printed signs would give the mirrored point (E18): far from the epipole
    assert np.abs(-cl - w_l[1:]).max() > 1.0


def test_epipolar_lines_affine_2_2_5():
    ids = list(pe.OBJECT_XYZ)
    ul, ur = _paper_points(ids)
    h_right = epipoles.epipolar_line_in_right(Z_ITEM_C, ul)
    h_left = epipoles.epipolar_line_in_left(Z_ITEM_C, ur)
    uhl = np.column_stack([np.ones(len(ul)), ul])
    uhr = np.column_stack([np.ones(len(ur)), ur])
    assert np.abs(np.sum(h_right * uhr, axis=1)).max() < 1e-7
    assert np.abs(np.sum(h_left * uhl, axis=1)).max() < 1e-7
    # (2.2.5) explicitly, and every line contains the epipole
    z = Z_ITEM_C
    u1, u2 = ul[5]
    assert np.allclose(h_right[5], [u1 + z[2, 0] * u2, -1 - z[1, 1] + z[1, 1] * u1 + z[2, 1] * u2,
                                    -z[2, 0] - z[2, 2] + z[1, 2] * u1 + z[2, 2] * u2], rtol=0, atol=1e-7)
    w_l, w_r = epipoles.epipoles_from_correlation(Z_ITEM_C)
    assert np.abs(h_right @ w_r).max() < 1e-6 and np.abs(h_left @ w_l).max() < 1e-6
    assert epipoles.epipolar_line_in_right(Z_ITEM_C, ul[0]).shape == (3,)


# ---------------------------------------------------------------- pixels, F


def test_fundamental_exact_and_correlation_round_trip():
    scene = make_scene(np.random.default_rng(11), n_points=20)
    F = correlation.fundamental_from_pixels(scene["xl"], scene["xr"])
    assert abs(np.linalg.norm(F) - 1) < 1e-12 and abs(np.linalg.det(F)) < 1e-12
    assert same_up_to_scale(F, scene["F"]) < 1e-8
    dl, dr = correlation.epipolar_distances(F, scene["xl"], scene["xr"])
    assert dl.max() < 1e-6 and dr.max() < 1e-6
    ul, ur, A_l, A_r = scene_affine(scene)
    Z = correlation.correlation_from_fundamental(F, A_l, A_r)
    assert abs(Z[1, 0] - 1) < 1e-12
    assert np.abs(Z - correlation.correlation_from_eight_points(ul[:8], ur[:8])).max() < 1e-7
    F_back = correlation.fundamental_from_correlation(Z, A_l, A_r)
    assert same_up_to_scale(F_back, F) < 1e-10


def test_epipolar_distance_pixel_probe():
    """Normal case F: the epipolar lines are the rows y = const; distances are |yr - yl|."""
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    xl = np.array([[10.0, 20.0], [300.0, 40.0]])
    xr = np.array([[5.0, 23.0], [280.0, 40.0]])
    dl, dr = correlation.epipolar_distances(F, xl, xr)
    assert np.allclose(dl, [3.0, 0.0]) and np.allclose(dr, [3.0, 0.0])
    line = epipoles.epipolar_line_pixels(F, xl[0], "left")  # in the right image
    assert np.allclose(np.abs(line), [0.0, 1.0, 20.0])
    assert abs(line[0] * 17.0 + line[1] * 20.0 + line[2]) < 1e-12
    lines = epipoles.epipolar_line_pixels(F, xr, "right")
    assert lines.shape == (2, 3) and np.allclose(np.hypot(lines[:, 0], lines[:, 1]), 1.0)
    e_l, e_r = epipoles.epipoles_from_fundamental(F)
    assert e_l[2] == 0.0 and e_r[2] == 0.0 and np.allclose(np.abs(e_r), [1, 0, 0])
    with pytest.raises(ValueError, match="side"):
        epipoles.epipolar_line_pixels(F, xl, "top")


def test_epipolar_distances_are_measured_in_each_point_s_own_image():
    """Left image at twice the scale of the right (rows y_l = 2 y_r): d_left = 2 d_right, never swapped."""
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.0, 0.0]])  # [xl,yl,1] F [xr,yr,1]ᵀ = yl - 2 yr
    xl = np.array([[5.0, 10.0], [40.0, 8.0]])
    xr = np.array([[3.0, 4.0], [20.0, 4.0]])
    dl, dr = correlation.epipolar_distances(F, xl, xr)
    # left point (5, 10) from its line y = 2 * 4 = 8: 2 px; right point (3, 4) from y = 10 / 2 = 5: 1 px
    assert np.abs(dl - [2.0, 0.0]).max() < 1e-12 and np.abs(dr - [1.0, 0.0]).max() < 1e-12
    # the line of a left point lies in the right image: y_r = y_l / 2
    a, b, c = epipoles.epipolar_line_pixels(F, xl[0], "left")
    assert abs(a) < 1e-15 and abs(-c / b - 5.0) < 1e-12
    assert abs(a * a + b * b - 1.0) < 1e-15 and abs(abs(c) - 5.0) < 1e-12  # a² + b² = 1: c is a distance
    a, b, c = epipoles.epipolar_line_pixels(3.0 * F, xr, "right")[0]  # any scale of F, (N, 2) input
    assert abs(a) < 1e-15 and abs(-c / b - 8.0) < 1e-12
    assert abs(a * a + b * b - 1.0) < 1e-15 and abs(abs(c) - 8.0) < 1e-12


def test_epipolar_line_pixels_contains_partner_and_epipole():
    scene = make_scene(np.random.default_rng(5), n_points=12)
    F = scene["F"]
    lines = epipoles.epipolar_line_pixels(F, scene["xl"], "left")
    d = np.abs(np.sum(lines * np.column_stack([scene["xr"], np.ones(12)]), axis=1))
    assert d.max() < 1e-6
    e_l, e_r = epipoles.epipoles_from_fundamental(F)
    assert np.abs(lines @ e_r).max() < 1e-6 * np.linalg.norm(e_r)
    # the pixel epipole is the image of the other centre
    x = scene["P_right"] @ np.r_[scene["C_left"], 1.0]
    assert np.allclose(e_r[:2], x[:2] / x[2], rtol=1e-8)


def test_epipoles_at_infinity_normal_case():
    scene = make_scene(np.random.default_rng(2), n_points=15, normal=True)
    F = correlation.fundamental_from_pixels(scene["xl"], scene["xr"])
    ul, ur, A_l, A_r = scene_affine(scene)
    Z = correlation.correlation_from_fundamental(F, A_l, A_r)
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    assert abs(w_l[0]) < 1e-9 and abs(w_r[0]) < 1e-9
    assert epipoles.epipole_affine(w_l) is None and epipoles.epipole_pixels(w_r, A_r) is None
    # the direction is the image x axis in pixels
    d = (A_l @ w_l)[1:]
    assert abs(d[1]) < 1e-8 * np.linalg.norm(d)
    assert np.abs(epipoles.epipolar_line_in_right(Z, ul) @ w_r).max() < 1e-9


def test_bad_input_messages():
    with pytest.raises(ValueError, match="at least 8"):
        correlation.fundamental_from_pixels(np.zeros((7, 2)), np.zeros((7, 2)))
    with pytest.raises(ValueError, match="shape"):
        correlation.fundamental_from_pixels(np.zeros((9, 2)), np.zeros((8, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        correlation.fundamental_from_pixels(np.full((8, 2), np.nan), np.zeros((8, 2)))
    with pytest.raises(ValueError, match="coincide"):
        correlation.fundamental_from_pixels(np.ones((8, 2)), np.random.default_rng(0).normal(size=(8, 2)))
    ul, ur = _paper_points()
    with pytest.raises(ValueError, match="exactly 8"):
        correlation.correlation_from_eight_points(np.vstack([ul, ul[:1]]), np.vstack([ur, ur[:1]]))
    with pytest.raises(ValueError, match="basic points"):
        correlation.correlation_from_eight_points(ul[::-1] + 0.01, ur[::-1], method="5x5")
    # coplanar object points: the design matrix is singular
    scene = make_scene(np.random.default_rng(1), n_points=12)
    X = scene["X"].copy()
    X[:, 2] = 0.0
    xl, xr = project(scene["P_left"], X), project(scene["P_right"], X)
    with pytest.raises(ValueError, match="rank"):
        correlation.fundamental_from_pixels(xl, xr)


# ---------------------------------------------------------------- accuracy vs OpenCV


def _symmetric_rms(F, xl, xr):
    dl, dr = correlation.epipolar_distances(F, xl, xr)
    return float(np.sqrt(np.mean(np.r_[dl, dr] ** 2)))


def test_least_squares_at_least_as_accurate_as_opencv():
    import cv2  # a dependency (pyproject.toml): fail, never skip
    rng = np.random.default_rng(20261212)
    ours, theirs = [], []
    for _ in range(25):
        scene = make_scene(rng, n_points=40)
        xl = scene["xl"] + rng.normal(0, 0.5, scene["xl"].shape)
        xr = scene["xr"] + rng.normal(0, 0.5, scene["xr"].shape)
        F = correlation.fundamental_from_pixels(xl, xr)
        F_cv, _ = cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT)
        # error: symmetric epipolar distance of the NOISE-FREE points
        ours.append(_symmetric_rms(F, scene["xl"], scene["xr"]))
        theirs.append(_symmetric_rms(F_cv.T, scene["xl"], scene["xr"]))
    assert np.mean(ours) <= 1.05 * np.mean(theirs), (np.mean(ours), np.mean(theirs))
    assert np.median(ours) < 1.0  # sub-pixel for 0.5 px noise
