"""``apdesk dense`` end to end: products, bad input (exit 2, one error object), never over an input, all-or-nothing
under kill -9 of a real process."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import terrain_scene as ts  # noqa: E402

from apdesk.cli import main  # noqa: E402
from apdesk.export import writer  # noqa: E402
from apdesk.export.dense import DENSE_JSON, DISPARITY_NAMES, SURFACE_NAMES  # noqa: E402


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The terrain pair on disk: (csv, left, right, project)."""
    return ts.terrain_pair().write(tmp_path_factory.mktemp("terrain"))


def _args(pair, out, *extra):
    csv, left, right, _ = pair
    return ["dense", "--points", str(csv), "--left", str(left), "--right", str(right), "--out", str(out), *extra]


def _visible(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and not p.name.startswith(".")}


def test_dense_writes_every_product_and_one_json_object(pair, tmp_path, capsys):
    assert main(_args(pair, tmp_path / "out", "--json")) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["frame"] == "object" and report["points"] > 10_000
    assert report["files"] == DISPARITY_NAMES + SURFACE_NAMES + [DENSE_JSON]
    assert sorted(_visible(tmp_path / "out")) == sorted(report["files"])


def test_the_project_gives_the_same_products_as_its_points_and_images(pair, tmp_path, capsys):
    assert main(["dense", str(pair[3]), "--out", str(tmp_path / "p"), "--json"]) == 0
    assert main(_args(pair, tmp_path / "c", "--json")) == 0
    capsys.readouterr()
    a, b = _visible(tmp_path / "p"), _visible(tmp_path / "c")
    assert a["points.ply"] == b["points.ply"] and a["dsm.tif"] == b["dsm.tif"]


@pytest.mark.parametrize("extra, code", [
    (["--cell", "0"], "bad_arguments"),
    (["--cell", "nan"], "bad_arguments"),
    (["--max-pixels", "100"], "bad_arguments"),
    (["--method", "3.9"], "bad_arguments"),
])
def test_bad_options_exit_2_with_one_error_object_and_write_nothing(pair, tmp_path, capsys, extra, code):
    out = tmp_path / "out"
    assert main(_args(pair, out, *extra, "--json")) == 2
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    error = json.loads(lines[0])
    assert error["ok"] is False and error["error"]["code"] == code
    assert not out.exists() or not any(out.iterdir())


def test_bad_inputs_exit_2_and_name_the_problem(pair, tmp_path, capsys):
    csv, left, right, project = pair
    cases = [
        (["dense", "--points", str(csv), "--left", str(left), "--out", str(tmp_path / "a"), "--json"], "bad_arguments"),
        (["dense", str(project), "--points", str(csv), "--out", str(tmp_path / "b"), "--json"], "bad_arguments"),
        (_args((csv, tmp_path / "missing.png", right, project), tmp_path / "c", "--json"), None),
        (["dense", str(tmp_path / "nothing.apdesk.json"), "--out", str(tmp_path / "d"), "--json"], None),
    ]
    for args, code in cases:
        assert main(args) == 2, args
        error = json.loads(capsys.readouterr().out)
        assert error["ok"] is False and error["error"]["message"]
        if code:
            assert error["error"]["code"] == code
        assert "Traceback" not in error["error"]["message"]
    broken = tmp_path / "broken.csv"
    broken.write_text("id,role,left_x,left_y,right_x,right_y\n1,G0,1,2,3\n", encoding="utf-8")
    assert main(_args((broken, left, right, project), tmp_path / "e")) == 2
    err = capsys.readouterr().err
    assert str(broken) in err and len(err.strip().splitlines()) == 1


def test_never_over_an_input_whatever_its_name(pair, tmp_path, capsys):
    """An input photograph that has the name of a product in the output folder is refused, byte for byte kept."""
    csv, left, right, _ = pair
    out = tmp_path / "out"
    out.mkdir()
    (out / "disparity_preview.png").write_bytes(left.read_bytes())
    (out / "points.csv").write_bytes(csv.read_bytes())
    before = _visible(out)
    args = ["dense", "--points", str(out / "points.csv"), "--left", str(out / "disparity_preview.png"),
            "--right", str(right), "--out", str(out), "--json"]
    assert main(args) == 2
    error = json.loads(capsys.readouterr().out)["error"]
    assert error["code"] == "output_is_input" and "disparity_preview.png" in error["message"]
    assert _visible(out) == before and not [p for p in out.iterdir() if p.name.startswith(".")]


def _env(delay):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    env[writer.TEST_COMMIT_DELAY_ENV] = str(delay)
    return env


@pytest.fixture(scope="module")
def old_and_new(pair, tmp_path_factory):
    """Two complete runs into fresh folders (``--cell 2`` and ``--cell 1``): the folders, the sets they hold."""
    root = tmp_path_factory.mktemp("sets")
    sets = {}
    for name, cell in (("old", "2"), ("new", "1")):
        run = subprocess.run([sys.executable, "-m", "apdesk", *_args(pair, root / name, "--cell", cell)],
                             capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        sets[name] = _visible(root / name)
    assert sets["old"] != sets["new"]
    return root / "old", sets


@pytest.mark.parametrize("step", ["wrote points.ply", "rename disparity_preview.png", "rename dsm.tfw"])
def test_kill_9_during_the_write_or_the_commit_leaves_the_old_or_the_new_set(pair, old_and_new, tmp_path, step):
    """A real `apdesk dense` process killed (SIGKILL) at a step: after recovery all old files or all new ones."""
    old_folder, sets = old_and_new
    out = tmp_path / "out"
    shutil.copytree(old_folder, out)
    proc = subprocess.Popen([sys.executable, "-m", "apdesk", *_args(pair, out, "--cell", "1")],
                            stderr=subprocess.PIPE, text=True, env=_env(0.02))
    try:
        for line in proc.stderr:
            if line.strip() == f"apdesk-test-checkpoint {step}":
                proc.kill()
                break
        else:
            pytest.fail(f"the run never reached {step!r}")
    finally:
        proc.kill()
        proc.wait(timeout=30)
        proc.stderr.close()
    assert proc.returncode == -9
    assert any(p.name.startswith(".") for p in out.iterdir())  # the kill left the dead run's hidden files
    writer.recover_output_directory(out)
    after = _visible(out)
    # before the journal the old set stays; once the journal is written the recovery completes the new one
    assert after == (sets["old"] if step.startswith("wrote") else sets["new"]), sorted(after)
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
