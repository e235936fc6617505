"""The floating mark of a normal-case pair: a position and an x-parallax → both photographs, the model, the object.

A floating mark is one point of the stereo model, set by the operator in the normal-case pair (Brandstätter 1996,
sections 3.3–3.4): its position ``(x, y)`` in the left normal-case image and its horizontal parallax
``p = x′ − x″`` put its right image at ``(x − p, y)`` on the same row (the normal case has no vertical parallax,
3.4.1). Everything the stereo view shows and records is computed here, without Qt, so a command line can print
the same figures:

* :class:`StereoGeometry` — what a mark needs of a normal-case pair: the two homographies (input pixel → output
  pixel), the photographs' sizes, the measured parallax range and the pair's
  :class:`~apdesk.core.parallax.ParallaxModel` (model and, with five or more control points, object coordinates
  of an output pixel and its parallax);
* :func:`read_marks` — vectorised: marks ``(x, y, p)`` → original pixels of both photographs (the inverse
  homographies of the export), the relative model ``ȳ`` (2.3.4 with the normal-case bundles) and object
  coordinates (1.5.1); :func:`read_mark` for one;
* :func:`auto_parallax` — the parallax of a mark by normalised cross-correlation along its row
  (:func:`apdesk.matching.ncc.refine_by_correlation` on small windows of the normal-case images resampled from
  the photographs at full resolution);
* :func:`point_of_mark` — the homologous point a recorded mark becomes.

Pixel coordinates follow :mod:`apdesk.core.conventions` (x right, y down, integers at pixel centres), in the
photographs ("original") and in the normal-case images ("output") alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import cv2
import numpy as np

from apdesk.core.parallax import ParallaxModel, right_pixels_from_parallax
from apdesk.core.rectification import apply_homography
from apdesk.matching.ncc import refine_by_correlation
from apdesk.project.model import Point

__all__ = ["StereoGeometry", "MarkReading", "ParallaxMatch", "read_marks", "read_mark", "auto_parallax",
           "point_of_mark", "reading_text", "MEASURED_DECIMALS", "AUTO_PATCH", "AUTO_MARGIN_PX"]

#: A recorded mark's pixel positions are kept to 1/1000 px, as a click in the image panes.
MEASURED_DECIMALS = 3
#: Side of the correlation template of :func:`auto_parallax` [output px].
AUTO_PATCH = 21
#: Margin added on both sides of the measured points' parallax range when :func:`auto_parallax` searches [px].
AUTO_MARGIN_PX = 8.0


@dataclass(frozen=True)
class StereoGeometry:
    """What a floating mark needs of a normal-case pair.

    Attributes
    ----------
    H_left, H_right : ndarray (3, 3)
        Input pixel ``(x, y, 1)`` → output pixel of each image (1-last), as in ``normal_case.json``.
    output_size : (int, int)
        ``(width, height)`` of the normal-case images [px].
    left_size, right_size : (int, int)
        ``(width, height)`` of the photographs [px].
    parallax_model : ParallaxModel
        ``(1, ȳ) ∝ Q (1, col, row, p)`` of the pair and, with five or more control points, the model → object
        projectivity (:func:`apdesk.core.parallax.parallax_model_with_control`); tests false when the pair has no
        bundles (then the marks have no model coordinates).
    parallax_range : (float, float)
        Smallest and largest horizontal parallax ``x′ − x″`` of the measured points [output px].
    """

    H_left: np.ndarray
    H_right: np.ndarray
    output_size: tuple[int, int]
    left_size: tuple[int, int]
    right_size: tuple[int, int]
    parallax_model: ParallaxModel = field(default_factory=lambda: ParallaxModel(error_code="no_bundles"))
    parallax_range: tuple[float, float] = (0.0, 0.0)
    H_left_inv: np.ndarray = field(init=False, repr=False)
    H_right_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "H_left", np.asarray(self.H_left, float))
        object.__setattr__(self, "H_right", np.asarray(self.H_right, float))
        object.__setattr__(self, "H_left_inv", np.linalg.inv(self.H_left))
        object.__setattr__(self, "H_right_inv", np.linalg.inv(self.H_right))

    @classmethod
    def from_pair(cls, pair: Any, parallax_model: ParallaxModel, left_size: Sequence[int],
                  right_size: Sequence[int]) -> "StereoGeometry":
        """The geometry of a verified normal-case pair with its parallax model.

        ``pair`` is an :class:`apdesk.export.normal_case_pair.NormalCasePair` (read: ``H_left``, ``H_right``,
        ``output_size``, ``horizontal_parallax_px``); ``parallax_model`` that of
        :func:`apdesk.export.dense_model.parallax_model_of_pair` for the pair and the project's points.
        """
        horizontal = getattr(pair, "horizontal_parallax_px", None) or {}
        lo, hi = float(horizontal.get("min", 0.0)), float(horizontal.get("max", 0.0))
        return cls(pair.H_left, pair.H_right, tuple(int(v) for v in pair.output_size),
                   tuple(int(v) for v in left_size), tuple(int(v) for v in right_size), parallax_model,
                   (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else (0.0, 0.0))

    @property
    def has_model(self) -> bool:
        """True when model coordinates can be read (the pair has its bundles)."""
        return bool(self.parallax_model)

    @property
    def has_object(self) -> bool:
        """True with a model → object transformation (five or more control points)."""
        return bool(self.parallax_model) and self.parallax_model.frame == "object"

    def output_of_pixels(self, side: str, xy: np.ndarray) -> np.ndarray:
        """Output pixels ``(N, 2)`` of photograph pixels ``(N, 2)`` of one side (non-finite on its vanishing line)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return apply_homography(self.H_left if side == "left" else self.H_right, xy)

    def pixels_of_output(self, side: str, xy: np.ndarray) -> np.ndarray:
        """Photograph pixels ``(N, 2)`` of output pixels ``(N, 2)`` of one side (the inverse homography).

        Non-finite for an output pixel on the vanishing line of the inverse (far off the photograph).
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            return apply_homography(self.H_left_inv if side == "left" else self.H_right_inv, xy)


@dataclass(frozen=True)
class MarkReading:
    """What a floating mark reads (one mark; :func:`read_marks` gives arrays of the same fields).

    Attributes
    ----------
    output_left, output_right : (float, float)
        The mark in the left and right normal-case image: ``(x, y)`` and ``(x − p, y)`` [output px].
    parallax : float
        ``p = x′ − x″`` [output px].
    left_xy, right_xy : (float, float)
        The mark in the left and right photograph [px].
    inside : bool
        Both positions lie on their photographs (``-0.5 .. W − 0.5``, ``-0.5 .. H − 0.5``).
    model : (float, float, float) or None
        Relative model ``ȳ`` (basic-point affine coordinates); ``None`` without the normal-case bundles.
    object_xyz : (float, float, float) or None
        Object coordinates with five or more control points, else ``None``.
    """

    output_left: tuple[float, float]
    output_right: tuple[float, float]
    parallax: float
    left_xy: tuple[float, float]
    right_xy: tuple[float, float]
    inside: bool
    model: tuple[float, float, float] | None = None
    object_xyz: tuple[float, float, float] | None = None

    def where_outside(self, geometry: StereoGeometry) -> str:
        """``""`` when inside, else which photograph(s) the mark misses, for a message."""
        off = [side for side, xy, size in (("left", self.left_xy, geometry.left_size),
                                           ("right", self.right_xy, geometry.right_size))
               if not _on_image(np.array([xy]), size)[0]]
        return " and ".join(off)


def _on_image(xy: np.ndarray, size: Sequence[int]) -> np.ndarray:
    w, h = size
    x, y = xy[:, 0], xy[:, 1]
    return np.isfinite(x) & np.isfinite(y) & (x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5)


def read_marks(geometry: StereoGeometry, x: np.ndarray, y: np.ndarray, parallax: np.ndarray) -> dict[str, np.ndarray]:
    """Read many floating marks at once (no per-mark Python).

    Parameters
    ----------
    geometry : StereoGeometry
    x, y : array_like (N,)
        The marks in the left normal-case image [output px].
    parallax : array_like (N,)
        Horizontal parallaxes ``p = x′ − x″`` [output px].

    Returns
    -------
    dict of ndarray
        ``"output_left" (N, 2)``, ``"output_right" (N, 2)`` (the parallax equation), ``"left_xy" (N, 2)``,
        ``"right_xy" (N, 2)`` (photograph pixels, by the inverse homographies), ``"inside" (N,)`` bool,
        ``"model" (N, 3)`` (NaN without bundles) and ``"object" (N, 3)`` (NaN without control).

    Notes
    -----
    The right image of a mark is ``(x − p, y)``: in the normal case both images of a point lie on one row
    (``x′1 = x″1``, 3.4.1 with 3.2.3), :func:`apdesk.core.parallax.right_pixels_from_parallax`. The model point
    is the intersection (2.3.4) of the two normal-case rays (3.3.8–3.3.9, or the bundles of 3.2 item f), written
    as the projectivity ``(1, ȳ) ∝ Q (1, x, y, p)`` of :class:`apdesk.core.parallax.ParallaxModel`; object
    coordinates by ``μ (1, X) = M* (1, ȳ)`` (1.5.1).
    """
    x, y, p = np.broadcast_arrays(*(np.asarray(v, float).ravel() for v in (x, y, parallax)))
    out_left = np.column_stack([x, y])
    out_right = right_pixels_from_parallax(out_left, p)
    left_xy = geometry.pixels_of_output("left", out_left)
    right_xy = geometry.pixels_of_output("right", out_right)
    inside = _on_image(left_xy, geometry.left_size) & _on_image(right_xy, geometry.right_size)
    n = len(x)
    model, obj = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    if geometry.has_model:
        with np.errstate(divide="ignore", invalid="ignore"):
            model = geometry.parallax_model.model_points(out_left, p)
            if geometry.has_object:
                obj = geometry.parallax_model.points(out_left, p)
        model = np.where(np.isfinite(model), model, np.nan)
        obj = np.where(np.isfinite(obj), obj, np.nan)
    return {"output_left": out_left, "output_right": out_right, "left_xy": left_xy, "right_xy": right_xy,
            "inside": inside, "model": model, "object": obj}


def _finite_tuple(values: np.ndarray) -> tuple[float, ...] | None:
    return tuple(float(v) for v in values) if np.all(np.isfinite(values)) else None


def read_mark(geometry: StereoGeometry, x: float, y: float, parallax: float) -> MarkReading:
    """One floating mark (:func:`read_marks`), with ``None`` for what cannot be read (never NaN)."""
    r = read_marks(geometry, [x], [y], [parallax])
    return MarkReading(
        output_left=(float(x), float(y)), output_right=tuple(float(v) for v in r["output_right"][0]),
        parallax=float(parallax),
        left_xy=tuple(float(v) for v in r["left_xy"][0]), right_xy=tuple(float(v) for v in r["right_xy"][0]),
        inside=bool(r["inside"][0]), model=_finite_tuple(r["model"][0]), object_xyz=_finite_tuple(r["object"][0]))


# ---- correlation along the row ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParallaxMatch:
    """Outcome of :func:`auto_parallax`; tests false when no reliable match was found.

    ``parallax`` is the matched ``x′ − x″`` when ``ok`` (else the guess), ``score`` the correlation coefficient at
    the peak (``None`` when none could be computed), ``message`` one line for the status bar.
    """

    ok: bool
    parallax: float
    score: float | None
    message: str

    def __bool__(self) -> bool:
        return self.ok


def _output_window(image: np.ndarray, H: np.ndarray, x0: float, y0: float, width: int, height: int) -> np.ndarray:
    """The normal-case image of ``H`` on the output pixels ``x0 + i``, ``y0 + j`` (``i < width``, ``j < height``).

    ``cv2.warpPerspective`` of the photograph with ``H`` shifted by ``(−x0, −y0)`` (fractional shifts allowed):
    only the window's pixels are computed, whatever the photograph's size. Pixels off the photograph are 0.
    """
    shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    return cv2.warpPerspective(image, shift @ H, (int(width), int(height)), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def auto_parallax(geometry: StereoGeometry, left_image: np.ndarray, right_image: np.ndarray, x: float, y: float,
                  search: tuple[float, float] | None = None, patch: int = AUTO_PATCH,
                  threshold: float = 0.7) -> ParallaxMatch:
    """The parallax of the mark at ``(x, y)`` (left normal-case image) by correlation along its row.

    Parameters
    ----------
    geometry : StereoGeometry
    left_image, right_image : ndarray (h, w) or (h, w, c)
        The photographs at full resolution (uint8 / uint16; colour is correlated in grey).
    x, y : float
        The mark in the left normal-case image [output px].
    search : (float, float), optional
        Parallax interval to search [output px]; default the measured points' range widened by
        :data:`AUTO_MARGIN_PX` on both sides.
    patch, threshold
        Template side [px] and the smallest accepted coefficient (:func:`apdesk.matching.ncc.
        refine_by_correlation`).

    Returns
    -------
    ParallaxMatch
        The parallax with sub-pixel precision (a quadratic fitted to the scores) or why there is none.

    Notes
    -----
    Both windows are resampled from the photographs with the export's homographies, the left one centred on the
    mark exactly (so the template is not shifted by rounding), the right one on the same row ``y`` — the
    epipolar line of the mark in the normal case — over the columns ``x − p`` of the searched interval; the
    correlation peak is searched within the band of that row only.
    """
    if not (math.isfinite(x) and math.isfinite(y)):
        return ParallaxMatch(False, 0.0, None, "the mark has no position")
    lo, hi = search if search is not None else (geometry.parallax_range[0] - AUTO_MARGIN_PX,
                                                geometry.parallax_range[1] + AUTO_MARGIN_PX)
    lo, hi = float(min(lo, hi)), float(max(lo, hi))
    centre = 0.5 * (lo + hi)
    radius = max(3, int(math.ceil(0.5 * (hi - lo))))
    half = max(int(patch), 7) // 2
    side = 2 * half + 3  # the template and a pixel of context around it
    left = _output_window(left_image, geometry.H_left, x - (half + 1), y - (half + 1), side, side)
    rows = 2 * half + 5
    gx = x - centre  # where the right image of the mark is expected (output column)
    cols = 2 * (radius + half) + 5
    rx0, ry0 = gx - (radius + half + 2), y - (half + 2)
    right = _output_window(right_image, geometry.H_right, rx0, ry0, cols, rows)
    result = refine_by_correlation(left, (half + 1.0, half + 1.0), right, (gx - rx0, y - ry0),
                                   epipolar_line=(0.0, 1.0, -(y - ry0)), patch=2 * half + 1, search=radius,
                                   threshold=threshold)
    guess = float(centre)
    if not result:
        return ParallaxMatch(False, guess, result.score, result.message)
    parallax = float(x - (result.xy[0] + rx0))
    if not math.isfinite(parallax):
        return ParallaxMatch(False, guess, result.score, "the correlation peak could not be located")
    return ParallaxMatch(True, parallax, result.score, f"correlation {result.score:.2f}")


# ---- recording ---------------------------------------------------------------------------------------------------
def point_of_mark(reading: MarkReading, point_id: str) -> Point:
    """The homologous point a recorded mark becomes: its two photograph positions to 1/1000 px.

    Raises ``ValueError`` when the mark misses a photograph (:attr:`MarkReading.inside`).
    """
    if not reading.inside:
        raise ValueError("the floating mark lies off a photograph")
    left = tuple(round(v, MEASURED_DECIMALS) for v in reading.left_xy)
    right = tuple(round(v, MEASURED_DECIMALS) for v in reading.right_xy)
    return Point(str(point_id), None, left, right)


def _signed(value: float, decimals: int = 2) -> str:
    text = f"{value:+.{decimals}f}"
    return "0." + "0" * decimals if text.lstrip("+-") == "0." + "0" * decimals else text.replace("-", "−")


def reading_text(reading: MarkReading, geometry: StereoGeometry | None = None) -> str:
    """The status line of a floating mark: parallax, both photographs, model and (with control) object.

    ``"p = x′−x″ +3.40 px · left 241.32, 180.07 · right 238.10, 181.66 px · model ȳ 0.41230 0.22310 0.11800 ·
    object X 12.345 Y −3.210 Z 4.567"``; says so when the mark is off a photograph. The window and a command
    line print the same.
    """
    def xy_text(xy: tuple[float, float]) -> str:
        return f"{xy[0]:.2f}, {xy[1]:.2f}" if all(math.isfinite(v) for v in xy) else "—"

    parts = [f"p = x′−x″ {_signed(reading.parallax)} px", f"left {xy_text(reading.left_xy)}",
             f"right {xy_text(reading.right_xy)} px"]
    if geometry is not None and not reading.inside:
        parts.append(f"off the {reading.where_outside(geometry)} photograph")
    if reading.model is not None:
        parts.append("model ȳ " + " ".join(_signed(v, 5) for v in reading.model))
    if reading.object_xyz is not None:
        X, Y, Z = reading.object_xyz
        parts.append(f"object X {_signed(X, 3)} Y {_signed(Y, 3)} Z {_signed(Z, 3)}")
    return " · ".join(parts)
