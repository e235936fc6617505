"""Floating-mark figures on the shared rendered terrain pair (tests/terrain_scene.py), run from the repository root:
    python bench/bench_floating_mark.py [SIZE] [SEEDS]

For each seed: the terrain seen from the near-vertical aerial pair (SIZE x 3/4 SIZE px, six control points);
ground points on a grid over the overlap with their true pixels (the renderer's cameras). Printed:
- |dZ| of marks read at the true parallax (`read_marks`) against the height equivalent of 0.5 px of parallax (from the
  cameras), median and maximum;
- the same for the points such marks record (`point_of_mark`, 1/1000 px) solved with the project (`solve_points`);
- the error of the auto parallax (`auto_parallax`, NCC along the row) against the true parallax: median, 95 %, max,
  and how many were refused;
- the time of one `read_mark` (a mouse move) and one `auto_parallax` (key A).
"""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import terrain_scene as ts  # noqa: E402

from apdesk.export.dense_model import parallax_model_of_pair  # noqa: E402
from apdesk.export.normal_case_pair import normal_case_pair_from_solution  # noqa: E402
from apdesk.matching.floating_mark import StereoGeometry, auto_parallax, point_of_mark, read_mark, read_marks  # noqa
from apdesk.project.solve import solve_points  # noqa: E402

width = int(sys.argv[1]) if len(sys.argv) > 1 else 640
seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
size = (width, width * 3 // 4)
for seed in range(seeds):
    scene = ts.terrain_pair(size=size, seed=seed)
    solution = solve_points(scene.points)
    pair = normal_case_pair_from_solution(solution, scene.points, size, size)
    g = StereoGeometry.from_pair(pair, parallax_model_of_pair(pair, scene.points), size, size)
    XY = np.stack(np.meshgrid(np.linspace(-45, 45, 30), np.linspace(-35, 35, 30)), -1).reshape(-1, 2)
    X = scene.terrain.points(XY)
    L, R = (cam.project(X) for cam in scene.cameras)
    margin = 0.08 * width
    keep = np.all([(xy[:, 0] > margin) & (xy[:, 0] < size[0] - margin) & (xy[:, 1] > margin)
                   & (xy[:, 1] < size[1] - margin) for xy in (L, R)], axis=0)
    X, L, R = X[keep], L[keep], R[keep]
    ol, orr = g.output_of_pixels("left", L), g.output_of_pixels("right", R)
    p = ol[:, 0] - orr[:, 0]
    up = X + [0, 0, 0.05]
    pu = g.output_of_pixels("left", scene.cameras[0].project(up))[:, 0] - \
        g.output_of_pixels("right", scene.cameras[1].project(up))[:, 0]
    bound = 0.5 * 0.05 / np.abs(pu - p)
    r = read_marks(g, ol[:, 0], ol[:, 1], p)
    dZ = np.abs(r["object"][:, 2] - X[:, 2])
    recorded = [point_of_mark(read_mark(g, x, y, pk), f"M{k}") for k, ((x, y), pk) in enumerate(zip(ol, p))]
    solved = solve_points(list(scene.points) + recorded)
    dZ_rec = np.abs(np.array([solved.object_transform.object_xyz[q.id][2] for q in recorded]) - X[:, 2])
    errors, refused = [], 0
    t0 = time.perf_counter()
    for (x, y), pk in zip(ol, p):
        m = auto_parallax(g, scene.left, scene.right, x, y)
        if m:
            errors.append(abs(m.parallax - pk))
        else:
            refused += 1
    t_auto = (time.perf_counter() - t0) / len(p)
    t0 = time.perf_counter()
    for (x, y), pk in zip(ol[:200], p[:200]):
        read_mark(g, x, y, pk)
    t_read = (time.perf_counter() - t0) / min(200, len(p))
    e = np.array(errors)
    print(f"seed {seed}, {size[0]}x{size[1]} px, {len(X)} ground points: height of 0.5 px parallax median "
          f"{np.median(bound):.3f} m")
    print(f"  read at true parallax: |dZ| median {np.median(dZ):.2e} m, max {dZ.max():.2e} m, "
          f"all within the bound: {bool(np.all(dZ <= bound))}")
    print(f"  recorded and solved:   |dZ| median {np.median(dZ_rec):.2e} m, max {dZ_rec.max():.2e} m, "
          f"all within the bound: {bool(np.all(dZ_rec <= bound))}")
    print(f"  auto parallax: |error| median {np.median(e):.3f} px, 95 % {np.quantile(e, 0.95):.3f} px, "
          f"max {e.max():.3f} px, within 0.5 px {np.mean(e <= 0.5):.1%}, refused {refused}")
    print(f"  time: read_mark {1e6 * t_read:.0f} us, auto_parallax {1e3 * t_auto:.2f} ms")
