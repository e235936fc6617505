"""The whole stereo pipeline on pixels: the paper's numbers, seeded synthetic scenes, every failure class."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apdesk.core.stereo import solve_stereo
from apdesk.demo import build_demo
from apdesk.demo import paper_example as pe
from apdesk.demo.resources import merton_project_path, paper_project_path
from apdesk.io.project_file import load_project
from apdesk.project.model import Point, Project
from apdesk.project.solve import solve_points, solve_project

# Section 4, item c (points 1..8), printed to 8 decimals, and the epipoles to 5.
PAPER_Z = np.array([[0.00000000, -0.97340074, -0.13114018],
                    [1.00000000, -0.02659926, 0.07973035],
                    [0.13112327, -0.08096187, 0.00001691]])
PAPER_EPIPOLE_LEFT = (1.64746, -12.56421)
PAPER_EPIPOLE_RIGHT = (1.61706, -12.00280)
# item d (y_A = (-1, 0.5, 3.5))
PAPER_MU_LEFT = (0.6898293, 0.6898293, 0.6591033)
PAPER_MU_RIGHT = (0.7086797, 0.6897404, 0.6803561)
PAPER_CENTRE_LEFT = (-1.0679613, -0.2268166, 4.1115155)
PAPER_CENTRE_RIGHT = (-0.9762202, 0.7543148, 3.2860293)
# item e, relative model (7 decimals)
PAPER_MODEL = {"3": (0.6355543, 0.1373416, 0.1130328), "6": (0.5455624, 0.7504735, -0.5058402),
               "7": (0.7668908, 0.8542391, -0.4772471), "8": (0.6366276, 0.5883781, 0.3465757),
               "11": (0.0034507, 0.0032510, 0.0271793), "13": (0.0108103, 0.5637081, 0.4309463),
               "16": (0.7413441, 0.6342413, 0.0293453)}
PAPER_Z_N = 0.12145642
REQUIRED_KEYS = {"ok", "points_used", "Z", "F", "epipole_left", "epipole_right", "rms_epipolar_px", "residuals",
                 "relative_orientation", "model", "normal_case"}


def _arrays(points):
    ids = [p.id for p in points]
    roles = [p.role for p in points]
    left = [p.left for p in points]
    right = [p.right for p in points]
    return ids, roles, left, right


# ------------------------------------------------------------------ the paper's example
@pytest.fixture(scope="module")
def paper_solution():
    return solve_project(load_project(paper_project_path()))


def test_paper_project_reproduces_item_c(paper_solution):
    sol = paper_solution
    assert sol, sol.error_message
    assert sol.Z[1, 0] == 1.0
    np.testing.assert_allclose(sol.Z, PAPER_Z, rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(sol.epipole_left_affine, PAPER_EPIPOLE_LEFT, rtol=0, atol=1e-5)
    np.testing.assert_allclose(sol.epipole_right_affine, PAPER_EPIPOLE_RIGHT, rtol=0, atol=1e-5)
    assert sol.rms_epipolar_px < 1e-9 and sol.points_used == 14


def test_paper_project_reproduces_items_d_e_and_z_N(paper_solution):
    sol = paper_solution
    assert not sol.axis_point_chosen
    np.testing.assert_allclose(sol.axis_point, pe.AXIS_POINT)
    ro = sol.relative_orientation
    np.testing.assert_allclose(ro.mu_left, PAPER_MU_LEFT, rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro.mu_right, PAPER_MU_RIGHT, rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro.centre_left, PAPER_CENTRE_LEFT, rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro.centre_right, PAPER_CENTRE_RIGHT, rtol=0, atol=1.5e-7)
    model = dict(zip(sol.model_ids, sol.model_y))
    for pid, y in PAPER_MODEL.items():
        np.testing.assert_allclose(model[pid], y, rtol=0, atol=1.5e-7, err_msg=f"point {pid}")
    for role, pid in pe.BASIC_POINTS.items():  # the basic points keep their canonical coordinates
        expected = {"G0": (0, 0, 0), "G1": (1, 0, 0), "G2": (0, 1, 0), "G3": (0, 0, 1)}[role]
        np.testing.assert_allclose(model[pid], expected, rtol=0, atol=1e-9)
    assert sol.normal_case.method == "3.3"
    assert sol.normal_case.z_N == pytest.approx(PAPER_Z_N, abs=1.5e-8)
    # item i as printed, with E42: τ'2 = 1.07959116, τ''1 = 0.97340074, τ''2 = 1.07973035 (the printed
    # 1.07959100, 0.97340080, 1.07973000 contradict the first rows of the paper's own T', T'')
    np.testing.assert_allclose(sol.normal_case.tau_left, [1.0, 1.07959116], rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(sol.normal_case.tau_right, [0.97340074, 1.07973035], rtol=0, atol=1.5e-8)


def test_paper_points_1_to_8_alone_give_the_same_Z():
    points = [p for p in load_project(paper_project_path()).points if p.id in pe.CORRELATION_POINTS]
    sol = solve_points(points, axis_point=pe.AXIS_POINT)
    assert sol and sol.points_used == 8
    np.testing.assert_allclose(sol.Z, PAPER_Z, rtol=0, atol=1.5e-8)


def test_Z_does_not_depend_on_the_pixel_affinity(paper_solution):
    points = load_project(paper_project_path()).points
    rng = np.random.default_rng(7)
    A_l = np.array([[1.3, 0.2], [-0.1, 0.8]]) + rng.normal(0, 0.05, (2, 2))
    A_r = np.array([[0.7, -0.15], [0.05, 1.2]])
    moved = [Point(p.id, p.role, tuple(A_l @ p.left + [40.0, -7.0]), tuple(A_r @ p.right + [-3.0, 120.0]))
             for p in points]
    sol = solve_points(moved, axis_point=pe.AXIS_POINT)
    assert sol
    np.testing.assert_allclose(sol.Z, paper_solution.Z, atol=1e-10)


def test_rebuilt_paper_points_match_the_stored_csv():
    from apdesk.demo.resources import paper_points_csv_path
    from apdesk.io.points_csv import read_points_csv

    assert read_points_csv(paper_points_csv_path()) == build_demo.paper_points()


# ------------------------------------------------------------------ the Merton pair
def test_merton_demo_is_consistent_to_a_fraction_of_a_pixel():
    project = load_project(merton_project_path())
    sol = solve_project(project)
    assert sol, sol.error_message
    assert sol.points_used == 44
    assert sol.rms_epipolar_px < 0.5
    assert sol.rms_excluded_px is not None and sol.rms_excluded_px < 1.0  # held-out check points
    checks = {p.id for p in project.points if p.check}
    assert len(checks) == 6 and not checks & set(sol.used_ids)
    assert checks <= set(sol.residual_ids)
    assert sol.axis_point_chosen and np.all(np.isfinite(sol.model_y))
    json.dumps(sol.to_json_dict(), allow_nan=False)


# ------------------------------------------------------------------ seeded synthetic scenes
def _look_at(centre, target, up=(0.0, 0.0, 1.0)):
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.array([x, y, z])


def _camera(centre, R, f=900.0, pp=(512.0, 384.0), skew=0.0, aspect=1.0):
    K = np.array([[f, skew, pp[0]], [0.0, f * aspect, pp[1]], [0.0, 0.0, 1.0]])
    return K @ np.column_stack([R, -R @ np.asarray(centre, float)])


def _project(P, X):
    h = np.column_stack([X, np.ones(len(X))]) @ P.T
    return h[:, :2] / h[:, 2:]


def _scene(seed, n=30, normal_case=False):
    """Basic points G0..G3 (a tetrahedron) and n-4 tie points in a box, two cameras looking at them."""
    rng = np.random.default_rng(seed)
    basic = np.array([[-4.0, -3.0, 0.0], [4.0, -3.5, 0.5], [-3.5, 3.0, 0.3], [0.5, 0.0, 4.0]]) + rng.normal(0, 0.3,
                                                                                                         (4, 3))
    X = np.vstack([basic, rng.uniform([-5, -4, -1], [5, 4, 4], (n - 4, 3))])
    if normal_case:  # same orientation, base along the camera x axis: epipoles at infinity
        R = _look_at(np.array([0.0, 0.0, 20.0]), np.array([0.0, 0.0, 0.0]), up=(0.0, 1.0, 0.0))
        Pl = _camera(np.array([-2.0, 0.0, 20.0]), R)
        Pr = _camera(np.array([2.0, 0.0, 20.0]), R)
    else:
        cl = np.array([-6.0, -14.0, 9.0]) + rng.normal(0, 0.5, 3)
        cr = np.array([5.0, -15.0, 8.0]) + rng.normal(0, 0.5, 3)
        Pl = _camera(cl, _look_at(cl, rng.normal(0, 0.5, 3)), skew=2.0)
        Pr = _camera(cr, _look_at(cr, rng.normal(0, 0.5, 3)), f=1000.0, aspect=1.02)
    ids = [f"p{i}" for i in range(n)]
    roles = ["G0", "G1", "G2", "G3"] + [None] * (n - 4)
    return ids, roles, _project(Pl, X), _project(Pr, X), X, Pl, Pr


def _barycentric(y):
    return np.column_stack([1.0 - y.sum(axis=1), y])


def _assert_projectively_equivalent(y_model, y_true, tol):
    """A projectivity fixing G0..G3 acts on barycentric coordinates as diag(h): Ȳ_ij ∝ h_j Y_ij."""
    ratio = _barycentric(y_model) / _barycentric(y_true)
    ratio = ratio / ratio[:, :1]
    spread = np.ptp(ratio, axis=0) / np.abs(np.median(ratio, axis=0))
    assert np.all(spread < tol), spread


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_synthetic_scene_exact_recovery(seed):
    ids, roles, xl, xr, X, Pl, Pr = _scene(seed)
    sol = solve_stereo(ids, roles, xl, xr)
    assert sol, sol.error_message
    assert sol.rms_epipolar_px < 1e-6
    # the epipoles are the images of the other centre
    cl, cr = (np.linalg.svd(P)[2][-1] for P in (Pl, Pr))
    el = Pl @ cr
    er = Pr @ cl
    np.testing.assert_allclose(sol.epipole_left_pixel, el[:2] / el[2], rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(sol.epipole_right_pixel, er[:2] / er[2], rtol=1e-6, atol=1e-4)
    # the relative model is the object's affine coordinates up to a projectivity fixing G0..G3
    G = X[:4]
    y_true = np.linalg.solve(np.column_stack([G[1] - G[0], G[2] - G[0], G[3] - G[0]]), (X - G[0]).T).T
    _assert_projectively_equivalent(sol.model_y[4:], y_true[4:], 1e-6)
    json.dumps(sol.to_json_dict(), allow_nan=False)


def test_epipoles_at_infinity_are_reported_homogeneously():
    ids, roles, xl, xr, *_ = _scene(3, normal_case=True)
    sol = solve_stereo(ids, roles, xl, xr)
    assert sol, sol.error_message
    assert sol.epipole_left_affine is None and sol.epipole_right_affine is None
    assert sol.epipole_left_pixel is None and sol.epipole_right_pixel is None
    assert abs(sol.epipole_left[0]) < 1e-9 and abs(sol.epipole_right[0]) < 1e-9
    out = sol.to_json_dict()
    assert out["epipole_left"]["affine"] is None and out["epipole_left"]["pixel"] is None
    assert len(out["epipole_left"]["homogeneous"]) == 3
    text = json.dumps(out, allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text


def test_noisy_scene_residuals_are_at_the_noise_level():
    ids, roles, xl, xr, *_ = _scene(11, n=60)
    rng = np.random.default_rng(5)
    sol = solve_stereo(ids, roles, xl + rng.normal(0, 0.5, xl.shape), xr + rng.normal(0, 0.5, xr.shape))
    assert sol
    # a point's distance from the line of its noisy partner mixes the noise of both images: ≈ 0.5·√2 px
    assert 0.4 < sol.rms_epipolar_px < 0.9


def test_check_points_are_excluded_but_reported():
    ids, roles, xl, xr, *_ = _scene(4, n=20)
    xl = xl.copy()
    xl[10] += (0.0, 25.0)  # a blunder, declared a check point
    sol = solve_stereo(ids, roles, xl, xr, exclude=["p10"])
    assert sol and "p10" not in sol.used_ids and sol.points_used == 19
    dl, dr = sol.residual_of("p10")
    assert dl > 5.0 and dr > 5.0
    assert sol.rms_epipolar_px < 1e-6 and sol.rms_excluded_px > 5.0
    residuals = {r["id"]: r for r in sol.to_json_dict()["residuals"]}
    assert residuals["p10"]["used"] is False


def test_exactly_eight_points_are_enough_and_seven_are_not():
    ids, roles, xl, xr, *_ = _scene(5, n=8)
    assert solve_stereo(ids, roles, xl, xr)
    sol = solve_stereo(ids[:7], roles[:7], xl[:7], xr[:7])
    assert not sol and sol.error_code == "too_few_points" and "7" in sol.error_message


def test_points_measured_in_one_image_only_are_left_out():
    ids, roles, xl, xr, *_ = _scene(6, n=12)
    left = [tuple(p) for p in xl]
    right = [tuple(p) for p in xr]
    right[9] = None
    sol = solve_stereo(ids, roles, left, right)
    assert sol and sol.points_used == 11 and "p9" not in sol.residual_ids
    assert any("one image" in w for w in sol.warnings)
    right[8] = right[10] = right[11] = None  # now only 8 paired
    assert solve_stereo(ids, roles, left, right)
    right[7] = None
    assert solve_stereo(ids, roles, left, right).error_code == "too_few_points"


def _failure(ids, roles, xl, xr, **kw):
    sol = solve_stereo(ids, roles, xl, xr, **kw)
    assert not sol
    assert sol.error_message
    out = sol.to_json_dict()
    assert out == {"ok": False, "error": {"code": sol.error_code, "message": sol.error_message,
                                          "stage": sol.error_stage}}
    return sol.error_code


def test_every_failure_class_tests_false_with_its_code():
    ids, roles, xl, xr, X, Pl, Pr = _scene(8, n=14)
    assert _failure(ids, ["G0", "G1", "G2", None] + roles[4:], xl, xr) == "missing_basic_point"
    right = [tuple(p) for p in xr]
    right[3] = None
    assert _failure(ids, roles, [tuple(p) for p in xl], right) == "missing_basic_point"
    assert _failure(ids[:-1] + ["p0"], roles, xl, xr) == "duplicate_id"
    assert _failure(ids, roles[:-1] + ["G1"], xl, xr) == "duplicate_role"
    assert _failure(ids, roles[:-1] + ["G9"], xl, xr) == "bad_role"
    dup_l, dup_r = xl.copy(), xr.copy()
    dup_l[13], dup_r[13] = dup_l[12], dup_r[12]
    assert _failure(ids, roles, dup_l, dup_r) == "duplicate_point"
    col = xl.copy()
    col[2] = col[0] + 0.5 * (col[1] - col[0])  # G2 on the line G0G1
    assert _failure(ids, roles, col, xr) == "collinear_basic_points"
    same = xr.copy()
    same[1] = same[0]
    assert _failure(ids, roles, xl, same) == "coincident_basic_points"
    half = xl.copy()
    half[5, 1] = np.nan
    assert _failure(ids, roles, half, xr) == "half_coordinate"
    inf = xl.copy()
    inf[5, 0] = np.inf
    assert _failure(ids, roles, inf, xr) == "bad_coordinate"
    assert _failure(ids, roles, xl[:-1], xr) == "bad_input"
    assert _failure(ids, roles, xl, xr, exclude=["p2"]) == "excluded_basic_point"
    assert _failure(ids, roles, xl, xr, axis_point=[np.nan, 0, 1]) == "bad_axis_point"


def test_all_points_in_one_plane_is_a_degenerate_configuration():
    rng = np.random.default_rng(2)
    ids, roles, *_ , Pl, Pr = _scene(9, n=20)
    X = np.column_stack([rng.uniform(-5, 5, 20), rng.uniform(-4, 4, 20), np.zeros(20)])
    assert _failure(ids, roles, _project(Pl, X), _project(Pr, X)) == "coplanar_points"
    X[3, 2], X[7, 2] = 3.0, -2.0  # G3 and one more point off the plane: regular again
    assert solve_stereo(ids, roles, _project(Pl, X), _project(Pr, X))


def test_g3_on_a_plane_through_the_left_centre_and_G0_G2_is_refused():
    ids, roles, xl, xr, X, Pl, Pr = _scene(10, n=14)
    cl = np.linalg.svd(Pl)[2][-1]
    cl = cl[:3] / cl[3]
    X = X.copy()
    X[3] = X[0] + 0.5 * (X[2] - X[0]) + 0.3 * (cl - X[0])  # image of G3 on the line G0G2: u'31 = 0
    code = _failure(ids, roles, _project(Pl, X), _project(Pr, X))
    assert code == "g3_coplanar"


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_garbage_never_raises_and_never_gives_nan(data):
    n = data.draw(st.integers(0, 14))
    coords = st.one_of(st.none(), st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)))
    ids = data.draw(st.lists(st.sampled_from([f"q{i}" for i in range(16)]), min_size=n, max_size=n))
    roles = data.draw(st.lists(st.sampled_from([None, "G0", "G1", "G2", "G3"]), min_size=n, max_size=n))
    left = data.draw(st.lists(coords, min_size=n, max_size=n))
    right = data.draw(st.lists(coords, min_size=n, max_size=n))
    sol = solve_stereo(ids, roles, left, right)
    text = json.dumps(sol.to_json_dict(), allow_nan=False)
    assert ("ok\": true" in text) == bool(sol)


def test_solve_project_uses_the_axis_point_setting_and_rejects_a_bad_one():
    project = load_project(paper_project_path())
    project.settings["axis_point"] = [-1.5, 0.25, 3.0]
    sol = solve_project(project)
    assert sol and np.allclose(sol.axis_point, [-1.5, 0.25, 3.0])
    project.settings["axis_point"] = "nowhere"
    sol = solve_project(project)
    assert not sol and sol.error_code == "bad_setting"
    del project.settings["axis_point"]
    sol = solve_project(project)
    assert sol and sol.axis_point_chosen
    # any axis point gives the same correlation
    np.testing.assert_allclose(sol.Z, PAPER_Z, rtol=0, atol=1.5e-8)


def test_to_json_dict_has_the_issue_keys(paper_solution):
    out = paper_solution.to_json_dict()
    assert REQUIRED_KEYS <= set(out)
    assert set(out["relative_orientation"]) >= {"axis_point", "mu_left", "mu_right", "center_left", "center_right"}
    assert set(out["normal_case"]) >= {"method", "z_N", "tau_left", "tau_right", "T_left", "T_right"}
    assert set(out["epipole_left"]) >= {"homogeneous", "affine", "pixel"}
    assert out["points_used"] == 14 and len(out["model"]) == 14 and len(out["residuals"]) == 14
    json.dumps(out, allow_nan=False)


def test_empty_project_fails_cleanly():
    sol = solve_project(Project())
    assert not sol and sol.error_code == "missing_basic_point"


def test_a_failed_normal_case_is_a_warning_and_the_rest_stands():
    # line G0G1 parallel to the base: its image passes through both epipoles, z10 = z01 = 0 (no 3.3 normal case)
    ids, roles, _, _, X, Pl, Pr = _scene(4, n=20)
    cl, cr = (np.linalg.svd(P)[2][-1] for P in (Pl, Pr))
    base = cr[:3] / cr[3] - cl[:3] / cl[3]
    X = X.copy()
    X[1] = X[0] + 6.0 * base / np.linalg.norm(base)
    sol = solve_stereo(ids, roles, _project(Pl, X), _project(Pr, X))
    assert sol, sol.error_message
    assert not sol.normal_case and sol.normal_case.error_code == "no_normal_case"
    assert any("normal case" in w for w in sol.warnings)
    assert sol.rms_epipolar_px < 1e-6 and sol.model_y is not None and sol.relative_orientation is not None
    out = json.loads(json.dumps(sol.to_json_dict(), allow_nan=False))
    assert out["ok"] and out["normal_case"] is None and out["relative_orientation"]["mu_left"]
    from apdesk.cli.solve import format_report
    assert "Normal case (3.3): none" in format_report(sol, "scene")


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_noisy_coplanar_scene_is_named_not_solved(seed):
    # 19 points on a plane + G3 off it, 0.3 px noise: σ8/σ1 is no longer tiny, but Z only fits the noise
    rng = np.random.default_rng(seed)
    *_, Pl, Pr = _scene(seed, n=10)
    X = np.column_stack([rng.uniform(-5, 5, 20), rng.uniform(-4, 4, 20), np.zeros(20)])
    X[3, 2] = 3.0
    ids, roles = [f"q{i}" for i in range(20)], ["G0", "G1", "G2", "G3"] + [None] * 16
    xl = _project(Pl, X) + rng.normal(0, 0.3, (20, 2))
    xr = _project(Pr, X) + rng.normal(0, 0.3, (20, 2))
    sol = solve_stereo(ids, roles, xl, xr)
    assert not sol and sol.error_code in ("coplanar_points", "critical_surface")


def test_basic_points_on_correlation_satisfy_F_and_move_by_about_their_residual():
    from apdesk.core.correlation import basic_points_on_correlation, epipolar_distances

    ids, roles, xl, xr, *_ = _scene(12, n=30)
    rng = np.random.default_rng(12)
    xl, xr = xl + rng.normal(0, 0.5, xl.shape), xr + rng.normal(0, 0.5, xr.shape)
    sol = solve_stereo(ids, roles, xl, xr)
    assert sol
    fl, fr = basic_points_on_correlation(sol.F, xl[:4], xr[:4])
    hl, hr = np.column_stack([fl, np.ones(4)]), np.column_stack([fr, np.ones(4)])
    assert np.abs(np.sum((hl @ sol.F) * hr, axis=1)).max() < 1e-9 * np.abs(hl).max()
    d_left, d_right = epipolar_distances(sol.F, xl[:4], xr[:4])
    moved = np.hypot(*(fl - xl[:4]).T) + np.hypot(*(fr - xr[:4]).T)
    # the pair moves by its epipolar residual split between the two images (first order)
    np.testing.assert_allclose(moved, np.maximum(d_left, d_right), rtol=0.5, atol=1e-6)
    assert moved.max() < 2.0


@pytest.mark.parametrize("seed", range(6))
def test_the_gauge_of_a_compactness_tie_is_not_decided_by_rounding(seed):
    # tie points near G0: both gauges' models are bounded by the basic points (max |y| = 1), a tie
    from apdesk.core import relative_orientation as rel

    ids, roles, _, _, X, Pl, Pr = _scene(seed, n=12)
    rng = np.random.default_rng(seed)
    G = X[:4]
    X = X.copy()
    X[4:] = G[0] + rng.uniform(0.02, 0.12, (8, 3)) @ (G[1:] - G[0])  # affine y in (0.02, 0.36)
    sol = solve_stereo(ids, roles, _project(Pl, X), _project(Pr, X))
    assert sol and sol.axis_point_chosen
    assert np.abs(sol.model_y).max() == pytest.approx(1.0, abs=1e-9)
    w_l, w_r = sol.epipole_left / np.linalg.norm(sol.epipole_left), sol.epipole_right / np.linalg.norm(sol.epipole_right)
    r = rel.gauge_invariants(w_l, w_r, sol.u_left[3], sol.u_right[3])
    np.testing.assert_allclose(sol.relative_orientation.mu_left, rel._gauge_mu_left(r, rel.MU_REFERENCE), rtol=1e-9)


def _merton_subset(n, misclick=None):
    """The first n points of the demo's measured set (G0..G3 first); optionally one point's right y + 8 px."""
    from apdesk.demo.resources import merton_points_csv_path
    from apdesk.io.points_csv import read_points_csv

    points = [p for p in read_points_csv(merton_points_csv_path()) if not p.check][:n]
    ids = [p.id for p in points]
    xl = np.array([p.left for p in points])
    xr = np.array([p.right for p in points])
    if misclick is not None:
        xr[ids.index(misclick), 1] += 8.0
    return ids, [p.role for p in points], xl, xr


def test_exactly_eight_real_points_solve_with_a_warning_not_a_refusal():
    # with 8 points there is no redundancy to confirm a noise-level plane / quadric finding (user test, Merton)
    sol = solve_stereo(*_merton_subset(8))
    assert sol, sol.error_message
    assert any("12 or more" in w for w in sol.warnings)


def test_one_misclick_is_named_not_called_a_critical_surface():
    # 12 real points, one 8 px mis-click: the solve stands and the warning names the point
    clean = solve_stereo(*_merton_subset(12))
    assert clean and clean.rms_epipolar_px < 1.0
    sol = solve_stereo(*_merton_subset(12, misclick="M200"))
    assert sol, sol.error_message
    assert any("point M200 does not fit the others" in w for w in sol.warnings)
