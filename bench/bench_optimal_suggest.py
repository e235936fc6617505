"""Suggested points on the Merton pair (apdesk.matching.suggest) against VGG's cameras.

Run from the repository root::

    python bench/bench_optimal_suggest.py [--measured 8] [--max 300] [--repeats 3] [--merton-source DIR]

The demo project's G0..G3 and its first ``--measured`` tie points are measured; the pair is solved; the
suggestions (SIFT and ORB) are judged by their distance from the epipolar line of VGG's cameras
(``2D/001.P``, ``2D/002.P``: ``F = [e'']× P'' P'⁺``, H&Z 9.2.2), by their distance from the measured
points (a duplicate is within 5 px), and by the wall time of one call (median of ``--repeats``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from apdesk.demo.resources import merton_project_path
from apdesk.io.images import load_image
from apdesk.io.project_file import load_project
from apdesk.matching.suggest import DUPLICATE_PX, suggest_points
from apdesk.project.solve import solve_project


def vgg_fundamental(source: Path) -> np.ndarray:
    """``xlᵀ F xr = 0`` of VGG's cameras of views 1 and 2."""
    P1, P2 = np.loadtxt(source / "2D" / "001.P"), np.loadtxt(source / "2D" / "002.P")
    e2 = P2 @ np.linalg.svd(P1)[2][-1]
    skew = np.array([[0, -e2[2], e2[1]], [e2[2], 0, -e2[0]], [-e2[1], e2[0], 0]])
    return (skew @ P2 @ np.linalg.pinv(P1)).T


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--measured", type=int, default=8, help="tie points measured besides G0..G3")
    parser.add_argument("--max", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--merton-source", type=Path, default=Path("/work/shared/data/merton1"))
    args = parser.parse_args(argv)
    if not (args.merton_source / "2D" / "001.P").is_file():
        print("Merton source data not found: skipped")
        return 0
    project = load_project(merton_project_path())
    keep = [p for p in project.points if p.role] + [p for p in project.points if not p.role and not p.check]
    project.replace_points(keep[:4 + args.measured])
    solution = solve_project(project)
    left, right = load_image(project.images["left"]), load_image(project.images["right"])
    F = vgg_fundamental(args.merton_source)
    print(f"Merton views 1-2, G0..G3 + {args.measured} points measured; solved: {bool(solution)} "
          f"(σ₀ {solution.estimate.sigma0_px:.3f} px, {solution.estimate.dof} dof)")
    print(f"{'features':>8} {'suggested':>9} {'<=1 px of VGG line':>18} {'median px':>9} {'max px':>7} "
          f"{'nearest measured px':>19} {'median s':>8}")
    for features in ("sift", "orb"):
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            out = suggest_points(left, right, project.points, solution, max_suggestions=args.max, features=features)
            times.append(time.perf_counter() - t)
        xl = np.array([s.left for s in out.items])
        xr = np.array([s.right for s in out.items])
        line = np.column_stack([xl, np.ones(len(xl))]) @ F
        d = np.abs(np.einsum("ij,ij->i", line, np.column_stack([xr, np.ones(len(xr))]))) / np.hypot(*line[:, :2].T)
        nearest = min(float(np.min(np.hypot(*(pts[:, None] - np.array([getattr(p, side) for p in project.points])
                                                [None]).transpose(2, 0, 1)))) for side, pts in (("left", xl),
                                                                                               ("right", xr)))
        print(f"{features:>8} {len(out):>9} {np.mean(d <= 1.0):18.3f} {np.median(d):9.3f} {d.max():7.2f} "
              f"{nearest:19.1f} {np.median(times):8.2f}   (duplicate: <= {DUPLICATE_PX:g} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
