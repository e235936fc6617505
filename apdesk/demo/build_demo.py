"""(Re)generate the bundled demo data in ``resources/``.

Run from a checkout::

    python -m apdesk.demo.build_demo [--merton-source /path/to/merton1] [--out resources]

It writes

``resources/merton/``
    001.jpg, 002.jpg (copied unchanged), PCV_data_LICENSE.txt, ATTRIBUTION.md,
    merton_points.csv and merton.apdesk.json: the Merton College I pair with a point set
    taken from VGG's matched corners (see :func:`merton_points`).
``resources/paper/``
    left.png, right.png (synthetic renderings), paper_points.csv, paper.apdesk.json: the
    numerical example of section 4 of Brandstätter (1996) (see :func:`paper_points`).
``resources/demo.apdesk.json``
    What ``apdesk --demo`` opens: the Merton pair.

The output is deterministic. Nothing here runs on import.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from apdesk.demo import paper_example as pe
from apdesk.project.model import Point, Project

#: Where the Merton data lives on the build machine (override with --merton-source).
DEFAULT_MERTON_SOURCE = Path("/work/shared/data/merton1")

#: Rows of VGG's ``nview-corners`` (= 3-D points of ``p3d``) used as basic points G0..G3.
#: Chosen by a seeded search over the corners seen in views 1 and 2 whose reprojection error under
#: VGG's cameras is < 0.12 px, maximising the smallest of: the area of the image triangle
#: G0 G1 G2 (>= 16 % of the frame in both images), the distance of G3's image from the lines
#: G0G1, G0G2 and G1G2 in affine units (u31, u32, u30 >= 0.8 in both images), the distance of G3
#: from the plane G0 G1 G2 in 3-D (0.97 of the triangle's size) and the distance of both centres
#: from the plane G1 G2 G3 (restriction b of 2.3). G0 is the lower left of the left facade, G1 the
#: top right roof, G2 the foot of the right facade, G3 the left roof.
MERTON_BASIC_ROWS = {"G0": 17, "G1": 126, "G2": 206, "G3": 171}
MERTON_TIE_COUNT = 40
MERTON_CHECK_COUNT = 6
#: Largest reprojection error (px, under VGG's cameras, worse of the two views) of a tie/check point.
MERTON_MAX_REPROJECTION_PX = 0.35

#: The synthetic paper images: size and the affinities image coordinates -> pixels, one per side
#: (a slight shear and scale difference, as from a scanner; y flips since pixel y points down).
PAPER_IMAGE_SIZE = 1200
PAPER_PIXEL_AFFINITY = {
    "left": np.array([[1262.0, 18.0, 598.5], [9.0, -1270.0, 601.25], [0.0, 0.0, 1.0]]),
    "right": np.array([[1255.0, -11.0, 603.0], [-7.5, -1249.0, 596.75], [0.0, 0.0, 1.0]]),
}


# ---------------------------------------------------------------------------------------------
# Merton College I
# ---------------------------------------------------------------------------------------------
def _merton_tables(source: Path):
    c1 = np.loadtxt(source / "2D" / "001.corners")
    c2 = np.loadtxt(source / "2D" / "002.corners")
    X = np.loadtxt(source / "3D" / "p3d")
    P1 = np.loadtxt(source / "2D" / "001.P")
    P2 = np.loadtxt(source / "2D" / "002.P")
    rows = []
    with open(source / "2D" / "nview-corners") as fh:
        for number, line in enumerate(fh):
            fields = line.split()
            if fields[0] != "*" and fields[1] != "*":
                rows.append((number, int(fields[0]), int(fields[1])))
    table = np.array(rows)
    xl, xr, Xs = c1[table[:, 1]], c2[table[:, 2]], X[table[:, 0]]

    def reprojection(P, pts, xy):
        h = np.column_stack([pts, np.ones(len(pts))]) @ P.T
        return np.linalg.norm(h[:, :2] / h[:, 2:] - xy, axis=1)

    error = np.maximum(reprojection(P1, Xs, xl), reprojection(P2, Xs, xr))
    return table[:, 0], xl, xr, Xs, error


def _farthest_point_order(xy: np.ndarray, start: np.ndarray, count: int) -> list[int]:
    """Greedy farthest-point sampling: indices of ``count`` points of ``xy`` spread away from ``start``."""
    chosen: list[int] = []
    d = np.min(np.linalg.norm(xy[:, None, :] - start[None, :, :], axis=2), axis=1)
    for _ in range(min(count, len(xy))):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(xy - xy[i], axis=1))
        d[i] = -1.0
    return chosen


def merton_points(source: Path = DEFAULT_MERTON_SOURCE) -> list[Point]:
    """The measured point set of the Merton pair (views 001 and 002).

    All coordinates are VGG's corner positions (``2D/00N.corners``: 0-based, top-left pixel =
    (0, 0), x right, y down — apdesk's pixel convention). Points are named ``M<row>`` after their
    row in ``nview-corners``. Basic points: :data:`MERTON_BASIC_ROWS`. Tie points: farthest-point
    sampling in the left image among the corners with reprojection error below
    :data:`MERTON_MAX_REPROJECTION_PX`; the next :data:`MERTON_CHECK_COUNT` of that order are check
    points (held out from the solve).
    """
    rows, xl, xr, _Xs, error = _merton_tables(source)
    index_of_row = {int(r): i for i, r in enumerate(rows)}
    basic = {role: index_of_row[row] for role, row in MERTON_BASIC_ROWS.items()}
    candidates = np.array([i for i in range(len(rows))
                           if error[i] < MERTON_MAX_REPROJECTION_PX and i not in basic.values()])
    order = _farthest_point_order(xl[candidates], xl[list(basic.values())],
                                  MERTON_TIE_COUNT + MERTON_CHECK_COUNT)
    points = [Point(f"M{rows[i]}", role, tuple(map(float, xl[i])), tuple(map(float, xr[i])))
              for role, i in basic.items()]
    for k, j in enumerate(order):
        i = int(candidates[j])
        points.append(Point(f"M{rows[i]}", None, tuple(map(float, xl[i])), tuple(map(float, xr[i])),
                            check=k >= MERTON_TIE_COUNT))
    return points


MERTON_ATTRIBUTION = """\
# Merton College I — attribution

`001.jpg` and `002.jpg` are views 1 and 2 of the **Merton College I** data set of the Visual Geometry
Group, University of Oxford ("Multi-view and Oxford Colleges building reconstruction",
https://www.robots.ox.ac.uk/~vgg/data/mview/), as redistributed with the data of

> Jan Erik Solem, *Programming Computer Vision with Python*, O'Reilly Media, 2012.

License: Creative Commons Attribution 3.0 (CC BY 3.0), see `PCV_data_LICENSE.txt` (kept with the
images) and https://creativecommons.org/licenses/by/3.0/. The images are unchanged.

`merton_points.csv` / `merton.apdesk.json` hold a point set taken from VGG's matched corners
(`2D/001.corners`, `2D/002.corners`, `2D/nview-corners`; 0-based pixel coordinates, top-left pixel =
(0, 0)), selected by `python -m apdesk.demo.build_demo` (see `MERTON_BASIC_ROWS` there). Point ids
`M<row>` are the rows of `nview-corners` / `3D/p3d`. 4 basic points G0..G3 (G3 well off the plane
of G0, G1, G2), 40 tie points and 6 check points (`check` = 1, held out from the solve).
VGG's own reconstruction is consistent with these corners to about 0.2 px.
"""


def build_merton(out: Path, source: Path = DEFAULT_MERTON_SOURCE) -> Project:
    from apdesk.io.points_csv import write_points_csv
    from apdesk.io.project_file import save_project

    folder = out / "merton"
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("001.jpg", "002.jpg"):
        shutil.copyfile(source / "images" / name, folder / name)
    shutil.copyfile(source / "PCV_data_LICENSE.txt", folder / "PCV_data_LICENSE.txt")
    (folder / "ATTRIBUTION.md").write_text(MERTON_ATTRIBUTION, encoding="utf-8")
    points = merton_points(source)
    write_points_csv(folder / "merton_points.csv", points)
    project = Project()
    project.replace_points(points)
    project.set_image("left", (folder / "001.jpg").absolute())
    project.set_image("right", (folder / "002.jpg").absolute())
    project.settings["title"] = "Merton College I (Oxford VGG), views 1 and 2"
    save_project(project, folder / "merton.apdesk.json")
    save_project(project, out / "demo.apdesk.json")
    return project


# ---------------------------------------------------------------------------------------------
# The paper's section-4 example
# ---------------------------------------------------------------------------------------------
def paper_pixels(side: str) -> dict[str, np.ndarray]:
    """Pixel coordinates (full precision) of every example point in the synthetic image of ``side``."""
    left, right = pe.image_points()
    pts = left if side == "left" else right
    A = PAPER_PIXEL_AFFINITY[side]
    return {pid: A[:2, :2] @ xy + A[:2, 2] for pid, xy in pts.items()}


def paper_points() -> list[Point]:
    """The example's 14 points in pixels of the synthetic images, roles G0 = 1, G1 = 4, G2 = 5, G3 = 2.

    Object coordinates (item a of section 4, metres) are attached as control data. The pixel
    positions are not rounded, so a solve reproduces the paper's Z exactly (up to floating point).
    """
    left, right = paper_pixels("left"), paper_pixels("right")
    role_of = {pid: role for role, pid in pe.BASIC_POINTS.items()}
    order = [pe.BASIC_POINTS[r] for r in ("G0", "G1", "G2", "G3")]
    order += [pid for pid in pe.OBJECT_XYZ if pid not in order]
    return [Point(pid, role_of.get(pid), tuple(map(float, left[pid])), tuple(map(float, right[pid])),
                  tuple(map(float, pe.OBJECT_XYZ[pid]))) for pid in order]


#: Ground extent (X0, X1, Y0, Y1) in metres and resolution of the rendered terrain.
PAPER_TERRAIN_EXTENT = (-700.0, 2700.0, -700.0, 3300.0)
PAPER_TERRAIN_RESOLUTION = 2.0


def paper_terrain():
    """A smooth terrain through the 14 example points: heights ``Z(X, Y)`` on a grid (m).

    Thin-plate spline through the points' (X, Y) → Z (so every point lies on the surface) and a
    ring of anchors at the mean height far outside them. Returns ``(Z_grid (H, W) float32, extent, resolution)``.
    """
    try:
        from scipy.interpolate import RBFInterpolator
    except ImportError:  # an optional extra: only regenerating the demo needs it
        raise SystemExit("regenerating the paper demo needs scipy: pip install 'apdesk[demo]'") from None

    x0, x1, y0, y1 = PAPER_TERRAIN_EXTENT
    xy = np.array([v[:2] for v in pe.OBJECT_XYZ.values()])
    z = np.array([v[2] for v in pe.OBJECT_XYZ.values()])
    # a ring of anchors at the mean height beyond the points tames the extrapolation
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    centre, radius = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]), 0.75 * max(x1 - x0, y1 - y0)
    ring = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    spline = RBFInterpolator(np.vstack([xy, ring]), np.r_[z, np.full(len(ring), z.mean())],
                             kernel="thin_plate_spline", degree=1)
    res = PAPER_TERRAIN_RESOLUTION
    X = x0 + (np.arange(int((x1 - x0) / res)) + 0.5) * res
    Y = y0 + (np.arange(int((y1 - y0) / res)) + 0.5) * res
    # evaluate on a coarse grid and upsample: the spline is smooth
    step = 8
    XX, YY = np.meshgrid(X[::step], Y[::step])
    coarse = spline(np.column_stack([XX.ravel(), YY.ravel()])).reshape(XX.shape)
    import cv2

    grid = cv2.resize(coarse.astype(np.float32), (len(X), len(Y)), interpolation=cv2.INTER_CUBIC)
    return grid, PAPER_TERRAIN_EXTENT, res


def terrain_texture(heights: np.ndarray, extent, res) -> np.ndarray:
    """Map-like RGB texture of the terrain: hypsometric colours, hill shading, 50 m contours,
    a 100 m / 500 m grid and a little seeded fine structure (so that image matching has texture)."""
    x0, _x1, y0, _y1 = extent
    h, w = heights.shape
    X = x0 + (np.arange(w) + 0.5) * res
    Y = y0 + (np.arange(h) + 0.5) * res
    XX, YY = np.meshgrid(X, Y)
    t = np.clip((heights - 0.0) / 1100.0, 0.0, 1.0)[..., None]
    low, high = np.array([95.0, 150.0, 80.0]), np.array([190.0, 160.0, 120.0])
    tex = low + t * (high - low)
    gy, gx = np.gradient(heights.astype(np.float64), res)
    shade = (1.0 - 0.9 * gx + 0.6 * gy) / np.sqrt(1.0 + gx * gx + gy * gy) / np.sqrt(1.0 + 0.81 + 0.36)
    tex = tex * (0.55 + 0.6 * np.clip(shade, 0.0, 1.0))[..., None]
    rng = np.random.default_rng(1996)
    noise = rng.normal(0.0, 1.0, (h // 4 + 1, w // 4 + 1)).astype(np.float32)
    import cv2

    noise = cv2.resize(cv2.GaussianBlur(noise, (0, 0), 1.0), (w, h), interpolation=cv2.INTER_LINEAR)
    tex = tex * (1.0 + 0.12 * noise[..., None])
    contour = np.abs((heights + 25.0) % 50.0 - 25.0) < 1.2
    tex[contour] *= 0.7
    for spacing, width, value in ((100.0, 1.2, 235.0), (500.0, 3.0, 30.0)):
        on_line = (np.abs((XX + spacing / 2) % spacing - spacing / 2) < width) | \
                  (np.abs((YY + spacing / 2) % spacing - spacing / 2) < width)
        tex[on_line] = value
    return np.clip(tex, 0, 255).astype(np.uint8)


def render_view(heights: np.ndarray, texture: np.ndarray, extent, res: float, R: np.ndarray, O: np.ndarray,
                image_from_pixel: np.ndarray, size: tuple[int, int], start_height: float = 500.0,
                background=(235, 235, 235), iterations: int = 40) -> np.ndarray:
    """RGB image ``(h, w, 3)`` of a textured height field through the camera ``v = R (X - O)``.

    Every pixel's ray ``X = O + t R⁻¹ (x, y, −1)`` (from ``x = −v1/v3``, ``y = −v2/v3``; the camera looks
    down, ``v3 < 0``) is intersected with the height field by a damped fixed-point iteration on the height.
    ``image_from_pixel`` (2, 3) is the affine map pixel (column, row) -> image coordinates (x, y) in units of
    the principal distance; ``heights`` (H, W) and ``texture`` (H, W, 3) cover ``extent`` = (X0, X1, Y0, Y1)
    at ``res`` per cell; ``size`` = (width, height) of the image.
    """
    import cv2

    A_inv = np.asarray(image_from_pixel, float)
    width, height = size
    cols, rows = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    x = A_inv[0, 0] * cols + A_inv[0, 1] * rows + A_inv[0, 2]
    y = A_inv[1, 0] * cols + A_inv[1, 1] * rows + A_inv[1, 2]
    Rinv = np.linalg.inv(R)
    d = [Rinv[k, 0] * x + Rinv[k, 1] * y - Rinv[k, 2] for k in range(3)]
    x0, _x1, y0, _y1 = extent

    def sample(grid, gx, gy):
        u = ((gx - x0) / res - 0.5).astype(np.float32)
        v = ((gy - y0) / res - 0.5).astype(np.float32)
        return cv2.remap(grid, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    z = np.full(x.shape, start_height)
    for _ in range(iterations):
        t = (z - O[2]) / d[2]
        z = 0.5 * z + 0.5 * sample(heights, O[0] + t * d[0], O[1] + t * d[1]).astype(np.float64)
    t = (z - O[2]) / d[2]
    gx, gy = O[0] + t * d[0], O[1] + t * d[1]
    u = ((gx - x0) / res - 0.5).astype(np.float32)
    v = ((gy - y0) / res - 0.5).astype(np.float32)
    return cv2.remap(texture, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=background)


def render_paper_image(side: str, terrain=None) -> np.ndarray:
    """The synthetic image of ``side`` (RGB): the terrain seen through the example's camera
    (:func:`render_view`); the 14 points lie on the terrain and are marked at their exact (sub-pixel) positions.
    """
    import cv2

    heights, extent, res = terrain if terrain is not None else paper_terrain()
    tex = terrain_texture(heights, extent, res)
    size = PAPER_IMAGE_SIZE
    R = pe.ROTATION_LEFT if side == "left" else pe.ROTATION_RIGHT
    O = pe.CENTRE_LEFT if side == "left" else pe.CENTRE_RIGHT
    A_inv = np.linalg.inv(PAPER_PIXEL_AFFINITY[side])
    image = render_view(heights, tex, extent, res, R, O, A_inv[:2], (size, size))
    image = (image & 0xF8) | 4  # 5 bits per channel: halves the PNG, invisible in the demo
    role_of = {pid: role for role, pid in pe.BASIC_POINTS.items()}
    shift = 16  # fixed-point drawing: markers centred on the sub-pixel positions
    for pid, xy in paper_pixels(side).items():
        if pid.startswith("O"):
            continue
        centre = tuple(int(round(c * (1 << shift))) for c in xy)
        colour = (220, 20, 20) if pid in role_of else (20, 40, 220)
        cv2.circle(image, centre, 11 << shift, colour, 2, cv2.LINE_AA, shift)
        for dx, dy in ((1, 0), (0, 1)):
            a = (centre[0] - dx * (18 << shift), centre[1] - dy * (18 << shift))
            b = (centre[0] + dx * (18 << shift), centre[1] + dy * (18 << shift))
            cv2.line(image, a, b, colour, 1, cv2.LINE_AA, shift)
        label = f"{pid} ({role_of[pid]})" if pid in role_of else pid
        dy_label = 22 if pid == "11" else -14  # 11 is next to 1
        org = (int(xy[0]) + 16, int(xy[1]) + dy_label)
        cv2.putText(image, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 4, cv2.LINE_AA)
        cv2.putText(image, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 1, cv2.LINE_AA)
    title = f"Brandstaetter (1996), section 4 - {side} image (synthetic)"  # ASCII: the Hershey font has no umlaut
    cv2.rectangle(image, (12, size - 48), (560, size - 14), (245, 245, 245), -1)
    cv2.putText(image, title, (20, size - 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (30, 30, 30), 1, cv2.LINE_AA)
    return image


PAPER_README = """\
# The numerical example of section 4 (Brandstätter 1996)

G. Brandstätter, "Fundamentals of Algebro-Projective Photogrammetry", 1996, section 4: two photographs
of 14 object points (items a, b). The printed image-coordinate table was destroyed by OCR; the image
coordinates are computed from the printed cameras (`apdesk/demo/paper_example.py`).

`left.png` / `right.png` are **synthetic** renderings (1200 × 1200) of a smooth terrain through the
14 points (a thin-plate spline of their heights: hypsometric colours, hill shading, 50 m contours, a
100 m grid, fine seeded texture), ray-traced through the example's cameras, with the 14 points marked
(red: basic points G0 = 1, G1 = 4, G2 = 5, G3 = 2). The pair is a true stereo pair of that terrain. Pixel = a slight affine image of the paper's image coordinates (a
different shear/scale per side, `PAPER_PIXEL_AFFINITY` in `apdesk/demo/build_demo.py`), so the
correlation Z in the basic-point affine system is the paper's (item c) whatever the affinity.

`paper_points.csv` holds the pixel coordinates **unrounded** (Python repr), with the object
coordinates X, Y, Z of item a. Regenerate with `python -m apdesk.demo.build_demo`.
"""


def build_paper(out: Path) -> Project:
    import cv2

    from apdesk.io.points_csv import write_points_csv
    from apdesk.io.project_file import save_project

    folder = out / "paper"
    folder.mkdir(parents=True, exist_ok=True)
    terrain = paper_terrain()
    for side in ("left", "right"):
        rgb = render_paper_image(side, terrain)
        ok, buf = cv2.imencode(".png", rgb[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if not ok:
            raise RuntimeError("PNG encoding failed")
        (folder / f"{side}.png").write_bytes(buf.tobytes())
    (folder / "README.md").write_text(PAPER_README, encoding="utf-8")
    points = paper_points()
    write_points_csv(folder / "paper_points.csv", points)
    project = Project()
    project.replace_points(points)
    project.set_image("left", (folder / "left.png").absolute())
    project.set_image("right", (folder / "right.png").absolute())
    project.settings["title"] = "Brandstätter (1996), section 4 example (synthetic images)"
    project.settings["axis_point"] = [float(v) for v in pe.AXIS_POINT]
    project.settings["fifth_point"] = "13"  # item e: M̄ → M from the basic points 1-4-5-2 and point 13
    save_project(project, folder / "paper.apdesk.json")
    return project


RESOURCES_README = """\
# apdesk demo data

* `demo.apdesk.json` — the project `apdesk --demo` opens: the Merton College I pair (below).
* `merton/` — two real photographs (Oxford VGG, CC BY 3.0, see `merton/ATTRIBUTION.md` and
  `merton/PCV_data_LICENSE.txt`) with 4 basic points, 40 tie points and 6 check points.
* `paper/` — the numerical example of section 4 of Brandstätter (1996) with synthetic images
  (see `paper/README.md`).

All of it is generated by `python -m apdesk.demo.build_demo`; apdesk finds this folder with
`apdesk.demo.resources.resources_dir()` (or the environment variable `APDESK_RESOURCES`).
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Regenerate apdesk's bundled demo data")
    parser.add_argument("--merton-source", type=Path, default=DEFAULT_MERTON_SOURCE)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[2] / "resources")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    build_merton(args.out, args.merton_source)
    build_paper(args.out)
    (args.out / "README.md").write_text(RESOURCES_README, encoding="utf-8")
    total = sum(f.stat().st_size for f in args.out.rglob("*") if f.is_file())
    print(f"wrote {args.out} ({total / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
