"""The robust rules that flag large residuals (a mis-click stands out at once).

Pure numpy (and :mod:`apdesk.core`). :func:`large_residual_mask` is the plain rule on
given residuals; :func:`flag_large_residuals` applies it by backward elimination on
the epipolar residuals of pixel correspondences (what the points table shows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: 1 / Φ⁻¹(3/4): turns the median of |e| into σ for normally distributed e.
MAD_TO_SIGMA = 1.4826


def robust_sigma(residuals: np.ndarray) -> float | None:
    """Robust scale σ̂ = 1.4826 · median |r| of the finite residuals.

    Epipolar residuals are distances whose expected value is zero, so the median of
    their magnitudes (the MAD about zero) estimates σ without being pulled up by a
    few gross errors.

    Parameters
    ----------
    residuals : array_like, shape (N,)
        Residuals in pixels; NaN / ±inf mark "not available" and are ignored.

    Returns
    -------
    float or None
        σ̂ in pixels, ``None`` when no residual is finite.
    """
    r = np.abs(np.asarray(residuals, dtype=float).ravel())
    r = r[np.isfinite(r)]
    if r.size == 0:
        return None
    return float(MAD_TO_SIGMA * np.median(r))


def large_residual_mask(residuals: np.ndarray, factor: float = 3.5, floor_px: float = 1.0,
                        scale_from: np.ndarray | None = None) -> tuple[np.ndarray, float | None]:
    """Flag residuals far above the bulk: ``|r| > max(factor · σ̂, floor_px)``.

    Parameters
    ----------
    residuals : array_like, shape (N,)
        Residuals in pixels; non-finite entries are "not available" and never flagged.
    factor : float
        Multiple of the robust σ̂ (:func:`robust_sigma`) above which a residual is large.
        3.5 rather than 3: least squares spreads one gross error over its neighbours,
        and on the Merton pair (50 points, one 4 px mis-click in a seeded random direction,
        40 seeded trials) 3 gave 20 false alarms, 3.5 gave 12, 4 gave 3 but missed more.
    floor_px : float
        Residuals up to this size are never flagged (with 8 points, or a very good
        measurement, σ̂ is tiny and sub-pixel residuals are no mis-click).
    scale_from : array_like of bool, shape (N,), optional
        Which residuals estimate σ̂ (e.g. the solve points, not the check points).
        Default: all finite ones.

    Returns
    -------
    mask : ndarray of bool, shape (N,)
        True for a large residual.
    threshold : float or None
        The threshold in pixels, ``None`` when nothing was finite.
    """
    r = np.abs(np.asarray(residuals, dtype=float).ravel())
    finite = np.isfinite(r)
    pool = r if scale_from is None else r[np.asarray(scale_from, dtype=bool).ravel()]
    sigma = robust_sigma(pool)
    if sigma is None:
        sigma = robust_sigma(r)
    if sigma is None:
        return np.zeros(r.shape, dtype=bool), None
    threshold = max(factor * sigma, float(floor_px))
    mask = np.zeros(r.shape, dtype=bool)
    mask[finite] = r[finite] > threshold
    return mask, threshold


@dataclass(frozen=True)
class ResidualFlags:
    """Outcome of :func:`flag_large_residuals`.

    Attributes
    ----------
    mask : ndarray of bool, shape (N,)
        True for a point whose residual is large.
    residual : ndarray, shape (N,)
        ``max(d_left, d_right)`` in pixels against the correlation of the points *not*
        flagged (so a mis-click no longer hides in its own fit); NaN where unknown.
    threshold : float or None
        The final threshold in pixels (``None`` when nothing could be fitted).
    """

    mask: np.ndarray
    residual: np.ndarray
    threshold: float | None


def flag_large_residuals(xl: np.ndarray, xr: np.ndarray, used: np.ndarray | None = None,
                         factor: float = 3.5, floor_px: float = 1.0,
                         max_fraction: float = 0.25) -> ResidualFlags:
    """Find mis-clicks by backward elimination on the epipolar residuals.

    Least squares spreads one gross error over all points (its own residual shrinks,
    its neighbours' grow), so the plain rule of :func:`large_residual_mask` on the
    residuals of the full fit both misses and falsely accuses. Here the point with the
    largest residual is tested by its deletion residual: the correlation is re-fitted
    without it, and if its distance from that fit exceeds ``max(factor · σ̂, floor_px)``
    (σ̂ of the other points against it) it is set aside and the next worst is tested.
    The final flags compare every point (check points too) with the last fit.

    Parameters
    ----------
    xl, xr : array_like, shape (N, 2)
        Pixel coordinates of the paired points, left and right.
    used : array_like of bool, shape (N,), optional
        Which points entered the solve (default: all).
    factor, floor_px : float
        As in :func:`large_residual_mask`.
    max_fraction : float
        At most this fraction of the used points is set aside (at least 9 stay).

    Returns
    -------
    ResidualFlags

    Notes
    -----
    On the Merton pair (50 points, one mis-click in a seeded random direction, 40
    trials, factor 3.5): 4 px → 5 missed (mostly along the epipolar line, where no
    residual can see it), no false alarm; 8 px → 4 missed, none false; 2 px → 17
    missed, 1 false; the clean set → nothing flagged. The plain rule on the full fit
    gave 12 false alarms at 4 px. About 1 ms for 50 points.
    """
    a = np.asarray(xl, dtype=float).reshape(-1, 2)
    b = np.asarray(xr, dtype=float).reshape(-1, 2)
    n = len(a)
    use = np.ones(n, bool) if used is None else np.asarray(used, dtype=bool).ravel().copy()
    residual = np.full(n, np.nan)
    if len(b) != n or len(use) != n or use.sum() < 8:
        return ResidualFlags(np.zeros(n, bool), residual, None)
    max_out = int(max_fraction * use.sum())
    fit = _fit_residuals(a, b, use)
    if fit is None:
        return ResidualFlags(np.zeros(n, bool), residual, None)
    residual = fit
    _, threshold = large_residual_mask(residual, factor, floor_px, scale_from=use)
    for _ in range(max_out):
        if use.sum() <= 9:
            break
        # Test the worst used point by its deletion residual: fitted without it.
        worst = int(np.flatnonzero(use)[np.argmax(residual[use])])
        trial = use.copy()
        trial[worst] = False
        without = _fit_residuals(a, b, trial)
        if without is None:
            break
        _, trial_threshold = large_residual_mask(without, factor, floor_px, scale_from=trial)
        if trial_threshold is None or not without[worst] > trial_threshold:
            break
        use, residual, threshold = trial, without, trial_threshold
    if threshold is None:
        return ResidualFlags(np.zeros(n, bool), residual, None)
    flags = np.isfinite(residual) & (residual > threshold)
    return ResidualFlags(flags, residual, threshold)


def _fit_residuals(a: np.ndarray, b: np.ndarray, use: np.ndarray) -> np.ndarray | None:
    """``max(d_left, d_right)`` of all points against F fitted on ``use``; None if degenerate."""
    from apdesk.core.correlation import epipolar_distances, fundamental_from_pixels

    try:
        F = fundamental_from_pixels(a[use], b[use])
    except ValueError:
        return None
    d_left, d_right = epipolar_distances(F, a, b)
    return np.maximum(d_left, d_right)
