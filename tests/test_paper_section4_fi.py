"""Section 4, items f–i of Brandstätter (1996): the two normal-case transformations.

Tolerances (ERRATA.md): 1.5 units of the last printed digit; 0.06 for the display table.
The correlation Z is computed from the example's image coordinates (points 1–8, the paper's
8 x 8 system), the relative orientation of item d by ``core.relative_orientation`` (the
homogeneous form of ERRATA guide item 4).
"""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core import normal_case as nc
from apdesk.core.correlation import correlation_from_eight_points
from apdesk.core.epipoles import epipoles_from_correlation
from apdesk.core.projective import M_star_from_mu
from apdesk.core.relative_orientation import RelativeOrientation, intersect, relative_orientation
from apdesk.demo import paper_example as pe

TABLE_IDS = ("1", "2", "3", "4", "5", "6", "7", "8", "11", "12", "13", "14", "15", "16")
AXIS_POINT = pe.AXIS_POINT

#: Item f as printed (E41: u''_N3 are the coordinates of G''3 from (3.2.8)); μ''_N is printed as μ'_N.
ITEM_F = {"uN3_left": (0.2718578, 0.0619863), "mu_N": (0.6942287, 0.7453105, 0.6633067),
          "w": (-0.0630909, 0.5165610), "z_N": 0.1221364, "uN3_right": (0.3109314, -0.2579313)}
#: Item g: T', T'' of the normal case 3.2 (7 decimals).
T_ITEM_G = ([[1, 0.0063775, 0.0804274], [0, 1.0063775, 0], [0, 0, 1.0804274]],
            [[1, -0.0203914, 0.0805667], [0, 0.9796086, 0], [0, 0, 1.0805667]])
#: Item i: z_N, τ (E42 corrected) and T', T'' of the normal case 3.3 (8 decimals).
ITEM_I = {"z_N": 0.12145642, "tau_left": (1.0, 1.07959116), "tau_right": (0.97340074, 1.07973035),
          "T_left": [[1, 0, 0.07959116], [0, 1, 0], [0, 0, 1.07959116]],
          "T_right": [[1, -0.02659926, 0.07973035], [0, 0.97340074, 0], [0, 0, 1.07973035]]}
#: Item i: the normal-case bundles (E43); μ_N1 = μ_N2 printed to 7 decimals, μ_N3 to 8.
ITEM_I_BUNDLES = {"mu": (0.6952050, 0.6952050, 0.67074357), "centre_left": (-1.1281689, -0.2586740, 4.3209568),
                  "centre_right": (-0.9505164, 0.7929098, 3.1830440)}
#: Item i: A', A'' of (3.4.1) (6 decimals).
A_ITEM_I = ([[1, 0, 0], [0, 1, 0.121456], [0, 0, 1]], [[1, 0, 0], [0, 1, 0.121456], [0, -0.333615, 1]])


@pytest.fixture(scope="module")
def example():
    L, R = pe.image_affine()
    ul = np.array([L[i] for i in pe.CORRELATION_POINTS])
    ur = np.array([R[i] for i in pe.CORRELATION_POINTS])
    Z = correlation_from_eight_points(ul, ur)
    g3 = pe.BASIC_POINTS["G3"]
    u3l, u3r = L[g3], R[g3]
    ro = relative_orientation(*epipoles_from_correlation(Z), u3l, u3r, AXIS_POINT)
    return {
        "L": L, "R": R, "Z": Z, "u3l": u3l, "u3r": u3r, "ro": ro,
        "mu_left": ro.mu_left, "centre_left": ro.centre_left, "mu_right": ro.mu_right,
        "centre_right": ro.centre_right,
        "ul": np.array([L[i] for i in TABLE_IDS]), "ur": np.array([R[i] for i in TABLE_IDS]),
    }


def test_reference_orientation_reproduces_item_d(example):
    # the inputs of items f-i must be the paper's item d (within its printed digits)
    np.testing.assert_allclose(example["mu_left"], [0.6898293, 0.6898293, 0.6591033], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(example["centre_left"], [-1.0679613, -0.2268166, 4.1115155],
                               rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(example["mu_right"], [0.7086797, 0.6897404, 0.6803561], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(example["centre_right"], [-0.9762202, 0.7543148, 3.2860293],
                               rtol=0, atol=1.5e-7)


@pytest.fixture(scope="module")
def first(example):
    """Item f: the normal case of section 3.2."""
    return nc.normal_case_by_orientation(example["centre_left"], example["centre_right"],
                                         example["u3l"], example["u3r"], AXIS_POINT)


def test_item_f_normal_case_by_orientation(first):
    assert first, first.error_message
    assert first.method == "3.2"
    np.testing.assert_allclose(first.uN3_left, ITEM_F["uN3_left"], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(first.mu_N, ITEM_F["mu_N"], rtol=0, atol=1.5e-7)
    # w'0 of (3.2.9): at infinity, w01, w02 as printed
    np.testing.assert_allclose(first.w_left, [0.0, *ITEM_F["w"]], rtol=0, atol=1.5e-7)
    assert first.z_N == pytest.approx(ITEM_F["z_N"], abs=1.5e-7)
    # ERRATA E41: these are the coordinates of G''3 from (3.2.8)
    np.testing.assert_allclose(first.uN3_right, ITEM_F["uN3_right"], rtol=0, atol=1.5e-7)
    # the paper's check: μ''_N from the right centre by (1.3.5) equals μ'_N (both printed alike)
    np.testing.assert_allclose(first.mu_N_right, ITEM_F["mu_N"], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(first.mu_N_right, first.mu_N, rtol=0, atol=1e-9)


def test_item_f_alternative_routes_of_32_agree(example, first):
    # z_N by the last form of (3.2.9) and u''_N3 by the two linear equations (3.2.10)
    yl, yr = example["centre_left"], example["centre_right"]
    yA = AXIS_POINT
    yA0, yl0, yr0 = 1 - yA.sum(), 1 - yl.sum(), 1 - yr.sum()
    a, b = first.uN3_left
    zN = -(a * yl[1] * (yA[0] * yl[2] - yl[0] * yA[2])) / (b * yl[0] * (yA[1] * yl[2] - yl[1] * yA[2]))
    assert zN == pytest.approx(first.z_N, abs=1e-12)
    M = np.array([[1.0, zN],
                  [yA[0] / yr[0] * yr0 - yA0, yA[1] / yr[1] * yr0 - yA0]])
    rhs = np.array([a + zN * b, yA[2] / yr[2] * yr0 - yA0])
    np.testing.assert_allclose(np.linalg.solve(M, rhs), first.uN3_right, rtol=0, atol=1e-12)


def test_item_f_from_the_relative_orientation_object(example, first):
    r = nc.normal_case_from_orientation(example["ro"])
    assert r.z_N == pytest.approx(first.z_N, abs=1e-14)
    np.testing.assert_allclose(r.T_right, first.T_right, rtol=0, atol=1e-14)


def test_item_f_axis_point_is_only_a_base_direction(example, first):
    # any point of the base gives the same normal case; default = the right centre
    other = nc.normal_case_by_orientation(example["centre_left"], example["centre_right"],
                                          example["u3l"], example["u3r"])
    assert other.z_N == pytest.approx(first.z_N, abs=1e-9)
    np.testing.assert_allclose(other.T_right, first.T_right, rtol=0, atol=1e-9)


def test_item_g_matrices(first):
    np.testing.assert_allclose(first.T_left, T_ITEM_G[0], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(first.T_right, T_ITEM_G[1], rtol=0, atol=1.5e-7)


ITEM_G_TABLE = np.array([  # u'N1, u'N2, u''N1, u''N2 for TABLE_IDS
    [0.00000000, 0.00000000, 0.00000000, 0.00000000],
    [0.27185777, 0.06198631, 0.31093136, -0.25793130],
    [0.63006349, 0.14606252, 0.63406219, 0.11332295],
    [1.00000000, -0.00000000, 1.00000000, -0.00000000],
    [-0.00000000, 1.00000000, -0.00000000, 1.00000000],
    [0.35394418, 0.66293147, 0.33780566, 0.79506665],
    [0.62986306, 0.87076971, 0.61240793, 1.01368482],
    [0.93627862, 0.84034725, 0.95295006, 0.70384877],
    [0.00737807, 0.00358002, 0.00809035, -0.00225186],
    [0.35428572, 0.11399317, 0.36738529, 0.00673955],
    [0.12035589, 0.61841740, 0.13613094, 0.48925808],
    [0.44647879, 0.70140071, 0.43966816, 0.75716320],
    [0.55203140, 1.00479146, 0.55402949, 0.98843197],
    [0.86384988, 0.78735789, 0.86511348, 0.77701207],
])


def test_item_g_transformed_coordinates(example, first):
    uNl = nc.normal_case_coordinates(first.T_left, example["ul"])
    uNr = nc.normal_case_coordinates(first.T_right, example["ur"])
    np.testing.assert_allclose(np.column_stack([uNl, uNr]), ITEM_G_TABLE, rtol=0, atol=1.5e-8)
    # control: the correlation of points 1-8 of the normal-case images is Z_N (3.2.1)
    ZN = correlation_from_eight_points(uNl[:8], uNr[:8])
    np.testing.assert_allclose(ZN, nc.normal_case_correlation(0.1221364), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ZN, first.Z_N, rtol=0, atol=1e-9)


ITEM_E_MODEL = {  # relative model ȳ of item e (also the table after item g)
    "3": (0.6355543, 0.1373416, 0.1130328), "6": (0.5455624, 0.7504735, -0.5058402),
    "7": (0.7668908, 0.8542391, -0.4772471), "8": (0.6366276, 0.5883781, 0.3465757),
    "11": (0.0034507, 0.0032510, 0.0271793), "12": (0.2876072, 0.0948949, 0.3835020),
    "13": (0.0108103, 0.5637081, 0.4309463), "14": (0.5183431, 0.6962739, -0.1914705),
    "15": (0.4828822, 0.8371888, 0.0480258), "16": (0.7413441, 0.6342413, 0.0293453),
    "1": (0, 0, 0), "2": (0, 0, 1), "4": (1, 0, 0), "5": (0, 1, 0),
}


def test_item_h_model_from_first_normal_case_equals_direct_model(example, first):
    # item h: the reconstruction from the 3.2 normal case (same centres, μ_N, u_N3) is the
    # relative model of item e
    uNl = nc.normal_case_coordinates(first.T_left, example["ul"])
    uNr = nc.normal_case_coordinates(first.T_right, example["ur"])
    ro = example["ro"]
    normal = RelativeOrientation(
        mu_left=first.mu_N, mu_right=first.mu_N, centre_left=ro.centre_left,
        centre_right=ro.centre_right, M_star_left=M_star_from_mu(first.mu_N, first.uN3_left),
        M_star_right=M_star_from_mu(first.mu_N, first.uN3_right), axis_point=AXIS_POINT,
        u3_left=first.uN3_left, u3_right=first.uN3_right)
    y_normal, res = intersect(normal, uNl, uNr)
    expected = np.array([ITEM_E_MODEL[i] for i in TABLE_IDS])
    np.testing.assert_allclose(y_normal, expected, rtol=0, atol=1.5e-7)
    assert res.max() < 1e-9
    # ... and "exactly" the direct relative model from the original images (item d orientation)
    y_direct, _ = intersect(ro, example["ul"], example["ur"])
    np.testing.assert_allclose(y_normal, y_direct, rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def second(example):
    """Item i: the normal case of section 3.3 from Z."""
    return nc.normal_case_direct(example["Z"])


def test_item_i_parameters(second):
    assert second, second.error_message
    assert second.z_N == pytest.approx(ITEM_I["z_N"], abs=1.5e-8)
    # ERRATA E42: the printed τ'2, τ''1, τ''2 contradict the first rows of T', T''
    np.testing.assert_allclose(second.tau_left, ITEM_I["tau_left"], rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(second.tau_right, ITEM_I["tau_right"], rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(second.T_left, ITEM_I["T_left"], rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(second.T_right, ITEM_I["T_right"], rtol=0, atol=1.5e-8)
    assert second.residual < 1e-12


def test_item_i_from_printed_Z():
    # the printed Z of item c gives the same parameters (E31: (3.3.7) inverted)
    Z = np.array([[0.00000000, -0.97340074, -0.13114018], [1.00000000, -0.02659926, 0.07973035],
                  [0.13112327, -0.08096187, 0.00001691]])
    r = nc.normal_case_direct(Z)
    assert r.z_N == pytest.approx(0.12145642, abs=1e-7)
    np.testing.assert_allclose(r.tau_left, [1.0, 1.07959116], rtol=0, atol=1e-7)
    np.testing.assert_allclose(r.tau_right, [0.97340074, 1.07973035], rtol=0, atol=1e-7)


def test_item_i_both_normal_cases_differ_by_one_plane_projectivity(example, first, second):
    # ERRATA E32: T_3.3 = H T_3.2 with one H = core(1, 1/χ10, 0.99922601) for both images
    H, mismatch = nc.normal_plane_projectivity(first, second)
    assert mismatch < 1e-9
    chi10 = first.tau_left[0]
    assert chi10 == pytest.approx(1.0063775, abs=1.5e-7)
    np.testing.assert_allclose(H, nc.normal_case_transform([1 / chi10, 0.99922601]), rtol=0, atol=1.5e-8)
    # the τ'1 = 1 "because u'N31 = u'31" claim of 3.3 does not hold (E32)
    uN3 = nc.normal_case_coordinates(second.T_left, example["u3l"])[0]
    assert uN3[0] == pytest.approx(0.2706142, abs=1.5e-7)
    assert example["u3l"][0] == pytest.approx(0.2718578, abs=1.5e-7)


ITEM_I_TABLE = np.array([  # u'N1, u'N2, u''N1, u''N2 (6 decimals), TABLE_IDS
    [0.000000, 0.000000, 0.000000, 0.000000],
    [0.270614, 0.062048, 0.309509, -0.258189],
    [0.628652, 0.146551, 0.632642, 0.113702],
    [1.000000, 0.000000, 1.000000, 0.000000],
    [0.000000, 1.000000, 0.000000, 1.000000],
    [0.352673, 0.664249, 0.336593, 0.796647],
    [0.628805, 0.874174, 0.611379, 1.017648],
    [0.936511, 0.845262, 0.953187, 0.707965],
    [0.007332, 0.003577, 0.008039, -0.002250],
    [0.352864, 0.114171, 0.365911, 0.006750],
    [0.119742, 0.618707, 0.135436, 0.489487],
    [0.445151, 0.703229, 0.438360, 0.759137],
    [0.550889, 1.008325, 0.552883, 0.991908],
    [0.863630, 0.791564, 0.864893, 0.781163],
])

#: X'1, X'2, X''1, X''2, d of the 512 x 512 display (E44: point 1 parallax −45.7, E46 labels)
ITEM_I_DISPLAY = np.array([
    [100.0, 100.0, 100.0, 145.7, -45.7],
    [171.2, 115.9, 171.2, 53.2, 62.7],
    [265.5, 137.5, 265.5, 120.8, 16.7],
    [356.0, 100.0, 356.0, 60.3, 39.7],
    [131.1, 356.0, 131.1, 401.7, -45.7],
    [210.9, 270.0, 210.9, 320.9, -50.8],
    [288.2, 323.8, 288.2, 354.0, -30.2],
    [366.0, 316.4, 366.0, 245.5, 70.9],
    [102.0, 100.9, 102.0, 144.4, -43.5],
    [193.9, 129.2, 193.9, 116.2, 13.1],
    [149.9, 258.4, 149.9, 259.4, -1.1],
    [235.8, 280.0, 235.8, 302.6, -22.6],
    [272.4, 358.1, 272.4, 352.4, 5.7],
    [345.7, 302.6, 345.7, 271.8, 30.8],
])


@pytest.fixture(scope="module")
def second_coordinates(example, second):
    return (nc.normal_case_coordinates(second.T_left, example["ul"]),
            nc.normal_case_coordinates(second.T_right, example["ur"]))


def test_item_i_table_of_normal_case_coordinates(second, second_coordinates):
    uNl, uNr = second_coordinates
    np.testing.assert_allclose(np.column_stack([uNl, uNr]), ITEM_I_TABLE, rtol=0, atol=1.5e-6)
    # ERRATA E45: z_N is exactly 0.12145642 for every non-basic point (no vertical parallax)
    moving = np.abs(uNl[:, 1] - uNr[:, 1]) > 1e-3
    per_point = -(uNl[moving, 0] - uNr[moving, 0]) / (uNl[moving, 1] - uNr[moving, 1])
    np.testing.assert_allclose(per_point, 0.12145642, rtol=0, atol=1.5e-8)


def test_item_i_model_from_normal_case(example, second):
    uN3l = nc.normal_case_coordinates(second.T_left, example["u3l"])[0]
    uN3r = nc.normal_case_coordinates(second.T_right, example["u3r"])[0]
    model = nc.model_from_normal_case(second.z_N, uN3l, uN3r, AXIS_POINT)
    assert model, model.error_message
    # (3.3.8), (3.3.9); ERRATA E43 (last digits of y''03 and μ''N3)
    # μ_N1 = μ_N2 printed to 7 decimals, μ_N3 to 8
    for mu in (model.mu_left, model.mu_right):
        assert np.all(np.abs(mu - ITEM_I_BUNDLES["mu"]) < [1.5e-7, 1.5e-7, 1.5e-8]), mu
    np.testing.assert_allclose(model.centre_left, ITEM_I_BUNDLES["centre_left"], rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(model.centre_right, ITEM_I_BUNDLES["centre_right"], rtol=0, atol=1.5e-7)


def test_item_i_model_is_projectively_the_direct_model(example, second, second_coordinates):
    # ERRATA guide item 8: the model from the 3.3 normal case is the direct relative model up
    # to a projectivity fixing G0..G3 — the 5-point transform (1.5.4) with point 13 maps it
    # onto the item-e model.
    uN3l = nc.normal_case_coordinates(second.T_left, example["u3l"])[0]
    uN3r = nc.normal_case_coordinates(second.T_right, example["u3r"])[0]
    model = nc.model_from_normal_case(second.z_N, uN3l, uN3r, AXIS_POINT)
    y, res = nc.reconstruct_from_normal_case(model, *second_coordinates)
    assert res.max() < 1e-9
    expected, _ = intersect(example["ro"], example["ul"], example["ur"])
    assert np.abs(y - expected).max() > 1e-2  # a different model ...
    # ... but a projectivity fixing the four basic points (diagonal in barycentric
    # coordinates) fixed by point 13 maps it onto the direct model exactly
    Yb = np.column_stack([1 - y.sum(1), y])
    Ye = np.column_stack([1 - expected.sum(1), expected])
    k13 = TABLE_IDS.index("13")
    d = Ye[k13] / Yb[k13]
    mapped = Yb * d
    mapped = mapped[:, 1:] / mapped.sum(1, keepdims=True)
    np.testing.assert_allclose(mapped, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(mapped, [ITEM_E_MODEL[i] for i in TABLE_IDS], rtol=0, atol=1.5e-7)


def test_item_i_output_affine_transforms(second):
    # (3.4.1), Table 3.4 with E34/E35 (the paper's g_N family)
    Al = nc.output_affine_transform(second.z_N, second.tau_left)
    Ar = nc.output_affine_transform(second.z_N, second.tau_right)
    np.testing.assert_allclose(Al, A_ITEM_I[0], rtol=0, atol=1.5e-6)
    np.testing.assert_allclose(Ar, A_ITEM_I[1], rtol=0, atol=1.5e-6)
    # E35: the true vanishing-line direction differs (-0.370058), not used by the paper
    Av = nc.output_affine_transform(second.z_N, second.tau_right, frame="vanishing_line")
    assert Av[2, 1] == pytest.approx(-0.370058, abs=1.5e-6)


def test_item_i_display_table(second, second_coordinates):
    Al = nc.output_affine_transform(second.z_N, second.tau_left)
    Ar = nc.output_affine_transform(second.z_N, second.tau_right)
    table = nc.display_table(Al, Ar, *second_coordinates)
    # ERRATA E44: the shift making the mean parallax of the 14 points zero is 45.70
    assert table.shift == pytest.approx(45.70, abs=0.006)
    got = np.column_stack([table.X_left, table.X_right, table.parallax])
    np.testing.assert_allclose(got, ITEM_I_DISPLAY, rtol=0, atol=0.06)
    assert table.parallax[0] == pytest.approx(-45.7, abs=0.06)
    # x'1 = x''1: no vertical parallax after (3.4.1)
    np.testing.assert_allclose(table.X_left[:, 0], table.X_right[:, 0], rtol=0, atol=1e-9)
