"""Critical configurations of the correlation (section 2.3, ERRATA guide items 6–7).

Each named configuration is built synthetically (seeded) and must be detected by its code;
moving one point off the conic / cylinder must restore regularity; the paper's example
scores σ8/σ1 ≈ 1.4e-2 and is ok.
"""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core import critical
from apdesk.core.critical import diagnose_configuration
from apdesk.demo import paper_example as pe

CL = np.array([-0.5, 0.0, 3.0])
CR = np.array([0.5, 0.0, 3.0])


def _camera(C, seed):
    rng = np.random.default_rng(seed)
    a, b, c = rng.normal(0.0, 0.05, 3)
    R = (np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
         @ np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
         @ np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]))
    K = np.array([[1000.0, 0, 500], [0, 1000.0, 400], [0, 0, 1]])
    return K @ R @ np.diag([1.0, -1.0, -1.0]) @ np.column_stack([np.eye(3), -C])


P_LEFT, P_RIGHT = _camera(CL, 1), _camera(CR, 2)


def pixels(X):
    """Pixel coordinates of object points X (N, 3) in both images."""
    out = []
    for P in (P_LEFT, P_RIGHT):
        h = np.column_stack([X, np.ones(len(X))]) @ P.T
        out.append(h[:, :2] / h[:, 2:])
    return out


def diagnose(X, **kw):
    return diagnose_configuration(*pixels(X), **kw)


def general_points(seed, n=12):
    rng = np.random.default_rng(seed)
    basic = np.array([[-0.8, -0.7, 0.1], [0.8, -0.6, 0.2], [-0.6, 0.8, 0.0], [0.1, 0.1, 0.9]])
    return np.vstack([basic, rng.uniform([-1, -1, -0.3], [1, 1, 1], (n - 4, 3))])


def _object_affine(X_basic, Y):
    B = np.column_stack([X_basic[1] - X_basic[0], X_basic[2] - X_basic[0], X_basic[3] - X_basic[0]])
    return np.linalg.solve(B, Y - X_basic[0])


# --- the paper ----------------------------------------------------------------------------


def _paper(ids):
    L, R = pe.image_affine()
    return np.array([L[i] for i in ids]), np.array([R[i] for i in ids])


def test_paper_example_is_ok_with_figure_1_4e_2():
    order = ("1", "4", "5", "2", "3", "6", "7", "8")        # G0, G1, G2, G3, then 3, 6, 7, 8
    d = diagnose_configuration(*_paper(order))
    assert d.ok and bool(d)
    assert d.conditioning == pytest.approx(1.4e-2, rel=0.05)   # ERRATA guide item 6
    assert d.rank == 8
    # only the advice to measure more than the minimum of 8 points
    assert d.codes == ["too_few_points"] and d.issues[0].severity == "weak"


def test_paper_example_with_its_relative_orientation():
    from apdesk.core.correlation import correlation_from_eight_points
    from apdesk.core.epipoles import epipoles_from_correlation
    from apdesk.core.relative_orientation import relative_orientation

    order = ("1", "4", "5", "2", "3", "6", "7", "8")
    ul, ur = _paper(order)
    ro = relative_orientation(*epipoles_from_correlation(correlation_from_eight_points(ul, ur)),
                              ul[3], ur[3], pe.AXIS_POINT)
    d = diagnose_configuration(ul, ur, centres=ro)
    assert d.ok and d.codes == ["too_few_points"]


def test_paper_example_with_all_points_has_no_issue():
    order = ("1", "4", "5", "2", "3", "6", "7", "8", "11", "12", "13", "14", "15", "16")
    d = diagnose_configuration(*_paper(order))
    assert d.ok and d.issues == []
    assert d.conditioning > 1e-2


def test_figure_is_that_of_the_normalised_design_matrix():
    # a similarity of one image (what Hartley normalisation removes) leaves the figure unchanged
    ul, ur = pixels(general_points(3))
    f1, _ = critical.conditioning_figure(ul, ur)
    f2, _ = critical.conditioning_figure(3.7 * ul @ np.array([[0.6, -0.8], [0.8, 0.6]]) + 55, ur)
    assert f1 == pytest.approx(f2, rel=1e-9)


# --- counts and basic points --------------------------------------------------------------


def test_too_few_points():
    d = diagnose(general_points(1, n=7))
    assert not d
    assert d.issue("too_few_points").severity == "critical"
    assert "measure 1 more" in d.issue("too_few_points").message
    assert d.conditioning is None


def test_general_configuration_is_ok():
    d = diagnose(general_points(2, n=14))
    assert d.ok and d.issues == []
    assert d.conditioning > critical.WEAK_FIGURE


def test_collinear_basic_points():
    X = general_points(4)
    X[2] = X[0] + 0.4 * (X[1] - X[0])                     # G2 on the line G0G1
    d = diagnose(X)
    assert not d
    assert d.issue("collinear_basic_points").severity == "critical"


def test_g3_on_a_line_through_two_basic_points_restriction_a():
    X = general_points(5)
    X[3] = X[0] + 0.7 * (X[2] - X[0]) + 0.3 * (CL - X[0])  # in the plane O' G0 G2: u'31 = 0
    d = diagnose(X)
    issue = d.issue("g3_coplanar")
    assert issue is not None and issue.severity == "critical" and not d
    assert "G0G2" in issue.message and "left" in issue.message


def test_g3_near_a_basic_line_is_weak_not_critical():
    X = general_points(5)
    X[3] = X[0] + 0.7 * (X[2] - X[0]) + 0.3 * (CL - X[0])
    ul, ur = pixels(X)
    ul[3] += 0.01 * (ul[1] - ul[0])                        # u'31 = 0.01
    d = diagnose_configuration(ul, ur)
    assert d.issue("g3_coplanar").severity == "weak"
    assert d.ok


def test_g3_in_the_plane_of_g0_g1_g2():
    X = general_points(9)
    X[3] = 0.3 * X[0] + 0.3 * X[1] + 0.4 * X[2]            # inside the basic triangle
    d = diagnose(X)
    assert not d and d.code == "g3_in_basic_plane"
    X[3, 2] += 0.02                                         # slightly off: weak
    assert diagnose(X).issue("g3_in_basic_plane").severity == "weak"
    X[3, 2] += 0.5                                          # clearly off: fine
    assert diagnose(X).issue("g3_in_basic_plane") is None


def test_centre_on_plane_E_restriction_b():
    X = general_points(6)
    X[3] = X[1] + 0.5 * (X[2] - X[1]) + 0.3 * (CL - X[1])  # O' in the plane G1 G2 G3
    d = diagnose(X)
    assert not d
    assert "u30" in d.issue("centre_on_plane_E").message
    # with the centres of an orientation: y00 of O' vanishes
    centres = (_object_affine(X[:4], CL), _object_affine(X[:4], CR))
    d = diagnose_configuration(*pixels(X), basic=None, centres=centres)
    assert [i.code for i in d.issues if i.severity == "critical"] == ["centre_on_plane_E"]
    assert "left" in d.issue("centre_on_plane_E").message


def test_centres_off_plane_E_are_ok():
    X = general_points(6)
    centres = (_object_affine(X[:4], CL), np.r_[1.0, _object_affine(X[:4], CR)])  # affine, homog.
    assert diagnose(X, centres=centres).ok


# --- coplanar points -----------------------------------------------------------------------


def _plane_points(seed, n):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-1, -1, 0], [1, 1, 0], (n, 3))
    X[:, 2] = 0.2 * X[:, 0] + 0.1 * X[:, 1]
    return X


def test_all_points_coplanar():
    d = diagnose(_plane_points(7, 10))
    issue = d.issue("coplanar_points")
    assert not d and issue.severity == "critical"
    assert "off the plane" in issue.message
    assert d.rank == 6 and d.conditioning < 1e-9


def test_severity_follows_the_errata_thresholds_of_the_conditioning_figure():
    """ERRATA guide item 6: σ8/σ1 < 1e-9 is critical, < 1e-3 weak. Six coplanar points plus two lifted off the
    plane by eps sweep the figure through both thresholds (it scales with eps)."""
    bands = {"critical": 0, "weak": 0, None: 0}
    for eps in np.logspace(-11, np.log10(0.6), 25):
        X = _plane_points(8, 8)
        X[6, 2] += eps
        X[7, 2] -= 0.8 * eps
        d = diagnose(X, basic=(0, 1, 2, 6))
        config = [i for i in d.issues if i.code in ("coplanar_points", "critical_surface", "points_on_conic")]
        severity = config[0].severity if config else None
        expected = "critical" if d.conditioning < 1e-9 else "weak" if d.conditioning < 1e-3 else None
        assert severity == expected, (eps, d.conditioning, d.codes)
        assert bool(d) == (expected != "critical")
        bands[expected] += 1
    assert min(bands.values()) >= 2, bands  # every band, including 1e-12..1e-9 and 1e-9..1e-3, was visited


def test_seven_coplanar_plus_one():
    X = _plane_points(8, 8)
    X[7, 2] += 0.5
    d = diagnose(X)
    assert not d and d.issue("coplanar_points").severity == "critical"
    assert "row 7" in d.issue("coplanar_points").message
    assert d.rank == 7


def test_six_coplanar_plus_two_is_regular():
    # "at least two of the correlation points have to be situated outside the plane" (2.3)
    X = _plane_points(8, 8)
    X[6, 2] += 0.5
    X[7, 2] -= 0.4
    d = diagnose(X, basic=(0, 1, 2, 6))                     # G3 off the plane
    assert d.ok and d.rank == 8 and "coplanar_points" not in d.codes
    # with G3 in the plane of G0, G1, G2 the frame itself is degenerate
    assert diagnose(X).code == "g3_in_basic_plane"


# --- conic ---------------------------------------------------------------------------------


def _conic_points(seed):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, 2 * np.pi, 6)
    ellipse = np.column_stack([0.8 * np.cos(th), 0.6 * np.sin(th) + 0.1, np.zeros(6)])
    return np.vstack([ellipse, [[0.2, 0.1, 0.7], [-0.3, 0.4, 0.5]]])


@pytest.mark.parametrize("seed", range(3))
def test_six_coplanar_points_on_a_conic(seed):
    d = diagnose(_conic_points(seed))
    assert not d and d.issue("points_on_conic").severity == "critical"


@pytest.mark.parametrize("seed", range(3))
def test_moving_one_point_off_the_conic_restores_regularity(seed):
    X = _conic_points(seed)
    X[3, 0] += 0.05                                        # 0.05 off the ellipse, in its plane
    d = diagnose(X, basic=(0, 1, 2, 6))                     # G3 off the plane
    assert d.ok and d.conditioning > 1e-9 and "points_on_conic" not in d.codes


def test_regular_2x3_raster_lies_on_a_degenerate_conic():
    # the paper's "Gruber raster" remark: two lines are a conic
    raster = np.array([[x, y, 0.0] for x in (-0.6, 0.0, 0.6) for y in (-0.5, 0.5)])
    d = diagnose(np.vstack([raster, [[0.2, 0.1, 0.7], [-0.3, 0.4, 0.5]]]))
    assert not d and "points_on_conic" in d.codes


# --- critical surface ----------------------------------------------------------------------


def _cylinder_points(seed, n=8):
    # vertical cylinder through both centres: circle through (±0.5, 0) with centre (0, 0.3)
    rng = np.random.default_rng(seed)
    r = np.hypot(0.5, 0.3)
    th = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([r * np.cos(th), 0.3 + r * np.sin(th), rng.uniform(0, 1, n)])


@pytest.mark.parametrize("seed", range(3))
def test_points_and_centres_on_a_cylinder(seed):
    d = diagnose(_cylinder_points(seed))
    issue = d.issue("critical_surface")
    assert not d and issue.severity == "critical"
    assert "ruled quadric" in issue.message and issue.figure < 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_moving_one_point_off_the_cylinder_restores_regularity(seed):
    X = _cylinder_points(seed)
    X[5, :2] *= 1.3                                        # radially off the cylinder
    d = diagnose(X)
    assert d.ok and d.conditioning > 1e-9


def test_more_points_on_the_cylinder_stay_critical():
    d = diagnose(_cylinder_points(4, n=14))
    assert not d and d.issue("critical_surface").severity == "critical"


# --- noisy measurements (σ8/σ9) ------------------------------------------------------------


def noisy(X, sigma, seed):
    rng = np.random.default_rng(seed)
    return [p + rng.normal(0.0, sigma, p.shape) for p in pixels(X)]


@pytest.mark.parametrize("seed", range(3))
def test_noisy_general_configuration_is_ok(seed):
    d = diagnose_configuration(*noisy(general_points(2, 14), 0.5, seed))
    assert d.ok and d.issues == []
    assert d.noise_ratio > 10 and d.surface_p_value < critical.SURFACE_OK_P


@pytest.mark.parametrize("seed", range(3))
def test_noisy_coplanar_points_are_detected(seed):
    # with 0.5 px noise σ8/σ1 is no longer tiny, but σ8 is not significantly above its noise level: the test of
    # "critical" is not rejected at α = 0.01 (critical.surface_p_value, SURFACE_CRITICAL_P)
    d = diagnose_configuration(*noisy(_plane_points(7, 12), 0.5, seed))
    assert d.surface_p_value > critical.SURFACE_CRITICAL_P
    assert d.conditioning > 1e-9
    assert "coplanar_points" in d.codes


@pytest.mark.parametrize("seed", range(3))
def test_noisy_eleven_coplanar_plus_one(seed):
    X = _plane_points(8, 12)
    X[11, 2] += 0.5
    d = diagnose_configuration(*noisy(X, 0.5, seed))
    assert "coplanar_points" in d.codes


@pytest.mark.parametrize("seed", range(3))
def test_noisy_cylinder_is_a_critical_surface(seed):
    d = diagnose_configuration(*noisy(_cylinder_points(1, 12), 0.5, seed))
    assert "critical_surface" in d.codes and "coplanar_points" not in d.codes


def test_exact_data_has_no_noise_ratio():
    assert diagnose(general_points(2, 14)).noise_ratio is None
    assert diagnose(general_points(2, 8)).noise_ratio is None


# --- input --------------------------------------------------------------------------------


def test_bad_input_is_a_diagnosis_not_an_exception():
    d = diagnose_configuration(np.zeros((8, 2)), np.zeros((7, 2)))
    assert not d and d.codes == ["bad_input"]
    d = diagnose_configuration(np.full((8, 2), np.nan), np.zeros((8, 2)))
    assert not d and d.codes == ["bad_input"]
    d = diagnose_configuration(np.zeros((8, 2)), np.zeros((8, 2)), basic=None)
    assert not d and "coincident_points" in d.codes
    d = diagnose_configuration(*pixels(general_points(1)), basic=(0, 1, 99))
    assert not d and d.codes == ["bad_input"]
    d = diagnose(general_points(1), centres=([np.nan, 0, 1], [0.2, 0.3, 3.0]))
    assert not d and d.codes == ["bad_input"]
    d = diagnose(general_points(1), centres=([1.0, 2.0], [0.2, 0.3, 3.0]))
    assert not d and d.codes == ["bad_input"]


def test_diagnosis_names_its_first_critical_issue():
    d = diagnose(_plane_points(7, 10))
    assert d.code == "coplanar_points" and "off the plane" in d.message
    assert diagnose(general_points(2, n=14)).code == ""


def test_diagnosis_serialises():
    d = diagnose(_plane_points(7, 10))
    out = d.to_dict()
    assert out["ok"] is False and out["issues"][-1]["code"] == "coplanar_points"
    assert all(np.isfinite(i["figure"]) for i in out["issues"] if i["figure"] is not None)
