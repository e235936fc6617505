"""Benchmark of the optimal correlation (apdesk.core.optimal) against the linear one and OpenCV, in one run.

Run from the repository root::

    python bench/bench_optimal.py [--subsets 40] [--trials 200] [--repeats 200] [--merton-source DIR]

1. Merton College I (views 1-2, every corner VGG matched in both): seeded random subsets of 12, 20
   and 40 points — the demo project's basic points G0..G3 (chosen by an operator: a wide triangle,
   G3 well off its plane) plus random other corners; all other corners held out. The held-out median
   epipolar distance (both images pooled) of the solve's F (optimal, linear) and of
   ``cv2.findFundamentalMat(FM_8POINT)`` on the same points; the median over subsets of the ratio
   ours / OpenCV.
2. Synthetic scenes with known Gaussian noise σ (a convergent pair over a 10 × 8 × 5 box, as in
   bench/bench_solve.py): held-out error (rms symmetric epipolar distance of 200 noise-free points)
   of the optimal estimate vs the gold standard (reprojection-error bundle, H&Z 11.4.1) run from the
   TRUE F; σ₀ against σ; the fraction of held-out measured points inside their 95 % band.
3. Latency of the whole ``solve_stereo`` (optimal and linear) at 50 and 2,000 points, and of what the window runs
   on a click (the project's points solved with its settings, then the mis-click check of that solution), next
   to ``cv2.findFundamentalMat(FM_8POINT)`` on the same points in the same run.

Figures depend on the machine's load; the ratios are the point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from apdesk.core import correlation, optimal
from apdesk.core.stereo import solve_stereo

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_solve import opencv_fundamental, symmetric_epipolar_rms, synthetic_pair, true_fundamental  # noqa: E402


def median_epipolar(F, xl, xr) -> float:
    d_left, d_right = correlation.epipolar_distances(F, xl, xr)
    return float(np.median(np.r_[d_left, d_right]))


# ------------------------------------------------------------------ 1. Merton
def merton(source: Path, subsets: int) -> None:
    from apdesk.demo.build_demo import _merton_tables
    from apdesk.demo.resources import merton_project_path
    from apdesk.io.project_file import load_project

    project = load_project(merton_project_path())
    rows, all_l, all_r, _X, _err = _merton_tables(source)
    row_index = {f"M{r}": i for i, r in enumerate(rows)}
    basic = [next(p for p in project.points if p.role == role) for role in ("G0", "G1", "G2", "G3")]
    basic_idx = [row_index[p.id] for p in basic]
    others = np.array([i for i in range(len(rows)) if i not in basic_idx])
    print(f"1. Merton College I, views 1-2: {len(rows)} matched corners; basic points {[p.id for p in basic]} "
          f"(the demo's); {subsets} seeded subsets per size; held-out median epipolar distance, px")
    print(f"   {'N':>3} {'optimal':>8} {'linear':>8} {'cv2 8pt':>8} {'opt/cv2 (median ratio)':>24} "
          f"{'lin/cv2':>8} {'opt better':>10}")
    for n in (12, 20, 40):
        rng = np.random.default_rng(n)
        opt, lin, cv, ratio, ratio_lin = [], [], [], [], []
        for _ in range(subsets):
            pick = np.r_[basic_idx, rng.choice(others, n - 4, replace=False)].astype(int)
            held = np.ones(len(rows), bool)
            held[pick] = False
            xl, xr = all_l[pick], all_r[pick]
            ids = [f"p{i}" for i in range(n)]
            roles = ["G0", "G1", "G2", "G3"] + [None] * (n - 4)
            sol_o = solve_stereo(ids, roles, xl, xr, estimator="optimal")
            sol_l = solve_stereo(ids, roles, xl, xr, estimator="linear")
            F_o = sol_o.F if sol_o.F is not None else optimal.refine_fundamental(xl, xr).F
            F_l = sol_l.F if sol_l.F is not None else correlation.fundamental_from_pixels(xl, xr)
            F_cv = opencv_fundamental(xl, xr)
            o, l_, c = (median_epipolar(F, all_l[held], all_r[held]) for F in (F_o, F_l, F_cv))
            opt.append(o), lin.append(l_), cv.append(c), ratio.append(o / c), ratio_lin.append(l_ / c)
        print(f"   {n:>3} {np.median(opt):8.4f} {np.median(lin):8.4f} {np.median(cv):8.4f} "
              f"{np.median(ratio):24.3f} {np.median(ratio_lin):8.3f} "
              f"{int(np.sum(np.array(ratio) < np.array(ratio_lin))):>5}/{subsets}")


# ------------------------------------------------------------------ 2. synthetic
def synthetic(trials: int) -> None:
    print(f"2. synthetic scenes, {trials} seeded trials per row; held-out: 200 noise-free points (error) and 200 "
          f"measured points (band)")
    print(f"   {'σ px':>5} {'N':>3} {'opt/gold(true F)':>17} {'lin/gold':>9} {'σ₀/σ (rms)':>11} "
          f"{'σ₀/σ p5..p95':>14} {'in 95% band':>12}")
    for sigma in (0.3, 0.5, 1.0):
        for n in (12, 20, 40):
            rng = np.random.default_rng(int(100 * sigma) + n)
            r_opt, r_lin, s0, inside, total = [], [], [], 0, 0
            for _ in range(trials):
                ids, roles, xl0, xr0, Pl, Pr, _X = synthetic_pair(rng, n + 400)
                xl = xl0 + rng.normal(0, sigma, xl0.shape)
                xr = xr0 + rng.normal(0, sigma, xr0.shape)
                fit = slice(0, n)
                est = optimal.refine_fundamental(xl[fit], xr[fit])
                gold = optimal.gold_standard_fundamental(xl[fit], xr[fit], F0=true_fundamental(Pl, Pr))
                if not (est and gold):
                    continue
                F_lin = correlation.fundamental_from_pixels(xl[fit], xr[fit])
                held_true = slice(n, n + 200)
                e_gold = symmetric_epipolar_rms(gold.F, xl0[held_true], xr0[held_true])
                r_opt.append(symmetric_epipolar_rms(est.F, xl0[held_true], xr0[held_true]) / e_gold)
                r_lin.append(symmetric_epipolar_rms(F_lin, xl0[held_true], xr0[held_true]) / e_gold)
                s0.append(est.sigma0_px / sigma)
                quantile = optimal.band_quantile(est.dof)
                for i in range(n + 200, n + 400):
                    sd = optimal.epipolar_distance_sigma(est.F, est.covariance, est.sigma0_px, xl[i], "left",
                                                         xr[i:i + 1])[0]
                    line = est.F.T @ np.append(xl[i], 1.0)
                    d = abs(line @ np.append(xr[i], 1.0)) / np.hypot(line[0], line[1])
                    inside += int(d <= quantile * sd)
                    total += 1
            s0 = np.array(s0)
            print(f"   {sigma:5.1f} {n:>3} {np.median(r_opt):17.3f} {np.median(r_lin):9.3f} "
                  f"{np.sqrt(np.mean(s0 ** 2)):11.3f} {np.percentile(s0, 5):6.2f}..{np.percentile(s0, 95):<6.2f} "
                  f"{inside / max(total, 1):12.3f}")


# ------------------------------------------------------------------ 3. latency
def _median_ms(fn, repeats: int, clock=time.perf_counter) -> float:
    fn()
    times = np.empty(repeats)
    for i in range(repeats):
        t = clock()
        fn()
        times[i] = clock() - t
    return float(np.median(times) * 1e3)


def latency(repeats: int) -> None:
    from apdesk.project.diagnostics import misclick_check_of_points
    from apdesk.project.model import Point
    from apdesk.project.solve import solve_with_settings

    print("3. latency, median ms (noisy synthetic pairs, 0.5 px); 'window': what a click costs — the project's")
    print("   points solved with its settings (solve_with_settings) and the mis-click check of that solution")
    print("   'CPU': the process's CPU time of the optimal solve (what the load does not inflate; no BLAS threads")
    print("   are woken, tests/test_core_blocks.py)")
    print(f"   {'N':>5} {'solve optimal':>14} {'CPU':>7} {'solve linear':>13} {'window opt.':>12} {'window lin.':>12} "
          f"{'refine alone':>13} {'cv2 FM_8POINT':>14} {'optimal/cv2':>12}")
    rng = np.random.default_rng(3)
    for n in (50, 2000):
        ids, roles, xl, xr, *_ = synthetic_pair(rng, n)
        xl = xl + rng.normal(0, 0.5, xl.shape)
        xr = xr + rng.normal(0, 0.5, xr.shape)
        assert solve_stereo(ids, roles, xl, xr)
        points = [Point(id=i, role=r, left=tuple(a), right=tuple(b))
                  for i, r, a, b in zip(ids, roles, xl.tolist(), xr.tolist())]

        def window(estimator: str) -> None:
            misclick_check_of_points(points, solve_with_settings(points, {"estimator": estimator}))

        reps = repeats if n <= 100 else max(repeats // 4, 10)
        t_opt = _median_ms(lambda: solve_stereo(ids, roles, xl, xr, estimator="optimal"), reps)
        t_cpu = _median_ms(lambda: solve_stereo(ids, roles, xl, xr, estimator="optimal"), reps, time.process_time)
        t_lin = _median_ms(lambda: solve_stereo(ids, roles, xl, xr, estimator="linear"), reps)
        t_win = _median_ms(lambda: window("optimal"), reps)
        t_win_lin = _median_ms(lambda: window("linear"), reps)
        t_ref = _median_ms(lambda: optimal.refine_fundamental(xl, xr), reps)
        t_cv = _median_ms(lambda: cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT), reps)
        print(f"   {n:>5} {t_opt:14.3f} {t_cpu:7.3f} {t_lin:13.3f} {t_win:12.3f} {t_win_lin:12.3f} {t_ref:13.3f} {t_cv:14.3f} "
              f"{t_opt / t_cv:12.1f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subsets", type=int, default=40)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--merton-source", type=Path, default=Path("/work/shared/data/merton1"))
    parser.add_argument("--only", choices=("merton", "synthetic", "latency"), default=None)
    args = parser.parse_args(argv)
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}, python {sys.version.split()[0]}")
    if args.only in (None, "merton"):
        if (args.merton_source / "2D").is_dir():
            merton(args.merton_source, args.subsets)
        else:
            print("1. Merton: source data not found, skipped")
    if args.only in (None, "synthetic"):
        synthetic(args.trials)
    if args.only in (None, "latency"):
        latency(args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
