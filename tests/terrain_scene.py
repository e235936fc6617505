"""A rendered terrain stereo pair with control points X, Y, Z: the scene of the dense and floating-mark tests.

Built on :mod:`render_scene` (its seeded textured height field and pinhole renderer): a near-vertical aerial pair
with a base along X, G0..G3, tie points and control points measured at their true pixels, and the truth to
compare with (the terrain's height ``Z(X, Y)``, the cameras). :func:`terrain_pair` makes the scene in memory,
:meth:`TerrainScene.write` puts the photographs, the point CSV and a project file into a folder.

Typical use::

    scene = terrain_pair()                     # 320 x 240, six control points
    csv, left, right, project = scene.write(tmp_path)
    scene.terrain.height(X, Y)                 # the true heights
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402

from apdesk.project.model import Point, Project  # noqa: E402

#: Flying height over the datum [m] and the base [m] of the default pair.
FLYING_HEIGHT, BASE = 100.0, 26.0


@dataclass
class TerrainScene:
    """A rendered pair with its truth.

    Attributes
    ----------
    terrain : render_scene.Terrain
        ``terrain.height(X, Y)`` is the true surface [m].
    cameras : (Camera, Camera)
    left, right : ndarray (h, w, 3) uint8
        The photographs (RGB; the grey rendering mapped to three distinct channel curves).
    points : list of Point
        G0..G3, tie points and control points (``object_xyz`` set), at their true pixels (4 decimals).
    control_ids : list of str
    truth : dict id -> ndarray (3,)
        True X, Y, Z of every point (control or not).
    """

    terrain: rs.Terrain
    cameras: tuple[rs.Camera, rs.Camera]
    left: np.ndarray
    right: np.ndarray
    points: list[Point]
    control_ids: list[str]
    truth: dict[str, np.ndarray]

    def write(self, folder: Path, *, with_control: bool = True) -> tuple[Path, Path, Path, Path]:
        """Write ``left.png``, ``right.png``, ``points.csv`` and ``scene.apdesk.json`` into ``folder``.

        ``with_control=False`` drops the X, Y, Z of the control points (a model-frame scene).
        Returns ``(csv, left, right, project)``.
        """
        from apdesk.io.points_csv import write_points_csv
        from apdesk.io.project_file import save_project

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        left, right = folder / "left.png", folder / "right.png"
        cv2.imwrite(str(left), cv2.cvtColor(self.left, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(right), cv2.cvtColor(self.right, cv2.COLOR_RGB2BGR))
        points = self.points if with_control else [
            Point(p.id, p.role, p.left, p.right) for p in self.points]
        csv = folder / "points.csv"
        write_points_csv(csv, points)
        project = Project(images={"left": left.resolve(), "right": right.resolve()})
        project.replace_points(points)
        path = folder / "scene.apdesk.json"
        save_project(project, path)
        return csv, left, right, path


def _colour(grey: np.ndarray) -> np.ndarray:
    g = grey.astype(np.float32)
    return np.clip(np.rint(np.stack([g, 0.8 * g + 25.0, 230.0 - 0.7 * g], axis=-1)), 0, 255).astype(np.uint8)


def aerial_cameras(size: tuple[int, int], base: float = BASE) -> tuple[rs.Camera, rs.Camera]:
    """A near-vertical pair at :data:`FLYING_HEIGHT` with the base along X (small tilts, different swings)."""
    w, h = size
    f = 0.95 * w
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]])
    Rl = rs.LOOK_DOWN @ rs.rotation(0.012, -0.02, 0.01)
    Rr = rs.LOOK_DOWN @ rs.rotation(-0.01, 0.015, -0.012)
    return (rs.Camera(K, Rl, np.array([-base / 2, 0.0, FLYING_HEIGHT]), size),
            rs.Camera(K, Rr, np.array([base / 2, 1.0, FLYING_HEIGHT + 1.5]), size))


def _spread(X: np.ndarray, count: int, exclude: set[int]) -> list[int]:
    """``count`` indices of ``X`` far from each other and from ``exclude`` (farthest-point order)."""
    chosen = list(exclude)
    out: list[int] = []
    for _ in range(count):
        d = np.min(np.linalg.norm(X[:, None, :2] - X[None, chosen, :2], axis=2), axis=1)
        d[chosen] = -1
        k = int(np.argmax(d))
        chosen.append(k)
        out.append(k)
    return out


def terrain_pair(size: tuple[int, int] = (320, 240), seed: int = 0, control: int = 6, ties: int = 14,
                 relief: float = 12.0) -> TerrainScene:
    """The scene: ``size`` photographs of the seeded terrain, ``control`` control points, ``ties`` tie points."""
    terrain = rs.make_terrain(seed, relief=relief)
    cams = aerial_cameras(size)
    XY = np.stack(np.meshgrid(np.linspace(-40, 40, 13), np.linspace(-30, 30, 11)), -1).reshape(-1, 2)
    XY = XY + np.random.default_rng(seed + 1).uniform(-1.5, 1.5, XY.shape)
    X = terrain.points(XY)
    keep = np.ones(len(X), bool)
    for cam in cams:
        p = cam.project(X)
        w, h = cam.size
        keep &= (p[:, 0] > 15) & (p[:, 0] < w - 16) & (p[:, 1] > 15) & (p[:, 1] < h - 16)
    X = X[keep]
    xl, xr = cams[0].project(X), cams[1].project(X)
    # G0, G1, G2 spread over the overlap, G3 farthest from their plane
    xy = X[:, :2]
    g0, g1, g2 = int(np.argmin(xy[:, 0] + xy[:, 1])), int(np.argmax(xy[:, 0] - xy[:, 1])), int(np.argmax(xy[:, 1]
                                                                                                     - xy[:, 0]))
    n = np.cross(X[g1] - X[g0], X[g2] - X[g0])
    dist = np.abs((X - X[g0]) @ n)
    dist[[g0, g1, g2]] = -1
    basic = [g0, g1, g2, int(np.argmax(dist))]
    controls = _spread(X, control, set(basic))
    tie = _spread(X, ties, set(basic) | set(controls))
    points = [Point(f"G{k}", f"G{k}", tuple(np.round(xl[i], 4)), tuple(np.round(xr[i], 4)))
              for k, i in enumerate(basic)]
    points += [Point(f"C{k}", None, tuple(np.round(xl[i], 4)), tuple(np.round(xr[i], 4)),
                     object_xyz=tuple(float(v) for v in X[i])) for k, i in enumerate(controls)]
    points += [Point(f"T{k}", None, tuple(np.round(xl[i], 4)), tuple(np.round(xr[i], 4))) for k, i in enumerate(tie)]
    truth = {f"G{k}": X[i] for k, i in enumerate(basic)}
    truth.update({f"C{k}": X[i] for k, i in enumerate(controls)})
    truth.update({f"T{k}": X[i] for k, i in enumerate(tie)})
    left, right = (_colour(rs.render(terrain, cam)) for cam in cams)
    return TerrainScene(terrain, cams, left, right, points, [f"C{k}" for k in range(control)], truth)
