"""Benchmark: ``apdesk export`` against a bare OpenCV script, each as its own process, interleaved, at several sizes.

Both sides do the same work: read the two images, warp each with the same homographies (linear interpolation,
the same output canvas), write the two normal-case images and the red-cyan anaglyph as PNG with
``cv2.IMWRITE_PNG_COMPRESSION = 1``. The ``apdesk`` side additionally solves the pair from the point CSV, chooses
and verifies the frame, guards its inputs and writes ``normal_case.json``, all atomically and durably (fsync); it
runs as the real CLI (``python -m apdesk export``), the baseline as a script file of its own, both in fresh
processes (interpreter start-up and imports included; Python bytecode compiled beforehand, as an installed
package has it). The two run alternately A B A B ... ``--repeat`` times per size; reported are the medians of
the CPU time (user + sys of the child) and of the wall time, and the median of the pair-by-pair ratios.

Usage::

    python bench/bench_export.py [--sizes 1,7,30] [--repeat 5] [--dir /tmp/apdesk_bench]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

BASELINE = r'''
import json, sys
import cv2
import numpy as np
doc = json.load(open(sys.argv[1]))
out = sys.argv[4]
w, h = doc["output_size"]
greys = []
for name, src, H in (("left_normal.png", sys.argv[2], doc["H_left"]), ("right_normal.png", sys.argv[3], doc["H_right"])):
    img = cv2.imread(src, cv2.IMREAD_UNCHANGED)
    warped = cv2.warpPerspective(img, np.array(H), (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    del img
    cv2.imwrite(out + "/" + name, warped, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    greys.append(cv2.cvtColor(warped, cv2.COLOR_BGR2GRAY) if warped.ndim == 3 else warped)
    del warped
cv2.imwrite(out + "/anaglyph.png", cv2.merge([greys[1], greys[1], greys[0]]), [cv2.IMWRITE_PNG_COMPRESSION, 1])
'''

#: Sizes by megapixels (3:2, as a camera): width x height.
SIZES = {1: (1224, 816), 7: (3240, 2160), 30: (6708, 4472), 60: (9504, 6336)}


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


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """``(cpu, wall)`` seconds of one run of ``cmd`` in a child process (user + sys from the kernel)."""
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{proc.stderr}")
    return (after.children_user - before.children_user) + (after.children_system - before.children_system), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,7,30", help="megapixels, comma separated (of 1, 7, 30, 60)")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved runs of each side per size")
    ap.add_argument("--dir", default="/tmp/apdesk_bench")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = os.pathsep.join([str(HERE.parent), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(HERE.parent / "apdesk")], env=env, check=True)
    work = Path(args.dir)
    baseline = work / "bare_export.py"
    work.mkdir(parents=True, exist_ok=True)
    baseline.write_text(BASELINE)
    print(f"{'size':>14} {'apdesk cpu':>11} {'bare cpu':>9} {'cpu ratio':>10} {'apdesk wall':>12} {'bare wall':>10} "
          f"{'wall ratio':>11}")
    for mp in (int(v) for v in args.sizes.split(",")):
        width, height = SIZES[mp]
        left, right, csv = synthesise(work / f"{mp}mp", width, height)
        out_a, out_b = work / f"{mp}mp" / "out_apdesk", work / f"{mp}mp" / "out_bare"
        out_b.mkdir(exist_ok=True)
        apdesk_cmd = [sys.executable, "-m", "apdesk", "export", "--points", str(csv), "--left", str(left),
                      "--right", str(right), "--out", str(out_a)]
        bare_cmd = [sys.executable, str(baseline), str(out_a / "normal_case.json"), str(left), str(right), str(out_b)]
        timed(apdesk_cmd, env)  # warm-up; also writes the homographies the baseline uses
        timed(bare_cmd, env)
        runs = [(timed(apdesk_cmd, env), timed(bare_cmd, env)) for _ in range(args.repeat)]
        cpu_a, cpu_b = [r[0][0] for r in runs], [r[1][0] for r in runs]
        wall_a, wall_b = [r[0][1] for r in runs], [r[1][1] for r in runs]
        cpu_ratio = statistics.median(a / b for a, b in zip(cpu_a, cpu_b))
        wall_ratio = statistics.median(a / b for a, b in zip(wall_a, wall_b))
        print(f"{width:>6} x {height:<6} {statistics.median(cpu_a):10.2f}s {statistics.median(cpu_b):8.2f}s "
              f"{cpu_ratio:10.3f} {statistics.median(wall_a):11.2f}s {statistics.median(wall_b):9.2f}s "
              f"{wall_ratio:11.3f}")
        same = all(cv2.imread(str(out_a / n), cv2.IMREAD_UNCHANGED).tobytes()
                   == cv2.imread(str(out_b / n), cv2.IMREAD_UNCHANGED).tobytes()
                   for n in ("left_normal.png", "right_normal.png", "anaglyph.png"))
        if not same:
            print("    (the two sides' pixels differ)")


if __name__ == "__main__":
    main()
