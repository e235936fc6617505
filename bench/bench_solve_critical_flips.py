"""Does the near-critical-configuration finding flip with sub-pixel noise? The solve's rule, and a significance test.

Run from the repository root::

    python bench/bench_solve_critical_flips.py [--sizes 9 10 12 15 20 30 50] [--draws 3] [--calibration]

For seeded sets of four kinds — general synthetic scenes (bench/bench_solve.py's pair), random subsets of the
Merton corners (the demo's G0..G3 + random others, VGG's coordinates as given), points on a cylinder through both
centres and a plane with G3 off it (tests/test_core_critical.py's cameras) — the solve's configuration findings
(``coplanar_points``, ``points_on_conic``, ``critical_surface``, any severity) for the coordinates as given and for
``--draws`` perturbations of ±0.3 px (uniform, each coordinate): how many sets are flagged (weak or critical)
either way, how many perturbations move a set between "ok" and "critical" (``ok<->crit``) and how many move it to
or from "weak" (``via weak``), for each rule of ``critical.SURFACE_RULE`` on the same sets and perturbations
(``--rules``): ``ratio``, the former fixed ``σ8/σ9`` ratios 2 and 5 (``CRITICAL_NOISE_RATIO`` /
``WEAK_NOISE_RATIO``) with ``σ8/σ1`` against ``WEAK_FIGURE``; ``significance``, the test of
``critical.surface_p_value`` with its indifference zone (critical p > 0.01, ok p < 1e-4, weak between).

``--calibration``: the calibration of that significance test of ``σ8`` against its noise level: under
H0 (a critical configuration: the noise-free design has a two-dimensional null space) ``diag(σ8², σ9²)`` is to
first order a 2 × 2 Wishart matrix with ``m = n − 7`` degrees of freedom; whitened by the rows' noise along
``v8``, ``v9`` (each row weighted by its noise level, then the mean 2 × 2 noise covariance of the weighted rows),
``u = (λ₁ − λ₂)/(λ₁ + λ₂)`` of its eigenvalues has ``u² ~ Beta(1, (m − 1)/2)``, so
``p = (4Λ/(1 + Λ)²)^((m − 1)/2)``, ``Λ = λ₁/λ₂`` (Anderson, An Introduction to Multivariate Statistical
Analysis, 13.3). Printed: the fraction of noisy (0.3 px Gaussian) critical sets with ``p`` below 0.01 / 0.1
(calibrated: about 1 % / 10 %), and of Merton subsets (as given and ±0.3 px) with ``p`` above 0.01 / 0.05.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from apdesk.core.stereo import solve_stereo

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))
from bench_solve import _project, synthetic_pair  # noqa: E402

CONFIG = ("critical_surface", "coplanar_points", "points_on_conic")
MERTON = Path("/work/shared/data/merton1")


def _roles(n):
    return [f"p{i}" for i in range(n)], ["G0", "G1", "G2", "G3"] + [None] * (n - 4)


def general_sets(n, count):
    rng = np.random.default_rng(1000 + n)
    return [synthetic_pair(rng, n)[:4] for _ in range(count)]


def merton_sets(n, count, source=MERTON):
    from apdesk.demo.build_demo import _merton_tables
    from apdesk.demo.resources import merton_project_path
    from apdesk.io.project_file import load_project

    project = load_project(merton_project_path())
    rows, L, R, _X, _e = _merton_tables(source)
    index = {f"M{r}": i for i, r in enumerate(rows)}
    basic = [index[next(p for p in project.points if p.role == g).id] for g in ("G0", "G1", "G2", "G3")]
    others = np.array([i for i in range(len(rows)) if i not in basic])
    rng = np.random.default_rng(n)
    out = []
    for _ in range(count):
        pick = np.r_[basic, rng.choice(others, n - 4, replace=False)].astype(int)
        out.append((*_roles(n), L[pick], R[pick]))
    return out


def cylinder_sets(n, count):
    from test_core_critical import P_LEFT, P_RIGHT, _cylinder_points

    return [(*_roles(n), *(_project(P, _cylinder_points(seed, n)) for P in (P_LEFT, P_RIGHT))) for seed in range(count)]


def plane_sets(n, count):
    from test_core_critical import P_LEFT, P_RIGHT

    out = []
    for seed in range(count):
        rng = np.random.default_rng(seed)
        X = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.zeros(n)])
        X[3, 2] = 0.8  # G3 off the plane, every other point on it
        out.append((*_roles(n), *(_project(P, X) for P in (P_LEFT, P_RIGHT))))
    return out


def verdict(ids, roles, xl, xr) -> str:
    """"critical", "weak" or "ok": the most severe of the solve's configuration findings (none: ok)."""
    d = solve_stereo(ids, roles, xl, xr).diagnosis
    found = [i.severity for i in (d.issues if d is not None else ()) if i.code in CONFIG]
    return "critical" if "critical" in found else "weak" if found else "ok"


def flagged(ids, roles, xl, xr) -> bool:
    return verdict(ids, roles, xl, xr) != "ok"


RULES = ("ratio", "significance")


def flips(sizes, draws, rules=RULES):
    """Per rule (``critical.SURFACE_RULE``) on the same sets and the same perturbations: flagged (weak or critical)
    as given / perturbed, ok <-> critical flips, and flips through the middle (ok <-> weak, weak <-> critical)."""
    from apdesk.core import critical

    print("the solve's configuration findings: sets flagged (weak or critical) as given / perturbed (±0.3 px); "
          "perturbations that move a set between ok and critical (ok<->crit), and to or from weak (via weak); "
          "states as given ok/weak/critical")
    saved = critical.SURFACE_RULE
    try:
        for n in sizes:
            for label, sets in (("general synthetic", general_sets(n, 40)), ("Merton subsets", merton_sets(n, 40)),
                                ("cylinder through centres", cylinder_sets(n, 10)),
                                ("plane + G3 off", plane_sets(n, 10))):
                for rule in rules:
                    critical.SURFACE_RULE = rule
                    rng = np.random.default_rng(n)  # the same perturbations for every rule
                    exact = pert = hard = soft = 0
                    states = {"ok": 0, "weak": 0, "critical": 0}
                    for ids, roles, xl, xr in sets:
                        v0 = verdict(ids, roles, xl, xr)
                        states[v0] += 1
                        exact += v0 != "ok"
                        for _ in range(draws):
                            v1 = verdict(ids, roles, xl + rng.uniform(-0.3, 0.3, xl.shape),
                                         xr + rng.uniform(-0.3, 0.3, xr.shape))
                            pert += v1 != "ok"
                            hard += {v0, v1} == {"ok", "critical"}
                            soft += v0 != v1 and "weak" in (v0, v1)
                    total = len(sets) * draws
                    print(f"  n={n:3d} {label:26s} {rule:12s} flagged {exact:3d}/{len(sets):<3d} perturbed "
                          f"{pert:3d}/{total:<4d} ok<->crit {hard:3d}/{total} via weak {soft:3d}/{total}  "
                          f"as given {states['ok']}/{states['weak']}/{states['critical']}", flush=True)
    finally:
        critical.SURFACE_RULE = saved


def calibration(sizes):
    from apdesk.core.critical import surface_p_value

    rng = np.random.default_rng(9)
    print("significance test of σ8: H0 sets (cylinder, plane + 1; 0.3 px Gaussian) with p below "
          "0.01 / 0.1; Merton subsets (as given and ±0.3 px) with p above 0.01 / 0.05; largest p of general scenes")
    for n in sizes:
        if n < 11:
            continue
        h0 = [surface_p_value(xl + rng.normal(0, 0.3, xl.shape), xr + rng.normal(0, 0.3, xr.shape))
              for sets in (cylinder_sets(n, 40), plane_sets(n, 40)) for _i, _r, xl, xr in sets]
        merton = []
        for _i, _r, xl, xr in merton_sets(n, 40):
            merton.append(surface_p_value(xl, xr))
            merton.append(surface_p_value(xl + rng.uniform(-.3, .3, xl.shape), xr + rng.uniform(-.3, .3, xr.shape)))
        general = [surface_p_value(xl + rng.normal(0, .3, xl.shape), xr + rng.normal(0, .3, xr.shape))
                   for _i, _r, xl, xr in general_sets(n, 40)]
        h0, merton = np.array(h0), np.array(merton)
        print(f"  n={n:3d} H0 p<0.01 {np.mean(h0 < 0.01):.3f}  p<0.1 {np.mean(h0 < 0.1):.3f} | Merton p>0.01 "
              f"{np.mean(merton > 0.01):.3f}  p>0.05 {np.mean(merton > 0.05):.3f} | general max p {max(general):.2g}",
              flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 10, 12, 15, 20, 30, 50])
    parser.add_argument("--draws", type=int, default=3)
    parser.add_argument("--calibration", action="store_true", help="the significance test's calibration instead")
    parser.add_argument("--rules", nargs="+", choices=RULES, default=list(RULES),
                        help="critical.SURFACE_RULE values compared on the same seeds")
    args = parser.parse_args(argv)
    if args.calibration:
        calibration(args.sizes)
    else:
        flips(args.sizes, args.draws, args.rules)
    return 0


if __name__ == "__main__":
    sys.exit(main())
