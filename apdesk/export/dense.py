"""Dense disparity, point cloud and surface model of a solved pair, once for every caller (CLI, dialog, bench).

The steps (``apdesk dense`` and Tools ▸ Dense model… are thin callers of :func:`run_dense`):

1. :func:`plan_dense` — the verified normal-case pair of the export (:func:`apdesk.export.pipeline.plan_export`:
   the same solve, guards and refusals as ``apdesk export``), its parallax model
   (:func:`apdesk.export.dense_model.parallax_model_of_pair`: ``(1, point) ∝ M (1, col, row, p)``, 3.4.1 with
   3.2.3, 2.3.4, and with ≥ 5 control points the projectivity of 1.5), the working scale (``max_pixels``) and the
   disparity range: the measured points' parallaxes with a margin.
2. The normal-case images (:func:`apdesk.export.resample.warp_to_normal_case`, the export's resampler), then
   :func:`match_normal_case_pair` — OpenCV's semi-global matching (``cv2.StereoSGBM``, 3-way mode) in horizontal
   strips with overlapping rows (memory bounded by the strip, not the image), once left → right and once on the
   mirrored pair for the right image's disparity; a left-right consistency check and the overlap of both images
   give the mask.
3. :func:`write_dense` — every pixel that passed becomes a point (one 4 × 4 product per strip, no per-pixel
   Python), streamed into ``points.ply``; with control the points are binned into a regular grid in object X, Y
   (``dsm.tif``, ``dsm.tfw``, ``dsm_hillshade.png``); ``dense.json`` says what frame the coordinates are in and
   how they were derived. All files are written all-or-nothing through the export's journaled commit
   (:class:`apdesk.export.writer.OutputSet`), never over an input.

Files (:data:`DISPARITY_NAMES`, :data:`SURFACE_NAMES`, :data:`DENSE_JSON`):

``disparity.tif``
    float32, the x-parallax ``p = col' − col''`` of every pixel of the left normal-case image at the working scale
    [working px]; :data:`NODATA` (−9999, also in the GDAL_NODATA tag) where the mask is not :data:`MASK_VALID`.
``disparity_mask.png``
    uint8 codes: :data:`MASK_OUTSIDE` 0 (not in both images), :data:`MASK_NO_MATCH` 50 (SGBM found no unique
    match), :data:`MASK_INCONSISTENT` 100 (left-right check failed), :data:`MASK_NOT_FINITE` 150 (maps to
    infinity), :data:`MASK_VALID` 255.
``disparity_preview.png``
    colour-mapped disparity (turbo, 2nd–98th percentile), black where invalid; at most 2048 px a side.
``points.ply``
    binary little-endian, ``float64 x y z`` + ``uchar red green blue`` (the left image's colours), one vertex per
    valid pixel, in the frame of ``dense.json``.
``dsm.tif`` + ``dsm.tfw`` + ``dsm_hillshade.png`` (with control)
    float32 heights Z, mean of the points in each cell, rows from north (max Y) down, :data:`NODATA` where empty;
    the world file gives the cell centres; hillshade from the north-west at 45°.
``dense.json``
    ``{"ok", "frame": "model" | "object", "points", "coverage", "cell", "nodata", "disparity": {...},
    "parallax_to_points", "derivation", ...}`` — ``parallax_to_points`` is the 4 × 4 matrix (1-first) taking
    ``(1, col, row, p)`` of ``disparity.tif`` to ``(1, x, y, z)`` of ``points.ply``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Callable

import cv2
import numpy as np

from apdesk.core.parallax import ParallaxModel
from apdesk.export.dense_model import measured_parallaxes, parallax_model_of_pair
from apdesk.export.normal_case_pair import MAX_VERTICAL_PARALLAX_RMS, NormalCasePair
from apdesk.export.pipeline import ExportInputs, ExportOptions, ExportRefused, ImageSize, check_output_dir, \
    inputs_record, plan_export
from apdesk.export.resample import ExportCancelled, scaled_homography, warp_to_normal_case
from apdesk.export.writer import OutputSet

logger = logging.getLogger(__name__)

DENSE_JSON = "dense.json"
DISPARITY_NAMES = ["disparity.tif", "disparity_mask.png", "disparity_preview.png", "points.ply"]
SURFACE_NAMES = ["dsm.tif", "dsm.tfw", "dsm_hillshade.png"]

#: The value of a pixel without disparity / a cell without height in the float32 TIFFs.
NODATA = -9999.0
#: TIFF tag of the nodata value as GDAL reads it (ASCII).
GDAL_NODATA_TAG = 42113

MASK_OUTSIDE, MASK_NO_MATCH, MASK_INCONSISTENT, MASK_NOT_FINITE, MASK_VALID = 0, 50, 100, 150, 255
MASK_CODES = {"outside": MASK_OUTSIDE, "no_match": MASK_NO_MATCH, "inconsistent": MASK_INCONSISTENT,
              "not_finite": MASK_NOT_FINITE, "valid": MASK_VALID}

#: Local standard deviation [grey levels, 7 x 7] below which a pixel is not textured (the coverage's denominator).
TEXTURE_MIN_STD = 2.0
#: The coverage is counted on every this many rows (a sample: the statistic, not the products).
TEXTURE_ROW_STEP = 4
#: A pixel without disparity in the matcher's fixed point (16 p, int16).
INVALID_FIXED = np.iinfo(np.int16).min
#: Largest side of the disparity preview [px].
PREVIEW_MAX_SIDE = 2048
#: Rows per strip of the float32 TIFFs (written strip by strip).
TIFF_STRIP_ROWS = 256
#: Rows per strip of the point and surface passes (bounded transient memory).
POINT_STRIP_ROWS = 128
#: The default cell of the surface model in ground sampling distances (about four points per cell).
CELL_PER_GSD = 2.0
#: A surface model may have at most this many cells per valid point (else ``--cell`` is far too small).
MAX_CELLS_PER_POINT = 16

PLY_VERTEX = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])

Progress = Callable[[float, str], None]


@dataclass(frozen=True)
class DenseOptions:
    """The choices of one dense run (the CLI's options, the dialog's boxes).

    ``cell``: surface-model cell size in object units (None: from the ground sampling distance);
    ``max_pixels``: match at a reduced scale so that the normal-case image has at most that many pixels;
    ``margin_px``: added on both sides of the measured points' parallax range (at least 15 % of it);
    ``lr_tolerance_px``: largest left-right disagreement of a valid pixel. The rest as
    :class:`apdesk.export.pipeline.ExportOptions`.
    """

    method: str | None = None
    cell: float | None = None
    max_pixels: int | None = None
    block_size: int = 5
    margin_px: float = 8.0
    lr_tolerance_px: float = 1.0
    strip_rows: int = 1024
    overlap_rows: int = 24
    frame: str = "overlap"
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS
    protected_dirs: tuple[Path, ...] = ()
    allow_suspicious_points: bool = False

    def output_names(self) -> list[str]:
        """Every file a dense run may write (the guards check them all), ``dense.json`` last."""
        return DISPARITY_NAMES + SURFACE_NAMES + [DENSE_JSON]

    def check(self) -> None:
        """Raise :class:`ExportRefused` (``bad_arguments``) for an unusable option."""
        if self.cell is not None and not (math.isfinite(self.cell) and self.cell > 0):
            raise ExportRefused("bad_arguments", "the cell size must be a positive number (object units)")
        if self.max_pixels is not None and not self.max_pixels >= 10_000:
            raise ExportRefused("bad_arguments", "--max-pixels must be at least 10000")
        if self.block_size not in (3, 5, 7, 9, 11):
            raise ExportRefused("bad_arguments", "the block size must be 3, 5, 7, 9 or 11")
        if not (math.isfinite(self.margin_px) and self.margin_px >= 0 and self.lr_tolerance_px > 0):
            raise ExportRefused("bad_arguments", "the parallax margin and left-right tolerance must be positive")
        if not (self.strip_rows >= 16 and self.overlap_rows >= 0):
            raise ExportRefused("bad_arguments", "strips need at least 16 rows")


@dataclass
class DensePlan:
    """What a dense run computes, before any image is read.

    ``model`` maps full-resolution output pixels; ``work_model`` the pixels of the working scale ``scale`` (the
    grid of ``disparity.tif``). ``min_disparity``, ``num_disparities`` are SGBM's range [working px].
    """

    pair: NormalCasePair
    model: ParallaxModel
    work_model: ParallaxModel
    scale: tuple[float, float]
    work_size: tuple[int, int]
    H_left: np.ndarray
    H_right: np.ndarray
    min_disparity: int
    num_disparities: int
    measured_range: tuple[float, float]

    @property
    def frame(self) -> str:
        return self.model.frame


@dataclass
class DenseResult:
    """What :func:`run_dense` did: the plan, the files written and the ``dense.json`` object."""

    plan: DensePlan
    written: list[Path]
    summary: dict[str, Any] = field(default_factory=dict)


def _export_options(options: DenseOptions) -> ExportOptions:
    return ExportOptions(method=options.method, frame=options.frame, max_vertical_parallax=options.max_vertical_parallax,
                         protected_dirs=options.protected_dirs, allow_suspicious_points=options.allow_suspicious_points)


def _scaling(scale: tuple[float, float]) -> np.ndarray:
    """``(1, col, row, p)`` at full resolution from ``(1, col_s, row_s, p_s)`` at ``scale`` (pixel centres)."""
    sx, sy = scale
    return np.array([[1.0, 0.0, 0.0, 0.0], [0.5 / sx - 0.5, 1.0 / sx, 0.0, 0.0], [0.5 / sy - 0.5, 0.0, 1.0 / sy, 0.0],
                     [0.0, 0.0, 0.0, 1.0 / sx]])


def disparity_range(parallaxes: np.ndarray, margin_px: float) -> tuple[int, int]:
    """SGBM's ``(minDisparity, numDisparities)`` covering ``parallaxes`` with a margin (16 | numDisparities).

    The margin is ``max(margin_px, 15 % of the measured range)`` on each side.
    """
    p = np.asarray(parallaxes, float)
    lo, hi = (float(p.min()), float(p.max())) if p.size else (0.0, 0.0)
    margin = max(float(margin_px), 0.15 * (hi - lo))
    first = int(math.floor(lo - margin))
    count = max(16, int(math.ceil((hi + margin - first + 1) / 16.0)) * 16)
    return first, count


def plan_dense(inputs: ExportInputs, options: DenseOptions, sizes: tuple[ImageSize, ImageSize],
               solution: Any = None) -> DensePlan:
    """The verified pair, its parallax model, the working scale and the disparity range (no image is read).

    Raises :class:`ExportRefused` as :func:`apdesk.export.pipeline.plan_export` does, and with ``no_bundles`` /
    ``degenerate_model`` when the normal case gives no model.
    """
    options.check()
    pair = plan_export(inputs, _export_options(options), sizes, solution)
    model = parallax_model_of_pair(pair, inputs.points)
    if not model:
        raise ExportRefused(model.error_code, f"no dense model: {model.error_message}", "normal_case")
    width, height = pair.output_size
    s = 1.0
    if options.max_pixels is not None and width * height > options.max_pixels:
        s = math.sqrt(options.max_pixels / float(width * height))
    work = (max(1, round(width * s)), max(1, round(height * s)))
    scale = (work[0] / width, work[1] / height)
    S = np.array([[scale[0], 0.0, 0.5 * scale[0] - 0.5], [0.0, scale[1], 0.5 * scale[1] - 0.5], [0.0, 0.0, 1.0]])
    work_model = ParallaxModel(Q=model.Q @ _scaling(scale), object_transform=model.object_transform,
                               fit_rms=model.fit_rms)
    measured = measured_parallaxes(pair) * scale[0]
    first, count = disparity_range(measured, options.margin_px)
    rng = (float(measured.min()), float(measured.max())) if measured.size else (0.0, 0.0)
    return DensePlan(pair, model, work_model, scale, work, S @ pair.H_left, S @ pair.H_right, first, count, rng)


# ---- matching --------------------------------------------------------------------------------------------------

def sgbm_matcher(min_disparity: int, num_disparities: int, block_size: int = 5) -> Any:
    """The ``cv2.StereoSGBM`` of the dense run (3-way mode; P1, P2 as OpenCV's sample for one channel).

    OpenCV's own left-right check is off (``disp12MaxDiff = -1``): :func:`match_normal_case_pair` makes its own,
    with a sub-pixel tolerance. The benchmark's bare-OpenCV baseline uses the same parameters (``dense.json``).
    """
    return cv2.StereoSGBM_create(**sgbm_parameters(min_disparity, num_disparities, block_size))


def sgbm_parameters(min_disparity: int, num_disparities: int, block_size: int = 5) -> dict[str, int]:
    """The keyword arguments of ``cv2.StereoSGBM_create`` for :func:`sgbm_matcher` (written to ``dense.json``)."""
    return {"minDisparity": int(min_disparity), "numDisparities": int(num_disparities), "blockSize": int(block_size),
            "P1": 8 * block_size * block_size, "P2": 32 * block_size * block_size, "disp12MaxDiff": -1,
            "preFilterCap": 63, "uniquenessRatio": 10, "speckleWindowSize": 100, "speckleRange": 2,
            "mode": int(cv2.STEREO_SGBM_MODE_SGBM_3WAY)}


def content_mask(H: np.ndarray, input_size: tuple[int, int], rows: tuple[int, int], width: int) -> np.ndarray:
    """``bool (rows, width)``: output pixels of rows ``[r0, r1)`` that an input image of ``(w, h)`` covers.

    The warped image rectangle (convex: the normal case folds no image) drawn into the strip.
    """
    w, h = input_size
    corners = np.array([[-0.5, -0.5, 1.0], [w - 0.5, -0.5, 1.0], [w - 0.5, h - 0.5, 1.0], [-0.5, h - 0.5, 1.0]])
    q = corners @ np.asarray(H, float).T
    xy = q[:, :2] / q[:, 2:3]
    r0, r1 = rows
    out = np.zeros((r1 - r0, width), np.uint8)
    poly = np.rint((xy - [0.0, r0]) * 16.0).astype(np.int32)  # 4 fractional bits
    cv2.fillConvexPoly(out, poly, 1, lineType=cv2.LINE_8, shift=4)
    return out.astype(bool)


def _compute(matcher: Any, left: np.ndarray, right: np.ndarray, pad_left: int, pad_right: int) -> np.ndarray:
    """SGBM of a strip padded so that every column of the image can match (int16, 16 × disparity)."""
    lp = cv2.copyMakeBorder(left, 0, 0, pad_left, pad_right, cv2.BORDER_CONSTANT, value=0)
    rp = cv2.copyMakeBorder(right, 0, 0, pad_left, pad_right, cv2.BORDER_CONSTANT, value=0)
    return matcher.compute(lp, rp)[:, pad_left:pad_left + left.shape[1]]


def _grey_rows(image: np.ndarray, r0: int, r1: int) -> np.ndarray:
    """8-bit grey of rows ``[r0, r1)`` of a grey or RGB normal-case image."""
    rows = image[r0:r1]
    return cv2.cvtColor(rows, cv2.COLOR_RGB2GRAY) if rows.ndim == 3 else rows


def match_normal_case_pair(left: np.ndarray, right: np.ndarray, min_disparity: int, num_disparities: int, *,
                           block_size: int = 5, lr_tolerance_px: float = 1.0, content_left: Callable | None = None,
                           content_right: Callable | None = None, expected_parallax: float = 0.0,
                           strip_rows: int = 1024, overlap_rows: int = 24,
                           progress: Callable[[float], None] | None = None,
                           cancelled: Callable[[], bool] | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Dense disparity of a normal-case pair by SGBM in overlapping strips, with a left-right check.

    Parameters
    ----------
    left : ndarray (h, w) or (h, w, 3) uint8
        The left normal-case image, grey or RGB (made grey strip by strip).
    right : ndarray (h, w) uint8
        The grey right normal-case image (rows are epipolar lines).
    min_disparity, num_disparities : int
        SGBM's range: ``p = col' − col''`` in ``[min, min + num)``, ``|p| < 2048``.
    content_left, content_right : callable((r0, r1)) -> bool (r1 - r0, w), optional
        Where each image has content (:func:`content_mask`); default everywhere.
    expected_parallax : float
        A typical parallax (the measured points' median): a pixel is in the overlap when its partner at this
        parallax lies in the right image.
    strip_rows, overlap_rows : int
        Rows per SGBM call and extra rows above and below each (context for the vertical paths).

    Returns
    -------
    disparity : ndarray (h, w) int16
        ``16 p`` (SGBM's fixed point), :data:`INVALID_FIXED` where not valid.
    mask : ndarray (h, w) uint8
        :data:`MASK_CODES`.
    stats : dict
        ``{"overlap_textured", "valid_textured"}``: pixel counts on every :data:`TEXTURE_ROW_STEP`-th row (the
        coverage's sample), ``"valid"``: all valid pixels.

    Notes
    -----
    The right image's disparity comes from the mirrored pair: ``fliplr(right)`` matched against
    ``fliplr(left)`` has the same parallaxes in the same range. A left pixel is valid when both disparities
    exist and agree within ``lr_tolerance_px`` at its partner ``col − p`` (the parallax equation, 3.4.1). The
    check runs on :data:`POINT_STRIP_ROWS`-row pieces of a strip, in SGBM's integer fixed point, so its
    temporary arrays stay small whatever the image.
    """
    h, w = left.shape[:2]
    if not (-2048 < min_disparity and min_disparity + num_disparities < 2048):
        raise ValueError(f"a disparity range of [{min_disparity}, {min_disparity + num_disparities}) px is beyond "
                         "the matcher's 2048 px; match at a reduced scale (--max-pixels)")
    disparity = np.full((h, w), INVALID_FIXED, np.int16)
    mask = np.zeros((h, w), np.uint8)
    matcher = sgbm_matcher(min_disparity, num_disparities, block_size)
    pad_left, pad_right = max(0, min_disparity + num_disparities), max(0, -min_disparity)
    invalid = (min_disparity - 1) * 16
    tolerance = int(round(16 * lr_tolerance_px))
    stats = {"overlap_textured": 0, "valid_textured": 0, "valid": 0}
    starts = list(range(0, h, strip_rows))
    columns = np.arange(w, dtype=np.int32)[None, :]
    shift = int(round(expected_parallax))
    expected = np.clip(columns - shift, 0, w - 1)
    expected_inside = (columns - shift >= 0) & (columns - shift <= w - 1)
    for k, r0 in enumerate(starts):
        if cancelled is not None and cancelled():
            raise ExportCancelled("dense matching cancelled")
        r1 = min(h, r0 + strip_rows)
        a0, a1 = max(0, r0 - overlap_rows), min(h, r1 + overlap_rows)
        L, R = _grey_rows(left, a0, a1), right[a0:a1]
        dl_strip = _compute(matcher, L, R, pad_left, pad_right)
        dr_strip = _compute(matcher, np.ascontiguousarray(R[:, ::-1]), np.ascontiguousarray(L[:, ::-1]), pad_left,
                            pad_right)[:, ::-1]
        for c0 in range(r0, r1, POINT_STRIP_ROWS):
            c1 = min(r1, c0 + POINT_STRIP_ROWS)
            dl, dr = dl_strip[c0 - a0:c1 - a0], dr_strip[c0 - a0:c1 - a0]
            inside_l = content_left((c0, c1)) if content_left else np.ones((c1 - c0, w), bool)
            inside_r = content_right((c0, c1)) if content_right else np.ones((c1 - c0, w), bool)
            matched = dl > invalid
            dl32 = dl.astype(np.int32)
            partner = columns - ((dl32 + 8) >> 4)  # col − round(p)
            np.clip(partner, 0, w - 1, out=partner)
            dr_at = np.take_along_axis(dr, partner, axis=1)
            consistent = (dr_at > invalid) & (np.abs(dl32 - dr_at) <= tolerance)
            overlap = inside_l & inside_r[:, expected[0]] & expected_inside
            in_both = inside_l & np.where(matched, np.take_along_axis(inside_r, partner, axis=1), overlap)
            valid = in_both & matched & consistent
            m = mask[c0:c1]
            m[in_both] = MASK_NO_MATCH
            m[in_both & matched] = MASK_INCONSISTENT
            m[valid] = MASK_VALID
            disparity[c0:c1][valid] = dl[valid]
            stats["valid"] += int(np.count_nonzero(valid))
            sample = slice((-c0) % TEXTURE_ROW_STEP, None, TEXTURE_ROW_STEP)  # rows c0 + i with (c0 + i) % step == 0
            grey = L[c0 - a0:c1 - a0].astype(np.float32)
            mean = cv2.boxFilter(grey, -1, (7, 7))
            square = cv2.boxFilter(grey * grey, -1, (7, 7))
            textured = overlap[sample] & (square[sample] - mean[sample] ** 2 >= TEXTURE_MIN_STD ** 2)
            stats["overlap_textured"] += int(np.count_nonzero(textured))
            stats["valid_textured"] += int(np.count_nonzero(textured & valid[sample]))
        del dl_strip, dr_strip
        if progress is not None:
            progress((k + 1) / len(starts))
    return disparity, mask, stats


# ---- points and surface ----------------------------------------------------------------------------------------

def disparity_in_pixels(disparity: np.ndarray) -> np.ndarray:
    """float32 ``p`` [px] of the matcher's fixed point ``16 p`` (int16), :data:`NODATA` where invalid."""
    out = disparity.astype(np.float32)
    out *= 1.0 / 16.0
    out[disparity == INVALID_FIXED] = NODATA
    return out


def points_of_rows(model: ParallaxModel, disparity: np.ndarray, r0: int) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(N, 3)`` of the valid pixels of fixed-point disparity rows (``16 p``, int16) starting at ``r0``.

    Also their flat indices in the rows.
    :meth:`apdesk.core.parallax.ParallaxModel.points_of_rows`: one projectivity for all of them, row-wise.
    """
    valid = disparity != INVALID_FIXED
    return model.points_of_rows(disparity.astype(np.float32) / 16.0, r0, valid)


def _eight_bit(image: np.ndarray) -> np.ndarray:
    """The image as uint8 (16-bit data keeps its upper byte), grey or RGB as it is."""
    return (image >> 8).astype(np.uint8) if image.dtype == np.uint16 else image


def nice_cell(gsd: float) -> float:
    """The cell size from the ground sampling distance: the next of 1, 2, 2.5, 5 × 10^k at or above it."""
    if not (math.isfinite(gsd) and gsd > 0):
        return 1.0
    e = math.floor(math.log10(gsd))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10.0 ** e >= gsd * (1 - 1e-9):
            return m * 10.0 ** e
    return 10.0 ** (e + 1)


def hillshade(dsm: np.ndarray, cell: float, azimuth_deg: float = 315.0, altitude_deg: float = 45.0) -> np.ndarray:
    """uint8 hillshade of a float height grid (NaN = no data → 0); rows run from north (max Y) down."""
    known = np.isfinite(dsm)
    fill = np.where(known, dsm, np.float32(dsm[known].mean()) if known.any() else np.float32(0)).astype(np.float32)
    dzdx = cv2.Sobel(fill, cv2.CV_32F, 1, 0, ksize=1, scale=0.5 / cell, borderType=cv2.BORDER_REPLICATE)
    dzdy = cv2.Sobel(fill, cv2.CV_32F, 0, 1, ksize=1, scale=-0.5 / cell, borderType=cv2.BORDER_REPLICATE)  # north up
    del fill
    az, alt = math.radians(azimuth_deg), math.radians(altitude_deg)
    lx, ly, lz = math.sin(az) * math.cos(alt), math.cos(az) * math.cos(alt), math.sin(alt)
    shade = (lz - lx * dzdx - ly * dzdy) / np.sqrt(1.0 + dzdx * dzdx + dzdy * dzdy)
    out = np.clip(255.0 * shade, 0, 255).astype(np.uint8)
    out[~known] = 0
    return out


def preview_of_disparity(disparity: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """RGB preview (turbo colour map, 2nd–98th percentile, black = no data), at most 2048 px a side."""
    h, w = disparity.shape
    s = min(1.0, PREVIEW_MAX_SIDE / max(h, w))
    small = disparity if s >= 1.0 else cv2.resize(disparity, (max(1, round(w * s)), max(1, round(h * s))),
                                                   interpolation=cv2.INTER_NEAREST)
    valid = small != NODATA
    lo, hi = (np.percentile(small[valid], [2, 98]) if valid.any() else (0.0, 1.0))
    scaled = np.clip((small - lo) / max(hi - lo, 1e-6) * 255.0, 0, 255).astype(np.uint8)
    colour = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB)
    colour[~valid] = 0
    return colour, (float(lo), float(hi))


def _tiff_writer(rows: int, width: int, strips: Callable[[], Any]) -> Callable[[BinaryIO], None]:
    """A float32 TIFF of ``rows x width`` written strip by strip (``strips()`` yields float32 row blocks of
    :data:`TIFF_STRIP_ROWS` rows): no full-size copy; the nodata value in the GDAL_NODATA tag."""
    import tifffile

    def fill(fh: BinaryIO) -> None:
        tifffile.imwrite(fh, strips(), shape=(rows, width), dtype=np.float32, photometric="minisblack",
                         rowsperstrip=TIFF_STRIP_ROWS, extratags=[(GDAL_NODATA_TAG, "s", 0, f"{NODATA:g}", True)])
    return fill


def _strips_of(raster: np.ndarray, convert: Callable[[np.ndarray], np.ndarray]) -> Callable[[], Any]:
    return lambda: (np.ascontiguousarray(convert(raster[r0:r0 + TIFF_STRIP_ROWS]), np.float32)
                    for r0 in range(0, raster.shape[0], TIFF_STRIP_ROWS))


def _matrix(m: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(m, float)]


class _Surface:
    """A regular grid in object X, Y collecting the mean height of the points in each cell."""

    def __init__(self, bounds: tuple[float, float, float, float], cell: float, max_cells: int):
        xmin, ymin, xmax, ymax = bounds
        self.cell = cell
        self.x0 = math.floor(xmin / cell) * cell
        self.ytop = math.ceil(ymax / cell) * cell
        self.cols = int(math.floor((xmax - self.x0) / cell)) + 1
        self.rows = int(math.floor((self.ytop - ymin) / cell)) + 1
        if self.cols * self.rows > max_cells:
            raise ExportRefused("bad_arguments", f"a cell of {cell:g} gives a surface model of {self.cols} x "
                                                 f"{self.rows} cells for these points; choose a larger --cell")
        self.sums = np.zeros(self.rows * self.cols, np.float64)  # exact sums; cells ≈ points / 4 (CELL_PER_GSD)
        self.counts = np.zeros(self.rows * self.cols, np.uint32)

    def add(self, xyz: np.ndarray) -> None:
        c = np.floor((xyz[:, 0] - self.x0) / self.cell).astype(np.int64)
        r = np.floor((self.ytop - xyz[:, 1]) / self.cell).astype(np.int64)
        ok = (c >= 0) & (c < self.cols) & (r >= 0) & (r < self.rows)
        idx = r[ok] * self.cols + c[ok]
        if not idx.size:
            return
        first = int(idx.min())
        span = int(idx.max()) - first + 1
        self.sums[first:first + span] += np.bincount(idx - first, weights=xyz[ok, 2], minlength=span)
        self.counts[first:first + span] += np.bincount(idx - first, minlength=span).astype(np.uint32)

    def heights(self) -> np.ndarray:
        """float32 grid, NaN where empty; single empty cells with ≥ 5 filled neighbours get their mean."""
        counts = self.counts.reshape(self.rows, self.cols)
        filled = (counts > 0).astype(np.float32)
        z = (self.sums.reshape(self.rows, self.cols) / np.maximum(counts, 1)).astype(np.float32)
        n = cv2.boxFilter(filled, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
        total = cv2.boxFilter(z, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)  # empty cells hold 0
        gap = (counts == 0) & (n >= 5)
        z[gap] = total[gap] / n[gap]
        z[(counts == 0) & ~gap] = np.nan
        return z

    def world_file(self) -> str:
        """The six lines of ``dsm.tfw``: cell, 0, 0, −cell, X and Y of the centre of the upper-left cell."""
        c = self.cell
        return "\n".join(f"{v:.10f}" for v in (c, 0.0, 0.0, -c, self.x0 + c / 2, self.ytop - c / 2)) + "\n"


def _ground_sampling_distance(model: ParallaxModel, disparity: np.ndarray, count: int = 2000) -> float:
    """Median object distance between horizontally neighbouring valid pixels (a seeded sample of ``count``)."""
    h, w = disparity.shape
    if w < 2:
        return float("nan")
    rng = np.random.default_rng(0)
    r, c = rng.integers(0, h, 20 * count), rng.integers(0, w - 1, 20 * count)  # a sample, not an index of all
    keep = disparity[r, c] != INVALID_FIXED
    r, c = r[keep][:count], c[keep][:count]
    if not r.size:
        return float("nan")
    p = disparity[r, c].astype(np.float64) / 16.0
    a = model.points(np.column_stack([c, r]), p)
    b = model.points(np.column_stack([c + 1, r]), p)
    d = np.linalg.norm((b - a)[:, :2], axis=1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else float("nan")


def write_dense(plan: DensePlan, inputs: ExportInputs, options: DenseOptions, out_dir: Path,
                sizes: tuple[ImageSize, ImageSize], load_image: Callable[[Path], np.ndarray], *,
                progress: Progress | None = None, cancelled: Callable[[], bool] | None = None,
                outputs: OutputSet | None = None) -> tuple[list[Path], dict[str, Any]]:
    """Guard the output folder, match, and write every product all-or-nothing; returns (files, ``dense.json``).

    ``outputs``: an :class:`~apdesk.export.writer.OutputSet` of ``out_dir`` to write into, committed by the
    caller with other products (the files returned are then their final paths, visible once it is committed);
    default: a set of its own, committed here.
    """
    check_output_dir(out_dir, inputs, options)
    report = progress or (lambda fraction, message: None)

    def stop() -> None:
        if cancelled is not None and cancelled():
            raise ExportCancelled("dense model cancelled")

    w, h = plan.work_size
    logger.info("dense model to %s: %s frame, working size %d x %d (scale %.3g), disparities %d..%d", out_dir,
                plan.frame, w, h, plan.scale[0], plan.min_disparity, plan.min_disparity + plan.num_disparities)
    started = time.monotonic()
    shared = outputs is not None
    with (contextlib.nullcontext(outputs) if shared else OutputSet(Path(out_dir).expanduser())) as outputs:
        report(0.0, "reading the left image")
        image = load_image(Path(inputs.left_image))
        left_size = (image.shape[1], image.shape[0])
        report(0.05, "warping the left image")
        warped = warp_to_normal_case(image, plan.H_left, (w, h), cancelled=cancelled)
        del image
        left = _eight_bit(warped)  # RGB or grey: the colours of the points, made grey strip by strip to match
        del warped
        stop()
        report(0.1, "reading the right image")
        image = load_image(Path(inputs.right_image))
        right_size = (image.shape[1], image.shape[0])
        grey = _eight_bit(image)
        del image
        if grey.ndim == 3:
            grey = cv2.cvtColor(grey, cv2.COLOR_RGB2GRAY)
        report(0.13, "warping the right image")
        right_grey = warp_to_normal_case(grey, plan.H_right, (w, h), cancelled=cancelled)
        del grey
        stop()
        median_parallax = float(np.median(measured_parallaxes(plan.pair))) * plan.scale[0] if plan.pair.points else 0.0
        disparity, mask, stats = match_normal_case_pair(
            left, right_grey, plan.min_disparity, plan.num_disparities, block_size=options.block_size,
            lr_tolerance_px=options.lr_tolerance_px,
            content_left=lambda rows: content_mask(plan.H_left, left_size, rows, w),
            content_right=lambda rows: content_mask(plan.H_right, right_size, rows, w),
            expected_parallax=median_parallax, strip_rows=options.strip_rows, overlap_rows=options.overlap_rows,
            progress=lambda f: report(0.15 + 0.6 * f, "matching"), cancelled=cancelled)
        del right_grey
        model = plan.work_model
        bounds = [math.inf, math.inf, -math.inf, -math.inf]
        count = 0

        def fill_ply(fh: BinaryIO) -> None:
            nonlocal count
            header = ("ply\nformat binary_little_endian 1.0\ncomment apdesk dense point cloud, frame "
                      f"{plan.frame}\nelement vertex {{:012d}}\nproperty double x\nproperty double y\n"
                      "property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n")
            fh.write(header.format(0).encode("ascii"))
            for r0 in range(0, h, POINT_STRIP_ROWS):
                stop()
                r1 = min(h, r0 + POINT_STRIP_ROWS)
                xyz, flat = points_of_rows(model, disparity[r0:r1], r0)
                finite = np.isfinite(xyz[:, 0]) & np.isfinite(xyz[:, 1]) & np.isfinite(xyz[:, 2])
                if not finite.all():
                    bad = flat[~finite]
                    disparity[r0:r1].reshape(-1)[bad] = INVALID_FIXED
                    mask[r0:r1].reshape(-1)[bad] = MASK_NOT_FINITE
                    xyz, flat = xyz[finite], flat[finite]
                vertices = np.empty(len(xyz), PLY_VERTEX)
                vertices["x"], vertices["y"], vertices["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
                c = left[r0:r1].reshape(-1, *left.shape[2:])[flat]
                for k, name in enumerate(("red", "green", "blue")):
                    vertices[name] = c[:, k] if c.ndim == 2 else c
                fh.write(vertices.tobytes())
                count += len(xyz)
                if len(xyz):
                    bounds[:2] = np.minimum(bounds[:2], xyz[:, :2].min(0)).tolist()
                    bounds[2:] = np.maximum(bounds[2:], xyz[:, :2].max(0)).tolist()
                report(0.75 + 0.1 * r1 / h, "writing the point cloud")
            fh.seek(0)
            fh.write(header.format(count).encode("ascii"))
            fh.seek(0, 2)

        outputs.write_file("points.ply", fill_ply)
        del left
        stop()
        report(0.86, "writing the disparity")
        outputs.write_image("disparity_mask.png", mask)
        del mask
        outputs.write_file("disparity.tif", _tiff_writer(h, w, _strips_of(disparity, disparity_in_pixels)))
        step = max(1, math.ceil(max(w, h) / PREVIEW_MAX_SIDE))  # nearest-neighbour reduction before converting
        preview, preview_range = preview_of_disparity(disparity_in_pixels(disparity[::step, ::step]))
        outputs.write_image("disparity_preview.png", preview)
        del preview
        gsd = _ground_sampling_distance(model, disparity)
        summary: dict[str, Any] = {
            "format": "apdesk-dense", "version": 1, "ok": True, "frame": plan.frame, "points": int(count),
            "coverage": (stats["valid_textured"] / stats["overlap_textured"]) if stats["overlap_textured"] else 0.0,
            "cell": None, "nodata": NODATA,
            "disparity": {"file": "disparity.tif", "size": [w, h], "scale": [float(v) for v in plan.scale],
                          "min_disparity": plan.min_disparity, "num_disparities": plan.num_disparities,
                          "measured_parallax_range": list(plan.measured_range),
                          "sgbm": sgbm_parameters(plan.min_disparity, plan.num_disparities, options.block_size),
                          "lr_tolerance_px": float(options.lr_tolerance_px), "strip_rows": options.strip_rows,
                          "overlap_rows": options.overlap_rows, "mask_codes": dict(MASK_CODES),
                          "preview_range": list(preview_range), "valid_pixels": int(count),
                          "textured_overlap_pixels": int(stats["overlap_textured"]),
                          "sign": "p = col_left - col_right of the normal-case pair at the working scale"},
            "parallax_to_points": _matrix(model.matrix),
            "ground_sampling_distance": gsd if math.isfinite(gsd) else None,
            "derivation": (
                "p: OpenCV StereoSGBM (3-way) of the normal-case pair, left-right checked; (1, x, y, z) ~ "
                "parallax_to_points (1, col, row, p): the parallax equation row'' = row', col'' = col' - p (3.4.1 "
                "with 3.2.3) intersected with the normal-case bundles (2.3.4, 3.3.8-3.3.9 or 3.2 item f) as one 3-D "
                "projectivity" + (", then the model to object projectivity of 1.5 from the control points"
                                  if plan.frame == "object" else "; relative (projectively distorted) model")),
            "normal_case": {"method": plan.pair.method, "z_N": float(plan.pair.z_N),
                            "output_size": list(plan.pair.output_size), "H_left": _matrix(plan.pair.H_left),
                            "H_right": _matrix(plan.pair.H_right), "M_left": _matrix(plan.pair.M_left),
                            "M_right": _matrix(plan.pair.M_right),
                            "vertical_parallax_px": dict(plan.pair.vertical_parallax_px)},
            "model_from_parallax": _matrix(plan.model.Q),
        }
        transform = plan.model.object_transform
        if transform is not None:
            summary["object_transform"] = ({"method": transform.method, "M_star": _matrix(transform.M_star),
                                            "control": list(transform.control_ids),
                                            "rms_control": transform.rms_control, "rms_check": transform.rms_check}
                                           if transform else {"error": {"code": transform.error_code,
                                                                        "message": transform.error_message}})
        summary.update(inputs_record(inputs, sizes))
        names = list(DISPARITY_NAMES)
        if plan.frame == "object" and count:
            report(0.9, "building the surface model")
            cell = float(options.cell) if options.cell is not None else nice_cell(CELL_PER_GSD * gsd)
            surface = _Surface(tuple(bounds), cell, max(1_000_000, MAX_CELLS_PER_POINT * count))
            for r0 in range(0, h, POINT_STRIP_ROWS):
                stop()
                surface.add(points_of_rows(model, disparity[r0:min(h, r0 + POINT_STRIP_ROWS)], r0)[0])
            dsm = surface.heights()
            filled = np.isfinite(dsm)
            outputs.write_file("dsm.tif", _tiff_writer(*dsm.shape, _strips_of(dsm, lambda z: np.where(np.isfinite(z), z,
                                                                                                   NODATA))))
            text = surface.world_file()
            outputs.write_file("dsm.tfw", lambda fh: fh.write(text.encode("ascii")))
            outputs.write_image("dsm_hillshade.png", hillshade(dsm, cell))
            summary["cell"] = cell
            summary["dsm"] = {"file": "dsm.tif", "size": [surface.cols, surface.rows], "cell": cell,
                              "upper_left_centre": [surface.x0 + cell / 2, surface.ytop - cell / 2],
                              "cells_with_height": int(filled.sum()),
                              "height_range": ([float(dsm[filled].min()), float(dsm[filled].max())]
                                               if filled.any() else None),
                              "cell_from": "given" if options.cell is not None else "ground sampling distance",
                              "heights": "mean Z of the points in each cell; single gaps with >= 5 filled "
                                         "neighbours get their mean; rows from max Y down"}
            names += SURFACE_NAMES
            del dsm
        stop()
        outputs.write_json(DENSE_JSON, summary)
        names.append(DENSE_JSON)
        written = [outputs.final_path(n) for n in names] if shared else outputs.commit(names)
    logger.info("dense model %s: %d points, coverage %.1f %%, %d files in %.1f s",
                "ready to commit" if shared else "written", count, 100 * summary["coverage"], len(written),
                time.monotonic() - started)
    report(1.0, "done")
    return written, summary


def run_dense(inputs: ExportInputs, options: DenseOptions, out_dir: Path, *,
              image_size: Callable[[Path], ImageSize], load_image: Callable[[Path], np.ndarray],
              solution: Any = None, progress: Progress | None = None,
              cancelled: Callable[[], bool] | None = None) -> DenseResult:
    """The whole dense run: guards → :func:`plan_dense` → :func:`write_dense` (a refused folder costs nothing)."""
    options.check()
    check_output_dir(out_dir, inputs, options)
    sizes = image_size(Path(inputs.left_image)), image_size(Path(inputs.right_image))
    plan = plan_dense(inputs, options, sizes, solution)
    written, summary = write_dense(plan, inputs, options, out_dir, sizes, load_image, progress=progress,
                                   cancelled=cancelled)
    return DenseResult(plan, written, summary)


# ---- reading the products back (the dialog's result view, the tests) -------------------------------------------

@dataclass
class DenseProducts:
    """The products of a dense run read back from its folder: what the result view shows.

    ``disparity`` (h, w) float32 with NaN for no data; ``dsm`` float32 (NaN empty) or None; ``hillshade`` uint8 or
    None; ``summary`` the ``dense.json`` object.
    """

    summary: dict[str, Any]
    disparity: np.ndarray
    dsm: np.ndarray | None = None
    hillshade: np.ndarray | None = None

    def point_at_disparity_pixel(self, col: float, row: float) -> np.ndarray | None:
        """``(x, y, z)`` of the disparity pixel nearest ``(col, row)`` in ``dense.json``'s frame (None: no data)."""
        r, c = int(round(row)), int(round(col))
        h, w = self.disparity.shape
        if not (0 <= r < h and 0 <= c < w) or not np.isfinite(self.disparity[r, c]):
            return None
        m = np.asarray(self.summary["parallax_to_points"], float)
        q = m @ np.array([1.0, c, r, float(self.disparity[r, c])])
        return q[1:] / q[0] if q[0] != 0 else None

    def height_at_dsm_pixel(self, col: float, row: float) -> tuple[float, float, float] | None:
        """``(X, Y, Z)`` of the surface-model cell at ``(col, row)`` (None: outside or empty)."""
        if self.dsm is None:
            return None
        r, c = int(round(row)), int(round(col))
        h, w = self.dsm.shape
        if not (0 <= r < h and 0 <= c < w) or not np.isfinite(self.dsm[r, c]):
            return None
        x0, y0 = self.summary["dsm"]["upper_left_centre"]
        cell = self.summary["dsm"]["cell"]
        return x0 + c * cell, y0 - r * cell, float(self.dsm[r, c])


def load_dense_products(folder: Path) -> DenseProducts:
    """Read ``dense.json``, ``disparity.tif`` and (when written) ``dsm.tif`` / ``dsm_hillshade.png`` of a folder."""
    import tifffile

    folder = Path(folder)
    summary = json.loads((folder / DENSE_JSON).read_text(encoding="utf-8"))
    disparity = tifffile.imread(folder / "disparity.tif").astype(np.float32)
    disparity[disparity == NODATA] = np.nan
    dsm = shade = None
    if summary.get("dsm"):
        dsm = tifffile.imread(folder / "dsm.tif").astype(np.float32)
        dsm[dsm == NODATA] = np.nan
        shade = cv2.imread(str(folder / "dsm_hillshade.png"), cv2.IMREAD_GRAYSCALE)
    return DenseProducts(summary, disparity, dsm, shade)


__all__ = ["DenseOptions", "DensePlan", "DenseResult", "DenseProducts", "plan_dense", "write_dense", "run_dense",
           "match_normal_case_pair", "sgbm_matcher", "sgbm_parameters", "disparity_range", "content_mask",
           "points_of_rows", "nice_cell", "hillshade", "preview_of_disparity", "load_dense_products", "NODATA",
           "MASK_CODES", "DENSE_JSON", "DISPARITY_NAMES", "SURFACE_NAMES"]
