"""Property tests (hypothesis) of the geometry core over random non-degenerate cameras."""

import numpy as np
from hypothesis import given, settings, strategies as st

from apdesk.core import affine, correlation, epipoles, projective, relative_orientation as rel
from test_core_correlation import make_scene, scene_affine, same_up_to_scale
from test_core_relative_orientation import apply, fit_projectivity

FAST = settings(max_examples=25, deadline=None)
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _scene(seed, normal):
    rng = np.random.default_rng(seed)
    return make_scene(rng, n_points=int(rng.integers(9, 40)), normal=normal, baseline=float(rng.uniform(0.6, 2.0)))


@FAST
@given(seeds, st.booleans())
def test_Z_satisfies_all_points_and_matches_F(seed, normal):
    scene = _scene(seed, normal)
    ul, ur, A_l, A_r = scene_affine(scene)
    Z = correlation.correlation_from_points(ul, ur)
    rows = correlation.correlation_design_rows(ul, ur)
    assert np.abs(rows @ Z.reshape(9)).max() < 1e-9 * np.linalg.norm(Z)
    F = correlation.fundamental_from_pixels(scene["xl"], scene["xr"])
    assert same_up_to_scale(F, scene["F"]) < 1e-7
    assert same_up_to_scale(correlation.correlation_from_fundamental(F, A_l, A_r), Z) < 1e-7
    assert same_up_to_scale(correlation.fundamental_from_correlation(Z, A_l, A_r), F) < 1e-7
    # swapping the images transposes F; the order of the points does not matter
    assert same_up_to_scale(correlation.fundamental_from_pixels(scene["xr"], scene["xl"]), F.T) < 1e-7
    perm = np.random.default_rng(seed).permutation(len(ul))
    assert same_up_to_scale(correlation.fundamental_from_pixels(scene["xl"][perm], scene["xr"][perm]), F) < 1e-7


@FAST
@given(seeds, st.booleans())
def test_epipoles_are_the_images_of_the_other_centre(seed, normal):
    scene = _scene(seed, normal)
    ul, ur, A_l, A_r = scene_affine(scene)
    w_l, w_r = epipoles.epipoles_from_correlation(correlation.correlation_from_points(ul, ur))
    for w, A_v, P, C in ((w_l, A_l, scene["P_left"], scene["C_right"]), (w_r, A_r, scene["P_right"], scene["C_left"])):
        x = P @ np.r_[C, 1.0]  # pixel image of the other centre, 1-last
        v = A_v @ w  # (1, x, y)-order pixel vector of the epipole
        assert np.linalg.norm(np.cross(v / np.linalg.norm(v), np.r_[x[2], x[:2]] / np.linalg.norm(x))) < 1e-7
    if not normal:
        cl, cr = epipoles.epipoles_closed_form(correlation.correlation_from_points(ul, ur))
        assert np.allclose(cl, w_l[1:], rtol=1e-6, atol=1e-8) and np.allclose(cr, w_r[1:], rtol=1e-6, atol=1e-8)
    else:
        assert abs(w_l[0]) < 1e-9 and abs(w_r[0]) < 1e-9


@FAST
@given(seeds, st.booleans())
def test_relative_model_projectively_equivalent_to_truth(seed, normal):
    scene = _scene(seed, normal)
    ul, ur, _, _ = scene_affine(scene)
    w_l, w_r = epipoles.epipoles_from_correlation(correlation.correlation_from_points(ul, ur))
    y_A = rel.choose_axis_point(w_l, w_r, ul[3], ur[3], ul, ur)
    ro = rel.relative_orientation(w_l, w_r, ul[3], ur[3], y_A)
    y_bar, residual = rel.intersect(ro, ul, ur)
    y = affine.object_affine_from_cartesian(scene["X"], scene["X"][:4])
    M = fit_projectivity(y_bar[:5], y[:5])
    assert np.abs(apply(M, y_bar) - y).max() < 1e-7
    assert residual.max() < 1e-9
    assert np.all(np.isfinite(ro.centre_left)) and np.all(np.isfinite(ro.centre_right))
    assert np.all(ro.mu_left > 0) and np.all(ro.mu_right > 0)


@FAST
@given(st.lists(st.floats(-2000, 2000), min_size=6, max_size=6), seeds)
def test_pixel_affine_round_trip(corners, seed):
    g = np.array(corners).reshape(3, 2)
    a, b = g[1] - g[0], g[2] - g[0]
    edge = a[0] * b[1] - a[1] * b[0]
    if abs(edge) < 1e-3 * max(1.0, np.linalg.norm(g[1] - g[0]) * np.linalg.norm(g[2] - g[0])):
        return  # (nearly) collinear frame: rejected by design, see test_degenerate_frames_are_rejected
    pts = np.random.default_rng(seed).uniform(-3000, 3000, (20, 2))
    u = affine.image_affine_from_pixels(pts, *g)
    back = affine.pixels_from_image_affine(u, *g)
    assert np.allclose(back, pts, rtol=0, atol=1e-6 * (1 + np.abs(pts).max()))


@FAST
@given(st.lists(st.floats(0.2, 3.0), min_size=3, max_size=3), st.lists(st.floats(0.05, 0.6), min_size=2, max_size=2))
def test_P_P_star_is_identity(mu, u3):
    Ps = projective.P_star_from_mu(mu, u3)
    d = projective.delta(mu, u3)
    if abs(d) < 1e-6:
        return  # centre (nearly) at infinity: P does not exist
    P = projective.P_from_mu(mu, u3)
    assert np.allclose(P @ Ps, np.eye(3), rtol=0, atol=1e-9 * max(1.0, np.abs(P).max()))
    y0 = projective.centre_from_mu(mu, u3)
    assert np.allclose(projective.M_star_from_mu(mu, u3) @ np.r_[1.0, y0], 0, rtol=0, atol=1e-9 * (1 + np.abs(y0).max()))
    if min(abs(y0).min(), abs(1 - y0.sum())) > 1e-6:
        assert np.allclose(projective.mu_from_centre(y0, u3), mu, rtol=1e-7)
        assert np.allclose(projective.P_from_centre(y0, u3) @ Ps, np.eye(3), rtol=0, atol=1e-7 * max(1.0, np.abs(P).max()))
