"""A seeded synthetic block for the block tests: N pinhole cameras along a strip, points measured where they show.

Exact projections (no noise): every pair's solve reproduces the scene to rounding, so tests can compare a pair
of the block with the same pair as its own project digit for digit. Pixel convention of
:mod:`apdesk.core.conventions`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from apdesk.project.block import Block, BlockImage, BlockPoint
from apdesk.project.model import BASIC_ROLES

SIZE = (640, 480)
#: The block's basic points G0..G3 (object coordinates), seen from every camera of the strip.
BASIC_XYZ = np.array([[-0.4, -1.6, 9.0], [3.6, -1.3, 10.5], [0.2, 1.7, 11.0], [3.0, 1.2, 8.2]])


def _look_at(C: np.ndarray, target: np.ndarray) -> np.ndarray:
    forward = (target - C) / np.linalg.norm(target - C)
    right = np.cross(forward, [0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    return np.vstack([right, np.cross(forward, right), forward])


def block_cameras(n_images: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(P (3, 3) = K R, C (3,))]``: centres 1 unit apart along X, converging a little on the strip's middle."""
    K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
    cams = []
    for k in range(n_images):
        C = np.array([1.0 * k, 0.9 * (-1) ** k, 0.25 * k])  # off one line: the epipolar lines of a point cross
        target = np.array([0.5 * k + 0.8, 0.0, 10.0])
        cams.append((K @ _look_at(C, target), C))
    return cams


def project(cam: tuple[np.ndarray, np.ndarray], X: np.ndarray) -> np.ndarray:
    P, C = cam
    v = (np.asarray(X, float) - C) @ P.T
    return v[:, :2] / v[:, 2:3]


def make_block(n_images: int = 4, n_points: int = 60, seed: int = 11, directory: Path | None = None) -> Block:
    """The seeded block: images ``img1..imgN`` (paths in ``directory``, which need not hold files), the four basic
    points first (ids ``"G0".."G3"`` are avoided: ids ``b0..b3``), then ties ``t1, t2, ...`` measured in every
    image that shows them 10 px inside the frame; no pairs (the tests propose or add them)."""
    rng = np.random.default_rng(seed)
    directory = Path(directory) if directory is not None else Path("/nonexistent-block-images")
    cams = block_cameras(n_images)
    X = np.vstack([BASIC_XYZ, np.column_stack([rng.uniform(-3.5, n_images + 2.5, n_points),
                                               rng.uniform(-2.5, 2.5, n_points), rng.uniform(8, 12, n_points)])])
    block = Block()
    for k in range(n_images):
        block.add_image(BlockImage(f"img{k + 1}", (directory / f"img{k + 1}.png").absolute()))
    w, h = SIZE
    for i, Xi in enumerate(X):
        xy = {}
        for k, cam in enumerate(cams):
            x, y = project(cam, Xi[None])[0]
            if 10 < x < w - 11 and 10 < y < h - 11:
                xy[f"img{k + 1}"] = (round(float(x), 6), round(float(y), 6))
        if i < 4:
            assert len(xy) == n_images, "the basic points must be seen from every camera"
            block.add_point(BlockPoint(f"b{i}", BASIC_ROLES[i], xy))
        elif len(xy) >= 1:
            block.add_point(BlockPoint(f"t{i - 3}", None, xy))
    return block
