"""``apdesk suggest PROJECT --out CSV [--max N]`` on the Merton demo pair (issue 10)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core import correlation
from apdesk.demo.resources import merton_project_path
from apdesk.io.points_csv import read_points_csv
from apdesk.io.project_file import load_project, save_project
from apdesk.matching.suggest import DUPLICATE_PX

sys.path.insert(0, str(Path(__file__).parent))
from merton_subset import merton_with_ties, with_g3  # noqa: E402


@pytest.fixture()
def merton12(tmp_path):
    """The Merton demo with G0..G3 and its first 8 tie points measured (12 points), saved next to its photographs."""
    path = merton_with_ties(tmp_path, 8)
    full = [p for p in load_project(merton_project_path()).points if p.is_paired and not p.check]
    # the 44-point F of VGG's corners: a reference line accurate to ~0.2 px
    F_ref = correlation.fundamental_from_pixels(np.array([p.left for p in full]), np.array([p.right for p in full]))
    return path, load_project(path).points, F_ref


def test_suggest_writes_a_point_csv_of_new_points_on_the_epipolar_lines(merton12, tmp_path, capsys):
    path, measured, F_ref = merton12
    out = tmp_path / "suggested.csv"
    assert main(["suggest", str(path), "--out", str(out), "--max", "150", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["method"] == "band" and report["solved"]
    points = read_points_csv(out)
    assert len(points) == len(report["suggestions"]) >= 100
    assert [p.id for p in points] == [s["id"] for s in report["suggestions"]]
    assert not {p.id for p in points} & {p.id for p in measured} and all(p.role is None for p in points)
    xl, xr = np.array([p.left for p in points]), np.array([p.right for p in points])
    d_left, d_right = correlation.epipolar_distances(F_ref, xl, xr)
    assert np.mean(np.maximum(d_left, d_right) <= 1.0) >= 0.98
    for side, xy in (("left", xl), ("right", xr)):
        m = np.array([getattr(p, side) for p in measured])
        assert np.min(np.hypot(*(xy[:, None] - m[None]).transpose(2, 0, 1))) > DUPLICATE_PX
    first = report["suggestions"][0]
    assert first["band_px"] > first["epipolar_px"] >= 0 and 0 < first["band_reduction"] < 1
    gains = [s["band_reduction"] for s in report["suggestions"]]
    assert gains[0] == max(gains)
    # ranked, each with its reasons (Merton with 12 points is a sound configuration: no G3 or lift picks)
    assert [s["rank"] for s in report["suggestions"]] == list(range(1, len(points) + 1))
    assert report["weakness"] == "" and not report["cancelled"]
    assert all(s["reasons"] and s["reasons"][-1] == "narrows" and s["reason"] for s in report["suggestions"])
    assert not any({"g3", "lifts"} & set(s["reasons"]) for s in report["suggestions"])
    assert any("empty" in s["reasons"] for s in report["suggestions"][:10])


def test_suggest_ranking_csv_gives_each_id_its_rank_and_reasons(merton12, tmp_path, capsys):
    path, _measured, _F = merton12
    out, ranking = tmp_path / "s.csv", tmp_path / "ranking.csv"
    assert main(["suggest", str(path), "--out", str(out), "--ranking", str(ranking), "--max", "20", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ranking"] == str(ranking)
    import csv

    with open(ranking, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["id"] for r in rows] == [p.id for p in read_points_csv(out)] == [s["id"] for s in report["suggestions"]]
    for row, s in zip(rows, report["suggestions"]):
        assert int(row["rank"]) == s["rank"] and row["reasons"].split() == s["reasons"] and row["reason"] == s["reason"]
        assert float(row["narrows"]) == s["band_reduction"] and (row["empty_region"] == "1") == s["empty_region"]
    assert main(["suggest", str(path), "--out", str(out), "--ranking", str(out)]) == 2  # one file for both: refused


def test_suggest_readable_output_lists_the_predicted_narrowing(merton12, tmp_path, capsys):
    path, _measured, _F = merton12
    out = tmp_path / "s.csv"
    assert main(["suggest", str(path), "--out", str(out), "--max", "5", "--features", "orb"]) == 0
    text = capsys.readouterr().out
    assert "inside the 95 % epipolar band" in text and "ORB matches" in text and "narrows" in text
    assert len(read_points_csv(out)) == 5 and f"wrote {out}" in text


def test_suggest_refuses_bad_input_with_exit_2(merton12, tmp_path, capsys):
    path, _measured, _F = merton12
    assert main(["suggest", str(path), "--out", str(path)]) == 2  # the project itself
    assert "input" in capsys.readouterr().err
    assert main(["suggest", str(path), "--out", str(tmp_path / "x.csv"), "--max", "0", "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["error"]["code"] == "bad_arguments"
    bare = load_project(path)
    bare.images["right"] = None
    save_project(bare, tmp_path / "bare.apdesk.json")
    assert main(["suggest", str(tmp_path / "bare.apdesk.json"), "--out", str(tmp_path / "y.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "y.csv").exists() and not (tmp_path / "x.csv").exists()


def test_on_merton_with_a_poorly_placed_g3_the_first_suggestions_are_a_better_g3(tmp_path, capsys):
    """G3 = M304, whose image lies on the line G0G2 (restriction a, in both images): the first suggestions say
    "a better G3", and the first of them made G3 (M304 a tie point) leaves no finding about G3."""
    from apdesk.core import critical
    from apdesk.matching.suggest import G3_FINDINGS
    from apdesk.project.model import Point
    from apdesk.project.solve import solve_project

    path = merton_with_ties(tmp_path, 8)
    project = with_g3(path, "M304")
    assert set(solve_project(project).diagnosis.codes) & set(G3_FINDINGS)
    out = tmp_path / "s.csv"
    assert main(["suggest", str(path), "--out", str(out), "--max", "20", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert "restriction a" in report["weakness"]
    first = report["suggestions"][0]
    assert first["reasons"][0] == "g3" and first["reason"].startswith("a better G3")
    assert first["g3_parallax_px"] > 20 and (first["g3_sigma"] is None or first["g3_sigma"] >= critical.G3_WEAK_Z)
    project.replace_points([Point(p.id, None if p.role == "G3" else p.role, p.left, p.right) for p in project.points]
                           + [Point("S1", "G3", tuple(first["left"]), tuple(first["right"]))])
    solution = solve_project(project)
    assert solution and not set(solution.diagnosis.codes) & set(G3_FINDINGS)
