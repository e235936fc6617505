"""Relative model -> object coordinates (section 1.5): the paper's section 4 and seeded scenes."""

import json

import numpy as np
import pytest

from apdesk.core.object_transform import object_from_model
from apdesk.core.projectivity import apply_projectivity
from apdesk.demo import paper_example as pe

from test_paper_section4_ae import TABLE_A
from test_projectivity import ORDER, PAPER_M, PAPER_RELATIVE_MODEL


def _paper_relative_model_by_the_pipeline():
    """y_bar of every point via the core's correlation, epipoles, relative orientation and intersection."""
    from apdesk.core.correlation import correlation_from_eight_points
    from apdesk.core.epipoles import epipoles_from_correlation
    from apdesk.core.relative_orientation import intersect, relative_orientation

    left, right = pe.image_affine()
    corr = list(pe.CORRELATION_POINTS)
    Z = correlation_from_eight_points(np.array([left[i] for i in corr]), np.array([right[i] for i in corr]))
    w_left, w_right = epipoles_from_correlation(Z)
    g3 = pe.BASIC_POINTS["G3"]
    ro = relative_orientation(w_left, w_right, left[g3], right[g3], pe.AXIS_POINT)
    ids = list(pe.OBJECT_XYZ)
    y_bar, _ = intersect(ro, np.array([left[i] for i in ids]), np.array([right[i] for i in ids]))
    return ids, y_bar


def test_paper_section_4_model_to_affine_object_from_the_pipeline():
    ids, y_bar = _paper_relative_model_by_the_pipeline()
    printed = np.array([PAPER_RELATIVE_MODEL[i] for i in ids])
    assert np.abs(y_bar - printed).max() < 1e-7  # the relative model of item e
    y = pe.object_affine()
    t = object_from_model(ids, y_bar, {i: y[i] for i in ORDER})
    assert t and t.method.startswith("five_points")
    M = t.M_star * (PAPER_M[0, 0] / t.M_star[0, 0])  # the paper's scale (mu_4 = 1 at point 13)
    # "M-bar -> M", basic points 1-4-5-2, fifth point 13: 9 printed decimals, reproduced to 5.3e-9 (see
    # test_paper_section4_ae.test_item_e_transformation_to_the_affine_model)
    assert np.abs(M - PAPER_M).max() < 6e-9
    # every model point lands on table a (point 6: y2 = 0.8081410 as in item e; the first table's
    # 0.8981410 is the misprint, ERRATA reading guide)
    for pid in ids:
        assert np.abs(t.object_xyz[pid] - y[pid]).max() < 1e-9
        assert np.abs(t.object_xyz[pid] - TABLE_A[pid]).max() < 1.5e-7, pid  # as printed (E36 for point 6)
    assert abs(t.object_xyz["6"][1] - 0.8081410) < 1.5e-7


def test_paper_model_to_cartesian_with_check_points():
    ids, y_bar = _paper_relative_model_by_the_pipeline()
    control = {i: pe.OBJECT_XYZ[i] for i in ("1", "2", "4", "5", "13", "16", "7")}
    control.update({i: pe.OBJECT_XYZ[i] for i in ("3", "8")})
    t = object_from_model(ids, y_bar, control, check_ids=["3", "8"])
    assert t and t.method == "least_squares"
    assert set(t.control_ids) == {"1", "2", "4", "5", "7", "13", "16"}
    assert t.check_ids == ["3", "8"]
    assert t.rms_control < 1e-6 and t.rms_check < 1e-6  # metres: exact data
    for pid in ids:
        assert np.abs(t.object_xyz[pid] - pe.OBJECT_XYZ[pid]).max() < 1e-6


def test_printed_model_gives_object_coordinates_to_its_rounding():
    ids = list(PAPER_RELATIVE_MODEL)
    y_bar = np.array([PAPER_RELATIVE_MODEL[i] for i in ids])
    t = object_from_model(ids, y_bar, {i: pe.OBJECT_XYZ[i] for i in ORDER}, check_ids=())
    assert t
    # 7-decimal model coordinates in a ~2 km block: check points to centimetres
    errors = [np.abs(t.object_xyz[i] - pe.OBJECT_XYZ[i]).max() for i in ids]
    assert max(errors) < 0.05


def test_least_squares_with_noise_reports_residuals_at_control_and_check_points():
    rng = np.random.default_rng(8)
    M = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    obj = rng.uniform(0, 1000, size=(12, 3))
    model = apply_projectivity(np.linalg.inv(M), obj)
    ids = [f"p{i}" for i in range(12)]
    noisy = {pid: obj[k] + rng.normal(0, 0.05, 3) for k, pid in enumerate(ids)}
    t = object_from_model(ids, model, noisy, check_ids=["p10", "p11"])
    assert t and len(t.control_residuals) == 10 and len(t.check_residuals) == 2
    for pid, r in t.control_residuals.items():
        assert np.allclose(r, noisy[pid] - t.object_xyz[pid])
    assert 0.01 < t.rms_control < 0.2 and 0.01 < t.rms_check < 0.5
    data = t.to_json_dict()
    text = json.dumps(data, allow_nan=False)
    assert '"object"' in text and len(data["object"]) == 12
    assert {r["id"] for r in data["control_residuals"] if r["check"]} == {"p10", "p11"}


def test_failures_say_why():
    rng = np.random.default_rng(9)
    model = rng.uniform(size=(6, 3))
    ids = list("abcdef")
    t = object_from_model(ids, model, {i: (0, 0, 0) for i in "abcd"})
    assert not t and t.error_code == "too_few_control"
    assert t.to_json_dict() == {"object_error": {"code": "too_few_control", "message": t.error_message}}
    flat = {i: (float(k), float(k * k % 5), 0.0) for k, i in enumerate(ids)}  # coplanar control
    t = object_from_model(ids, model, flat)
    assert not t and t.error_code == "coplanar_points"
    t = object_from_model(ids, model[:5], flat)
    assert not t and t.error_code == "bad_input"


@pytest.mark.parametrize("n_control", [5, 6, 9])
def test_model_points_at_nan_are_left_out_not_nan(n_control):
    rng = np.random.default_rng(n_control)
    M = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    obj = rng.uniform(0, 100, size=(10, 3))
    model = apply_projectivity(np.linalg.inv(M), obj)
    model[-1] = np.nan  # a point the intersection could not fix
    ids = [str(i) for i in range(10)]
    t = object_from_model(ids, model, {ids[k]: obj[k] for k in range(n_control)})
    assert t and "9" not in t.object_xyz
    json.dumps(t.to_json_dict(), allow_nan=False)
