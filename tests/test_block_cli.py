"""``apdesk solve BLOCK``: every pair's solution, from the same Qt-free code as the window's overview."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from apdesk.cli import main
from apdesk.io.project_file import load_block, save_block, save_project
from apdesk.project.block import pair_project, pair_status, solve_pair

from block_scene import make_block

ROOT = Path(__file__).resolve().parents[1]


def _saved_block(tmp_path: Path, break_last: bool = False) -> Path:
    block = make_block(4, directory=tmp_path)
    for key in [("img1", "img2"), ("img2", "img3"), ("img3", "img4")]:
        block.add_pair(key)
    if break_last:
        block.set_measurement("b0", "img4", None)
    path = tmp_path / "block.apdesk.json"
    save_block(block, path)
    return path


def _run(capsys, *args) -> tuple[int, str, str]:
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_solve_of_a_block_reports_every_pair_as_its_own_project_would(tmp_path, capsys):
    path = _saved_block(tmp_path)
    rc, out, err = _run(capsys, "solve", path, "--json")
    assert rc == 0 and err == ""
    data = json.loads(out)
    block = load_block(path)
    assert data["ok"] is True and [(p["left"], p["right"]) for p in data["pairs"]] == block.pair_keys
    for entry in data["pairs"]:
        key = (entry["left"], entry["right"])
        own = tmp_path / f"{key[0]}__{key[1]}.apdesk.json"
        save_project(pair_project(block, key), own)
        rc_own, out_own, _ = _run(capsys, "solve", own, "--json")
        alone = json.loads(out_own)
        assert rc_own == 0
        for name in ("F", "Z", "rms_epipolar_px", "normal_case", "misclick_check", "residuals"):
            assert entry["solution"][name] == alone[name], name
        status = pair_status(block, key, solve_pair(block, key))
        assert entry["status"]["state"] == status.state == "ok" and entry["status"]["points"] == status.points


def test_a_pair_short_of_a_basic_point_is_named_and_the_others_still_reported(tmp_path, capsys):
    path = _saved_block(tmp_path, break_last=True)
    rc, out, err = _run(capsys, "solve", path)
    assert rc == 2
    assert out.count("==== pair ") == 3 and "not solved: needs points" in out
    assert "img1.png – img2.png: ok, " in out and "img3.png – img4.png: needs points, " in out
    assert err.strip().splitlines() == [err.strip()] and "1 of 3 pairs not solved: img3.png – img4.png" in err
    rc, out, _ = _run(capsys, "solve", path, "--json")
    data = json.loads(out)
    assert rc == 2 and data["ok"] is False and data["error"]["code"] == "pairs_not_solved"
    assert [p["status"]["state"] for p in data["pairs"]] == ["ok", "ok", "needs points"]
    assert data["pairs"][2]["solution"]["error"]["code"] == "missing_basic_point"


def test_a_bad_block_file_is_one_clear_line_exit_2_and_the_file_is_untouched(tmp_path):
    path = _saved_block(tmp_path)
    data = json.loads(path.read_text())
    data["pairs"].append({"left": "img1", "right": "nowhere"})
    path.write_text(json.dumps(data))
    before = path.read_bytes()
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", PYTHONPATH=str(ROOT))
    for extra in ([], ["--json"]):
        done = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(path), *extra], capture_output=True,
                              text=True, env=env, timeout=120)
        assert done.returncode == 2 and "Traceback" not in done.stderr + done.stdout
        if extra:
            error = json.loads(done.stdout)["error"]
            assert error["code"] == "unknown_image" and "pairs[3]" in error["message"]
        else:
            assert done.stderr.count("\n") == 1 and "pairs[3]" in done.stderr and "'nowhere'" in done.stderr
    assert path.read_bytes() == before


def test_export_of_a_block_says_it_is_a_block(tmp_path, capsys):
    path = _saved_block(tmp_path)
    rc, out, _ = _run(capsys, "export", path, "--out", tmp_path / "out", "--json")
    error = json.loads(out)["error"]
    assert rc == 2 and error["code"] == "block_project" and "4 images, 3 pairs" in error["message"]
    assert not (tmp_path / "out").exists()


def test_the_axis_point_option_is_refused_for_a_block(tmp_path, capsys):
    rc, out, _ = _run(capsys, "solve", _saved_block(tmp_path), "--axis-point=1,2,3", "--json")
    assert rc == 2 and json.loads(out)["error"]["code"] == "bad_arguments"
