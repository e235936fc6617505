"""apdesk.core.blocks: products over thousands of points in single-threaded pieces, the same results.

The property that matters on a loaded two-core machine: a 2,000-point solve and a 20,000-point mis-click check
wake none of OpenBLAS's worker threads (their spinning after a threaded call doubled the solve and multiplied the
check by up to 8). Measured from the threads' CPU time in /proc (Linux).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apdesk.core import blocks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


@pytest.mark.parametrize("n", [5, 2048, 2049, 9000, 20001])
def test_products_equal_numpys(n):
    rng = np.random.default_rng(n)
    A, B = rng.normal(size=(7, 9)), rng.normal(size=(9, n))
    np.testing.assert_allclose(blocks.product_wide(A, B), A @ B, rtol=1e-14, atol=1e-13)
    T = np.ascontiguousarray(B.T)
    np.testing.assert_allclose(blocks.product_tall(T, A.T), T @ A.T, rtol=1e-14, atol=1e-13)
    w = rng.uniform(0.5, 2.0, n)
    np.testing.assert_allclose(blocks.gram_weighted(T, w), (T.T * w) @ T, rtol=1e-12)
    np.testing.assert_allclose(blocks.gram_weighted(T), T.T @ T, rtol=1e-12)
    assert blocks.dot_long(w, B[0]) == pytest.approx(float(w @ B[0]), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("n", [8, 9, 50, 512, 513, 2000, 20000])
def test_svd_of_tall_equals_one_svd(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, 9)) * rng.uniform(0.01, 10.0, 9)
    A[:, 8] = A[:, :8] @ rng.normal(size=8) + 1e-6 * rng.normal(size=n)  # nearly rank 8: a small last value
    s0, vt0 = np.linalg.svd(A, full_matrices=n < 9)[1:]
    s1, vt1 = blocks.svd_of_tall(A)
    assert vt1.shape == (9, 9)
    np.testing.assert_allclose(s1, s0, rtol=1e-12, atol=1e-13 * s0[0])
    null0, null1 = vt0[-1], vt1[-1]
    np.testing.assert_allclose(null1 * np.sign(null1 @ null0), null0, atol=1e-12)
    np.testing.assert_allclose(blocks.svd_of_tall(A, vectors=False), s0, rtol=1e-12, atol=1e-13 * s0[0])


def _worker_cpu_ticks() -> int:
    me = os.getpid()
    total = 0
    for task in os.listdir(f"/proc/{me}/task"):
        if int(task) == me:
            continue
        try:
            with open(f"/proc/{me}/task/{task}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime + stime of that thread, clock ticks
    return total


@pytest.mark.skipif(not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2,
                    reason="thread CPU time from /proc; one core has no BLAS worker threads")
def test_large_solve_and_check_wake_no_blas_worker_thread():
    from bench_optimal_misclick import synthetic
    from bench_solve import synthetic_pair

    from apdesk.core import optimal
    from apdesk.core.misclick import flag_large_residuals
    from apdesk.core.stereo import solve_stereo

    rng = np.random.default_rng(7)
    ids, roles, xl, xr, *_ = synthetic_pair(rng, 2000)
    xl, xr = xl + rng.normal(0, 0.5, xl.shape), xr + rng.normal(0, 0.5, xr.shape)
    bl, br = synthetic(np.random.default_rng(20000), 20000)
    bad = rng.choice(20000, 200, replace=False)
    br[bad] += rng.uniform(4, 10, (200, 1)) * np.array([[0.6, 0.8]])
    est = optimal.refine_fundamental(bl, br)
    time.sleep(0.4)  # workers of any earlier threaded call asleep again
    start = time.perf_counter()
    before = _worker_cpu_ticks()
    for estimator in ("optimal", "linear"):
        assert solve_stereo(ids, roles, xl, xr, estimator=estimator)
    flags = flag_large_residuals(bl, br, estimator="optimal", start=est.F, fit=est)
    flag_large_residuals(bl, br, estimator="linear")
    time.sleep(0.3)  # a woken worker spins on for about 0.1 s: counted here
    busy = _worker_cpu_ticks() - before
    # the other threads of the test process (an earlier test's) over an idle window of the same length
    idle_before = _worker_cpu_ticks()
    time.sleep(time.perf_counter() - start)
    idle = _worker_cpu_ticks() - idle_before
    assert flags.mask.sum() >= 100
    assert busy - idle <= 1, (busy, idle)  # before: 16-40 ticks (10 ms each) of spinning workers


@pytest.mark.parametrize("n", [3, 50, 20000])
def test_hartley_figures_column_by_column_equal_the_row_form(n):
    from apdesk.core.correlation import centroid_and_mean_distance, hartley_normalisation

    p = np.random.default_rng(n).uniform(-500, 3000, (n, 2))
    c = p.mean(axis=0)
    d = np.mean(np.hypot(*(p - c).T))
    cx, cy, dd = centroid_and_mean_distance(p)
    np.testing.assert_allclose([cx, cy, dd], [c[0], c[1], d], rtol=1e-12)
    s = np.sqrt(2.0) / d
    np.testing.assert_allclose(hartley_normalisation(p), [[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]],
                               rtol=1e-12)
