"""The plain-float / one-pass helpers of the live solve give what the general routines give."""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core import correlation, epipoles
from apdesk.core.misclick import median_of


def _rank_two(rng, far: float = 1.0) -> np.ndarray:
    """A random rank-2 3 × 3 whose left null vector has the weight 1/far (far > 1: the epipole towards infinity)."""
    w = np.array([1.0 / far, *rng.normal(size=2)])
    Q, _ = np.linalg.qr(np.column_stack([w, rng.normal(size=(3, 2))]))  # Q[:, 1:] spans w⊥
    _, _, Vt = np.linalg.svd(rng.normal(size=(3, 3)))
    return Q[:, 1:] @ np.diag([1.0, rng.uniform(0.05, 1.0)]) @ Vt[:2]


@pytest.mark.parametrize("far", [1.0, 1e3, 1e8, 1e14])
def test_epipoles_of_a_rank_two_correlation_are_its_svd_null_vectors(far):
    rng = np.random.default_rng(int(np.log10(far)) + 5)
    for _ in range(200):
        Z = _rank_two(rng, far)
        fast, general = epipoles.epipoles_of_rank_two(Z), epipoles.epipoles_from_correlation(Z)
        for w, v in zip(fast, general):
            # the same direction (w / w0 of a far epipole is fixed only to ε |w| / |w0| by either method)
            uw, uv = w / np.linalg.norm(w), v / np.linalg.norm(v)
            assert min(np.abs(uw - uv).max(), np.abs(uw + uv).max()) <= 1e-13
            assert (w[0] == 0.0) == (v[0] == 0.0) and (w[0] == 0.0 or w[0] == 1.0)
        assert np.abs(fast[0] @ Z).max() <= 1e-12 * np.abs(fast[0]).max() * np.abs(Z).max() * 10
        assert np.abs(Z @ fast[1]).max() <= 1e-12 * np.abs(fast[1]).max() * np.abs(Z).max() * 10


def test_a_correlation_below_rank_two_is_handed_to_the_svd():
    Z = np.outer([1.0, 2.0, 3.0], [0.5, -1.0, 2.0])
    for w, v in zip(epipoles.epipoles_of_rank_two(Z), epipoles.epipoles_from_correlation(Z)):
        assert np.array_equal(w, v)


def test_the_median_is_numpys_to_the_last_digit():
    rng = np.random.default_rng(7)
    for n in [1, 2, 3, 8, 9, 50, 51, 2000, 2001]:
        for _ in range(20):
            v = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6)
            assert median_of(v) == float(np.median(v))
    assert np.isnan(median_of(np.array([1.0, np.nan, 3.0])))


def test_both_hartley_normalisations_in_one_pass_are_the_single_ones():
    rng = np.random.default_rng(11)
    for n in (8, 12, 50, 2000):
        a, b = rng.normal(500, 300, (n, 2)), rng.normal(100, 80, (n, 2))
        T_l, T_r = correlation.hartley_normalisations(a, b)
        assert np.array_equal(T_l, correlation.hartley_normalisation(a))
        assert np.array_equal(T_r, correlation.hartley_normalisation(b))
        an, bn = correlation.hartley_normalised_points(a, b)
        assert np.allclose(an, a @ T_l[:2, :2].T + T_l[:2, 2], rtol=0, atol=1e-12)
        assert np.allclose(bn, b @ T_r[:2, :2].T + T_r[:2, 2], rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        correlation.hartley_normalisations(np.ones((9, 2)), rng.normal(size=(9, 2)))
