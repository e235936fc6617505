"""The robust rule that flags large residuals (a mis-click stands out at once).

Pure numpy. Used by the points table; the same rule can serve reports and the CLI.
"""

from __future__ import annotations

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
