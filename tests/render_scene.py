"""A tiny synthetic renderer for the export tests: textured terrain seen by two pinhole cameras.

The scene is a height field ``Z = height(X, Y)`` (a few Gaussian hills, metres) carrying a seeded random
texture. Images are rendered by inverse mapping: every pixel's ray is intersected with the terrain by a
fixed-point iteration, and the texture is sampled there with ``cv2.remap``. The true pixel position of
any ground point follows from the same cameras, so tests know exactly where a point must appear.

Cameras follow OpenCV: ``x ~ K R (X - C)``; pixel convention of :mod:`apdesk.core.conventions`
(integer = pixel centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Camera:
    """Pinhole camera ``x ~ K R (X - C)``; ``size`` is ``(width, height)`` in pixels."""

    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    size: tuple[int, int]

    def project(self, X: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` of object points ``X (N, 3)``."""
        v = (np.asarray(X, float) - self.C) @ self.R.T @ self.K.T
        return v[:, :2] / v[:, 2:3]


def rotation(omega: float, phi: float, kappa: float) -> np.ndarray:
    """``R3(kappa) R2(phi) R1(omega)`` (radians)."""
    co, so, cp, sp, ck, sk = np.cos(omega), np.sin(omega), np.cos(phi), np.sin(phi), np.cos(kappa), np.sin(kappa)
    r1 = np.array([[1, 0, 0], [0, co, -so], [0, so, co]])
    r2 = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    r3 = np.array([[ck, -sk, 0], [sk, ck, 0], [0, 0, 1]])
    return r3 @ r2 @ r1


#: Camera looking straight down (image x = ground X, image y = -ground Y).
LOOK_DOWN = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Terrain:
    """Gaussian hills on a plane plus a seeded texture covering ``[-extent, extent]²`` metres."""

    hills: np.ndarray  # (k, 4): x0, y0, amplitude, sigma
    texture: np.ndarray  # float32 (n, n), values 0..255
    extent: float

    def height(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        Z = np.zeros(np.broadcast(X, Y).shape)
        for x0, y0, amp, sig in self.hills:
            Z = Z + amp * np.exp(-((X - x0) ** 2 + (Y - y0) ** 2) / (2 * sig**2))
        return Z

    def points(self, XY: np.ndarray) -> np.ndarray:
        """Ground points ``(N, 3)`` on the terrain above ``XY (N, 2)``."""
        XY = np.asarray(XY, float)
        return np.column_stack([XY, self.height(XY[:, 0], XY[:, 1])])


def make_terrain(seed: int = 0, extent: float = 130.0, texels: int = 1100, relief: float = 12.0) -> Terrain:
    rng = np.random.default_rng(seed)
    noise = rng.random((texels, texels)).astype(np.float32)
    fine = cv2.GaussianBlur(noise, (0, 0), 1.2)
    coarse = cv2.GaussianBlur(noise, (0, 0), 8.0)
    tex = (fine - fine.mean()) / fine.std() + 0.6 * (coarse - coarse.mean()) / coarse.std()
    tex = np.clip(128 + 45 * tex, 0, 255).astype(np.float32)
    k = 5
    hills = np.column_stack([
        rng.uniform(-40, 40, k), rng.uniform(-30, 30, k),
        rng.uniform(-1, 1, k) * relief, rng.uniform(10, 25, k),
    ])
    return Terrain(hills=hills, texture=tex, extent=extent)


def render(terrain: Terrain, cam: Camera, iterations: int = 25) -> np.ndarray:
    """Render the terrain as a uint8 grey image ``(height, width)``."""
    w, h = cam.size
    xs, ys = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.stack([xs, ys, np.ones_like(xs)], axis=-1) @ np.linalg.inv(cam.K).T @ cam.R  # world directions
    Z = np.zeros((h, w))
    for _ in range(iterations):  # fixed point: intersect with the plane Z, re-read the height there
        t = (Z - cam.C[2]) / rays[..., 2]
        X = cam.C[0] + t * rays[..., 0]
        Y = cam.C[1] + t * rays[..., 1]
        Z = terrain.height(X, Y)
    n = terrain.texture.shape[0]
    scale = (n - 1) / (2 * terrain.extent)
    map_x = ((X + terrain.extent) * scale).astype(np.float32)
    map_y = ((terrain.extent - Y) * scale).astype(np.float32)
    img = cv2.remap(terrain.texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def stereo_cameras(kind: str = "oblique", size: tuple[int, int] = (400, 300)) -> tuple[Camera, Camera]:
    """Two cameras over the terrain.

    ``"oblique"``: converging pair with different tilts and swings (finite epipoles);
    ``"vertical"``: near-vertical aerial pair with parallel axes (epipoles at infinity, up to 1e-5 rad);
    ``"exact_vertical"``: identical orientation, pure X translation (epipoles exactly at infinity).
    """
    w, h = size
    f = 0.95 * w
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    if kind == "oblique":
        Rl, Rr = LOOK_DOWN @ rotation(0.06, 0.15, 0.05), LOOK_DOWN @ rotation(-0.04, -0.17, -0.08)
        Cl, Cr = np.array([-18.0, 2.0, 95.0]), np.array([19.0, -3.0, 100.0])
    elif kind == "vertical":
        Rl, Rr = LOOK_DOWN @ rotation(1e-5, -2e-5, 0.0), LOOK_DOWN @ rotation(-1e-5, 1e-5, 1e-5)
        Cl, Cr = np.array([-20.0, 0.0, 100.0]), np.array([20.0, 0.0, 100.0])
    elif kind == "exact_vertical":
        Rl = Rr = LOOK_DOWN
        Cl, Cr = np.array([-20.0, 0.0, 100.0]), np.array([20.0, 0.0, 100.0])
    else:
        raise ValueError(kind)
    return Camera(K, Rl, Cl, size), Camera(K, Rr, Cr, size)


def ground_grid(cam_left: Camera, cam_right: Camera, terrain: Terrain, n: int = 12, margin: float = 20.0,
                seed: int = 1) -> np.ndarray:
    """Ground points ``(M, 3)`` visible in both images at least ``margin`` px from the borders (jittered grid)."""
    rng = np.random.default_rng(seed)
    XY = np.stack(np.meshgrid(np.linspace(-45, 45, n), np.linspace(-35, 35, n)), -1).reshape(-1, 2)
    XY = XY + rng.uniform(-2, 2, XY.shape)
    X = terrain.points(XY)
    keep = np.ones(len(X), bool)
    for cam in (cam_left, cam_right):
        p = cam.project(X)
        w, h = cam.size
        keep &= (p[:, 0] > margin) & (p[:, 0] < w - 1 - margin) & (p[:, 1] > margin) & (p[:, 1] < h - 1 - margin)
    return X[keep]


def operator_basic_order(X: np.ndarray) -> np.ndarray:
    """An order of the ground points ``X (N, 3)`` that puts basic points first, as an operator chooses them.

    G0, G1, G2: a wide triangle (the extreme corners of the XY spread), G3: the point farthest off its plane;
    the others follow in their order.
    """
    XY = X[:, :2]
    g = [int(np.argmin(XY.sum(1))), int(np.argmax(XY[:, 0] - XY[:, 1])), int(np.argmax(XY[:, 1] - XY[:, 0]))]
    normal = np.cross(X[g[1]] - X[g[0]], X[g[2]] - X[g[0]])
    off = np.abs((X - X[g[0]]) @ normal)
    off[g] = -1.0
    g.append(int(np.argmax(off)))
    return np.r_[g, np.delete(np.arange(len(X)), g)]
