"""Products and factorisations over thousands of points, in pieces that OpenBLAS keeps on one thread.

numpy's OpenBLAS splits a matrix product over its threads once ``m·n·k`` passes a few hundred thousand, and
the QR / SVD of a tall ``N × 9`` matrix from ``N ≈ 1,000``. Its idle worker threads then spin for about a tenth
of a second before they sleep. On a loaded machine with two cores that spinning takes the core the solve needs:
a 2,000-point solve took 24–60 ms instead of 8 ms, the 20,000-point mis-click check up to 160 ms instead of
20 ms (bench/bench_optimal.py, bench/bench_optimal_misclick.py). The work here is a few multiply-adds per
point; one thread does it in microseconds. So the long axis is cut into blocks that stay below the threading
limits: the same products (per element the same sums), the Gram matrices summed block by block (the same to
rounding), the SVD of a tall matrix taken from its triangular factor (the same to rounding).

All functions take and return float arrays; the blocks are views, nothing is copied but the result.
"""

from __future__ import annotations

import math

import numpy as np

#: Columns (or rows) per product block: ``9 × 9 × 2,048`` multiply-adds, below OpenBLAS's threading limit
#: (``m·n·k`` > 262,144 may be threaded; numpy 2.4 / OpenBLAS 0.3.31 threaded ``(9, 8,000) @ (8,000, 9)`` and
#: ``(8,000, 9) @ (9, 8)`` but not ``(7, 9) @ (9, 8,000)``; ``(7, 9) @ (9, 20,000)`` and ``(7, 7) @ (7, 20,000)``).
BLOCK = 2048

#: Rows of a tall matrix per QR in :func:`svd_of_tall`: the Householder updates of a QR of ``m × 9`` are
#: threaded from about ``m ≈ 1,000`` rows.
TALL_BLOCK_ROWS = 512


#: Elements per dot product of two long vectors: OpenBLAS threads ``ddot`` beyond 10,000.
DOT_BLOCK = 8192


def dot_long(a: np.ndarray, b: np.ndarray) -> float:
    """``a @ b`` of two vectors ``(N,)`` as a float, summed over blocks of :data:`DOT_BLOCK` elements."""
    n = len(a)
    if n <= DOT_BLOCK:
        return float(a @ b)
    return math.fsum(float(a[start:start + DOT_BLOCK] @ b[start:start + DOT_BLOCK]) for start in range(0, n, DOT_BLOCK))


def product_wide(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` for a small ``A (p, k)`` and a wide ``B (k, N)``: ``(p, N)``, in blocks of :data:`BLOCK` columns."""
    n = B.shape[1]
    if n <= BLOCK:
        return A @ B
    out = np.empty((A.shape[0], n), dtype=np.result_type(A, B))
    for start in range(0, n, BLOCK):
        np.matmul(A, B[:, start:start + BLOCK], out=out[:, start:start + BLOCK])
    return out


def product_tall(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` for a tall ``A (N, k)`` and a small ``B (k, p)``: ``(N, p)``, in blocks of :data:`BLOCK` rows."""
    n = A.shape[0]
    if n <= BLOCK:
        return A @ B
    out = np.empty((n, B.shape[1]), dtype=np.result_type(A, B))
    for start in range(0, n, BLOCK):
        np.matmul(A[start:start + BLOCK], B, out=out[start:start + BLOCK])
    return out


def gram_weighted(A: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    """``Aᵀ diag(w) A`` ``(k, k)`` of a tall ``A (N, k)`` (``w (N,)``, None: ones), summed over blocks of rows."""
    n = A.shape[0]
    if n <= BLOCK:
        return (A.T if w is None else A.T * w) @ A
    out = np.zeros((A.shape[1], A.shape[1]))
    for start in range(0, n, BLOCK):
        a = A[start:start + BLOCK]
        out += (a.T if w is None else a.T * w[start:start + BLOCK]) @ a
    return out


def svd_of_tall(A: np.ndarray, vectors: bool = True):
    """``(s, Vt)`` of the SVD ``A = U diag(s) Vt`` of ``A (N, n)``, without ``U``; only ``s`` if not ``vectors``.

    ``Vt`` is ``(n, n)``: the full right basis, also for ``N < n`` (the null vector of 8 rows of 9 columns).
    Up to :data:`TALL_BLOCK_ROWS` rows this is one ``numpy.linalg.svd``. A taller ``A`` is first reduced block by
    block to the triangular ``R`` of its QR factorisation (``AᵀA = RᵀR``: the same singular values and right
    vectors — LAPACK's SVD of a tall matrix takes the same first step in one call); Householder QR is backward
    stable, so the results agree with one SVD of ``A`` to rounding (seeded ``N × 9`` matrices up to 20,000 rows:
    1e-14).
    """
    if len(A) > TALL_BLOCK_ROWS:
        R = np.linalg.qr(A[:TALL_BLOCK_ROWS], mode="r")
        for start in range(TALL_BLOCK_ROWS, len(A), TALL_BLOCK_ROWS):
            R = np.linalg.qr(np.concatenate((R, A[start:start + TALL_BLOCK_ROWS])), mode="r")
        A = R
    if not vectors:
        return np.linalg.svd(A, compute_uv=False)
    _, s, vt = np.linalg.svd(A, full_matrices=len(A) < A.shape[1])
    return s, vt


__all__ = ["BLOCK", "DOT_BLOCK", "TALL_BLOCK_ROWS", "dot_long", "product_wide", "product_tall", "gram_weighted", "svd_of_tall"]
