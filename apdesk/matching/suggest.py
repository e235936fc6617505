"""Suggested homologous points: where to measure next, found by features, kept by the band, refined by NCC.

:func:`suggest_points` finds candidate pairs with OpenCV features (SIFT, or ORB, with Lowe's ratio test
and mutual best matches), keeps those inside the 95 % epipolar band of the current solution
(:meth:`apdesk.core.stereo.StereoSolution.band_half_width_px`, Student's t at σ₀'s dof) — or, before the
pair is solved with redundancy, those of a robust OpenCV USAC estimate (MAGSAC) — refines each right
position by normalised cross-correlation inside that band (:func:`apdesk.matching.ncc.refine_by_correlation`),
drops every candidate within :data:`DUPLICATE_PX` of a measured point (or of a better candidate), and
orders them by what they are for: the predicted narrowing of the band.

The predicted effect (H&Z 5.2.3, first order): with ``Σ_p`` the covariance of the 7 parameters of ``F``
(:class:`apdesk.core.optimal.OptimalEstimate`) and ``j`` the Jacobian row of a new point's Sampson error,
measuring it gives ``Σ_p' = Σ_p − Σ_p jᵀ j Σ_p / (σ₀² + j Σ_p jᵀ)`` (Sherman–Morrison). The band's
line part at probe pairs ``g`` (every candidate, i.e. where the image has measurable detail) falls from
``g Σ_p gᵀ`` accordingly. Suggestions are chosen greedily: each next one is the candidate that lowers the
mean line variance most given those before it; ``band_reduction`` is its share.

Nothing here is accepted into a project: the caller (``apdesk suggest``, Tools ▸ Suggest) lists them.
Pure numpy + OpenCV, no Qt.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import cv2
import numpy as np

from apdesk.core import optimal
from apdesk.core.epipoles import epipolar_line_pixels
from apdesk.matching.ncc import refine_by_correlation
from apdesk.project.model import Point

__all__ = ["Suggestion", "Suggestions", "suggest_points", "accepted_point", "fresh_ids", "FEATURES", "DUPLICATE_PX",
           "SUGGESTED_KEY", "RATIO_TEST", "DEFAULT_MAX"]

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
#: Probe pairs of the band's predicted narrowing (an even subsample of the candidates).
MAX_PROBES = 200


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
        Predicted share by which measuring it (after the suggestions before it) lowers the mean variance of
        the epipolar lines at the probe pairs (0..1); ``None`` without a covariance.
    """

    left: tuple[float, float]
    right: tuple[float, float]
    score: float
    epipolar_px: float | None
    band_px: float | None
    band_reduction: float | None

    def to_json(self) -> dict[str, Any]:
        return {"left": list(self.left), "right": list(self.right), "score": _finite(self.score),
                "epipolar_px": _finite(self.epipolar_px), "band_px": _finite(self.band_px),
                "band_reduction": _finite(self.band_reduction)}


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
    """

    items: tuple[Suggestion, ...] = ()
    method: str = ""
    features: str = "sift"
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    message: str = ""

    def __bool__(self) -> bool:
        return bool(self.items)

    def __len__(self) -> int:
        return len(self.items)

    def to_json(self) -> dict[str, Any]:
        return {"method": self.method, "features": self.features, "counts": dict(self.counts),
                "seconds": round(float(self.seconds), 4), "message": self.message,
                "suggestions": [s.to_json() for s in self.items]}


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


def _matches(left: np.ndarray, right: np.ndarray, features: str) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Keypoint pairs ``(M, 2), (M, 2)`` passing the ratio test both ways (mutual best), and the keypoint counts."""
    cv2.setRNGSeed(FLANN_SEED)  # this thread's OpenCV RNG: the kd-trees, and so the list, are the same every run
    if features == "sift":
        detector = cv2.SIFT_create(nfeatures=MAX_FEATURES)
        matcher = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 32})  # kd-trees
    else:
        detector = cv2.ORB_create(nfeatures=MAX_FEATURES)
        matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    kl, dl = detector.detectAndCompute(left, None)
    kr, dr = detector.detectAndCompute(right, None)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2)), len(kl), len(kr)

    def ratio_pairs(a, b):
        out = {}
        for pair in matcher.knnMatch(a, b, k=2):
            if len(pair) == 2 and pair[0].distance < RATIO_TEST * pair[1].distance:
                out[pair[0].queryIdx] = pair[0].trainIdx
        return out

    forward, backward = ratio_pairs(dl, dr), ratio_pairs(dr, dl)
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
                   features: str = "sift") -> Suggestions:
    """Candidate homologous points for the operator to accept one by one.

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

    Returns
    -------
    Suggestions
        Tests false with a message when nothing was found; never raises for bad input of this kind.
    """
    start = time.perf_counter()
    if features not in FEATURES:
        return Suggestions(message=f"unknown features {features!r} (use {' or '.join(FEATURES)})")
    if left_image is None or right_image is None:
        return Suggestions(features=features, message="both photographs are needed to suggest points")
    max_suggestions = max(int(max_suggestions), 1)
    measured = [p for p in points if p.left is not None or p.right is not None]
    measured_left = np.array([p.left for p in measured if p.left is not None], float).reshape(-1, 2)
    measured_right = np.array([p.right for p in measured if p.right is not None], float).reshape(-1, 2)
    grey_l, grey_r = _grey8(left_image), _grey8(right_image)
    xl, xr, n_left, n_right = _matches(grey_l, grey_r, features)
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
    for i in np.flatnonzero(fresh):
        line = epipolar_line_pixels(F, xl[i], "left")
        # the band's half-width at the match (it changes by far less than a pixel over the ±3 px searched)
        band = float(q * sigma[i]) if banded else USAC_BAND_PX
        res = refine_by_correlation(left_image, xl[i], right_image, xr[i], epipolar_line=line, patch=REFINE_PATCH,
                                    search=REFINE_SEARCH, threshold=REFINE_THRESHOLD, band_half_width=band)
        if res and (not banded or abs(optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, xl[i:i + 1],
                                                                   np.array([res.xy]))[0][0]) <= band):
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
    left_xy = np.array([xl[i] for i, _, _ in unique])
    right_xy = np.array([r for _, r, _ in unique])
    scores = np.array([s for _, _, s in unique])
    order, gains = _greedy_order(est if banded else None, F, left_xy, right_xy, scores, max_suggestions)
    if banded:
        d_now, sigma_now, _ = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, left_xy, right_xy)
        band_now = q * sigma_now
    else:
        d_now = optimal.pair_distance_sigma(F, np.zeros((9, 9)), 0.0, left_xy, right_xy)[0]
        band_now = None
    items = tuple(Suggestion((float(left_xy[k, 0]), float(left_xy[k, 1])), (float(right_xy[k, 0]),
                             float(right_xy[k, 1])), float(scores[k]), float(abs(d_now[k])),
                             None if band_now is None else float(band_now[k]), gain)
                  for k, gain in zip(order, gains))
    counts["suggested"] = len(items)
    return Suggestions(items=items, method=method, features=features, counts=counts,
                       seconds=time.perf_counter() - start,
                       message=f"{len(items)} suggestion(s) " + ("inside the 95 % epipolar band" if banded else
                                                                 "from a robust (USAC) estimate: measure at "
                                                                 "least 8 points for the band"))


def _greedy_order(est: Any, F: np.ndarray, xl: np.ndarray, xr: np.ndarray, scores: np.ndarray,
                  count: int) -> tuple[list[int], list[float | None]]:
    """Indices of up to ``count`` candidates, each the one that narrows the band most after those before it.

    Without a covariance: by score. With one: the probe pairs are all candidates; ``G`` their line
    gradients by the 7 parameters, ``J`` the candidates' Sampson Jacobians; adding ``j`` lowers the total
    line variance ``Σ_probes g Σ_p gᵀ`` by ``‖G Σ_p jᵀ‖² / (σ₀² + j Σ_p jᵀ)`` (Sherman–Morrison), and
    ``Σ_p`` is updated after each pick.
    """
    count = min(count, len(xl))
    if est is None or est.parameter_covariance is None or est.tangent is None:
        order = [int(k) for k in np.argsort(-scores, kind="stable")[:count]]
        return order, [None] * len(order)
    probes = np.linspace(0, len(xl) - 1, min(len(xl), MAX_PROBES)).round().astype(int)
    _d, _s, g_F = optimal.pair_distance_sigma(F, est.covariance, est.sigma0_px, xl[probes], xr[probes])
    G = g_F @ est.tangent  # (P, 7)
    _e, J = optimal.sampson_jacobian(F, est.tangent, xl, xr)  # (C, 7)
    S = np.array(est.parameter_covariance, dtype=float)
    SJ = S @ J.T  # (7, C)
    A = G @ SJ  # (P, C): covariance of each probe's line with each candidate's residual
    denominator = float(est.sigma0_px) ** 2 + np.einsum("ci,ic->c", J, SJ)
    total = float(np.einsum("pi,ij,pj->", G, S, G))
    available = np.ones(len(xl), bool)
    order, gains = [], []
    for _ in range(count):
        gain = np.where(available, (A * A).sum(axis=0) / denominator, -np.inf)
        k = int(np.argmax(gain))
        order.append(k)
        gains.append(float(gain[k] / total) if total > 0 else None)
        total -= float(gain[k])
        available[k] = False
        # Σ_p ← Σ_p − u uᵀ / δ_k with u = Σ_p j_k: rank-one updates of SJ, A and the denominators
        u, d_k = SJ[:, k].copy(), float(denominator[k])
        Ju = J @ u
        A -= np.outer(A[:, k], Ju) / d_k
        SJ -= np.outer(u, Ju) / d_k
        denominator = denominator - Ju * Ju / d_k
    return order, gains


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
