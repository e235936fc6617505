"""Fault injection into ``apdesk export`` with real processes: kill -9, a live concurrent export, a read-only
output folder, a full disk.

The promise under test (issue "Nothing lost, ever"): whatever happens to an export, the visible outputs in its
folder are afterwards exactly the old set or exactly the new set (byte for byte) — never a mix, never neither —
and once the next run has been there no hidden temporary file (``.partial-``, ``.previous-``, journal, owner
record) of a dead process remains; the files of a live export are never touched.

Every export runs as ``python -m apdesk export`` on a 64 x 48 pair, so a run takes well under a second. The
test-only hook ``APDESK_TEST_COMMIT_DELAY`` (see :mod:`apdesk.export.writer`) makes the exporter announce every
write and commit step on stderr and pause there; a kill -9 sent on reading step *k* lands inside step *k*.
The long variant (hundreds of kills, larger images) is ``bench/bench_export_faults.py``.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np
import pytest

from apdesk.export import writer

sys.path.insert(0, str(Path(__file__).parent))
from test_robustness_cli import permissions_apply, points_csv_text, stereo_scene  # noqa: E402

CHECKPOINT = "apdesk-test-checkpoint "
#: Pause at every step of the exporter in the kill trials (seconds): long against the test's reaction time.
STEP_DELAY = 0.02
#: Seed of the kill moments.
SEED = 20261216

# -----------------------------------------------------------------------------------------
# the pair, the two export configurations and their reference outputs
# -----------------------------------------------------------------------------------------


def make_pair(directory: Path, size: tuple[int, int] = (64, 48)) -> Path:
    """A point CSV and two colour PNGs of a synthetic oblique pair of ``size`` pixels."""
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "points.csv").write_text(points_csv_text(*stereo_scene(12, "oblique", size=size)), encoding="utf-8")
    for name, seed in (("left.png", 1), ("right.png", 2)):
        rgb = (np.random.default_rng(seed).random((size[1], size[0], 3)) * 255).astype(np.uint8)
        cv2.imwrite(str(directory / name), rgb)
    return directory


def export_args(pair: Path, out: Path, config: str) -> list[str]:
    """``A``: the pair as it is; ``B``: left and right swapped (other images, other JSON); ``H``: A's homographies
    only. A and B write the same five names."""
    left, right = ("right.png", "left.png") if config == "B" else ("left.png", "right.png")
    args = ["export", "--points", str(pair / "points.csv"), "--left", str(pair / left), "--right", str(pair / right),
            "--out", str(out), "--json"]
    return args + (["--homographies-only"] if config == "H" else ["--side-by-side"])


def apdesk_command(args: list[str], privileges: list[str] | None = None) -> list[str]:
    return [*(privileges or []), sys.executable, "-m", "apdesk", *args]


def child_env(delay: float | None) -> dict[str, str]:
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    env.pop(writer.TEST_COMMIT_DELAY_ENV, None)
    if delay is not None:
        env[writer.TEST_COMMIT_DELAY_ENV] = str(delay)
    return env


def visible(directory: Path) -> dict[str, bytes]:
    """The outputs a user sees: every non-hidden file, with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if not p.name.startswith(".") and p.is_file()}


def hidden(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def journals(directory: Path) -> list[str]:
    return [n for n in hidden(directory) if n.endswith(".journal")]


def run_export(args: list[str], delay: float | None = None, privileges: list[str] | None = None
               ) -> subprocess.CompletedProcess:
    proc = subprocess.run(apdesk_command(args, privileges), capture_output=True, text=True, env=child_env(delay),
                          timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def references(pair: Path, scratch: Path) -> dict[str, dict[str, bytes]]:
    """The outputs of each configuration, written by complete runs into fresh folders."""
    refs = {}
    for config in ("A", "B", "H"):
        out = scratch / f"reference_{config}"
        proc = run_export(export_args(pair, out, config))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        refs[config] = visible(out)
        assert hidden(out) == []
    return refs


# -----------------------------------------------------------------------------------------
# a run that is killed (or stopped) at a chosen step
# -----------------------------------------------------------------------------------------


def _interruptible() -> None:
    """In the child before exec: SIGINT back to its default, so Python installs its Ctrl+C handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Exporter:
    """``python -m apdesk export`` in the background, announcing its steps (the test-only hook)."""

    def __init__(self, args: list[str], delay: float = STEP_DELAY, privileges: list[str] | None = None):
        # A shell's background job starts with SIGINT ignored and hands that on: the export under test must
        # see Ctrl+C as an interactive user's export does, whoever runs the suite.
        self.proc = subprocess.Popen(apdesk_command(args, privileges), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=child_env(delay), preexec_fn=_interruptible)
        self.steps: list[str] = []
        self.other_stderr: list[str] = []

    def wait_for_step(self, k: int | None = None, label: str | None = None) -> bool:
        """Read the announcements until step number ``k`` (0-based) or the step named ``label`` is announced;
        False if the process ended first."""
        while True:
            line = self.proc.stderr.readline()
            if not line:
                return False
            if not line.startswith(CHECKPOINT):
                self.other_stderr.append(line)
                continue
            self.steps.append(line[len(CHECKPOINT):].strip())
            if (k is not None and len(self.steps) == k + 1) or (label is not None and self.steps[-1] == label):
                return True

    def kill(self) -> list[str]:
        """kill -9 and reap; returns the steps announced after the kill was sent (empty: it landed as meant)."""
        self.proc.kill()
        self.proc.wait(timeout=30)
        rest = self.proc.stderr.read()
        self.proc.stdout.read()
        late = [line[len(CHECKPOINT):].strip() for line in rest.splitlines() if line.startswith(CHECKPOINT)]
        self.other_stderr += [line for line in rest.splitlines(keepends=True) if not line.startswith(CHECKPOINT)]
        self.close()
        return late

    def finish(self) -> tuple[int, str, str]:
        rest_out, rest_err = self.proc.communicate(timeout=120)
        self.steps += [line[len(CHECKPOINT):].strip() for line in rest_err.splitlines() if line.startswith(CHECKPOINT)]
        err = "".join(self.other_stderr) + "".join(line + "\n" for line in rest_err.splitlines()
                                                   if not line.startswith(CHECKPOINT))
        self.close()
        assert "Traceback" not in err, err
        return self.proc.returncode, rest_out, err

    def close(self) -> None:
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None and not stream.closed:
                stream.close()


@dataclass
class Trial:
    """One kill: where it was aimed, what the folder showed right after, and what the recovery made of it."""

    moment: str
    old: str
    new: str
    landed_in: str = ""
    late_steps: int = 0
    after_kill: str = ""
    recovered_by: str = ""
    after_recovery: str = ""
    recovery: dict = field(default_factory=dict)
    leftovers: list[str] = field(default_factory=list)
    leftover_bytes: int = 0
    problems: list[str] = field(default_factory=list)


def origin(snapshot: dict[str, bytes], refs: dict[str, dict[str, bytes]]) -> str:
    """Which configuration's images a folder shows (``"A"`` / ``"B"``), ``"mix"`` otherwise."""
    for name in ("A", "B"):
        if all(snapshot.get(k) == v for k, v in refs[name].items() if k != writer.NORMAL_CASE_JSON):
            return name
    return "mix"


def kill_trial(pair: Path, out: Path, config: str, moment: tuple[str, float], refs: dict[str, dict[str, bytes]],
               recover_with_next_export: bool, delay: float = STEP_DELAY) -> Trial:
    """Export ``config`` into ``out``, kill -9 it at ``moment``, look, recover, look (see the module docstring).

    ``moment``: ``("step", k)`` kills on the announcement of step ``k``; ``("time", s)`` kills ``s`` seconds
    after the start, wherever the process is (start-up, solving, writing). Recovery is either
    :func:`apdesk.export.writer.recover_output_directory` or the next export into the folder (A's homographies
    only: the images it leaves must then be all old or all new). What broke the promise is listed in
    ``Trial.problems`` (the tests assert it is empty; the benchmark counts).
    """
    old, hidden_before = visible(out), set(hidden(out))
    new = refs[config]
    trial = Trial(moment=f"{moment[0]} {moment[1]:g}", old=origin(old, refs), new=config)
    exporter = Exporter(export_args(pair, out, config), delay=delay)
    if moment[0] == "step":
        reached = exporter.wait_for_step(k=int(moment[1]))
    else:
        time.sleep(moment[1])
        reached = exporter.proc.poll() is None
    if not reached:  # it finished before the moment: a complete run
        rc, _, err = exporter.finish()
        if rc != 0:
            trial.problems.append(f"the run failed: {err.strip()}")
        trial.landed_in = "(finished)"
    else:
        late = exporter.kill()
        if moment[0] == "time":  # nothing was read while waiting: the last announcement is where it landed
            exporter.steps += late
            late = []
        trial.landed_in = exporter.steps[-1] if exporter.steps else "(start-up)"
        trial.late_steps = len(late)
    snapshot = visible(out)
    trial.after_kill = "old" if snapshot == old else "new" if snapshot == new else "pending"
    if trial.after_kill == "pending" and not journals(out):  # a commit in progress needs its journal
        trial.problems.append(f"right after the kill a mix without a journal: {sorted(snapshot)}")
    if recover_with_next_export:
        trial.recovered_by = "next export"
        proc = run_export(export_args(pair, out, "H"))
        after = visible(out)
        if proc.returncode != 0 or after.get(writer.NORMAL_CASE_JSON) != refs["H"][writer.NORMAL_CASE_JSON]:
            trial.problems.append(f"the next export failed: {proc.stdout} {proc.stderr}")
        images = {k: v for k, v in after.items() if k != writer.NORMAL_CASE_JSON}
        old_images = {k: v for k, v in old.items() if k != writer.NORMAL_CASE_JSON}
        new_images = {k: v for k, v in new.items() if k != writer.NORMAL_CASE_JSON}
        trial.after_recovery = ("old images" if images == old_images else "new images" if images == new_images
                                else "mix" if images else "neither")
    else:
        trial.recovered_by = "recovery"
        report = writer.recover_output_directory(out)
        trial.recovery = {"completed": len(report.completed), "restored": len(report.restored),
                          "removed": len(report.removed)}
        if report.live:
            trial.problems.append(f"a dead export taken for a live one: {report.live}")
        after = visible(out)
        trial.after_recovery = ("old" if after == old else "new" if after == new else "mix" if after else "neither")
    if trial.after_recovery in ("mix", "neither"):
        trial.problems.append(f"after recovery {trial.after_recovery}: {sorted(after)}")
    left = sorted(set(hidden(out)) - hidden_before)
    if left:  # nothing of the dead process may be left
        trial.leftovers = left
        trial.leftover_bytes = sum((out / n).stat().st_size for n in left)
        trial.problems.append(f"leftovers: {left}")
    return trial


def kill_moments(step_count: int, commit_from: int, duration: float, rng: random.Random, extra_steps: int,
                 times: int) -> list[tuple[str, float]]:
    """Every commit step, ``extra_steps`` seeded steps before the commit, ``times`` seeded moments in time."""
    moments: list[tuple[str, float]] = [("step", k) for k in range(commit_from, step_count)]
    moments += [("step", k) for k in rng.sample(range(commit_from), min(extra_steps, commit_from))]
    moments += [("time", round(rng.uniform(0.05, duration), 3)) for _ in range(times)]
    rng.shuffle(moments)
    return moments


def run_kill_trials(pair: Path, out: Path, refs: dict[str, dict[str, bytes]], seed: int, extra_steps: int,
                    times: int, rounds: int = 1, delay: float = STEP_DELAY, next_export_every: int = 5,
                    on_trial: Callable[[Trial], None] | None = None) -> list[Trial]:
    """The whole kill series into one folder: a first export, one timed run to learn the steps, then the kills."""
    rng = random.Random(seed)
    proc = run_export(export_args(pair, out, "A"))
    assert proc.returncode == 0 and visible(out) == refs["A"], proc.stdout + proc.stderr
    learn = Exporter(export_args(pair, out, "B"), delay=delay)
    started = time.monotonic()
    rc, _, err = learn.finish()
    duration = time.monotonic() - started
    assert rc == 0 and visible(out) == refs["B"], err
    steps = learn.steps
    commit_from = steps.index("journal")
    trials = []
    for _ in range(rounds):
        for i, moment in enumerate(kill_moments(len(steps), commit_from, duration, rng, extra_steps, times)):
            config = "A" if origin(visible(out), refs) == "B" else "B"
            trials.append(kill_trial(pair, out, config, moment, refs, delay=delay,
                                     recover_with_next_export=(i % next_export_every == next_export_every - 1)))
            if on_trial is not None:
                on_trial(trials[-1])
    return trials


def summarise(trials: list[Trial]) -> str:
    from collections import Counter

    inside = [t for t in trials if t.landed_in.split(" ")[0] in ("journal", "backup", "hide", "rename", "drop")]
    lines = [f"{len(trials)} kill -9 trials, {len(inside)} inside the commit, "
             f"{sum(t.late_steps > 0 for t in trials)} landed later than aimed",
             "right after the kill: " + ", ".join(f"{k} {v}" for k, v in sorted(Counter(t.after_kill for t in trials)
                                                                                .items())),
             "after recovery: " + ", ".join(f"{k} {v}" for k, v in
                                            sorted(Counter(t.after_recovery for t in trials).items())),
             f"trials with a broken promise: {sum(bool(t.problems) for t in trials)}; with leftovers: "
             f"{sum(bool(t.leftovers) for t in trials)} (largest {max([t.leftover_bytes for t in trials] + [0])} bytes)"]
    lines += [f"  {t.moment:>10}  landed in {t.landed_in:<28} after kill {t.after_kill:<8} {t.recovered_by}: "
              f"{t.after_recovery} {t.recovery or ''}" for t in trials]
    return "\n".join(lines)


# -----------------------------------------------------------------------------------------
# the tests
# -----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> Path:
    return make_pair(tmp_path_factory.mktemp("pair"))


@pytest.fixture(scope="module")
def refs(pair, tmp_path_factory) -> dict[str, dict[str, bytes]]:
    return references(pair, tmp_path_factory.mktemp("refs"))


def test_kill_9_at_every_commit_step_and_seeded_moments_leaves_old_or_new(pair, refs, tmp_path):
    trials = run_kill_trials(pair, tmp_path / "out", refs, SEED, extra_steps=3, times=4)
    print("\n" + summarise(trials))
    assert [t.problems for t in trials if t.problems] == []
    assert len(trials) >= 20
    assert sum(t.landed_in.startswith(("rename", "backup", "hide", "journal", "drop")) for t in trials) >= 12
    # the interesting outcomes all happened: a kill mid-commit that left a pending commit, completed by recovery
    assert any(t.after_kill == "pending" for t in trials)
    assert {t.after_recovery for t in trials} & {"new", "new images"}
    assert {t.after_recovery for t in trials} & {"old", "old images"}


def test_leftovers_of_a_process_killed_while_writing_are_removed_by_the_next_export(pair, refs, tmp_path):
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    exporter = Exporter(export_args(pair, out, "B"))
    assert exporter.wait_for_step(label="wrote right_normal.png")
    exporter.kill()
    assert visible(out) == refs["A"]  # not yet committed: the old set, untouched
    stale = hidden(out)
    assert any(".partial-" in n for n in stale) and any(n.endswith(".owner") for n in stale), stale
    proc = run_export(export_args(pair, out, "H"))
    assert proc.returncode == 0, proc.stderr
    assert hidden(out) == []
    assert visible(out)[writer.NORMAL_CASE_JSON] == refs["H"][writer.NORMAL_CASE_JSON]


def test_a_live_concurrent_export_keeps_its_files_and_finishes(pair, refs, tmp_path):
    """A stopped (alive) export's hidden files survive another export's cleanup; afterwards it completes."""
    out = tmp_path / "out"
    first = Exporter(export_args(pair, out, "A"), delay=0.01)
    assert first.wait_for_step(label="wrote anaglyph.png")
    first.proc.send_signal(signal.SIGSTOP)
    try:
        theirs = hidden(out)
        assert any(".partial-" in n for n in theirs)
        proc = run_export(export_args(pair, out, "B"))
        assert proc.returncode == 0, proc.stderr
        assert visible(out) == refs["B"]
        assert set(theirs) <= set(hidden(out)), (theirs, hidden(out))  # nothing of the live export removed
        report = writer.recover_output_directory(out)
        assert not report and report.live, report  # the test's own recovery leaves it alone as well
    finally:
        first.proc.send_signal(signal.SIGCONT)
    rc, _, err = first.finish()
    assert rc == 0, err
    assert visible(out) == refs["A"] and hidden(out) == []


def test_commits_into_one_folder_take_turns(pair, refs, tmp_path):
    """An export stopped inside its commit holds the folder; a second one waits, then commits its whole set."""
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    first = Exporter(export_args(pair, out, "B"), delay=0.01)
    assert first.wait_for_step(label="rename right_normal.png")
    first.proc.send_signal(signal.SIGSTOP)
    second = Exporter(export_args(pair, out, "A"), delay=0.001)
    try:
        assert second.wait_for_step(label=f"wrote {writer.NORMAL_CASE_JSON}")  # all written, about to commit
        time.sleep(1.0)
        assert second.proc.poll() is None  # waiting for the folder, not mixing its files into the commit
    finally:
        first.proc.send_signal(signal.SIGCONT)
    assert first.finish()[0] == 0
    rc, _, err = second.finish()
    assert rc == 0, err
    assert visible(out) == refs["A"] and hidden(out) == []


def _need_permissions() -> list[str]:
    prefix = permissions_apply()
    if prefix is None:
        pytest.skip("running as root without setpriv: file modes cannot be enforced")
    return prefix


def test_read_only_output_folder_keeps_the_old_outputs(pair, refs, tmp_path):
    privileges = _need_permissions()
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    out.chmod(0o555)
    try:
        proc = run_export(export_args(pair, out, "B"), privileges=privileges)
    finally:
        out.chmod(0o755)
    obj = json.loads(proc.stdout)
    assert proc.returncode == 2 and obj["error"]["code"] == "bad_output", proc.stdout
    assert str(out) in obj["error"]["message"] and "ermission denied" in obj["error"]["message"]
    assert visible(out) == refs["A"] and hidden(out) == []


@pytest.mark.parametrize("made_read_only_at", ["journal", "rename left_normal.png"])
def test_folder_made_read_only_during_the_export(pair, refs, tmp_path, made_read_only_at):
    """The folder turns read-only before the journal, or between the backups and the renames: exit 2 with one
    clear line, the old outputs visible byte for byte; once writable again the next run leaves nothing behind."""
    privileges = _need_permissions()
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    exporter = Exporter(export_args(pair, out, "B"), delay=0.01, privileges=privileges)
    assert exporter.wait_for_step(label=made_read_only_at)
    exporter.proc.send_signal(signal.SIGSTOP)
    out.chmod(0o555)
    try:
        exporter.proc.send_signal(signal.SIGCONT)
        rc, stdout, err = exporter.finish()
    finally:
        out.chmod(0o755)
    obj = json.loads(stdout)
    assert rc == 2 and obj["ok"] is False, stdout
    assert str(out) in obj["error"]["message"] and "\n" not in obj["error"]["message"], obj
    assert err == "", err
    if made_read_only_at == "journal":  # nothing had changed: the old set, visible as it was
        assert visible(out) == refs["A"]
    else:  # the JSON was already hidden and cannot come back into a read-only folder: the message says so
        assert visible(out) == {k: v for k, v in refs["A"].items() if k != writer.NORMAL_CASE_JSON}
        assert "the next export into the directory completes or undoes it" in obj["error"]["message"], obj
    report = writer.recover_output_directory(out)  # what the next run does first, once the folder is writable
    assert visible(out) in (refs["A"], refs["B"]) and hidden(out) == [], report


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 256 KiB tmpfs mounted for the test (root only); skipped where mounting is not allowed."""
    mount = tmp_path / "small"
    mount.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("a tmpfs can be mounted only as root with mount(8): disk full is not simulated here")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or proc.returncode}): disk full not simulated")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.parametrize("free_kib", [8, 40])
def test_disk_full_is_one_clear_line_and_keeps_the_old_outputs(pair, refs, small_tmpfs, free_kib):
    out = small_tmpfs / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    filler = small_tmpfs / "filler"
    with open(filler, "wb") as fh:  # fill the disk but ``free_kib``
        st = os.statvfs(small_tmpfs)
        fh.write(b"\0" * max(0, st.f_bavail * st.f_frsize - free_kib * 1024))
    args = [a for a in export_args(pair, out, "B") if a != "--json"]
    proc = run_export(args)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(lines) == 1, lines  # no "libpng error" line, no temporary name
    assert str(out) in lines[0] and "no space left on device" in lines[0], lines
    assert ".partial-" not in lines[0]
    assert visible(out) == refs["A"] and hidden(out) == []
    json_proc = run_export(export_args(pair, out, "B"))
    obj = json.loads(json_proc.stdout)
    assert json_proc.returncode == 2 and "no space left on device" in obj["error"]["message"]
    assert visible(out) == refs["A"] and hidden(out) == []
    filler.unlink()
    assert run_export(export_args(pair, out, "B")).returncode == 0 and visible(out) == refs["B"]


def test_leftovers_of_the_version_without_journal_are_restored(pair, refs, tmp_path, monkeypatch):
    """An export of the earlier version killed mid-commit left the old outputs as hidden ``.previous-`` files
    (some finals missing, some new): the next recovery puts the old set back; a complete one is just tidied."""
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    token = "1a2b3c4d"
    new = refs["B"]
    for name in sorted(new):  # the earlier version's commit: every old file moved aside ...
        p = Path(name)
        (out / name).rename(out / f".{p.stem}.previous-{token}{p.suffix}")
    for name in ("left_normal.png", "right_normal.png"):  # ... two new files renamed in, the rest still temporary
        (out / name).write_bytes(new[name])
    for name in ("anaglyph.png", "side_by_side.png", writer.NORMAL_CASE_JSON):
        p = Path(name)
        (out / f".{p.stem}.partial-{token}{p.suffix}").write_bytes(new[name])
    report = writer.recover_output_directory(out)
    assert report.live == [token] and visible(out) != refs["A"]  # too young: could be a running old version
    monkeypatch.setattr(writer, "LEGACY_LEFTOVER_AGE_S", -1.0)
    report = writer.recover_output_directory(out)
    assert report.restored == [token]
    assert visible(out) == refs["A"] and hidden(out) == []


def test_commit_delay_hook_is_inert_without_the_variable(pair, refs, tmp_path):
    """Without the test-only variable a run announces nothing on stderr."""
    proc = run_export(export_args(pair, tmp_path / "out", "A"))
    assert proc.returncode == 0 and proc.stderr == "" and not re.search(CHECKPOINT, proc.stdout)


def test_files_of_an_export_on_another_host_are_never_touched(pair, refs, tmp_path):
    """An owner on another host cannot be checked from here: its files stay, and no commit goes on top of its
    unfinished commit (its later recovery could otherwise put its old files over the new ones)."""
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    token = "p4242-0badc0de"
    owner = {"pid": 4242, "host": "another-host.invalid", "start_time": 1}
    theirs = {f".apdesk-export-{token}.owner": json.dumps(owner), f".left_normal.partial-{token}.png": "x"}
    for name, text in theirs.items():
        (out / name).write_text(text)
    report = writer.recover_output_directory(out)
    assert report.live == [token] and sorted(theirs) == hidden(out)
    (out / f".apdesk-export-{token}.journal").write_text(json.dumps(
        {"format": "apdesk-export-commit", "version": 1, "owner": owner, "decision": "commit", "entries": []}))
    proc = run_export(export_args(pair, out, "B"))
    obj = json.loads(proc.stdout)
    assert proc.returncode == 2 and obj["error"]["code"] == "busy_output", proc.stdout
    assert "another-host.invalid" in obj["error"]["message"]
    assert visible(out) == refs["A"] and len(hidden(out)) == 3


@pytest.mark.parametrize("sig, at", [(signal.SIGTERM, "rename right_normal.png"), (signal.SIGINT, "hide normal_case.json"),
                                     (signal.SIGTERM, "wrote anaglyph.png")])
def test_sigterm_or_ctrl_c_inside_the_commit_undoes_it(pair, refs, tmp_path, sig, at):
    """An interrupt the process can handle (not kill -9) undoes the commit itself: the old set, no hidden file."""
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    exporter = Exporter(export_args(pair, out, "B"), delay=0.05)
    assert exporter.wait_for_step(label=at)
    exporter.proc.send_signal(sig)
    rc, stdout, err = exporter.finish()
    assert rc == 130 and json.loads(stdout)["error"]["code"] == "interrupted", (rc, stdout, err)
    assert visible(out) == refs["A"] and hidden(out) == []


def test_a_file_put_in_place_after_the_kill_is_never_overwritten_by_the_recovery(pair, refs, tmp_path):
    """Killed mid-commit; before the next run someone replaces one of the visible files: the recovery keeps that
    file and, since the new set is no longer whole, puts the old files back around it."""
    out = tmp_path / "out"
    assert run_export(export_args(pair, out, "A")).returncode == 0
    exporter = Exporter(export_args(pair, out, "B"))
    assert exporter.wait_for_step(label="rename anaglyph.png")
    exporter.kill()
    assert visible(out)["left_normal.png"] == refs["B"]["left_normal.png"]  # already renamed in
    (out / "right_normal.png").unlink()
    (out / "right_normal.png").write_bytes(b"the user's own file")
    report = writer.recover_output_directory(out)
    assert report.restored and hidden(out) == []
    expected = dict(refs["A"], **{"right_normal.png": b"the user's own file"})
    assert visible(out) == expected
