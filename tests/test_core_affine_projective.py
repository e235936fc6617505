"""Affine frames (1.4) and the core projective matrices (1.1–1.3); section 4 tables: test_paper_section4_ae.py."""

import numpy as np
import pytest

from apdesk.core import affine, projective
from apdesk.demo import paper_example as pe

def _basic_xyz():
    return np.array([pe.OBJECT_XYZ[pe.BASIC_POINTS[g]] for g in ("G0", "G1", "G2", "G3")])


def test_object_affine_round_trip_and_matrix():
    basic = _basic_xyz()
    A_X = affine.object_affine_transform(*basic)
    # (1.4.4): X_Gi = A_X e_i
    e = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [1, 0, 1, 0], [1, 0, 0, 1]], float)
    assert np.allclose((A_X @ e.T).T[:, 1:], basic, rtol=0, atol=1e-12)
    X = np.array(list(pe.OBJECT_XYZ.values()))
    y = affine.object_affine_from_cartesian(X, basic)
    assert np.allclose(affine.cartesian_from_object_affine(y, basic), X, rtol=0, atol=1e-9)


def test_image_affine_matrix_E11_and_round_trip():
    g = np.array([[10.0, 20.0], [400.0, 35.0], [30.0, 300.0]])
    A_v = affine.image_affine_transform(*g)
    # the basic points map to (0,0), (1,0), (0,1) and back
    u = affine.image_affine_from_pixels(g, *g)
    assert np.allclose(u, [[0, 0], [1, 0], [0, 1]], rtol=0, atol=1e-12)
    assert np.allclose(A_v[1:, 1], g[1] - g[0]) and np.allclose(A_v[1:, 2], g[2] - g[0])
    rng = np.random.default_rng(3)
    pts = rng.uniform(-500, 1500, (50, 2))
    uu = affine.image_affine_from_pixels(pts, *g)
    assert np.allclose(affine.pixels_from_image_affine(uu, *g), pts, rtol=0, atol=1e-9)
    v = np.column_stack([np.ones(50), uu]) @ A_v.T
    assert np.allclose(v[:, 1:], pts, rtol=0, atol=1e-9)


def test_image_affine_matches_paper_image_frame():
    left_xy, _ = pe.image_points()
    left_u, _ = pe.image_affine()
    frame = [left_xy[pe.BASIC_POINTS[g]] for g in ("G0", "G1", "G2")]
    ids = list(pe.OBJECT_XYZ)
    u = affine.image_affine_from_pixels(np.array([left_xy[i] for i in ids]), *frame)
    assert np.allclose(u, np.array([left_u[i] for i in ids]), rtol=0, atol=1e-12)


def test_degenerate_frames_are_rejected():
    with pytest.raises(ValueError, match="collinear"):
        affine.image_affine_transform([0, 0], [1, 1], [2, 2])
    with pytest.raises(ValueError, match="coplanar"):
        affine.object_affine_transform([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0])
    with pytest.raises(ValueError, match="non-finite"):
        affine.image_affine_from_pixels([[np.nan, 1.0]], [0, 0], [1, 0], [0, 1])


def _true_left_camera():
    y = pe.object_affine()
    left, _ = pe.image_affine()
    return y["O'"], left[pe.BASIC_POINTS["G3"]]


def test_closed_forms_against_linear_algebra():
    y0, u3 = _true_left_camera()
    mu = projective.mu_from_centre(y0, u3)
    P_star = projective.P_star_from_mu(mu, u3)
    assert np.allclose(projective.P_star_from_centre(y0, u3), P_star, rtol=0, atol=1e-12)
    assert abs(projective.delta(mu, u3) - np.linalg.det(P_star)) < 1e-12
    assert abs(projective.delta_from_centre(y0, u3) - np.linalg.det(P_star)) < 1e-12
    P_inv = np.linalg.inv(P_star)
    assert np.allclose(projective.P_from_mu(mu, u3), P_inv, rtol=0, atol=1e-12)
    assert np.allclose(projective.P_from_centre(y0, u3), P_inv, rtol=0, atol=1e-12)
    assert np.allclose(projective.centre_from_mu(mu, u3), y0, rtol=0, atol=1e-12)
    M = projective.M_star_from_mu(mu, u3)
    assert np.allclose(projective.centre_from_M_star(M), y0, rtol=0, atol=1e-12)
    assert np.allclose(projective.M_star_from_P_star(P_star, y0), M, rtol=0, atol=1e-12)
    # (1.3.4): P* y0 = (-1, 0, 0)
    assert np.allclose(P_star @ y0, [-1, 0, 0], rtol=0, atol=1e-12)


def test_core_projects_the_example_points():
    """(1.3.1) with the true left centre reproduces the image affine coordinates of item b."""
    y = pe.object_affine()
    left, _ = pe.image_affine()
    y0, u3 = _true_left_camera()
    M = projective.M_star_from_mu(projective.mu_from_centre(y0, u3), u3)
    ids = list(pe.OBJECT_XYZ)
    u = projective.project_to_image(M, np.array([y[i] for i in ids]))
    assert np.abs(u - np.array([left[i] for i in ids])).max() < 1e-9
    # the basic points project to e'_j (E04): (0,0), (1,0), (0,1), u3
    e = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    assert np.allclose(projective.project_to_image(M, e), [[0, 0], [1, 0], [0, 1], u3], rtol=0, atol=1e-12)


def test_base_and_reciprocal_vectors_E01_E03():
    y0, u3 = _true_left_camera()
    P = projective.P_from_centre(y0, u3)
    B = projective.base_from_P(P)
    assert np.allclose(B @ projective.U, P, rtol=0, atol=1e-12)
    B_star = projective.reciprocal_vectors(B)
    assert np.allclose(B_star @ B, np.eye(3), rtol=0, atol=1e-12)
    # P* = U* B* (1.1.5)
    assert np.allclose(projective.U_STAR @ B_star, np.linalg.inv(P), rtol=0, atol=1e-10)


def test_centre_at_infinity_and_restrictions():
    u3 = np.array([0.3, 0.2])
    M = projective.M_star_from_mu([1.0, 1.0, 1.0], u3)  # Δ = 0: parallel projection
    c = projective.centre_homogeneous_from_M_star(M)
    assert abs(c[0]) < 1e-12 and np.allclose(M @ c, 0, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="infinity"):
        projective.centre_from_M_star(M)
    with pytest.raises(ValueError):
        projective.mu_from_centre([0.0, 1.0, 2.0], u3)
    with pytest.raises(ValueError, match="infinity"):
        projective.project_to_image(projective.M_star_from_mu([0.5, 0.5, 0.5], u3), [[1.0, 1.0, 0.0]])
