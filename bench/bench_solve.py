"""Benchmark of the stereo solve: latency and accuracy, side by side with OpenCV.

Run::

    python bench/bench_solve.py [--repeats 300] [--trials 200] [--profile]

1. Latency (median, p99) of the whole ``solve_stereo`` (validation, F, Z, epipoles,
   residuals, diagnosis, relative orientation, model, normal case) and of the F estimate
   alone (``fundamental_from_pixels``), for 8, 50 and 500 points, next to
   ``cv2.findFundamentalMat(FM_8POINT)`` on the same points in the same run (ratio).
2. Accuracy on noisy synthetic pairs (0.5 px Gaussian noise on 50 points, seeded): the rms
   symmetric epipolar distance of 200 noise-free held-out points under each estimated F, and
   the error of Z (basic-point affine system, z10 = 1) against the true Z, for ours and OpenCV's.
3. The Merton College I pair: F from the demo's 44 points, rms symmetric epipolar distance of
   held-out points: the 6 check points and every other corner VGG matched in both views.

With ``--profile`` only a per-stage breakdown of one 50-point solve is printed (each stage's
function timed alone on the solve's own intermediate results, best of 5 runs; the stages
overlap the pipeline only approximately, the sum is not exactly the total).

Figures depend on the machine's load; the ratios are the point.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from apdesk.core.affine import image_affine_transform
from apdesk.core.correlation import correlation_from_fundamental, fundamental_from_pixels
from apdesk.core.stereo import solve_stereo

NOISE_PX = 0.5


# ------------------------------------------------------------------ scenes
def _look_at(centre, target):
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.array([x, np.cross(z, x), z])


def _camera(centre, target, f):
    K = np.array([[f, 0.0, 512.0], [0.0, f, 384.0], [0.0, 0.0, 1.0]])
    R = _look_at(centre, target)
    return K @ np.column_stack([R, -R @ centre])


def _project(P, X):
    h = np.column_stack([X, np.ones(len(X))]) @ P.T
    return h[:, :2] / h[:, 2:]


def synthetic_pair(rng, n):
    """Basic points G0..G3 + n-4 tie points in a 10 x 8 x 5 box, a convergent pair; (ids, roles, xl, xr, Pl, Pr, X)."""
    basic = np.array([[-4.0, -3.0, 0.0], [4.0, -3.5, 0.5], [-3.5, 3.0, 0.3], [0.5, 0.0, 4.0]])
    X = np.vstack([basic, rng.uniform([-5, -4, -1], [5, 4, 4], (max(n, 4) - 4, 3))])[:n]
    cl = np.array([-6.0, -14.0, 9.0]) + rng.normal(0, 0.5, 3)
    cr = np.array([5.0, -15.0, 8.0]) + rng.normal(0, 0.5, 3)
    Pl = _camera(cl, rng.normal(0, 0.5, 3), 900.0)
    Pr = _camera(cr, rng.normal(0, 0.5, 3), 1000.0)
    ids = [f"p{i}" for i in range(n)]
    roles = ["G0", "G1", "G2", "G3"] + [None] * (n - 4)
    return ids, roles, _project(Pl, X), _project(Pr, X), Pl, Pr, X


def true_fundamental(Pl, Pr):
    """Our convention ``[xl,1] F [xr,1]ᵀ = 0`` from the cameras: F = ([e_r]x Pr Pl⁺)ᵀ."""
    cl = np.linalg.svd(Pl)[2][-1]
    e_r = Pr @ cl
    ex = np.array([[0, -e_r[2], e_r[1]], [e_r[2], 0, -e_r[0]], [-e_r[1], e_r[0], 0]])
    F_cv = ex @ Pr @ np.linalg.pinv(Pl)
    F = F_cv.T
    return F / np.linalg.norm(F)


def symmetric_epipolar_rms(F, xl, xr):
    """rms over points of sqrt((d_left² + d_right²)/2), pixels."""
    hl = np.column_stack([xl, np.ones(len(xl))])
    hr = np.column_stack([xr, np.ones(len(xr))])
    lines_left = hr @ F.T  # in the left image
    lines_right = hl @ F  # in the right image
    alg = np.sum(hl * lines_left, axis=1)
    dl = alg / np.hypot(lines_left[:, 0], lines_left[:, 1])
    dr = alg / np.hypot(lines_right[:, 0], lines_right[:, 1])
    return float(np.sqrt(np.mean((dl ** 2 + dr ** 2) / 2)))


def opencv_fundamental(xl, xr):
    """OpenCV's normalised 8-point (least squares over all points), in our convention."""
    F_cv, _ = cv2.findFundamentalMat(xl.astype(np.float64), xr.astype(np.float64), cv2.FM_8POINT)
    F = F_cv.T
    return F / np.linalg.norm(F)


# ------------------------------------------------------------------ 1. latency
def _timings(fn, repeats):
    fn()  # warm up
    out = np.empty(repeats)
    for i in range(repeats):
        t = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t
    return out * 1e3


def latency(repeats):
    rng = np.random.default_rng(1)
    print("1. latency (ms), noisy synthetic pairs, median / p99; ratio = ours / OpenCV median")
    print(f"   {'N':>4} {'solve_stereo':>18} {'F only':>18} {'cv2 FM_8POINT':>18} {'solve/cv2':>10} {'F/cv2':>7}")
    rows = {}
    for n in (8, 50, 200, 500):
        ids, roles, xl, xr, *_ = synthetic_pair(rng, n)
        xl = xl + rng.normal(0, NOISE_PX, xl.shape)
        xr = xr + rng.normal(0, NOISE_PX, xr.shape)
        sol = solve_stereo(ids, roles, xl, xr)
        assert sol, sol.error_message
        t_solve = _timings(lambda: solve_stereo(ids, roles, xl, xr), repeats)
        t_f = _timings(lambda: fundamental_from_pixels(xl, xr), repeats)
        t_cv = _timings(lambda: cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT), repeats)
        med = [float(np.median(t)) for t in (t_solve, t_f, t_cv)]
        p99 = [float(np.percentile(t, 99)) for t in (t_solve, t_f, t_cv)]
        cells = [f"{m:7.3f} / {p:7.3f}" for m, p in zip(med, p99)]
        print(f"   {n:>4} {cells[0]:>18} {cells[1]:>18} {cells[2]:>18} {med[0] / med[2]:>10.1f} "
              f"{med[1] / med[2]:>7.2f}")
        rows[n] = med
    return rows


def stage_profile(n: int = 50, number: int = 500) -> None:
    """Per-stage time (µs, best of 5) of one noisy ``n``-point solve, next to the whole solve and OpenCV."""
    import timeit

    from apdesk.core import critical, epipoles, normal_case, stereo
    from apdesk.core import correlation as corr
    from apdesk.core import relative_orientation as rel

    rng = np.random.default_rng(1)
    ids, roles, xl, xr, *_ = synthetic_pair(rng, n)
    xl = xl + rng.normal(0, NOISE_PX, xl.shape)
    xr = xr + rng.normal(0, NOISE_PX, xr.shape)
    sol = solve_stereo(ids, roles, xl, xr)
    assert sol, sol.error_message
    ul, ur = sol.u_left, sol.u_right
    basic = (0, 1, 2, 3)
    ro = sol.relative_orientation
    stages = [
        ("whole solve_stereo", lambda: solve_stereo(ids, roles, xl, xr)),
        ("cv2 FM_8POINT", lambda: cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT)),
        ("input arrays (_as_xy x2)", lambda: (stereo._as_xy(xl, n, "left", ids), stereo._as_xy(xr, n, "right", ids))),
        ("affine coordinates x2", lambda: (stereo._affine_coordinates(xl, sol.A_v_left),
                                           stereo._affine_coordinates(xr, sol.A_v_right))),
        ("diagnosis (fast)", lambda: stereo._diagnose(ul, ur, basic, False)),
        ("  conditioning figure", lambda: critical.conditioning_figure(ul, ur)),
        ("F (checked pixels)", lambda: corr.fundamental_from_checked_pixels(xl, xr)),
        ("Z from F", lambda: corr.correlation_from_fundamental(sol.F, sol.A_v_left, sol.A_v_right)),
        ("G3-plane test", lambda: critical.g3_in_basic_plane(sol.Z, ul[3], ur[3])),
        ("epipoles (2 SVD)", lambda: epipoles.epipoles_from_correlation(sol.Z)),
        ("residuals", lambda: corr.epipolar_distances_checked(sol.F, xl, xr)),
        ("y_A + orientation + model", lambda: rel.choose_orientation(sol.epipole_left, sol.epipole_right, ul[3],
                                                                    ur[3], u_left=ul, u_right=ur)),
        ("  one intersection", lambda: rel.intersect(ro, ul, ur)),
        ("centre checks", lambda: critical.centre_issues(ro.centre_left, ro.centre_right)),
        ("normal case 3.3", lambda: normal_case.normal_case_direct(sol.Z)),
    ]
    print(f"per-stage profile, {n} noisy points (µs, best of 5 x {number})")
    for name, fn in stages:
        fn()
        best = min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6
        print(f"   {name:28s} {best:8.1f}")


# ------------------------------------------------------------------ 2. synthetic accuracy
def synthetic_accuracy(trials):
    rng = np.random.default_rng(2)
    ours, theirs, z_ours, z_theirs, wins = [], [], [], [], 0
    for _ in range(trials):
        ids, roles, xl, xr, Pl, Pr, X = synthetic_pair(rng, 250)
        fit = slice(0, 50)
        held = slice(50, 250)
        nl = xl[fit] + rng.normal(0, NOISE_PX, (50, 2))
        nr = xr[fit] + rng.normal(0, NOISE_PX, (50, 2))
        sol = solve_stereo(ids[fit], roles[fit], nl, nr)
        if not sol:
            continue
        F_cv = opencv_fundamental(nl, nr)
        e_ours = symmetric_epipolar_rms(sol.F, xl[held], xr[held])
        e_cv = symmetric_epipolar_rms(F_cv, xl[held], xr[held])
        ours.append(e_ours)
        theirs.append(e_cv)
        wins += e_ours <= e_cv
        # Z in the basic-point affine system (G0..G2 measured with noise, as an operator would)
        A_l = image_affine_transform(*nl[:3])
        A_r = image_affine_transform(*nr[:3])
        Z_true = correlation_from_fundamental(true_fundamental(Pl, Pr), image_affine_transform(*xl[:3]),
                                              image_affine_transform(*xr[:3]))
        z_ours.append(np.linalg.norm(sol.Z - Z_true) / np.linalg.norm(Z_true))
        z_theirs.append(np.linalg.norm(correlation_from_fundamental(F_cv, A_l, A_r) - Z_true) / np.linalg.norm(Z_true))
    print(f"2. accuracy, {len(ours)} seeded synthetic pairs, 50 points with {NOISE_PX} px noise, "
          "200 noise-free held-out points")
    print(f"   rms symmetric epipolar distance of held-out points (px), median: ours {np.median(ours):.4f}, "
          f"OpenCV {np.median(theirs):.4f} (ratio {np.median(ours) / np.median(theirs):.3f}); "
          f"ours <= OpenCV in {wins}/{len(ours)} pairs")
    print(f"   relative error of Z (z10 = 1) vs the true Z, median: ours {np.median(z_ours):.4f}, "
          f"OpenCV's F -> Z {np.median(z_theirs):.4f}")
    return float(np.median(ours)), float(np.median(theirs))


# ------------------------------------------------------------------ 3. Merton
def merton(source: Path):
    from apdesk.demo.build_demo import _merton_tables
    from apdesk.demo.resources import merton_project_path
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_project

    project = load_project(merton_project_path())
    sol = solve_project(project)
    assert sol, sol.error_message
    used = [p for p in project.points if p.id in set(sol.used_ids)]
    xl = np.array([p.left for p in used])
    xr = np.array([p.right for p in used])
    F_cv = opencv_fundamental(xl, xr)
    rows, all_l, all_r, _X, _err = _merton_tables(source)
    in_set = {p.id for p in project.points if not p.check}
    held = np.array([f"M{r}" not in in_set for r in rows])
    checks = [p for p in project.points if p.check]
    cl = np.array([p.left for p in checks])
    cr = np.array([p.right for p in checks])
    print(f"3. Merton College I, F from the demo's {len(used)} points; held-out: the {len(checks)} check points and "
          f"all {int(held.sum())} other corners matched in views 1-2")
    print(f"   fit rms (both images, point-to-line) {sol.rms_epipolar_px:.3f} px")
    for name, F in (("ours", sol.F), ("OpenCV", F_cv)):
        print(f"   {name:>6}: held-out rms symmetric epipolar distance {symmetric_epipolar_rms(F, all_l[held], all_r[held]):.4f}"
              f" px, check points {symmetric_epipolar_rms(F, cl, cr):.4f} px")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--merton-source", type=Path, default=Path("/work/shared/data/merton1"))
    parser.add_argument("--profile", action="store_true", help="only the per-stage breakdown of a 50-point solve")
    args = parser.parse_args(argv)
    print(f"numpy {np.__version__}, OpenCV {cv2.__version__}, python {sys.version.split()[0]}")
    if args.profile:
        stage_profile()
        return 0
    latency(args.repeats)
    synthetic_accuracy(args.trials)
    if (args.merton_source / "2D").is_dir():
        merton(args.merton_source)
    else:
        print("3. Merton: source data not found, skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
