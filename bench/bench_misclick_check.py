"""Seeded evaluation of the mis-click flags (`apdesk.core.misclick.flag_large_residuals`): the first,
leave-one-out rule (commit 0766b6a) against the current one, in one run.  Run from the repository root:
    git show 0766b6a:apdesk/matching/outliers.py > /tmp/gf_old_outliers.py
    python bench/bench_misclick_check.py [TRIALS]
Merton subsets (G0..G3 + random others, n points), 0 or 1 mis-click of U(4, 10) px in a
random direction on a random point of the right image; a synthetic scene (noise 0.3 px).
"""
import importlib.util
import sys

import numpy as np

from apdesk.core.correlation import epipolar_distances, fundamental_from_pixels
from apdesk.io.points_csv import read_points_csv
from apdesk.core.misclick import flag_large_residuals as new_rule

spec = importlib.util.spec_from_file_location("old_outliers", "/tmp/gf_old_outliers.py")
old = importlib.util.module_from_spec(spec)
sys.modules["old_outliers"] = old
spec.loader.exec_module(old)
old_rule = old.flag_large_residuals

pts = read_points_csv("resources/merton/merton_points.csv")
M_l = np.array([p.left for p in pts]); M_r = np.array([p.right for p in pts])


def synthetic(rng, n):
    X = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-30, 30, n), rng.uniform(80, 140, n)])
    K = np.array([[1000.0, 0, 640], [0, 1000.0, 480], [0, 0, 1]])
    c, s = np.cos(0.12), np.sin(0.12)
    R2 = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    out = []
    for R, t in ((np.eye(3), np.zeros(3)), (R2, np.array([-25.0, 1.0, 3.0]))):
        x = (X @ R.T + t) @ K.T
        out.append(x[:, :2] / x[:, 2:] + rng.normal(0, 0.3, (n, 2)))
    return out


def run(scene, sizes, trials, seed=1):
    rng = np.random.default_rng(seed)
    print(f"\n{scene}: n | clean: false-alarm trials old/new | 1 mis-click 4-10 px: "
          "detected old/new (of those >=3 px across the epipolar line) | other points flagged old/new")
    for n in sizes:
        fa = {"old": 0, "new": 0}; det = {"old": 0, "new": 0}; vis = 0; oth = {"old": 0, "new": 0}
        first = {"old": 0, "new": 0}
        for _ in range(trials):
            if scene == "merton":
                idx = np.concatenate([np.arange(4), 4 + rng.choice(len(pts) - 4, n - 4, replace=False)])
                xl, xr = M_l[idx].copy(), M_r[idx].copy()
            else:
                xl, xr = synthetic(rng, n)
            for name, rule in (("old", old_rule), ("new", new_rule)):
                fa[name] += bool(rule(xl, xr).mask.any())
            k = int(rng.integers(n)); ang = rng.uniform(0, 2 * np.pi); mag = rng.uniform(4, 10)
            bad = xr.copy(); bad[k] += mag * np.array([np.cos(ang), np.sin(ang)])
            F = fundamental_from_pixels(xl, xr)
            across = float(np.max(epipolar_distances(F, xl[k:k + 1], bad[k:k + 1])))
            visible = across >= 3.0
            vis += visible
            for name, rule in (("old", old_rule), ("new", new_rule)):
                m = rule(xl, bad).mask
                if visible:
                    det[name] += bool(m[k])
                oth[name] += int(m.sum() - m[k])
        print(f"  n={n:2d} | {fa['old']:3d}/{fa['new']:3d} of {trials} | {det['old']:3d}/{det['new']:3d} of {vis} "
              f"| {oth['old']:3d}/{oth['new']:3d}")


trials = int(sys.argv[1]) if len(sys.argv) > 1 else 200
run("merton", (12, 14, 16, 20, 30, 44), trials)
run("synthetic", (12, 14, 16, 20, 30, 44), trials)
