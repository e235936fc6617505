"""Suggested homologous points: where to measure next, found by features, kept by the band, refined by NCC.

:func:`suggest_points` finds candidate pairs with OpenCV features (SIFT, or ORB, with Lowe's ratio test
and mutual best matches), keeps those inside the 95 % epipolar band of the current solution
(:meth:`apdesk.core.stereo.StereoSolution.band_half_width_px`, Student's t at σ₀'s dof) — or, before the
pair is solved with redundancy, those of a robust OpenCV USAC estimate (MAGSAC) — refines each right
position by normalised cross-correlation inside that band (:func:`apdesk.matching.ncc.refine_by_correlation`),
drops every candidate within :data:`DUPLICATE_PX` of a measured point (or of a better candidate), and
ranks them by how much measuring each strengthens the solution (:func:`rank_candidates`, which says what is
ranked and why): first, while G3 lies nearly in the plane of G0, G1, G2, the candidates that would pass the
G3 test in its place; then, greedily, those that most narrow the predicted epipolar band over the image
(the information they add to F's covariance, H&Z 5.2.3, Sherman–Morrison) — which favours empty regions
of the image and, in a near-planar or near-critical configuration, the points off the fitted plane or
surface. Each suggestion carries its reasons (``"g3"``, ``"lifts"``, ``"empty"``, ``"narrows"``), which
``apdesk suggest`` prints and Tools ▸ Suggest lists.

Nothing here is accepted into a project: the caller (``apdesk suggest``, Tools ▸ Suggest) lists them.
Pure numpy + OpenCV, no Qt.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import cv2
import numpy as np

from apdesk.core import critical, optimal
from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.matching.ncc import refine_by_correlation
from apdesk.project.model import Point

logger = logging.getLogger(__name__)

__all__ = ["Suggestion", "Suggestions", "suggest_points", "rank_candidates", "Ranking", "CandidateRank",
           "accepted_point", "fresh_ids", "FEATURES", "DUPLICATE_PX", "SUGGESTED_KEY", "RATIO_TEST", "DEFAULT_MAX",
           "REASONS", "COVERAGE_CELLS", "WEAK_CONFIGURATIONS", "SearchCancelled"]

#: Feature detectors offered.
FEATURES = ("sift", "orb")
#: Lowe's ratio: the best match must be this much closer than the second best.
RATIO_TEST = 0.75
#: A candidate this close (px, either image) to a measured point or to a better candidate is a duplicate.
DUPLICATE_PX = 5.0
#: How many suggestions by default.
DEFAULT_MAX = 200
#: ``Point.extra`` key that marks an accepted suggestion (``True``).
SUGGESTED_KEY = "suggested"
#: NCC fine-tune of a candidate: patch side, search radius along the line (px), smallest coefficient.
REFINE_PATCH, REFINE_SEARCH, REFINE_THRESHOLD = 15, 3, 0.8
#: Before the band exists: the USAC (MAGSAC) inlier threshold and the band it stands for (px).
USAC_THRESHOLD_PX = 1.0
USAC_BAND_PX = 2.0
#: Features per image.
MAX_FEATURES = 4000
#: Seed of the randomised kd-trees of the SIFT matcher (the window and ``apdesk suggest`` list the same points).
FLANN_SEED = 0
#: Probe pairs of the band's predicted narrowing (candidates, spread evenly over the occupied grid cells).
MAX_PROBES = 200
#: The left image's grid (cells per side) of the coverage: every occupied cell weighs alike in the band's
#: objective, and a pick in a cell without measured points "fills an empty region".
COVERAGE_CELLS = 4
#: While G3 is nearly in the plane G0G1G2: this many candidates of largest parallax are tested as G3 ...
G3_PRESELECT = 20
#: ... and at most this many that pass come first.
G3_CANDIDATES = 3
#: The diagnosis findings about G3's choice (:mod:`apdesk.core.critical`: nearly in the plane G0G1G2; its image on
#: a line through two basic points, restriction a; on G1G2, restriction b) that a better G3 mends.
G3_FINDINGS = {"g3_in_basic_plane": "G3 lies nearly in the plane of G0, G1, G2",
               "g3_coplanar": "G3's image lies nearly on a line through two basic points (restriction a)",
               "centre_on_plane_E": "G3's image lies nearly on the line G1G2 (restriction b)"}
#: With a covariance, the ranking's head takes only candidates this close (in σ of their predicted spread)
#: to their current epipolar line; the others follow (see :func:`rank_candidates`, "Reliability").
RELIABLE_SIGMA = 1.5
#: The diagnosis findings (:mod:`apdesk.core.critical`, section 2.3) under which picks that resolve F's weakest
#: directions "lift" the configuration.
WEAK_CONFIGURATIONS = {"coplanar_points": "the points lie nearly in one plane",
                       "points_on_conic": "coplanar points on one conic",
                       "critical_surface": "the points lie near a critical surface"}
#: F's weak directions (band metric) a lift is measured in: two, the epipole a plane leaves free.
WEAK_DIRECTIONS = 2
#: A pick removing at least this share of their variance "lifts" the configuration.
LIFT_MARK = 0.2
#: Without a covariance (a refused coplanar configuration): this many candidates clearly off the plane of the
#: measured points come first ...
LIFT_PICKS = 5
#: ... "clearly": their parallax against it at least this many times the measured points' own rms.
PLANE_PARALLAX_FACTOR = 5.0
#: A pick narrowing what is left of the band's variance by less than this says nothing about the band.
NARROWS_MARK = 1e-3
#: The reasons a suggestion can carry (``Suggestion.reasons``), first the strongest.
REASONS = {"g3": "a better G3 (off the plane G0 G1 G2)", "lifts": "lifts the weak configuration",
           "empty": "fills an empty region", "narrows": "narrows the band"}


@dataclass(frozen=True)
class Suggestion:
    """One suggested pair.

    Attributes
    ----------
    left, right : (x, y)
        Pixel positions (the left keypoint; the right one refined by NCC).
    score : float
        NCC coefficient of the refinement.
    epipolar_px : float or None
        Distance of ``right`` from the epipolar line of ``left`` under the current ``F`` (or the USAC ``F``).
    band_px : float or None
        The 95 % band's half-width there (``None`` before the band exists).
    band_reduction : float or None
        Predicted share by which measuring it (after the suggestions before it) lowers the variance of
        the epipolar lines over the image that is left after them (0..1; the first k together:
        ``1 − Π(1 − band_reduction)``, :func:`rank_candidates`); ``None`` without a covariance.
    rank : int
        1 for the best (0: not ranked).
    reasons : tuple of str
        Keys of :data:`REASONS`, the strongest first (:func:`rank_candidates` says when each applies).
    lift : float or None
        Share of the variance of F's weakest direction (band metric) that measuring it removes (0..1).
    g3_sigma : float or None
        As G3: its parallax against the plane G0G1G2 in σ (only while G3 is poorly placed; ``inf`` — JSON
        ``null`` — when far above the noise, :func:`apdesk.core.critical.g3_plane_test`).
    g3_parallax_px : float or None
        That parallax in right-image pixels.
    empty_region : bool
        Its cell of the left image held no measured point and no better suggestion.
    plane_px : float or None
        Its parallax (px) against the plane of the measured points (only before a covariance, when they lie
        in one plane and the solve refuses them).
    off_line_sigma : float or None
        ``|epipolar_px|`` in σ of its predicted spread (the band is 1.96–2.6 σ); above
        :data:`RELIABLE_SIGMA` it is ranked after those within (:func:`rank_candidates`).
    """

    left: tuple[float, float]
    right: tuple[float, float]
    score: float
    epipolar_px: float | None
    band_px: float | None
    band_reduction: float | None
    rank: int = 0
    reasons: tuple[str, ...] = ()
    lift: float | None = None
    g3_sigma: float | None = None
    empty_region: bool = False
    plane_px: float | None = None
    off_line_sigma: float | None = None
    g3_parallax_px: float | None = None

    @property
    def reason(self) -> str:
        """The reasons in words, e.g. "lifts the weak configuration (removes 83 % of F's weakest direction);
        fills an empty region; narrows the band 12.5 %" ("" without any)."""
        words = []
        for key in self.reasons:
            text = REASONS[key]
            if key == "g3" and self.g3_sigma is not None and math.isfinite(self.g3_sigma):
                text = f"a better G3: {self.g3_sigma:.0f} σ off the plane G0 G1 G2"
            elif key == "g3" and self.g3_parallax_px is not None:
                text = f"a better G3: {self.g3_parallax_px:.1f} px off the plane G0 G1 G2 (far above the noise)"
            elif key == "lifts" and self.lift is not None:
                text += f" (removes {100 * self.lift:.0f} % of the variance of F's weakest directions)"
            elif key == "lifts" and self.plane_px is not None:
                text += f" ({self.plane_px:.1f} px off the plane of the measured points)"
            elif key == "narrows" and self.band_reduction is not None:
                text += f" {100 * self.band_reduction:.1f} %"
            words.append(text)
        return "; ".join(words)

    def to_json(self) -> dict[str, Any]:
        return {"left": list(self.left), "right": list(self.right), "score": _finite(self.score),
                "epipolar_px": _finite(self.epipolar_px), "band_px": _finite(self.band_px),
                "band_reduction": _finite(self.band_reduction), "rank": int(self.rank),
                "reasons": list(self.reasons), "reason": self.reason, "lift": _finite(self.lift),
                "g3_sigma": _finite(self.g3_sigma), "empty_region": bool(self.empty_region),
                "plane_px": _finite(self.plane_px), "off_line_sigma": _finite(self.off_line_sigma),
                "g3_parallax_px": _finite(self.g3_parallax_px)}


@dataclass(frozen=True)
class Suggestions:
    """Outcome of :func:`suggest_points`; tests false when nothing could be suggested (``message`` says why).

    Attributes
    ----------
    items : tuple of Suggestion
        Best first (greedy band narrowing; by score without a covariance).
    method : str
        ``"band"`` (the solution's 95 % band) or ``"usac"`` (before it: OpenCV MAGSAC).
    features : str
    counts : dict
        ``keypoints_left``, ``keypoints_right``, ``matches`` (ratio test, mutual), ``in_band``, ``refined``,
        ``duplicates`` (dropped), ``suggested``.
    seconds : float
    message : str
    cancelled : bool
        The caller's ``should_stop`` asked the search to stop (no suggestions then).
    weakness : str
        What limits the configuration, in words (:attr:`Ranking.weakness`; "" when nothing stands out).
    """

    items: tuple[Suggestion, ...] = ()
    method: str = ""
    features: str = "sift"
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    message: str = ""
    cancelled: bool = False
    weakness: str = ""

    def __bool__(self) -> bool:
        return bool(self.items)

    def __len__(self) -> int:
        return len(self.items)

    def to_json(self) -> dict[str, Any]:
        return {"method": self.method, "features": self.features, "counts": dict(self.counts),
                "seconds": round(float(self.seconds), 4), "message": self.message, "cancelled": self.cancelled,
                "weakness": self.weakness, "suggestions": [s.to_json() for s in self.items]}


class SearchCancelled(Exception):
    """Raised inside :func:`suggest_points` when its ``should_stop`` says so; never leaves it."""


def _checkpoint(should_stop: Callable[[], bool] | None) -> None:
    if should_stop is not None and should_stop():
        raise SearchCancelled


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _grey8(image: np.ndarray) -> np.ndarray:
    """Any photograph (grey/RGB/RGBA; uint8, uint16 or float) as uint8 grey for the detectors."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] >= 3:  # ITU-R BT.601 luma, as the fine-tune correlates
        a = a[:, :, :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    elif a.ndim == 3:
        a = a[:, :, 0]
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    a = a.astype(np.float32)
    lo, hi = float(np.nanmin(a)), float(np.nanmax(a))
    if not hi > lo:
        return np.zeros(a.shape, np.uint8)
    return np.clip((a - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.uint8)


def _luma(image: np.ndarray) -> np.ndarray:
    """A colour photograph as float32 luma, once for all fine-tunes (the same BT.601 sums the NCC module takes
    of each window, so the correlations are unchanged); grey ones as they are."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] >= 3:
        rgb = a[:, :, :3].astype(np.float32)
        return (0.299 * rgb[:, :, 0] + 0.587 * rgb[:, :, 1] + 0.114 * rgb[:, :, 2]).astype(np.float32)
    return a


def _matches(left: np.ndarray, right: np.ndarray, features: str,
             should_stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Keypoint pairs ``(M, 2), (M, 2)`` passing the ratio test both ways (mutual best), and the keypoint counts."""
    cv2.setRNGSeed(FLANN_SEED)  # this thread's OpenCV RNG: the kd-trees, and so the list, are the same every run
    detector = cv2.SIFT_create(nfeatures=MAX_FEATURES) if features == "sift" else cv2.ORB_create(nfeatures=MAX_FEATURES)
    if features == "sift":
        matcher = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 32})  # kd-trees
    else:
        matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    # one after the other: at once they would hold two scale spaces (twice the memory of a large scan)
    kl, dl = detector.detectAndCompute(left, None)
    _checkpoint(should_stop)  # (one OpenCV call, ~0.3 s on a 1024 × 768 photograph, is the longest wait)
    kr, dr = detector.detectAndCompute(right, None)
    _checkpoint(should_stop)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2)), len(kl), len(kr)

    def ratio_pairs(a, b):
        out = {}
        for pair in matcher.knnMatch(a, b, k=2):
            if len(pair) == 2 and pair[0].distance < RATIO_TEST * pair[1].distance:
                out[pair[0].queryIdx] = pair[0].trainIdx
        return out

    forward = ratio_pairs(dl, dr)
    _checkpoint(should_stop)
    backward = ratio_pairs(dr, dl)
    pairs = [(q, t) for q, t in forward.items() if backward.get(t) == q]
    xl = np.array([kl[q].pt for q, _ in pairs], dtype=float).reshape(-1, 2)
    xr = np.array([kr[t].pt for _, t in pairs], dtype=float).reshape(-1, 2)
    return xl, xr, len(kl), len(kr)


def _not_near(xy: np.ndarray, others: np.ndarray, radius: float) -> np.ndarray:
    """``(N,)`` True where ``xy`` is farther than ``radius`` from every row of ``others``."""
    if len(others) == 0 or len(xy) == 0:
        return np.ones(len(xy), bool)
    d2 = ((xy[:, None, :] - others[None, :, :]) ** 2).sum(axis=2)
    return d2.min(axis=1) > radius * radius


class _PlaceIndex:
    """Points on a grid of ``radius``-sized cells: is a new point within ``radius`` of one already added (O(1))."""

    def __init__(self, radius: float) -> None:
        self.radius = float(radius)
        self.cells: dict[tuple[int, int], list[tuple[float, float]]] = {}

    def _cell(self, xy) -> tuple[int, int]:
        return int(math.floor(xy[0] / self.radius)), int(math.floor(xy[1] / self.radius))

    def near(self, xy) -> bool:
        cx, cy = self._cell(xy)
        r2 = self.radius * self.radius
        return any((x - xy[0]) ** 2 + (y - xy[1]) ** 2 <= r2
                   for dx in (-1, 0, 1) for dy in (-1, 0, 1) for x, y in self.cells.get((cx + dx, cy + dy), ()))

    def add(self, xy) -> None:
        self.cells.setdefault(self._cell(xy), []).append((float(xy[0]), float(xy[1])))


def suggest_points(left_image: np.ndarray, right_image: np.ndarray, points: Iterable[Point],
                   solution: Any = None, max_suggestions: int = DEFAULT_MAX,
                   features: str = "sift", should_stop: Callable[[], bool] | None = None) -> Suggestions:
    """Candidate homologous points for the operator to accept one by one, ranked by :func:`rank_candidates`.

    Parameters
    ----------
    left_image, right_image : ndarray (H, W[, C])
        The photographs (full resolution).
    points : iterable of Point
        The measured points (suggestions never duplicate them).
    solution : StereoSolution, optional
        The current solve. With a covariance (redundancy) its band decides; otherwise a robust USAC
        estimate on the feature matches does.
    max_suggestions : int
        At most this many (≥ 1).
    features : {"sift", "orb"}
    should_stop : callable, optional
        ``() -> bool``, asked between the stages and every few refinements (from the searching thread):
        True stops the search, which then returns ``Suggestions(cancelled=True)`` with no items. The
        longest wait is one feature detection (~0.5 s on a 1024 × 768 photograph).

    Returns
    -------
    Suggestions
        Tests false with a message when nothing was found (or it was cancelled); never raises for bad
        input of this kind.
    """
    start = time.perf_counter()
    try:
        return _search(left_image, right_image, points, solution, max_suggestions, features, should_stop, start)
    except SearchCancelled:
        return Suggestions(features=features, seconds=time.perf_counter() - start, cancelled=True,
                           message="the search was cancelled: nothing was suggested")


def _search(left_image, right_image, points, solution, max_suggestions, features, should_stop,
            start) -> Suggestions:
    if features not in FEATURES:
        return Suggestions(message=f"unknown features {features!r} (use {' or '.join(FEATURES)})")
    if left_image is None or right_image is None:
        return Suggestions(features=features, message="both photographs are needed to suggest points")
    max_suggestions = max(int(max_suggestions), 1)
    points = list(points)
    measured = [p for p in points if p.left is not None or p.right is not None]
    measured_left = np.array([p.left for p in measured if p.left is not None], float).reshape(-1, 2)
    measured_right = np.array([p.right for p in measured if p.right is not None], float).reshape(-1, 2)
    grey_l, grey_r = _grey8(left_image), _grey8(right_image)
    _checkpoint(should_stop)
    xl, xr, n_left, n_right = _matches(grey_l, grey_r, features, should_stop)
    counts = {"keypoints_left": n_left, "keypoints_right": n_right, "matches": len(xl)}

    est = getattr(solution, "estimate", None) if solution else None
    banded = (est is not None and est.covariance is not None and est.sigma0_px is not None and est.dof >= 1
              and getattr(solution, "F", None) is not None)
    if banded:
        method, F = "band", np.asarray(solution.F, dtype=float)
        q = optimal.band_quantile(est.dof)
        d, sigma, g_F = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, xl, xr)
        keep = np.abs(d) <= q * sigma
    else:
        method = "usac"
        if len(xl) < 8:
            return Suggestions(method=method, features=features, counts=counts,
                               seconds=time.perf_counter() - start,
                               message=f"only {len(xl)} feature matches: too few to suggest points")
        F_cv, mask = cv2.findFundamentalMat(xl, xr, cv2.USAC_MAGSAC, USAC_THRESHOLD_PX, 0.999, 10000)
        if F_cv is None or mask is None or F_cv.shape != (3, 3):
            return Suggestions(method=method, features=features, counts=counts, seconds=time.perf_counter() - start,
                               message="the feature matches admit no robust epipolar geometry")
        F = F_cv.T  # OpenCV: xrᵀ F_cv xl = 0; apdesk: xlᵀ F xr = 0
        keep = mask.ravel().astype(bool)
    counts["in_band"] = int(keep.sum())
    # not a duplicate of a measured point
    fresh = keep & _not_near(xl, measured_left, DUPLICATE_PX) & _not_near(xr, measured_right, DUPLICATE_PX)
    duplicates = int((keep & ~fresh).sum())
    refined: list[tuple[int, tuple[float, float], float]] = []
    candidates = np.flatnonzero(fresh)
    lines = epipolar_line_pixels(F, xl[candidates], "left").reshape(-1, 3)  # normalised: a x + b y + c = distance
    luma_l, luma_r = _luma(left_image), _luma(right_image)
    for n_done, (i, line) in enumerate(zip(candidates, lines)):
        if n_done % 50 == 0:
            _checkpoint(should_stop)
        # the band's half-width at the match (it changes by far less than a pixel over the ±3 px searched)
        band = float(q * sigma[i]) if banded else USAC_BAND_PX
        res = refine_by_correlation(luma_l, xl[i], luma_r, xr[i], epipolar_line=line, patch=REFINE_PATCH,
                                    search=REFINE_SEARCH, threshold=REFINE_THRESHOLD, band_half_width=band)
        if res and (not banded or abs(line[0] * res.xy[0] + line[1] * res.xy[1] + line[2]) <= band):
            refined.append((int(i), res.xy, float(res.score)))  # (and still inside the band where it landed)
    counts["refined"] = len(refined)
    # one per place: the better score wins within DUPLICATE_PX in either image
    refined.sort(key=lambda r: -r[2])
    taken_l, taken_r = _PlaceIndex(DUPLICATE_PX), _PlaceIndex(DUPLICATE_PX)
    unique = []
    for i, right_xy, score in refined:
        if taken_l.near(xl[i]) or taken_r.near(right_xy):
            duplicates += 1
            continue
        taken_l.add(xl[i])
        taken_r.add(right_xy)
        unique.append((i, right_xy, score))
    counts["duplicates"] = duplicates
    if not unique:
        return Suggestions(method=method, features=features, counts={**counts, "suggested": 0},
                           seconds=time.perf_counter() - start,
                           message="no new point could be matched inside the epipolar band" if banded
                           else "no new point could be matched reliably")
    _checkpoint(should_stop)
    left_xy = np.array([xl[i] for i, _, _ in unique])
    right_xy = np.array([r for _, r, _ in unique])
    scores = np.array([s for _, _, s in unique])
    height, width = np.asarray(left_image).shape[:2]
    ranking = rank_candidates(left_xy, right_xy, scores, points, solution, (width, height),
                              max_suggestions, F=F, should_stop=should_stop)
    if banded:
        d_now, sigma_now, _ = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, left_xy, right_xy)
        band_now = q * sigma_now
    else:
        d_now = optimal.pair_distance_sigma(F, np.zeros((9, 9)), 0.0, left_xy, right_xy)[0]
        band_now = None
    items = tuple(Suggestion((float(left_xy[k, 0]), float(left_xy[k, 1])), (float(right_xy[k, 0]),
                             float(right_xy[k, 1])), float(scores[k]), float(abs(d_now[k])),
                             None if band_now is None else float(band_now[k]), r.gain, rank=n + 1,
                             reasons=r.reasons, lift=r.lift, g3_sigma=r.g3_sigma, empty_region=r.empty_region,
                             plane_px=r.plane_px, off_line_sigma=r.off_line_sigma,
                             g3_parallax_px=r.g3_parallax_px)
                  for n, (k, r) in enumerate(zip(ranking.order, ranking.ranks)))
    counts["suggested"] = len(items)
    logger.info("suggested %d points (%s, %s) in %.2f s", len(items), features, method, time.perf_counter() - start)
    return Suggestions(items=items, method=method, features=features, counts=counts,
                       seconds=time.perf_counter() - start, weakness=ranking.weakness,
                       message=f"{len(items)} suggestion(s) " + ("inside the 95 % epipolar band" if banded else
                                                                 "from a robust (USAC) estimate: measure at "
                                                                 "least 8 points for the band"))


@dataclass(frozen=True)
class CandidateRank:
    """Why one candidate sits where it does in :func:`rank_candidates` (the fields of :class:`Suggestion`)."""

    gain: float | None
    lift: float | None
    g3_sigma: float | None
    empty_region: bool
    reasons: tuple[str, ...]
    plane_px: float | None = None
    off_line_sigma: float | None = None
    g3_parallax_px: float | None = None


@dataclass(frozen=True)
class Ranking:
    """Outcome of :func:`rank_candidates`.

    Attributes
    ----------
    order : list of int
        Candidate indices, best first (at most ``count``).
    ranks : list of CandidateRank
        Per entry of ``order``.
    weakness : str
        What limits the configuration, in words ("" when nothing stands out): the G3 warning, or the
        share of the band's variance held by F's single weakest direction.
    weakest_share : float or None
        That share (0..1) before any suggestion; ``None`` without a covariance.
    """

    order: list[int]
    ranks: list[CandidateRank]
    weakness: str = ""
    weakest_share: float | None = None


def _cell_weights(xy: np.ndarray, image_size: tuple[float, float], cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell index ``(N,)`` of each point on a ``cells × cells`` grid, and weights ``(N,)`` 1 / (points in its cell)."""
    width, height = float(image_size[0]), float(image_size[1])
    cx = np.clip((np.asarray(xy[:, 0]) + 0.5) * cells / max(width, 1.0), 0, cells - 1).astype(int)
    cy = np.clip((np.asarray(xy[:, 1]) + 0.5) * cells / max(height, 1.0), 0, cells - 1).astype(int)
    cell = cy * cells + cx
    per_cell = np.bincount(cell, minlength=cells * cells)
    return cell, 1.0 / per_cell[cell]


def _probes(cell: np.ndarray, limit: int) -> np.ndarray:
    """At most ``limit`` candidate indices, spread evenly over the occupied cells (every cell its share)."""
    occupied = np.unique(cell)
    share = max(1, limit // max(len(occupied), 1))
    out = []
    for c in occupied:
        members = np.flatnonzero(cell == c)
        out.append(members[np.linspace(0, len(members) - 1, min(len(members), share)).round().astype(int)])
    return np.unique(np.concatenate(out))


def _g3_candidates(F: np.ndarray, est: Any, points: Sequence[Point], xl: np.ndarray, xr: np.ndarray,
                   eligible: np.ndarray) -> dict[int, tuple[float, float]]:
    """Candidates that would take G3 clearly off the plane G0G1G2: ``{index: (z, parallax px)}``, best first.

    ``z`` ≥ ``G3_WEAK_Z`` is the test's statistic (``inf`` when the parallax is far above the noise).

    The tests are the ones behind the warnings, with the candidate in G3's place:
    :func:`apdesk.core.critical.g3_plane_test` (G3's parallax against the plane G0G1G2 in σ of its first-order
    spread from σ₀ and ``F``'s covariance) and :func:`apdesk.core.critical.basic_point_issues` (restrictions a
    and b of 1.3: not on a line through two basic points, nor on G1G2); only the :data:`G3_PRESELECT`
    candidates of largest parallax (px) are tested.
    """
    basic = {p.role: p for p in points if p.role in ("G0", "G1", "G2") and p.is_paired}
    if len(basic) < 3 or est is None or not est.sigma0_px:
        return {}
    gl = np.array([basic[r].left for r in ("G0", "G1", "G2")], float)
    gr = np.array([basic[r].right for r in ("G0", "G1", "G2")], float)
    parallax = np.full(len(xl), -1.0)
    for k in np.flatnonzero(eligible):
        p = critical.g3_plane_parallax_px(F, np.vstack([gl, xl[k]]), np.vstack([gr, xr[k]]))
        parallax[k] = -1.0 if p is None else math.hypot(p[0], p[1])
    out = {}
    for k in np.argsort(-parallax)[:G3_PRESELECT]:
        if parallax[k] <= 0:
            continue
        as_g3_left, as_g3_right = np.vstack([gl, xl[k]]), np.vstack([gr, xr[k]])
        test = critical.g3_plane_test(F, est.covariance, est.sigma0_px, est.dof, as_g3_left, as_g3_right)
        if (test is not None and test.statistic >= critical.G3_WEAK_Z
                and not critical.basic_point_issues(as_g3_left, as_g3_right)):  # nor on a line of restrictions a, b
            out[int(k)] = (float(test.statistic), float(parallax[k]))
    return dict(sorted(out.items(), key=lambda item: (-item[1][0], -item[1][1]))[:G3_CANDIDATES])


def _off_the_plane(points: Sequence[Point], xl: np.ndarray, xr: np.ndarray) -> dict[int, float]:
    """Before any covariance, on a refused coplanar configuration: ``{index: parallax px}`` of the candidates
    clearly off the plane of the measured points, farthest first (at most :data:`LIFT_PICKS`).

    The plane is the homography fitted to the measured pairs (:func:`apdesk.core.critical.plane_homography`);
    a candidate's parallax is its transfer error against it (plane + parallax, H&Z 13.3). Clearly off: at
    least :data:`PLANE_PARALLAX_FACTOR` times the measured points' own rms transfer error (their noise), and
    at least 1 px.
    """
    paired = [p for p in points if p.left is not None and p.right is not None]
    if len(paired) < 4 or not len(xl):
        return {}
    ml, mr = np.array([p.left for p in paired], float), np.array([p.right for p in paired], float)
    H = critical.plane_homography(ml, mr)
    noise = float(np.sqrt(np.mean(critical.plane_transfer_errors(ml, mr, H) ** 2)))
    parallax = critical.plane_transfer_errors(xl, xr, H)
    clear = np.isfinite(parallax) & (parallax >= max(PLANE_PARALLAX_FACTOR * noise, 1.0))
    picks = [int(k) for k in np.argsort(-np.where(clear, parallax, -1.0))[:LIFT_PICKS] if clear[k]]
    return {k: float(parallax[k]) for k in picks}


def rank_candidates(xl, xr, scores, points: Iterable[Point], solution: Any, image_size: tuple[float, float],
                    count: int, F=None, should_stop: Callable[[], bool] | None = None) -> Ranking:
    """Order candidate pairs by how much measuring them strengthens the solution, and say why.

    What is ranked (all first order, at the current estimate; nothing re-solved):

    1. **A better G3**, only while the solution warns about G3's choice (:data:`G3_FINDINGS`: nearly in the
       plane of G0, G1, G2, or restrictions a, b of 1.3): the object affine frame (1.2) is then poorly
       determined whatever ``F``'s accuracy, and no tie point mends it — a new G3 does. The candidates that
       pass the very tests behind the warnings in G3's place (:func:`apdesk.core.critical.g3_plane_test`,
       ≥ ``G3_WEAK_Z`` σ, and :func:`apdesk.core.critical.basic_point_issues`) come first, at most
       :data:`G3_CANDIDATES`, farthest off the plane first (reason ``"g3"``).
    2. **The expected narrowing of the epipolar band over the image** (A-optimal design): with ``Σ_p`` the
       7 × 7 covariance of F's parameters (:class:`apdesk.core.optimal.OptimalEstimate`, H&Z Result 5.10)
       and ``j`` the Jacobian row of a candidate's Sampson error, measuring it gives (Sherman–Morrison)
       ``Σ_p' = Σ_p − Σ_p jᵀ j Σ_p / (σ₀² + j Σ_p jᵀ)``. The objective is the line part of the band's
       variance, ``Σ_probes w g Σ_p gᵀ``, at probe pairs ``g`` (the candidates: where the image has
       measurable detail) weighted so that each occupied cell of a :data:`COVERAGE_CELLS`² grid of the left
       image counts once — the band *over the image*, not over its texture. Greedy: each next pick lowers
       the objective most given those before it (``gain``: its share of what is left after those before
       it, so the first k narrow it by ``1 − Π(1 − gain)``). Empty regions, where the band is
       widest, win by this objective itself; a pick whose cell holds no measured point and no earlier pick
       is marked ``"empty"``.
    3. **Lifting a weak configuration**, while the diagnosis finds the points nearly in one plane, on a
       conic or near a critical surface (:data:`WEAK_CONFIGURATIONS`, section 2.3): then a few directions of
       ``Σ_p`` hold most of the band's variance — a plane leaves the epipole free (``F = [e'']× H``, H&Z 13.3),
       two directions. ``lift`` is the share of the variance in the :data:`WEAK_DIRECTIONS` top eigenvectors
       of ``H½ Σ_p H½`` (``H = Gᵀ W G``, the band's metric) that a pick removes; ≥ :data:`LIFT_MARK` marks it
       ``"lifts"``: these are the points off the fitted plane or surface. The greedy objective of 2 already
       puts them first there (those directions dominate its sum), so 2 and 3 are one order with two
       reasons.

    **Reliability** (with a covariance): the objective favours the candidates of highest leverage, and there a
    mismatch goes almost unattenuated into ``F`` (its influence ``j Σ_p jᵀ / δ → 1``), while the band — widest
    exactly there — admits it up to 1.96–2.6 σ off the line. So the head of the ranking takes only candidates
    within :data:`RELIABLE_SIGMA` σ of their current line (``off_line_sigma``; 87 % of the correct ones);
    the rest follow by the same objective. On the Merton pair (``bench/bench_optimal_suggest.py``, G0..G3 + 8)
    the unguarded first 5 / 10 moved F's lines to 1.96 / 1.41 px from VGG's over the image (0.63 before; 5 / 10
    random suggestions 0.81 / 0.95); guarded 0.32 / 0.25 (random 0.74 / 0.60). On seeded synthetic scenes,
    where the band's σ is calibrated and matches are as good everywhere, the guard costs little (median error
    of F after the first ten unchanged, mean 0.185 vs 0.160 px).

    Without a covariance (USAC before 8 points, a refused solve, or the linear estimate, which carries none)
    the order is by NCC score, after the G3 candidates and — when the diagnosis refused the points as
    coplanar — after the :data:`LIFT_PICKS` candidates farthest off their plane (``plane_px``, "lifts"). Cost: O(count · probes · candidates) ≈ 50 M flops for
    300 of 900 candidates.

    Parameters
    ----------
    xl, xr : array (C, 2)
        Candidate pixel pairs; ``scores`` (C,) their NCC coefficients.
    points : iterable of Point
        The measured points (their roles name G0..G2, their left positions the covered cells).
    solution : StereoSolution or None
        The current solve: ``estimate`` (covariance, σ₀, dof), ``F``, ``diagnosis``.
    image_size : (width, height)
        Of the left photograph, pixels.
    count : int
        At most this many.
    F : array (3, 3), optional
        The F the candidates were kept by (default the solution's).

    Returns
    -------
    Ranking
    """
    xl, xr = np.asarray(xl, float).reshape(-1, 2), np.asarray(xr, float).reshape(-1, 2)
    scores = np.asarray(scores, float).reshape(-1)
    points = list(points)
    count = min(max(int(count), 0), len(xl))
    cell, _weight = _cell_weights(xl, image_size, COVERAGE_CELLS)
    covered = set(_cell_weights(np.array([p.left for p in points if p.left is not None], float).reshape(-1, 2),
                                image_size, COVERAGE_CELLS)[0].tolist())
    est = getattr(solution, "estimate", None) if solution else None
    if F is None:
        F = getattr(solution, "F", None)
    F = None if F is None else np.asarray(F, dtype=float).reshape(3, 3)
    diagnosis = getattr(solution, "diagnosis", None)
    g3_weak = any(c in G3_FINDINGS for c in getattr(diagnosis, "codes", []))
    have_covariance = (est is not None and F is not None and est.parameter_covariance is not None
                       and est.tangent is not None and est.sigma0_px is not None)
    if have_covariance:  # the head takes only candidates within RELIABLE_SIGMA of their line's spread
        d, sigma, _g = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, xl, xr)
        off_sigma = np.abs(d) / np.where(sigma > 0, sigma, np.inf)
    else:
        off_sigma = np.zeros(len(xl))
    reliable = off_sigma <= RELIABLE_SIGMA
    g3 = (_g3_candidates(F, est, points, xl, xr, reliable) if g3_weak and F is not None and est is not None
          else {})
    weak_codes = [c for c in getattr(diagnosis, "codes", []) if c in WEAK_CONFIGURATIONS]
    weak = bool(weak_codes)
    codes = list(dict.fromkeys(getattr(diagnosis, "codes", [])))  # each finding once (a side can repeat it)
    weakness = "; ".join([G3_FINDINGS[c] for c in codes if c in G3_FINDINGS]
                         + [WEAK_CONFIGURATIONS[c] for c in codes if c in WEAK_CONFIGURATIONS])

    def mark_empty(k: int) -> bool:
        empty = int(cell[k]) not in covered
        covered.add(int(cell[k]))
        return empty

    if not have_covariance:
        lifting = _off_the_plane(points, xl, xr) if "coplanar_points" in weak_codes else {}
        order = list(g3) + [k for k in lifting if k not in g3]
        order += [int(k) for k in np.argsort(-scores, kind="stable") if int(k) not in g3 and int(k) not in lifting]
        ranks = []
        for k in order[:count]:
            empty = mark_empty(k)
            reasons = (("g3",) if k in g3 else ()) + (("lifts",) if k in lifting else ()) + (
                ("empty",) if empty else ())
            ranks.append(CandidateRank(None, None, g3.get(k, (None,))[0], empty, reasons, lifting.get(k),
                                       g3_parallax_px=g3.get(k, (None, None))[1]))
        return Ranking(order[:count], ranks, weakness)

    probes = _probes(cell, MAX_PROBES)
    probe_weight = _cell_weights(xl[probes], image_size, COVERAGE_CELLS)[1]  # each occupied cell sums to 1
    w = np.sqrt(probe_weight / probe_weight.sum())
    _d, _s, g_F = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, xl[probes], xr[probes])
    G = w[:, None] * (g_F @ est.tangent)  # (P, 7): the weighted probes' line gradients by the 7 parameters
    H = G.T @ G  # the band's metric on the parameters
    evals, evecs = np.linalg.eigh(0.5 * (H + H.T))
    root = evecs @ np.diag(np.sqrt(np.clip(evals, 0.0, None))) @ evecs.T  # H½ (7, 7)
    _e, J = optimal.sampson_jacobian(F, est.tangent, xl, xr)  # (C, 7)
    S = np.array(est.parameter_covariance, dtype=float)
    SJ = S @ J.T  # (7, C)
    A = G @ SJ  # (P, C): covariance of each probe's line with each candidate's residual
    denominator = float(est.sigma0_px) ** 2 + np.einsum("ci,ic->c", J, SJ)
    total = float(np.einsum("pi,ij,pj->", G, S, G))
    # F's weakest direction in the band's metric: the top eigenvector of H½ Σ_p H½ (its trace is `total`)
    band_cov = root @ S @ root
    lam, vec = np.linalg.eigh(0.5 * (band_cov + band_cov.T))
    weakest_share = float(lam[-1] / total) if total > 0 else None
    # the weak subspace: a plane leaves the epipole (2 dof) undetermined, F = [e'']× H (H&Z 13.3)
    V = root @ vec[:, -WEAK_DIRECTIONS:]  # (7, 2): Vᵀ Σ_p j is the candidate's covariance with those directions
    weak_variance = float(lam[-WEAK_DIRECTIONS:].sum())
    available = np.ones(len(xl), bool)
    order, ranks = [], []
    forced = list(g3)
    for n in range(count):
        if n % 20 == 0:
            _checkpoint(should_stop)
        gain = (A * A).sum(axis=0) / denominator
        if forced:
            k = forced.pop(0)
        else:
            eligible = available & reliable
            if not eligible.any():  # the head is used up: the others follow, by the same objective
                eligible = available
            k = int(np.argmax(np.where(eligible, gain, -np.inf)))
        vu = V.T @ SJ[:, k]
        lift = float(vu @ vu / (denominator[k] * weak_variance)) if weak_variance > 0 else None
        empty = mark_empty(k)
        share = float(gain[k] / total) if total > 0 else None
        reasons = tuple(r for r, on in (("g3", k in g3), ("lifts", weak and lift is not None and lift >= LIFT_MARK),
                                        ("empty", empty), ("narrows", share is not None and share >= NARROWS_MARK)) if on)
        order.append(k)
        ranks.append(CandidateRank(share, lift, g3.get(k, (None,))[0], empty, reasons,
                                   off_line_sigma=float(off_sigma[k]), g3_parallax_px=g3.get(k, (None, None))[1]))
        total -= float(gain[k])
        available[k] = False
        # Σ_p ← Σ_p − u uᵀ / δ_k with u = Σ_p j_k: rank-one updates of SJ, A and the denominators
        u, d_k = SJ[:, k].copy(), float(denominator[k])
        Ju = J @ u
        A -= np.outer(A[:, k], Ju) / d_k
        SJ -= np.outer(u, Ju) / d_k
        denominator = denominator - Ju * Ju / d_k
    return Ranking(order, ranks, weakness, weakest_share)


def accepted_point(suggestion: Suggestion, point_id: str) -> Point:
    """The ordinary tie point of an accepted suggestion, marked ``extra["suggested"] = True``."""
    return Point(point_id, None, suggestion.left, suggestion.right, extra={SUGGESTED_KEY: True})


def fresh_ids(existing: Sequence[str], count: int, prefix: str = "S") -> list[str]:
    """``count`` ids ``S1``, ``S2``, ... not among ``existing``."""
    taken = set(existing)
    out, k = [], 1
    while len(out) < count:
        candidate = f"{prefix}{k}"
        if candidate not in taken:
            out.append(candidate)
            taken.add(candidate)
        k += 1
    return out
