"""Calibration of the covariance of the linear estimate (apdesk.report.estimates.linear_fundamental_covariance).

Run from the repository root::

    python bench/bench_linear_covariance.py [--scenes 24] [--sizes 12 16 20 30]

For seeded synthetic scenes (tests/test_optimal.py's terrain pair, 20 m relief, noise 0.3 / 0.6 / 1.0 px in turn, the
basic points as an operator picks them), each with 60 held-out measured pairs: the share of held-out points inside
the 95 % band (Student's t on n − 7) and the median of |d| / σ over its expectation ``t_0.75(n − 7)`` (1 when the
propagated σ is the spread), for the linear estimate with its first-order covariance and, beside it, the optimal
estimate with the solve's (H&Z Result 5.10); and the σ₀ of each over the true noise. Then the Merton demo: the
linear estimate's epipole σ from its covariance against the spread of linear re-solves of its points moved onto its
F and re-noised with its σ₀.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from apdesk.core import correlation, optimal
from apdesk.demo.resources import merton_project_path
from apdesk.io.project_file import load_project
from apdesk.project.solve import solve_project
from apdesk.report.estimates import linear_fundamental_covariance, used_coordinates

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_optimal import basic_points_first, noisy, scene  # noqa: E402

HELD_OUT = 60
NOISE = (0.3, 0.6, 1.0)


def _held_out(F, C, sigma0, dof, held_left, held_right) -> tuple[list[bool], list[float]]:
    inside, z = [], []
    for a, b in zip(held_left, held_right):
        sd = optimal.epipolar_distance_sigma(F, C, sigma0, a, "left", b[None])[0]
        line = F.T @ np.append(a, 1.0)
        d = abs(line @ np.append(b, 1.0)) / math.hypot(line[0], line[1])
        inside.append(d <= stats.t.ppf(0.975, dof) * sd)
        z.append(d / sd / stats.t.ppf(0.75, dof))
    return inside, z


def calibration(sizes, scenes: int) -> None:
    print(f"{'points':>6}  {'linear inside':>13}  {'median z':>8}  {'sigma0/sigma':>12}   "
          f"{'optimal inside':>14}  {'median z':>8}  {'sigma0/sigma':>12}")
    for n in sizes:
        rng = np.random.default_rng(2026)
        rows = {"linear": ([], [], []), "optimal": ([], [], [])}
        for s in range(scenes):
            sigma = NOISE[s % len(NOISE)]
            xl, xr, _ = scene(rng, n + HELD_OUT, relief=20.0)
            xl, xr = basic_points_first(xl, xr)
            nl, nr = noisy(rng, xl, sigma), noisy(rng, xr, sigma)
            F = correlation.fundamental_from_pixels(nl[:n], nr[:n])
            assessed = optimal.assess_fundamental(nl[:n], nr[:n], F)
            C = linear_fundamental_covariance(nl[:n], nr[:n], F, assessed.sigma0_px)
            best = optimal.refine_fundamental(nl[:n], nr[:n])
            for name, FF, CC, s0 in (("linear", F, C, assessed.sigma0_px),
                                     ("optimal", best.F, best.covariance, best.sigma0_px)):
                inside, z = _held_out(FF, CC, s0, n - 7, nl[n:], nr[n:])
                rows[name][0].extend(inside)
                rows[name][1].extend(z)
                rows[name][2].append(s0 / sigma)
        cells = []
        for name in ("linear", "optimal"):
            inside, z, ratio = rows[name]
            cells.append(f"{100 * np.mean(inside):12.1f} %  {np.median(z):8.3f}  {np.median(ratio):12.3f}")
        print(f"{n:>6}  " + "   ".join(cells))


def merton_epipoles(draws: int = 500) -> None:
    project = load_project(merton_project_path())
    sol = solve_project(project, estimator="linear")
    xl, xr = used_coordinates(sol, project.points)
    C = linear_fundamental_covariance(xl, xr, sol.F, sol.estimate.sigma0_px)
    on_left, on_right = correlation.basic_points_on_correlation(sol.F, xl, xr)
    rng = np.random.default_rng(0)
    s0 = sol.estimate.sigma0_px
    for side, column in (("left", 0), ("right", 1)):
        (x, y), cov = optimal.epipole_covariance(sol.F, C, side)
        found = []
        for _ in range(draws):
            F = correlation.fundamental_from_pixels(on_left + rng.normal(0, s0, xl.shape),
                                                    on_right + rng.normal(0, s0, xr.shape))
            U, _, Vt = np.linalg.svd(F)
            e = U[:, 2] if side == "left" else Vt[2]
            found.append(e[:2] / e[2])
        spread = np.std(found, axis=0)
        print(f"Merton linear, {side} epipole ({x:.1f}, {y:.1f}) px: sigma from the covariance "
              f"({math.sqrt(cov[0, 0]):.2f}, {math.sqrt(cov[1, 1]):.2f}) px, Monte Carlo spread of {draws} re-solves "
              f"({spread[0]:.2f}, {spread[1]:.2f}) px")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=24)
    parser.add_argument("--sizes", type=int, nargs="+", default=[12, 16, 20, 30])
    args = parser.parse_args()
    calibration(args.sizes, args.scenes)
    merton_epipoles()


if __name__ == "__main__":
    main()
