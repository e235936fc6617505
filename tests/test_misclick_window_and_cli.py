"""A planted mis-click: ``apdesk solve --json`` names the point the window's points table names, same figures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PySide6.QtGui import QUndoStack

from apdesk.io.project_file import load_project
from apdesk.project.solve import solve_project
from apdesk.project.workspace import Workspace
from apdesk.qt.points_table import COL, PointsTableView

pytestmark = pytest.mark.gui

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
DEMO = RESOURCES / "demo.apdesk.json"
MOVED_BY_PX = 15.0


def _planted_project(tmp_path: Path, index: int) -> tuple[Path, str]:
    """The demo project with the right image point of its index-th point moved 15 px down (images absolute)."""
    data = json.loads(DEMO.read_text(encoding="utf-8"))
    data["images"] = {side: str((RESOURCES / rel).resolve()) for side, rel in data["images"].items()}
    point = data["points"][index]
    point["right"][1] += MOVED_BY_PX
    path = tmp_path / "planted.apdesk.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path, point["id"]


def _solve_json(path: Path) -> dict:
    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(path), "--json"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("index", [20, 46])  # 46: one of the demo's check points
def test_solve_json_flags_the_point_the_points_table_flags(qtbot, tmp_path, index):
    path, moved = _planted_project(tmp_path, index)
    check = _solve_json(path)["misclick_check"]
    assert check["status"] == "ok"
    assert [p["id"] for p in check["suspicious"]] == [moved]

    # the real points table over the same project, fed the window's solution
    project = load_project(path)
    view = PointsTableView(Workspace(project), QUndoStack())
    qtbot.addWidget(view)
    view.source_model.workspace.set_solution(solve_project(project))
    model = view.source_model
    assert model.suspicious_points() == [(p["id"], p["residual_px"]) for p in check["suspicious"]]
    # the table reads the workspace's check: the same studentised value and limit as the command line
    shown_check = model.workspace.misclick
    assert [p.to_json() for p in shown_check.suspicious] == check["suspicious"]
    assert shown_check.limit == check["limit"]
    assert model.refit_residual(moved) == check["suspicious"][0]["residual_px"]
    assert model.large_threshold == check["threshold_px"]
    row = view.proxy.mapFromSource(model.index(model.row_of(moved), 0)).row()
    shown = view.model().index(row, COL["flags"]).data()
    assert (f"large residual: {check['suspicious'][0]['residual_px']:.2f} px re-fitted "
            f"(limit {check['threshold_px']:.2f})") in shown


def test_solve_json_and_the_window_agree_on_the_planted_point(qtbot, tmp_path, make_main_window):
    path, moved = _planted_project(tmp_path, 20)
    cli = _solve_json(path)["misclick_check"]
    win = make_main_window(persistent=False)
    assert win.open_project(path, interactive=False)
    qtbot.waitUntil(lambda: not win.solving and win.solution is not None, timeout=10000)
    assert win.suspicious_points() == [(p["id"], p["residual_px"]) for p in cli["suspicious"]]
    assert [pid for pid, _ in win.suspicious_points()] == [moved]
    # the readable report names it too
    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(path)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    line = next(line for line in proc.stdout.splitlines() if line.startswith("mis-click check:"))
    assert f"suspicious point {moved} " in line
    detail = f"  {moved}: {cli['suspicious'][0]['residual_px']:.2f} px off its epipolar line"
    assert detail in proc.stdout and f"studentised residual {cli['suspicious'][0]['studentised']:.2f}" in proc.stdout


def test_the_clean_demo_names_nobody_in_the_window_nor_on_the_command_line(qtbot):
    proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(DEMO), "--json"], capture_output=True,
                          text=True, timeout=120)
    cli = json.loads(proc.stdout)["misclick_check"]
    project = load_project(DEMO)
    view = PointsTableView(Workspace(project), QUndoStack())
    qtbot.addWidget(view)
    view.source_model.workspace.set_solution(solve_project(project))
    assert cli["status"] == "ok" and cli["suspicious"] == [] and view.source_model.suspicious_points() == []
    assert view.source_model.large_threshold == cli["threshold_px"]
