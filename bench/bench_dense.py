"""Benchmark of ``apdesk dense``: time against a bare OpenCV script doing the same SGBM on the same rectified
pair, and peak memory on a pair of 30-MP photographs against the size of the two decoded input images.

    python bench/bench_dense.py run [--megapixels 7] [--repeat 3] [--work DIR]
    python bench/bench_dense.py make --megapixels 30 --out DIR         # just the pair (JPEG, points CSV)
    python bench/bench_dense.py baseline --pair DIR --reference DENSE_DIR --out OUT

``make`` writes a synthetic pair: a seeded multi-scale texture, the right photograph the left one seen with a
smooth disparity field (three hills over a tilted plane, 3-9 % of the width) and turned by 0.6 degrees (so the
pair needs a real normal case), 40 points at their exact pixels, six with X, Y, Z of the rectified camera pair
that makes that disparity (so the run has an object frame and a surface model).

``baseline`` is what one would write by hand with OpenCV on the rectified pair of ``apdesk export --frame
overlap`` (the images apdesk matches): read both normal-case images as grey, ``cv2.StereoSGBM`` with the very
parameters of the apdesk run (its ``dense.json``), once left -> right and once on the mirrored pair (the same two
passes apdesk's left-right check needs), write the float32 disparity. No strips, no padding, no point cloud.

``run`` makes the pair, exports the rectified pair, then alternates ``apdesk dense`` and the baseline in their
own processes (A B A B ...), each timed as a whole process with its peak resident memory (``ru_maxrss`` of the
child), and prints the medians and the ratio; the decoded input size is ``2 * w * h * 3`` bytes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]


# ---- the synthetic pair -----------------------------------------------------------------------------------------

def _disparity(x: np.ndarray, y: np.ndarray, w: int, h: int) -> np.ndarray:
    """Disparity [px] at right (unrotated) pixel (x, y): a tilted plane and three hills, 3-9 % of the width."""
    u, v = x / w, y / h
    d = 0.045 + 0.01 * u + 0.005 * v
    for cx, cy, amp, sig in ((0.3, 0.35, 0.03, 0.15), (0.7, 0.6, 0.025, 0.12), (0.5, 0.8, -0.01, 0.1)):
        d = d + amp * np.exp(-((u - cx) ** 2 + (v - cy) ** 2) / (2 * sig * sig))
    return d * w


def _rotation(w: int, h: int, degrees: float = 0.6) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    return np.array([[c, -s, cx - c * cx + s * cy], [s, c, cy - s * cx - c * cy], [0, 0, 1.0]])


def make_pair(out: Path, megapixels: float, seed: int = 2026) -> Path:
    """Write ``left.jpg``, ``right.jpg`` and ``points.csv`` of a synthetic pair of ``megapixels`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    h = int(round(math.sqrt(megapixels * 1e6 / 1.5)))
    w = int(round(1.5 * h))
    rng = np.random.default_rng(seed)
    grey = np.zeros((h, w), np.float32)
    for scale, weight in ((2, 1.0), (8, 0.8), (32, 0.6)):
        small = rng.random((h // scale + 2, w // scale + 2), dtype=np.float32)
        grey += weight * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w]
    grey = cv2.GaussianBlur(grey, (0, 0), 0.8)
    grey = np.clip((grey - grey.mean()) / grey.std() * 45 + 128, 0, 255).astype(np.uint8)
    left = cv2.merge([grey, cv2.add(grey // 2, 60), cv2.subtract(255, grey)])
    cv2.imwrite(str(out / "left.jpg"), left, [cv2.IMWRITE_JPEG_QUALITY, 92])
    R = _rotation(w, h)
    Rinv = np.linalg.inv(R)
    right = np.empty_like(left)
    cols = np.arange(w, dtype=np.float32)
    for r0 in range(0, h, 512):  # strips: bounded memory for the maps
        r1 = min(h, r0 + 512)
        uu, vv = np.meshgrid(cols, np.arange(r0, r1, dtype=np.float32))
        xs = Rinv[0, 0] * uu + Rinv[0, 1] * vv + Rinv[0, 2]
        ys = Rinv[1, 0] * uu + Rinv[1, 1] * vv + Rinv[1, 2]
        map_x = (xs + _disparity(xs, ys, w, h)).astype(np.float32)
        cv2.remap(left, map_x, ys.astype(np.float32), cv2.INTER_LINEAR, dst=right[r0:r1],
                  borderMode=cv2.BORDER_CONSTANT)
    cv2.imwrite(str(out / "right.jpg"), right, [cv2.IMWRITE_JPEG_QUALITY, 92])
    # points at (x', y) of the unrotated right image: left (x' + d, y), right R (x', y)
    gx, gy = np.meshgrid(np.linspace(0.12, 0.88, 8) * w, np.linspace(0.12, 0.88, 5) * h)
    xr, yr = gx.ravel() + rng.uniform(-5, 5, gx.size), gy.ravel() + rng.uniform(-5, 5, gy.size)
    d = _disparity(xr, yr, w, h)
    left_xy = np.column_stack([xr + d, yr])
    right_xy = (np.column_stack([xr, yr, np.ones_like(xr)]) @ R.T)[:, :2]
    f, base = float(w), 10.0  # the rectified pair: right camera at the origin, left at +base along X
    depth = f * base / d
    X, Y, Z = (xr - w / 2) * depth / f, -(yr - h / 2) * depth / f, depth.max() * 1.1 - depth
    plane = np.column_stack([np.ones_like(xr), xr, yr])
    off_plane = np.abs(d - plane @ np.linalg.lstsq(plane[[0, 7, 32]], d[[0, 7, 32]], rcond=None)[0])
    basic = {0: "G0", 7: "G1", 32: "G2", int(np.argmax(off_plane)): "G3"}
    control = [k for k in (2, 5, 17, 22, 35, 38, 12, 27) if k not in basic][:6]
    rows = ["id,role,left_x,left_y,right_x,right_y,X,Y,Z"]
    for k in range(len(xr)):
        xyz = f"{X[k]:.6f},{Y[k]:.6f},{Z[k]:.6f}" if k in control else ",,"
        rows.append(f"P{k},{basic.get(k, '')},{left_xy[k, 0]:.4f},{left_xy[k, 1]:.4f},{right_xy[k, 0]:.4f},"
                    f"{right_xy[k, 1]:.4f},{xyz}")
    (out / "points.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return out


# ---- the bare OpenCV baseline -----------------------------------------------------------------------------------

def baseline(pair_export: Path, reference: Path, out: Path) -> None:
    """SGBM of the exported rectified pair with the parameters of ``reference/dense.json``: two passes, one TIFF."""
    import tifffile

    params = json.loads((reference / "dense.json").read_text())["disparity"]["sgbm"]
    left = cv2.imread(str(pair_export / "left_normal.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(pair_export / "right_normal.png"), cv2.IMREAD_GRAYSCALE)
    matcher = cv2.StereoSGBM_create(**params)
    d_left = matcher.compute(left, right)
    d_right = matcher.compute(np.ascontiguousarray(right[:, ::-1]), np.ascontiguousarray(left[:, ::-1]))[:, ::-1]
    disparity = d_left.astype(np.float32) / 16.0
    disparity[(d_left < params["minDisparity"] * 16) | (d_right < params["minDisparity"] * 16)] = -9999.0
    out.mkdir(parents=True, exist_ok=True)
    tifffile.imwrite(out / "disparity.tif", disparity)


# ---- timing ----------------------------------------------------------------------------------------------------

def _timed(command: list[str]) -> tuple[float, float]:
    """Wall seconds and peak resident memory [MB] of one child process."""
    start = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{proc.stdout}\n{proc.stderr}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, (peak if peak > before else float("nan")) / 1024.0


def _peak_of(command: list[str]) -> float:
    """Peak resident memory [MB] of one run, by /usr/bin/time -v (each run its own figure)."""
    proc = subprocess.run(["/usr/bin/time", "-v", *command], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    line = next(x for x in proc.stderr.splitlines() if "Maximum resident set size" in x)
    return int(line.split(":")[1]) / 1024.0


def run(megapixels: float, repeat: int, work: Path) -> None:
    work.mkdir(parents=True, exist_ok=True)
    pair = work / f"pair_{megapixels:g}mp"
    if not (pair / "points.csv").exists():
        print(f"making a {megapixels:g}-MP pair in {pair} ...", flush=True)
        make_pair(pair, megapixels)
    py = [sys.executable]
    inputs = ["--points", str(pair / "points.csv"), "--left", str(pair / "left.jpg"), "--right", str(pair / "right.jpg")]
    rectified = work / "rectified"
    subprocess.run([*py, "-m", "apdesk", "export", *inputs, "--out", str(rectified), "--frame", "overlap"],
                   check=True, capture_output=True)
    dense_cmd = [*py, "-m", "apdesk", "dense", *inputs, "--out", str(work / "dense"), "--json"]
    base_cmd = [*py, __file__, "baseline", "--pair", str(rectified), "--reference", str(work / "dense"), "--out",
                str(work / "baseline")]
    first = subprocess.run(dense_cmd, check=True, capture_output=True, text=True)  # warm-up, and the reference
    print("apdesk dense:", first.stdout.strip())
    subprocess.run(base_cmd, check=True)
    times: dict[str, list[float]] = {"dense": [], "baseline": []}
    for _ in range(repeat):
        for name, cmd in (("dense", dense_cmd), ("baseline", base_cmd)):
            times[name].append(_timed(cmd)[0])
    ratios = [a / b for a, b in zip(times["dense"], times["baseline"])]
    size = json.loads((work / "dense" / "dense.json").read_text())["inputs"]["left_size"]
    inputs_mb = 2 * size[0] * size[1] * 3 / 2**20
    peak = _peak_of(dense_cmd)
    print(f"pair {size[0]} x {size[1]} px ({size[0] * size[1] / 1e6:.1f} MP each); disparity grid "
          f"{json.loads((work / 'dense' / 'dense.json').read_text())['disparity']['size']}")
    print(f"wall time, median of {repeat} (interleaved): apdesk dense {statistics.median(times['dense']):.2f} s, "
          f"bare OpenCV SGBM {statistics.median(times['baseline']):.2f} s, ratio {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f})")
    print(f"peak memory of apdesk dense: {peak:.0f} MB = {peak / inputs_mb:.2f} x the two decoded input images "
          f"({inputs_mb:.0f} MB)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("run")
    p.add_argument("--megapixels", type=float, default=7.0)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--work", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")) / "apdesk-bench-dense")
    p = sub.add_parser("make")
    p.add_argument("--megapixels", type=float, default=30.0)
    p.add_argument("--out", type=Path, required=True)
    p = sub.add_parser("baseline")
    p.add_argument("--pair", type=Path, required=True)
    p.add_argument("--reference", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.what == "make":
        make_pair(args.out, args.megapixels)
    elif args.what == "baseline":
        baseline(args.pair, args.reference, args.out)
    else:
        run(args.megapixels, args.repeat, args.work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
