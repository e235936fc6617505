"""Benchmark: fundamental_from_pixels vs cv2.findFundamentalMat(FM_8POINT), same run.

Latency (median and p99 over repeated calls) for 8 / 50 / 500 points, and accuracy on
seeded noisy synthetic pairs (0.5 px Gaussian noise): RMS symmetric epipolar distance of
the NOISE-FREE points to the estimated F, in pixels. Also the latency of the whole core
chain on 50 points (F → Z → epipoles → axis point → relative orientation → intersection).

Run:  /work/venv/bin/python bench/bench_solve_core.py [--repeats N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from apdesk.core import affine, correlation, epipoles, relative_orientation as rel  # noqa: E402
from test_core_correlation import make_scene  # noqa: E402  (the seeded synthetic pair of the tests)


def _timings(fn, repeats: int) -> tuple[float, float]:
    fn()  # warm-up
    t = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        fn()
        t[k] = time.perf_counter() - t0
    return float(np.median(t)) * 1e6, float(np.percentile(t, 99)) * 1e6


def _rms(F, xl, xr) -> float:
    dl, dr = correlation.epipolar_distances(F, xl, xr)
    return float(np.sqrt(np.mean(np.r_[dl, dr] ** 2)))


def _chain(xl, xr):
    F = correlation.fundamental_from_pixels(xl, xr)
    A_l, A_r = affine.image_affine_transform(*xl[:3]), affine.image_affine_transform(*xr[:3])
    ul = affine.image_affine_from_pixels(xl, *xl[:3])
    ur = affine.image_affine_from_pixels(xr, *xr[:3])
    Z = correlation.correlation_from_fundamental(F, A_l, A_r)
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    y_A = rel.choose_axis_point(w_l, w_r, ul[3], ur[3], ul, ur)
    ro = rel.relative_orientation(w_l, w_r, ul[3], ur[3], y_A)
    return rel.intersect(ro, ul, ur)


def main() -> int:
    import cv2

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--trials", type=int, default=200)
    args = parser.parse_args()
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}")
    print("latency [us]            apdesk median / p99      OpenCV median / p99     ratio (median)")
    rng = np.random.default_rng(1996)
    for n in (8, 50, 500):
        scene = make_scene(rng, n_points=n)
        xl = scene["xl"] + rng.normal(0, 0.5, scene["xl"].shape)
        xr = scene["xr"] + rng.normal(0, 0.5, scene["xr"].shape)
        ours = _timings(lambda: correlation.fundamental_from_pixels(xl, xr), args.repeats)
        theirs = _timings(lambda: cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT), args.repeats)
        print(f"  N = {n:4d}              {ours[0]:8.1f} / {ours[1]:8.1f}     {theirs[0]:8.1f} / {theirs[1]:8.1f}"
              f"      {ours[0] / theirs[0]:5.2f}")
    scene = make_scene(rng, n_points=50)
    chain = _timings(lambda: _chain(scene["xl"], scene["xr"]), max(20, args.repeats // 5))
    print(f"core chain, 50 points: median {chain[0]:.0f} us, p99 {chain[1]:.0f} us")

    print(f"accuracy: RMS symmetric epipolar distance of the noise-free points [px], 0.5 px noise, "
          f"{args.trials} seeded pairs per N")
    for n in (8, 12, 50, 500):
        ours, theirs = [], []
        for _ in range(args.trials):
            scene = make_scene(rng, n_points=n)
            xl = scene["xl"] + rng.normal(0, 0.5, scene["xl"].shape)
            xr = scene["xr"] + rng.normal(0, 0.5, scene["xr"].shape)
            F_cv, _ = cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT)
            if F_cv is None or F_cv.shape != (3, 3):
                continue
            ours.append(_rms(correlation.fundamental_from_pixels(xl, xr), scene["xl"], scene["xr"]))
            theirs.append(_rms(F_cv.T, scene["xl"], scene["xr"]))  # OpenCV's F is our transpose
        ours_a, theirs_a = np.array(ours), np.array(theirs)
        print(f"  N = {n:4d}: apdesk mean {ours_a.mean():.4f} median {np.median(ours_a):.4f} | "
              f"OpenCV mean {theirs_a.mean():.4f} median {np.median(theirs_a):.4f} | "
              f"ratio of means {ours_a.mean() / theirs_a.mean():.4f} | apdesk better in "
              f"{np.mean(ours_a <= theirs_a) * 100:.0f} % of {len(ours_a)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
