"""Plane rectification of a photograph (paper 1.6): image + world file for GIS.

A photograph of a plane object is related to the plane by a regular 2-D projectivity
(Eq. 1.6.5): from >= 4 control points (pixel x, y -> object X, Y) it is fixed exactly
(4 points, the paper's construction) or by normalised least squares (more points). The
rectified image is resampled (``cv2.warpPerspective``, bilinear) on a north-up grid of
ground sample distance ``gsd`` and written together with a world file:

* lines ``A, D, B, E, C, F`` = ``gsd, 0, 0, -gsd, X of the centre of the upper-left
  pixel, Y of the centre of the upper-left pixel`` (the ESRI world-file convention);
* extension ``.pgw`` for PNG, ``.tfw`` for TIFF, ``.jgw`` for JPEG (first + last letter + w).

Pixel coordinates follow :mod:`apdesk.core.conventions` (x right, y down, integers at
pixel centres). Object X right (east), Y up (north). The geometry (the projectivity from the
control points, the extent covered, the north-up grid) is in :mod:`apdesk.core.rectification`;
this module resamples and writes.
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apdesk.core.projectivity import Outcome, apply_projectivity, line_segment_in_rectangle, one_last, vanishing_lines
from apdesk.core.rectification import north_up_grid, output_extent, plane_projectivity_from_control

logger = logging.getLogger(__name__)

#: Largest output accepted [pixels]; beyond that the GSD is probably a typo.
MAX_OUTPUT_PIXELS = 200_000_000


@dataclass
class Rectification(Outcome):
    """A rectified image on a north-up grid; tests False on failure.

    Attributes
    ----------
    image : ndarray, (H, W) or (H, W, C)
        The rectified pixels (same dtype as the input; 0 outside the photograph).
    gsd : float
        Ground sample distance [object units per pixel].
    upper_left : (float, float)
        Object X, Y of the *centre* of the upper-left output pixel.
    M_star : ndarray, shape (3, 3)
        Photograph pixels -> object plane, 1-first.
    residuals_object : ndarray, shape (N, 2)
        Known minus transformed control coordinates [object units].
    residuals_pixels : ndarray, shape (N, 2)
        Measured minus back-projected image coordinates [pixels].
    vanishing_line : ndarray, shape (3,)
        The line of the photograph mapped to the plane's infinity, ``l0 + l1 x + l2 y = 0``
        (pixels, 1-first), i.e. the horizon of the plane (1.6.4 / first row of M_star).
    vanishing_segment : ndarray (2, 2) or None
        Its part inside the photograph, None when it is out of view.
    """

    image: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.uint8))
    gsd: float = 0.0
    upper_left: tuple[float, float] = (0.0, 0.0)
    M_star: np.ndarray = field(default_factory=lambda: np.eye(3))
    residuals_object: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    residuals_pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    vanishing_line: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vanishing_segment: np.ndarray | None = None

    @property
    def world_file(self) -> tuple[float, float, float, float, float, float]:
        """``(A, D, B, E, C, F)``."""
        return (self.gsd, 0.0, 0.0, -self.gsd, self.upper_left[0], self.upper_left[1])

    @property
    def rms_object(self) -> float:
        return float(np.sqrt(np.mean(np.sum(self.residuals_object**2, axis=1)))) if len(self.residuals_object) else 0.0

    @property
    def rms_pixels(self) -> float:
        return float(np.sqrt(np.mean(np.sum(self.residuals_pixels**2, axis=1)))) if len(self.residuals_pixels) else 0.0


def rectify_plane(
    image: np.ndarray,
    pixel_xy: np.ndarray,
    object_xy: np.ndarray,
    gsd: float,
    extent: tuple[float, float, float, float] | None = None,
) -> Rectification:
    """Rectify a photograph of a plane into object coordinates at ``gsd``.

    Parameters
    ----------
    image : ndarray, (H, W) or (H, W, C), uint8 / uint16 / float32
    pixel_xy : ndarray, shape (N, 2)
        Control points in the photograph [pixels], N >= 4, no three collinear.
    object_xy : ndarray, shape (N, 2)
        Their plane coordinates (X east, Y north).
    gsd : float
        Output pixel size [object units]; > 0.
    extent : (xmin, ymin, xmax, ymax), optional
        Output area; default: what the photograph covers (see :func:`output_extent`).

    Returns
    -------
    Rectification
        Tests False with ``bad_gsd``, ``too_few_points``, ``collinear_points``,
        ``degenerate_configuration``, ``output_too_large`` or ``bad_input``.
    """
    import cv2

    try:
        gsd = float(gsd)
    except (TypeError, ValueError):
        return Rectification.failed("bad_gsd", f"the ground sample distance must be a number, got {gsd!r}")
    if not (np.isfinite(gsd) and gsd > 0):
        return Rectification.failed("bad_gsd", f"the ground sample distance must be positive, got {gsd}")
    img = np.asarray(image)
    if img.ndim not in (2, 3) or img.shape[0] < 1 or img.shape[1] < 1:
        return Rectification.failed("bad_input", f"not an image array: shape {img.shape}")
    height, width = img.shape[:2]
    px = np.asarray(pixel_xy, float).reshape(-1, 2)
    ob = np.asarray(object_xy, float).reshape(-1, 2)
    fit = plane_projectivity_from_control(px, ob)
    if not fit:
        return Rectification.failed(fit.error_code, fit.error_message)
    M_star = fit.M_star
    cols, rows, upper_left, G = north_up_grid(
        extent if extent is not None else output_extent(M_star, width, height, ob), gsd)
    if cols * rows > MAX_OUTPUT_PIXELS or cols > 32000 or rows > 32000:
        return Rectification.failed(
            "output_too_large",
            f"the rectified image would be {float(cols):.6g} x {float(rows):.6g} pixels; choose a larger ground "
            f"sample distance than {gsd:g}",
        )
    if cols < 1 or rows < 1:
        return Rectification.failed("bad_input", "the output extent is empty")
    photo_to_output = np.linalg.solve(G, M_star)
    work = img.astype(np.float32) if img.dtype not in (np.uint8, np.uint16, np.float32) else img
    out = cv2.warpPerspective(
        work, one_last(photo_to_output), (cols, rows), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    back = apply_projectivity(np.linalg.inv(M_star), ob)
    g_photo, _ = vanishing_lines(M_star)
    return Rectification(
        ok=True,
        image=out,
        gsd=gsd,
        upper_left=upper_left,
        M_star=M_star,
        residuals_object=fit.residuals,
        residuals_pixels=px - back,
        vanishing_line=g_photo / np.linalg.norm(g_photo),
        vanishing_segment=line_segment_in_rectangle(g_photo, width, height),
    )


def world_file_path(image_path: str | os.PathLike) -> Path:
    """``x.png`` -> ``x.pgw``, ``x.tif`` -> ``x.tfw``, ``x.jpg`` -> ``x.jgw``."""
    p = Path(image_path)
    ext = p.suffix.lstrip(".").lower()
    if len(ext) < 2:
        return p.with_suffix(".wld")
    return p.with_suffix("." + ext[0] + ext[-1] + "w")


def world_file_text(rect: Rectification) -> str:
    """The six lines A, D, B, E, C, F (full precision, ``repr`` of floats)."""
    return "".join(f"{float(v)!r}\n" for v in rect.world_file)


def write_rectification(path: str | os.PathLike, rect: Rectification) -> tuple[Path, Path]:
    """Write the rectified image and its world file, each atomically.

    The image format follows the extension (PNG, TIFF, JPEG, ...); colour arrays are
    RGB (as :func:`apdesk.io.load_image` gives them); 16-bit data stay 16-bit in PNG / TIFF
    and keep their high byte in JPEG. Returns ``(image_path, world_path)``.

    Raises
    ------
    ValueError
        When the extension is not an image format OpenCV can write, or the image or world file
        name is a directory.
    OSError
        When the files cannot be written (the old files are then untouched).
    """
    import cv2

    target = Path(path)
    data = rect.image
    if data.ndim == 3 and data.shape[2] == 3:
        data = cv2.cvtColor(data, cv2.COLOR_RGB2BGR)
    if data.dtype == np.float32 and target.suffix.lower() not in (".tif", ".tiff"):
        data = np.clip(data, 0, 255).astype(np.uint8)
    if data.dtype == np.uint16 and target.suffix.lower() in (".jpg", ".jpeg"):
        data = (data >> 8).astype(np.uint8)  # JPEG is 8-bit: keep the high byte
    try:
        ok, encoded = cv2.imencode(target.suffix or ".png", data)
    except cv2.error:
        ok = False
    if not ok:
        raise ValueError(
            f"{target}: cannot write a {data.dtype} image with extension {target.suffix!r} "
            "(use .png or .tif; .jpg takes 8-bit images only)"
        )
    world = world_file_path(target)
    for out_path in (target, world):
        if out_path.is_dir():
            raise ValueError(f"{out_path}: is a directory; choose another output file name")
    # both files complete under temporary names first, then two renames: an image never lacks its world file
    directory = target.parent if str(target.parent) else Path(".")
    temps: list[str] = []
    try:
        for content, final in ((encoded.tobytes(), target), (world_file_text(rect).encode("utf-8"), world)):
            fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=directory)
            temps.append(tmp)
            with os.fdopen(fd, "wb") as fh:
                fh.write(content)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o644)
        os.replace(temps[1], world)
        os.replace(temps[0], target)
    except BaseException:
        for tmp in temps:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        raise
    logger.info("rectified image written: %s (%d x %d, gsd %g) with %s", target, rect.image.shape[1],
                rect.image.shape[0], rect.gsd, world.name)
    return target, world
