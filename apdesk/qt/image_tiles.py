"""Display pyramid for photographs of any size (a 20000 x 20000 scan included).

The pane never hands the full image to pyqtgraph. It asks :class:`DisplayPyramid`
for a :class:`DisplayPatch`: the visible part of the image at about screen
resolution, taken from the coarsest pyramid level that is still fine enough, as
``uint8`` with fixed levels (no float copies, no auto-levels). The patch says which
pixel rectangle it covers, so the pane places it with
:func:`apdesk.qt.image_pane.set_pixel_rect` and view coordinates stay pixel
coordinates.

Memory: the base level *is* the loaded ``uint8`` array (no copy); levels 1/4, 1/16,
... add about 7 % (1/16 + 1/256 + ...). 16-bit or float images are converted to
``uint8`` once, in row chunks, with a percentile stretch measured on a subsample.

No Qt here on purpose: the pyramid is built in a loader thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

#: Linear reduction between pyramid levels.
LEVEL_FACTOR = 4
#: Images up to this many pixels are shown whole, without re-cropping on pan/zoom.
WHOLE_IMAGE_PIXELS = 4096 * 4096
#: Smallest edge of the coarsest level.
COARSEST_EDGE = 512
#: Extra margin (fraction of the visible size, each side) cropped around the view
#: so that small pans need no new patch.
PATCH_MARGIN = 0.25
#: Rows converted per chunk when stretching 16-bit / float data to 8 bit.
_CHUNK_ROWS = 512
#: Output rows reduced per chunk when building a level (a multiple of every factor).
_REDUCE_CHUNK_ROWS = 256

#: ``progress(fraction)`` with ``0 <= fraction <= 1``; it may raise to abandon the work.
Progress = Callable[[float], None]


def _report(progress: Progress | None, fraction: float) -> None:
    if progress is not None:
        progress(min(max(float(fraction), 0.0), 1.0))


@dataclass(frozen=True)
class DisplayPatch:
    """A displayable piece of the image.

    Attributes
    ----------
    data : ndarray, uint8, (h, w) or (h, w, 3)
        C-contiguous display data (row-major).
    x0, y0 : int
        Pixel (column, row) of the image whose *top-left corner* the patch starts at.
    width_px, height_px : int
        Extent of the patch in image pixels (``data`` may be coarser: each display
        texel then covers several image pixels).
    """

    data: np.ndarray
    x0: int
    y0: int
    width_px: int
    height_px: int

    def covers(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """True when the pixel box ``[x0, x1] x [y0, y1]`` lies inside the patch."""
        return (x0 >= self.x0 - 0.5 and y0 >= self.y0 - 0.5
                and x1 <= self.x0 + self.width_px - 0.5 and y1 <= self.y0 + self.height_px - 0.5)


def display_uint8(image: np.ndarray, progress: Progress | None = None) -> np.ndarray:
    """The image as ``uint8`` for display (returned unchanged when it already is).

    Parameters
    ----------
    image : ndarray, (H, W) or (H, W, 3) or (H, W, 4)
        Grey or RGB(A) data of any integer or float dtype.
    progress : callable, optional
        Called with the fraction of rows converted after each chunk; may raise to stop.

    Returns
    -------
    ndarray, uint8
        ``image`` itself for 8-bit input. Otherwise a new array stretched between the
        0.2 and 99.8 percentiles of a subsample, converted in row chunks (no
        full-size float temporary). Alpha channels are dropped.
    """
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[:, :, :3]
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.bool_:
        return image.astype(np.uint8) * np.uint8(255)
    step = max(1, int(math.sqrt(image.shape[0] * image.shape[1] / 1.0e6)))
    sample = np.asarray(image[::step, ::step], dtype=np.float64)
    sample = sample[np.isfinite(sample)]
    if sample.size == 0:
        return np.zeros(image.shape, dtype=np.uint8)
    low, high = np.percentile(sample, [0.2, 99.8])
    if not high > low:
        low, high = float(sample.min()), float(sample.max())
    scale = 255.0 / (high - low) if high > low else 0.0
    out = np.empty(image.shape, dtype=np.uint8)
    for r in range(0, image.shape[0], _CHUNK_ROWS):
        chunk = np.asarray(image[r:r + _CHUNK_ROWS], dtype=np.float32)
        np.nan_to_num(chunk, copy=False, nan=low, posinf=high, neginf=low)
        chunk -= low
        chunk *= scale
        np.clip(chunk, 0.0, 255.0, out=chunk)
        out[r:r + _CHUNK_ROWS] = chunk.astype(np.uint8)
        _report(progress, (r + _CHUNK_ROWS) / image.shape[0])
    return out


def _reduce(level: np.ndarray, factor: int, progress: Progress | None = None) -> np.ndarray:
    """Area-average ``level`` by an integer ``factor`` (the ragged last block is dropped).

    Reduced in bands of whole blocks (``INTER_AREA`` with an integer factor is the exact
    block mean, so the bands join seamlessly); ``progress`` hears the fraction done.
    """
    h = level.shape[0] // factor
    w = level.shape[1] // factor
    out = np.empty((h, w) + level.shape[2:], dtype=level.dtype)
    for r in range(0, h, _REDUCE_CHUNK_ROWS):
        r1 = min(h, r + _REDUCE_CHUNK_ROWS)
        band = level[r * factor:r1 * factor, :w * factor]
        out[r:r1] = cv2.resize(band, (w, r1 - r), interpolation=cv2.INTER_AREA).reshape(out[r:r1].shape)
        _report(progress, r1 / h)
    return out


class DisplayPyramid:
    """uint8 levels at full, 1/4, 1/16, ... resolution of one photograph.

    Parameters
    ----------
    image : ndarray, (H, W) or (H, W, 3)
        The photograph; converted with :func:`display_uint8` (8-bit data is kept
        as is, not copied).
    progress : callable, optional
        ``progress(fraction)`` while the levels are built (conversion to 8 bit and each
        reduction weighted by the pixels it reads); it may raise to abandon the build.

    Attributes
    ----------
    width, height : int
        Size of the full-resolution image in pixels.
    levels : list of (factor, ndarray)
        ``factor`` image pixels per level texel, ascending; ``levels[0]`` is the base.
    """

    def __init__(self, image: np.ndarray, progress: Progress | None = None) -> None:
        image = np.asarray(image)
        pixels = float(image.shape[0] * image.shape[1])
        big = pixels > WHOLE_IMAGE_PIXELS
        # work units in pixels read: conversion (when needed), then each level 1/16 of the last
        convert = 0.0 if image.dtype == np.uint8 else pixels
        total = convert + (pixels * 16.0 / 15.0 if big else 0.0)

        def stage(done: float, size: float) -> Progress | None:
            if progress is None or total <= 0:
                return None
            return lambda fraction: progress((done + fraction * size) / total)

        base = display_uint8(image, stage(0.0, convert))
        del image
        self.height, self.width = int(base.shape[0]), int(base.shape[1])
        self.levels: list[tuple[int, np.ndarray]] = [(1, base)]
        done = convert
        if big:
            factor, level = 1, base
            while max(level.shape[:2]) > COARSEST_EDGE and min(level.shape[:2]) >= 2 * LEVEL_FACTOR:
                size = float(level.shape[0] * level.shape[1])
                level = _reduce(level, LEVEL_FACTOR, stage(done, size))
                done += size
                factor *= LEVEL_FACTOR
                self.levels.append((factor, level))
        _report(progress, 1.0)

    @property
    def base(self) -> np.ndarray:
        """The full-resolution uint8 image (for the loupe and for correlation)."""
        return self.levels[0][1]

    @property
    def shows_whole(self) -> bool:
        """True when the image is small enough to be displayed whole at full resolution."""
        return len(self.levels) == 1

    @property
    def nbytes(self) -> int:
        return sum(level.nbytes for _, level in self.levels)

    def whole_patch(self) -> DisplayPatch:
        """The whole image at the coarsest level that keeps it under the whole-image budget."""
        for factor, level in self.levels:
            if level.shape[0] * level.shape[1] <= WHOLE_IMAGE_PIXELS:
                return self._patch(factor, level, 0, 0, level.shape[1], level.shape[0])
        factor, level = self.levels[-1]
        return self._patch(factor, level, 0, 0, level.shape[1], level.shape[0])

    def patch_for_view(self, x0: float, y0: float, x1: float, y1: float,
                       screen_width: int, screen_height: int) -> DisplayPatch:
        """The patch to show when pixels ``[x0, x1] x [y0, y1]`` fill a screen area.

        Parameters
        ----------
        x0, y0, x1, y1 : float
            Visible pixel box (view coordinates).
        screen_width, screen_height : int
            Size of the viewport in device pixels.

        Returns
        -------
        DisplayPatch
            At most about ``(1 + 2 * PATCH_MARGIN)`` times the screen size in texels.
        """
        if self.shows_whole:
            return self.whole_patch()
        vis_w = max(x1 - x0, 1.0)
        vis_h = max(y1 - y0, 1.0)
        x0 -= PATCH_MARGIN * vis_w
        x1 += PATCH_MARGIN * vis_w
        y0 -= PATCH_MARGIN * vis_h
        y1 += PATCH_MARGIN * vis_h
        # image pixels per screen pixel
        needed = max(vis_w / max(screen_width, 1), vis_h / max(screen_height, 1), 1e-9)
        factor, level = self.levels[0]
        for f, lvl in self.levels:
            if f <= needed:
                factor, level = f, lvl
        lx0 = max(0, int(math.floor((x0 + 0.5) / factor)))
        ly0 = max(0, int(math.floor((y0 + 0.5) / factor)))
        lx1 = min(level.shape[1], int(math.ceil((x1 + 0.5) / factor)))
        ly1 = min(level.shape[0], int(math.ceil((y1 + 0.5) / factor)))
        if lx1 <= lx0 or ly1 <= ly0:  # view entirely off the image
            lx0, ly0, lx1, ly1 = 0, 0, min(1, level.shape[1]), min(1, level.shape[0])
        residual = needed / factor
        return self._patch(factor, level, lx0, ly0, lx1, ly1, residual)

    @staticmethod
    def _patch(factor: int, level: np.ndarray, lx0: int, ly0: int, lx1: int, ly1: int,
               residual: float = 1.0) -> DisplayPatch:
        data = level[ly0:ly1, lx0:lx1]
        if residual >= 1.5:  # still much finer than the screen: area-average the crop
            w = max(1, int(round((lx1 - lx0) / residual)))
            h = max(1, int(round((ly1 - ly0) / residual)))
            data = cv2.resize(data, (w, h), interpolation=cv2.INTER_AREA)
        data = np.ascontiguousarray(data)
        return DisplayPatch(data, lx0 * factor, ly0 * factor, (lx1 - lx0) * factor, (ly1 - ly0) * factor)
