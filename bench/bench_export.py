"""Benchmark: the whole ``apdesk export`` of a 30-megapixel pair against a bare OpenCV script, in one run.

Both sides do the same work: read the two images, warp each with the same homographies (linear interpolation,
the same output canvas), write the two normal-case images and the red-cyan anaglyph as PNG with
``cv2.IMWRITE_PNG_COMPRESSION = 1``. The ``apdesk`` side additionally solves the pair from the point CSV, checks
the frame, and writes ``normal_case.json`` atomically; it runs as the real CLI (``python -m apdesk export``) in a
fresh process, as does the baseline, so both include interpreter start-up and imports. Each side runs
``--repeat`` times alternately; the minimum wall time counts. Peak memory is each process's ``ru_maxrss``.

Usage::

    python bench/bench_export.py [--width 6708 --height 4472] [--repeat 2] [--dir /tmp/apdesk_bench]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

BASELINE = r'''
import json, resource, sys, time
import cv2
t0 = time.perf_counter()
doc = json.load(open(sys.argv[1]))
out = sys.argv[4]
w, h = doc["output_size"]
import numpy as np
greys = []
for name, src, H in (("left_normal.png", sys.argv[2], doc["H_left"]), ("right_normal.png", sys.argv[3], doc["H_right"])):
    img = cv2.imread(src, cv2.IMREAD_UNCHANGED)
    warped = cv2.warpPerspective(img, np.array(H), (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    del img
    cv2.imwrite(out + "/" + name, warped, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    greys.append(cv2.cvtColor(warped, cv2.COLOR_BGR2GRAY) if warped.ndim == 3 else warped)
    del warped
cv2.imwrite(out + "/anaglyph.png", cv2.merge([greys[1], greys[1], greys[0]]), [cv2.IMWRITE_PNG_COMPRESSION, 1])
print(json.dumps({"seconds": time.perf_counter() - t0, "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
'''

APDESK = r'''
import json, resource, sys, time
t0 = time.perf_counter()
from apdesk.cli import main
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "seconds": time.perf_counter() - t0,
                  "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
'''


def synthesise(directory: Path, width: int, height: int) -> tuple[Path, Path, Path]:
    """A rendered terrain pair scaled up to ``width x height`` RGB, and the point CSV of the scaled cameras."""
    import render_scene as rs

    from apdesk.io.points_csv import write_points_csv
    from apdesk.project.model import Point

    directory.mkdir(parents=True, exist_ok=True)
    left_path, right_path, csv_path = directory / "left.png", directory / "right.png", directory / "points.csv"
    small = (width // 4, height // 4)
    terrain = rs.make_terrain(0, texels=1600)
    cams = rs.stereo_cameras("oblique", size=small)
    X = rs.ground_grid(*cams, terrain, n=14)
    scale = np.diag([4.0, 4.0, 1.0])
    shift = np.array([[1, 0, 1.5], [0, 1, 1.5], [0, 0, 1.0]])  # pixel centres: x_big = 4 x_small + 1.5
    big = [rs.Camera(shift @ scale @ c.K, c.R, c.C, (width, height)) for c in cams]
    if not (left_path.exists() and right_path.exists()):
        rng = np.random.default_rng(0)
        for cam, path in zip(cams, (left_path, right_path)):
            grey = rs.render(terrain, cam)
            up = cv2.resize(grey, (width, height), interpolation=cv2.INTER_CUBIC)
            noise = rng.integers(-6, 7, (height, width), dtype=np.int16)
            g = np.clip(up.astype(np.int16) + noise, 0, 255).astype(np.uint8)
            rgb = cv2.merge([g, cv2.add(g, 20), cv2.subtract(g, 15)])
            cv2.imwrite(str(path), rgb, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    xl, xr = big[0].project(X), big[1].project(X)
    basic = [int(np.argmin(X[:, 0] + X[:, 1])), int(np.argmax(X[:, 0] - X[:, 1])), int(np.argmax(X[:, 1] - X[:, 0]))]
    n = np.cross(X[basic[1]] - X[basic[0]], X[basic[2]] - X[basic[0]])
    d = np.abs((X - X[basic[0]]) @ n)
    d[basic] = -1
    basic.append(int(np.argmax(d)))
    points = [Point(f"P{i}", (f"G{basic.index(i)}" if i in basic else None), tuple(xl[i]), tuple(xr[i]))
              for i in range(len(X))]
    write_points_csv(csv_path, points)
    return left_path, right_path, csv_path


def run_json(cmd: list[str]) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{proc.stderr}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["wall"] = wall
    return result


def _walls(runs: list[dict]) -> str:
    return ", ".join(f"{r['wall']:.2f}" for r in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=6708)
    ap.add_argument("--height", type=int, default=4472)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--dir", default="/tmp/apdesk_bench")
    args = ap.parse_args()
    work = Path(args.dir)
    t = time.perf_counter()
    left, right, csv = synthesise(work, args.width, args.height)
    print(f"inputs: {args.width} x {args.height} RGB uint8 ({args.width * args.height / 1e6:.1f} MP each), "
          f"PNG compression 1, {left.stat().st_size / 1e6:.0f} + {right.stat().st_size / 1e6:.0f} MB "
          f"(prepared in {time.perf_counter() - t:.1f} s)")
    out_a, out_b = work / "out_apdesk", work / "out_baseline"
    out_b.mkdir(exist_ok=True)
    apdesk_cmd = [sys.executable, "-c", APDESK, "export", "--points", str(csv), "--left", str(left), "--right",
                  str(right), "--out", str(out_a)]
    runs_a, runs_b = [], []
    for _ in range(args.repeat):
        runs_a.append(run_json(apdesk_cmd))
        runs_b.append(run_json([sys.executable, "-c", BASELINE, str(out_a / "normal_case.json"), str(left),
                                str(right), str(out_b)]))
    doc = json.loads((out_a / "normal_case.json").read_text())
    best_a, best_b = min(r["wall"] for r in runs_a), min(r["wall"] for r in runs_b)
    print(f"output canvas {doc['output_size'][0]} x {doc['output_size'][1]}, vertical parallax "
          f"{doc['vertical_parallax_px']['rms']:.2e} px rms")
    print(f"apdesk export : {best_a:6.2f} s wall (runs {_walls(runs_a)}), "
          f"peak RSS {max(r['maxrss_kb'] for r in runs_a) / 1024:.0f} MB")
    print(f"bare cv2      : {best_b:6.2f} s wall (runs {_walls(runs_b)}), "
          f"peak RSS {max(r['maxrss_kb'] for r in runs_b) / 1024:.0f} MB")
    print(f"ratio apdesk / bare = {best_a / best_b:.3f}  (target <= 1.3)")
    same = all(cv2.imread(str(out_a / n), cv2.IMREAD_UNCHANGED).shape == cv2.imread(str(out_b / n), cv2.IMREAD_UNCHANGED).shape
               for n in ("left_normal.png", "right_normal.png", "anaglyph.png"))
    print(f"same output shapes: {same}")


if __name__ == "__main__":
    main()
