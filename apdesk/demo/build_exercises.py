"""(Re)generate the data sets of the exercise sheet (``docs/exercises.md``) in ``resources/exercises/``.

Run from a checkout::

    python -m apdesk.demo.build_exercises [--out resources/exercises]

Every data set is seeded and comes with its truth (``truth.json``); the answers a lecturer checks against are
what apdesk computes on the data (``answers.json``, written here, and quoted in ``docs/exercises.md``;
``tests/test_exercises.py`` recomputes both). The images are rendered by
:func:`apdesk.demo.build_demo.render_view`, the renderer of the paper example's images.

``stereo/``
    Point CSVs of stereo pairs seen by the paper's two cameras (section 4, the same pixel affinities as
    ``resources/paper``): ``noisy_points.csv`` (30 points, 0.5 px noise), ``too_few_points.csv`` (7 points),
    ``coplanar_basis.csv`` (G3 in the plane of G0, G1, G2: a critical configuration of the paper's method),
    and ``normal_pair.csv`` (two vertical photographs with the base along the image x axis: epipoles at
    infinity).
``scan/``
    A scanned aerial photograph (``scan.jpg``, 0.25 mm scanner pixels, the scan turned and sheared), its 8
    fiducial marks (``fiducials_calibration.csv``: the certificate's film coordinates;
    ``fiducials_measured.csv``: measured on the scan), and 10 ground control points (``control.csv``; the
    first is a roof corner 15 m above the ground, the others surveyed flat ground, +-2 cm);
    ``scan.apdesk.json`` opens it for Tools ▸ Single photograph… with the calibration already typed.
``facade/``
    An oblique photograph of a planar facade (``facade.png``) and 8 window corners on it
    (``facade_points.csv``: id,x,y,X,Y in facade metres, X right, Y up).

Nothing here runs on import.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from apdesk.core.fiducials import STANDARD_FIDUCIALS_MM, apply_one_last, scan_affinity
from apdesk.core.resection import project_collinearity
from apdesk.core.rotations import opk_from_rotation, rotation_from_opk, rotation_x, rotation_z
from apdesk.demo import paper_example as pe
from apdesk.demo.build_demo import PAPER_PIXEL_AFFINITY, render_view, terrain_texture

SEED = 2027

# --------------------------------------------------------------------------------------------- stereo
#: Pixel noise of the noisy exercise (per coordinate).
STEREO_NOISE_PX = 0.5


def _paper_pixels(xyz: np.ndarray, side: str, R: np.ndarray | None = None, O: np.ndarray | None = None) -> np.ndarray:
    """Pixels of object points in the synthetic paper images of ``side`` (or of the camera R, O there)."""
    R = R if R is not None else (pe.ROTATION_LEFT if side == "left" else pe.ROTATION_RIGHT)
    O = O if O is not None else (pe.CENTRE_LEFT if side == "left" else pe.CENTRE_RIGHT)
    A = PAPER_PIXEL_AFFINITY[side]
    xy = pe.image_xy(xyz, R, O)
    return xy @ A[:2, :2].T + A[:2, 2]


def _points_csv(rows: list[tuple]) -> str:
    """Point CSV text (id,role,left_x,left_y,right_x,right_y,X,Y,Z) with full-precision numbers."""
    out = ["id,role,left_x,left_y,right_x,right_y,X,Y,Z"]
    for pid, role, left, right, xyz in rows:
        out.append(",".join([pid, role or "", *(repr(float(v)) for v in (*left, *right, *xyz))]))
    return "\n".join(out) + "\n"


def _extra_object_points(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(250, 1750, n), rng.uniform(200, 2300, n), rng.uniform(100, 1000, n)])


def stereo_sets() -> tuple[dict[str, str], dict]:
    """The stereo point CSVs (name -> text) and their truth."""
    rng = np.random.default_rng(SEED)
    role_of = {pid: role for role, pid in pe.BASIC_POINTS.items()}
    order = [pe.BASIC_POINTS[r] for r in ("G0", "G1", "G2", "G3")] + [p for p in pe.OBJECT_XYZ if p not in role_of]
    paper_xyz = np.array([pe.OBJECT_XYZ[p] for p in order])
    extra = _extra_object_points(rng, 16)
    xyz = np.vstack([paper_xyz, extra])
    ids = order + [f"N{k + 1}" for k in range(len(extra))]
    roles = [role_of.get(p) for p in ids]
    left, right = _paper_pixels(xyz, "left"), _paper_pixels(xyz, "right")
    noisy_l = left + rng.normal(0.0, STEREO_NOISE_PX, left.shape)
    noisy_r = right + rng.normal(0.0, STEREO_NOISE_PX, right.shape)
    sets = {"noisy_points.csv": _points_csv(list(zip(ids, roles, noisy_l, noisy_r, xyz))),
            "too_few_points.csv": _points_csv(list(zip(ids[:7], roles[:7], left[:7], right[:7], xyz[:7])))}
    # G3 in the plane of G0, G1, G2: the paper's restriction (2.3) broken
    g0, g1, g2 = paper_xyz[0], paper_xyz[1], paper_xyz[2]
    coplanar = xyz[:14].copy()
    coplanar[3] = g0 + 0.45 * (g1 - g0) + 0.35 * (g2 - g0)
    cl, cr = _paper_pixels(coplanar, "left"), _paper_pixels(coplanar, "right")
    sets["coplanar_basis.csv"] = _points_csv(list(zip(ids[:14], roles[:14], cl, cr, coplanar)))
    # a normal pair: both cameras vertical (R = I looks down), the same height, the base along X (image x)
    O_l, O_r = np.array([500.0, 1250.0, 3700.0]), np.array([1500.0, 1250.0, 3700.0])
    nl = _paper_pixels(xyz, "left", np.eye(3), O_l)
    nr = _paper_pixels(xyz, "left", np.eye(3), O_r)  # one scanner for both photographs
    sets["normal_pair.csv"] = _points_csv(list(zip(ids, roles, nl, nr, xyz)))
    # the true epipoles of the noisy pair: each centre seen in the other photograph
    truth = {
        "noise_px": STEREO_NOISE_PX,
        "epipole_left_px": _paper_pixels(pe.CENTRE_RIGHT[None], "left")[0].tolist(),
        "epipole_right_px": _paper_pixels(pe.CENTRE_LEFT[None], "right")[0].tolist(),
        "noisy_points_exact": {"left": dict(zip(ids, left.tolist())), "right": dict(zip(ids, right.tolist()))},
        "coplanar_G3_xyz": coplanar[3].tolist(),
        "normal_pair_centres": [O_l.tolist(), O_r.tolist()],
    }
    return sets, truth


# --------------------------------------------------------------------------------------------- the scan
SCAN_FOCAL_MM = 152.0
SCAN_SIZE_PX = (960, 960)
SCAN_PIXEL_MM = (0.2500, 0.2490)
SCAN_ROTATION_DEG = 0.6
SCAN_SHEAR_DEG = 0.04
#: The certificate's principal point in the fiducial system [mm].
SCAN_PRINCIPAL_POINT_MM = (0.012, -0.008)
SCAN_GROUND_Z = 270.0
SCAN_EXTENT = (2000.0, 8000.0, 0.0, 6000.0)
SCAN_RESOLUTION = 3.0
#: Measuring noise of the fiducials and control points on the scan [px, per coordinate].
SCAN_MEASURING_NOISE_PX = 0.2
SCAN_ROOF_HEIGHT = 15.0
FILM_HALF_MM = 115.0


def scan_camera() -> dict:
    """The camera of the scanned photograph: M = R3(swing) R1(tilt) R3(azimuth), 1500 m above the ground."""
    M = rotation_z(math.radians(62.0)) @ rotation_x(math.radians(6.5)) @ rotation_z(math.radians(-25.0))
    L = np.array([5050.0, 2980.0, SCAN_GROUND_Z + 1500.0])
    return {"M": M, "L": L, "parameters": np.array([*opk_from_rotation(M), *L])}


def scan_terrain() -> tuple[np.ndarray, tuple, float]:
    """Flat farmland: the ground at 270 m with +-2 m of smooth relief (seeded)."""
    import cv2

    x0, x1, y0, y1 = SCAN_EXTENT
    w, h = int((x1 - x0) / SCAN_RESOLUTION), int((y1 - y0) / SCAN_RESOLUTION)
    rng = np.random.default_rng(SEED + 1)
    coarse = rng.normal(0.0, 1.0, (h // 50 + 2, w // 50 + 2)).astype(np.float32)
    relief = cv2.resize(cv2.GaussianBlur(coarse, (0, 0), 1.5), (w, h), interpolation=cv2.INTER_CUBIC)
    relief *= 2.0 / max(1e-6, float(np.abs(relief).max()))
    return (SCAN_GROUND_Z + relief).astype(np.float32), SCAN_EXTENT, SCAN_RESOLUTION


def _terrain_height(heights: np.ndarray, extent, res: float, xy: np.ndarray) -> np.ndarray:
    """Bilinear height at object X, Y (the renderer's sampling)."""
    x0, _x1, y0, _y1 = extent
    u = (xy[:, 0] - x0) / res - 0.5
    v = (xy[:, 1] - y0) / res - 0.5
    i, j = np.floor(v).astype(int), np.floor(u).astype(int)
    fu, fv = u - j, v - i
    h = heights.astype(np.float64)
    return ((1 - fv) * ((1 - fu) * h[i, j] + fu * h[i, j + 1]) + fv * ((1 - fu) * h[i + 1, j] + fu * h[i + 1, j + 1]))


def scanned_photograph() -> dict:
    """The scanned photograph: image (H, W, 3) RGB, fiducials, control and their truth."""
    import cv2

    rng = np.random.default_rng(SEED + 2)
    cam = scan_camera()
    M, L = cam["M"], cam["L"]
    to_px = scan_affinity(SCAN_PIXEL_MM, math.radians(SCAN_ROTATION_DEG), math.radians(SCAN_SHEAR_DEG), SCAN_SIZE_PX)
    film_from_px = np.linalg.inv(to_px)
    pp = np.array(SCAN_PRINCIPAL_POINT_MM)
    # pixel -> image coordinates about the PP in units of f (the renderer's camera x = -v1/v3)
    image_from_pixel = film_from_px[:2].copy()
    image_from_pixel[:, 2] -= pp
    image_from_pixel /= SCAN_FOCAL_MM
    heights, extent, res = scan_terrain()
    texture = terrain_texture(heights - 240.0, extent, res)  # colours and contours of a low plain
    image = render_view(heights, texture, extent, res, M, L, image_from_pixel, SCAN_SIZE_PX,
                        start_height=SCAN_GROUND_Z)
    # the film border: only the 230 mm format was exposed
    cols, rows = np.meshgrid(np.arange(SCAN_SIZE_PX[0], dtype=float), np.arange(SCAN_SIZE_PX[1], dtype=float))
    fx = film_from_px[0, 0] * cols + film_from_px[0, 1] * rows + film_from_px[0, 2]
    fy = film_from_px[1, 0] * cols + film_from_px[1, 1] * rows + film_from_px[1, 2]
    image[(np.abs(fx) > FILM_HALF_MM) | (np.abs(fy) > FILM_HALF_MM)] = (18, 18, 18)
    # control: 10 points over the format, the ground height from the terrain; the first on a roof
    film_spots = np.array([[-70.0, 60.0], [75.0, 80.0], [85.0, -70.0], [-80.0, -85.0], [5.0, 95.0],
                           [95.0, 10.0], [0.0, -95.0], [-95.0, 0.0], [-35.0, -30.0], [40.0, 35.0]])
    rays = np.column_stack([film_spots - pp, np.full(len(film_spots), -SCAN_FOCAL_MM)]) @ M
    xy = L[:2] + (SCAN_GROUND_Z - L[2]) / rays[:, 2:3] * rays[:, :2]
    xyz = np.column_stack([xy, _terrain_height(heights, extent, res, xy)])
    xyz[0, 2] += SCAN_ROOF_HEIGHT
    film = project_collinearity(xyz, cam["parameters"], SCAN_FOCAL_MM) + pp
    control_px = apply_one_last(to_px, film)
    fid_ids = list(STANDARD_FIDUCIALS_MM)
    fid_film = np.array(list(STANDARD_FIDUCIALS_MM.values()))
    fid_px = apply_one_last(to_px, fid_film)
    shift = 16
    for k, (x, y) in enumerate(control_px):  # ground targets (white discs, a black cross), the roof one too
        c = (int(round(x * (1 << shift))), int(round(y * (1 << shift))))
        cv2.circle(image, c, 5 << shift, (250, 250, 250), -1, cv2.LINE_AA, shift)
        for dx, dy in ((1, 0), (0, 1)):
            cv2.line(image, (c[0] - dx * (5 << shift), c[1] - dy * (5 << shift)),
                     (c[0] + dx * (5 << shift), c[1] + dy * (5 << shift)), (0, 0, 0), 1, cv2.LINE_AA, shift)
        cv2.putText(image, f"C{k + 1}", (int(x) + 8, int(y) - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 60), 1,
                    cv2.LINE_AA)
    for fid, (x, y) in zip(fid_ids, fid_px):  # fiducial marks: a white cross in a ring on the dark border
        c = (int(round(x * (1 << shift))), int(round(y * (1 << shift))))
        cv2.circle(image, c, 9 << shift, (230, 230, 230), 1, cv2.LINE_AA, shift)
        for dx, dy in ((1, 0), (0, 1)):
            cv2.line(image, (c[0] - dx * (6 << shift), c[1] - dy * (6 << shift)),
                     (c[0] + dx * (6 << shift), c[1] + dy * (6 << shift)), (255, 255, 255), 1, cv2.LINE_AA, shift)
    # the survey: ground points +-2 cm; the measurements on the scan: 0.2 px
    surveyed = xyz.copy()
    surveyed[1:, 2] += rng.uniform(-0.02, 0.02, len(xyz) - 1)
    measured_control = control_px + rng.normal(0.0, SCAN_MEASURING_NOISE_PX, control_px.shape)
    measured_fid = fid_px + rng.normal(0.0, SCAN_MEASURING_NOISE_PX, fid_px.shape)
    return {
        "image": image, "to_px": to_px, "camera": cam, "control_ids": [f"C{k + 1}" for k in range(len(xyz))],
        "control_xyz": xyz, "control_surveyed": surveyed, "control_px": control_px,
        "control_measured": measured_control, "fiducial_ids": fid_ids, "fiducial_film": fid_film,
        "fiducial_px": fid_px, "fiducial_measured": measured_fid,
    }


def scan_project_text(scan: dict) -> str:
    """A project with the scan as its left photograph, ready for Tools ▸ Single photograph…: f = 152 mm, the
    fiducials' calibrated film coordinates (not yet measured), affine interior orientation, the certificate's
    principal point; no control yet (import ``control.csv`` or click the targets)."""
    from apdesk.io.project_file import project_json_text
    from apdesk.project.model import Project
    from apdesk.project.single_photo import SINGLE_PHOTO_SECTION, Fiducial, SinglePhotoState

    folder = Path("/exercises/scan")  # only the relative image path is kept
    project = Project()
    project.set_image("left", folder / "scan.jpg")
    project.settings["title"] = "Exercise 8: a scanned aerial photograph with 8 fiducial marks"
    state = SinglePhotoState(side="left", focal_mm=SCAN_FOCAL_MM, pixel_size_mm=SCAN_PIXEL_MM[0],
                             principal_point_px=((SCAN_SIZE_PX[0] - 1) / 2.0, (SCAN_SIZE_PX[1] - 1) / 2.0),
                             fiducials=tuple(Fiducial(i, None, tuple(f)) for i, f in
                                             zip(scan["fiducial_ids"], scan["fiducial_film"].tolist())),
                             interior="affine", principal_point_film_mm=SCAN_PRINCIPAL_POINT_MM)
    project.extra_sections[SINGLE_PHOTO_SECTION] = state.to_section()
    return project_json_text(project, folder / "scan.apdesk.json")


# --------------------------------------------------------------------------------------------- the facade
FACADE_SIZE_M = (24.0, 15.0)
FACADE_RESOLUTION = 0.02
FACADE_IMAGE = (900, 600)
FACADE_PRINCIPAL_DISTANCE_PX = 760.0
WINDOW_SIZE_M = (1.2, 1.6)


def facade_windows() -> list[tuple[float, float]]:
    """Lower left corners (X, Y) [m] of the facade's windows: 6 bays x 3 floors."""
    return [(2.0 + 3.6 * bay, 1.6 + 4.4 * floor) for floor in range(3) for bay in range(6)]


def facade_texture() -> np.ndarray:
    """The facade as a texture (rows = Y up from the bottom edge, 0.02 m cells): plaster, windows, a cornice."""
    import cv2

    w, h = int(FACADE_SIZE_M[0] / FACADE_RESOLUTION), int(FACADE_SIZE_M[1] / FACADE_RESOLUTION)
    rng = np.random.default_rng(SEED + 3)
    tex = np.full((h, w, 3), (196, 178, 150), np.float32)
    tex *= (1.0 + 0.05 * cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 2.0))[..., None]

    def box(x0, y0, x1, y1, colour):
        r0, r1 = int(y0 / FACADE_RESOLUTION), int(y1 / FACADE_RESOLUTION)
        c0, c1 = int(x0 / FACADE_RESOLUTION), int(x1 / FACADE_RESOLUTION)
        tex[r0:r1, c0:c1] = colour

    ww, wh = WINDOW_SIZE_M
    for x, y in facade_windows():
        box(x - 0.1, y - 0.1, x + ww + 0.1, y + wh + 0.1, (245, 245, 240))  # frame
        box(x, y, x + ww, y + wh, (60, 80, 100))  # glass
        box(x + ww / 2 - 0.04, y, x + ww / 2 + 0.04, y + wh, (245, 245, 240))  # mullion
    box(0.0, 14.2, FACADE_SIZE_M[0], 14.6, (150, 130, 110))  # cornice
    box(0.0, 0.0, FACADE_SIZE_M[0], 0.5, (120, 110, 100))  # plinth
    return np.clip(tex, 0, 255).astype(np.uint8)


def facade_camera() -> tuple[np.ndarray, np.ndarray]:
    """Camera looking at the facade (the plane Z = 0, Y up) from 26 m, turned 38 deg to the left, raised."""
    M = rotation_from_opk(math.radians(-8.0), math.radians(38.0), 0.0)
    centre = np.array([12.0, 7.5, 0.0])
    axis = M.T @ np.array([0.0, 0.0, -1.0])
    return M, centre - 26.0 * axis


def facade_pixels(M: np.ndarray, O: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixels of facade points (X, Y) [m] in the facade photograph."""
    X = np.column_stack([xy, np.zeros(len(xy))])
    v = (X - O) @ M.T
    c = FACADE_PRINCIPAL_DISTANCE_PX
    cx, cy = (FACADE_IMAGE[0] - 1) / 2.0, (FACADE_IMAGE[1] - 1) / 2.0
    return np.column_stack([cx + c * (-v[:, 0] / v[:, 2]), cy - c * (-v[:, 1] / v[:, 2])])


def facade_photograph() -> dict:
    rng = np.random.default_rng(SEED + 4)
    M, O = facade_camera()
    c = FACADE_PRINCIPAL_DISTANCE_PX
    cx, cy = (FACADE_IMAGE[0] - 1) / 2.0, (FACADE_IMAGE[1] - 1) / 2.0
    image_from_pixel = np.array([[1 / c, 0.0, -cx / c], [0.0, -1 / c, cy / c]])
    tex = facade_texture()
    heights = np.zeros(tex.shape[:2], np.float32)
    extent = (0.0, FACADE_SIZE_M[0], 0.0, FACADE_SIZE_M[1])
    image = render_view(heights, tex, extent, FACADE_RESOLUTION, M, O, image_from_pixel, FACADE_IMAGE,
                        start_height=0.0, background=(150, 175, 205), iterations=2)
    ww, wh = WINDOW_SIZE_M
    corners, ids = [], []
    for k in (0, 5, 12, 17):  # outer windows of the lowest and the top floor
        x, y = facade_windows()[k]
        corners += [(x, y), (x + ww, y + wh)]
        ids += [f"W{k + 1}a", f"W{k + 1}b"]
    corners = np.array(corners)
    px = facade_pixels(M, O, corners)
    return {"image": image, "ids": ids, "xy": corners, "px": px,
            "measured": px + rng.normal(0.0, 0.3, px.shape), "M": M, "O": O}


# --------------------------------------------------------------------------------------------- writing
def _csv(header: str, ids, rows) -> str:
    return header + "\n" + "".join(",".join([i, *(repr(float(v)) for v in r)]) + "\n" for i, r in zip(ids, rows))


def data_files() -> dict[str, bytes]:
    """Every file of the exercise data (relative path -> bytes), images included."""
    import cv2

    files: dict[str, bytes] = {}
    sets, stereo_truth = stereo_sets()
    for name, text in sets.items():
        files[f"stereo/{name}"] = text.encode()
    files["stereo/truth.json"] = (json.dumps(stereo_truth, indent=1) + "\n").encode()

    scan = scanned_photograph()
    ok, buf = cv2.imencode(".jpg", scan["image"][..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 88])
    assert ok
    files["scan/scan.jpg"] = buf.tobytes()
    files["scan/fiducials_calibration.csv"] = _csv("id,film_x,film_y", scan["fiducial_ids"], scan["fiducial_film"]).encode()
    files["scan/fiducials_measured.csv"] = _csv("id,x,y,film_x,film_y", scan["fiducial_ids"],
                                                np.column_stack([scan["fiducial_measured"], scan["fiducial_film"]])).encode()
    files["scan/control.csv"] = _csv("id,x,y,X,Y,Z", scan["control_ids"],
                                     np.column_stack([scan["control_measured"], scan["control_surveyed"]])).encode()
    cam = scan["camera"]
    scan_truth = {
        "focal_mm": SCAN_FOCAL_MM, "principal_point_film_mm": list(SCAN_PRINCIPAL_POINT_MM),
        "omega_phi_kappa_deg": np.degrees(cam["parameters"][:3]).tolist(), "XL_YL_ZL": cam["L"].tolist(),
        "scanner_pixel_mm": list(SCAN_PIXEL_MM), "scan_rotation_deg": SCAN_ROTATION_DEG,
        "scan_shear_deg": SCAN_SHEAR_DEG, "film_to_pixel": scan["to_px"].tolist(),
        "fiducial_px_exact": dict(zip(scan["fiducial_ids"], scan["fiducial_px"].tolist())),
        "control_px_exact": dict(zip(scan["control_ids"], scan["control_px"].tolist())),
        "control_xyz_exact": dict(zip(scan["control_ids"], scan["control_xyz"].tolist())),
        "measuring_noise_px": SCAN_MEASURING_NOISE_PX, "roof_point": scan["control_ids"][0],
        "roof_height_m": SCAN_ROOF_HEIGHT,
    }
    files["scan/truth.json"] = (json.dumps(scan_truth, indent=1) + "\n").encode()
    files["scan/scan.apdesk.json"] = scan_project_text(scan).encode()

    facade = facade_photograph()
    ok, buf = cv2.imencode(".png", facade["image"][..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])
    assert ok
    files["facade/facade.png"] = buf.tobytes()
    files["facade/facade_points.csv"] = _csv("id,x,y,X,Y", facade["ids"],
                                             np.column_stack([facade["measured"], facade["xy"]])).encode()
    facade_truth = {"window_size_m": list(WINDOW_SIZE_M), "windows_lower_left": facade_windows(),
                    "points_px_exact": dict(zip(facade["ids"], facade["px"].tolist())),
                    "camera_centre": facade["O"].tolist(), "principal_distance_px": FACADE_PRINCIPAL_DISTANCE_PX}
    files["facade/truth.json"] = (json.dumps(facade_truth, indent=1) + "\n").encode()
    files["README.md"] = README.encode()
    return files


README = """\
# Exercise data (docs/exercises.md)

Generated by `python -m apdesk.demo.build_exercises` (seeded: the same bytes every time); each folder has
its `truth.json`, and `answers.json` holds what apdesk computes on the data (the answers of the sheet;
`tests/test_exercises.py` recomputes them).

* `stereo/` — point CSVs of the paper's stereo pair: 0.5 px noise, too few points, G3 in the plane of
  G0 G1 G2, and a normal pair (epipoles at infinity).
* `scan/` — a scanned aerial photograph with 8 fiducial marks, their calibration, and 10 control points
  (`apdesk scan/scan.apdesk.json`, then Tools ▸ Single photograph…).
* `facade/` — an oblique photograph of a planar facade with 8 window corners.
"""


#: The commands of the sheet: answer key -> arguments of ``apdesk`` (paths relative to resources/exercises,
#: ``{out}`` a scratch folder), and the values quoted as the answer: name -> (path in the JSON output, decimals).
EXERCISE_COMMANDS: dict[str, tuple[list[str], dict[str, tuple[tuple, int]]]] = {
    "paper": (["solve", "--points", "../paper/paper_points.csv", "--json"],
              {"z11": (("Z", 1, 1), 8), "z12": (("Z", 1, 2), 8), "z21": (("Z", 2, 1), 8), "z22": (("Z", 2, 2), 8)}),
    "merton": (["solve", "../merton/merton.apdesk.json", "--json"],
               {"rms_epipolar_px": (("rms_epipolar_px",), 3), "sigma0_px": (("estimator", "sigma0_px"), 3)}),
    "noisy": (["solve", "--points", "stereo/noisy_points.csv", "--json"],
              {"sigma0_px": (("estimator", "sigma0_px"), 3), "dof": (("estimator", "dof"), 0),
               "epipole_left_x": (("epipole_left", "pixel", 0), 1), "epipole_left_y": (("epipole_left", "pixel", 1), 1),
               "epipole_right_x": (("epipole_right", "pixel", 0), 1),
               "epipole_right_y": (("epipole_right", "pixel", 1), 1)}),
    "noisy_linear": (["solve", "--points", "stereo/noisy_points.csv", "--estimator", "linear", "--json"],
                     {"rms_epipolar_px": (("rms_epipolar_px",), 3),
                      "epipole_left_x": (("epipole_left", "pixel", 0), 1)}),
    "too_few": (["solve", "--points", "stereo/too_few_points.csv", "--json"], {"code": (("error", "code"), None)}),
    "coplanar": (["solve", "--points", "stereo/coplanar_basis.csv", "--json"], {"code": (("error", "code"), None)}),
    "infinity": (["solve", "--points", "stereo/normal_pair.csv", "--json"],
                 {"left_at_infinity": (("epipole_left", "at_infinity"), None),
                  "right_at_infinity": (("epipole_right", "at_infinity"), None)}),
    "method_33": (["solve", "--points", "stereo/noisy_points.csv", "--method", "3.3", "--json"],
                  {"z_N": (("normal_case", "z_N"), 6)}),
    "method_32": (["solve", "--points", "stereo/noisy_points.csv", "--method", "3.2", "--json"],
                  {"z_N": (("normal_case", "z_N"), 6)}),
    "paper_33": (["solve", "--points", "../paper/paper_points.csv", "--method", "3.3", "--json"],
                 {"z_N": (("normal_case", "z_N"), 6)}),
    "paper_32": (["solve", "--points", "../paper/paper_points.csv", "--method", "3.2", "--json"],
                 {"z_N": (("normal_case", "z_N"), 6)}),
    "scan": (["resect", "--points", "scan/control.csv", "--focal", "152", "--fiducials", "scan/fiducials_measured.csv",
              "--principal-point-film", "0.012,-0.008", "--json"],
             {"fiducial_rms_um": (("interior_orientation", "rms_um"), 1),
              "pixel_x_um": (("interior_orientation", "pixel_size_um", 0), 2),
              "pixel_y_um": (("interior_orientation", "pixel_size_um", 1), 2),
              "rotation_deg": (("interior_orientation", "rotation_deg"), 3),
              "plane_points": (("plane", "ids"), None),
              "omega_deg": (("refined", "omega_deg"), 3), "phi_deg": (("refined", "phi_deg"), 3),
              "kappa_deg": (("refined", "kappa_deg"), 3), "XL": (("refined", "XL"), 1), "YL": (("refined", "YL"), 1),
              "ZL": (("refined", "ZL"), 1), "sigma_ZL": (("refined", "sigma", "ZL"), 1),
              "tilt_deg": (("note_quantities", "t", "value"), 3), "f_p": (("note_quantities", "f_p", "value"), 1)}),
    "scan_first_row_plane": (["resect", "--points", "scan/control.csv", "--focal", "152", "--fiducials",
                              "scan/fiducials_measured.csv", "--principal-point-film", "0.012,-0.008",
                              "--plane-points", "C1,C2,C3,C4", "--json"],
                             {"ZL": (("refined", "ZL"), 1)}),
    "facade": (["rectify", "--image", "facade/facade.png", "--points", "facade/facade_points.csv", "--gsd", "0.02",
                "--out", "{out}/facade_rectified.png", "--json"],
               {"rms_object_m": (("rms_object",), 3), "rms_pixels": (("rms_pixels",), 2),
                "width_px": (("size", 0), 0), "height_px": (("size", 1), 0)}),
}


def answer_value(output: dict, path: tuple):
    """The value at ``path`` (keys and indices) of a command's JSON output."""
    value = output
    for key in path:
        value = value[key]
    return value


def answers(folder: Path) -> dict:
    """What apdesk computes on the data in ``folder``: key -> {"exit": code, name: value} (the sheet's answers).

    Each command runs as ``python -m apdesk`` in ``folder`` (exactly what a student types).
    """
    import os
    import subprocess
    import tempfile

    here = str(Path(__file__).resolve().parents[2])  # this apdesk, whatever is installed
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])])}
    out: dict = {}
    with tempfile.TemporaryDirectory() as scratch:
        for key, (argv, wanted) in EXERCISE_COMMANDS.items():
            args = [a.replace("{out}", scratch) for a in argv]
            run = subprocess.run([sys.executable, "-m", "apdesk", *args], cwd=folder, capture_output=True, text=True,
                                 env=env)
            data = json.loads(run.stdout)
            out[key] = {"exit": run.returncode, **{name: answer_value(data, path) for name, (path, _d) in wanted.items()}}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Regenerate the exercise data of docs/exercises.md")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[2] / "resources" / "exercises")
    args = parser.parse_args(argv)
    for name, data in data_files().items():
        path = args.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    (args.out / "answers.json").write_text(json.dumps(answers(args.out), indent=1) + "\n", encoding="utf-8")
    total = sum(f.stat().st_size for f in args.out.rglob("*") if f.is_file())
    print(f"wrote {args.out} ({total / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
