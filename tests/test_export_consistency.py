"""One normal case for the solve, the export and the dialog.

* ``apdesk export --method 3.2`` of the paper's example gives the paper's item h: the normal-case bundles keep the
  centres of the relative orientation (item f) and the model reconstructed from the normal case is item e's.
* ``apdesk solve`` and ``apdesk export`` report the same z_N, T', T'' and centres for the same project and method,
  on exact data (the paper) and on real measurements (the Merton pair, where the basic points are moved onto F).
* The method chosen in the project's settings flows through both without an option.
* The command line and the export dialog write the same ``normal_case.json`` and byte-identical images.
* A refusal for large residuals names the point the mis-click check flags, as ``apdesk solve`` does.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import merton_project_path, resources_dir
from apdesk.io.project_file import load_project, save_project

PAPER_PROJECT = resources_dir() / "paper" / "paper.apdesk.json"

#: Section 4 item f (centres of P'_N, P''_N = those of item d; μ_N of (1.3.5), equal in both images).
ITEM_F_CENTRE_LEFT = (-1.0679613, -0.2268166, 4.1115155)
ITEM_F_CENTRE_RIGHT = (-0.9762202, 0.7543148, 3.2860293)
ITEM_F_MU_N = (0.6942287, 0.7453105, 0.6633067)
#: Item h: the model reconstructed from the 3.2 normal case is the relative model of item e (table after item g).
ITEM_E_MODEL = {
    "3": (0.6355543, 0.1373416, 0.1130328), "6": (0.5455624, 0.7504735, -0.5058402),
    "7": (0.7668908, 0.8542391, -0.4772471), "8": (0.6366276, 0.5883781, 0.3465757),
    "11": (0.0034507, 0.0032510, 0.0271793), "12": (0.2876072, 0.0948949, 0.3835020),
    "13": (0.0108103, 0.5637081, 0.4309463), "14": (0.5183431, 0.6962739, -0.1914705),
    "15": (0.4828822, 0.8371888, 0.0480258), "16": (0.7413441, 0.6342413, 0.0293453),
    "1": (0, 0, 0), "2": (0, 0, 1), "4": (1, 0, 0), "5": (0, 1, 0),
}
#: Item g: T', T'' of the 3.2 normal case.
ITEM_G_T_LEFT = [[1, 0.0063775, 0.0804274], [0, 1.0063775, 0], [0, 0, 1.0804274]]
ITEM_G_T_RIGHT = [[1, -0.0203914, 0.0805667], [0, 0.9796086, 0], [0, 0, 1.0805667]]
#: The paper's printed digits: 1.5 units of the last one (ERRATA.md).
PRINTED = 1.5e-7


def _run(capsys, *argv: str) -> tuple[int, dict]:
    rc = main([*argv, "--json"])
    return rc, json.loads(capsys.readouterr().out)


def _export_json(capsys, project: Path, out: Path, *extra: str) -> dict:
    rc, report = _run(capsys, "export", str(project), "--out", str(out), "--homographies-only", *extra)
    assert rc == 0, report
    return json.loads((out / "normal_case.json").read_text())


def _affine(c_h) -> np.ndarray:
    c = np.asarray(c_h, float)
    return c[1:] / c[0]


def test_export_method_3_2_is_the_papers_items_f_g_and_h(capsys, tmp_path):
    doc = _export_json(capsys, PAPER_PROJECT, tmp_path / "out", "--method", "3.2")
    assert doc["method"] == "3.2"
    assert doc["z_N"] == pytest.approx(0.1221364, abs=PRINTED)
    np.testing.assert_allclose(doc["T_left"], ITEM_G_T_LEFT, rtol=0, atol=PRINTED)
    np.testing.assert_allclose(doc["T_right"], ITEM_G_T_RIGHT, rtol=0, atol=PRINTED)
    model = doc["normal_case_model"]
    assert model["method"] == "3.2"
    np.testing.assert_allclose(_affine(model["centre_left_h"]), ITEM_F_CENTRE_LEFT, rtol=0, atol=PRINTED)
    np.testing.assert_allclose(_affine(model["centre_right_h"]), ITEM_F_CENTRE_RIGHT, rtol=0, atol=PRINTED)
    np.testing.assert_allclose(model["mu_left"], ITEM_F_MU_N, rtol=0, atol=PRINTED)
    np.testing.assert_allclose(model["mu_right"], ITEM_F_MU_N, rtol=0, atol=PRINTED)
    # item h: "exactly equivalent to those of direct reconstruction" — the relative model of item e
    y_bar = {p["id"]: p["y_bar"] for p in model["points"]}
    assert sorted(y_bar) == sorted(ITEM_E_MODEL)
    for pid, expected in ITEM_E_MODEL.items():
        np.testing.assert_allclose(y_bar[pid], expected, rtol=0, atol=PRINTED, err_msg=pid)
    assert max(p["residual"] for p in model["points"]) < 1e-9


def _solve_json(capsys, project: Path, *extra: str) -> dict:
    rc, out = _run(capsys, "solve", str(project), *extra)
    assert rc == 0 and out["ok"], out
    return out


def _noisy_merton(tmp_path: Path) -> Path:
    """The Merton pair (real measurements, sub-pixel residuals) as a project of its own."""
    project = load_project(merton_project_path())
    path = tmp_path / "merton" / "merton.apdesk.json"
    path.parent.mkdir()
    save_project(project, path)
    return path


@pytest.mark.parametrize("method", ["3.3", "3.2"])
@pytest.mark.parametrize("source", ["paper", "merton"])
def test_solve_and_export_report_one_normal_case(capsys, tmp_path, method, source):
    project = PAPER_PROJECT if source == "paper" else _noisy_merton(tmp_path)
    solved = _solve_json(capsys, project, "--method", method)["normal_case"]
    exported = _export_json(capsys, project, tmp_path / "out", "--method", method)
    assert solved["method"] == exported["method"] == method
    assert exported["z_N"] == pytest.approx(solved["z_N"], rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(exported["T_left"], solved["T_left"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(exported["T_right"], solved["T_right"], rtol=0, atol=1e-12)
    if method == "3.2":  # item f: the centres of the bundles
        centres = solved["centre_left"], solved["centre_right"]
    else:  # item i: the bundles of (3.3.8)-(3.3.9)
        centres = solved["bundles"]["centre_left"], solved["bundles"]["centre_right"]
    model = exported["normal_case_model"]
    np.testing.assert_allclose(_affine(model["centre_left_h"]), centres[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(_affine(model["centre_right_h"]), centres[1], rtol=0, atol=1e-9)
    if source == "merton":  # real data: the basic points were moved onto F, and both report that frame
        assert 0 < exported["basic_points_adjusted_px"] < 1.0


def test_the_settings_method_flows_through_solve_and_export(capsys, tmp_path):
    project = load_project(PAPER_PROJECT)
    project.set_setting("normal_case_method", "3.2")
    path = tmp_path / "p" / "paper.apdesk.json"
    path.parent.mkdir()
    for name in ("left.png", "right.png"):
        shutil.copyfile(PAPER_PROJECT.parent / name, path.parent / name)
    project.set_image("left", path.parent / "left.png")
    project.set_image("right", path.parent / "right.png")
    save_project(project, path)
    solved = _solve_json(capsys, path)["normal_case"]
    exported = _export_json(capsys, path, tmp_path / "out")
    assert solved["method"] == exported["method"] == "3.2"
    assert solved["z_N"] == pytest.approx(0.1221364, abs=PRINTED) and exported["z_N"] == solved["z_N"]
    assert _export_json(capsys, path, tmp_path / "out33", "--method", "3.3")["method"] == "3.3"  # the option wins


def _merton_with_a_mis_click(tmp_path: Path, estimator: str) -> tuple[Path, Any]:
    """The demo pair with one tie point moved 15 px in the left image, saved with ``estimator``."""
    project = load_project(merton_project_path())
    moved = [p for p in project.points if not p.role and p.is_paired][5]
    project.move_point(moved.id, "left", (moved.left[0] + 15.0, moved.left[1]))
    project.settings["estimator"] = estimator
    path = tmp_path / "m" / "merton.apdesk.json"
    path.parent.mkdir()
    save_project(project, path)
    return path, moved


def test_a_refusal_for_large_residuals_names_the_mis_click(capsys, tmp_path):
    # the linear fit leaves the mis-click in the vertical parallax (rms > 1 px); the optimal one shares it between
    # both images (rms 0.76 px, max 4.7 px), which the next test covers
    path, moved = _merton_with_a_mis_click(tmp_path, "linear")
    flagged = [p["id"] for p in _solve_json(capsys, path)["misclick_check"]["suspicious"]]
    assert flagged == [moved.id]
    rc, err = _run(capsys, "export", str(path), "--out", str(tmp_path / "out"), "--homographies-only")
    assert rc == 2 and err["error"]["code"] == "vertical_parallax"
    message = err["error"]["message"]
    assert f"suspicious point: {moved.id} (" in message and "studentised" in message
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_the_optimal_fit_passes_the_parallax_check_but_the_export_refuses_the_flagged_point(capsys, tmp_path):
    path, moved = _merton_with_a_mis_click(tmp_path, "optimal")
    rc, err = _run(capsys, "export", str(path), "--out", str(tmp_path / "out"), "--homographies-only")
    assert rc == 2 and err["error"]["code"] == "suspicious_points"
    assert f"suspicious point: {moved.id} (" in err["error"]["message"]
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    exported = _export_json(capsys, path, tmp_path / "out2", "--allow-suspicious-points")
    assert exported["method"] == "3.3"


# ---- the command line and the dialog write the same files ---------------------------------------------------------
@pytest.mark.gui
def test_cli_and_dialog_write_identical_files(make_main_window, qtbot, tmp_path, capsys, monkeypatch):
    from apdesk.qt.app import wait_until_ready

    monkeypatch.setattr("apdesk.qt.export_dialog.documents_dir", lambda: tmp_path / "Documents")
    out_cli, out_gui = tmp_path / "cli", tmp_path / "gui"
    rc, report = _run(capsys, "export", str(PAPER_PROJECT), "--out", str(out_cli))
    assert rc == 0, report

    window = make_main_window(persistent=False)
    assert window.open_project(PAPER_PROJECT, interactive=False) and wait_until_ready(window, 30)
    window.act_export_normal.trigger()
    dialog = window._export_dialog
    qtbot.waitUntil(lambda: dialog.pair is not None, timeout=20000)
    dialog.out_edit.setText(str(out_gui))
    with qtbot.waitSignal(dialog.export_finished, timeout=60000):
        dialog.start_export()
    dialog.close()

    names = sorted(p.name for p in out_cli.iterdir())
    assert names == sorted(p.name for p in out_gui.iterdir())
    assert names == ["anaglyph.png", "left_normal.png", "normal_case.json", "right_normal.png"]
    doc_cli = json.loads((out_cli / "normal_case.json").read_text())
    doc_gui = json.loads((out_gui / "normal_case.json").read_text())
    assert doc_gui["inputs"]["left_size"] == doc_cli["inputs"]["left_size"] == [1200, 1200]
    for doc in (doc_cli, doc_gui):  # paths aside
        doc["inputs"].pop("left"), doc["inputs"].pop("right")
    assert doc_gui == doc_cli
    for name in ("left_normal.png", "right_normal.png", "anaglyph.png"):
        assert (out_gui / name).read_bytes() == (out_cli / name).read_bytes(), name


def test_solve_and_export_give_one_table_of_normal_case_coordinates(capsys, tmp_path):
    """Real data: the solve's u_N table (items g, i) is the export's, in the frame of the adjusted basic points."""
    project = _noisy_merton(tmp_path)
    solved = {row["id"]: row for row in _solve_json(capsys, project)["normal_case"]["points"]}
    exported = _export_json(capsys, project, tmp_path / "out")["paper_display_table"]["rows"]
    assert len(exported) == len(solved) > 40
    for row in exported:
        np.testing.assert_allclose(row["uN_left"], solved[row["id"]]["uN_left"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(row["uN_right"], solved[row["id"]]["uN_right"], rtol=0, atol=1e-12)
