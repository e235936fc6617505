"""Student's t distribution for integer degrees of freedom: the distribution function and its quantiles.

Numbers of the statistical tests of the core (the mis-click check's Šidák limit, the width of
the epipolar band with an estimated σ₀). Pure Python ``math``; constant cost for large degrees of
freedom (a test over 20,000 points has ~20,000).
"""

from __future__ import annotations

import math
from functools import lru_cache
from statistics import NormalDist

__all__ = ["student_t_cdf", "student_t_quantile", "EXACT_QUANTILE_MAX_DOF"]

#: Up to this many degrees of freedom the quantile is found by bisection on the exact distribution
#: function (cost ∝ dof); beyond it by the Cornish–Fisher expansion, whose relative error there is
#: ≤ 1.5e-7 for p ≤ 1 − 1e-7 and ≤ 1.2e-8 for the mis-click check's p = 1 − 0.01 / (2 n) (checked against
#: scipy.stats.t.ppf for dof 101 … 100,000; tests/test_optimal_misclick.py).
EXACT_QUANTILE_MAX_DOF = 100

_NORMAL = NormalDist()


@lru_cache(maxsize=1024)
def student_t_quantile(p: float, dof: int) -> float:
    """The p-quantile (p ≥ 0.5) of Student's t with ``dof`` ≥ 1 degrees of freedom; ``inf`` for ``dof`` < 1.

    Memoised (a band drawn on every hover asks for the same few quantiles again and again).

    ``dof`` ≤ :data:`EXACT_QUANTILE_MAX_DOF`: bisection on the exact distribution function
    (Abramowitz & Stegun 26.7.3–26.7.4). Larger ``dof``: the Cornish–Fisher expansion about the normal
    quantile ``z`` (A&S 26.7.5), four terms in 1/dof — constant cost.
    """
    if dof < 1:
        return math.inf
    if dof <= EXACT_QUANTILE_MAX_DOF:
        return _exact_quantile(p, dof)
    z = _NORMAL.inv_cdf(p)
    z2 = z * z
    g1 = (z2 + 1.0) * z / 4.0
    g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0
    g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0
    g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0
    v = float(dof)
    return z + (g1 + (g2 + (g3 + g4 / v) / v) / v) / v


def _exact_quantile(p: float, dof: int) -> float:
    """Bisection on the exact finite-series distribution function (A&S 26.7.3–26.7.4): O(dof) per step."""
    if dof < 1:
        return math.inf
    lo, hi = 0.0, 1.0
    while student_t_cdf(hi, dof) < p and hi < 1e12:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if student_t_cdf(mid, dof) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def student_t_cdf(t: float, dof: int) -> float:
    """P(T ≤ t) for Student's t with integer ``dof`` ≥ 1 (A&S 26.7.3–26.7.4)."""
    theta = math.atan(abs(t) / math.sqrt(dof))
    c2 = math.cos(theta) ** 2
    if dof % 2 == 1:
        term, total = 1.0, 1.0 if dof > 1 else 0.0
        for k in range(1, (dof - 1) // 2):
            term *= (2 * k) / (2 * k + 1) * c2
            total += term
        a = 2.0 / math.pi * (theta + (math.sin(theta) * math.cos(theta) * total if dof > 1 else 0.0))
    else:
        term, total = 1.0, 1.0
        for k in range(1, dof // 2):
            term *= (2 * k - 1) / (2 * k) * c2
            total += term
        a = math.sin(theta) * total
    return 0.5 + 0.5 * a if t >= 0 else 0.5 - 0.5 * a
