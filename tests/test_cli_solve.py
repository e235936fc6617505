"""``apdesk solve``: the paper project and Merton via the real CLI (subprocess), bad input → exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import (merton_points_csv_path, merton_project_path, paper_points_csv_path,
                                   paper_project_path)

PAPER_Z = np.array([[0.00000000, -0.97340074, -0.13114018],
                    [1.00000000, -0.02659926, 0.07973035],
                    [0.13112327, -0.08096187, 0.00001691]])
HEADER = "id,role,left_x,left_y,right_x,right_y\n"


def _cli(*args):
    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", *args], capture_output=True, text=True,
                          timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def _one_json_object(text):
    obj = json.loads(text)  # exactly one JSON document on stdout (json.loads refuses trailing data)
    assert isinstance(obj, dict)
    assert "NaN" not in text and "Infinity" not in text
    return obj


def test_paper_project_json_reproduces_Z_and_the_epipoles():
    proc = _cli(str(paper_project_path()), "--json")
    assert proc.returncode == 0, proc.stderr
    out = _one_json_object(proc.stdout)
    assert out["ok"] is True and out["points_used"] == 14
    Z = np.array(out["Z"])
    assert Z[1, 0] == 1.0
    np.testing.assert_allclose(Z, PAPER_Z, rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(out["epipole_left"]["affine"], (1.64746, -12.56421), rtol=0, atol=1e-5)
    np.testing.assert_allclose(out["epipole_right"]["affine"], (1.61706, -12.00280), rtol=0, atol=1e-5)
    assert np.linalg.norm(out["F"]) == pytest.approx(1.0)
    ro = out["relative_orientation"]
    np.testing.assert_allclose(ro["axis_point"], (-1.0, 0.5, 3.5))  # from the project's settings
    # item d, as printed (7 decimals)
    np.testing.assert_allclose(ro["mu_left"], (0.6898293, 0.6898293, 0.6591033), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro["mu_right"], (0.7086797, 0.6897404, 0.6803561), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro["center_left"], (-1.0679613, -0.2268166, 4.1115155), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(ro["center_right"], (-0.9762202, 0.7543148, 3.2860293), rtol=0, atol=1.5e-7)
    # item i (E42: the printed tau'2, tau''1, tau''2 contradict T', T''; the corrected values)
    nc = out["normal_case"]
    assert nc["method"] == "3.3" and nc["z_N"] == pytest.approx(0.12145642, abs=1.5e-8)
    np.testing.assert_allclose(nc["tau_left"], (1.0, 1.07959116), rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(nc["tau_right"], (0.97340074, 1.07973035), rtol=0, atol=1.5e-8)


def test_points_csv_with_axis_point_and_the_readable_report():
    proc = _cli("--points", str(paper_points_csv_path()), "--axis-point=-1,0.5,3.5")
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    for needle in ("z10 = 1", "y_A = (-1.000000, 0.500000, 3.500000) (given)", "mu''", "z_N = 0.12145642",
                   "u'0  = (1.64746, -12.56421)"):
        assert needle in text, needle


def test_merton_project_rms_below_one_pixel():
    proc = _cli(str(merton_project_path()), "--json")
    assert proc.returncode == 0, proc.stderr
    out = _one_json_object(proc.stdout)
    assert out["rms_epipolar_px"] < 1.0 and out["rms_check_px"] < 1.0
    assert out["relative_orientation"]["axis_point_chosen"] is True
    held_out = [r for r in out["residuals"] if not r["used"]]
    assert len(held_out) == 6 and out["points_used"] == 44 and len(out["residuals"]) == 50


def test_bad_input_via_subprocess_exits_2_with_one_json_object(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text(HEADER + "1,G0,1,2,3,4\n2,G1,x,2,3,4\n")
    proc = _cli("--points", str(bad), "--json")
    assert proc.returncode == 2
    out = _one_json_object(proc.stdout)
    assert out == {"ok": False, "error": {"code": "bad_number",
                                          "message": f"{bad}: line 3, column left_x: 'x' is not a number"}}
    proc = _cli("--points", str(bad))
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "line 3, column left_x" in proc.stderr


def _points_csv(tmp_path, rows, name="p.csv"):
    path = tmp_path / name
    path.write_text(HEADER + "".join(r + "\n" for r in rows))
    return str(path)


def _paper_rows():
    return paper_points_csv_path().read_text().splitlines()


@pytest.mark.parametrize(
    "make, code",
    [
        (lambda t: str(t / "missing.csv"), "file_not_found"),
        (lambda t: _points_csv(t, []), "missing_basic_point"),
        (lambda t: (t / "empty.csv").write_text("") or str(t / "empty.csv"), "empty_file"),
        (lambda t: _points_csv(t, ["1,G0,1,2,3,4", "1,,5,6,7,8"]), "duplicate_id"),
        (lambda t: _points_csv(t, ["a,G0,0,0,0,0", "b,G1,100,0,90,5", "c,G2,0,100,3,95", "d,G3,50,50,48,52",
                                   "e,,10,20,11,19", "f,,70,30,66,33", "g,,20,80,22,77"]), "too_few_points"),
        (lambda t: _points_csv(t, ["a,G0,0,0,0,0", "b,G1,100,0,90,5", "c,G2,50,0,3,95", "d,G3,50,50,48,52",
                                   "e,,10,20,11,19", "f,,70,30,66,33", "g,,20,80,22,77", "h,,5,9,5,9"]),
         "collinear_basic_points"),
    ],
)
def test_bad_inputs_exit_2_with_the_json_error(tmp_path, capsys, make, code):
    path = make(tmp_path)
    assert main(["solve", "--points", path, "--json"]) == 2
    captured = capsys.readouterr()
    out = _one_json_object(captured.out)
    assert out["ok"] is False and out["error"]["code"] == code and out["error"]["message"]
    assert main(["solve", "--points", path]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("apdesk: error: ") and captured.err.count("\n") == 1


def test_bad_project_file_and_bad_arguments(tmp_path, capsys):
    newer = tmp_path / "new.apdesk.json"
    newer.write_text('{"format": "apdesk-project", "version": 99}')
    assert main(["solve", str(newer), "--json"]) == 2
    assert _one_json_object(capsys.readouterr().out)["error"]["code"] == "newer_version"
    assert main(["solve", "--json"]) == 2
    assert _one_json_object(capsys.readouterr().out)["error"]["code"] == "bad_arguments"
    assert main(["solve", str(paper_project_path()), "--points", str(paper_points_csv_path()), "--json"]) == 2
    assert _one_json_object(capsys.readouterr().out)["error"]["code"] == "bad_arguments"
    assert main(["solve", str(paper_project_path()), "--axis-point=1,2", "--json"]) == 2
    assert _one_json_object(capsys.readouterr().out)["error"]["code"] == "bad_axis_point"


def test_a_csv_given_as_project_is_read_as_points(capsys):
    assert main(["solve", str(merton_points_csv_path()), "--json"]) == 0
    out = _one_json_object(capsys.readouterr().out)
    assert out["ok"] and out["points_used"] == 44


def test_unexpected_errors_are_mapped_not_raised(monkeypatch, capsys):
    import apdesk.project.solve as project_solve

    def explode(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(project_solve, "solve_project", explode)
    assert main(["solve", str(paper_project_path()), "--json"]) == 2
    out = _one_json_object(capsys.readouterr().out)
    assert out["error"]["code"] == "internal_error" and "boom" in out["error"]["message"]


def test_help_documents_how_the_axis_point_is_chosen(capsys):
    with pytest.raises(SystemExit) as info:
        main(["solve", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "--axis-point" in text and "y_A" in text and "chooses y_A itself" in text


def test_epipoles_at_infinity_in_json_and_report(tmp_path, capsys):
    from test_stereo_pipeline import _scene

    from apdesk.io.points_csv import write_points_csv
    from apdesk.project.model import Point

    ids, roles, xl, xr, *_ = _scene(3, normal_case=True)
    path = tmp_path / "normal.csv"
    write_points_csv(path, [Point(i, r, tuple(a), tuple(b)) for i, r, a, b in zip(ids, roles, xl, xr)])
    assert main(["solve", "--points", str(path), "--json"]) == 0
    out = _one_json_object(capsys.readouterr().out)
    for side in ("epipole_left", "epipole_right"):
        assert out[side]["affine"] is None and out[side]["pixel"] is None
        assert out[side]["homogeneous"][0] == pytest.approx(0.0, abs=1e-9)
    assert main(["solve", "--points", str(path)]) == 0
    text = capsys.readouterr().out
    assert "u'0  at infinity" in text and "u''0 at infinity" in text


def test_argument_errors_with_json_are_json_too(capsys):
    with pytest.raises(SystemExit) as info:
        main(["solve", "--json", "--axis-point"])
    assert info.value.code == 2
    out = _one_json_object(capsys.readouterr().out)
    assert out["ok"] is False and out["error"]["code"] == "bad_arguments"
