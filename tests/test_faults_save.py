"""Faults of the project file layer, with real processes (no mocks): kill -9 inside a save loop, two processes
saving one file, a live writer's temp file next to a dead one's, a FIFO and a symbolic-link loop given as input,
a read-only folder.

What must hold after each: the project file is complete and loadable (the old or the new version, never neither,
never a mix); a process whose save did not reach the disk is told so; nothing is left next to the file after the
next save or load; no reader waits forever.

The worker processes are ``tests/save_worker.py``. Kill moments are seeded; the loop worker slows its own
``fsync`` / ``os.replace`` by a few milliseconds so that kills land inside the write and the commit.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from apdesk.io import FormatError
from apdesk.io.project_file import load_project, project_from_dict, save_project
from apdesk.project.model import Point, Project

sys.path.insert(0, str(Path(__file__).parent))
from test_robustness_cli import permissions_apply  # noqa: E402

WORKER = Path(__file__).with_name("save_worker.py")
KILL_TRIALS = 30
KILL_SEED = 20261216


def _worker(*args: object) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(WORKER), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _messages(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _first_message(proc: subprocess.Popen) -> dict:
    line = proc.stdout.readline()
    if not line:
        proc.wait(10)
        pytest.fail(f"worker ended without a word: {proc.stderr.read()}")
    return json.loads(line)


def _save_base(path: Path, n: int) -> list[str]:
    project = Project()
    roles = ("G0", "G1", "G2", "G3")
    project.replace_points([Point(f"base{i}", roles[i] if i < 4 else None, (i * 1.5, i * 0.5), (i * 1.25, i * 0.75))
                            for i in range(n)])
    project.set_setting("generation", 0)
    save_project(project, path)
    return [p.id for p in project.points]


def _others(directory: Path, *keep: str) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name not in keep)


def _kill(proc: subprocess.Popen) -> list[dict]:
    proc.kill()
    out, err = proc.communicate(timeout=20)
    assert "Traceback" not in err, err
    return _messages(out)


def test_kill_9_in_a_save_loop_leaves_the_old_or_the_new_project_and_the_next_save_cleans_up(tmp_path):
    path = tmp_path / "p.apdesk.json"
    base_ids = _save_base(path, 500)
    rng = random.Random(KILL_SEED)
    outcomes: Counter[str] = Counter()
    for trial in range(KILL_TRIALS):
        proc = _worker("loop", path)
        ready = _first_message(proc)["ready"]
        time.sleep(rng.uniform(0.0, 0.2))
        messages = _kill(proc)
        reported = max((m["saved"] for m in messages if "saved" in m), default=ready)

        left = _others(tmp_path, path.name)
        outcomes["left " + ("+".join(sorted({name.rsplit(".", 1)[-1] for name in left})) or "nothing")] += 1
        data = json.loads(path.read_text(encoding="utf-8"))  # complete JSON, read without the loader's clean-up
        generation = data["settings"]["generation"]
        assert generation in (reported, reported + 1), (trial, generation, reported)
        outcomes["old" if generation == reported else "new"] += 1
        assert [p["id"] for p in data["points"]] == base_ids + [f"g{k}" for k in range(1, generation + 1)]

        if trial % 2:  # the next load cleans up ...
            project = load_project(path)
            assert _others(tmp_path, path.name) == []
        else:  # ... and so does the next save on its own
            project = project_from_dict(data, path)
        save_project(project, path)
        assert _others(tmp_path, path.name) == [], (trial, left)
        assert load_project(path).settings["generation"] == generation
    print(f"\n{KILL_TRIALS} kills (seed {KILL_SEED}): {dict(outcomes)}")
    assert outcomes["old"] + outcomes["new"] == KILL_TRIALS
    assert outcomes["left nothing"] < KILL_TRIALS, "no kill landed inside a save: the test proves nothing"


def test_two_processes_saving_one_project_lose_nothing_and_the_second_is_told(tmp_path):
    path = tmp_path / "shared.apdesk.json"
    _save_base(path, 300)
    go = tmp_path / "go"
    procs = {tag: _worker("race", path, tag, 60, go) for tag in ("a", "b")}
    go.touch()
    results = {}
    for tag, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        results[tag] = _messages(out)
    final = {p.id for p in load_project(path).points}
    conflicts = 0
    for tag, messages in results.items():
        saved = [m["saved"] for m in messages if "saved" in m]
        assert len(saved) == 60
        lost = sorted(set(saved[-1]) - final, key=lambda pid: int(pid[1:]))
        assert not lost, f"process {tag}: {len(lost)} points it was told were saved are not in the file: {lost[:5]}"
        conflicts += sum(1 for m in messages if "conflict" in m)
        for m in messages:
            if "conflict" in m:
                assert str(path) in m["message"]
    print(f"\n2 x 60 saves of one file: {conflicts} refused saves (each told, then reopened and redone), 0 lost")
    assert conflicts >= 1, "the two loops never overlapped: the test proves nothing"
    assert _others(tmp_path, path.name, "go") == []


def test_a_live_writers_temp_file_is_kept_and_a_dead_ones_is_removed(tmp_path):
    path = tmp_path / "p.apdesk.json"
    _save_base(path, 50)
    stray = tmp_path / f".{path.name}.k2j4hx8q.tmp"  # left by a writer of before this version, killed long ago
    stray.write_text('{"format": "apdesk-pro')
    unrelated = [tmp_path / ".other.apdesk.json.x1.tmp", tmp_path / "notes.tmp"]
    for file in unrelated:
        file.write_text("not ours")
    load_project(path)
    assert not stray.exists() and all(f.exists() for f in unrelated)

    proc = _worker("hold", path, 60)
    assert _first_message(proc) == {"writing": True}
    (live,) = [name for name in _others(tmp_path, path.name, *(f.name for f in unrelated))]
    other = Project()
    other.add_point(Point("x", None, (1.0, 2.0), (3.0, 4.0)))
    save_project(other, path)  # another save of the same file while the first process writes its temp file
    load_project(path)
    assert (tmp_path / live).exists(), "a live writer's temp file was removed"
    _kill(proc)
    save_project(other, path)
    assert _others(tmp_path, path.name) == sorted(f.name for f in unrelated)
    assert [p.id for p in load_project(path).points] == ["x"]


def _cli(*args: object, timeout: float = 30, prefix: list[str] | None = None) -> tuple[int, dict]:
    proc = subprocess.run([*(prefix or []), sys.executable, "-m", "apdesk", *map(str, args), "--json"],
                          capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, json.loads(proc.stdout)


def test_a_fifo_is_refused_by_every_reader_without_waiting(tmp_path):
    for name in ("points.csv", "p.apdesk.json", "control.csv"):
        os.mkfifo(tmp_path / name)
    runs = [("solve", "--points", tmp_path / "points.csv"), ("solve", tmp_path / "p.apdesk.json"),
            ("resect", "--points", tmp_path / "control.csv", "--focal", "152", "--pixel-size", "0.025",
             "--principal-point", "4600,4600"),
            ("export", tmp_path / "p.apdesk.json", "--out", tmp_path / "out")]
    for args in runs:
        start = time.monotonic()
        rc, out = _cli(*args, timeout=30)  # before: waited forever for a writer
        assert rc == 2 and out["error"]["code"] == "unreadable_file", (args, out)
        assert "named pipe" in out["error"]["message"] and time.monotonic() - start < 20
    code = ("import sys; from apdesk.io.control_csv import read_control_csv; "
            "from apdesk.io import FormatError, load_project, read_points_csv\n"
            "for read, name in ((read_points_csv, 'points.csv'), (load_project, 'p.apdesk.json'), "
            "(read_control_csv, 'control.csv')):\n"
            "    try: read(sys.argv[1] + '/' + name)\n"
            "    except FormatError as exc: print(exc.code)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=30)
    assert proc.stdout.split() == ["unreadable_file"] * 3, proc.stderr


def test_a_symbolic_link_loop_is_named_as_such(tmp_path):
    for a, b in (("a.csv", "b.csv"), ("a.apdesk.json", "b.apdesk.json")):
        (tmp_path / a).symlink_to(tmp_path / b)
        (tmp_path / b).symlink_to(tmp_path / a)
    for args in (("solve", "--points", tmp_path / "a.csv"), ("solve", tmp_path / "a.apdesk.json")):
        rc, out = _cli(*args)
        assert rc == 2 and out["error"]["code"] == "unreadable_file", out
        assert "loop of symbolic links" in out["error"]["message"] and str(args[-1]) in out["error"]["message"]


def test_saving_into_a_read_only_folder_says_so_and_leaves_the_file(tmp_path):
    prefix = permissions_apply()
    if prefix is None:
        pytest.skip("running as root without a working setpriv: file modes cannot be enforced")
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "p.apdesk.json"
    _save_base(path, 20)
    stale = folder / f".{path.name}.stale01.tmp"
    stale.write_text("half a project")
    before = path.read_bytes()
    folder.chmod(0o555)
    code = ("import sys; from apdesk.io import FormatError, load_project, save_project\n"
            "from apdesk.project.model import Point\n"
            "p = load_project(sys.argv[1]); print(len(p))\n"
            "p.add_point(Point('new', None, (1.0, 1.0), (2.0, 2.0)))\n"
            "try: save_project(p, sys.argv[1])\n"
            "except FormatError as exc: print(exc.code); print(exc.message)\n")
    try:
        proc = subprocess.run([*prefix, sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                              timeout=60)
    finally:
        folder.chmod(0o755)
    assert "Traceback" not in proc.stderr, proc.stderr
    count, error_code, message = proc.stdout.splitlines()
    assert count == "20" and error_code == "unwritable_file"  # loads (its clean-up skipped), refuses to save
    assert str(path) in message and "ermission denied" in message
    assert path.read_bytes() == before
    assert _others(folder, path.name) == [stale.name]  # nothing new; the stale file could not be removed
    load_project(path)  # writable again: the next load removes it
    assert _others(folder, path.name) == []


def test_a_save_waiting_for_a_stuck_lock_holder_gives_up_naming_it(tmp_path, monkeypatch):
    from apdesk.io import atomic

    path = tmp_path / "p.apdesk.json"
    _save_base(path, 10)
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; from apdesk.io.atomic import exclusive_write_lock\n"
                               "with exclusive_write_lock(sys.argv[1]):\n"
                               "    print('held', flush=True); time.sleep(60)\n", str(path)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        monkeypatch.setattr(atomic, "LOCK_WAIT_SECONDS", 0.3)
        project = load_project(path)
        project.add_point(Point("late", None, (1.0, 1.0), (1.0, 1.0)))
        with pytest.raises(FormatError) as info:
            save_project(project, path)
        assert info.value.code == "file_locked"
        assert f"process {holder.pid}" in info.value.message and str(path) in info.value.message
    finally:
        holder.kill()
        holder.communicate(timeout=20)
    save_project(project, path)  # the holder is gone: its lock is free, and removed after this save
    assert "late" in load_project(path) and _others(tmp_path, path.name) == []
