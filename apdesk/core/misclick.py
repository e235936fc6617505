"""The mis-click check: the robust rules that flag large residuals (a mis-click stands out at once).

Pure numpy (and :mod:`apdesk.core.correlation`). :func:`large_residual_mask` is the plain rule on
given residuals; :func:`flag_large_residuals` applies it by backward elimination on
the epipolar residuals of pixel correspondences (what the points table shows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apdesk.core.blocks import gram_weighted, product_tall, product_wide
from apdesk.core.correlation import centroid_and_mean_distance, epipolar_distances, fundamental_from_pixels
from apdesk.core.optimal import OptimalEstimate, refine_fundamental, refine_subset, sampson_jacobian
from apdesk.core.student_t import student_t_cdf, student_t_quantile

__all__ = ["robust_sigma", "median_of", "large_residual_mask", "flag_large_residuals", "ResidualFlags", "student_t_cdf",
           "student_t_quantile", "misclick_limit", "MIN_POINTS_TO_CHECK", "FALSE_ALARM_PROBABILITY",
           "NOT_ENOUGH_REDUNDANCY"]

#: 1 / Φ⁻¹(3/4): turns the median of |e| into σ for normally distributed e.
MAD_TO_SIGMA = 1.4826


def median_of(values: np.ndarray) -> float:
    """The median of a non-empty 1-D float array, exactly as ``np.median`` gives it.

    The middle order statistic(s) by ``np.partition`` and their mean, without ``np.median``'s wrappers (~25 µs
    of its ~30 µs on the 50 residuals of a live solve). NaN where ``np.median`` gives NaN (any NaN in the values).
    """
    n = len(values)
    k = n // 2
    if np.isnan(values).any():
        return math.nan
    if n % 2:
        return float(np.partition(values, k)[k])
    p = np.partition(values, (k - 1, k))
    return (float(p[k - 1]) + float(p[k])) / 2.0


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
    return float(MAD_TO_SIGMA * median_of(r))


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


#: Fewer used points than this: too little redundancy to tell a mis-click from the
#: leverage of the points (with 12 points the 8 parameters leave 4 redundant
#: observations; fewer make every test power-less or fragile).
MIN_POINTS_TO_CHECK = 12

#: Family-wise false-alarm probability of one check: the probability that it flags any point of a pair whose
#: measurements are correct (normally distributed noise, no mis-click), whatever the number of points. Šidák's
#: correction over the points (:func:`misclick_limit`). Measured on seeded Gaussian scenes
#: (``python bench/bench_optimal_misclick.py --false-alarm``, σ = 0.5 px, floor off): n = 12: 0.85 %, 50: 0.85 %,
#: 200: 0.75 % (2,000 scenes each, standard error 0.22 %), 1,000: 1.0 % (1,500), 2,000: 1.2 % (2,700 scenes, two
#: seeds; standard error 0.19 %); the 1 px floor lowers it further when σ is well below a pixel.
FALSE_ALARM_PROBABILITY = 0.01


def misclick_limit(m: int, dof: int, false_alarm: float = FALSE_ALARM_PROBABILITY) -> float:
    """The limit of the largest of ``m`` studentised residuals with ``dof`` degrees of freedom (family-wise α).

    Two-sided Student t at Šidák's per-point level ``1 − (1 − α)^(1/m)``: ``m`` independent residuals exceed it
    together with probability exactly α (Bonferroni's ``α/m`` only bounds it; the two differ by < 0.5 % at
    α = 0.01). The studentised residuals of one fit are nearly independent for ``m`` well above the number of
    parameters; simulated family-wise rates: :data:`FALSE_ALARM_PROBABILITY`. ``inf`` for ``dof`` < 1.
    """
    per_point = -math.expm1(math.log1p(-float(false_alarm)) / max(int(m), 1))
    return student_t_quantile(1.0 - 0.5 * per_point, int(dof))

#: The message shown instead of flags when there are too few points.
NOT_ENOUGH_REDUNDANCY = "not enough redundancy to check for mis-clicks"


@dataclass(frozen=True)
class ResidualFlags:
    """Outcome of :func:`flag_large_residuals`.

    Attributes
    ----------
    mask : ndarray of bool, shape (N,)
        True for a point judged a mis-click.
    residual : ndarray, shape (N,)
        ``max(d_left, d_right)`` in pixels against the correlation of the points *not*
        flagged (so a mis-click no longer hides in its own fit); NaN where unknown.
    threshold : float or None
        ``critical · σ̂`` in pixels: the residual above which a point of low leverage
        is flagged (a point of high leverage needs less, see ``statistic``); ``None``
        when nothing was checked.
    statistic : ndarray, shape (N,)
        The externally studentised residual |t| of each point against the last fit
        (NaN where not judged).
    critical : float or None
        The limit for ``statistic`` (Student t, Šidák over the used points, :func:`misclick_limit`), ``None`` when
        unchecked.
    checked : bool
        False when there was too little redundancy (or a degenerate fit) to check.
    reason : str
        Why nothing was checked ("" when checked).
    """

    mask: np.ndarray
    residual: np.ndarray
    threshold: float | None
    statistic: np.ndarray | None = None
    critical: float | None = None
    checked: bool = True
    reason: str = ""


def flag_large_residuals(xl: np.ndarray, xr: np.ndarray, used: np.ndarray | None = None,
                         factor: float | None = None, floor_px: float = 1.0,
                         max_fraction: float = 0.25,
                         false_alarm: float = FALSE_ALARM_PROBABILITY,
                         min_points: int = MIN_POINTS_TO_CHECK, estimator: str = "linear",
                         start: np.ndarray | None = None, fit: OptimalEstimate | None = None) -> ResidualFlags:
    """Find mis-clicks by backward elimination on studentised deletion residuals.

    The correlation is fitted on the used points by Sampson-weighted linear least
    squares (8 parameters of F; residual = Sampson distance in pixels). Point i is
    judged by the mean-shift outlier test: its externally studentised residual

        t_i = e_i / (s_(i) · sqrt(1 − h_i)),   s_(i)² = (RSS − e_i²/(1 − h_i)) / (r − 1)

    (h_i its leverage, r = n − 8 the redundancy; e_i²/(1 − h_i) is exactly how much
    leaving the point out lowers the residual sum of the fit). Under correct
    measurements t_i follows Student's t with r − 1 degrees of freedom, whatever the
    leverage, so image-corner points (the basic points G0–G2 in particular) are not
    accused merely because their deletion residuals e_i/(1 − h_i) are large. The
    worst point is flagged when |t| exceeds the two-sided Šidák limit for a
    family-wise false alarm ``false_alarm`` (:func:`misclick_limit`) *and* its estimated gross error
    |e_i|/(1 − h_i) exceeds ``floor_px``; it is set aside and the next is tested.
    Check points (``used`` False) are judged as predictions: t = e / (s·sqrt(1 + h)).

    With ``estimator="optimal"`` the fit is the optimal correlation of the solve
    (:func:`apdesk.core.optimal.refine_fundamental`: minimum Sampson error over a rank-2 F,
    7 parameters, r = n − 7), its residuals and leverages those of that fit.

    Cost O(n) per round: the normal matrix of the weighted design (9 × 9) instead of an SVD of
    the n × 9 design, the Student-t limit in constant time (:mod:`apdesk.core.student_t`), and
    with many points up to ``n // ELIMINATION_BATCH`` of the worst points above the limit set
    aside per round (one at a time below ``2·ELIMINATION_BATCH`` points, as before; with
    thousands of points removing one point changes the others' statistics by O(1/n)).

    Parameters
    ----------
    xl, xr : array_like, shape (N, 2)
        Pixel coordinates of the paired points, left and right.
    used : array_like of bool, shape (N,), optional
        Which points entered the solve (default: all).
    factor : float, optional
        Ignored (the former fixed multiple of σ̂; the limit now follows from the
        redundancy), kept for call compatibility.
    floor_px : float
        A point whose estimated gross error is at most this is never flagged.
    max_fraction : float
        At most this fraction of the used points is set aside.
    false_alarm : float
        Family-wise probability of flagging anything in correct, normally distributed
        measurements.
    min_points : int
        Below this many used points nothing is checked (``checked`` False, ``reason``
        says why): the redundancy is too small to tell.
    estimator : {"linear", "optimal"}
        The fit the residuals are taken from (the solve's estimator).
    start : ndarray (3, 3), optional
        With ``estimator="optimal"``: where the first refinement starts (the solve's F; default
        the linear solution).
    fit : OptimalEstimate, optional
        With ``estimator="optimal"``: the solve's converged optimal estimate. When it was fitted to exactly
        the used points (same coordinates, same order: ``fit.fitted_coordinates``) its residuals and
        Jacobian are the first round's, instead of a second refinement that would stop where it starts
        (the figures agree to rounding); otherwise it is ignored. With ``estimator="linear"``: the solve's
        assessed linear estimate (``method == "linear"``, :func:`apdesk.core.optimal.assess_fundamental` of the
        linear least-squares ``F`` of its fitted points); when no point is set aside and it was fitted to exactly
        the used points, its ``F`` gives the refit residuals (the ``F`` a refit computes), not a second fit.

    Returns
    -------
    ResidualFlags

    Notes
    -----
    Seeded evaluation (300 trials per row; Merton subsets G0..G3 + random others; one
mis-click of 4–10 px in a random direction at a random point; trials where it lies
≥ 3 px off the epipolar line count for detection). Clean sets, trials with any
flag, former rule → this one: n = 12: 109 → 0, 14: 80 → 0, 16: 72 → 0, 20: 67 → 0,
44: 27 → 0. Mis-click detected: n = 12: 73 → 80 of 214, 14: 88 → 168 of 201,
16: 97 → 182 of 198, 20: 127 → 199 of 202, 44: 202 → 205 of 205; other points
accused alongside: 376 → 3 (n = 12), 286 → 1 (14), 44 → 0 (44). A synthetic
scene (noise 0.3 px) gives 0–3 false-alarm trials of 300 for n = 12–44. With 12
points the test has 3 degrees of freedom: only gross mis-clicks show.
    """
    del factor
    a = np.asarray(xl, dtype=float).reshape(-1, 2)
    b = np.asarray(xr, dtype=float).reshape(-1, 2)
    n = len(a)
    use = np.ones(n, bool) if used is None else np.asarray(used, dtype=bool).ravel().copy()
    residual = np.full(n, np.nan)
    nothing = np.zeros(n, bool)
    if len(b) != n or len(use) != n:
        return ResidualFlags(nothing, residual, None, None, None, False, "the point lists do not match")
    use &= np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    m = int(use.sum())
    if m < 8:
        return ResidualFlags(nothing, residual, None, None, None, False, "too few points to solve")
    if m < max(int(min_points), 10):
        fit = _fit_residuals(a, b, use)
        if fit is None:
            return ResidualFlags(nothing, residual, None, None, None, False, "the points are degenerate")
        return ResidualFlags(nothing, fit, None, None, None, False,
                             f"{NOT_ENOUGH_REDUNDANCY} ({m} points, {max(int(min_points), 10)} needed)")
    studentised = _studentised_optimal if estimator == "optimal" else _studentised
    n_params = 7 if estimator == "optimal" else 8
    # with thousands of points the fits between eliminations are rough (they only rank the worst points: the
    # optimal refinement stops early, the linear fit keeps the previous round's normalisation); the fit the verdict
    # is read from is converged (``final``)
    rough = m >= 2 * ELIMINATION_BATCH
    # the linear check's first fit is converged (a pair without mis-clicks needs no second); the optimal one's first
    # refinement from the linear solution is rough like the rounds after it
    first_final = estimator == "linear" or not rough
    test, converged = None, first_final
    if estimator == "optimal" and _fitted_to(fit, a[use], b[use]):
        test, converged = _studentised_of_estimate(a, b, use, fit), True  # the solve's converged fit
    if test is None:
        test = studentised(a, b, use, start if estimator == "optimal" else None, final=first_final)
    if test is None:
        return ResidualFlags(nothing, residual, None, None, None, False, "the points are degenerate")
    max_out = int(max_fraction * m)
    flagged = np.zeros(n, bool)
    while True:
        t, gross, s, start = test
        m_used = int(use.sum())
        critical = misclick_limit(m_used, m_used - n_params - 1, false_alarm)
        candidates = use & np.isfinite(t) & (gross > floor_px) & (t > critical)
        room = max_out - int(flagged.sum())
        if room <= 0 or m_used < max(int(min_points), 10) or not candidates.any():
            if converged:
                break
            final_test = studentised(a, b, use, start, final=True)  # converge, then judge once more
            if final_test is None:
                break
            test, converged = final_test, True
            continue
        batch = min(room, max(1, m_used // ELIMINATION_BATCH), int(candidates.sum()))
        order = np.flatnonzero(candidates)[np.argsort(-t[candidates], kind="stable")]
        worst = order[:batch]
        trial = use.copy()
        trial[worst] = False
        next_test = studentised(a, b, trial, start, final=not rough)
        if next_test is None:
            if not converged:  # keep the verdict on a converged fit of the current points
                final_test = studentised(a, b, use, start, final=True)
                if final_test is not None:
                    test = final_test
            break
        flagged[worst] = True
        use, test, converged = trial, next_test, not rough
    t, gross, s, start = test
    dof = int(use.sum()) - n_params
    critical = misclick_limit(int(use.sum()), dof, false_alarm)
    # Points outside the fit (flagged or check points) are judged as predictions.
    outside = ~use & np.isfinite(t) & (gross > floor_px) & (t > critical)
    mask = flagged | outside
    if estimator == "optimal":
        given_F = start[0].F
    else:  # the solve's linear F of the same points, when the elimination kept them all
        given_F = fit.F if (fit is not None and fit and fit.method == "linear" and not flagged.any()
                            and _fitted_to(fit, a[use], b[use], method="linear")) else None
    final = _fit_residuals(a, b, use, given_F)
    if final is not None:
        residual = final
    return ResidualFlags(mask, residual, float(critical * s), t, float(critical))


#: With many points, up to ``n // ELIMINATION_BATCH`` points are set aside per round of the elimination.
ELIMINATION_BATCH = 100
#: Between eliminations (thousands of points) the optimal fit stops at a Gauss–Newton decrement of this many σ₀²
#: (within 0.1 σ of its minimum: it changes a studentised residual by ≪ 0.1); the verdict's fit is converged.
ROUGH_DECREMENT = 1e-2


#: Reweightings of :func:`_studentised`'s Sampson-weighted fit: from uniform weights (a first fit), from the previous
#: round's weights for a converged fit (the verdict's) and for a rough one between eliminations (thousands of points).
#: Seeded 2,000-point scene with 40 mis-clicks, the last round against a fresh fit of the kept points reweighted 30
#: times: |Δt| ≤ 9e-13 (4 from uniform weights), 8.7e-12 (3 from the previous round's), 8e-7 (1).
SAMPSON_REWEIGHTINGS = 4
WARM_REWEIGHTINGS = 3
ROUGH_REWEIGHTINGS = 1


@dataclass(frozen=True)
class _LinearRound:
    """What a round of :func:`_studentised` hands the next: its normalisation, design rows and fit weights."""

    T_l: np.ndarray
    T_r: np.ndarray
    pl: np.ndarray  # (N, 3) homogeneous pixels, 1 last
    pr: np.ndarray
    rows: np.ndarray  # (N, 9) design rows in the normalisation T_l, T_r
    weights: np.ndarray  # (N,) Sampson weights W² of the round's fit


def _studentised(a: np.ndarray, b: np.ndarray, use: np.ndarray, start: object = None, final: bool = True,
                 iterations: int | None = None) -> tuple[np.ndarray, np.ndarray, float, _LinearRound] | None:
    """Studentised residuals of all points against the Sampson-weighted fit on ``use``.

    Returns ``(|t| (N,), estimated gross error |e|/(1 − h) or |e| (N,) px, s px, round)``,
    or ``None`` for a degenerate fit. Used points get the external (deletion) form,
    the others the prediction form. The fit: the smallest eigenvector of the weighted
    normal matrix ``AᵀW²A`` (9 × 9, Hartley-normalised rows); its other eigenvectors span the
    tangent space, where ``JᵀJ`` is diagonal (the eigenvalues).

    ``start``: the :class:`_LinearRound` of the previous round of the same points (an elimination: ``use`` a subset).
    ``final`` (the fit a verdict is read from): normalised by the used points, reweighted from the previous round's
    weights (:data:`WARM_REWEIGHTINGS`; without a previous round :data:`SAMPSON_REWEIGHTINGS` from uniform weights) —
    the statistics of a fresh fit of these points. ``final`` False (a rough fit between eliminations, which only
    ranks the worst points): the previous round's normalisation and rows serve again, :data:`ROUGH_REWEIGHTINGS`.
    """
    previous = start if isinstance(start, _LinearRound) and start.weights.shape == use.shape else None
    if iterations is None:
        iterations = (SAMPSON_REWEIGHTINGS if previous is None else
                      WARM_REWEIGHTINGS if final else ROUGH_REWEIGHTINGS)
    if previous is not None:
        pl, pr = previous.pl, previous.pr
    else:
        pl = np.column_stack([a, np.ones(len(a))])
        pr = np.column_stack([b, np.ones(len(b))])
    if previous is not None and not final:
        T_l, T_r, rows = previous.T_l, previous.T_r, previous.rows
    else:
        T_l, T_r = _normaliser(a[use]), _normaliser(b[use])
        if T_l is None or T_r is None:
            return None
        hl, hr = pl @ T_l.T, pr @ T_r.T
        rows = (hl[:, :, None] * hr[:, None, :]).reshape(len(a), 9)  # xl_n^T F_n xr_n = row · vec(F_n)
    rows_used, pl_used, pr_used = rows[use], pl[use], pr[use]
    w2 = np.ones(len(rows_used)) if previous is None else previous.weights[use]
    for k in range(iterations + 1):
        lam, V = np.linalg.eigh(gram_weighted(rows_used, w2))  # AᵀW²A, eigenvalues ascending
        if not lam[1] > 1e-13 * lam[-1]:
            return None
        if k == iterations:
            break
        F_pix = T_l.T @ V[:, 0].reshape(3, 3) @ T_r
        g_r = pr_used @ F_pix.T  # F xr: derivative of the residual by (xl, yl)
        g_l = pl_used @ F_pix  # F^T xl: by (xr, yr)
        norm2 = g_r[:, 0] ** 2 + g_r[:, 1] ** 2 + g_l[:, 0] ** 2 + g_l[:, 1] ** 2
        if not np.all(norm2 > 0):
            return None
        w2 = 1.0 / norm2
    # the weights of every point (check points too) for the last F of the iteration
    F_pix = T_l.T @ V[:, 0].reshape(3, 3) @ T_r
    g_r, g_l = pr @ F_pix.T, pl @ F_pix
    norm = np.sqrt(g_r[:, 0] ** 2 + g_r[:, 1] ** 2 + g_l[:, 0] ** 2 + g_l[:, 1] ** 2)
    if not np.all(norm[use] > 0):
        return None
    w = 1.0 / np.where(norm > 0, norm, np.inf)
    e = (rows @ V[:, 0]) * w  # Sampson distances, px (signed)
    J = product_tall(rows * w[:, None], V[:, 1:])  # (N, 8): tangent directions of the unit sphere; JᵤᵀJᵤ = diag(λ₂..λ₉)
    h = np.einsum("ij,j,ij->i", J, 1.0 / lam[1:], J)
    return (*_t_statistics(e, h, use, 8), _LinearRound(T_l, T_r, pl, pr, rows, w * w))


def _studentised_optimal(a: np.ndarray, b: np.ndarray, use: np.ndarray, start=None,
                         final: bool = True) -> tuple[np.ndarray, np.ndarray, float, tuple] | None:
    """:func:`_studentised` against the optimal fit on ``use`` (7 parameters); ``(estimate, use)`` is returned last.

    ``start``: the F to start from (the solve's; None: the linear solution), or ``(estimate, its use)`` of the
    previous round: its minimisation is continued on the points still used (:func:`apdesk.core.optimal.refine_subset`,
    one or two iterations, no new start). ``final`` False: a rough fit between eliminations (:data:`ROUGH_DECREMENT`).
    """
    tolerance = None if final else ROUGH_DECREMENT
    est = None
    if isinstance(start, tuple):
        previous, previous_use = start
        if not (use & ~previous_use).any():  # the points are a subset of the previous round's
            est = refine_subset(previous, use[previous_use], decrement_tolerance=tolerance)
        if not est:
            est = refine_fundamental(a[use], b[use], F0=previous.F, decrement_tolerance=tolerance)
    else:
        est = refine_fundamental(a[use], b[use], F0=start, decrement_tolerance=tolerance)
    return _studentised_of_estimate(a, b, use, est)


def _fitted_to(fit: OptimalEstimate | None, a_used: np.ndarray, b_used: np.ndarray, method: str = "optimal") -> bool:
    """Whether ``fit`` is a successful (converged) estimate of ``method`` fitted to exactly these points, in this order."""
    if fit is None or not fit or fit.method != method or not fit.converged or fit.fitted_coordinates is None:
        return False
    rows = fit.fitted_coordinates
    return (rows.shape == (6, len(a_used)) and np.array_equal(rows[0:2], a_used.T)
            and np.array_equal(rows[3:5], b_used.T))


def _studentised_of_estimate(a: np.ndarray, b: np.ndarray, use: np.ndarray,
                             est: OptimalEstimate) -> tuple[np.ndarray, np.ndarray, float, tuple] | None:
    """The statistics of :func:`_studentised_optimal` from an optimal estimate ``est`` of the points ``use``."""
    if not est or est.tangent is None or est.jacobian is None:
        return None
    Ju = est.jacobian
    if est.parameter_covariance is not None and est.sigma0_px:
        G = est.parameter_covariance / est.sigma0_px ** 2  # (JᵀJ)⁻¹ of the fit, already inverted
    else:
        try:
            G = np.linalg.inv(Ju.T @ Ju)
        except np.linalg.LinAlgError:
            return None
    h_used = _leverages(Ju, G)  # the leverages of the fitted points
    out = ~use
    if not out.any():
        return (*_t_statistics(est.residuals_px, h_used, use, 7), (est, use))
    e, h = np.empty(len(a)), np.empty(len(a))
    e[use], h[use] = est.residuals_px, h_used  # the fit's own residuals and Jacobian
    e_out, J_out = sampson_jacobian(est.F, est.tangent, a[out], b[out])  # the others judged as predictions
    e[out], h[out] = e_out, _leverages(J_out, G)
    return (*_t_statistics(e, h, use, 7), (est, use))


def _leverages(J: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``h_i = J_i G J_iᵀ`` (N,) for a Jacobian ``J (N, P)`` and ``G = (JᵀJ)⁻¹ (P, P)``, symmetric.

    Worked on the transposed ``(P, N)`` rows (the Jacobians of :mod:`apdesk.core.optimal` are stored that way):
    one ``(P, P) @ (P, N)`` product and P row additions, several times faster than ``((J @ G) * J).sum(1)``.
    """
    rows = np.ascontiguousarray(J.T)
    product = product_wide(G, rows)  # blocks: one thread at 20,000 points (core.blocks)
    product *= rows
    h = product[0].copy()
    for k in range(1, len(product)):
        h += product[k]
    return h


def _t_statistics(e: np.ndarray, h: np.ndarray, use: np.ndarray,
                  n_params: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``(|t|, gross error, s)`` of the mean-shift outlier test from residuals ``e`` and leverages ``h``."""
    m = int(use.sum())
    dof = m - n_params
    everyone = m == len(e)
    rss = float(np.sum((e if everyone else e[use]) ** 2))
    s = float(np.sqrt(rss / dof)) if dof > 0 else 0.0
    t = np.full(len(e), np.nan)
    gross = np.full(len(e), np.nan)
    abs_e = np.abs(e)
    if dof > 1:  # every point at once (whole-array operations), kept where the deletion form applies
        with np.errstate(divide="ignore", invalid="ignore"):
            one_minus_h = 1.0 - h
            s_del2 = (rss - e * e / one_minus_h) / (dof - 1)
            ok = (h < 1.0 - 1e-9) & (s_del2 > 0)
            if not everyone:
                ok &= use
            t = np.where(ok, abs_e / np.sqrt(s_del2 * one_minus_h), np.nan)
            gross = np.where(ok, abs_e / one_minus_h, np.nan)
    if s > 0 and not everyone:
        out = ~use
        t[out] = abs_e[out] / (s * np.sqrt(1.0 + h[out]))
        gross[out] = abs_e[out]
    return t, gross, s


def _normaliser(xy: np.ndarray) -> np.ndarray | None:
    """Hartley's similarity: centroid to 0, mean distance √2 (None when all coincide)."""
    cx, cy, d = centroid_and_mean_distance(xy)
    if not d > 0:
        return None
    k = np.sqrt(2.0) / d
    return np.array([[k, 0.0, -k * cx], [0.0, k, -k * cy], [0.0, 0.0, 1.0]])


def _fit_residuals(a: np.ndarray, b: np.ndarray, use: np.ndarray,
                   F_optimal: np.ndarray | None = None) -> np.ndarray | None:
    """``max(d_left, d_right)`` of all points against F fitted on ``use`` (or the given F of those points); None if
    degenerate."""
    if F_optimal is not None:
        F = F_optimal
    else:
        try:
            F = fundamental_from_pixels(a[use], b[use])
        except ValueError:
            return None
    d_left, d_right = epipolar_distances(F, a, b)
    return np.maximum(d_left, d_right)
