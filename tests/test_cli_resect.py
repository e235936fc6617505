"""``apdesk resect`` and ``apdesk rectify`` end to end (in-process), JSON contract and bad input."""

import json
import math

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core.resection import simulate_photograph

F = 152.0
PIXEL = 0.012
PP = (9583.5, 9583.5)  # 230 mm / 0.012 mm = 19167 px format


def _write_csv(path, ids, xy, xyz, header=True):
    lines = ["id,x,y,X,Y,Z"] if header else []
    lines += ["# a comment", ""]
    lines += [f"{i},{float(a)!r},{float(b)!r},{float(X)!r},{float(Y)!r},{float(Z)!r}" for i, (a, b), (X, Y, Z) in zip(ids, xy, xyz)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def scene():
    rng = np.random.default_rng(1234)
    sim = simulate_photograph(rng, math.radians(12.0), math.radians(140.0), 0.6, n_points=10, relief=150.0,
                              n_on_plane=6, noise_mm=0.008)
    film = sim["image"]
    pixels = np.column_stack([film[:, 0] / PIXEL + PP[0], -film[:, 1] / PIXEL + PP[1]])
    return sim, pixels


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_resect_json_from_pixels(tmp_path, capsys, scene):
    sim, pixels = scene
    ids = [f"c{k}" for k in range(len(pixels))]
    csv_path = _write_csv(tmp_path / "ctl.csv", ids, pixels, sim["object"])
    code, out, err = _run(["resect", "--points", csv_path, "--focal", "152", "--pixel-size", str(PIXEL),
                           "--principal-point", f"{PP[0]},{PP[1]}", "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert data["ok"] is True
    assert set(data["eight_parameters"]) == {"a0", "a1", "a2", "b0", "b1", "b2", "c1", "c2"}
    assert set(data["approximation"]) >= {"omega_deg", "phi_deg", "kappa_deg", "XL", "YL", "ZL", "tilt_deg"}
    ref = data["refined"]
    assert set(ref) >= {"omega_deg", "phi_deg", "kappa_deg", "XL", "YL", "ZL", "rms_image_mm", "sigma"}
    assert set(ref["sigma"]) == {"omega_deg", "phi_deg", "kappa_deg", "XL", "YL", "ZL"}
    truth = sim["truth"]
    for k, name in enumerate(("omega_deg", "phi_deg", "kappa_deg")):
        d = (ref[name] - math.degrees(truth[k]) + 180) % 360 - 180
        assert abs(d) < 6 * ref["sigma"][name] + 1e-9
    for k, name in enumerate(("XL", "YL", "ZL")):
        assert abs(ref[name] - truth[3 + k]) < 6 * ref["sigma"][name] + 1e-9
    assert 0.003 < ref["rms_image_mm"] < 0.015  # 8 µm noise
    assert abs(data["approximation"]["tilt_deg"] - 12.0) < 0.5
    assert [r["id"] for r in data["residuals"]] == ids
    r0 = data["residuals"][0]
    assert np.allclose(r0["image_px"], [r0["image_mm"][0] / PIXEL, -r0["image_mm"][1] / PIXEL])
    eight = data["eight_parameter_residuals"]
    assert len(eight) == 6  # the points with the first point's Z
    assert all(len(e["image_px"]) == 2 and len(e["plane"]) == 2 for e in eight)
    assert 0.0 < max(abs(v) for e in eight for v in e["plane"]) < 2.0  # 8 µm at 1:10000 -> decimetres


def test_resect_film_text_output(tmp_path, capsys, scene):
    sim, _ = scene
    csv_path = _write_csv(tmp_path / "ctl.csv", range(10), sim["image"], sim["object"], header=False)
    code, out, err = _run(["resect", "--points", csv_path, "--focal", "152", "--film"], capsys)
    assert code == 0, err
    assert "refined:" in out and "M = R3(kappa) R2(phi) R1(omega)" in out and "rms image residual" in out


def test_resect_help_states_the_conventions(capsys):
    with pytest.raises(SystemExit):
        main(["resect", "--help"])
    text = capsys.readouterr().out
    assert "R3(kappa) R2(phi) R1(omega)" in text and "y up" in text and "y down" in text


@pytest.mark.parametrize(
    "case, code",
    [
        ("missing_file", "file_not_found"),
        ("bad_number", "bad_number"),
        ("few_plane", "too_few_points"),
        ("mirrored", "mirrored_image"),
        ("wrong_focal", "focal_inconsistent"),
        ("no_pp", "bad_arguments"),
        ("duplicate", "duplicate_id"),
    ],
)
def test_resect_bad_input_exit_2_with_json_error(tmp_path, capsys, scene, case, code):
    sim, pixels = scene
    ids = [f"c{k}" for k in range(len(pixels))]
    path = tmp_path / "ctl.csv"
    argv_tail = ["--film"]
    xy, xyz = sim["image"], sim["object"].copy()
    if case == "few_plane":
        argv_tail += ["--plane-points", "c0,c1,c2"]  # three points marked as the plane
    if case == "mirrored":
        xy = xy * [1.0, -1.0]
    if case == "duplicate":
        ids[3] = ids[2]
    _write_csv(path, ids, xy, xyz)
    if case == "bad_number":
        path.write_text(path.read_text().replace(f"c5,", "c5,abc", 1))
    if case == "missing_file":
        path = tmp_path / "nope.csv"
    if case == "no_pp":
        argv_tail = ["--pixel-size", "0.012"]
    focal = "900" if case == "wrong_focal" else "152"
    status, out, err = _run(["resect", "--points", str(path), "--focal", focal, *argv_tail, "--json"], capsys)
    assert status == 2
    data = json.loads(out)
    assert data == {"ok": False, "error": {"code": code, "message": data["error"]["message"]}}
    assert data["error"]["message"] and "Traceback" not in err


def test_rectify_cli_writes_image_and_world_file(tmp_path, capsys):
    import cv2  # a dependency (pyproject.toml): fail, never skip
    H = np.array([[1.0, 0.001, -0.0005], [40.0, 5.0, 0.8], [400.0, -0.5, -5.0]])  # plane -> pixels, 1-first
    obj = np.array([[0, 0], [60, 0], [60, 50], [0, 50], [30, 20.0]])
    h = np.column_stack([np.ones(5), obj]) @ H.T
    pix = h[:, 1:] / h[:, :1]
    img = np.full((480, 640, 3), 90, np.uint8)
    cv2.imwrite(str(tmp_path / "photo.png"), img)
    rows = ["id,x,y,X,Y"] + [f"p{k},{float(a)!r},{float(b)!r},{float(X)!r},{float(Y)!r}" for k, ((a, b), (X, Y)) in enumerate(zip(pix, obj))]
    (tmp_path / "pts.csv").write_text("\n".join(rows) + "\n")
    out_png = tmp_path / "ortho.png"
    code, out, err = _run(["rectify", "--image", str(tmp_path / "photo.png"), "--points", str(tmp_path / "pts.csv"),
                           "--gsd", "0.5", "--out", str(out_png), "--json"], capsys)
    assert code == 0, err
    data = json.loads(out)
    assert data["ok"] and data["method"] == "least_squares" and data["rms_pixels"] < 1e-8
    assert out_png.exists() and (tmp_path / "ortho.pgw").exists()
    world = [float(v) for v in (tmp_path / "ortho.pgw").read_text().split()]
    assert world[:4] == [0.5, 0.0, 0.0, -0.5] and world[4:] == data["upper_left_centre"]
    back = cv2.imread(str(out_png))
    assert back.shape[:2] == (data["size"][1], data["size"][0])
    # bad gsd and missing image: exit 2 with a JSON error
    code, out, _ = _run(["rectify", "--image", str(tmp_path / "photo.png"), "--points", str(tmp_path / "pts.csv"),
                         "--gsd", "0", "--out", str(out_png), "--json"], capsys)
    assert code == 2 and json.loads(out)["error"]["code"] == "bad_gsd"
    code, out, _ = _run(["rectify", "--image", str(tmp_path / "none.png"), "--points", str(tmp_path / "pts.csv"),
                         "--gsd", "1", "--out", str(out_png), "--json"], capsys)
    assert code == 2 and json.loads(out)["error"]["code"] == "file_not_found"
