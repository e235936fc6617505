"""``apdesk export`` end to end: outputs, formats, bad input (exit 2), atomicity under failure and cancellation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402
from test_export_geometry import _scene_points  # noqa: E402

from apdesk.cli import main  # noqa: E402
from apdesk.export import writer  # noqa: E402
from apdesk.core.rectification import apply_homography  # noqa: E402
from apdesk.export.normal_case_pair import normal_case_pair_from_solution, solve_points  # noqa: E402
from apdesk.export.resample import ExportCancelled  # noqa: E402
from apdesk.io.images import load_image  # noqa: E402
from apdesk.io.points_csv import write_points_csv  # noqa: E402

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A rendered oblique pair on disk: 8-bit grey PNGs, a 16-bit RGB TIFF pair, and the point CSV."""
    d = tmp_path_factory.mktemp("scene")
    terrain, cams, points, ul, ur = _scene_points("oblique")
    left, right = rs.render(terrain, cams[0]), rs.render(terrain, cams[1])
    cv2.imwrite(str(d / "left.png"), left)
    cv2.imwrite(str(d / "right.png"), right)
    # 16-bit colour: a different scale per channel so that channel order matters
    for name, im in (("left16.tif", left), ("right16.tif", right)):
        rgb = np.dstack([im.astype(np.uint16) * 257, im.astype(np.uint16) * 128, im.astype(np.uint16) * 64])
        tifffile.imwrite(d / name, rgb, photometric="rgb")
    write_points_csv(d / "points.csv", points)
    return d, cams, points, ul, ur


def _args(d: Path, out: Path, *extra: str, left="left.png", right="right.png") -> list[str]:
    return ["export", "--points", str(d / "points.csv"), "--left", str(d / left), "--right", str(d / right),
            "--out", str(out), *extra]


def test_export_writes_all_products_and_a_consistent_json(scene, tmp_path, capsys):
    d, cams, points, ul, ur = scene
    out = tmp_path / "out"
    assert main(_args(d, out, "--side-by-side", "--json")) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["vertical_parallax_px"]["rms"] < 0.05
    names = sorted(p.name for p in out.iterdir())
    assert names == ["anaglyph.png", "left_normal.png", "normal_case.json", "right_normal.png", "side_by_side.png"]
    doc = json.loads((out / "normal_case.json").read_text())
    for key in ("H_left", "H_right", "output_size", "T_left", "T_right", "A_left", "A_right", "z_N", "method",
                "vertical_parallax_px", "points"):
        assert key in doc
    w, h = doc["output_size"]
    left, right, ana = (load_image(out / n) for n in ("left_normal.png", "right_normal.png", "anaglyph.png"))
    assert left.shape == (h, w) and right.shape == (h, w) and left.dtype == np.uint8
    assert ana.shape == (h, w, 3)
    assert np.array_equal(ana[..., 0], left) and np.array_equal(ana[..., 1], right) and np.array_equal(ana[..., 2], right)
    assert load_image(out / "side_by_side.png").shape == (h, 2 * w)
    # the JSON's points are the measured points mapped by its H
    H_left = np.array(doc["H_left"])
    by_id = {p.id: p for p in points}
    for item in doc["points"][:5]:
        assert np.allclose(apply_homography(H_left, [by_id[item["id"]].left])[0], item["left"], rtol=0, atol=1e-9)
    # pixel probe: the warped left image equals the input at the mapped position of a measured point
    src = load_image(d / "left.png")
    pid = doc["points"][10]
    x, y = by_id[pid["id"]].left
    X, Y = pid["left"]
    assert abs(float(left[int(round(Y)), int(round(X))]) - float(src[int(round(y)), int(round(x))])) < 40


def test_sixteen_bit_colour_is_preserved_in_tif(scene, tmp_path):
    d, *_ = scene
    out = tmp_path / "out16"
    assert main(_args(d, out, "--format", "tif", "--interpolation", "lanczos", left="left16.tif",
                      right="right16.tif")) == 0
    left = load_image(out / "left_normal.tif")
    assert left.dtype == np.uint16 and left.ndim == 3 and left.shape[2] == 3
    inside = left[..., 0] > 0
    ratio = left[..., 0][inside].astype(float).mean() / left[..., 2][inside].astype(float).mean()
    assert 3.5 < ratio < 4.5  # RGB order kept (R = 257 g, B = 64 g)
    assert (out / "anaglyph.png").exists()
    # the same as 16-bit PNG, with the side-by-side image: channel order kept there too
    out_png = tmp_path / "out16png"
    assert main(_args(d, out_png, "--side-by-side", left="left16.tif", right="right16.tif")) == 0
    for name in ("left_normal.png", "side_by_side.png"):
        im = load_image(out_png / name)
        assert im.dtype == np.uint16 and im.shape[2] == 3
        inside = im[..., 0] > 0
        assert 3.5 < im[..., 0][inside].astype(float).mean() / im[..., 2][inside].astype(float).mean() < 4.5


def test_homographies_only_reads_only_the_image_sizes(scene, tmp_path, monkeypatch):
    d, *_ = scene
    import apdesk.io.images as images

    def no_decoding(*a, **k):
        raise AssertionError("the pixels were decoded")

    monkeypatch.setattr(images, "load_image", no_decoding)
    out = tmp_path / "h"
    assert main(_args(d, out, "--homographies-only")) == 0
    assert [p.name for p in out.iterdir()] == ["normal_case.json"]


def test_project_input_and_method_3_2(tmp_path, capsys):
    out = tmp_path / "merton"
    assert main(["export", str(RESOURCES / "merton" / "merton.apdesk.json"), "--out", str(out), "--method", "3.2",
                 "--homographies-only", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["method"] == "3.2" and report["vertical_parallax_px"]["rms"] < 1.0


@pytest.mark.parametrize("case", ["missing_image", "bad_csv", "too_few", "out_is_file", "both_inputs",
                                  "bad_limit", "parallax"])
def test_bad_input_exits_2_with_a_message_and_writes_nothing(scene, tmp_path, capsys, case):
    d, *_ = scene
    out = tmp_path / "out"
    args = _args(d, out, "--json")
    if case == "missing_image":
        args = _args(d, out, "--json", right="nope.png")
    elif case == "bad_csv":
        bad = tmp_path / "bad.csv"
        bad.write_text("id,role,left_x,left_y,right_x,right_y\n1,G0,abc,1,2,3\n")
        args[2] = str(bad)
    elif case == "too_few":
        few = tmp_path / "few.csv"
        lines = (d / "points.csv").read_text().splitlines()[:7]
        few.write_text("\n".join(lines) + "\n")
        args[2] = str(few)
    elif case == "out_is_file":
        out.write_text("x")
    elif case == "both_inputs":
        args.insert(1, str(RESOURCES / "merton" / "merton.apdesk.json"))
    elif case == "bad_limit":
        args += ["--max-vertical-parallax", "-1"]
    elif case == "parallax":
        args += ["--max-vertical-parallax", "1e-9"]
    assert main(args) == 2
    err = json.loads(capsys.readouterr().out)
    assert err["ok"] is False and err["error"]["message"] and err["error"]["code"]
    assert "Traceback" not in err["error"]["message"]
    if case != "out_is_file":
        assert not out.exists() or list(out.iterdir()) == []


def test_output_never_overwrites_an_input(scene, tmp_path):
    d, *_ = scene
    out = tmp_path / "same"
    out.mkdir()
    src = cv2.imread(str(d / "left.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(out / "left_normal.png"), src)
    before = (out / "left_normal.png").read_bytes()
    args = ["export", "--points", str(d / "points.csv"), "--left", str(out / "left_normal.png"), "--right",
            str(d / "right.png"), "--out", str(out)]
    assert main(args) == 2
    assert (out / "left_normal.png").read_bytes() == before


def _pair(scene):
    d, cams, points, *_ = scene
    return normal_case_pair_from_solution(solve_points(points), points, cams[0].size, cams[1].size)


def test_injected_write_failure_leaves_no_partial_output(scene, tmp_path, monkeypatch):
    d, *_ = scene
    out = tmp_path / "fail"
    out.mkdir()
    (out / "anaglyph.png").write_bytes(b"old product")  # an earlier export: untouched by a failed one
    calls = []
    real = writer._encode_to_file

    def failing(path, image, params):
        calls.append(path)
        if len(calls) == 2:
            raise writer.ExportError("write_failed", f"{path}: disk full (injected)")
        real(path, image, params)

    monkeypatch.setattr(writer, "_encode_to_file", failing)
    pair = _pair(scene)
    with pytest.raises(writer.ExportError):
        writer.export_normal_case_pair(pair, out, lambda: load_image(d / "left.png"), lambda: load_image(d / "right.png"))
    assert sorted(p.name for p in out.iterdir()) == ["anaglyph.png"]
    assert (out / "anaglyph.png").read_bytes() == b"old product"
    assert len(calls) == 2 and not calls[0].exists()


def test_cancel_between_strips_leaves_nothing(scene, tmp_path):
    d, *_ = scene
    out = tmp_path / "cancel"
    seen = []

    def cancelled():
        seen.append(1)
        return len(seen) > 3

    pair = _pair(scene)
    import apdesk.export.resample as resample

    strips = resample.STRIP_ROWS
    resample.STRIP_ROWS = 64
    try:
        with pytest.raises(ExportCancelled):
            writer.export_normal_case_pair(pair, out, lambda: load_image(d / "left.png"),
                                           lambda: load_image(d / "right.png"), cancelled=cancelled)
    finally:
        resample.STRIP_ROWS = strips
    assert list(out.iterdir()) == []


def test_strip_warping_equals_one_warp():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 65535, (90, 120, 3), dtype=np.uint16)
    H = np.array([[0.9, 0.1, 5.0], [-0.05, 1.1, 3.0], [1e-4, -2e-4, 1.0]])
    from apdesk.export.resample import warp_to_normal_case

    one = cv2.warpPerspective(img, H, (130, 100), flags=cv2.INTER_LINEAR)
    strips = warp_to_normal_case(img, H, (130, 100), "linear", strip_rows=7)
    assert strips.dtype == np.uint16 and np.array_equal(one, strips)
    # cubic: OpenCV's fixed-point weights may round differently per strip, by a few levels of 65535
    one = cv2.warpPerspective(img, H, (130, 100), flags=cv2.INTER_CUBIC)
    strips = warp_to_normal_case(img, H, (130, 100), "cubic", strip_rows=7)
    assert np.abs(one.astype(int) - strips).max() <= 4


def test_tiled_cropped_warping_of_large_images_equals_one_warp(monkeypatch):
    """Large scans are warped in tiles from crops of the input (16-bit remap limits); same pixels as one warp."""
    import apdesk.export.resample as resample

    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 255, (300, 400, 3), dtype=np.uint8), (0, 0), 3)
    H = np.array([[0.9, 0.1, 5.0], [-0.05, 1.1, 3.0], [2e-4, -3e-4, 1.0]])
    one = cv2.warpPerspective(img, H, (420, 330), flags=cv2.INTER_LANCZOS4)
    monkeypatch.setattr(resample, "LARGE_SIDE", 50)
    monkeypatch.setattr(resample, "TILE_COLS", 37)
    tiled = resample.warp_to_normal_case(img, H, (420, 330), "lanczos", strip_rows=29)
    assert np.array_equal(one, tiled)
    # a tile whose preimage misses the image stays black
    far = np.array([[1.0, 0, 600.0], [0, 1, 0], [0, 0, 1]])
    assert resample.warp_to_normal_case(img, far, (420, 330), "linear").max() == 0
