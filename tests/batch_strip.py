"""Shared by the batch tests: the bundled rendered strip as a LIST.txt with two broken pairs, single-pair references.

The strip (``resources/strip/``, made by ``python -m apdesk.demo.build_strip``) is copied into a temporary
folder; two broken pair projects are added — one naming a photograph that does not exist, one with 5 points
(fewer than the 8 a solve needs) — and ``apdesk export`` of every good pair, run as the command line runs it,
gives the files each batch task must write byte for byte.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from apdesk.cli import main as apdesk_main
from apdesk.demo.resources import resources_dir

ROOT = Path(__file__).resolve().parents[1]
BROKEN = {"broken_missing_image": "file_not_found", "broken_few_points": "too_few_points"}


def strip_source() -> Path:
    return resources_dir() / "strip"


def good_pair_names() -> list[str]:
    return [line.strip().removesuffix(".apdesk.json")
            for line in (strip_source() / "LIST.txt").read_text().splitlines() if line.strip()]


def copy_strip(folder: Path, broken: bool = True) -> Path:
    """The strip in ``folder`` with its ``LIST.txt`` (and the two broken pairs listed after the good ones)."""
    folder.mkdir(parents=True, exist_ok=True)
    for item in strip_source().iterdir():
        shutil.copyfile(item, folder / item.name)
    if broken:
        names = good_pair_names()
        doc = json.loads((folder / f"{names[0]}.apdesk.json").read_text())
        doc["images"]["left"] = "no_such_photograph.jpg"
        (folder / "broken_missing_image.apdesk.json").write_text(json.dumps(doc))
        doc = json.loads((folder / f"{names[1]}.apdesk.json").read_text())
        doc["points"] = doc["points"][:5]
        (folder / "broken_few_points.apdesk.json").write_text(json.dumps(doc))
        with open(folder / "LIST.txt", "a") as fh:
            fh.write("# two broken pairs\nbroken_missing_image.apdesk.json\n\nbroken_few_points.apdesk.json\n")
    return folder / "LIST.txt"


def reference_exports(strip: Path, out: Path, names: list[str], *extra: str) -> Path:
    """``apdesk export strip/<name>.apdesk.json --out out/<name>`` of every pair (the command line's own code)."""
    for name in names:
        assert apdesk_main(["export", str(strip / f"{name}.apdesk.json"), "--out", str(out / name), *extra]) == 0
    return out


def visible_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if not p.name.startswith(".")}


def assert_same_files(expected: Path, actual: Path) -> None:
    """Both folders hold the same visible files with the same bytes."""
    want, got = visible_files(expected), visible_files(actual)
    assert sorted(got) == sorted(want), (actual, sorted(got), sorted(want))
    for name in want:
        assert got[name] == want[name], f"{actual / name} differs from apdesk export's {expected / name}"


def hidden_files(out: Path) -> list[Path]:
    """Hidden files left anywhere under a batch output folder (partial products, journals, owner files)."""
    return [p for p in out.rglob(".*") if p.is_file()]


def good_list(list_path: Path, folder: Path) -> Path:
    """A LIST.txt in ``folder`` naming only the good pairs of the strip at ``list_path``."""
    good = folder / "LIST.txt"
    good.write_text("".join(f"{list_path.parent / n}.apdesk.json\n" for n in good_pair_names()))
    return good


def assert_batch_finishes_whole_despite_kills(args: list[str], env: dict[str, str], kill_workers, references: Path,
                                              out: Path) -> list[int]:
    """Run ``apdesk batch *args --json`` (products into ``out``); ``kill_workers(batch process)`` kills workers
    in the middle of a commit and returns their pids. Then: exit 0, every pair done by a process that was not
    killed, byte-identical to ``apdesk export``, no hidden file left. Returns the killed pids."""
    batch = subprocess.Popen(apdesk_command("batch", *args, "--json"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
    try:
        killed = kill_workers(batch)
        assert killed, "no worker reached a commit"
        stdout, stderr = batch.communicate(timeout=180)
    finally:
        if batch.poll() is None:
            batch.kill()
    returncode = batch.returncode
    assert returncode == 0, stderr
    doc = json.loads(stdout)
    assert all(p["status"] == "done" for p in doc["pairs"])
    assert not any(p["worker"].endswith(f":{pid}") for p in doc["pairs"] for pid in killed)
    for name in good_pair_names():
        assert_same_files(references / name, out / name)
    assert hidden_files(out) == []
    return killed


def apdesk_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "apdesk", *args]


def environment(**extra: str) -> dict[str, str]:
    """This environment with this checkout first on the path (for worker and command processes)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra)
    return env


def run_apdesk(*args: str, timeout: float = 180, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(apdesk_command(*args), capture_output=True, text=True, timeout=timeout,
                          env=environment(**env), cwd=str(ROOT))


def write_strip_block(folder: Path) -> Path:
    """The strip as a block project (version 2) in ``folder`` (a copy of the strip): every measurement of
    ``observations.csv``, the pairs of ``pairs.json`` with their basic points, and one more pair of photographs
    that share no point (``s1_p01``, ``s1_p04``), which cannot be solved."""
    import csv

    points: dict[str, dict] = {}
    with open(folder / "observations.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            point = points.setdefault(row["id"], {"id": row["id"], "role": None, "xy": {}})
            point["xy"][Path(row["image"]).stem] = [float(row["x"]), float(row["y"])]
    pairs = [{"left": Path(p["left"]).stem, "right": Path(p["right"]).stem, "basic": p["basic_points"]}
             for p in json.loads((folder / "pairs.json").read_text())["pairs"]]
    pairs.append({"left": "s1_p01", "right": "s1_p04"})
    images = sorted({stem for p in points.values() for stem in p["xy"]})
    doc = {"format": "apdesk-project", "version": 2, "images": [{"id": i, "path": f"{i}.jpg"} for i in images],
           "pairs": pairs, "settings": {}, "points": [points[k] for k in sorted(points)]}
    path = folder / "strip_block.apdesk.json"
    path.write_text(json.dumps(doc, indent=1))
    return path


def strip_with_references(tmp_path_factory) -> tuple[Path, Path]:
    """(LIST.txt of the strip with the two broken pairs, folder of the good pairs' ``apdesk export`` references)."""
    base = tmp_path_factory.mktemp("strip")
    list_path = copy_strip(base / "strip")
    return list_path, reference_exports(base / "strip", base / "references", good_pair_names())
