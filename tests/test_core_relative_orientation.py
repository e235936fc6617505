"""Relative orientation (2.4, eqs. 2.3.0–2.3.3), the axis-point rule and intersection (2.3.4)."""

import numpy as np
import pytest

from apdesk.core import affine, correlation, epipoles, projective, relative_orientation as rel
from apdesk.demo import paper_example as pe
from test_core_correlation import make_scene, project, scene_affine


def fit_projectivity(source, target):
    """3-D projectivity (4 x 4, 1-first) from >= 5 point pairs by homogeneous least squares (DLT)."""
    rows = []
    for s, t in zip(source, target):
        sh = np.r_[1.0, s]
        th = np.r_[1.0, t]
        for i in range(1, 4):  # t_i (m0 . s) - (m_i . s) = 0
            row = np.zeros(16)
            row[0:4] = th[i] * sh
            row[4 * i:4 * i + 4] = -sh
            rows.append(row)
    _, _, vt = np.linalg.svd(np.array(rows))
    return vt[-1].reshape(4, 4)


def apply(M, y):
    h = np.column_stack([np.ones(len(y)), y]) @ M.T
    return h[:, 1:] / h[:, :1]


def solve_scene(scene, axis_point="auto", xl=None, xr=None, exclude=()):
    ul, ur, _, _ = scene_affine(scene, xl, xr)
    use = np.setdiff1d(np.arange(len(ul)), exclude)
    Z = correlation.correlation_from_points(ul[use], ur[use])
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    if isinstance(axis_point, str):
        axis_point = rel.choose_axis_point(w_l, w_r, ul[3], ur[3], ul, ur)
    ro = rel.relative_orientation(w_l, w_r, ul[3], ur[3], axis_point)
    y_bar, residual = rel.intersect(ro, ul, ur)
    y_true = affine.object_affine_from_cartesian(scene["X"], scene["X"][:4])
    return {"ul": ul, "ur": ur, "w": (w_l, w_r), "ro": ro, "y_bar": y_bar, "residual": residual, "y": y_true}


def test_homogeneous_form_equals_closed_forms_on_random_pairs():
    rng = np.random.default_rng(7)
    for _ in range(10):
        s = solve_scene(make_scene(rng))
        ro, (w_l, w_r) = s["ro"], s["w"]
        mu_l = rel.left_bundle_closed_form(w_l[1:], ro.u3_left, ro.axis_point)
        mu_r = rel.right_bundle_closed_form(w_r[1:], ro.u3_right, ro.axis_point, ro.centre_left)
        assert np.allclose(mu_l, ro.mu_left, rtol=1e-10, atol=1e-12)
        assert np.allclose(mu_r, ro.mu_right, rtol=1e-9, atol=1e-11)
        assert ro.mu_left[0] == ro.mu_left[1]


def test_both_mu3_equations_of_2_3_3_agree():
    """The identity after (2.3.3): μ''3 from the μ''1 and from the μ''2 interdependence coincide."""
    s = solve_scene(make_scene(np.random.default_rng(8)))
    ro, (_, w_r) = s["ro"], s["w"]
    u01, u02 = w_r[1:]
    u31, u32 = ro.u3_right
    a, b = ro.axis_point, ro.centre_left
    a0, b0 = 1 - a.sum(), 1 - b.sum()
    c1 = u01 * (1 - u32) - u31 * (1 - u02)
    c2 = u02 * (1 - u31) - u32 * (1 - u01)
    mu3_from_1 = u01 * (b0 * a[0] - a0 * b[0]) / (c1 * (a[2] * b[0] - b[2] * a[0]))
    mu3_from_2 = u02 * (b0 * a[1] - a0 * b[1]) / (c2 * (a[2] * b[1] - b[2] * a[1]))
    assert abs(mu3_from_1 - mu3_from_2) < 1e-10 and abs(mu3_from_1 - ro.mu_right[2]) < 1e-10


def test_bundles_project_axis_point_and_centres_to_the_epipoles():
    s = solve_scene(make_scene(np.random.default_rng(9)))
    ro, (w_l, w_r) = s["ro"], s["w"]
    for M, point, w in ((ro.M_star_left, ro.axis_point, w_l), (ro.M_star_right, ro.axis_point, w_r),
                        (ro.M_star_right, ro.centre_left, w_r), (ro.M_star_left, ro.centre_right, w_l)):
        h = projective.project_to_image_homogeneous(M, point[None])[0]
        assert np.linalg.norm(np.cross(h / np.linalg.norm(h), w / np.linalg.norm(w))) < 1e-9
    # the basic points are reproduced by both bundles (they define the frame)
    e = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    assert np.allclose(projective.project_to_image(ro.M_star_left, e)[3], ro.u3_left, rtol=0, atol=1e-12)
    assert np.allclose(projective.project_to_image(ro.M_star_right, e)[:3], [[0, 0], [1, 0], [0, 1]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("normal", [False, True])
def test_relative_model_is_projectively_equivalent_to_the_truth(normal):
    rng = np.random.default_rng(10 + normal)
    for _ in range(5):
        s = solve_scene(make_scene(rng, normal=normal))
        if normal:
            assert abs(s["w"][0][0]) < 1e-9 and abs(s["w"][1][0]) < 1e-9  # epipoles at infinity
        M = fit_projectivity(s["y_bar"][:5], s["y"][:5])
        assert np.abs(apply(M, s["y_bar"]) - s["y"]).max() < 1e-9
        assert s["residual"].max() < 1e-10


@pytest.mark.parametrize("normal", [False, True])
def test_axis_point_rule_is_well_conditioned(normal):
    """The documented rule: finite centres away from E, all μ > 0, a compact model.

    The paper's fixed y_A = (-1, 0.5, 3.5) on the same scenes: negative μ (the plane at
    infinity cuts the model) and model points far away.
    """
    rng = np.random.default_rng(30 + normal)
    paper_sizes = []
    for _ in range(6):
        scene = make_scene(rng, normal=normal)
        s = solve_scene(scene)
        ro = s["ro"]
        for c in (ro.centre_left, ro.centre_right):
            assert abs(1 - c.sum()) > 1.0 and np.linalg.norm(c) < 50
        assert np.all(ro.mu_left > 0) and np.all(ro.mu_right > 0)
        assert np.abs(s["y_bar"]).max() < 2 * np.abs(s["y"]).max()
        paper = solve_scene(scene, axis_point=pe.AXIS_POINT)
        assert np.any(paper["ro"].mu_left < 0)
        paper_sizes.append(np.abs(paper["y_bar"]).max() / np.abs(s["y"]).max())
    assert max(paper_sizes) > 3  # ours: < 2 on every scene


def test_axis_point_rule_with_G0_nearest_the_cameras():
    """True μ > 1 (G0 nearest): the tie points select the other reference 1/0.7."""
    scene = make_scene(np.random.default_rng(40))
    X = scene["X"].copy()
    X[:4] = [[-1.0, -0.8, 1.3], [1.1, -0.9, 0.1], [-0.9, 1.0, -0.1], [-0.6, -0.4, 0.0]]
    scene = dict(scene, X=X, xl=project(scene["P_left"], X), xr=project(scene["P_right"], X))
    s = solve_scene(scene)
    assert np.abs(s["y_bar"]).max() < 1.5 * np.abs(s["y"]).max()
    M = fit_projectivity(s["y_bar"][:5], s["y"][:5])
    assert np.abs(apply(M, s["y_bar"]) - s["y"]).max() < 1e-9


def test_noisy_data_residuals_flag_a_blunder():
    rng = np.random.default_rng(12)
    scene = make_scene(rng, n_points=30)
    xl = scene["xl"] + rng.normal(0, 0.3, scene["xl"].shape)
    xr = scene["xr"] + rng.normal(0, 0.3, scene["xr"].shape)
    xr[17] += [0.0, 40.0]  # a 40 px blunder across the (roughly horizontal) epipolar lines
    s = solve_scene(scene, xl=xl, xr=xr)
    assert s["ro"].consistency > 0  # noisy: the four right-bundle conditions disagree a little
    assert int(np.argmax(s["residual"])) == 17  # the blunder is smeared into Z but still stands out
    assert np.all(np.isfinite(s["y_bar"])) and np.all(np.isfinite(s["residual"]))
    # orientation without the blunder, intersection of all points: the residual flags it clearly
    s = solve_scene(scene, xl=xl, xr=xr, exclude=[17])
    assert s["residual"][17] > 10 * np.median(np.delete(s["residual"], 17))


def test_intersection_residual_is_the_rms_of_the_four_reprojection_differences():
    """(2.3.4) residual, as documented: RMS over u'1, u'2, u''1, u''2 of u - û, with û the projection of ȳ by
    each bundle (1.3.1) — checked with project_to_image on noisy data, where the two images weigh differently."""
    rng = np.random.default_rng(21)
    scene = make_scene(rng, n_points=20)
    xl = scene["xl"] + rng.normal(0, 0.5, scene["xl"].shape)
    xr = scene["xr"] + rng.normal(0, 0.5, scene["xr"].shape)
    s = solve_scene(scene, xl=xl, xr=xr)
    ro, y_bar = s["ro"], s["y_bar"]
    d = np.hstack([s["ul"] - projective.project_to_image(ro.M_star_left, y_bar),
                   s["ur"] - projective.project_to_image(ro.M_star_right, y_bar)])  # (N, 4)
    expected = np.sqrt((d * d).mean(axis=1))
    assert expected[4:].min() > 1e-5  # noisy: the rays do not meet
    np.testing.assert_allclose(s["residual"], expected, rtol=1e-9, atol=1e-15)


def test_intersection_table_2_3_coefficients():
    """Rows of (2.3.4) against Table 2.3 as corrected by E26."""
    left, right = pe.image_affine()
    ul, ur = left["3"], right["3"]
    ro = rel.relative_orientation(*epipoles.epipoles_from_correlation(
        correlation.correlation_from_eight_points(np.array([left[i] for i in pe.CORRELATION_POINTS]),
                                                  np.array([right[i] for i in pe.CORRELATION_POINTS]))),
        left["2"], right["2"], pe.AXIS_POINT)
    A = rel.intersection_design(ro, ul[None], ur[None])[0]
    m1, m2, m3 = ro.mu_left
    n1, n2, n3 = ro.mu_right
    (a31, a32), (b31, b32) = ro.u3_left, ro.u3_right
    table = np.array([
        [ul[0] * (m1 - 1) - m1, ul[0] * (m2 - 1), ul[0] * (m3 - 1) - a31 * m3, -ul[0]],
        [ul[1] * (m1 - 1), ul[1] * (m2 - 1) - m2, ul[1] * (m3 - 1) - a32 * m3, -ul[1]],
        [ur[0] * (n1 - 1) - n1, ur[0] * (n2 - 1), ur[0] * (n3 - 1) - b31 * n3, -ur[0]],
        [ur[1] * (n1 - 1), ur[1] * (n2 - 1) - n2, ur[1] * (n3 - 1) - b32 * n3, -ur[1]],
    ])
    assert np.allclose(A[:, 1:], table[:, :3], rtol=0, atol=1e-14) and np.allclose(-A[:, 0], table[:, 3], rtol=0, atol=1e-14)


def test_error_codes():
    w = np.array([1.0, 1.6, -12.0])
    with pytest.raises(rel.RelativeOrientationError) as err:
        rel.relative_orientation(w, w, [0.0, 0.3], [0.2, 0.3], [-1, 0.5, 3.5])
    assert err.value.code == "g3_coplanar"
    with pytest.raises(rel.RelativeOrientationError) as err:
        rel.relative_orientation(w, w, [0.2, 0.3], [0.2, 0.3], [0.0, 0.0, 2.0])  # on the e3 axis
    assert err.value.code == "axis_point_degenerate"
    with pytest.raises(rel.RelativeOrientationError) as err:
        rel.relative_orientation([0, 0, 0], w, [0.2, 0.3], [0.2, 0.3], [-1, 0.5, 3.5])
    assert err.value.code == "bad_epipole"
    with pytest.raises(rel.RelativeOrientationError) as err:
        rel.relative_orientation(w, w, [0.2, 0.3], [0.2, 0.3], [np.nan, 0.5, 3.5])
    assert err.value.code == "bad_axis_point"
    assert isinstance(err.value, ValueError) and "finite" in err.value.message


def test_axis_point_rule_beats_the_fixed_paper_point_on_noisy_pairs():
    """0.5 px noise, F in pixels → Z: after the best-fitting projectivity to the truth the
    chosen gauge reconstructs better than the paper's fixed y_A, and its model stays compact."""
    rng = np.random.default_rng(5)
    errors = {"auto": [], "paper": []}
    sizes = {"auto": [], "paper": []}
    for k in range(40):
        scene = make_scene(rng, n_points=30, normal=k % 2 == 0)
        xl = scene["xl"] + rng.normal(0, 0.5, scene["xl"].shape)
        xr = scene["xr"] + rng.normal(0, 0.5, scene["xr"].shape)
        for rule, axis_point in (("auto", "auto"), ("paper", pe.AXIS_POINT)):
            s = solve_scene(scene, axis_point=axis_point, xl=xl, xr=xr)
            M = fit_projectivity(s["y_bar"], s["y"])  # all points, least squares
            errors[rule].append(np.abs(apply(M, s["y_bar"]) - s["y"]).max())
            sizes[rule].append(np.abs(s["y_bar"]).max() / np.abs(s["y"]).max())
    assert np.median(errors["auto"]) < 0.8 * np.median(errors["paper"])
    assert np.percentile(errors["auto"], 90) < np.percentile(errors["paper"], 90)
    assert max(sizes["auto"]) < 1.5 < max(sizes["paper"])
