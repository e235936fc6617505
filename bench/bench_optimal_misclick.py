"""Cost of the mis-click check (apdesk.core.misclick.flag_large_residuals) with thousands of points.

Run from the repository root::

    python bench/bench_optimal_misclick.py [--sizes 2000 5000 20000] [--repeats 5] [--baseline FILE]
    python bench/bench_optimal_misclick.py --false-alarm [--trials 2000] [--sigma 0.5] [--floor 0]

``--baseline FILE``: also time an earlier ``apdesk/core/misclick.py`` (e.g.
``git show 8bc4f9b:apdesk/core/misclick.py > /tmp/misclick_before.py``) on the sizes up to 5,000.
Each row also gives ``cv2.findFundamentalMat(FM_8POINT)`` on the same points, as the machine's yardstick.

A seeded synthetic convergent pair (bench/bench_solve.py's scene, noise 0.3 px), clean and with 1 % mis-clicks of U(4, 10) px on
random points of the right image; the median wall time of one check with the linear and with the
optimal fit (``optimal``: from the linear solution; ``window``: after the solve, as the window and ``apdesk solve``
run it, reusing the solve's optimal estimate — the check's own cost; ``win lin.``: the same after a project's linear
solve, reusing its linear F when nothing is set aside), the number of points flagged, and how many of the planted mis-clicks that are at least
3 px off their epipolar line were found.

``--false-alarm``: the family-wise false-alarm rate instead — seeded clean scenes (true projections plus Gaussian
noise σ, no mis-click) of 12, 50, 200 and 2,000 points, solved as the window solves them (the optimal estimate, the
check reusing it); the fraction of scenes in which the check flags any point, against its nominal
``FALSE_ALARM_PROBABILITY`` with the binomial standard error. ``--floor`` sets the check's pixel floor (default 0:
the statistics alone; the window's 1 px only removes flags).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from apdesk.core.correlation import epipolar_distances, fundamental_from_pixels
from apdesk.core import optimal
from apdesk.core.misclick import FALSE_ALARM_PROBABILITY, flag_large_residuals

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_solve import synthetic_pair  # noqa: E402


def synthetic(rng, n, sigma=0.3):
    """A convergent pair of ``n`` points (bench/bench_solve.py's scene) with Gaussian noise ``sigma`` px."""
    _ids, _roles, xl, xr, *_ = synthetic_pair(rng, n)
    return xl + rng.normal(0, sigma, xl.shape), xr + rng.normal(0, sigma, xr.shape)


def false_alarm_rates(sizes, trials: int, sigma: float, floor_px: float, seed: int = 1000) -> None:
    """The fraction of clean seeded scenes in which the check flags any point, per number of points."""
    alpha = FALSE_ALARM_PROBABILITY
    print(f"family-wise false-alarm rate, clean scenes, noise {sigma} px, floor {floor_px} px, nominal {alpha:g}")
    print(f"{'N':>6} {'trials':>7} {'alarms':>7} {'rate':>8} {'nominal ± 1 se':>16} {'ms/check':>9}")
    for n in sizes:
        rng = np.random.default_rng(seed + n)
        count = trials
        alarms, elapsed = 0, 0.0
        for _ in range(count):
            xl, xr = synthetic(rng, n, sigma)
            est = optimal.refine_fundamental(xl, xr)
            t = time.perf_counter()
            flags = flag_large_residuals(xl, xr, estimator="optimal", start=est.F, fit=est, floor_px=floor_px)
            elapsed += time.perf_counter() - t
            alarms += bool(flags.mask.any())
        se = np.sqrt(alpha * (1 - alpha) / count)
        print(f"{n:>6} {count:>7} {alarms:>7} {alarms / count:8.4f} {alpha:>8.4f} ± {se:.4f} "
              f"{1e3 * elapsed / count:9.2f}", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=None)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline", type=Path, default=None)
    parser.add_argument("--false-alarm", action="store_true", help="the family-wise false-alarm rate instead")
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--sigma", type=float, default=0.5)
    parser.add_argument("--floor", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=1000, help="seed of the clean scenes (plus N)")
    args = parser.parse_args(argv)
    if args.false_alarm:
        false_alarm_rates(args.sizes or [12, 50, 200, 2000], args.trials, args.sigma, args.floor, args.seed)
        return 0
    args.sizes = args.sizes or [2000, 5000, 20000]
    def after_solve(xl, xr):  # the window's order: the solve's optimal estimate first, the check reuses it
        est = optimal.refine_fundamental(xl, xr)
        t, c = time.perf_counter(), time.process_time()
        flags = flag_large_residuals(xl, xr, estimator="optimal", start=est.F, fit=est)
        return flags, time.perf_counter() - t, time.process_time() - c

    def after_linear_solve(xl, xr):  # a project set to the linear estimator: the solve's assessed linear F first
        est = optimal.assess_fundamental(xl, xr, fundamental_from_pixels(xl, xr))
        t, c = time.perf_counter(), time.process_time()
        flags = flag_large_residuals(xl, xr, estimator="linear", fit=est)
        return flags, time.perf_counter() - t, time.process_time() - c

    rules = {"linear": lambda xl, xr: flag_large_residuals(xl, xr, estimator="linear"),
             "optimal": lambda xl, xr: flag_large_residuals(xl, xr, estimator="optimal"),
             "window": after_solve, "win lin.": after_linear_solve}
    if args.baseline is not None:
        spec = importlib.util.spec_from_file_location("misclick_before", args.baseline)
        before = importlib.util.module_from_spec(spec)
        sys.modules["misclick_before"] = before
        spec.loader.exec_module(before)
        rules["before"] = before.flag_large_residuals
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}")
    print("CPU ms: the process's CPU time of the same calls (median; the machine's load inflates the wall time)")
    print(f"{'N':>6} {'mis-clicks':>10} {'rule':>8} {'median ms':>10} {'CPU ms':>7} {'flagged':>8} {'found':>10} "
          f"{'cv2 8pt ms':>10}")
    for n in args.sizes:
        for fraction in (0.0, 0.01):
            rng = np.random.default_rng(n)
            xl, xr = synthetic(rng, n)
            k = int(fraction * n)
            bad = rng.choice(n, k, replace=False)
            angle = rng.uniform(0, 2 * np.pi, k)
            xr[bad] += rng.uniform(4, 10, k)[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
            clean = np.ones(n, bool)
            clean[bad] = False
            d_left, d_right = epipolar_distances(fundamental_from_pixels(xl[clean], xr[clean]), xl, xr)
            visible = bad[np.maximum(d_left, d_right)[bad] >= 3.0]
            for name, rule in rules.items():
                if name == "before" and n > 5000:
                    continue
                times, cpu_times, cv_times = [], [], []
                for _ in range(args.repeats if name != "before" else 1):
                    t, c = time.perf_counter(), time.process_time()
                    flags = rule(xl, xr)
                    elapsed, cpu = time.perf_counter() - t, time.process_time() - c
                    if isinstance(flags, tuple):  # the check alone, timed by the rule
                        flags, elapsed, cpu = flags
                    times.append(elapsed)
                    cpu_times.append(cpu)
                    t = time.perf_counter()
                    cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT)
                    cv_times.append(time.perf_counter() - t)
                found = int(flags.mask[visible].sum())
                print(f"{n:>6} {k:>10} {name:>8} {1e3 * np.median(times):10.1f} {1e3 * np.median(cpu_times):7.1f} "
                      f"{int(flags.mask.sum()):>8} "
                      f"{found:>4}/{len(visible):<5} {1e3 * np.median(cv_times):10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
