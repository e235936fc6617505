"""``apdesk batch`` on a real LocalCluster of 2 worker processes: the files of ``apdesk export``, failures alone,
re-runs redo exactly what changed, Ctrl+C leaves no partial pair; and the batch's own pieces without a cluster."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from batch_strip import (BROKEN, apdesk_command, assert_batch_finishes_whole_despite_kills, assert_same_files,
                         copy_strip, environment, good_list, good_pair_names, hidden_files, reference_exports,
                         run_apdesk, strip_with_references, visible_files, write_strip_block)

from apdesk.batch.engine import BatchSettings, run_batch
from apdesk.batch.jobs import (BatchError, dense_options_for, export_options_for, jobs_from_list, parse_products,
                               read_batch_input)
from apdesk.batch.manifest import MANIFEST_NAME, Manifest, pair_key
from apdesk.batch.progress import BatchProgress, progress_bar_text
from apdesk.cli import main as apdesk_main
from apdesk.export.dense import DenseOptions
from apdesk.export.pipeline import ExportOptions
from apdesk.io.project_file import load_block, save_project
from apdesk.project.block import pair_project


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    """The strip with two broken pairs, and the single-pair ``apdesk export`` of every good pair."""
    return strip_with_references(tmp_path_factory)


@pytest.fixture(scope="module")
def cli_batch(strip, tmp_path_factory):
    """One ``apdesk batch LIST.txt --workers 2 --json`` process (its own LocalCluster of 2 processes)."""
    list_path, _ = strip
    out = tmp_path_factory.mktemp("cli") / "products"
    proc = run_apdesk("batch", str(list_path), "--out", str(out), "--workers", "2", "--json")
    return proc, out


def test_local_cluster_writes_apdesk_exports_files_and_broken_pairs_fail_alone(strip, cli_batch):
    _, references = strip
    proc, out = cli_batch
    assert proc.returncode == 2, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["ok"] is False and doc["error"]["code"] == "pairs_failed"
    assert doc["workers"] == 2
    status = {p["name"]: p for p in doc["pairs"]}
    assert [p["name"] for p in doc["pairs"]] == good_pair_names() + list(BROKEN)
    for name in good_pair_names():
        assert status[name]["status"] == "done"
        assert_same_files(references / name, out / name)
    for name, code in BROKEN.items():
        assert status[name]["status"] == "failed" and status[name]["error"]["code"] == code
        assert not (out / name).exists()  # nothing of a failed pair
    assert doc["summary"] == {**doc["summary"], "total": 8, "done": 6, "failed": 2, "skipped": 0}
    assert hidden_files(out) == []
    # two different worker processes took part
    assert len({status[n]["worker"] for n in good_pair_names()}) == 2


def test_rerun_skips_the_done_pairs_and_redoes_exactly_the_changed_one(strip, tmp_path):
    list_path, references = strip
    folder = tmp_path / "strip"
    shutil.copytree(list_path.parent, folder)
    out = tmp_path / "products"
    jobs = jobs_from_list(folder / "LIST.txt")
    first = run_batch(jobs, out, BatchSettings(workers=2))
    assert [o.status for o in first.outcomes] == ["done"] * 6 + ["failed"] * 2
    names = good_pair_names()
    before = {n: {p.name: p.stat().st_mtime_ns for p in (out / n).iterdir()} for n in names}
    # move one tie point of the third pair by 0.2 px: its products change, no other's
    changed = names[2]
    project = folder / f"{changed}.apdesk.json"
    doc = json.loads(project.read_text())
    tie = next(p for p in doc["points"] if not p.get("role"))
    tie["left"][0] += 0.2
    project.write_text(json.dumps(doc))
    second = run_batch(jobs_from_list(folder / "LIST.txt"), out, BatchSettings(workers=2))
    status = {o.name: o.status for o in second.outcomes}
    assert [n for n in names if status[n] == "done"] == [changed]
    assert all(status[n] == "skipped" for n in names if n != changed)
    for name in names:
        after = {p.name: p.stat().st_mtime_ns for p in (out / name).iterdir()}
        assert (after == before[name]) == (name != changed)
    fresh = reference_exports(folder, tmp_path / "fresh", [changed])
    assert_same_files(fresh / changed, out / changed)
    assert visible_differs(references / changed, out / changed)
    # the manifest names each pair's key; a third run computes nothing
    third = run_batch(jobs_from_list(folder / "LIST.txt"), out, BatchSettings(workers=2))
    assert [o.status for o in third.outcomes] == ["skipped"] * 6 + ["failed"] * 2
    assert hidden_files(out) == []


def test_a_block_project_gives_each_pair_the_files_of_apdesk_export_of_that_pair(tmp_path):
    folder = tmp_path / "strip"
    copy_strip(folder, broken=False)
    block_path = write_strip_block(folder)
    out = tmp_path / "products"
    report = run_batch(read_batch_input(block_path), out,
                       BatchSettings(workers=2, products=("normal", "anaglyph", "side-by-side")))
    status = {o.name: o for o in report.outcomes}
    assert list(status) == good_pair_names() + ["s1_p01__s1_p04"]
    assert status["s1_p01__s1_p04"].status == "failed" and status["s1_p01__s1_p04"].code == "missing_basic_point"
    assert not (out / "s1_p01__s1_p04").exists()
    # the reference: each pair of the block saved as its own pair project, exported by apdesk export
    block = load_block(block_path)
    for key in block.pair_keys[:-1]:
        name = f"{key[0]}__{key[1]}"
        assert status[name].status == "done"
        save_project(pair_project(block, key), folder / f"ref_{name}.apdesk.json")
        assert apdesk_main(["export", str(folder / f"ref_{name}.apdesk.json"), "--out", str(tmp_path / "ref" / name),
                            "--side-by-side"]) == 0
        assert_same_files(tmp_path / "ref" / name, out / name)
        assert (out / name / "side_by_side.png").exists()
    assert hidden_files(out) == []


def test_dense_products_are_apdesk_dense_of_each_pair_and_all_or_nothing_with_the_export(strip, tmp_path):
    """``normal,anaglyph,dense`` on the real local cluster: each good pair's folder holds exactly the files of ``apdesk
    dense PROJECT --out`` plus those of ``apdesk export PROJECT --out`` (byte for byte); a pair whose export cannot
    be committed keeps none of its dense files; ``dense`` alone writes only those; the broken pairs fail alone."""
    list_path, references = strip
    names = good_pair_names()
    dense_refs = tmp_path / "dense_refs"
    for name in names:
        assert apdesk_main(["dense", str(list_path.parent / f"{name}.apdesk.json"), "--out",
                            str(dense_refs / name)]) == 0
    out = tmp_path / "products"
    blocked = names[2]
    (out / blocked / "left_normal.png").mkdir(parents=True)  # the export's commit cannot rename onto a folder
    report = run_batch(jobs_from_list(list_path), out, BatchSettings(workers=2,
                                                                     products=("normal", "anaglyph", "dense")))
    status = {o.name: o for o in report.outcomes}
    for name, code in BROKEN.items():
        assert status[name].code == code and not (out / name).exists()
    assert status[blocked].status == "failed" and status[blocked].code == "bad_output"
    assert sorted(p.name for p in (out / blocked).iterdir()) == ["left_normal.png"]  # only the blocking folder
    for name in names:
        if name == blocked:
            continue
        assert status[name].status == "done"
        expected = {**visible_files(dense_refs / name), **visible_files(references / name)}
        assert visible_files(out / name) == expected
        assert sorted(status[name].files) == sorted(expected)
    assert hidden_files(out) == []
    only_dense = tmp_path / "only_dense"
    report = run_batch(jobs_from_list(list_path), only_dense, BatchSettings(workers=2, products=("dense",)))
    for name in names:
        assert visible_files(only_dense / name) == visible_files(dense_refs / name)


def visible_differs(a: Path, b: Path) -> bool:
    return (a / "normal_case.json").read_bytes() != (b / "normal_case.json").read_bytes()


#: The steps a fault lands in: a pair's commit (its journal written), and the background encoding of its images
#: (said by the output set's encoder thread after it wrote the left image: it pauses there while the task's own
#: thread warps the right image — ``LOCAL_ENCODERS``).
FAULT_CHECKPOINTS = {"mid-commit": "apdesk-test-checkpoint journal",
                     "mid-encoding": "apdesk-test-checkpoint wrote left_normal.png"}


@pytest.mark.parametrize("step", FAULT_CHECKPOINTS)
def test_ctrl_c_of_a_real_batch_process_leaves_no_partial_pair(strip, tmp_path, step):
    """SIGINT in the middle of a commit, or while an encoder thread writes (the output set waits for its
    encoders before it removes their files): exit 130, no hidden file, every pair whole or not at all."""
    list_path, references = strip
    out = tmp_path / "products"
    # every write and commit step pauses 0.3 s and says so on stderr: SIGINT lands in the chosen step
    proc = subprocess.Popen(apdesk_command("batch", str(list_path), "--out", str(out), "--workers", "2"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=environment(APDESK_TEST_COMMIT_DELAY="0.3"))
    try:
        for line in proc.stderr:
            if line.startswith(FAULT_CHECKPOINTS[step]):
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "no partial pair" in err
    assert hidden_files(out) == []
    complete = 0
    for name in good_pair_names():
        if (out / name).exists():  # a pair is there completely or not at all
            assert_same_files(references / name, out / name)
            complete += 1
    assert complete < len(good_pair_names())
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert all(entry["status"] in ("done", "failed") for entry in manifest["pairs"].values())


@pytest.mark.parametrize("step", FAULT_CHECKPOINTS)
def test_kill_9_of_both_local_workers_mid_commit_still_finishes_the_batch(strip, tmp_path, step):
    """The local workers are forked by one host process: killed in the middle of a pair's commit (or while an
    encoder thread of theirs writes an image), they are replaced and their tasks run again; every pair complete
    and byte-identical, no hidden file, no pair credited to a killed process, and no process of the batch left
    behind."""
    import psutil

    list_path, references = strip
    good = good_list(list_path, tmp_path)
    out = tmp_path / "products"
    descendants: list[psutil.Process] = []

    def kill_both_workers(batch: subprocess.Popen) -> list[int]:
        for line in batch.stderr:
            if line.startswith(FAULT_CHECKPOINTS[step]):  # a worker is in that step of a pair
                descendants.extend(psutil.Process(batch.pid).children(recursive=True))
                hosts = {h.pid for h in psutil.Process(batch.pid).children()}
                workers = [p for p in descendants if p.ppid() in hosts]
                assert len(workers) == 2, workers
                for worker in workers:
                    worker.kill()
                return [w.pid for w in workers]
        return []

    assert_batch_finishes_whole_despite_kills([str(good), "--out", str(out), "--workers", "2"],
                                              environment(APDESK_TEST_COMMIT_DELAY="0.15"), kill_both_workers,
                                              references, out)
    assert not [p for p in descendants if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def test_the_local_workers_host_is_a_fork_of_the_batch_process_holding_its_imports(strip, tmp_path):
    """``apdesk batch`` imports Dask and the export code once: the workers' host is a fork of the batch's own
    process (its command line, no new interpreter importing everything again), the workers are forks of the host;
    the products are still ``apdesk export``'s byte for byte."""
    import psutil

    list_path, references = strip
    good = good_list(list_path, tmp_path)
    out = tmp_path / "products"
    batch = subprocess.Popen(apdesk_command("batch", str(good), "--out", str(out), "--workers", "2", "--json"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=environment(APDESK_TEST_COMMIT_DELAY="0.05"))
    try:
        tree = None
        for line in batch.stderr:
            if line.startswith("apdesk-test-checkpoint journal"):  # a worker is committing a pair
                me = psutil.Process(batch.pid)
                hosts = me.children()
                tree = (me.cmdline(), [h.cmdline() for h in hosts],
                        [w.cmdline() for h in hosts for w in h.children()])
                break
        stdout, _ = batch.communicate(timeout=180)
    finally:
        if batch.poll() is None:
            batch.kill()
    assert tree is not None, "no worker reached a commit"
    batch_command, host_commands, worker_commands = tree
    assert host_commands == [batch_command]
    assert worker_commands == [batch_command] * 2
    assert batch.returncode == 0 and json.loads(stdout)["ok"]
    for name in good_pair_names():
        assert_same_files(references / name, out / name)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_without_workers_the_local_cluster_has_one_worker_per_core_the_batch_may_use(strip, tmp_path):
    """``--workers`` defaults to the number of cores: a batch allowed one core (its CPU affinity) runs one worker
    process, which does every pair (exit 0, ``apdesk export``'s files); the default everywhere is the affinity's
    size."""
    from apdesk.batch.worker_host import default_workers

    list_path, references = strip
    out = tmp_path / "products"
    proc = subprocess.run(apdesk_command("batch", str(good_list(list_path, tmp_path)), "--out", str(out), "--json"),
                          capture_output=True, text=True, timeout=180, env=environment(),
                          preexec_fn=lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["workers"] == 1
    assert len({p["worker"] for p in doc["pairs"]}) == 1
    for name in good_pair_names():
        assert_same_files(references / name, out / name)
    assert default_workers() == len(os.sched_getaffinity(0))


def test_the_largest_pairs_are_given_to_the_workers_first(tmp_path):
    """Longest processing time first: the pair of the larger photographs is submitted before the smaller ones
    (equal ones keep their list order), so it is not the last task while the other workers stand idle."""
    import cv2
    import numpy as np

    from apdesk.batch.engine import largest_first
    from apdesk.batch.jobs import PairJob
    from apdesk.export.pipeline import ExportInputs

    def job(name: str, width: int, height: int) -> PairJob:
        paths = []
        for side in ("l", "r"):
            paths.append(tmp_path / f"{name}_{side}.png")
            cv2.imwrite(str(paths[-1]), np.zeros((height, width), np.uint8))
        return PairJob(name, name, ExportInputs(points=[], left_image=paths[0], right_image=paths[1]))

    jobs = [job("small_a", 40, 30), job("small_b", 40, 30), job("large", 80, 60), job("medium", 60, 40),
            PairJob("unreadable", "unreadable", error=BatchError("file_not_found", "gone"))]
    assert [j.name for j in largest_first(jobs)] == ["large", "medium", "small_a", "small_b", "unreadable"]


def test_a_single_pair_project_is_named_by_its_file_as_in_a_list(strip, tmp_path):
    """``apdesk batch PAIR.apdesk.json``: the pair's folder is the file name without ``.apdesk.json`` (the LIST
    rule), not ``left__right``, and holds exactly what ``apdesk export PAIR.apdesk.json`` writes."""
    list_path, references = strip
    name = good_pair_names()[0]
    out = tmp_path / "products"
    proc = run_apdesk("batch", str(list_path.parent / f"{name}.apdesk.json"), "--out", str(out), "--workers", "1",
                      "--json")
    assert proc.returncode == 0, proc.stderr
    assert [p["name"] for p in json.loads(proc.stdout)["pairs"]] == [name]
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == [name]
    assert_same_files(references / name, out / name)


def test_dense_and_export_are_one_commit_a_killed_worker_and_a_cancel_leave_nothing_of_the_pair(strip, tmp_path):
    """``--products dense,normal``: a pair's dense files and its export appear by one journaled commit. The worker
    is killed (SIGKILL) while it writes the export's images — the dense files already written — and the batch is
    cancelled at once (Ctrl+C), so nothing runs the pair again: none of the pair's products is left, no hidden
    file either (with two commits the dense files were visible on their own from there on, and stayed)."""
    import psutil

    list_path, _ = strip
    name = good_pair_names()[0]
    one = tmp_path / "ONE.txt"
    one.write_text(f"{list_path.parent / (name + '.apdesk.json')}\n")
    out = tmp_path / "products"
    batch = subprocess.Popen(apdesk_command("batch", str(one), "--out", str(out), "--workers", "1", "--products",
                                            "dense,normal", "--json"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=environment(APDESK_TEST_COMMIT_DELAY="0.05"))
    killed = []
    try:
        for line in batch.stderr:
            if line.startswith("apdesk-test-checkpoint wrote left_normal"):  # dense written, the export begun
                workers = [w for host in psutil.Process(batch.pid).children() for w in host.children()]
                batch.send_signal(signal.SIGINT)
                for worker in workers:
                    worker.kill()
                killed = [w.pid for w in workers]
                break
        stdout, _ = batch.communicate(timeout=120)
    finally:
        if batch.poll() is None:
            batch.kill()
    assert killed, "the worker never wrote the export"
    assert batch.returncode == 130, stdout
    assert not (out / name).exists() or visible_files(out / name) == {}
    assert hidden_files(out) == []


def test_the_nanny_local_cluster_path_writes_the_same_files(strip, tmp_path, monkeypatch):
    """Where no worker can be forked (no ``os.fork``), the batch runs on a plain ``LocalCluster(n_workers=2)`` of
    nanny-watched processes: the same files as ``apdesk export``, the broken pairs failing alone."""
    import apdesk.batch.engine as engine

    list_path, references = strip
    monkeypatch.setattr(engine, "can_fork_this_process", lambda: False)
    monkeypatch.setattr(engine, "forking_available", lambda: False)
    out = tmp_path / "products"
    report = run_batch(jobs_from_list(list_path), out, BatchSettings(workers=2))
    status = {o.name: o for o in report.outcomes}
    assert report.workers == 2
    assert [status[n].status for n in good_pair_names()] == ["done"] * len(good_pair_names())
    assert {n: status[n].code for n in BROKEN} == BROKEN
    assert len({status[n].worker for n in good_pair_names()}) == 2
    for name in good_pair_names():
        assert_same_files(references / name, out / name)
    assert hidden_files(out) == []


def test_on_a_terminal_apdesk_batch_redraws_its_progress_bar_in_place(strip, tmp_path):
    """A real ``apdesk batch`` with its stderr on a pseudo-terminal: the bar is drawn and redrawn in place (carriage
    return, erase line) — from the first frame with every pair remaining to the last with the final counts and
    the rate — and not the one-line-per-pair log of a pipe."""
    import os
    import re
    import select

    list_path, _ = strip
    master, slave = os.openpty()
    try:
        batch = subprocess.Popen(apdesk_command("batch", str(list_path), "--out", str(tmp_path / "products"),
                                                "--workers", "2"),
                                 stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave, env=environment())
    finally:
        os.close(slave)
    data = b""
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 180)
            if not ready:
                break
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: every writer of the terminal is gone
                break
            if not chunk:
                break
            data += chunk
        batch.communicate(timeout=60)
    finally:
        os.close(master)
        if batch.poll() is None:
            batch.kill()
    assert batch.returncode == 2  # the two broken pairs
    text = data.decode("utf-8", "replace")
    frames = [f.split("\r\n")[0].strip() for f in text.split("\r\x1b[2K")[1:]]
    assert len(frames) >= 8, text
    bar = re.compile(r"^\[[#x-]{30}\] (\d+)/8 done, (\d+) failed, (\d+) remaining, [\d.]+ pairs/min$")
    counts = [bar.match(f) for f in frames]
    assert all(counts), frames
    assert counts[0].groups() == ("0", "0", "8")
    assert counts[-1].groups() == ("6", "2", "0") and frames[-1].startswith("[" + "#" * 22)
    assert "batch: " not in text  # the pipe's format is not used on a terminal


def test_each_product_alone_writes_only_its_files_byte_for_byte_those_of_apdesk_export(strip, tmp_path):
    """``--products normal`` / ``anaglyph`` / ``side-by-side``, each alone: the pair's folder holds that product's
    files and ``normal_case.json``, each the bytes ``apdesk export PROJECT --side-by-side`` writes."""
    list_path, _ = strip
    names = good_pair_names()[:2]
    two = tmp_path / "TWO.txt"
    two.write_text("".join(f"{list_path.parent / name}.apdesk.json\n" for name in names))
    references = reference_exports(list_path.parent, tmp_path / "reference", names, "--side-by-side")
    expected = {"normal": {"left_normal.png", "right_normal.png"}, "anaglyph": {"anaglyph.png"},
                "side-by-side": {"side_by_side.png"}}
    for product, files in expected.items():
        out = tmp_path / product
        report = run_batch(jobs_from_list(two), out, BatchSettings(products=parse_products(product), workers=2))
        assert report.ok, [o.as_dict() for o in report.outcomes]
        for name in names:
            written, reference = visible_files(out / name), visible_files(references / name)
            assert set(written) == files | {"normal_case.json"}, product
            assert all(written[f] == reference[f] for f in written), product


# ---- without a cluster -------------------------------------------------------------------------------------------
def test_help_says_the_photographs_must_be_at_the_same_paths_on_the_workers_of_a_cluster():
    proc = run_apdesk("batch", "--help", timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    for words in ("--workers N", "default: the number of cores", "--scheduler ADDRESS",
                  "readable, and DIR writable, at the same paths by every worker", "byte for byte",
                  "batch_manifest.json", "Ctrl+C cancels cleanly and leaves no partial pair",
                  "normal (the two normal-case images), anaglyph, side-by-side, dense"):
        assert words in text, words


def test_every_product_a_refusal_offers_is_accepted():
    with pytest.raises(BatchError) as refused:
        parse_products("foo")
    offered = refused.value.message.split("choose from ", 1)[1].split(", ")
    assert offered and all(parse_products(product) == (product,) for product in offered)


def test_products_are_checked():
    assert parse_products("side-by-side,normal") == ("normal", "side-by-side")
    assert parse_products("") == ("normal", "anaglyph")
    with pytest.raises(BatchError) as exc:
        parse_products("normal,ortho")
    assert exc.value.code == "bad_arguments"
    assert parse_products("dense,normal") == ("normal", "dense")
    assert export_options_for(("dense",)) is None and dense_options_for(("normal",)) is None
    assert dense_options_for(("dense",)) == DenseOptions()  # apdesk dense's defaults


def test_a_bad_list_is_refused_before_any_work(tmp_path):
    empty = tmp_path / "LIST.txt"
    empty.write_text("# nothing\n\n")
    proc = run_apdesk("batch", str(empty), "--out", str(tmp_path / "out"), "--json")
    assert proc.returncode == 2
    assert json.loads(proc.stdout)["error"]["code"] == "empty_list"
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    twice = tmp_path / "TWICE.txt"
    twice.write_text("a/x.apdesk.json\nb/x.apdesk.json\n")
    with pytest.raises(BatchError) as exc:
        jobs_from_list(twice)
    assert exc.value.code == "duplicate_pair_name"
    assert not (tmp_path / "out").exists()


def test_a_missing_project_in_the_list_fails_alone(tmp_path):
    listing = tmp_path / "LIST.txt"
    listing.write_text("gone.apdesk.json\n")
    jobs = jobs_from_list(listing)
    assert jobs[0].name == "gone" and jobs[0].inputs is None and jobs[0].error.code == "file_not_found"


def test_the_key_changes_with_the_photographs_content_and_the_options(tmp_path):
    copy_strip(tmp_path, broken=False)
    job = jobs_from_list(tmp_path / "LIST.txt")[0]
    manifest = Manifest(tmp_path / "out")
    hashes = (manifest.image_sha256(job.inputs.left_image), manifest.image_sha256(job.inputs.right_image))
    key = pair_key(job.inputs, ExportOptions(), hashes)
    assert key == pair_key(job.inputs, ExportOptions(), hashes)
    assert key != pair_key(job.inputs, ExportOptions(with_side_by_side=True), hashes)
    with_dense = pair_key(job.inputs, ExportOptions(), hashes, DenseOptions())
    assert with_dense not in (key, pair_key(job.inputs, None, hashes, DenseOptions()))
    assert with_dense != pair_key(job.inputs, ExportOptions(), hashes, DenseOptions(cell=2.0))
    photo = Path(job.inputs.left_image)
    data = bytearray(photo.read_bytes())
    data[-3] ^= 1
    time.sleep(0.01)
    photo.write_bytes(bytes(data))
    new = (manifest.image_sha256(photo), hashes[1])
    assert new[0] != hashes[0] and pair_key(job.inputs, ExportOptions(), new) != key


def test_progress_bar_counts_and_rate():
    progress = BatchProgress(total=8, done=3, skipped=1, failed=1, elapsed_s=30.0)
    assert progress.remaining == 3
    assert progress.pairs_per_minute == pytest.approx(8.0)  # 4 computed in half a minute
    text = progress_bar_text(progress, width=8)
    assert text.startswith("[####x---]") and "4/8 done" in text and "1 failed" in text and "3 remaining" in text


def test_closing_the_local_cluster_never_gives_a_finished_pair_to_a_worker_again(strip, tmp_path, caplog):
    """The client lets go of the finished tasks before the workers leave: a worker that leaves while the client
    still holds its results would make the scheduler run those exports again on a worker that is being stopped."""
    list_path, _references = strip
    caplog.set_level(logging.INFO, logger="distributed.scheduler")
    report = run_batch(jobs_from_list(good_list(list_path, tmp_path)), tmp_path / "out", BatchSettings(workers=2))
    assert report.ok
    lost = [r.getMessage() for r in caplog.records if "lose already computed" in r.getMessage()]
    assert lost == []
