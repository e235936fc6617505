"""Benchmark: ``apdesk batch --workers 2`` against the same pairs exported one after another in one process.

The data: a rendered block of 4 strips × 7 photographs = 24 pairs (``apdesk.demo.build_strip`` with
:data:`BENCH_SEED`, 1600 × 1200 px by default; made once into ``--data``), every one of which ``apdesk export``
accepts. Two modes, each one process, each into a fresh output folder:

``--mode serial``
    ``apdesk export PROJECT --out OUT/<name>`` of every pair of the list in one process (the command line's own
    code path, called in a loop: no process start per pair).
``--mode batch``
    ``apdesk batch LIST.txt --out OUT --workers N`` (a local cluster of N worker processes; its start included).
``--mode split``
    The yardstick without an engine: N ``--mode serial`` processes at once, each on every N-th pair (``--split``
    adds it to the interleaved runs).

What each side runs: serial is one process with OpenCV's default threads (``cv2.getNumThreads()``: the cores) and
the environment as given; the batch's workers have one task thread each, OpenCV threads = cores / N and one BLAS
thread (the environment a Dask nanny gives its workers). Run both with ``OPENBLAS_NUM_THREADS=1`` to compare like
with like (the exports' matrices are tiny).

Without ``--mode`` the script runs both in turn (serial, batch, serial, batch, …; ``--runs`` pairs of runs, each
a fresh process timed from outside), and prints per mode the median, minimum and maximum wall time, the speed-up
(serial / batch, pair by pair of runs: min and median), the per-pair overhead of the engine
(``(N · batch wall − serial wall) / pairs``: worker-seconds the batch spends beyond the exports themselves), the
cluster start-up, the CPU time of each mode (user + system of the process and of every process it waited for:
the batch's worker host waits for its workers), and the peak memory (RSS) of each worker process as the workers
report it. On the first round it checks that every pair's files of the batch (and of the split) are byte for
byte those of the serial ``apdesk export`` (exit 1 if one differs). The machine is shared: quote medians and ratios,
and look at the load (``uptime``) first; the script prints, per mode, the share of each run during which some
task of the machine waited for a CPU (``/proc/pressure/cpu``): the serial runs' share is the other processes' load
(near 0 %: the machine was idle; a large share: the speed-up is the load's figure, not the engine's); the batch's
share includes its own threads.

    OPENBLAS_NUM_THREADS=1 python bench/bench_batch.py [--data /tmp/apdesk-bench-block] [--runs 3] [--split]
                           [--workers 2] [--size 1600x1200]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

STRIPS, PHOTOS = 4, 7  # 4 × (7 − 1) = 24 pairs
#: The block's seed: one whose 24 pairs ``apdesk export`` accepts every one of (with ``build_strip``'s default
#: seed its mis-click check refuses one pair, and the benchmark would time 23 pairs instead of the issue's 24).
BENCH_SEED = 2015


def prepare(data: Path, size: tuple[int, int]) -> Path:
    """The 24-pair block in ``data`` (rendered once; reused when its LIST.txt is there)."""
    from apdesk.demo.build_strip import build_strip

    marker = data / f"size-{size[0]}x{size[1]}-seed-{BENCH_SEED}"
    if not (marker.exists() and (data / "LIST.txt").exists()):
        shutil.rmtree(data, ignore_errors=True)
        build_strip(data, photos=PHOTOS, strips=STRIPS, size=size, seed=BENCH_SEED)
        marker.write_text("")
    return data / "LIST.txt"


def run_serial(list_path: Path, out: Path) -> None:
    """Every pair's ``apdesk export`` in this process; a pair it refuses (bad input, exit 2) is refused in the batch
    too and costs both modes the same solve — it is counted, not fatal."""
    from apdesk.cli import main

    refused = 0
    for line in list_path.read_text().splitlines():
        if line.strip():
            name = Path(line.strip()).name.removesuffix(".apdesk.json")
            code = main(["export", str(list_path.parent / line.strip()), "--out", str(out / name), "--json"])
            if code not in (0, 2):
                raise SystemExit(f"export of {name} failed ({code})")
            refused += code == 2
    print(json.dumps({"refused": refused}))


def run_split(list_path: Path, out: Path, workers: int) -> None:
    """The yardstick without any engine: ``workers`` processes of ``--mode serial`` at once, pair k in process
    k mod workers (what splitting the list by hand between terminals gives)."""
    lines = [line.strip() for line in list_path.read_text().splitlines() if line.strip()]
    procs = []
    with tempfile.TemporaryDirectory(prefix="apdesk-bench-split-") as tmp:
        for k in range(workers):
            part = Path(tmp) / f"LIST{k}.txt"
            part.write_text("".join(f"{list_path.resolve().parent / line}\n" for line in lines[k::workers]))
            procs.append(subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--mode", "serial",
                                           "--list", str(part), "--out", str(out / f"part{k}")],
                                          stdout=subprocess.PIPE,
                                          text=True, cwd=str(ROOT)))
        refused = 0
        for proc in procs:
            stdout, _ = proc.communicate()
            if proc.returncode != 0:
                raise SystemExit("a split process failed")
            refused += json.loads(stdout.strip().splitlines()[-1])["refused"]
    print(json.dumps({"refused": refused}))


def run_batch_mode(list_path: Path, out: Path, workers: int) -> None:
    from apdesk.cli import main

    code = main(["batch", str(list_path), "--out", str(out), "--workers", str(workers), "--json"])
    if code not in (0, 2):  # 2: a pair refused, as by apdesk export (the summary counts it)
        raise SystemExit(f"batch failed ({code})")


def _children_cpu() -> float:
    """User + system seconds of every finished child process waited for (and of the children they waited for)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def pair_names(list_path: Path) -> list[str]:
    return [Path(line.strip()).name.removesuffix(".apdesk.json")
            for line in list_path.read_text().splitlines() if line.strip()]


def differing_pairs(reference: Path, other: Path, names: list[str]) -> tuple[list[str], int]:
    """The pairs whose files in ``other/<name>/`` are not byte for byte those of ``reference/<name>/`` (a file
    missing on either side counts), and how many files were compared."""
    differ, files = [], 0
    for name in names:
        ref = {p.name: p for p in (reference / name).glob("*") if p.is_file()}
        got = {p.name: p for p in (other / name).glob("*") if p.is_file()}
        files += len(ref)
        if not ref or ref.keys() != got.keys() or any(ref[n].read_bytes() != got[n].read_bytes() for n in ref):
            differ.append(name)
    return differ, files


def cpu_pressure_us() -> int | None:
    """The kernel's count of microseconds in which some runnable task of this machine waited for a CPU
    (``/proc/pressure/cpu``, "some"; Linux with PSI), or ``None``: its growth over a run, divided by the run's wall
    time, is the share of the run during which the machine had more work than cores. The serial run is one busy
    thread on a 2-core machine, so its share is the other processes' load alone (idle machine: ~0 %); the batch's
    share counts its own threads too (two workers, their image encoders and the scheduler are more threads than
    cores on purpose)."""
    try:
        line = Path("/proc/pressure/cpu").read_text().splitlines()[0]
    except (OSError, IndexError):
        return None
    return int(line.rsplit("total=", 1)[1])


def _one(mode: str, list_path: Path, workers: int, keep: Path | None = None) -> tuple[float, float, dict | None]:
    """Run one mode in a fresh process; its wall time, its CPU time (the process and every process it waited for:
    the batch's worker host waits for its workers) and its JSON report. ``keep``: write the products there (else
    into a temporary folder, removed)."""
    with tempfile.TemporaryDirectory(prefix="apdesk-bench-batch-") as tmp:
        command = [sys.executable, str(Path(__file__).resolve()), "--mode", mode, "--list", str(list_path),
                   "--out", str(keep or Path(tmp) / "out"), "--workers", str(workers)]
        cpu, pressure = _children_cpu(), cpu_pressure_us()
        start = time.perf_counter()
        proc = subprocess.run(command, capture_output=True, text=True, cwd=str(ROOT))
        wall = time.perf_counter() - start
        cpu = _children_cpu() - cpu
        if proc.returncode != 0:
            raise SystemExit(f"{mode} run failed: {proc.stderr[-2000:]}")
        if pressure is not None:
            PRESSURE.setdefault(mode, []).append((cpu_pressure_us() - pressure) / 1e6 / wall)
        return wall, cpu, json.loads(proc.stdout.strip().splitlines()[-1])


#: Per mode, the share of each timed run's wall time in which some task of the machine waited for a CPU.
PRESSURE: dict[str, list[float]] = {}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("serial", "batch", "split"))
    parser.add_argument("--list", type=Path, help="with --mode: the LIST.txt")
    parser.add_argument("--out", type=Path, help="with --mode: the output folder")
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "apdesk-bench-block")
    parser.add_argument("--size", default="1600x1200", help="WIDTHxHEIGHT of the photographs")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=3, help="pairs of runs (serial, batch)")
    parser.add_argument("--prepare-only", action="store_true", help="render the block and stop")
    parser.add_argument("--split", action="store_true", help="also time --mode split in each round")
    args = parser.parse_args(argv)
    if args.mode:  # every timed run starts from an empty output folder (a batch would skip what is done)
        shutil.rmtree(args.out, ignore_errors=True)
    if args.mode == "serial":
        run_serial(args.list, args.out)
        return 0
    if args.mode == "batch":
        run_batch_mode(args.list, args.out, args.workers)
        return 0
    if args.mode == "split":
        run_split(args.list, args.out, args.workers)
        return 0
    width, _, height = args.size.partition("x")
    list_path = prepare(args.data, (int(width), int(height)))
    pairs = sum(1 for line in list_path.read_text().splitlines() if line.strip())
    print(f"{pairs} pairs of {args.size} photographs in {args.data}; {args.workers} workers; "
          f"{os.cpu_count()} cores")
    if args.prepare_only:
        return 0
    serial, batch, reports, serial_cpu, batch_cpu, split, split_cpu = [], [], [], [], [], [], []
    load_before = os.getloadavg()
    kept = Path(tempfile.mkdtemp(prefix="apdesk-bench-kept-"))  # the first round's products, compared
    try:
        for round_ in range(args.runs):
            keep = (lambda mode: kept / mode) if round_ == 0 else (lambda mode: None)
            wall, cpu, serial_report = _one("serial", list_path, args.workers, keep("serial"))
            serial.append(wall)
            serial_cpu.append(cpu)
            wall, cpu, report = _one("batch", list_path, args.workers, keep("batch"))
            batch.append(wall)
            batch_cpu.append(cpu)
            reports.append(report)
            if args.split:
                wall, cpu, _ = _one("split", list_path, args.workers, keep("split"))
                split.append(wall)
                split_cpu.append(cpu)
            if report["summary"]["failed"] != serial_report["refused"]:
                raise SystemExit("the batch and the serial exports refused different pairs")
        names = pair_names(list_path)
        differ, files = differing_pairs(kept / "serial", kept / "batch", names)
        print(f"BYTE-IDENTICAL to the serial apdesk export: {len(names) - len(differ)} of {len(names)} pairs "
              f"({files} files compared)" + (f"; DIFFERENT: {', '.join(differ)}" if differ else ""))
        if args.split:
            split_differ = set()
            for k in range(args.workers):
                part = differing_pairs(kept / "serial", kept / "split" / f"part{k}", names[k::args.workers])[0]
                split_differ.update(part)
            print(f"split's products byte-identical too: {len(names) - len(split_differ)} of {len(names)} pairs")
    finally:
        shutil.rmtree(kept, ignore_errors=True)
    if serial_report["refused"]:
        print(f"warning: apdesk export refused {serial_report['refused']} of the {pairs} pairs (the batch too): "
              "the figures are of fewer pairs than the block's")
    ratios = [s / b for s, b in zip(serial, batch)]
    overhead = [(args.workers * b - s) / pairs for s, b in zip(serial, batch)]
    cpu_overhead = [(b - s) / pairs for s, b in zip(serial_cpu, batch_cpu)]
    startup = [b - r["summary"]["seconds"] for b, r in zip(batch, reports)]
    peaks: dict[str, float] = {}
    for report in reports:
        for pair in report["pairs"]:
            if "worker" not in pair:
                continue
            key = pair["worker"]
            peaks[key] = max(peaks.get(key, 0.0), pair["peak_rss_mb"])

    def row(name: str, values: list[float], unit: str) -> str:
        return (f"{name:<52} median {statistics.median(values):8.3f} {unit}   min {min(values):8.3f} {unit}   "
                f"max {max(values):8.3f} {unit}")

    print(f"done by the batch: {reports[-1]['summary']['done']} of {pairs} pairs in each run; "
          f"load average {' / '.join(f'{v:.2f}' for v in load_before)} before, "
          f"{' / '.join(f'{v:.2f}' for v in os.getloadavg())} after ({args.runs} rounds)")
    print(row("serial, one process (wall)", serial, "s"))
    print(row(f"batch --workers {args.workers} (wall)", batch, "s"))
    if split:
        print(row(f"split into {args.workers} plain processes (wall)", split, "s"))
    print(row("serial (cpu: user + sys)", serial_cpu, "s"))
    print(row(f"batch (cpu, all its processes)", batch_cpu, "s"))
    if split:
        print(row("split (cpu, all its processes)", split_cpu, "s"))
    print(row("cluster start + teardown (wall)", startup, "s"))
    for mode, shares in PRESSURE.items():  # the machine's load during the runs (other processes' included)
        print(row(f"{mode}: share of the run some task WAITED FOR A CPU", [100 * v for v in shares], "%"))
    print("-" * 100)
    print(row("SPEED-UP serial / batch", ratios, "x"))
    if split:
        print(row("speed-up serial / split (no engine)", [s / p for s, p in zip(serial, split)], "x"))
    print(row("ENGINE OVERHEAD PER PAIR (workers*batch-serial)/N", overhead, "s"))
    print(row("engine overhead per pair in cpu (batch-serial)/N", cpu_overhead, "s"))
    print(f"{'PEAK MEMORY (RSS) PER WORKER PROCESS':<52} max {max(peaks.values()):8.1f} MB   "
          f"median {statistics.median(peaks.values()):8.1f} MB   over {len(peaks)} worker processes")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
