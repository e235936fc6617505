"""Benchmark: 8-parameter approximation + collinearity resection vs OpenCV solvePnP.

Simulated frame cameras (f = 152 mm, 230 mm format, 1500 m above ground, seeded), image
noise sigma = 10 µm unless --noise-um. For each tilt bin and scene (planar: all control on
Z = 250 m; terrain: half the points off the plane by up to +-300 m) the script reports, per
method, the median angle error (arcsec, the rotation angle of M_est M_true^T), the median
horizontal / vertical error of the projection centre (m), "opt %" = how often the method
reached the least-squares optimum (the collinearity LM started at the truth; within 0.02
arcsec and 1 mm) and the mean time per call (µs), with the ratio to cv:ITERATIVE.

Methods
  ours:approx   the corrected 8-parameter inversion alone (plane points only)
  ours:full     approx + Levenberg-Marquardt collinearity resection on all points
  cv:ITERATIVE  cv2.solvePnP(SOLVEPNP_ITERATIVE) without a guess (its own DLT / homography start)
  cv:IPPE       cv2.solvePnP(SOLVEPNP_IPPE), planar scenes only

Run:  /work/venv/bin/python bench/bench_resection.py [--trials 200] [--noise-um 10]
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from apdesk.core.eight_parameter import approximate_orientation
from apdesk.core.resection import resect, simulate_photograph

F = 152.0
FLIP = np.diag([1.0, -1.0, -1.0])  # image space (y up, z back) <-> OpenCV camera (y down, z forward)
K = np.array([[F, 0, 0], [0, F, 0], [0, 0, 1.0]])


def angle_error_arcsec(M_est: np.ndarray, M_true: np.ndarray) -> float:
    c = (np.trace(M_est @ M_true.T) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c)))) * 3600.0


def run_ours(sim, plane):
    t0 = time.perf_counter()
    _, ap = approximate_orientation(sim["image"][plane], sim["object"][plane], F)
    t1 = time.perf_counter()
    res = resect(sim["image"], sim["object"], F, ap.parameters) if ap else None
    t2 = time.perf_counter()
    approx = (ap.M, ap.parameters[3:]) if ap else None
    full = (res.M, res.parameters[3:]) if res else None
    return approx, (t1 - t0), full, (t2 - t0)


def run_cv(sim, flag):
    """solvePnP on object points shifted to their centroid (OpenCV does not normalise; the
    shift is undone afterwards and is included in the time)."""
    t0 = time.perf_counter()
    pts = np.ascontiguousarray(sim["image"] * [1.0, -1.0])
    centroid = sim["object"].mean(axis=0)
    obj = np.ascontiguousarray(sim["object"] - centroid)
    ok, rvec, tvec = cv2.solvePnP(obj, pts, K, None, flags=flag)
    R = cv2.Rodrigues(rvec)[0] if ok else None
    dt = time.perf_counter() - t0
    if not ok:
        return None, dt
    return (FLIP @ R, (-R.T @ tvec).ravel() + centroid), dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--noise-um", type=float, default=10.0)
    parser.add_argument("--points", type=int, default=12)
    args = parser.parse_args()
    rng = np.random.default_rng(20261212)
    bins = [(0.0, 5.0), (5.0, 30.0), (30.0, 60.0)]
    print(f"f = {F} mm, 230 mm format, H = 1500 m, {args.points} points, noise {args.noise_um} µm, "
          f"{args.trials} trials per row; cv2 {cv2.__version__}")
    cols = ("scene", "tilt", "method", "arcsec", "dXY m", "dZ m", "opt %", "us/call", "x cv:ITER")
    header = "{:8} {:>9} {:13} {:>9} {:>8} {:>8} {:>7} {:>9} {:>9}".format(*cols)
    print(header)
    for scene in ("planar", "terrain"):
        for lo, hi in bins:
            stats: dict[str, dict[str, list]] = {}

            def add(name, est, dt, sim, best):
                s = stats.setdefault(name, {"ang": [], "xy": [], "z": [], "t": [], "opt": 0})
                s["t"].append(dt)
                if est is None:
                    return
                M, L = est
                if angle_error_arcsec(M, best.M) < 0.02 and np.abs(L - best.parameters[3:]).max() < 1e-3:
                    s["opt"] += 1
                s["ang"].append(angle_error_arcsec(M, sim["M"]))
                s["xy"].append(float(np.hypot(*(L[:2] - sim["truth"][3:5]))))
                s["z"].append(abs(float(L[2] - sim["truth"][5])))

            for _ in range(args.trials):
                tilt = math.radians(rng.uniform(lo, hi))
                sim = simulate_photograph(
                    rng, tilt, rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi), n_points=args.points,
                    relief=300.0 if scene == "terrain" else 0.0, n_on_plane=args.points // 2,
                    noise_mm=args.noise_um / 1000.0,
                )
                plane = np.abs(sim["object"][:, 2] - sim["object"][0, 2]) < 1e-9
                best = resect(sim["image"], sim["object"], F, sim["truth"])
                approx, t_a, full, t_f = run_ours(sim, plane)
                add("ours:approx", approx, t_a, sim, best)
                add("ours:full", full, t_f, sim, best)
                est, dt = run_cv(sim, cv2.SOLVEPNP_ITERATIVE)
                add("cv:ITERATIVE", est, dt, sim, best)
                if scene == "planar":
                    est, dt = run_cv(sim, cv2.SOLVEPNP_IPPE)
                    add("cv:IPPE", est, dt, sim, best)
            t_ref = np.mean(stats["cv:ITERATIVE"]["t"])
            for name, s in stats.items():
                n = args.trials
                conv = 100.0 * s["opt"] / n
                med = lambda v: float(np.median(v)) if v else float("nan")  # noqa: E731
                t_us = 1e6 * float(np.mean(s["t"]))
                print(f"{scene:8} {f'{lo:.0f}-{hi:.0f}°':>9} {name:13} {med(s['ang']):9.2f} {med(s['xy']):8.3f} "
                      f"{med(s['z']):8.3f} {conv:7.1f} {t_us:9.1f} {np.mean(s['t']) / t_ref:9.2f}")


if __name__ == "__main__":
    main()
