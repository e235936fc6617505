"""Sub-pixel fine-tune of a homologous point by normalised cross-correlation.

After the operator clicks a point in the second image, the patch around its partner
in the first image is searched for near the click (or along the epipolar line when
the orientation is known) with OpenCV's ``matchTemplate`` (``TM_CCOEFF_NORMED``);
the integer peak of the score surface is refined to sub-pixel precision by a
least-squares 2-D quadratic fitted to the 3×3 scores around it.

With the uncertainty of the orientation known (:mod:`apdesk.core.optimal`), the search
region is the epipolar band itself: along the line within the search radius of the
guess, across it within the band's half-width at each position (Student's t at σ₀'s
dof times the σ of a homologous point there) — a repeated pattern outside the band is
never picked, and a true partner off the line by the orientation's own uncertainty is
found where it is (the peak is not forced onto the line).

Pure numpy + OpenCV. Only small windows are converted to float, so a 20000×20000
scan costs no full-size copy.

Pixel coordinates follow :mod:`apdesk.core.conventions` (x right, y down, integer
values at pixel centres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["RefineResult", "refine_by_correlation", "MAX_BAND_TO_SEARCH"]

#: Smallest half-width of a template that still carries a useful correlation.
MIN_HALF_PATCH = 3
#: Half-width (px) of the band about the epipolar line in which the peak may lie (a line without uncertainty).
EPIPOLAR_BAND_PX = 1.5
#: A band's half-width is used up to this many times the search radius (cost of the correlation window).
MAX_BAND_TO_SEARCH = 2.0
#: Smallest band half-width searched (px): every column (or row) along the line keeps a pixel centre.
MIN_BAND_PX = 0.75


@dataclass(frozen=True)
class RefineResult:
    """Outcome of :func:`refine_by_correlation`; tests false when refused.

    Attributes
    ----------
    ok : bool
        True when the refined position is accepted.
    xy : (float, float)
        The refined pixel position when ``ok``; otherwise the (unchanged) guess.
    score : float or None
        The correlation coefficient at the peak (−1..1); ``None`` when no correlation
        could be computed. Always finite.
    message : str
        Plain-words outcome for the status bar ("correlation 0.93", or why refused).
    """

    ok: bool
    xy: tuple[float, float]
    score: float | None
    message: str

    def __bool__(self) -> bool:
        return self.ok


def _to_grey(window: np.ndarray) -> np.ndarray:
    """A small image window (grey or RGB/RGBA, any integer or float dtype) → float32 grey."""
    w = np.asarray(window)
    if w.ndim == 3:
        if w.shape[2] == 1:
            w = w[:, :, 0]
        else:
            rgb = w[:, :, :3].astype(np.float32)
            # ITU-R BT.601 luma, as cv2.COLOR_RGB2GRAY (images are RGB in apdesk).
            return (0.299 * rgb[:, :, 0] + 0.587 * rgb[:, :, 1] + 0.114 * rgb[:, :, 2]).astype(np.float32)
    return w.astype(np.float32)


def _quadratic_peak(s: np.ndarray) -> tuple[float, float] | None:
    """Sub-pixel offset (dx, dy) of the maximum of a 3×3 score patch.

    Least-squares fit of ``f = a + b x + c y + d x² + e x y + g y²`` on the grid
    x, y ∈ {−1, 0, 1}; the stationary point solves ``[[2d, e], [e, 2g]] (x, y)ᵀ =
    −(b, c)ᵀ``. Falls back to separate 1-D parabolas when the 2-D fit is not a
    maximum or lands outside the central pixel. ``None`` if neither is usable.
    """
    # Closed forms of the 3×3 least-squares fit (orthogonal design).
    b = (s[:, 2].sum() - s[:, 0].sum()) / 6.0
    c = (s[2, :].sum() - s[0, :].sum()) / 6.0
    d = (s[:, 0].sum() + s[:, 2].sum() - 2.0 * s[:, 1].sum()) / 6.0
    g = (s[0, :].sum() + s[2, :].sum() - 2.0 * s[1, :].sum()) / 6.0
    e = (s[0, 0] + s[2, 2] - s[0, 2] - s[2, 0]) / 4.0
    det = 4.0 * d * g - e * e
    if d < 0 and det > 0:
        dx = (-2.0 * g * b + e * c) / det
        dy = (-2.0 * d * c + e * b) / det
        if abs(dx) <= 1.0 and abs(dy) <= 1.0:
            return float(dx), float(dy)
    # 1-D parabolas through the centre row and column.
    offsets = []
    for left, mid, right in ((s[1, 0], s[1, 1], s[1, 2]), (s[0, 1], s[1, 1], s[2, 1])):
        curv = left - 2.0 * mid + right
        if curv >= 0:
            return None
        offsets.append(float(np.clip(0.5 * (left - right) / curv, -0.5, 0.5)))
    return offsets[0], offsets[1]


def _normalised_line(line) -> tuple[float, float, float] | None:
    a, b, c = (float(v) for v in line)
    n = math.hypot(a, b)
    if not (n > 0 and math.isfinite(n) and math.isfinite(c)):
        return None
    return a / n, b / n, c / n


def _band_along_line(line: tuple[float, float, float], foot: tuple[float, float], r: int,
                     band_half_width) -> tuple[np.ndarray, np.ndarray] | str:
    """``(along (S,), half-width (S,))`` of the band on the line, ``r`` px either side of ``foot``; or why not.

    ``along`` is the signed position along the line's direction ``(b, −a)`` from ``foot``; the
    half-width is clipped to ``[MIN_BAND_PX, MAX_BAND_TO_SEARCH · r]``.
    """
    a, b, _c = line
    along = np.linspace(-float(r), float(r), 2 * max(int(r), 1) + 1)
    at = np.column_stack([foot[0] + b * along, foot[1] - a * along])
    try:
        width = (np.full(len(at), float(band_half_width)) if np.isscalar(band_half_width)
                 else np.asarray(band_half_width(at), dtype=float).reshape(len(at)))
    except (TypeError, ValueError) as exc:
        return f"the epipolar band could not be evaluated: {exc}"
    if not np.all(np.isfinite(width)) or np.any(width < 0):
        return "the epipolar band is not defined here (no redundancy yet): refine without it"
    return along, np.clip(width, MIN_BAND_PX, MAX_BAND_TO_SEARCH * r)


def refine_by_correlation(left_img: np.ndarray, left_xy, right_img: np.ndarray, right_xy_guess,
                          epipolar_line=None, patch: int = 21, search: int = 15,
                          threshold: float = 0.7, band_half_width=None) -> RefineResult:
    """Refine the right-image position of a point by correlation with its left patch.

    Parameters
    ----------
    left_img, right_img : ndarray, shape (H, W) or (H, W, 3)
        The two photographs (uint8 / uint16 / float; colour is RGB and correlated in
        grey). Not copied: only the windows used are converted.
    left_xy : (x, y)
        The point in the left image, pixels (the template centre).
    right_xy_guess : (x, y)
        The operator's click (or the predicted partner) in the right image, pixels.
    epipolar_line : (a, b, c), optional
        The point's epipolar line in the right image, ``a x + b y + c = 0`` in pixels.
        When given, the guess is first moved onto the line, only scores within
        ±1.5 px of it are considered, and the sub-pixel peak is projected onto it.
    patch : int
        Template side in pixels (odd; even values are made odd). Shrunk near the
        left image's border down to 7 px.
    search : int
        Search radius in pixels about the guess (clipped at the right image's border).
    threshold : float
        Smallest accepted correlation coefficient.
    band_half_width : float or callable, optional
        With ``epipolar_line``: the half-width (px) of the line's band in the right image —
        a number, or ``f(xy (M, 2)) -> (M,)`` at positions along the line (e.g.
        :meth:`apdesk.core.stereo.StereoSolution.band_half_width_px`). The search region is
        then the band: within ``search`` px of the guess's foot along the line and within the
        half-width across it (at least :data:`MIN_BAND_PX`, at most
        :data:`MAX_BAND_TO_SEARCH` · ``search``); the sub-pixel peak stays where it is. Without
        it: ±1.5 px of the line in a square window, the peak projected onto the line.

    Returns
    -------
    RefineResult
        ``ok`` with the refined ``xy`` and ``score``, or ``ok=False`` with the
        guess and a message saying why (no texture, off the image, weak or edge peak).

    Notes
    -----
    The template is cut at the integer pixel nearest ``left_xy`` (no resampling, so it
    is not smoothed); the fractional part of ``left_xy`` is added to the matched
    position, which is exact for a locally translated patch.
    """
    try:
        lx, ly = float(left_xy[0]), float(left_xy[1])
        gx, gy = float(right_xy_guess[0]), float(right_xy_guess[1])
    except (TypeError, ValueError, IndexError):
        return RefineResult(False, (0.0, 0.0), None, "refinement needs pixel positions in both images")
    guess = (gx, gy)
    if not all(math.isfinite(v) for v in (lx, ly, gx, gy)):
        return RefineResult(False, guess, None, "refinement needs finite pixel positions")
    if left_img is None or right_img is None:
        return RefineResult(False, guess, None, "both images must be loaded to refine by correlation")

    line = None
    if epipolar_line is not None:
        line = _normalised_line(epipolar_line)
        if line is None:
            return RefineResult(False, guess, None, "the epipolar line is degenerate; refine without it")
        a, b, c = line
        dist = a * gx + b * gy + c
        gx, gy = gx - a * dist, gy - b * dist  # foot of the perpendicular
        rh0, rw0 = right_img.shape[:2]
        if not (-0.5 <= gx <= rw0 - 0.5 and -0.5 <= gy <= rh0 - 0.5):
            return RefineResult(False, guess, None,
                                "the epipolar line passes outside the right image near this point")

    lh, lw = left_img.shape[:2]
    rh, rw = right_img.shape[:2]
    cx, cy = int(round(lx)), int(round(ly))
    if not (0 <= cx < lw and 0 <= cy < lh):
        return RefineResult(False, guess, None, "the left point lies outside the left image")
    half = min(max(int(patch), 2 * MIN_HALF_PATCH + 1) // 2, cx, cy, lw - 1 - cx, lh - 1 - cy)
    if half < MIN_HALF_PATCH:
        return RefineResult(False, guess, None,
                            "the left point is too close to the image border for a correlation patch")
    template = _to_grey(left_img[cy - half:cy + half + 1, cx - half:cx + half + 1])
    t_std = float(template.std())
    t_range = float(template.max() - template.min())
    if not (t_std > 1e-3 * max(1.0, float(np.abs(template).max()))) or t_range <= 0:
        return RefineResult(False, guess, None,
                            "the left patch has no texture (flat grey): place the point by eye")

    # Search window: template centres rx0..rx1 × ry0..ry1, clipped so the template fits.
    rgx, rgy = int(round(gx)), int(round(gy))
    r = max(int(search), 1)
    band = None
    if line is not None and band_half_width is not None:
        band = _band_along_line(line, (gx, gy), r, band_half_width)
        if isinstance(band, str):
            return RefineResult(False, guess, None, band)
    if band is not None:  # the band's bounding box: along ±r, across ± its widest half-width
        a, b, _c = line
        widest = float(band[1].max())
        ex, ey = abs(b) * r + abs(a) * widest, abs(a) * r + abs(b) * widest
        rx0, rx1 = max(int(math.floor(gx - ex)) - 1, half), min(int(math.ceil(gx + ex)) + 1, rw - 1 - half)
        ry0, ry1 = max(int(math.floor(gy - ey)) - 1, half), min(int(math.ceil(gy + ey)) + 1, rh - 1 - half)
    else:
        rx0, rx1 = max(rgx - r, half), min(rgx + r, rw - 1 - half)
        ry0, ry1 = max(rgy - r, half), min(rgy + r, rh - 1 - half)
    if rx1 - rx0 < 2 or ry1 - ry0 < 2:
        return RefineResult(False, guess, None,
                            "the right point is too close to the image border to search around it")
    window = _to_grey(right_img[ry0 - half:ry1 + half + 1, rx0 - half:rx1 + half + 1])
    scores = cv2.matchTemplate(window, template, cv2.TM_CCOEFF_NORMED)
    # Flat stretches of the search window give 0/0: count them as no match.
    scores = np.nan_to_num(scores, nan=-1.0, posinf=-1.0, neginf=-1.0)
    scores = np.clip(scores, -1.0, 1.0)

    candidates = scores
    if line is not None:
        a, b, c = line
        ys, xs = np.mgrid[ry0:ry1 + 1, rx0:rx1 + 1]
        if band is not None:  # within the band's half-width at the position along the line, within r along it
            along = b * (xs - gx) - a * (ys - gy)
            width = np.interp(along, band[0], band[1])
            near = (np.abs(a * xs + b * ys + c) <= width) & (np.abs(along) <= r)
        else:
            near = np.abs(a * xs + b * ys + c) <= EPIPOLAR_BAND_PX
        if not near.any():
            return RefineResult(False, guess, None, "the epipolar line does not pass through the search window")
        candidates = np.where(near, scores, -np.inf)
    j, i = np.unravel_index(int(np.argmax(candidates)), candidates.shape)
    best = float(scores[j, i])
    if best < threshold:
        where = " inside the epipolar band" if band is not None else ""
        return RefineResult(False, guess, best,
                            f"correlation {best:.2f}{where} is below the threshold {threshold:.2f}: no reliable match")
    if not (0 < i < scores.shape[1] - 1 and 0 < j < scores.shape[0] - 1):
        return RefineResult(False, guess, best,
                            "the best match lies at the edge of the search window: click closer or search wider")
    offset = _quadratic_peak(scores[j - 1:j + 2, i - 1:i + 2].astype(float))
    if offset is None:
        return RefineResult(False, guess, best, "the correlation peak is not well defined (repetitive texture?)")
    x = rx0 + i + offset[0] + (lx - cx)
    y = ry0 + j + offset[1] + (ly - cy)
    if line is not None and band is None:
        a, b, c = line
        dist = a * x + b * y + c
        x, y = x - a * dist, y - b * dist
    if not (math.isfinite(x) and math.isfinite(y)):
        return RefineResult(False, guess, best, "the correlation peak could not be located")
    return RefineResult(True, (float(x), float(y)), best, f"correlation {best:.2f}")
