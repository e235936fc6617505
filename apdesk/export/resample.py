"""Resampling of an image into the normal case: ``cv2.warpPerspective`` over horizontal strips.

The output is produced strip by strip (each strip warped with the homography shifted to its first row), which is
exact — every output pixel is computed from the same H — and lets a caller report progress and cancel between
strips. No float copy of the image is made: OpenCV interpolates ``uint8`` / ``uint16`` directly, grey or colour.
Pixels that come from outside the input image are 0.
"""

from __future__ import annotations

from typing import Callable

import cv2
import numpy as np

from apdesk.errors import Cancelled

INTERPOLATIONS = {"linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC, "lanczos": cv2.INTER_LANCZOS4}

#: Output rows per strip (about 1024 rows of a 6000-pixel-wide image: a few tens of MB per strip).
STRIP_ROWS = 1024

#: Above this side (input or output) the output is warped in tiles from crops of the input.
LARGE_SIDE = 16384
#: Output columns per tile for large images.
TILE_COLS = 4096

#: OpenCV's remap works with signed 16-bit coordinates internally; larger inputs cannot be warped in one call.
MAX_CV_SIDE = 32767


class ExportCancelled(Cancelled):
    """Raised when the cancel flag is seen between strips."""


def warp_to_normal_case(
    image: np.ndarray,
    H: np.ndarray,
    output_size: tuple[int, int],
    interpolation: str = "linear",
    strip_rows: int | None = None,
    progress: Callable[[float], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> np.ndarray:
    """Warp ``image`` by the pixel homography ``H`` (input → output) onto a ``(width, height)`` canvas.

    Parameters
    ----------
    image : ndarray (h, w) or (h, w, c), uint8 or uint16
    H : array_like (3, 3)
        Input pixel ``(x, y, 1)`` → output pixel (same pixel convention on both sides: integer = centre).
    output_size : (int, int)
        ``(width, height)`` of the result.
    interpolation : {"linear", "cubic", "lanczos"}
    strip_rows : int, optional
        Output rows per ``cv2.warpPerspective`` call (default :data:`STRIP_ROWS`).
    progress : callable(float), optional
        Called with the finished fraction (0..1] after every strip.
    cancelled : callable() -> bool, optional
        Checked before every strip; :class:`ExportCancelled` is raised when it returns True.

    Returns
    -------
    ndarray
        Same dtype and channels as ``image``, shape ``(height, width[, c])``.
    """
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"only uint8 / uint16 images can be resampled, got {image.dtype}")
    width, height = int(output_size[0]), int(output_size[1])
    out = np.empty((height, width) + image.shape[2:], dtype=image.dtype)
    H = np.asarray(H, dtype=float)
    flags = INTERPOLATIONS[interpolation]
    strip_rows = max(1, int(STRIP_ROWS if strip_rows is None else strip_rows))
    # large scans: tiles of limited width, each warped from the crop of the input it needs (OpenCV's remap
    # works with 16-bit coordinates, so neither the input nor a tile may exceed 32767 px on a side)
    large = max(image.shape[:2]) > LARGE_SIDE or width > LARGE_SIDE
    tile_cols = TILE_COLS if large else width
    tiles = [(y0, x0) for y0 in range(0, height, strip_rows) for x0 in range(0, width, tile_cols)]
    for k, (y0, x0) in enumerate(tiles):
        if cancelled is not None and cancelled():
            raise ExportCancelled("export cancelled")
        y1, x1 = min(height, y0 + strip_rows), min(width, x0 + tile_cols)
        dst = out[y0:y1, x0:x1]
        shift = np.array([[1.0, 0.0, -float(x0)], [0.0, 1.0, -float(y0)], [0.0, 0.0, 1.0]])
        src, src_shift = image, np.eye(3)
        if large:
            crop = _source_crop(H, image.shape[:2], (x0, y0, x1, y1))
            if crop is None:
                dst[...] = 0
                continue
            cx0, cy0, cx1, cy1 = crop
            src = image[cy0:cy1, cx0:cx1]
            src_shift = np.array([[1.0, 0.0, float(cx0)], [0.0, 1.0, float(cy0)], [0.0, 0.0, 1.0]])
        if max(src.shape[:2]) > MAX_CV_SIDE:
            raise ValueError(f"a tile needs {src.shape[1]} x {src.shape[0]} input pixels, more than the resampler's "
                             f"limit of {MAX_CV_SIDE}; the normal case shrinks the image too much")
        cv2.warpPerspective(src, shift @ H @ src_shift, (x1 - x0, y1 - y0), dst=dst, flags=flags,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        if progress is not None:
            progress((k + 1) / len(tiles))
    return out


def _source_crop(H: np.ndarray, shape: tuple[int, int], tile: tuple[int, int, int, int],
                 margin: int = 6) -> tuple[int, int, int, int] | None:
    """Input pixel box ``(x0, y0, x1, y1)`` (end exclusive) feeding an output tile; None if it misses the image.

    The whole image is returned when a tile corner maps to or beyond the vanishing line (no crop is safe then).
    """
    h, w = shape
    x0, y0, x1, y1 = tile
    corners = np.array([[x0 - 0.5, y0 - 0.5, 1], [x1 - 0.5, y0 - 0.5, 1], [x1 - 0.5, y1 - 0.5, 1],
                        [x0 - 0.5, y1 - 0.5, 1]], float)
    Hinv = np.linalg.inv(H)
    centre_w = 1.0 / float(H[2] @ np.array([(w - 1) / 2, (h - 1) / 2, 1.0]))  # weight of the image side
    q = corners @ Hinv.T
    if np.any(q[:, 2] * centre_w <= 0):
        return 0, 0, w, h
    p = q[:, :2] / q[:, 2:3]
    cx0 = max(0, int(np.floor(p[:, 0].min())) - margin)
    cy0 = max(0, int(np.floor(p[:, 1].min())) - margin)
    cx1 = min(w, int(np.ceil(p[:, 0].max())) + margin + 1)
    cy1 = min(h, int(np.ceil(p[:, 1].max())) + margin + 1)
    if cx1 <= cx0 or cy1 <= cy0:
        return None
    return cx0, cy0, cx1, cy1


def preview_scale(size: tuple[int, int], max_side: int) -> float:
    """Scale factor (≤ 1) that brings an image of ``size = (w, h)`` to at most ``max_side`` pixels."""
    return min(1.0, float(max_side) / float(max(size)))


def scaled_homography(H: np.ndarray, scale_in: float | tuple[float, float],
                      scale_out: float | tuple[float, float]) -> np.ndarray:
    """``H`` for images resampled by ``scale_in`` (input) and ``scale_out`` (output).

    A scale is one factor or ``(sx, sy)`` (a reduced image has whole pixels in each direction, so its two factors
    differ slightly). With the pixel-centre convention a pixel ``x`` of an image scaled by ``s`` is at
    ``s (x + 0.5) - 0.5``.
    """
    def S(s: float | tuple[float, float]) -> np.ndarray:
        sx, sy = (s, s) if np.isscalar(s) else s
        return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])

    return S(scale_out) @ np.asarray(H, float) @ np.linalg.inv(S(scale_in))


def preview_image(image: np.ndarray, H: np.ndarray, output_size: tuple[int, int], max_side: int = 900,
                  interpolation: str = "linear") -> tuple[np.ndarray, float]:
    """A reduced normal-case image for previews: the input reduced (area averaging), then warped.

    The preview has whole pixels: its size is ``round(s * output_size)``; it is computed for exactly that size in
    each direction, so stretched over the full output frame (as the stereo view shows it) every output pixel ``X``
    is where the export puts it. Returns the preview and its horizontal scale relative to the full output (output
    pixel ``X`` is at ``scale (X + 0.5) - 0.5`` in the preview).
    """
    s_out = preview_scale(output_size, max_side)
    s_in = min(1.0, s_out * 1.5)  # keep a little more resolution in the input than in the output
    h, w = image.shape[:2]
    if s_in < 1.0:
        small = cv2.resize(image, (max(1, round(w * s_in)), max(1, round(h * s_in))), interpolation=cv2.INTER_AREA)
        scale_in: float | tuple[float, float] = (small.shape[1] / w, small.shape[0] / h)
    else:
        small, scale_in = image, 1.0
    size = (max(1, round(output_size[0] * s_out)), max(1, round(output_size[1] * s_out)))
    scale_out = (size[0] / output_size[0], size[1] / output_size[1])
    return warp_to_normal_case(small, scaled_homography(H, scale_in, scale_out), size, interpolation), scale_out[0]
