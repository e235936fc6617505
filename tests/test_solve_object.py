"""`apdesk solve` with control points: the relative model to object coordinates (paper 1.5)."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np

from apdesk.demo.paper_example import OBJECT_XYZ
from apdesk.demo.resources import paper_project_path
from apdesk.io.points_csv import write_points_csv
from apdesk.io.project_file import load_project
from apdesk.project.solve import solve_project


def _paper_with_control(control_ids, check_ids=()):
    project = load_project(paper_project_path())
    points = []
    for p in project.points:
        xyz = OBJECT_XYZ[p.id] if (p.id in control_ids or p.id in check_ids) else None
        points.append(replace(p, object_xyz=xyz, check=p.id in check_ids))
    project.replace_points(points)
    return project


def test_five_control_points_of_the_paper_give_every_other_point():
    # section 4 item e: basic points 1-4-5-2 and fifth point 13 fix the transformation exactly (1.5.2-1.5.5)
    sol = solve_project(_paper_with_control({"1", "4", "5", "2", "13"}))
    assert sol and sol.object_transform
    t = sol.object_transform
    assert sorted(t.control_ids) == ["1", "13", "2", "4", "5"]
    for pid, X in t.object_xyz.items():  # the printed cartesian coordinates of item a (metres)
        assert np.allclose(X, OBJECT_XYZ[pid], rtol=0, atol=1e-6), pid
    out = json.loads(json.dumps(sol.to_json_dict(), allow_nan=False))
    assert {o["id"] for o in out["object"]} == set(OBJECT_XYZ)
    assert all(max(abs(v) for v in r["dX"]) < 1e-6 for r in out["control_residuals"])


def test_check_points_report_residuals_and_too_few_control_is_named():
    sol = solve_project(_paper_with_control({"1", "4", "5", "2", "13", "16"}, check_ids={"7", "12"}))
    t = sol.object_transform
    assert sol and t and sorted(t.check_ids) == ["12", "7"]
    assert t.rms_check < 1e-6  # exact data: the check points land on their true coordinates
    out = sol.to_json_dict()
    assert {r["id"] for r in out["control_residuals"] if r["check"]} == {"7", "12"}
    few = solve_project(_paper_with_control({"1", "4", "5", "2"})).to_json_dict()
    assert few["ok"] and few["object_error"]["code"] == "too_few_control" and "object" not in few


def test_cli_json_has_object_keys(tmp_path):
    csv = tmp_path / "paper.csv"
    write_points_csv(csv, _paper_with_control({"1", "4", "5", "2", "13"}).points)
    run = subprocess.run([sys.executable, "-m", "apdesk", "solve", "--points", str(csv), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    by_id = {o["id"]: o["X"] for o in out["object"]}
    assert np.allclose(by_id["8"], OBJECT_XYZ["8"], rtol=0, atol=1e-6)
    text = subprocess.run([sys.executable, "-m", "apdesk", "solve", "--points", str(csv)],
                          capture_output=True, text=True, timeout=120).stdout
    assert "Object coordinates (1.5): regular 3-D projectivity from 5 control points" in text
