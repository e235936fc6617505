"""Suggested points on the Merton pair (apdesk.matching.suggest) against VGG's cameras.

Run from the repository root::

    python bench/bench_optimal_suggest.py [--measured 8] [--max 300] [--repeats 3] [--top 10] [--merton-source DIR]

The demo project's G0..G3 and its first ``--measured`` tie points are measured; the pair is solved; the
suggestions (SIFT and ORB) are judged by their distance from the epipolar line of VGG's cameras
(``2D/001.P``, ``2D/002.P``: ``F = [e'']× P'' P'⁺``, H&Z 9.2.2), by their distance from the measured
points (a duplicate is within 5 px), and by the wall and CPU time of one call (medians of ``--repeats``;
the machine's load inflates the wall time, not the CPU time).

The ranking (SIFT): the first ``--top`` suggestions are accepted and the pair re-solved; against the same
number drawn at random from the list (20 draws, median), it gives the mean 95 % band half-width at the
demo's other corners (the line part, at today's σ₀: what the geometry of the new points does), the
median distance of those corners from their epipolar lines (held out), and the error of the epipolar lines
over the whole image against VGG's: for a 12 × 9 grid of left points, the mean distance of VGG's line
(inside the right image) from the estimated one.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from apdesk.demo.resources import merton_project_path
from apdesk.io.images import load_image
from apdesk.io.project_file import load_project
from apdesk.core import correlation, optimal
from apdesk.matching.suggest import DUPLICATE_PX, accepted_point, suggest_points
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
    parser.add_argument("--top", type=int, nargs="+", default=[5, 10, 20],
                        help="numbers of suggestions accepted for the ranking's figures")
    parser.add_argument("--merton-source", type=Path, default=Path("/work/shared/data/merton1"))
    args = parser.parse_args(argv)
    if not (args.merton_source / "2D" / "001.P").is_file():
        print("Merton source data not found: skipped")
        return 0
    project = load_project(merton_project_path())
    keep = [p for p in project.points if p.role] + [p for p in project.points if not p.role and not p.check]
    held_out = [p for p in keep[4 + args.measured:] if p.is_paired]
    project.replace_points(keep[:4 + args.measured])
    solution = solve_project(project)
    left, right = load_image(project.images["left"]), load_image(project.images["right"])
    F = vgg_fundamental(args.merton_source)
    print(f"Merton views 1-2, G0..G3 + {args.measured} points measured; solved: {bool(solution)} "
          f"(σ₀ {solution.estimate.sigma0_px:.3f} px, {solution.estimate.dof} dof)")
    print(f"{'features':>8} {'suggested':>9} {'<=1 px of VGG line':>18} {'median px':>9} {'max px':>7} "
          f"{'nearest measured px':>19} {'wall s':>7} {'CPU s':>6}")
    found = {}
    for features in ("sift", "orb"):
        times, cpu = [], []
        for _ in range(args.repeats):
            t, c = time.perf_counter(), time.process_time()
            out = suggest_points(left, right, project.points, solution, max_suggestions=args.max, features=features)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        found[features] = out
        xl = np.array([s.left for s in out.items])
        xr = np.array([s.right for s in out.items])
        line = np.column_stack([xl, np.ones(len(xl))]) @ F
        d = np.abs(np.einsum("ij,ij->i", line, np.column_stack([xr, np.ones(len(xr))]))) / np.hypot(*line[:, :2].T)
        nearest = min(float(np.min(np.hypot(*(pts[:, None] - np.array([getattr(p, side) for p in project.points])
                                                [None]).transpose(2, 0, 1)))) for side, pts in (("left", xl),
                                                                                               ("right", xr)))
        print(f"{features:>8} {len(out):>9} {np.mean(d <= 1.0):18.3f} {np.median(d):9.3f} {d.max():7.2f} "
              f"{nearest:19.1f} {np.median(times):7.2f} {np.median(cpu):6.2f}   (duplicate: <= {DUPLICATE_PX:g} px)")
    for top in args.top:
        ranking_figures(project, solution, found["sift"], held_out, top, F, (left.shape[1], left.shape[0]))
    return 0


def line_error_over_image(F: np.ndarray, F_true: np.ndarray, size: tuple[int, int]) -> float:
    """Mean over a 12 × 9 grid of left points of the mean distance (px) of ``F_true``'s line, where it crosses
    the right image, from ``F``'s line."""
    width, height = size
    xs = np.linspace(0.0, width - 1.0, 64)
    errors = []
    for x in np.linspace(20, width - 21, 12):
        for y in np.linspace(20, height - 21, 9):
            true, est = (np.array([x, y, 1.0]) @ M for M in (F_true, F))
            ys = -(true[0] * xs + true[2]) / true[1]
            inside = (ys >= 0) & (ys <= height - 1)
            if inside.sum() >= 2:
                errors.append(np.mean(np.abs(est[0] * xs[inside] + est[1] * ys[inside] + est[2])) / np.hypot(*est[:2]))
    return float(np.mean(errors))


def ranking_figures(project, solution, found, held_out, top: int, F_true: np.ndarray, size) -> None:
    """The first ``top`` suggestions accepted vs ``top`` random ones: the band and the held-out distances."""
    measured = list(project.points)
    xl, xr = np.array([p.left for p in held_out]), np.array([p.right for p in held_out])
    sigma0 = solution.estimate.sigma0_px

    def figures(picks) -> tuple[float, float, float]:
        project.replace_points(measured + [accepted_point(found.items[k], f"S{k + 1}") for k in picks])
        s = solve_project(project)
        est = s.estimate
        _d, _s, g = optimal.pair_distance_sigma(s.F, est.covariance, est.sigma0_px, xl, xr)
        line_sigma = np.sqrt(np.einsum("pi,ij,pj->p", g, est.covariance, g)) * sigma0 / est.sigma0_px
        d_left, d_right = correlation.epipolar_distances(s.F, xl, xr)
        return (float(np.mean(optimal.band_quantile(solution.estimate.dof) * line_sigma)),
                float(np.median(np.r_[d_left, d_right])), line_error_over_image(s.F, F_true, size))

    rng = np.random.default_rng(0)
    now = figures([])
    first = figures(range(top))
    drawn = np.array([figures(rng.choice(len(found), top, replace=False)) for _ in range(20)])
    project.replace_points(measured)
    reasons = Counter(r for s in found.items[:top] for r in s.reasons)
    print(f"ranking (SIFT), {len(held_out)} held-out corners; the first {top} reasons: "
          + ", ".join(f"{k} {v}" for k, v in reasons.items()))
    print(f"{'accepted':>16} {'band line part px (mean)':>24} {'held-out median px':>18} {'lines vs VGG px':>15}")
    print(f"{'none':>16} {now[0]:24.3f} {now[1]:18.3f} {now[2]:15.3f}")
    print(f"{f'first {top}':>16} {first[0]:24.3f} {first[1]:18.3f} {first[2]:15.3f}")
    print(f"{f'{top} at random':>16} {np.median(drawn[:, 0]):24.3f} {np.median(drawn[:, 1]):18.3f} "
          f"{np.median(drawn[:, 2]):15.3f}   (median of 20 draws; the first {top} beat "
          f"{np.mean(drawn[:, 0] > first[0]):.0%} of them on the band, {np.mean(drawn[:, 2] > first[2]):.0%} on the "
          f"lines)")


if __name__ == "__main__":
    sys.exit(main())
