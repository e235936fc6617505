"""``apdesk solve``: the paper project and Merton via the real CLI (subprocess), bad input → exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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
    for needle in ("z10 = 1", "y_A = (-1.000000, 0.500000, 3.500000) (given)", "\u03bc\u2033", "z_N = 0.12145642",
                   "u\u20320 = (1.64746, -12.56421)"):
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


def test_unexpected_errors_are_mapped_not_raised(monkeypatch, capsys, tmp_path):
    """A bug is exit 3 with one internal-error object naming the log of its traceback, never exit 2."""
    import apdesk.project.solve as project_solve

    def explode(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setenv("APDESK_LOG_DIR", str(tmp_path))
    monkeypatch.setattr(project_solve, "solve_project", explode)
    assert main(["solve", str(paper_project_path()), "--json"]) == 3
    out = _one_json_object(capsys.readouterr().out)
    assert out["error"]["code"] == "internal_error" and "RuntimeError" in out["error"]["message"]
    assert "boom" in Path(out["error"]["log"]).read_text()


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
    assert "u\u20320 at infinity" in text and "u\u20330 at infinity" in text
    _assert_clean(text)


def test_argument_errors_with_json_are_json_too(capsys):
    with pytest.raises(SystemExit) as info:
        main(["solve", "--json", "--axis-point"])
    assert info.value.code == 2
    out = _one_json_object(capsys.readouterr().out)
    assert out["ok"] is False and out["error"]["code"] == "bad_arguments"


# -----------------------------------------------------------------------------------------
# the readable report walks through section 4 (values typed from the paper, errata-corrected)
# -----------------------------------------------------------------------------------------
def _report(capsys, *args):
    assert main(["solve", *args]) == 0
    return capsys.readouterr().out


def _section(text, start, end=None):
    """The lines of the report from the line starting with ``start`` to the one starting with ``end``."""
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(start))
    j = next((k for k, line in enumerate(lines[i + 1:], i + 1) if end and line.startswith(end)), len(lines))
    return lines[i:j]


def _row(lines, pid):
    """The numbers of the table row of point ``pid``."""
    for line in lines:
        cells = line.split()
        if cells and cells[0] == pid:
            values = []
            for c in cells[1:]:
                try:
                    values.append(float(c))
                except ValueError:
                    pass
            return np.array(values)
    raise AssertionError(f"no row {pid}")


def _assert_clean(text):
    import re

    assert not re.search(r"\b(nan|inf)\b", text, flags=re.IGNORECASE)
    assert not re.search(r"(?<![\d.])[-\u2212]0\.0+(?![\d])", text)  # no negative zero
    assert "Traceback" not in text


def test_report_follows_section_4_of_the_paper_in_order(capsys):
    text = _report(capsys, str(paper_project_path()))
    _assert_clean(text)
    heads = ["Conventions:", "b. Image affine coordinates (1.4.1)", "c. Correlation Z", "d. Relative orientation",
             "e. Relative (projectively distorted) model", "Object coordinates (1.5)", "i. Normal case by the direct"]
    positions = [text.index(h) for h in heads]
    assert positions == sorted(positions)
    assert "(1, u1, u2)" in text and "u\u2032\u1d40 Z u\u2033 = 0" in text and "y down" in text
    assert "--method 3.2" in text and "--homographies-only" in text

    # item b: the surviving u''2 column of the paper (E39: point 4 is 0)
    b = _section(text, "b.", "c.")
    printed_u2_right = {"1": 0.0, "2": -0.2327183, "3": 0.1043779, "4": 0.0, "5": 1.0, "6": 0.7763495,
                        "7": 1.0009998, "8": 0.6733496, "11": -0.0020832, "12": 0.0061928, "13": 0.4685434,
                        "14": 0.7354998, "15": 0.9753681, "16": 0.7489819}
    for pid, u2 in printed_u2_right.items():
        assert _row(b, pid)[3] == pytest.approx(u2, abs=1.5e-7), pid
    # u'31 of G3 (= point 2) is printed in item f (u'N31 = u'31); u'32 is not printed anywhere (E39)
    assert _row(b, "2")[0] == pytest.approx(0.2718578, abs=1.5e-7)

    # item c
    c = _section(text, "c.", "d.")
    assert "    [ 1.00000000  -0.02659926   0.07973035 ]" in c
    assert "  det Z = 0.0000000000" in "\n".join(c)
    assert "u\u2032\u2080" not in text  # plain digits, as in the paper
    assert "  u\u20320 = (1.64746, -12.56421)" in "\n".join(c) and "  u\u20330 = (1.61706, -12.00280)" in "\n".join(c)
    assert "(2.2.6)/(2.2.7)" in "\n".join(c) and "E18/E19" in "\n".join(c)
    assert _row(c, "3").tolist() == [0.0, 0.0] and "used" in [line for line in c if line.split()[:1] == ["3"]][0]

    # item d
    d = "\n".join(_section(text, "d.", "e."))
    for needle in ("y_A = (-1.000000, 0.500000, 3.500000) (given)", "\u03bc\u20321 = 0.6898293",
                   "\u03bc\u20322 = 0.6898293", "\u03bc\u20323 = 0.6591033", "(2.3.2", "\u03bc\u20331 = 0.7086797",
                   "\u03bc\u20332 = 0.6897404", "\u03bc\u20333 = 0.6803561", "(2.3.3", "y\u203201 = -1.0679613",
                   "y\u203202 = -0.2268166", "y\u203203 = 4.1115155", "y\u203301 = -0.9762202",
                   "y\u203302 = 0.7543148", "y\u203303 = 3.2860293"):
        assert needle in d, needle

    # item e: relative model and the transformation to the affine model (point 6 y2: E36)
    e = _section(text, "e.", "Object coordinates")
    np.testing.assert_allclose(_row(e, "3")[[0, 1, 2, 4, 5, 6]],
                               (0.6355543, 0.1373416, 0.1130328, 0.5756072, 0.1487681, 0.1279697), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(_row(e, "6")[[0, 1, 2, 4, 5, 6]],
                               (0.5455624, 0.7504735, -0.5058402, 0.4912043, 0.8081410, -0.5693249), rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(_row(e, "14")[[0, 1, 2]], (0.5183431, 0.6962739, -0.1914705), rtol=0, atol=1.5e-7)
    assert [line for line in e if line.split()[:1] == ["13"]][0].endswith("control")
    start = next(k for k, line in enumerate(e) if "Matrix of the transformation" in line)
    M = np.array([[float(v) for v in line.strip(" []").split()] for line in e[start + 2:start + 6]])
    M13 = M / (M[0] @ np.r_[1.0, 0.0108103, 0.5637081, 0.4309463])  # the paper scales to its fifth point, 13
    np.testing.assert_allclose(M13[0], (1.175435236, -0.353003193, -0.191800001, -0.147350009), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.diag(M13)[1:], (0.822432042, 0.983635234, 1.028085227), rtol=0, atol=1e-6)
    assert "Object coordinates (1.5): regular 3-D projectivity from 14 control points" in text

    # item i (E31/E42 corrected tau; the 6-decimal table; display table with E44)
    i = _section(text, "i.")
    joined = "\n".join(i)
    for needle in ("z_N = 0.12145642", "\u03c4\u20321 = 1.00000000", "\u03c4\u20322 = 1.07959116",
                   "\u03c4\u20331 = 0.97340074", "\u03c4\u20332 = 1.07973035", "(3.3.5", "E31",
                   "\u03bc\u2032N1 = 0.6952050", "\u03bc\u2032N3 = 0.6707436", "y\u203201 = -1.1281689",
                   "y\u203202 = -0.2586740", "y\u203303 = 3.1830440", "\u03bc\u2033N2 = 0.6952050"):
        assert needle in joined, needle
    assert "[ 1.00000000  -0.02659926  0.07973035 ]" in joined  # first row of T''
    assert "[ 0.000000  -0.333615  1.000000 ]" in joined  # A'' (3.4.1)
    paper_i = {"2": (0.270614, 0.062048, 0.309509, -0.258189, 171.2, 115.9, 171.2, 53.2, 62.7),
               "3": (0.628652, 0.146551, 0.632642, 0.113702, 265.5, 137.5, 265.5, 120.8, 16.7),
               "1": (0, 0, 0, 0, 100.0, 100.0, 100.0, 145.7, -45.7),
               "13": (0.119742, 0.618707, 0.135436, 0.489487, 149.9, 258.4, 149.9, 259.4, -1.1),
               "16": (0.863630, 0.791564, 0.864893, 0.781163, 345.7, 302.6, 345.7, 271.8, 30.8)}
    for pid, values in paper_i.items():
        got = _row(i, pid)
        np.testing.assert_allclose(got[:4], values[:4], rtol=0, atol=1.5e-6, err_msg=pid)
        np.testing.assert_allclose(got[4:], values[4:], rtol=0, atol=0.06, err_msg=pid)


def test_method_3_2_gives_items_f_and_g(capsys):
    text = _report(capsys, str(paper_project_path()), "--method", "3.2")
    _assert_clean(text)
    assert text.index("e. Relative") < text.index("f. Normal case via the relative orientation") < text.index(
        "g. Transformed affine coordinates")
    assert "i. Normal case by the direct" not in text
    for needle in ("u\u2032N31 = u\u203231 = 0.2718578", "u\u2032N32 = 0.0619863", "\u03bc\u2032N1 = 0.6942287",
                   "\u03bc\u2032N2 = 0.7453105", "\u03bc\u2032N3 = 0.6633067", "w01 = -0.0630909",
                   "w02 = 0.5165610", "z_N = \u2212w01/w02 = 0.1221364", "u\u2033N31 = 0.3109314",
                   "u\u2033N32 = -0.2579313", "\u03bc\u2033N3 = 0.6633067"):
        assert needle in text, needle
    # T', T'' of item g, printed to 7 decimals (the report shows 8)
    rows = text.splitlines()
    top = next(k for k, line in enumerate(rows) if line.split()[:3] == ["T\u2032", "=", "T\u2033"])
    T = np.array([[float(v) for v in rows[top + r].replace("]", " ").replace("[", " ").split()] for r in (1, 2, 3)])
    np.testing.assert_allclose(T[:, :3], [[1, 0.0063775, 0.0804274], [0, 1.0063775, 0], [0, 0, 1.0804274]],
                               rtol=0, atol=1.5e-7)
    np.testing.assert_allclose(T[:, 3:], [[1, -0.0203914, 0.0805667], [0, 0.9796086, 0], [0, 0, 1.0805667]],
                               rtol=0, atol=1.5e-7)
    g = _section(text, "g.")
    np.testing.assert_allclose(_row(g, "6")[:4], (0.35394418, 0.66293147, 0.33780566, 0.79506665), rtol=0, atol=1.5e-8)
    np.testing.assert_allclose(_row(g, "12")[:4], (0.35428572, 0.11399317, 0.36738529, 0.00673955), rtol=0, atol=1.5e-8)
    assert main(["solve", str(paper_project_path()), "--method", "3.2", "--json"]) == 0
    nc = _one_json_object(capsys.readouterr().out)["normal_case"]
    assert nc["method"] == "3.2" and nc["z_N"] == pytest.approx(0.1221364, abs=1.5e-7)
    np.testing.assert_allclose(nc["tau_left"], (1.0063775, 1.0804274), rtol=0, atol=1.5e-7)  # T' of item g


JSON_KEYS = {"ok", "points_used", "Z", "F", "epipole_left", "epipole_right", "rms_epipolar_px", "residuals",
             "relative_orientation", "model", "normal_case", "rms_check_px", "conditioning", "diagnostics",
             "warnings", "basic_points", "A_v_left", "A_v_right", "input", "object", "control_residuals"}


def test_json_keeps_its_keys_and_adds_item_b(capsys):
    assert main(["solve", str(paper_project_path()), "--json"]) == 0
    out = _one_json_object(capsys.readouterr().out)
    assert JSON_KEYS <= set(out) and out["normal_case"]["method"] == "3.3"
    assert abs(out["det_Z"]) < 1e-12
    by_id = {row["id"]: row for row in out["image_affine"]}
    assert by_id["3"]["u_right"][1] == pytest.approx(0.1043779, abs=1.5e-7)
    assert by_id["2"]["u_left"][0] == pytest.approx(0.2718578, abs=1.5e-7)  # u'31, item f (u'32 is not printed)


def test_merton_report_lists_every_point_in_aligned_columns(capsys):
    text = _report(capsys, str(merton_project_path()))
    _assert_clean(text)
    for start, end in (("b.", "c."), ("  Epipolar residuals", "d."), ("e.", "i."), ("  Normal-case coordinates", "  Centres")):
        table = [line for line in _section(text, start, end) if line.startswith("    ") and not line.lstrip().startswith("[")
                 and "=" not in line]
        assert len(table) == 51, start  # header + 50 points
        assert len({len(line) for line in table}) == 1, start  # right-aligned columns
    assert text.count("check") >= 6


def test_report_on_a_console_without_unicode_spells_the_symbols_out():
    import os

    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(paper_project_path())], capture_output=True,
                          timeout=120, env={**os.environ, "PYTHONIOENCODING": "ascii"})
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout.decode("ascii")  # raises if anything but ASCII was written
    assert "\\u" not in text and "mu'1 = 0.6898293" in text and "u'^T Z u'' = 0" in text
    table = [line for line in _section(text, "b.", "c.") if line.startswith("    ") and "=" not in line
             and not line.lstrip().startswith("[")]
    assert len(table) == 15 and len({len(line) for line in table}) == 1  # still aligned: "u''1" is wider


def _paper_solution():
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_project

    return solve_project(load_project(paper_project_path()), full_diagnosis=True)


def test_report_without_a_normal_case_and_with_a_point_sent_to_infinity():
    from apdesk.cli.solve import format_report
    from apdesk.core.normal_case import NormalCase

    sol = _paper_solution()
    sol.normal_case = NormalCase("3.2", error_code="no_normal_case", error_message="w'02 = 0: parallel to G0G1")
    text = format_report(sol, "paper")
    _assert_clean(text)
    assert "Normal case (3.2): none \u2014 w'02 = 0: parallel to G0G1" in text and "\ni." not in text

    sol = _paper_solution()
    k = sol.ids.index("12")
    tau2 = sol.normal_case.tau_left[1]
    sol.u_left[k] = (0.5, -1.0 / (tau2 - 1.0))  # on the vanishing line of T' (3.1.3: 1 + (tau2 - 1) u2 = 0)
    table = _section(format_report(sol, "paper"), "  Normal-case coordinates", "  Centres")
    assert [line.split()[1:] for line in table if line.split()[:1] == ["12"]] == [["\u221e"] * 9]
    assert _row(table, "16")[:4] == pytest.approx((0.863630, 0.791564, 0.864893, 0.781163), abs=1.5e-6)
    assert len({len(line) for line in table[2:]}) == 1
