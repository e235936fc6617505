"""No export writes over one of its inputs, whatever the input is called, and none writes into the bundled data.

Every input kind — the two photographs, the point CSV, the project file, the control-point CSV of a plane
rectification — is placed in the output folder under the name of an output (or linked there), the export is run
through the command line and through the real export dialog, and the export must refuse with the same message,
leaving the input byte-identical and nothing new behind.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import resources_dir
from apdesk.io.points_csv import read_points_csv

PAPER = resources_dir() / "paper"


def _paper_inputs(directory: Path, left: str = "left.png", right: str = "right.png", csv: str = "points.csv",
                  project: str = "paper.apdesk.json") -> dict[str, Path]:
    """The paper's example copied into ``directory`` under the given names (a project naming the images)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = {"left": directory / left, "right": directory / right, "csv": directory / csv,
             "project": directory / project}
    for path in paths.values():
        path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(PAPER / "left.png", paths["left"])
    shutil.copyfile(PAPER / "right.png", paths["right"])
    shutil.copyfile(PAPER / "paper_points.csv", paths["csv"])
    doc = json.loads((PAPER / "paper.apdesk.json").read_text())
    doc["images"] = {side: os.path.relpath(paths[side], paths["project"].parent) for side in ("left", "right")}
    paths["project"].write_text(json.dumps(doc))
    return paths


def _run_json(capsys, *argv: str) -> tuple[int, dict]:
    rc = main([*argv, "--json"])
    return rc, json.loads(capsys.readouterr().out)


#: (input placed in the output folder, its name there, the export's arguments)
CASES = {
    "left image as left_normal.png": ("left", "left_normal.png", "csv"),
    "right image as anaglyph.png": ("right", "anaglyph.png", "csv"),
    "point CSV as normal_case.json": ("csv", "normal_case.json", "csv"),
    "project file as normal_case.json": ("project", "normal_case.json", "project"),
    "left image as right_normal.png, from a project": ("left", "right_normal.png", "project"),
}


def _export_args(paths: dict[str, Path], out: Path, how: str) -> list[str]:
    if how == "project":
        return ["export", str(paths["project"]), "--out", str(out)]
    return ["export", "--points", str(paths["csv"]), "--left", str(paths["left"]), "--right", str(paths["right"]),
            "--out", str(out)]


@pytest.mark.parametrize("case", list(CASES))
def test_cli_refuses_every_input_named_like_an_output(tmp_path, capsys, case):
    kind, name, how = CASES[case]
    out = tmp_path / "out"
    names = {"left": "left.png", "right": "right.png", "csv": "points.csv", "project": "paper.apdesk.json"}
    names[kind] = f"../out/{name}"
    paths = _paper_inputs(tmp_path / "in", **names)
    before = paths[kind].read_bytes()
    rc, err = _run_json(capsys, *_export_args(paths, out, how))
    assert rc == 2 and err["ok"] is False and err["error"]["code"] == "output_is_input", err
    assert str(out / name) in err["error"]["message"] and "is an input of this export" in err["error"]["message"]
    assert paths[kind].read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == [name]  # nothing written, no temporary left


@pytest.mark.parametrize("link", ["hard", "symbolic"])
def test_cli_refuses_an_input_linked_under_an_output_name(tmp_path, capsys, link):
    paths = _paper_inputs(tmp_path / "in")
    out = tmp_path / "out"
    out.mkdir()
    (os.link if link == "hard" else os.symlink)(paths["csv"], out / "normal_case.json")
    before = paths["csv"].read_bytes()
    rc, err = _run_json(capsys, *_export_args(paths, out, "csv"), "--homographies-only")
    assert rc == 2 and err["error"]["code"] == "output_is_input" and "the point CSV" in err["error"]["message"]
    assert paths["csv"].read_bytes() == before and read_points_csv(paths["csv"])


def test_cli_still_writes_over_a_previous_export_that_is_no_input(tmp_path, capsys):
    paths = _paper_inputs(tmp_path / "in")
    out = tmp_path / "out"
    out.mkdir()
    (out / "normal_case.json").write_text("{}")
    rc, report = _run_json(capsys, *_export_args(paths, out, "csv"), "--homographies-only")
    assert rc == 0 and report["ok"]
    assert json.loads((out / "normal_case.json").read_text())["format"] == "apdesk-normal-case"


def test_cli_never_writes_into_the_bundled_demo_data(tmp_path, capsys):
    before = {p: p.stat().st_mtime_ns for p in PAPER.iterdir()}
    rc, err = _run_json(capsys, "export", str(PAPER / "paper.apdesk.json"), "--out", str(PAPER), "--homographies-only")
    assert rc == 2 and err["error"]["code"] == "protected_output"
    rc, err = _run_json(capsys, "export", str(PAPER / "paper.apdesk.json"), "--out", str(PAPER / "sub"))
    assert rc == 2 and err["error"]["code"] == "protected_output"
    assert {p: p.stat().st_mtime_ns for p in PAPER.iterdir()} == before and not (PAPER / "sub").exists()


# ---- the control-point CSV of a plane rectification (the same guard) ------------------------------------------
def _plane_inputs(directory: Path, csv_name: str) -> tuple[Path, Path]:
    directory.mkdir(parents=True, exist_ok=True)
    image = directory / "facade.png"
    rng = np.random.default_rng(3)
    cv2.imwrite(str(image), rng.integers(0, 255, (120, 160), dtype=np.uint8))
    csv = directory / csv_name
    csv.write_text("id,x,y,X,Y\n1,10,10,0,10\n2,150,12,10,10\n3,148,110,10,0\n4,12,108,0,0\n")
    return image, csv


@pytest.mark.parametrize("where", ["as the world file", "hard-linked as the image"])
def test_rectify_refuses_to_write_over_its_control_csv(tmp_path, capsys, where):
    out = tmp_path / "rect.png"
    if where == "as the world file":
        image, csv = _plane_inputs(tmp_path, "rect.pgw")
    else:
        image, csv = _plane_inputs(tmp_path, "plane.csv")
        os.link(csv, out)
    before = csv.read_bytes()
    rc, err = _run_json(capsys, "rectify", "--image", str(image), "--points", str(csv), "--gsd", "0.1",
                        "--out", str(out))
    assert rc == 2 and err["error"]["code"] == "would_overwrite_input", err
    assert "the control-point CSV" in err["error"]["message"]
    assert csv.read_bytes() == before


# ---- the dialog: the same guard, the same message ----------------------------------------------------------------
@pytest.fixture
def window(make_main_window, tmp_path, monkeypatch):
    docs = tmp_path / "Documents"
    docs.mkdir()
    monkeypatch.setattr("apdesk.qt.export_dialog.documents_dir", lambda: docs)
    return make_main_window(persistent=False)


def _dialog_for(window, project_path: Path, qtbot):
    from apdesk.qt.app import wait_until_ready

    assert window.open_project(project_path, interactive=False)
    assert wait_until_ready(window, 30)
    window.act_export_normal.trigger()
    dialog = window._export_dialog
    qtbot.waitUntil(lambda: dialog.pair is not None, timeout=20000)
    assert dialog.export_button.isEnabled(), dialog.status.text()
    return dialog


@pytest.mark.gui
@pytest.mark.parametrize("kind, name", [("left", "left_normal.png"), ("right", "anaglyph.png"),
                                        ("project", "normal_case.json")])
def test_dialog_refuses_exactly_as_the_command_line(window, qtbot, tmp_path, capsys, kind, name):
    out = tmp_path / "out"
    names = {"left": "left.png", "right": "right.png", "project": "paper.apdesk.json"}
    names[kind] = f"../out/{name}"
    paths = _paper_inputs(tmp_path / "in", **names)
    before = paths[kind].read_bytes()
    rc, err = _run_json(capsys, *_export_args(paths, out, "project"))
    assert rc == 2 and err["error"]["code"] == "output_is_input"

    dialog = _dialog_for(window, paths["project"], qtbot)
    dialog.out_edit.setText(str(out))
    with qtbot.waitSignal(dialog.export_failed, timeout=10000) as blocker:
        dialog.start_export()
    assert blocker.args[0] == err["error"]["message"]
    assert not dialog.running and dialog.status.isVisible() and err["error"]["message"] in dialog.status.text()
    assert paths[kind].read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == [name]
    dialog.close()


@pytest.mark.gui
def test_dialog_never_writes_into_the_bundled_demo_data(window, qtbot):
    before = {p: p.stat().st_mtime_ns for p in PAPER.iterdir()}
    dialog = _dialog_for(window, PAPER / "paper.apdesk.json", qtbot)
    assert not str(dialog.out_edit.text()).startswith(str(PAPER))  # the default is elsewhere
    dialog.out_edit.setText(str(PAPER))
    with qtbot.waitSignal(dialog.export_failed, timeout=10000) as blocker:
        dialog.start_export()
    assert "apdesk's own files" in blocker.args[0] and not dialog.running
    assert {p: p.stat().st_mtime_ns for p in PAPER.iterdir()} == before
    dialog.close()
