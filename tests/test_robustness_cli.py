"""Adversarial bad input for ``apdesk solve | export | resect | rectify``, run as a user runs them.

The promise under test: bad input gets exit code 2 and a clear one-line message naming the problem
(with ``--json`` exactly one JSON object ``{"ok": false, "error": {"code", "message"}}``), never a
traceback, never NaN or Infinity in any output, never a half-written file left as if complete.
Every JSON output is parsed with a strict parser that rejects ``NaN`` / ``Infinity``.

Most cases run ``python -m apdesk`` in a subprocess (the real entry point: a traceback would show on
stderr); the many-case tables call :func:`apdesk.cli.main` in-process to stay fast. The scenes are
synthetic pinhole pairs with exactly known geometry; images are a few dozen pixels.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

from apdesk.cli import main

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402
from planted_bug import environment as planted_bug_environment  # noqa: E402
from planted_bug import run_with_planted_bug  # noqa: E402

# -----------------------------------------------------------------------------------------
# helpers
# -----------------------------------------------------------------------------------------


def _reject_constant(name: str):
    raise ValueError(f"non-finite JSON constant {name} in the output")


def strict_json(text: str) -> dict:
    """Exactly one JSON object on stdout, with no NaN / Infinity anywhere."""
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected exactly one JSON line, got {text!r}"
    obj = json.loads(lines[0], parse_constant=_reject_constant)
    assert isinstance(obj, dict)
    return obj


_DROP_FILE_PRIVILEGES = ["setpriv", "--bounding-set=-dac_override,-dac_read_search,-fowner"]


@functools.lru_cache(maxsize=1)
def permissions_apply() -> list[str] | None:
    """A command prefix under which file modes are enforced (``[]`` for a normal user), or None when impossible.

    Root ignores ``chmod``; ``setpriv`` dropping the DAC capabilities makes root obey file modes again.
    """
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        os.chmod(d, 0o500)
        try:
            probe = subprocess.run([*_DROP_FILE_PRIVILEGES, sys.executable, "-c",
                                    f"open({os.path.join(d, 'x')!r}, 'w')"], capture_output=True)
        finally:
            os.chmod(d, 0o700)
    return _DROP_FILE_PRIVILEGES if probe.returncode != 0 else None


def cli(*args: str, cwd: Path | None = None, console: str = "utf-8", enforce_permissions: bool = False
        ) -> tuple[int, str, str]:
    """Run ``python -m apdesk ARGS`` as a user would; returns ``(exit code, stdout, stderr)``.

    ``console``: the encoding of the terminal (``"ascii"``: one that cannot show non-ASCII paths).
    ``enforce_permissions``: file modes apply even when the tests run as root (else the test is skipped).
    """
    prefix: list[str] = []
    if enforce_permissions:
        prefix = permissions_apply()
        if prefix is None:
            pytest.skip("running as root without setpriv: file modes cannot be enforced")
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", PYTHONIOENCODING=console)
    proc = subprocess.run([*prefix, sys.executable, "-m", "apdesk", *map(str, args)], capture_output=True, text=True,
                          encoding="utf-8", errors="replace", cwd=cwd, env=env, timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, proc.stdout, proc.stderr


def expect_error(rc: int, out: str, code: str | tuple[str, ...], *in_message: str) -> dict:
    """Exit 2 with the JSON error object carrying ``code`` and a one-line message containing ``in_message``."""
    codes = (code,) if isinstance(code, str) else code
    obj = strict_json(out)
    assert rc == 2, (rc, obj)
    assert obj["ok"] is False, obj
    assert obj["error"]["code"] in codes, obj
    message = obj["error"]["message"]
    assert message and "\n" not in message and "Traceback" not in message
    for part in in_message:
        assert part in message, (part, message)
    return obj


def in_process(capsys, *args: str) -> tuple[int, str, str]:
    """``apdesk ARGS`` through :func:`apdesk.cli.main` (an escaping exception fails the test)."""
    rc = main([str(a) for a in args])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


_rotation, _LOOK_DOWN = rs.rotation, rs.LOOK_DOWN  # the test renderer's camera conventions


def _project(K: np.ndarray, R: np.ndarray, C: np.ndarray, X: np.ndarray) -> np.ndarray:
    v = (X - C) @ R.T @ K.T
    return v[:, :2] / v[:, 2:3]


def stereo_scene(n: int = 12, kind: str = "oblique", seed: int = 0, size: tuple[int, int] = (64, 48)):
    """Pixel coordinates ``(ids, roles, xl (n,2), xr (n,2))`` of a synthetic pair, exact (noise-free).

    ``kind``: ``"oblique"`` (convergent pair, finite epipoles), ``"normal"`` (vertical aerial pair, same
    attitude, base along the image x axis: both epipoles at infinity), ``"near_vertical"`` (the right
    photograph tilted by 1e-4 rad: epipoles very far), ``"planar"`` (every object point on one plane),
    ``"g3_in_plane"`` (G3 in the plane of G0 G1 G2, the other points off it). G0..G3 are the first four.
    """
    rng = np.random.default_rng(seed)
    w, h = size
    f = 2.5 * w  # the object area (90 x 70 m from 250-400 m) fills the image
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    basic = np.array([[-40.0, -30, 0], [40, -35, 5], [-35, 30, 3], [5, 0, 40]])
    ties = np.column_stack([rng.uniform(-45, 45, n - 4), rng.uniform(-35, 35, n - 4), rng.uniform(-5, 30, n - 4)])
    X = np.vstack([basic, ties])
    if kind == "planar":
        X[:, 2] = 0.0
    if kind == "g3_in_plane":
        X[:4, 2] = 0.0
    if kind in ("normal", "near_vertical"):
        tilt = 1e-4 if kind == "near_vertical" else 0.0
        Rl, Rr = _LOOK_DOWN, _rotation(tilt, 0.0, 0.0) @ _LOOK_DOWN
        Cl, Cr = np.array([-15.0, 0, 400]), np.array([15.0, 0, 400])
    else:
        Rl, Rr = _rotation(0.05, -0.2, 0.02) @ _LOOK_DOWN, _rotation(-0.03, 0.25, -0.04) @ _LOOK_DOWN
        Cl, Cr = np.array([-60.0, 0, 250]), np.array([60.0, 5, 240])
    ids = [f"p{i}" for i in range(n)]
    roles = ["G0", "G1", "G2", "G3"] + [""] * (n - 4)
    return ids, roles, _project(K, Rl, Cl, X), _project(K, Rr, Cr, X)


HEADER = "id,role,left_x,left_y,right_x,right_y"


def points_csv_text(ids, roles, xl, xr) -> str:
    rows = [HEADER]
    for pid, role, a, b in zip(ids, roles, xl, xr):
        rows.append(f"{pid},{role},{float(a[0])!r},{float(a[1])!r},{float(b[0])!r},{float(b[1])!r}")
    return "\n".join(rows) + "\n"


def write(path: Path, text: str | bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _rows(n: int = 12, kind: str = "oblique") -> list[str]:
    return points_csv_text(*stereo_scene(n, kind)).splitlines()


def _replace_line(lines: list[str], number: int, new: str) -> str:
    """The CSV with its 1-based line ``number`` replaced."""
    out = list(lines)
    out[number - 1] = new
    return "\n".join(out) + "\n"


def _with_field(lines: list[str], number: int, column: int, value: str) -> str:
    fields = lines[number - 1].split(",")
    fields[column] = value
    return _replace_line(lines, number, ",".join(fields))


def _tiny_rgb(seed: int = 0, size: tuple[int, int] = (64, 48)) -> np.ndarray:
    return (np.random.default_rng(seed).random((size[1], size[0], 3)) * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def pair_dir(tmp_path_factory) -> Path:
    """A point CSV and two tiny 64 x 48 colour PNGs of the oblique scene, plus damaged image variants."""
    d = tmp_path_factory.mktemp("pair")
    write(d / "points.csv", points_csv_text(*stereo_scene(12, "oblique")))
    for name, seed in (("left.png", 1), ("right.png", 2)):
        cv2.imwrite(str(d / name), _tiny_rgb(seed))
    png = (d / "left.png").read_bytes()
    ok, jpg = cv2.imencode(".jpg", _tiny_rgb(3))
    assert ok
    jpg = jpg.tobytes()
    tif_path = d / "left.tif"
    tifffile.imwrite(tif_path, _tiny_rgb(4))
    tif = tif_path.read_bytes()
    write(d / "truncated.png", png[: len(png) // 2])
    write(d / "truncated.jpg", jpg[: len(jpg) // 2])
    write(d / "truncated.tif", tif[: len(tif) // 2])
    write(d / "header_only.png", png[:33])  # signature + IHDR: the size, no pixels
    write(d / "header_only.jpg", jpg[: jpg.index(b"\xff\xda")])  # up to the start of scan
    write(d / "empty.png", b"")
    write(d / "garbage.png", bytes(np.random.default_rng(5).integers(0, 256, 3000, dtype=np.uint8)))
    (d / "directory.png").mkdir()
    return d


# -----------------------------------------------------------------------------------------
# apdesk solve: point CSV
# -----------------------------------------------------------------------------------------


def test_solve_exactly_eight_pairs_solves_and_the_json_is_strict(tmp_path):
    csv = write(tmp_path / "eight.csv", points_csv_text(*stereo_scene(8)))
    rc, out, err = cli("solve", "--points", csv, "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True, obj
    assert obj["points_used"] == 8
    assert obj["rms_epipolar_px"] < 1e-6  # exact data: the correlation fits every point
    assert obj["epipole_left"]["affine"] is not None and obj["epipole_left"]["pixel"] is not None


def test_solve_seven_pairs_is_a_clear_error(tmp_path):
    csv = write(tmp_path / "seven.csv", points_csv_text(*stereo_scene(7)))
    expect_error(*cli("solve", "--points", csv, "--json")[:2], "too_few_points", "7", "at least 8")


def test_solve_text_mode_error_is_one_line_on_stderr(tmp_path):
    csv = write(tmp_path / "seven.csv", points_csv_text(*stereo_scene(7)))
    rc, out, err = cli("solve", "--points", csv)
    assert rc == 2 and out == ""
    assert err.startswith("apdesk: error: ") and err.count("\n") == 1 and "at least 8" in err


def test_solve_vertical_aerial_pair_with_epipoles_at_infinity(tmp_path):
    """Same attitude, base along x: both epipoles at infinity — solves; affine / pixel epipoles are null."""
    csv = write(tmp_path / "normal.csv", points_csv_text(*stereo_scene(12, "normal")))
    rc, out, _ = cli("solve", "--points", csv, "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True, obj
    for side in ("epipole_left", "epipole_right"):
        assert obj[side]["affine"] is None and obj[side]["pixel"] is None
        w = np.array(obj[side]["homogeneous"])
        assert abs(w[0]) < 1e-9 * np.linalg.norm(w)
    assert obj["rms_epipolar_px"] < 1e-6
    assert all(np.isfinite(m["y"]).all() for m in obj["model"])
    rc, out, _ = cli("solve", "--points", csv)  # the readable report too
    assert rc == 0 and "at infinity" in out and "nan" not in out.lower()


def test_solve_near_vertical_pair_far_epipoles_is_finite(tmp_path, capsys):
    csv = write(tmp_path / "near.csv", points_csv_text(*stereo_scene(12, "near_vertical")))
    rc, out, _ = in_process(capsys, "solve", "--points", csv, "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True and obj["rms_epipolar_px"] < 1e-6


def test_solve_non_ascii_path_with_spaces(tmp_path):
    csv = write(tmp_path / "Mérton Äüß dir" / "pünkte 1 ½.csv", points_csv_text(*stereo_scene(10)))
    rc, out, _ = cli("solve", "--points", csv, "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True and obj["input"] == str(csv)
    rc, out, _ = cli("solve", "--points", csv)
    assert rc == 0 and str(csv) in out


LINES = _rows(12)  # line 1 header, line k+2 is point p{k}


def _short_id(value):
    """The test id of a long CSV text: its length (a 300 kB id would end up in PYTEST_CURRENT_TEST, which the CLI
    subprocess inherits, and exceed the kernel's limit of one environment string before pytest 9.2)."""
    return f"{len(value)}-chars" if isinstance(value, (str, bytes)) and len(value) > 64 else None


@pytest.mark.parametrize("name, text, code, parts", [
    ("empty", "", "empty_file", ("empty",)),
    ("blank_and_comments", "\n  \n# nothing\n", "empty_file", ("empty",)),
    ("header_only", HEADER + "\n", "missing_basic_point", ("G0",)),
    ("malformed_number", _with_field(LINES, 7, 2, "12.5x"), "bad_number", ("line 7", "left_x", "12.5x")),
    ("comma_decimal", _with_field(LINES, 6, 3, '"3,5"'), "bad_number", ("line 6", "left_y")),
    ("nan_literal", _with_field(LINES, 5, 4, "nan"), "bad_number", ("line 5", "right_x", "nan")),
    ("inf_literal", _with_field(LINES, 9, 5, "-Infinity"), "bad_number", ("line 9", "right_y")),
    ("overflow_literal", _with_field(LINES, 4, 2, "1e400"), "bad_number", ("line 4", "finite")),
    ("absurd_coordinate", _with_field(LINES, 8, 2, "1e300"), "bad_coordinate", ("p6", "outside any image")),
    ("hex_number", _with_field(LINES, 8, 2, "0x1F"), "bad_number", ("line 8",)),
    ("duplicate_id", _with_field(LINES, 10, 0, "p3"), "duplicate_id", ("line 10", "p3", "line 5")),
    ("duplicate_role", _with_field(LINES, 11, 1, "G2"), "duplicate_role", ("line 11", "G2")),
    ("unknown_role", _with_field(LINES, 11, 1, "G4"), "unknown_role", ("line 11",)),
    ("missing_basic_point", _with_field(LINES, 5, 1, ""), "missing_basic_point", ("G3",)),
    ("half_coordinate", _with_field(LINES, 6, 3, ""), "half_coordinate", ("line 6", "left_y")),
    ("too_many_fields", _replace_line(LINES, 6, LINES[5] + ",7"), "bad_row", ("line 6",)),
    ("open_quote", _replace_line(LINES, 6, '"p4,,1,2,3,4'), "bad_row", ("line 6",)),
    ("unknown_column", "id,role,left_x,left_y,right_x,rigth_y\n", "unknown_column", ("rigth_y",)),
    ("huge_line", "\n".join(LINES) + "\np99,," + "7" * 300_000 + ",1,2,3\n", "bad_row", ("line 14",)),
    ("huge_header", "x" * 300_000 + "\n", "bad_row", ("line 1",)),
    ("utf16", ("\n".join(LINES) + "\n").encode("utf-16"), "bad_encoding", ("not UTF-8",)),
    ("binary", bytes(range(256)) * 8, "bad_encoding", ("not UTF-8",)),
], ids=_short_id)
def test_solve_bad_csv_subprocess(tmp_path, name, text, code, parts):
    csv = write(tmp_path / f"{name}.csv", text)
    expect_error(*cli("solve", "--points", csv, "--json")[:2], code, *parts)


@pytest.mark.parametrize("kind, codes", [
    ("planar", ("coplanar_points", "g3_in_basic_plane", "critical_surface", "degenerate_configuration")),
    ("g3_in_plane", ("g3_in_basic_plane", "g3_coplanar")),
])
def test_solve_degenerate_object_configurations(tmp_path, capsys, kind, codes):
    csv = write(tmp_path / f"{kind}.csv", points_csv_text(*stereo_scene(12, kind)))
    expect_error(*in_process(capsys, "solve", "--points", csv, "--json")[:2], codes)


def aerial_scene(seed: int, n: int = 40):
    """A near-vertical aerial pair over gentle terrain (relief <= 5 % of the flying height), 0.2-1 px noise.

    Returns ``(ids, roles, xl, xr, xl_true, xr_true)``; the first four points are G0..G3.
    """
    rng = np.random.default_rng(seed)
    w, h = [(640, 480), (6000, 4500), (20000, 20000)][seed % 3]
    f = rng.uniform(0.8, 2.0) * w
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    height = 1000.0
    foot = height * w / f
    base, angle = foot * rng.uniform(0.3, 0.7), rng.uniform(-0.3, 0.3)
    Cl = np.array([-base / 2 * np.cos(angle), -base / 2 * np.sin(angle), height])
    Cr = -Cl * np.array([1, 1, -1]) + np.array([0, 0, rng.uniform(-20, 20)])
    Cr[2] = height + rng.uniform(-20, 20)
    Rl = _rotation(*rng.normal(0, np.radians(2), 2), rng.normal(0, 0.05)) @ _LOOK_DOWN
    Rr = _rotation(*rng.normal(0, np.radians(2), 2), rng.normal(0, 0.05)) @ _LOOK_DOWN
    X = np.column_stack([rng.uniform(-foot / 3, foot / 3, n), rng.uniform(-foot / 3 * h / w, foot / 3 * h / w, n),
                         rng.uniform(0, height * 0.05, n)])
    xl0, xr0 = _project(K, Rl, Cl, X), _project(K, Rr, Cr, X)
    noise = rng.uniform(0.2, 1.0)
    xl, xr = xl0 + rng.normal(0, noise, xl0.shape), xr0 + rng.normal(0, noise, xr0.shape)
    return [f"p{i}" for i in range(n)], ["G0", "G1", "G2", "G3"] + [""] * (n - 4), xl, xr, xl0, xr0


@pytest.mark.parametrize("seed", [40, 114, 60, 123])
def test_solve_gentle_aerial_terrain_is_not_called_coplanar(seed):
    """Off-plane parallax 4-45 px against 0.4-1 px noise: F fits the TRUE points to about the noise, so the pair is
    solvable (at most a warning), not 'all points lie nearly in one plane'."""
    from apdesk.core import correlation
    from apdesk.core.stereo import solve_stereo

    ids, roles, xl, xr, xl0, xr0 = aerial_scene(seed)
    F = correlation.fundamental_from_pixels(xl, xr)
    d_left, d_right = correlation.epipolar_distances(F, xl0, xr0)
    assert np.sqrt(np.mean(np.r_[d_left, d_right] ** 2)) < 1.5  # the data do determine the epipolar geometry
    solution = solve_stereo(ids, [r or None for r in roles], xl, xr)
    assert solution, (solution.error_code, solution.error_message)


def test_solve_all_points_identical_and_collinear_basic_points(tmp_path, capsys):
    ids, roles, xl, xr = stereo_scene(12)
    same = write(tmp_path / "same.csv", points_csv_text(ids, roles, np.full_like(xl, 20.0), np.full_like(xr, 30.0)))
    expect_error(*in_process(capsys, "solve", "--points", same, "--json")[:2],
                 ("coincident_basic_points", "duplicate_point"), "coincide")
    xl = xl.copy()
    xl[2] = 0.25 * xl[0] + 0.75 * xl[1]  # G2 on the line G0 G1 in the left image
    col = write(tmp_path / "collinear.csv", points_csv_text(ids, roles, xl, xr))
    expect_error(*in_process(capsys, "solve", "--points", col, "--json")[:2], "collinear_basic_points",
                 "collinear", "left")


def test_solve_the_same_point_measured_twice(tmp_path, capsys):
    ids, roles, xl, xr = stereo_scene(12)
    xl, xr = xl.copy(), xr.copy()
    xl[9], xr[9] = xl[8], xr[8]
    csv = write(tmp_path / "twice.csv", points_csv_text(ids, roles, xl, xr))
    expect_error(*in_process(capsys, "solve", "--points", csv, "--json")[:2], "duplicate_point", "p8", "p9")


def test_solve_unreadable_inputs(tmp_path, capsys):
    expect_error(*in_process(capsys, "solve", "--points", tmp_path / "absent.csv", "--json")[:2],
                 "file_not_found", "absent.csv")
    (tmp_path / "dir.csv").mkdir()
    expect_error(*in_process(capsys, "solve", "--points", tmp_path / "dir.csv", "--json")[:2],
                 "unreadable_file", "directory")
    locked = write(tmp_path / "locked.csv", "\n".join(LINES) + "\n")
    locked.chmod(0)
    locked_project = write(tmp_path / "locked.apdesk.json", json.dumps(GOOD_PROJECT))
    locked_project.chmod(0)
    try:
        expect_error(*cli("solve", "--points", locked, "--json", enforce_permissions=True)[:2], "unreadable_file",
                     "locked.csv", "ermission denied")
        expect_error(*cli("solve", locked_project, "--json", enforce_permissions=True)[:2], "unreadable_file",
                     "locked.apdesk.json")
    finally:
        locked.chmod(0o644)
        locked_project.chmod(0o644)


@pytest.mark.parametrize("value, code", [("inf,0,0", "bad_axis_point"), ("1,2", "bad_axis_point"),
                                         ("a,b,c", "bad_axis_point"), ("0,0,0", "axis_point_degenerate"),
                                         ("1e200,1e200,1e200", "bad_axis_point"), ("1e20,-1e20,3", "bad_axis_point")])
def test_solve_bad_axis_point(tmp_path, capsys, value, code):
    csv = write(tmp_path / "p.csv", "\n".join(LINES) + "\n")
    expect_error(*in_process(capsys, "solve", "--points", csv, f"--axis-point={value}", "--json")[:2], code)


# -----------------------------------------------------------------------------------------
# apdesk solve: project files
# -----------------------------------------------------------------------------------------


def _project_dict(images=("left.png", "right.png"), n: int = 12, kind: str = "oblique") -> dict:
    ids, roles, xl, xr = stereo_scene(n, kind)
    points = [{"id": i, "role": r or None, "left": [float(v) for v in a], "right": [float(v) for v in b]}
              for i, r, a, b in zip(ids, roles, xl, xr)]
    return {"format": "apdesk-project", "version": 1,
            "images": {"left": images[0], "right": images[1]}, "points": points, "settings": {}}


def _with_point(doc: dict, index: int, **changes) -> dict:
    doc = json.loads(json.dumps(doc))
    doc["points"][index].update(changes)
    return doc


GOOD_PROJECT = _project_dict()


@pytest.mark.parametrize("name, text, code, parts", [
    ("truncated_json", json.dumps(GOOD_PROJECT)[:200], "bad_json", ("line 1", "column")),
    ("nan_in_json", json.dumps(GOOD_PROJECT).replace(str(GOOD_PROJECT["points"][5]["left"][0]), "NaN", 1),
     "bad_json", ("NaN",)),
    ("overflow_float", json.dumps(GOOD_PROJECT).replace(str(GOOD_PROJECT["points"][5]["left"][0]), "1e400", 1),
     "bad_coordinate", ("points[5]",)),
    ("overflow_int", json.dumps(_with_point(GOOD_PROJECT, 5, left=[10 ** 400, 1])), "bad_coordinate", ("points[5]",)),
    ("deeply_nested", '{"format": "apdesk-project", "version": 1, "settings": {"x": ' + "[" * 200_000
     + "]" * 200_000 + "}}", "bad_json", ("nested",)),
    ("wrong_format", json.dumps(dict(GOOD_PROJECT, format="something-else")), "not_a_project", ("something-else",)),
    ("top_level_list", "[1, 2, 3]", "not_a_project", ("JSON object",)),
    ("newer_version", json.dumps(dict(GOOD_PROJECT, version=99)), "newer_version", ("99", "update")),
    ("version_string", json.dumps(dict(GOOD_PROJECT, version="1")), "bad_version", ("version",)),
    ("bad_point_left", json.dumps(_with_point(GOOD_PROJECT, 2, left=[1, 2, 3])), "bad_coordinate", ("points[2]",)),
    ("bad_role", json.dumps(_with_point(GOOD_PROJECT, 7, role="G9")), "bad_role", ("G9",)),
    ("duplicate_id", json.dumps(_with_point(GOOD_PROJECT, 7, id="p3")), "duplicate_id", ("p3",)),
    ("duplicate_role", json.dumps(_with_point(GOOD_PROJECT, 7, role="G1")), "duplicate_role", ("G1",)),
    ("axis_setting", json.dumps(dict(GOOD_PROJECT, settings={"axis_point": [1, "x"]})), "bad_setting",
     ("axis_point",)),
    ("empty", "", "empty_file", ("empty",)),
    ("binary", "\x00\x01\x02", "bad_json", ()),
])
def test_solve_bad_project_file(tmp_path, capsys, name, text, code, parts):
    path = write(tmp_path / f"{name}.apdesk.json", text)
    expect_error(*in_process(capsys, "solve", path, "--json")[:2], code, *parts)


def test_solve_bad_project_subprocess_and_missing_images_do_not_matter(tmp_path):
    bad = write(tmp_path / "bad.apdesk.json", json.dumps(dict(GOOD_PROJECT, version=3)))
    expect_error(*cli("solve", bad, "--json")[:2], "newer_version")
    # the images of a project are not needed to solve it
    good = write(tmp_path / "ü project" / "p.apdesk.json", json.dumps(_project_dict(("nope/l.png", "nope/r.png"))))
    rc, out, _ = cli("solve", good, "--json")
    assert rc == 0 and strict_json(out)["ok"] is True


# -----------------------------------------------------------------------------------------
# apdesk export
# -----------------------------------------------------------------------------------------


def _export_args(d: Path, out: Path, left: str = "left.png", right: str = "right.png", *extra: str) -> list:
    return ["export", "--points", d / "points.csv", "--left", d / left, "--right", d / right, "--out", out,
            "--json", *extra]


def _listing(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def test_export_good_pair_writes_a_strict_json(pair_dir, tmp_path):
    out = tmp_path / "ü out dir" / "pair 1"
    rc, stdout, _ = cli(*_export_args(pair_dir, out))
    obj = strict_json(stdout)
    assert rc == 0 and obj["ok"] is True, obj
    assert sorted(obj["files"]) == ["anaglyph.png", "left_normal.png", "normal_case.json", "right_normal.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted(obj["files"])  # no temporary names left
    doc = json.loads((out / "normal_case.json").read_text(), parse_constant=_reject_constant)
    assert np.all(np.isfinite(doc["H_left"])) and doc["vertical_parallax_px"]["rms"] < 1e-6


def test_export_report_on_an_ascii_console_with_a_non_ascii_path(pair_dir, tmp_path):
    out = tmp_path / "Ergebnis ü л"
    rc, stdout, _ = cli(*[a for a in _export_args(pair_dir, out) if a != "--json"], console="ascii")
    assert rc == 0 and "wrote" in stdout and "\\xfc" in stdout  # escaped, not a UnicodeEncodeError traceback
    assert (out / "normal_case.json").exists()


@pytest.mark.parametrize("image, code", [
    ("truncated.png", "truncated_image"), ("truncated.jpg", "truncated_image"), ("truncated.tif", "truncated_image"),
    ("header_only.png", "truncated_image"), ("empty.png", "unsupported_image"), ("garbage.png", "unsupported_image"),
    ("directory.png", "unreadable_file"), ("absent.png", "file_not_found"),
])
def test_export_broken_images_exit_2_and_write_nothing(pair_dir, tmp_path, image, code):
    out = tmp_path / "out"
    expect_error(*cli(*_export_args(pair_dir, out, image))[:2], code, image)
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.parametrize("image", ["header_only.png", "header_only.jpg"])
def test_export_homographies_only_reads_just_the_header(pair_dir, tmp_path, capsys, image):
    out = tmp_path / "h"
    rc, stdout, _ = in_process(capsys, *_export_args(pair_dir, out, image, image, "--homographies-only"))
    obj = strict_json(stdout)
    assert rc == 0 and obj["ok"] is True and obj["files"] == ["normal_case.json"], obj
    assert sorted(p.name for p in out.iterdir()) == ["normal_case.json"]
    doc = json.loads((out / "normal_case.json").read_text(), parse_constant=_reject_constant)
    assert doc["inputs"]["left_size"] == [64, 48]


def test_export_with_an_empty_out_writes_nothing(pair_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    expect_error(*in_process(capsys, *_export_args(pair_dir, ""))[:2], "bad_arguments", "--out")
    assert list(tmp_path.iterdir()) == []


def test_export_into_a_file_or_below_one(pair_dir, tmp_path, capsys):
    target = write(tmp_path / "taken", "precious")
    expect_error(*in_process(capsys, *_export_args(pair_dir, target))[:2], "bad_output", "not a directory")
    expect_error(*in_process(capsys, *_export_args(pair_dir, target / "sub"))[:2], "bad_output")
    assert target.read_text() == "precious"


def test_export_into_a_read_only_directory_and_unreadable_images(pair_dir, tmp_path):
    """Named before any work (not as a hidden temporary file), nothing written, exit 2."""
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    locked = tmp_path / "locked.png"
    locked.write_bytes((pair_dir / "left.png").read_bytes())
    locked.chmod(0)
    try:
        expect_error(*cli(*_export_args(pair_dir, out), enforce_permissions=True)[:2], "bad_output",
                     "cannot write into the output directory", "ermission denied")
        expect_error(*cli(*_export_args(pair_dir, out / "sub"), enforce_permissions=True)[:2], "bad_output",
                     "cannot create")
        assert list(out.iterdir()) == []
        expect_error(*cli(*_export_args(pair_dir, tmp_path / "o", str(locked), "right.png", "--homographies-only"),
                          enforce_permissions=True)[:2], "unreadable_file", "locked.png")
    finally:
        out.chmod(0o755)
        locked.chmod(0o644)


def test_export_interrupted_by_a_failing_writer_leaves_the_old_export(pair_dir, tmp_path, capsys, monkeypatch):
    from apdesk.export import writer

    out = tmp_path / "out"
    assert in_process(capsys, *_export_args(pair_dir, out))[0] == 0
    before = _listing(out)
    calls = []
    real = writer._encode_to_file

    def failing_second_image(path, image, params):
        calls.append(path)
        if len(calls) == 2:
            raise writer.ExportError("write_failed", f"{path}: disk full (injected)")
        real(path, image, params)

    monkeypatch.setattr(writer, "_encode_to_file", failing_second_image)
    expect_error(*in_process(capsys, *_export_args(pair_dir, out, "right.png", "left.png"))[:2], "write_failed",
                 "disk full")
    assert _listing(out) == before  # the earlier export, byte for byte; no partial file


@pytest.mark.parametrize("interrupt", ["ctrl_c", "sigterm"])
def test_export_interrupted_by_the_user_removes_unfinished_files(pair_dir, tmp_path, capsys, monkeypatch, interrupt):
    import signal

    from apdesk.export import writer

    out = tmp_path / "out"
    real = writer._encode_to_file
    calls = []

    def interrupted_second_image(path, image, params):
        calls.append(path)
        real(path, image, params)
        if len(calls) == 2:
            if interrupt == "ctrl_c":
                raise KeyboardInterrupt
            os.kill(os.getpid(), signal.SIGTERM)  # the handler raises inside this call

    monkeypatch.setattr(writer, "_encode_to_file", interrupted_second_image)
    before = signal.getsignal(signal.SIGTERM)
    rc, stdout, _ = in_process(capsys, *_export_args(pair_dir, out))
    obj = strict_json(stdout)
    assert rc == 130 and obj["ok"] is False and obj["error"]["code"] == "interrupted"
    assert list(out.iterdir()) == []  # both finished temporary images removed
    assert signal.getsignal(signal.SIGTERM) is before


def _export_with_a_planted_bug(pair_dir: Path, out: Path, tmp_path: Path, function: str) -> tuple[dict, Path]:
    """``apdesk export --json`` in a real subprocess whose ``apdesk.export.writer.FUNCTION`` raises (a bug)."""
    state = tmp_path / "state"
    proc = run_with_planted_bug(_export_args(pair_dir, out), planted_bug_environment(XDG_STATE_HOME=str(state)),
                                tmp_path, "apdesk.export.writer", function,
                                'raise RuntimeError("resampler exploded (injected)")')
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stderr == ""
    obj = strict_json(proc.stdout)
    assert obj["ok"] is False and obj["error"]["code"] == "internal_error", obj
    assert "Traceback" not in obj["error"]["message"] and "RuntimeError" in obj["error"]["message"]
    log = Path(obj["error"]["log"])
    assert log.parent == state / "apdesk"
    return obj, log


def test_export_unexpected_error_is_reported_as_a_bug_with_a_log(pair_dir, tmp_path):
    """A bug inside the export is exit 3 with a log holding the traceback, not "bad input"; nothing is left."""
    out = tmp_path / "out"
    _, log = _export_with_a_planted_bug(pair_dir, out, tmp_path, "warp_to_normal_case")
    text = log.read_text()
    assert "Traceback" in text and "resampler exploded (injected)" in text and "warp_to_normal_case" in text
    assert list(out.iterdir()) == []


def test_export_bug_after_the_images_keeps_the_old_export(pair_dir, tmp_path, capsys):
    """Both new images are already written (under temporary names) when the bug hits: they go, the old set stays."""
    out = tmp_path / "out"
    assert in_process(capsys, *_export_args(pair_dir, out))[0] == 0
    before = _listing(out)
    _, log = _export_with_a_planted_bug(pair_dir, out, tmp_path, "anaglyph")
    assert "anaglyph" in log.read_text()
    assert _listing(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # no .partial / .previous / lock files


def test_export_commit_failure_rolls_back_to_the_old_export(pair_dir, tmp_path, capsys, monkeypatch):
    """A rename failing half-way through the commit must not leave new images beside the old JSON."""
    out = tmp_path / "out"
    assert in_process(capsys, *_export_args(pair_dir, out))[0] == 0
    before = _listing(out)
    real_replace = os.replace

    def failing_json_rename(src, dst):
        if Path(dst).name == "normal_case.json" and ".partial-" in Path(src).name:
            raise OSError(28, "No space left on device", str(dst))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_json_rename)
    expect_error(*in_process(capsys, *_export_args(pair_dir, out, "right.png", "left.png"))[:2], "write_failed",
                 "normal_case.json")
    monkeypatch.setattr(os, "replace", real_replace)
    assert _listing(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # no .partial / .previous files


def test_export_output_name_taken_by_a_directory(pair_dir, tmp_path, capsys):
    out = tmp_path / "out"
    assert in_process(capsys, *_export_args(pair_dir, out))[0] == 0
    (out / "right_normal.png").unlink()
    (out / "right_normal.png").mkdir()
    before = _listing(out)
    expect_error(*in_process(capsys, *_export_args(pair_dir, out, "right.png", "left.png"))[:2], "bad_output",
                 "right_normal.png", "directory")
    assert _listing(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted([*before, "right_normal.png"])


def test_export_bad_points_and_bad_project(pair_dir, tmp_path, capsys):
    nan = write(tmp_path / "nan.csv", _with_field(LINES, 7, 2, "nan"))
    rc, out, _ = in_process(capsys, "export", "--points", nan, "--left", pair_dir / "left.png", "--right",
                            pair_dir / "right.png", "--out", tmp_path / "o", "--json")
    expect_error(rc, out, "bad_number", str(nan), "line 7", "left_x")  # the file is named, as in solve
    seven = write(tmp_path / "seven.csv", points_csv_text(*stereo_scene(7)))
    rc, out, _ = in_process(capsys, "export", "--points", seven, "--left", pair_dir / "left.png", "--right",
                            pair_dir / "right.png", "--out", tmp_path / "o", "--json")
    expect_error(rc, out, "too_few_points")
    no_images = write(tmp_path / "p.apdesk.json", json.dumps(dict(GOOD_PROJECT, images={"left": None,
                                                                                         "right": "r.png"})))
    expect_error(*in_process(capsys, "export", no_images, "--out", tmp_path / "o", "--json")[:2], "missing_image")
    missing = write(tmp_path / "q.apdesk.json", json.dumps(GOOD_PROJECT))  # left.png next to it does not exist
    expect_error(*in_process(capsys, "export", missing, "--out", tmp_path / "o", "--json")[:2], "file_not_found")
    newer = write(tmp_path / "n.apdesk.json", json.dumps(dict(GOOD_PROJECT, version=7)))
    expect_error(*in_process(capsys, "export", newer, "--out", tmp_path / "o", "--json")[:2], "newer_version")
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


@pytest.mark.parametrize("kind, seed", [("normal", 31), ("near_vertical", 31)])
def test_export_noisy_vertical_pair_whose_base_plane_crosses_the_image(tmp_path, capsys, kind, seed):
    """0.3 px noise puts the epipole a few image widths away; the 3.3 plane's vanishing line then crosses the left
    image and the projective correction must repair it (it used to miss the narrow θ window: 'folded')."""
    ids, roles, xl, xr = stereo_scene(30, kind, seed=seed, size=(640, 480))
    rng = np.random.default_rng(seed)
    xl, xr = xl + rng.normal(0, 0.3, xl.shape), xr + rng.normal(0, 0.3, xr.shape)
    csv = write(tmp_path / "noisy.csv", points_csv_text(ids, roles, xl, xr))
    ok, png = cv2.imencode(".png", np.zeros((480, 640), np.uint8))
    header = write(tmp_path / "header.png", png.tobytes()[:33])
    rc, out, _ = in_process(capsys, "export", "--points", csv, "--left", header, "--right", header, "--out",
                            tmp_path / "h", "--homographies-only", "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True, obj
    assert obj["vertical_parallax_px"]["rms"] < 1.0


def test_export_epipoles_at_infinity_homographies(pair_dir, tmp_path, capsys):
    csv = write(tmp_path / "normal.csv", points_csv_text(*stereo_scene(12, "normal")))
    rc, out, _ = in_process(capsys, "export", "--points", csv, "--left", pair_dir / "header_only.png", "--right",
                            pair_dir / "header_only.png", "--out", tmp_path / "h", "--homographies-only", "--json")
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True and obj["vertical_parallax_px"]["max"] < 1e-6, obj


# -----------------------------------------------------------------------------------------
# apdesk resect, apdesk rectify
# -----------------------------------------------------------------------------------------


def _control_rows(n: int = 8) -> list[list[float]]:
    """Pixel x, y and object X, Y, Z of a photograph 1000 m above a plane (two points off it)."""
    rng = np.random.default_rng(1)
    K = np.array([[15000.0, 0, 320], [0, 15000.0, 240], [0, 0, 1]])
    R = _rotation(0.05, 0.03, 0.3) @ _LOOK_DOWN
    X = np.column_stack([rng.uniform(-15, 15, n), rng.uniform(-12, 12, n), np.zeros(n)])
    X[-2:, 2] = [3.0, -2.0]
    xy = _project(K, R, np.array([10.0, 20, 1000]), X)
    return [[*a, *b] for a, b in zip(xy.tolist(), X.tolist())]


def _control_csv(path: Path, rows, header: str = "id,x,y,X,Y,Z") -> Path:
    lines = [header] if header else []
    lines += [",".join([f"c{i}", *(v if isinstance(v, str) else repr(float(v)) for v in row)])
              for i, row in enumerate(rows)]
    return write(path, "\n".join(lines) + "\n")


RESECT = ("--focal", "150", "--pixel-size", "0.01", "--principal-point", "320,240", "--json")


def test_resect_good_and_bad_input_subprocess(tmp_path):
    good = _control_csv(tmp_path / "good ü.csv", _control_rows())
    rc, out, _ = cli("resect", "--points", good, *RESECT)
    obj = strict_json(out)
    assert rc == 0 and obj["ok"] is True and obj["refined"]["rms_image_mm"] < 1e-6
    rows = _control_rows()
    rows[3][1] = "nan"
    expect_error(*cli("resect", "--points", _control_csv(tmp_path / "nan.csv", rows), *RESECT)[:2], "bad_number",
                 "line 5", "nan")


@pytest.mark.parametrize("name, rows, header, code", [
    ("empty", [], "", "no_points"),
    ("header_only", [], "id,x,y,X,Y,Z", "no_points"),
    ("three", _control_rows()[:3], "id,x,y,X,Y,Z", "too_few_points"),
    ("identical", [[5, 5, 0, 0, 0]] * 6, "id,x,y,X,Y,Z", ("collinear_points", "degenerate_configuration")),
    ("collinear", [[i, i, i, 2 * i, 0] for i in range(6)], "id,x,y,X,Y,Z",
     ("collinear_points", "degenerate_configuration")),
    ("absurd", [r[:2] + [v * 1e300 for v in r[2:]] for r in _control_rows()], "id,x,y,X,Y,Z",
     "bad_input"),
])
def test_resect_bad_configurations(tmp_path, capsys, name, rows, header, code):
    path = _control_csv(tmp_path / f"{name}.csv", rows, header)
    expect_error(*in_process(capsys, "resect", "--points", path, *RESECT)[:2], code)


@pytest.mark.parametrize("focal, code", [("0", "bad_focal"), ("-150", "bad_focal"), ("nan", "bad_focal"),
                                         ("inf", "bad_focal"), ("1e-300", "points_behind_camera"),
                                         ("1e300", "focal_inconsistent")])
def test_resect_bad_focal(tmp_path, capsys, focal, code):
    """In-process, so that a numpy warning (an error under pytest) would fail the test."""
    path = _control_csv(tmp_path / "good.csv", _control_rows())
    rc, out, _ = in_process(capsys, "resect", "--points", path, f"--focal={focal}", "--pixel-size", "0.01",
                            "--principal-point", "320,240", "--json")
    obj = expect_error(rc, out, code)
    assert len(obj["error"]["message"]) < 300  # numbers are formatted, not printed with 300 digits


PLANE_ROWS = [[0, 0, 0, 0], [63, 0, 10, 0], [63, 47, 10, -8], [0, 47, 0, -8], [30, 20, 4.9, -3.4]]


@pytest.fixture
def plane_photo(tmp_path) -> tuple[Path, Path]:
    image = tmp_path / "photo.png"
    cv2.imwrite(str(image), _tiny_rgb(7))
    return image, _control_csv(tmp_path / "plane.csv", PLANE_ROWS, "id,x,y,X,Y")


def test_rectify_good_then_bad_output_targets(plane_photo, tmp_path, capsys):
    image, points = plane_photo
    out = tmp_path / "ü rect" / "r.png"
    out.parent.mkdir()
    rc, stdout, _ = cli("rectify", "--image", image, "--points", points, "--gsd", "0.1", "--out", out, "--json")
    obj = strict_json(stdout)
    assert rc == 0 and obj["ok"] is True and Path(obj["world_file"]).exists()
    base = ("rectify", "--image", image, "--points", points, "--gsd", "0.1", "--json", "--out")
    expect_error(*in_process(capsys, *base, tmp_path)[:2], "bad_output", "directory")
    expect_error(*in_process(capsys, *base, tmp_path / "r.txt")[:2], "bad_output", ".txt")
    expect_error(*in_process(capsys, *base, tmp_path / "absent" / "r.png")[:2], "write_failed")
    (tmp_path / "w.pgw").mkdir()  # the world file name is taken: no image without its world file
    expect_error(*in_process(capsys, *base, tmp_path / "w.png")[:2], "bad_output", "w.pgw")
    assert not (tmp_path / "w.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("image, code", [("truncated.png", "truncated_image"), ("empty.png", "unsupported_image"),
                                         ("directory.png", "unreadable_file"), ("garbage.png", "unsupported_image")])
def test_rectify_broken_image(pair_dir, plane_photo, tmp_path, capsys, image, code):
    _, points = plane_photo
    out = tmp_path / "r.png"
    expect_error(*in_process(capsys, "rectify", "--image", pair_dir / image, "--points", points, "--gsd", "0.1",
                             "--out", out, "--json")[:2], code)
    assert not out.exists()


@pytest.mark.parametrize("rows, gsd, code", [
    (PLANE_ROWS[:3], "0.1", "too_few_points"),
    ([[5, 5, 1, 1]] * 4, "0.1", ("degenerate_configuration", "collinear_points")),
    ([[i, i, i, i] for i in range(4)], "0.1", ("degenerate_configuration", "collinear_points")),
    (PLANE_ROWS, "0", "bad_gsd"),
    (PLANE_ROWS, "nan", "bad_gsd"),
    (PLANE_ROWS, "1e-9", "output_too_large"),
    (PLANE_ROWS, "1e-300", "output_too_large"),
    ([[x, y, X * 1e300, Y * 1e300] for x, y, X, Y in PLANE_ROWS], "0.1", "bad_input"),
])
def test_rectify_bad_configurations(plane_photo, tmp_path, capsys, rows, gsd, code):
    image, _ = plane_photo
    points = _control_csv(tmp_path / "p.csv", rows, "id,x,y,X,Y")
    out = tmp_path / "r.png"
    obj = expect_error(*in_process(capsys, "rectify", "--image", image, "--points", points, f"--gsd={gsd}", "--out",
                                   out, "--json")[:2], code)
    assert len(obj["error"]["message"]) < 300
    assert not out.exists()
