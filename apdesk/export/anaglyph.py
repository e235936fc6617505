"""Stereo views of a normal-case pair: red-cyan anaglyph and side-by-side image.

Images are ``uint8`` / ``uint16``, grey ``(H, W)`` or colour ``(H, W, 3)`` in RGB order (as
:func:`apdesk.io.images.load_image` returns them). Both inputs of one product must have the same size (they come
out of the normal-case export on one canvas).
"""

from __future__ import annotations

import cv2
import numpy as np


def grey(image: np.ndarray) -> np.ndarray:
    """Luma of an RGB image (ITU-R 601 weights, as OpenCV), or the image itself if already grey."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    raise ValueError(f"expected a grey (H, W) or RGB (H, W, 3) image, got shape {image.shape}")


def common_dtype(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bring two images to one dtype: 16-bit is reduced to 8-bit when the other is 8-bit."""
    if a.dtype == b.dtype:
        return a, b
    to8 = lambda im: (im >> 8).astype(np.uint8) if im.dtype == np.uint16 else im  # noqa: E731
    return to8(a), to8(b)


def anaglyph(left: np.ndarray, right: np.ndarray, order: str = "RGB") -> np.ndarray:
    """Red-cyan anaglyph: red = grey of the left image, green and blue = grey of the right image.

    Parameters
    ----------
    left, right : ndarray
        The normal-case images (same height and width).
    order : {"RGB", "BGR"}
        Channel order of the result (``"BGR"`` to hand it to ``cv2.imwrite`` without a copy).
    """
    if left.shape[:2] != right.shape[:2]:
        raise ValueError(f"the two images differ in size: {left.shape[:2]} vs {right.shape[:2]}")
    gl, gr = common_dtype(grey(left), grey(right))
    return cv2.merge([gl, gr, gr] if order == "RGB" else [gr, gr, gl])


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 0) -> np.ndarray:
    """Left and right image next to each other (parallel viewing), separated by ``gap`` black columns."""
    if left.shape[0] != right.shape[0]:
        raise ValueError(f"the two images differ in height: {left.shape[0]} vs {right.shape[0]}")
    left, right = common_dtype(left, right)
    if left.ndim != right.ndim:
        left, right = (im if im.ndim == 3 else cv2.cvtColor(im, cv2.COLOR_GRAY2RGB) for im in (left, right))
    spacer = np.zeros((left.shape[0], max(0, int(gap))) + left.shape[2:], dtype=left.dtype)
    return np.concatenate([left, spacer, right], axis=1)
