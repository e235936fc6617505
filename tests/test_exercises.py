"""The exercise sheet cannot rot: the data regenerate from their script, every answer is what apdesk computes
on the data today, the answers agree with the data's truth, and docs/exercises.md quotes them."""

from __future__ import annotations

import io
import json
import re
from contextlib import redirect_stdout
from pathlib import Path

import cv2
import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo import build_exercises as bx
from apdesk.demo.resources import resources_dir

ROOT = Path(__file__).resolve().parents[1]
SHEET = ROOT / "docs" / "exercises.md"


@pytest.fixture(scope="module")
def folder() -> Path:
    return resources_dir() / "exercises"


@pytest.fixture(scope="module")
def answers(folder) -> dict:
    return json.loads((folder / "answers.json").read_text(encoding="utf-8"))


def test_the_data_are_what_the_script_makes(folder):
    files = bx.data_files()
    on_disk = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
    assert on_disk == set(files) | {"answers.json"}
    for name, data in files.items():
        if name.endswith((".jpg", ".png")):  # encoders and resamplers differ by a little between OpenCV releases
            new = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(int)
            old = cv2.imread(str(folder / name), cv2.IMREAD_COLOR).astype(int)
            # OpenCV 4.8 re-renders the fiducial scan 0.69 grey levels (mean) from 5.1's; a changed scene moves
            # whole marks and edges, tens of levels over their area
            assert new.shape == old.shape and np.abs(new - old).mean() < 1.0, name
        elif name.endswith(".csv"):  # the same numbers to the last bits a platform's arithmetic may change
            assert _csv_numbers(data.decode()) == pytest.approx(_csv_numbers((folder / name).read_text()), rel=1e-12,
                                                                abs=1e-9), name
            assert [r.split(",")[0] for r in data.decode().splitlines()] == \
                [r.split(",")[0] for r in (folder / name).read_text().splitlines()], name
        elif name.endswith(".json"):
            assert _json_numbers(json.loads(data)) == pytest.approx(
                _json_numbers(json.loads((folder / name).read_text())), rel=1e-12, abs=1e-9), name
        else:
            assert (folder / name).read_bytes() == data, name
    assert sum(len(d) for d in files.values()) < 1_000_000  # the exercises stay small


def _csv_numbers(text: str) -> list[float]:
    return [float(v) for row in text.splitlines()[1:] for v in row.split(",")[1:] if v and not v.startswith("G")]


def _json_numbers(obj) -> list[float]:
    if isinstance(obj, dict):
        return [v for k in sorted(obj) for v in _json_numbers(obj[k])]
    if isinstance(obj, list):
        return [v for item in obj for v in _json_numbers(item)]
    return [float(obj)] if isinstance(obj, (int, float)) and not isinstance(obj, bool) else []


def _run(folder: Path, argv: list[str], scratch: Path, monkeypatch) -> tuple[int, dict]:
    monkeypatch.chdir(folder)
    out = io.StringIO()
    with redirect_stdout(out):
        code = main([a.replace("{out}", str(scratch)) for a in argv])
    return code, json.loads(out.getvalue())


@pytest.mark.parametrize("key", list(bx.EXERCISE_COMMANDS))
def test_each_answer_is_what_apdesk_computes(key, folder, answers, tmp_path, monkeypatch):
    argv, wanted = bx.EXERCISE_COMMANDS[key]
    code, output = _run(folder, argv, tmp_path, monkeypatch)
    assert code == answers[key]["exit"]
    for name, (path, _decimals) in wanted.items():
        value, stored = bx.answer_value(output, path), answers[key][name]
        if isinstance(value, float):
            assert value == pytest.approx(stored, rel=1e-7, abs=1e-9), (key, name)
        else:
            assert value == stored, (key, name)


def test_the_answers_agree_with_the_truth(folder, answers):
    stereo = json.loads((folder / "stereo" / "truth.json").read_text())
    noisy = answers["noisy"]
    assert 0.35 < noisy["sigma0_px"] < 0.7 and noisy["dof"] == 30 - 7  # 0.5 px of noise, 30 points
    assert np.hypot(noisy["epipole_left_x"] - stereo["epipole_left_px"][0],
                    noisy["epipole_left_y"] - stereo["epipole_left_px"][1]) < 0.1 * np.hypot(*stereo["epipole_left_px"])
    assert answers["too_few"] == {"exit": 2, "code": "too_few_points"}
    assert answers["coplanar"] == {"exit": 2, "code": "g3_in_basic_plane"}
    assert answers["infinity"]["left_at_infinity"] and answers["infinity"]["right_at_infinity"]
    assert answers["method_33"]["z_N"] != pytest.approx(answers["method_32"]["z_N"], abs=1e-5)
    scan = json.loads((folder / "scan" / "truth.json").read_text())
    got = answers["scan"]
    assert [got["pixel_x_um"], got["pixel_y_um"]] == pytest.approx([1000 * v for v in scan["scanner_pixel_mm"]], rel=1e-3)
    assert got["rotation_deg"] == pytest.approx(scan["scan_rotation_deg"], abs=0.02)
    assert scan["roof_point"] not in got["plane_points"]
    for name, true in zip(("XL", "YL", "ZL"), scan["XL_YL_ZL"]):
        assert abs(got[name] - true) < 3.0  # metres, from 1500 m with 0.2 px (50 µm) measurements
    assert answers["scan_first_row_plane"]["ZL"] == pytest.approx(got["ZL"], abs=1e-6)
    assert answers["facade"]["rms_object_m"] < 0.02


def _quoted(value, decimals) -> list[str]:
    if isinstance(value, bool):
        return ["true" if value else "false"]
    if isinstance(value, str):
        return [value]
    if isinstance(value, list):
        return [str(v) for v in value]
    return [f"{value:.{decimals}f}"]


def test_the_sheet_quotes_every_answer(answers):
    text = SHEET.read_text(encoding="utf-8")
    assert len(re.findall(r"^## Exercise \d+", text, flags=re.M)) >= 8
    blocks = dict(re.findall(r"<!-- answers: (\w+) -->(.*?)(?=<!-- answers:|^## |\Z)", text, flags=re.S | re.M))
    assert set(blocks) == set(bx.EXERCISE_COMMANDS)
    for key, (argv, wanted) in bx.EXERCISE_COMMANDS.items():
        block = blocks[key]
        if answers[key]["exit"] != 0:
            assert f"Exit code {answers[key]['exit']}" in block, key
        for name, (_path, decimals) in wanted.items():
            for needle in _quoted(answers[key][name], decimals):
                assert needle in block, (key, name, needle)
    # every command of the sheet's answers is spelled out in the sheet (what a student types)
    for argv, _ in bx.EXERCISE_COMMANDS.values():
        assert argv[2] in text or argv[1] in text
