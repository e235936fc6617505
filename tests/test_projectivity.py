"""Regular projectivities of sections 1.5 and 1.6, against the paper's section 4 and seeded scenes."""

import numpy as np
import pytest

from apdesk.core.projectivity import (
    apply_projectivity,
    horizon_line_in_image_plane,
    line_segment_in_rectangle,
    one_last,
    optical_image_plane,
    optical_projection_matrix,
    projectivity_from_minimal_points,
    projectivity_least_squares,
    scheimpflug_line,
    transform_hyperplane,
    vanishing_line_in_object_plane,
    vanishing_lines,
    weights,
)
from apdesk.demo import paper_example

#: Section 4, item e: the printed matrix M-bar -> M (basic points 1-4-5-2, fifth point 13).
PAPER_M = np.array([
    [1.175435236, -0.353003193, -0.191800001, -0.147350009],
    [0.0, 0.822432042, 0.0, 0.0],
    [0.0, 0.0, 0.983635234, 0.0],
    [0.0, 0.0, 0.0, 1.028085227],
])

#: Section 4, item e: the relative (projectively distorted) model y-bar as printed.
PAPER_RELATIVE_MODEL = {
    "1": (0.0, 0.0, 0.0), "2": (0.0, 0.0, 1.0), "3": (0.6355543, 0.1373416, 0.1130328),
    "4": (1.0, 0.0, 0.0), "5": (0.0, 1.0, 0.0), "6": (0.5455624, 0.7504735, -0.5058402),
    "7": (0.7668908, 0.8542391, -0.4772471), "8": (0.6366276, 0.5883781, 0.3465757),
    "11": (0.0034507, 0.0032510, 0.0271793), "12": (0.2876072, 0.0948949, 0.3835020),
    "13": (0.0108103, 0.5637081, 0.4309463), "14": (0.5183431, 0.6962739, -0.1914705),
    "15": (0.4828822, 0.8371888, 0.0480258), "16": (0.7413441, 0.6342413, 0.0293453),
}
ORDER = ("1", "4", "5", "2", "13")


def test_paper_matrix_from_the_printed_relative_model():
    y_bar = np.array([PAPER_RELATIVE_MODEL[i] for i in ORDER])
    y = np.array([paper_example.object_affine()[i] for i in ORDER])
    fit = projectivity_from_minimal_points(y_bar, y)
    assert fit
    # The model is printed to 7 decimals. mu1..mu3 = u_i / y_i are reproduced to < 1e-6; mu0 = u0 / y0
    # divides by y0 = 1 - sum(y_bar_13) = -0.0054647, so 1.5e-7 of rounding becomes ~3e-5 in row 0.
    assert np.abs(fit.M_star[1:] - PAPER_M[1:]).max() < 1e-6
    assert np.abs(fit.M_star[0] - PAPER_M[0]).max() < 3e-5
    assert np.allclose(fit.M_star[1:, 0], 0.0) and np.allclose(fit.M_star[1:, 1:], np.diag(np.diag(fit.M_star)[1:]))


def test_paper_matrix_exactly_from_its_own_model():
    """y_bar := M^-1 y for the exact affine object coordinates: 1.5.4 must return M to 1e-9,
    and this y_bar agrees with the printed item-e table to its rounding."""
    y_all = paper_example.object_affine()
    ids = [i for i in PAPER_RELATIVE_MODEL]
    y = np.array([y_all[i] for i in ids])
    y_bar = apply_projectivity(np.linalg.inv(PAPER_M), y)
    assert np.abs(y_bar - np.array([PAPER_RELATIVE_MODEL[i] for i in ids])).max() < 2e-7
    sel = [ids.index(i) for i in ORDER]
    fit = projectivity_from_minimal_points(y_bar[sel], y[sel])
    assert fit and np.abs(fit.M_star - PAPER_M).max() < 1e-9
    assert np.abs(apply_projectivity(fit.M_star, y_bar) - y).max() < 1e-9


def _random_projectivity(rng, n):
    M = np.eye(n + 1) + 0.2 * rng.normal(size=(n + 1, n + 1))
    M[0, 1:] *= 0.1  # moderate perspective
    return M


@pytest.mark.parametrize("n", [2, 3])
def test_least_squares_and_minimal_recover_a_random_projectivity(n):
    rng = np.random.default_rng(40 + n)
    for _ in range(20):
        M = _random_projectivity(rng, n)
        src = rng.uniform(-1, 1, size=(12, n))
        dst = apply_projectivity(M, src)
        lsq = projectivity_least_squares(src * 1000 + 5e5, dst)  # large offsets: normalisation matters
        assert lsq and lsq.rms < 1e-7
        exact = projectivity_from_minimal_points(src[: n + 2], dst[: n + 2])
        assert exact and np.allclose(exact.M_star / exact.M_star[0, 0], M / M[0, 0], rtol=0, atol=1e-9)


def test_two_d_four_point_core_has_the_structure_of_1_6_5():
    unit = np.array([[0, 0], [1, 0], [0, 1.0]])
    src = np.vstack([unit, [[0.3, 0.4]]])
    dst = np.vstack([unit, [[0.35, 0.5]]])
    fit = projectivity_from_minimal_points(src, dst)
    M_star = fit.M_star
    mu0, mu1, mu2 = M_star[0, 0], M_star[1, 1], M_star[2, 2]
    assert np.allclose(M_star, [[mu0, mu1 - mu0, mu2 - mu0], [0, mu1, 0], [0, 0, mu2]])
    M = fit.M  # the paper's inverse form
    assert np.allclose(M, [[1 / mu0, 1 / mu1 - 1 / mu0, 1 / mu2 - 1 / mu0], [0, 1 / mu1, 0], [0, 0, 1 / mu2]])


def test_degenerate_configurations_fail_with_a_reason():
    rng = np.random.default_rng(1)
    coplanar = np.column_stack([rng.uniform(size=(8, 2)), np.zeros(8)])
    fit = projectivity_least_squares(coplanar, rng.uniform(size=(8, 3)))
    assert not fit and fit.error_code == "coplanar_points"
    assert projectivity_least_squares(np.zeros((4, 3)), np.zeros((4, 3))).error_code == "too_few_points"
    on_face = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.3, 0.3, 0.0]])
    fit = projectivity_from_minimal_points(on_face, rng.uniform(size=(5, 3)))
    assert not fit and fit.error_code == "degenerate_configuration"


def test_planes_transform_by_the_inverse_transpose_1_5_7():
    rng = np.random.default_rng(5)
    M_star = _random_projectivity(rng, 3)
    a = np.array([0.3, -1.0, 0.5, 2.0])  # a0 + a1 y1 + a2 y2 + a3 y3 = 0
    y12 = rng.uniform(-1, 1, size=(10, 2))
    y3 = -(a[0] + y12 @ a[1:3]) / a[3]
    pts = np.column_stack([y12, y3])
    a_prime = transform_hyperplane(M_star, a)
    u = apply_projectivity(M_star, pts)
    assert np.abs(a_prime[0] + u @ a_prime[1:]).max() < 1e-12
    # ERRATA E12: a = M_star^T a'
    back = M_star.T @ a_prime
    assert np.allclose(back / np.linalg.norm(back), a / np.linalg.norm(a) * np.sign(back @ a))


def test_vanishing_lines_are_the_images_of_infinity():
    rng = np.random.default_rng(6)
    M_star = _random_projectivity(rng, 2)
    g, g_prime = vanishing_lines(M_star)
    # points of E on g are mapped to infinity (zero weight)
    x = np.linspace(-3, 3, 7)
    on_g = np.column_stack([x, -(g[0] + g[1] * x) / g[2]])
    assert np.abs(weights(M_star, on_g)).max() < 1e-12
    # points of E going to infinity along any direction land on g' in E'
    far = apply_projectivity(M_star, np.array([[1e9, 3e8], [-2e9, 5e8]]))
    assert np.abs(g_prime[0] + far @ g_prime[1:]).max() / np.linalg.norm(g_prime) < 1e-6


def test_optical_projection_gauss_scheimpflug_and_vanishing_lines():
    f = 0.15
    M_f = optical_projection_matrix(f)
    rng = np.random.default_rng(7)
    z = np.column_stack([rng.uniform(-1, 1, (5, 2)), rng.uniform(-3, -0.5, 5)])
    zp = apply_projectivity(M_f, z)
    assert np.allclose(1 / zp[:, 2] - 1 / z[:, 2], 1 / f)  # the Gauss equation after (1.6.2)
    a = np.array([0.4, 0.2, -0.3, 1.0])  # plane E
    y12 = rng.uniform(-1, 1, (6, 2))
    on_E = np.column_stack([y12, -(a[0] + y12 @ a[1:3]) / a[3]])
    a_p = optical_image_plane(a, f)
    img = apply_projectivity(M_f, on_E)
    assert np.abs(a_p[0] + img @ a_p[1:]).max() < 1e-12
    # S: E meets H (z3 = 0) on a line that E' contains too (the Scheimpflug condition)
    s = scheimpflug_line(a)
    on_S = np.column_stack([np.linspace(-1, 1, 4), -(s[0] + s[1] * np.linspace(-1, 1, 4)) / s[2], np.zeros(4)])
    assert np.abs(a_p[0] + on_S @ a_p[1:]).max() < 1e-12
    assert np.allclose(apply_projectivity(M_f, on_S), on_S)
    # V (1.6.3): the points of E in the focal plane z3 = -f go to infinity
    v = vanishing_line_in_object_plane(a, f)
    x = np.linspace(-1, 1, 4)
    on_V = np.column_stack([x, -(v[0] + v[1] * x) / v[2], np.full(4, -f)])
    assert np.abs(a[0] + on_V @ a[1:]).max() < 1e-12
    assert np.abs(weights(M_f, on_V)).max() < 1e-12
    # V' (1.6.4): far points of E image onto the horizon in z'3 = f
    vp = horizon_line_in_image_plane(a, f)
    d = np.array([1.0, 0.5])
    far_pt = np.r_[1e8 * d, -(a[0] + 1e8 * d @ a[1:3]) / a[3]]
    far_img = apply_projectivity(M_f, far_pt[None])[0]
    assert abs(far_img[2] - f) < 1e-6
    assert abs(vp[0] + vp[1:] @ far_img[:2]) < 1e-6


def test_one_last_and_line_clipping():
    M = np.arange(9.0).reshape(3, 3) + np.eye(3)
    H = one_last(M)
    x = np.array([2.0, 3.0])
    h = H @ np.r_[x, 1.0]
    assert np.allclose(h[:2] / h[2], apply_projectivity(M, x[None])[0])
    seg = line_segment_in_rectangle(np.array([-50.0, 0.0, 1.0]), 100, 80)  # y = 50
    assert seg is not None and np.allclose(sorted(seg[:, 0]), [-0.5, 99.5]) and np.allclose(seg[:, 1], 50)
    assert line_segment_in_rectangle(np.array([-500.0, 0.0, 1.0]), 100, 80) is None
