"""``apdesk solve --json`` carries everything the readable report prints, checked against the paper's section 4."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import merton_project_path, paper_points_csv_path, paper_project_path

#: The keys of ``solve --json`` before it carried the report's quantities (they stay, with their meaning).
KEYS_OF_TODAY = {"ok", "points_used", "Z", "F", "epipole_left", "epipole_right", "rms_epipolar_px", "residuals",
                 "relative_orientation", "model", "normal_case", "rms_check_px", "conditioning", "diagnostics",
                 "warnings", "basic_points", "A_v_left", "A_v_right", "input", "det_Z", "image_affine"}
NORMAL_CASE_KEYS_OF_TODAY = {"method", "z_N", "tau_left", "tau_right", "T_left", "T_right", "residual"}
NEW_KEYS = {"misclick_check", "epipoles_closed_form", "model_to_object_affine"}
NEW_NORMAL_CASE_KEYS = {"Z_N", "A_left", "A_right", "points", "display"}


def _json(capsys, *args) -> dict:
    assert main(["solve", *args, "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    return json.loads(text)  # strict: one object


def _point(rows, pid):
    return next(r for r in rows if r["id"] == pid)


def test_every_key_of_today_stays_and_the_new_ones_are_there(capsys):
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_project

    out = _json(capsys, str(paper_project_path()))
    assert KEYS_OF_TODAY | NEW_KEYS <= set(out)
    nc = out["normal_case"]
    assert NORMAL_CASE_KEYS_OF_TODAY | NEW_NORMAL_CASE_KEYS | {"bundles"} <= set(nc)
    # the old values are unchanged (the same solve, the solution's own JSON)
    base = solve_project(load_project(paper_project_path()), full_diagnosis=True).to_json_dict()
    for key in KEYS_OF_TODAY - {"input", "det_Z", "image_affine", "normal_case"}:
        assert out[key] == base[key], key
    for key in NORMAL_CASE_KEYS_OF_TODAY:
        assert nc[key] == base["normal_case"][key], key
    assert set(out["misclick_check"]) >= {"status", "limit", "suspicious"}


def test_item_c_det_Z_and_the_closed_form_epipoles(capsys):
    out = _json(capsys, str(paper_project_path()))
    assert out["det_Z"] == pytest.approx(0.0, abs=5e-11)  # printed 0.0000000000 (rank 2)
    np.testing.assert_allclose(out["epipoles_closed_form"]["left"], (1.64746, -12.56421), rtol=0, atol=1e-5)
    np.testing.assert_allclose(out["epipoles_closed_form"]["right"], (1.61706, -12.00280), rtol=0, atol=1e-5)


def test_item_e_transformation_of_the_model_to_the_object_affine_system(capsys):
    out = _json(capsys, str(paper_project_path()))
    m = out["model_to_object_affine"]
    M = np.array(m["M"])
    assert M.shape == (4, 4)
    model = {row["id"]: row["y"] for row in out["model"]}
    M13 = M / (M[0] @ np.r_[1.0, model["13"]])  # the paper scales to its fifth point, 13
    np.testing.assert_allclose(M13[0], (1.175435236, -0.353003193, -0.191800001, -0.147350009), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.diag(M13)[1:], (0.822432042, 0.983635234, 1.028085227), rtol=0, atol=1e-6)
    if m["scaled_to"] is not None:  # as the report scales it: that point has weight 1
        assert M[0] @ np.r_[1.0, model[m["scaled_to"]]] == pytest.approx(1.0, abs=1e-12)
    y = {row["id"]: row["y"] for row in m["points"]}
    np.testing.assert_allclose(y["3"], (0.5756072, 0.1487681, 0.1279697), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(y["6"], (0.4912043, 0.8081410, -0.5693249), rtol=0, atol=1.5e-7)  # E36


#: Item i: u'N1 u'N2 u''N1 u''N2 (6 decimals), X'1 X'2 X''1 X''2 d (1 decimal) as printed (E44 shift).
PAPER_ITEM_I = {"2": (0.270614, 0.062048, 0.309509, -0.258189, 171.2, 115.9, 171.2, 53.2, 62.7),
                "3": (0.628652, 0.146551, 0.632642, 0.113702, 265.5, 137.5, 265.5, 120.8, 16.7),
                "1": (0, 0, 0, 0, 100.0, 100.0, 100.0, 145.7, -45.7),
                "13": (0.119742, 0.618707, 0.135436, 0.489487, 149.9, 258.4, 149.9, 259.4, -1.1),
                "16": (0.863630, 0.791564, 0.864893, 0.781163, 345.7, 302.6, 345.7, 271.8, 30.8)}


def test_item_i_normal_case_tables_matrices_and_bundles(capsys):
    nc = _json(capsys, str(paper_project_path()))["normal_case"]
    assert nc["method"] == "3.3"
    np.testing.assert_allclose(nc["A_left"], [[1, 0, 0], [0, 1, 0.121456], [0, 0, 1]], rtol=0, atol=1.5e-6)
    np.testing.assert_allclose(nc["A_right"], [[1, 0, 0], [0, 1, 0.121456], [0, -0.333615, 1]], rtol=0, atol=1.5e-6)
    z_N = nc["z_N"]
    assert nc["Z_N"] == [[0.0, -1.0, -z_N], [1.0, 0.0, 0.0], [z_N, 0.0, 0.0]]  # (3.2.1)
    # the points satisfy the normal-case correlation: u'_N1 + z_N u'_N2 = u''_N1 + z_N u''_N2 (3.2.3)
    for row in nc["points"]:
        (a1, a2), (b1, b2) = row["uN_left"], row["uN_right"]
        assert a1 + z_N * a2 == pytest.approx(b1 + z_N * b2, abs=1e-6), row["id"]
    assert nc["display"]["offset"] == 100.0 and nc["display"]["scale"] == 256.0
    assert nc["display"]["shift"] == pytest.approx(45.70, abs=0.006)  # E44
    for pid, values in PAPER_ITEM_I.items():
        row = _point(nc["points"], pid)
        np.testing.assert_allclose([*row["uN_left"], *row["uN_right"]], values[:4], rtol=0, atol=1.5e-6,
                                   err_msg=pid)
        np.testing.assert_allclose([*row["X_left"], *row["X_right"], row["d"]], values[4:], rtol=0, atol=0.06,
                                   err_msg=pid)
    assert len(nc["points"]) == 14
    b = nc["bundles"]  # (3.3.8), (3.3.9), E43
    for mu in (b["mu_left"], b["mu_right"]):
        assert np.all(np.abs(np.array(mu) - [0.6952050, 0.6952050, 0.67074357]) < [1.5e-7, 1.5e-7, 1.5e-8]), mu
    np.testing.assert_allclose(b["centre_left"], (-1.1281689, -0.2586740, 4.3209568), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(b["centre_right"], (-0.9505164, 0.7929098, 3.1830440), rtol=0, atol=1.5e-7)


def test_items_f_g_with_method_3_2(capsys):
    nc = _json(capsys, str(paper_project_path()), "--method", "3.2")["normal_case"]
    assert nc["method"] == "3.2" and "bundles" not in nc
    np.testing.assert_allclose(nc["uN3_left"], (0.2718578, 0.0619863), rtol=0, atol=1.5e-7)  # (3.2.7)
    np.testing.assert_allclose(nc["uN3_right"], (0.3109314, -0.2579313), rtol=0, atol=1.5e-7)  # (3.2.6/3.2.8)
    np.testing.assert_allclose(nc["mu_N"], (0.6942287, 0.7453105, 0.6633067), rtol=0, atol=1.5e-7)
    assert nc["mu_N_right"][2] == pytest.approx(0.6633067, abs=1.5e-7)
    np.testing.assert_allclose(nc["w_left"][1:], (-0.0630909, 0.5165610), rtol=0, atol=1.5e-7)  # (3.2.9)
    assert nc["z_N"] == pytest.approx(-nc["w_left"][1] / nc["w_left"][2], rel=1e-12)
    # item g, 8 decimals
    np.testing.assert_allclose([*_point(nc["points"], "6")["uN_left"], *_point(nc["points"], "6")["uN_right"]],
                               (0.35394418, 0.66293147, 0.33780566, 0.79506665), rtol=0, atol=1.5e-8)
    np.testing.assert_allclose([*_point(nc["points"], "12")["uN_left"], *_point(nc["points"], "12")["uN_right"]],
                               (0.35428572, 0.11399317, 0.36738529, 0.00673955), rtol=0, atol=1.5e-8)


def test_the_paper_points_csv_gives_the_same_figures_as_the_project(capsys):
    from_csv = _json(capsys, "--points", str(paper_points_csv_path()), "--axis-point=-1,0.5,3.5")
    from_project = _json(capsys, str(paper_project_path()))
    for key in ("det_Z", "epipoles_closed_form", "misclick_check"):
        assert from_csv[key] == from_project[key], key
    assert from_csv["normal_case"]["points"] == from_project["normal_case"]["points"]
    assert from_csv["normal_case"]["bundles"] == from_project["normal_case"]["bundles"]


def test_the_json_report_numbers_are_the_printed_ones_at_full_precision(capsys):
    """What the readable report rounds, the JSON carries unrounded: the same figures."""
    out = _json(capsys, str(merton_project_path()))
    assert main(["solve", str(merton_project_path())]) == 0
    text = capsys.readouterr().out
    nc = out["normal_case"]
    assert len(nc["points"]) == 50 and len(out["image_affine"]) == 50
    row = nc["points"][7]
    printed = next(line for line in text.splitlines()
                   if line.split()[:1] == [row["id"]] and f"{row['uN_left'][0]:.8f}" in line)
    assert f"{row['d']:.1f}" in printed
    check = out["misclick_check"]
    assert check["status"] == "ok" and check["suspicious"] == []
    assert f"studentised residual limit {check['limit']:.2f}" in text
    assert out["model_to_object_affine"] is None  # no control points in the demo
