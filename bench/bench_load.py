"""Benchmark: loading (and solving) a large project costs what reading the same points as CSV costs.

Loading a project validates every point into the document model (ids, roles, coordinates); it must be O(n) like
the CSV reader (it was quadratic: the point dictionary was rebuilt on every add). Run from the repository root::

    python bench/bench_load.py                        # 100,000 points in a temp folder: in-process, interleaved
    python bench/bench_load.py make DIR [--points N]  # DIR/points.csv and DIR/points.apdesk.json, the same points
    python bench/bench_load.py load FILE              # one load of a .csv or a project (time the whole process)
    python bench/bench_load.py solve FILE             # load + solve, as ``apdesk solve`` does (full diagnosis)

The default run makes the files, then alternates CSV and project (load, then load + solve) ``--repeats`` times and
prints the median of each and the median of the pairwise ratios project / CSV (the machine's speed drifts;
pairs taken side by side keep the ratio honest). The target: a project loads in at most 2x the CSV's time.

For whole-process figures time ``load`` (or ``solve``) of both files in turn with any timer, e.g.
``/usr/bin/time -v python bench/bench_load.py load DIR/points.apdesk.json`` against the same for ``points.csv``.
The points are a seeded synthetic convergent pair (``bench_solve.synthetic_pair``) with 0.3 px noise.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_solve import synthetic_pair

from apdesk.io.points_csv import read_points_csv, write_points_csv
from apdesk.io.project_file import load_project, save_project
from apdesk.project.model import Point, Project
from apdesk.project.solve import solve_points, solve_project

NOISE_PX = 0.3


def make(directory: Path, n: int, seed: int = 1) -> tuple[Path, Path]:
    """Write ``n`` points as ``points.csv`` and as ``points.apdesk.json`` (identical points) into ``directory``."""
    rng = np.random.default_rng(seed)
    ids, roles, xl, xr, *_ = synthetic_pair(rng, n)
    xl = xl + rng.normal(0, NOISE_PX, xl.shape)
    xr = xr + rng.normal(0, NOISE_PX, xr.shape)
    points = [Point(pid, role, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
              for pid, role, a, b in zip(ids, roles, xl, xr)]
    directory.mkdir(parents=True, exist_ok=True)
    csv, project_path = directory / "points.csv", directory / "points.apdesk.json"
    write_points_csv(csv, points)
    project = Project()
    project.replace_points(points)
    save_project(project, project_path)
    return csv, project_path


def load(path: Path):
    """The points of a CSV, or the project of a project file."""
    return read_points_csv(path) if path.suffix.lower() == ".csv" else load_project(path)


def solve(path: Path):
    """Load and solve as ``apdesk solve`` does."""
    if path.suffix.lower() == ".csv":
        return solve_points(read_points_csv(path), full_diagnosis=True)
    return solve_project(load_project(path), full_diagnosis=True)


def _timed(fn, *args) -> float:
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def compare(csv: Path, project: Path, repeats: int) -> None:
    n = len(read_points_csv(csv))
    print(f"{n} points; {csv.stat().st_size / 1e6:.1f} MB CSV, {project.stat().st_size / 1e6:.1f} MB project; "
          f"{repeats} interleaved runs, medians")
    for what, fn in (("load", load), ("load + solve", solve)):
        t_csv, t_project = [], []
        for _ in range(repeats):
            t_csv.append(_timed(fn, csv))
            t_project.append(_timed(fn, project))
        ratios = [p / c for p, c in zip(t_project, t_csv)]
        print(f"  {what:13s} CSV {statistics.median(t_csv):7.3f} s | project {statistics.median(t_project):7.3f} s | "
              f"project / CSV {statistics.median(ratios):.2f} (min {min(ratios):.2f}, max {max(ratios):.2f})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", nargs="?", choices=("compare", "make", "load", "solve"), default="compare")
    parser.add_argument("path", nargs="?", type=Path)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    if args.mode in ("load", "solve"):
        if args.path is None:
            parser.error(f"{args.mode} needs a FILE")
        result = load(args.path) if args.mode == "load" else solve(args.path)
        return 0 if result is not None else 1
    if args.mode == "make":
        if args.path is None:
            parser.error("make needs a DIR")
        for path in make(args.path, args.points):
            print(path)
        return 0
    if args.path is not None:
        compare(args.path / "points.csv", args.path / "points.apdesk.json", args.repeats)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        compare(*make(Path(tmp), args.points), args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
