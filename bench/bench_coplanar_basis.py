"""Seeded evaluation of the "G3 not measurably off the plane of G0, G1, G2" test (core.critical.g3_within_noise).

For a convergent pair (the scene of tests/test_coplanar_basis.py: 1000 x 800 px, object 90 x 70 x 35 m from
250 m), G3 placed in the plane G0G1G2 (or raised above it) at several barycentric places, Gaussian pixel
noise: the distribution of G3's parallax against the plane in units of the noise estimate (what the test
compares with G3_NOISE_FACTOR), and how often the solve refuses the orientation. Run from the repository root:

    python bench/bench_coplanar_basis.py [TRIALS]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from apdesk.core import critical  # noqa: E402
from apdesk.core.stereo import solve_stereo  # noqa: E402
from test_coplanar_basis import basis_scene  # noqa: E402  (the seeded scene of the tests)

PLACES = {"inside": (0.3, 0.3, 0.4), "outside G1G2": (-0.3, 0.6, 0.7), "beyond G0": (1.2, -0.1, -0.1)}


def parallax_over_noise(sol) -> float:
    """G3's parallax against the plane G0G1G2 (pixels) over the noise estimate of the epipolar residuals."""
    g3 = sol.roles.index("G3")
    transfer = critical.g3_plane_transfer(sol.Z, sol.u_left[g3], sol.u_right[g3])
    parallax = math.hypot(*(sol.A_v_right[1:, 1:] @ transfer))
    used = sol.residual_used
    noise = critical.epipolar_noise_px(sol.residual_left_px[used], sol.residual_right_px[used])
    return parallax / noise


def main(trials: int) -> None:
    print(f"G3 in the plane, noise 0.5 px, {trials} seeded trials a row: parallax / noise estimate "
          f"(refused below {critical.G3_NOISE_FACTOR:g})")
    print(f"{'place':>14} {'points':>6} {'median':>7} {'99 %':>7} {'max':>7} {'refused':>8}")
    for name, place in PLACES.items():
        for n in (10, 12, 16, 40):
            ratios, refused = [], 0
            for seed in range(trials):
                scene = basis_scene(seed, n=n, noise=0.5, barycentric=place)
                refused += solve_stereo(*scene).error_code == critical.G3_IN_BASIC_PLANE
                ratios.append(parallax_over_noise(solve_stereo(*scene, allow_coplanar_basis=True)))
            q = np.percentile(ratios, [50, 99, 100])
            print(f"{name:>14} {n:>6} {q[0]:7.2f} {q[1]:7.2f} {q[2]:7.2f} {refused:>5}/{trials}")
    print()
    print("G3 raised above the plane (20 points, inside the triangle): refused / solved with a 'nearly in the plane' "
          "warning")
    print(f"{'height m':>8} {'noise px':>8} {'median ratio':>12} {'refused':>8} {'weak':>6}")
    for height in (0.5, 1.0, 2.0, 5.0):
        for noise in (0.3, 1.0):
            ratios, refused, weak = [], 0, 0
            for seed in range(trials):
                scene = basis_scene(seed, n=20, noise=noise, g3_height=height)
                sol = solve_stereo(*scene)
                refused += sol.error_code == critical.G3_IN_BASIC_PLANE
                weak += bool(sol) and sol.diagnosis.issue(critical.G3_IN_BASIC_PLANE) is not None
                ratios.append(parallax_over_noise(solve_stereo(*scene, allow_coplanar_basis=True)))
            print(f"{height:8.1f} {noise:8.1f} {np.median(ratios):12.1f} {refused:>5}/{trials} {weak:>3}/{trials}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
