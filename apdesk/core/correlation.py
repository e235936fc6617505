"""The projective correlation ``u'ᵀ Z u'' = 0`` (Brandstätter 1996, sections 2.1–2.2).

Two estimation routes:

* the paper's, on image *affine* coordinates referred to the basic points: the 8 × 8
  system ``A8 z = a`` with ``z10 = 1`` (Table 2.2) and, for the three basic points
  removed, the reduced 5 × 5 system (2.2.4) — exactly 8 points;
* least squares for ``N ≥ 8`` points: the homogeneous system ``A vec(Z) = 0`` solved by
  SVD after Hartley normalisation, rank 2 enforced (ERRATA reading guide, items 2–3).
  In pixels this is :func:`fundamental_from_pixels`; in affine coordinates
  :func:`correlation_from_points`.

Pixel convention (:mod:`apdesk.core.conventions`): ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``;
``F`` is the transpose of OpenCV's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apdesk.core.blocks import svd_of_tall
from apdesk.core.conventions import ONE_LAST_FROM_ONE_FIRST as S_ONE_LAST, pixel_to_homogeneous

#: Below this fraction of ``‖Z‖`` the element ``z10`` is "tiny" and ``Z`` keeps unit
#: Frobenius norm instead of ``z10 = 1``.
Z10_TINY = 1e-9

#: Basic-point image coordinates ``(u1, u2)`` of G0, G1, G2 (section 1.2, E04).
BASIC_IMAGE_COORDINATES = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

#: The linear solution of Z (Eq. 2.1.4 with z10 = 1) needs 8 homologous points, the basic points included.
MIN_POINTS = 8


def _pair(u_left, u_right, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(u_left, dtype=float)
    b = np.asarray(u_right, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2 or b.shape != a.shape:
        raise ValueError(
            f"left and right points must both have shape (N, 2), got {np.shape(u_left)} and {np.shape(u_right)}"
        )
    if len(a) < min_points:
        raise ValueError(f"at least {min_points} homologous points are needed, got {len(a)}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("the point coordinates contain non-finite values")
    return a, b


def correlation_design_rows(u_left, u_right) -> np.ndarray:
    """Rows ``(N, 9)`` of ``u'ᵀ Z u'' = 0`` in ``vec(Z)`` order ``z00, z01, z02, z10, …, z22``.

    The coefficient of ``z_jk`` is ``u'_j u''_k`` with ``u = (1, u1, u2)`` (2.1.3).
    """
    a, b = _pair(u_left, u_right, 1)
    return correlation_design_rows_checked(a, b)


def correlation_design_rows_checked(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`correlation_design_rows` for checked ``(N, 2)`` float arrays."""
    ones = np.ones((len(a), 1))
    ul = np.concatenate([ones, a], axis=1)
    ur = np.concatenate([ones, b], axis=1)
    return (ul[:, :, None] * ur[:, None, :]).reshape(len(a), 9)


#: Columns of the paper's unknowns ``(z00, z01, z02, z11, z12, z20, z21, z22)`` in vec(Z).
_A8_COLUMNS = [0, 1, 2, 4, 5, 6, 7, 8]


def design_matrix_eight(u_left, u_right) -> tuple[np.ndarray, np.ndarray]:
    """The paper's 8 × 8 system ``A8 z = a`` with ``z10 = 1`` (Table 2.2).

    Row: ``z00 + u''1 z01 + u''2 z02 + u'1 u''1 z11 + u'1 u''2 z12 + u'2 z20 + u'2 u''1 z21
    + u'2 u''2 z22 = −u'1``. With the three basic points as rows 0–2 these rows read
    ``(1,0,…) = 0``, ``(1,1,0,1,0,…) = −1``, ``(1,0,1,0,0,1,0,1) = 0`` and fix
    ``z00 = 0``, ``z01 = −1 − z11``, ``z02 = −z20 − z22`` (2.2.2).
    """
    rows = correlation_design_rows(u_left, u_right)
    return rows[:, _A8_COLUMNS], -rows[:, 3]


def _z_from_eight(z: np.ndarray) -> np.ndarray:
    Z = np.empty(9)
    Z[_A8_COLUMNS] = z
    Z[3] = 1.0
    return Z.reshape(3, 3)


def _basic_point_rows(u_left: np.ndarray, u_right: np.ndarray, tol: float = 1e-9) -> list[int]:
    """Index of the rows that are G0, G1, G2 in both images (affine (0,0), (1,0), (0,1))."""
    found = []
    for g in BASIC_IMAGE_COORDINATES:
        hit = np.flatnonzero(
            (np.abs(u_left - g).max(axis=1) <= tol) & (np.abs(u_right - g).max(axis=1) <= tol)
        )
        if len(hit) != 1:
            raise ValueError(
                "the 5 x 5 route needs the basic points G0, G1, G2 exactly once among the 8 points "
                f"(affine (0,0), (1,0), (0,1) in both images); found {len(hit)} for {g.tolist()}"
            )
        found.append(int(hit[0]))
    return found


def correlation_from_five_points(u_left, u_right) -> np.ndarray:
    """``Z`` of structure (2.2.3) from the reduced 5 × 5 system (2.2.4).

    Parameters
    ----------
    u_left, u_right : array_like, shape (5, 2)
        Image affine coordinates of the five correlation points other than G0, G1, G2.

    Notes
    -----
    ``u''1(u'1 − 1) z11 + u'1 u''2 z12 + (u'2 − u''2) z20 + u'2 u''1 z21 + u''2(u'2 − 1) z22
    = u''1 − u'1`` (2.2.4); then ``z00 = 0``, ``z01 = −1 − z11``, ``z02 = −z20 − z22``,
    ``z10 = 1`` (2.2.2)/(2.2.3).

    Raises ``ValueError`` if the system is singular (critical configuration).
    """
    a, b = _pair(u_left, u_right, 5)
    if len(a) != 5:
        raise ValueError(f"the 5 x 5 system needs exactly 5 points, got {len(a)}")
    u1, u2 = a[:, 0], a[:, 1]
    v1, v2 = b[:, 0], b[:, 1]
    A5 = np.column_stack([v1 * (u1 - 1.0), u1 * v2, u2 - v2, u2 * v1, v2 * (u2 - 1.0)])
    rhs = v1 - u1
    if np.linalg.cond(A5) > 1e13:
        raise ValueError("the 5 x 5 system (2.2.4) is singular: critical point configuration")
    z11, z12, z20, z21, z22 = np.linalg.solve(A5, rhs)
    return np.array([[0.0, -1.0 - z11, -z20 - z22], [1.0, z11, z12], [z20, z21, z22]])


def correlation_from_eight_points(u_left, u_right, method: str = "8x8") -> np.ndarray:
    """``Z`` with ``z10 = 1`` from exactly 8 homologous points, section 2.2.

    Parameters
    ----------
    u_left, u_right : array_like, shape (8, 2)
        Image affine coordinates (referred to the images of G0, G1, G2).
    method : {"8x8", "5x5"}
        ``"8x8"``: solve ``A8 z = a`` (Table 2.2) for any 8 points. ``"5x5"``: the three
        basic points must be among the 8; the other five enter (2.2.4).

    Returns
    -------
    Z : ndarray, shape (3, 3)
        Correlation with ``z10 = 1`` (2.2.1). Not rank-2 enforced (the paper's estimate;
        ``det Z`` is ~0 only for exact data).

    Raises
    ------
    ValueError
        Wrong shapes, non-finite input, or a singular system (critical configuration).
    """
    a, b = _pair(u_left, u_right, MIN_POINTS)
    if len(a) != 8:
        raise ValueError(f"exactly 8 points are needed, got {len(a)}; use correlation_from_points")
    if method == "8x8":
        A8, rhs = design_matrix_eight(a, b)
        if np.linalg.cond(A8) > 1e13:
            raise ValueError("the 8 x 8 system is singular: critical point configuration")
        return _z_from_eight(np.linalg.solve(A8, rhs))
    if method == "5x5":
        basic = _basic_point_rows(a, b)
        rest = [i for i in range(8) if i not in basic]
        return correlation_from_five_points(a[rest], b[rest])
    raise ValueError(f"unknown method {method!r}; use '8x8' or '5x5'")


def centroid_and_mean_distance(p: np.ndarray) -> tuple[float, float, float]:
    """``(cx, cy, d)`` of points ``p (N, 2)``: their centroid and mean distance from it (Hartley's figures).

    Column by column (``p[:, 0]``, ``p[:, 1]``): numpy reduces along a length-2 axis row by row, which made
    these three numbers cost 2–3 ms at 20,000 points; on the columns they cost 0.1 ms (pairwise sums, the
    same to rounding).
    """
    n = len(p)
    x, y = p[:, 0], p[:, 1]
    cx, cy = float(x.sum()) / n, float(y.sum()) / n
    dx, dy = x - cx, y - cy
    return cx, cy, float(np.sqrt(dx * dx + dy * dy).sum()) / n


def hartley_normalisation(points) -> np.ndarray:
    """Similarity ``T`` (3, 3) on 1-last vectors: centroid to the origin, mean distance √2.

    Raises ``ValueError`` if all points coincide.
    """
    cx, cy, d = centroid_and_mean_distance(np.asarray(points, dtype=float).reshape(-1, 2))
    if not math.isfinite(d) or d <= 1e-12 * max(1.0, abs(cx), abs(cy)):
        raise ValueError("the points of one image all coincide")
    s = math.sqrt(2.0) / d
    return np.array([[s, 0.0, -s * cx], [0.0, s, -s * cy], [0.0, 0.0, 1.0]])


def _hartley_pair(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, list[tuple[float, float, float]]]:
    """The centred points ``q (2, N, 2)`` of two sets ``(N, 2)`` and ``(s, cx, cy)`` of each (:func:`hartley_normalisation`)."""
    out = _hartley_scales(a, b)
    (_, cx0, cy0), (_, cx1, cy1) = out
    return np.stack((a, b)) - np.array([[[cx0, cy0]], [[cx1, cy1]]]), out  # (2, N, 2)


def _hartley_scales(a: np.ndarray, b: np.ndarray) -> list[tuple[float, float, float]]:
    """``(s, cx, cy)`` of each of two point sets ``(N, 2)`` (:func:`hartley_normalisation`)."""
    out = []
    for p in (a, b):
        cx, cy, d = centroid_and_mean_distance(p)
        if not math.isfinite(d) or d <= 1e-12 * max(1.0, abs(cx), abs(cy)):
            raise ValueError("the points of one image all coincide")
        out.append((math.sqrt(2.0) / d, cx, cy))
    return out


def hartley_normalisations(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hartley_normalisation` of two point sets ``(N, 2)`` of one length (the two images), in one pass."""
    scales = _hartley_scales(a, b)
    return tuple(np.array([[s, 0.0, -s * cx], [0.0, s, -s * cy], [0.0, 0.0, 1.0]]) for s, cx, cy in scales)


def hartley_normalised_points(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of :func:`hartley_normalisations` normalised, ``s (p − c)`` (each ``(N, 2)``): centroid 0, mean
    distance √2."""
    q, ((s0, _, _), (s1, _, _)) = _hartley_pair(a, b)
    return q[0] * s0, q[1] * s1


def _rank_two(M: np.ndarray) -> np.ndarray:
    u, s, vt = np.linalg.svd(M)
    s[2] = 0.0
    return (u * s) @ vt


def _sign_normalised(M: np.ndarray) -> np.ndarray:
    M = M / np.linalg.norm(M)
    k = int(np.argmax(np.abs(M)))
    return M * np.sign(M.flat[k])


def _homogeneous_lsq(xl_h: np.ndarray, xr_h: np.ndarray) -> np.ndarray:
    """Null vector of ``[xl_j xr_k]`` (N, 9) reshaped to 3 × 3, for 1-anywhere vectors."""
    A = (xl_h[:, :, None] * xr_h[:, None, :]).reshape(len(xl_h), 9)
    s, vt = svd_of_tall(A)  # full V for N = 8: the null vector is then not among the N reduced rows
    return _null_vector(s, vt)


def _null_vector(s: np.ndarray, vt: np.ndarray) -> np.ndarray:
    """The design's null vector as 3 × 3 from its SVD; ``ValueError`` for rank < 8."""
    if s[7] <= 1e-12 * s[0]:
        raise ValueError("the design matrix has rank < 8: degenerate or critical point configuration")
    return vt[-1].reshape(3, 3)


@dataclass(frozen=True)
class PixelDesign:
    """The Hartley-normalised design of ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0`` and its SVD, computed once per solve.

    ``normalisation`` ``(T_l, T_r)`` (:func:`hartley_normalisations`); ``scales`` their ``(s_l, s_r)``;
    ``matrix`` ``A (N, 9)`` with ``A[:, 3i + j] = x̂l_i x̂r_j`` (``x̂ = [x̂, ŷ, 1]``); ``s``, ``vt`` its SVD
    (:func:`~apdesk.core.blocks.svd_of_tall`). Read by the linear estimate
    (:func:`fundamental_and_svd_from_design`) and the near-critical test of the same points
    (:func:`apdesk.core.critical.surface_p_value`).
    """

    normalisation: tuple[np.ndarray, np.ndarray]
    scales: tuple[float, float]
    matrix: np.ndarray
    s: np.ndarray
    vt: np.ndarray


def pixel_design(a: np.ndarray, b: np.ndarray) -> PixelDesign:
    """:class:`PixelDesign` of checked pixel correspondences ``a``, ``b`` ``(N, 2)`` (``ValueError`` if the points of
    one image coincide)."""
    normalisation = hartley_normalisations(a, b)
    sl, sr = float(normalisation[0][0, 0]), float(normalisation[1][0, 0])
    n = len(a)
    ones = np.ones((n, 1))
    # as fundamental_and_svd_from_checked_pixels forms them: the same design to the last bit
    xl_h = np.concatenate([a, ones], axis=1) @ normalisation[0].T
    xr_h = np.concatenate([b, ones], axis=1) @ normalisation[1].T
    A = (xl_h[:, :, None] * xr_h[:, None, :]).reshape(n, 9)
    s, vt = svd_of_tall(A)
    return PixelDesign(normalisation, (sl, sr), A, s, vt)


def fundamental_from_pixels(xl, xr) -> np.ndarray:
    """Fundamental matrix ``F`` (3, 3) from ``N ≥ 8`` pixel correspondences.

    Convention ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0`` (the transpose of OpenCV's ``F``).

    Hartley-normalised linear least squares in *pixel* space: each image is translated
    to its centroid and scaled to mean distance √2, the homogeneous system is solved by
    SVD, rank 2 is enforced by zeroing the smallest singular value, the result is
    denormalised (``F = T_lᵀ F̂ T_r``) and scaled to unit Frobenius norm with its
    largest-magnitude element positive.

    Parameters
    ----------
    xl, xr : array_like, shape (N, 2)
        Pixel coordinates in the left and right image, N ≥ 8.

    Raises
    ------
    ValueError
        Fewer than 8 points, non-finite input, coincident points or a design matrix of
        rank < 8.
    """
    a, b = _pair(xl, xr, MIN_POINTS)
    return fundamental_from_checked_pixels(a, b)


def fundamental_from_checked_pixels(a: np.ndarray, b: np.ndarray, normalisation=None) -> np.ndarray:
    """:func:`fundamental_from_pixels` for input already checked: float arrays ``(N, 2)``, N ≥ 8, finite.

    The stereo solve validates its points once and calls this (no second check per click).
    ``normalisation``: ``(T_l, T_r)`` = ``hartley_normalisation`` of ``a`` and ``b``, when the caller has
    them already (they are not recomputed).
    """
    return fundamental_and_svd_from_checked_pixels(a, b, normalisation)[0]


def fundamental_and_svd_from_checked_pixels(a: np.ndarray, b: np.ndarray,
                                            normalisation=None) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """:func:`fundamental_from_checked_pixels` and the SVD of the rank-2 estimate in the normalised coordinates.

    Returns ``(F, (U, sv, Vt))`` with ``F̂ = U diag(sv) Vt`` (``sv[2] = 0``) the Hartley-normalised estimate,
    ``F ∝ T_lᵀ F̂ T_r`` (positive factor; unit norm, largest-magnitude entry positive): the factors the optimal refinement
    (:func:`apdesk.core.optimal.refine_fundamental`, ``start_svd``) starts from without a second decomposition.
    """
    Tl, Tr = normalisation if normalisation is not None else (hartley_normalisation(a), hartley_normalisation(b))
    ones = np.ones((len(a), 1))
    xl_h = np.concatenate([a, ones], axis=1) @ Tl.T
    xr_h = np.concatenate([b, ones], axis=1) @ Tr.T
    return _fundamental_and_svd(_homogeneous_lsq(xl_h, xr_h), Tl, Tr)


def fundamental_and_svd_from_design(design: PixelDesign) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """:func:`fundamental_and_svd_from_checked_pixels` from the solve's :class:`PixelDesign` (no second SVD)."""
    return _fundamental_and_svd(_null_vector(design.s, design.vt), *design.normalisation)


def _fundamental_and_svd(F_hat_lsq: np.ndarray, Tl: np.ndarray, Tr: np.ndarray) -> tuple[np.ndarray, tuple]:
    """Rank 2, denormalised, unit norm, sign: ``(F, (U, sv, Vt))`` of the normalised estimate."""
    u, s, vt = np.linalg.svd(F_hat_lsq)
    s[2] = 0.0
    F_hat = (u * s) @ vt  # rank 2 (_rank_two)
    F = Tl.T @ F_hat @ Tr
    F = F / np.linalg.norm(F)
    sign = np.sign(F.flat[int(np.argmax(np.abs(F)))])  # _sign_normalised, the sign kept for the factors
    return F * sign, (u * sign, s, vt)


def scale_correlation(Z) -> np.ndarray:
    """``Z`` scaled to ``z10 = 1`` (2.2.1), or to unit Frobenius norm if ``|z10|`` is tiny."""
    Z = np.asarray(Z, dtype=float).reshape(3, 3)
    n = float(np.linalg.norm(Z))
    if n == 0.0 or not np.isfinite(n):
        raise ValueError("Z is zero or not finite")
    if abs(Z[1, 0]) > Z10_TINY * n:
        return Z / Z[1, 0]
    return _sign_normalised(Z)


def correlation_from_points(u_left, u_right) -> np.ndarray:
    """``Z`` from ``N ≥ 8`` points in image affine coordinates by normalised least squares.

    All points (basic points included) enter with equal weight; Hartley normalisation in
    the affine coordinates; rank 2 enforced; scaled by :func:`scale_correlation`. For
    exact data this equals :func:`correlation_from_eight_points`.
    """
    a, b = _pair(u_left, u_right, MIN_POINTS)
    Tl, Tr = hartley_normalisation(a), hartley_normalisation(b)
    # affine coordinates in 1-last order, so the same normalisation matrices apply
    Z_last = Tl.T @ _rank_two(_homogeneous_lsq(pixel_to_homogeneous(a) @ Tl.T,
                                               pixel_to_homogeneous(b) @ Tr.T)) @ Tr
    return scale_correlation(S_ONE_LAST.T @ Z_last @ S_ONE_LAST)


def correlation_from_fundamental(F, A_v_left, A_v_right) -> np.ndarray:
    """``Z`` in image affine coordinates from the pixel ``F``: ``Z ∝ A'_vᵀ Sᵀ F S A''_v``.

    ``S`` reorders the 1-last pixel vector to the paper's 1-first ``v = (1, x, y)``, and
    ``v = A_v u`` (1.4.1); cf. ``v'ᵀ C̄ v'' = 0`` (ERRATA E17). Scaled to ``z10 = 1``
    unless ``|z10|`` is tiny (then unit Frobenius norm).
    """
    F = np.asarray(F, dtype=float).reshape(3, 3)
    Al = np.asarray(A_v_left, dtype=float).reshape(3, 3)
    Ar = np.asarray(A_v_right, dtype=float).reshape(3, 3)
    Z = Al[_ONE_LAST_ROWS].T @ F @ Ar[_ONE_LAST_ROWS]  # S A_v: the rows of A_v in 1-last order
    zv = Z.ravel()
    n = math.sqrt(float(zv @ zv))
    if n == 0.0 or not math.isfinite(n):
        raise ValueError("Z is zero or not finite")
    z10 = float(Z[1, 0])
    if abs(z10) > Z10_TINY * n:  # scale_correlation, without its second round of checks
        return Z / z10
    return _sign_normalised(Z)


#: ``S M`` for ``S`` = :data:`~apdesk.core.conventions.ONE_LAST_FROM_ONE_FIRST`: the rows of ``M`` taken in this order.
_ONE_LAST_ROWS = np.array([1, 2, 0])


def _rows(M) -> list:
    """The rows of a 3 × 3 matrix (array or nested sequence) as lists of plain floats."""
    if isinstance(M, np.ndarray):
        return M.astype(float, copy=False).reshape(3, 3).tolist()
    return [[float(x) for x in row] for row in M]


def affine_correlation_rows(F, A_v_left, A_v_right) -> list[list[float]]:
    """``A'_vᵀ Sᵀ F S A''_v`` (2.1.4), unscaled, as three rows of plain floats (``Z`` up to its scale).

    ``F`` (3, 3) pixel correlation, ``A_v_left``, ``A_v_right`` (3, 3) of (1.4.1); arrays or nested sequences.
    ``Sᵀ F S`` is ``F`` with the homogeneous 1 moved first.
    """
    F, Al, Ar = _rows(F), _rows(A_v_left), _rows(A_v_right)
    order = (2, 0, 1)
    F1 = [[F[i][j] for j in order] for i in order]
    FA = [[F1[i][0] * Ar[0][k] + F1[i][1] * Ar[1][k] + F1[i][2] * Ar[2][k] for k in range(3)] for i in range(3)]
    return [[Al[0][i] * FA[0][k] + Al[1][i] * FA[1][k] + Al[2][i] * FA[2][k] for k in range(3)] for i in range(3)]


def fundamental_from_correlation(Z, A_v_left, A_v_right) -> np.ndarray:
    """Pixel ``F`` (unit Frobenius norm) from ``Z``: the inverse of :func:`correlation_from_fundamental`."""
    Z = np.asarray(Z, dtype=float).reshape(3, 3)
    Al_inv = np.linalg.inv(np.asarray(A_v_left, dtype=float).reshape(3, 3))
    Ar_inv = np.linalg.inv(np.asarray(A_v_right, dtype=float).reshape(3, 3))
    return _sign_normalised(S_ONE_LAST @ Al_inv.T @ Z @ Ar_inv @ S_ONE_LAST.T)


def _line_distance(lines: np.ndarray, pts_h: np.ndarray) -> np.ndarray:
    """Distances of points ``pts_h`` (..., 3) from lines ``lines`` (..., 3), both 1-last; shape ``(...)``."""
    num = np.abs((lines * pts_h).sum(axis=-1))
    den = np.hypot(lines[..., 0], lines[..., 1])
    if den.size and den.min() > 1e-15 * float(np.abs(lines).max()) * 2.0:
        return num / den  # every line is proper (|line| <= √3 max|l_k| < 2 max|l_k|): the usual case
    scale = np.linalg.norm(lines, axis=-1)
    out = np.zeros(den.shape)
    ok = den > 1e-15 * np.maximum(scale, 1e-300)
    out[ok] = num[ok] / den[ok]
    # a vanishing line vector: the point is the epipole itself — distance 0.
    # a line at infinity with the point finite: report an honest, finite "very far".
    far = ~ok & (num > 1e-15 * np.maximum(scale, 1e-300))
    out[far] = np.finfo(float).max
    return out


def epipolar_distances(F, xl, xr) -> tuple[np.ndarray, np.ndarray]:
    """Point-to-epipolar-line distances in pixels in both images.

    Parameters
    ----------
    F : array_like, shape (3, 3)
        ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``.
    xl, xr : array_like, shape (N, 2)
        Pixel coordinates.

    Returns
    -------
    d_left : ndarray, shape (N,)
        Distance of each left point from the epipolar line ``F x̃r`` of its partner.
    d_right : ndarray, shape (N,)
        Distance of each right point from the line ``Fᵀ x̃l``.

    Notes
    -----
    A point that coincides with the epipole has no epipolar line; its distance is 0.
    """
    a, b = _pair(xl, xr, 1)
    return epipolar_distances_checked(np.asarray(F, dtype=float).reshape(3, 3), a, b)


def epipolar_distances_checked(F: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`epipolar_distances` for checked input (``F`` (3, 3), finite float arrays ``(N, 2)``)."""
    ones = np.ones((len(a), 1))
    xl_h, xr_h = np.concatenate([a, ones], axis=1), np.concatenate([b, ones], axis=1)
    return _line_distance(xr_h @ F.T, xl_h), _line_distance(xl_h @ F, xr_h)


def epipolar_distances_of_correlations(Fs, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`epipolar_distances_checked` under several correlations at once: ``d (2, k, N)``.

    ``d[0, j]``, ``d[1, j]``: the left and right distances of the points ``a``, ``b`` (checked, ``(N, 2)``) under
    ``Fs[j]`` (each (3, 3)); one pass over the points for all of them (the solve's optimal and linear ``F``).
    """
    F = np.stack(Fs)  # (k, 3, 3)
    ones = np.ones((len(a), 1))
    points = np.stack((np.concatenate([a, ones], axis=1), np.concatenate([b, ones], axis=1)))  # (2, N, 3)
    lines = np.stack((points[1] @ F.transpose(0, 2, 1), points[0] @ F))  # F xr (left lines), Fᵀ xl (right lines)
    return _line_distance(lines, points[:, None])  # each line with the point of its own image


def basic_points_on_correlation(F: np.ndarray, left_xy: np.ndarray, right_xy: np.ndarray,
                                iterations: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The nearest point pairs satisfying ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0`` exactly (iterated Sampson correction).

    Used before the normal-case transformation: ``T`` (3.1.2) keeps G0, G1, G2 fixed and maps G3 to its
    normal-case image, which is exact only for basic points that satisfy the correlation, while the
    least-squares ``F`` leaves them residuals (sub-pixel). Each step moves a pair along the gradient of the
    algebraic residual by its first-order (Sampson) amount.

    Parameters
    ----------
    F : array_like (3, 3)
        Pixel correlation (convention of :mod:`apdesk.core.conventions`).
    left_xy, right_xy : array_like (N, 2)
        Measured pixel pairs.

    Returns
    -------
    (N, 2), (N, 2)
        Corrected pairs; each moves by about its epipolar residual, split between the two images.
    """
    xl = np.asarray(left_xy, float).reshape(-1, 2).copy()
    xr = np.asarray(right_xy, float).reshape(-1, 2).copy()
    (f00, f01, f02), (f10, f11, f12), (f20, f21, f22) = np.asarray(F, float).reshape(3, 3).tolist()
    for i in range(len(xl)):  # a few pairs (the basic points): plain floats, each pair until it stops moving
        a, b = float(xl[i, 0]), float(xl[i, 1])
        c, d = float(xr[i, 0]), float(xr[i, 1])
        for _ in range(iterations):
            r0, r1, r2 = f00 * c + f01 * d + f02, f10 * c + f11 * d + f12, f20 * c + f21 * d + f22  # F xr
            l0, l1 = f00 * a + f10 * b + f20, f01 * a + f11 * b + f21  # Fᵀ xl
            nrm = r0 * r0 + r1 * r1 + l0 * l0 + l1 * l1
            if not nrm > 0:
                break
            k = (a * r0 + b * r1 + r2) / nrm
            a, b, c, d = a - k * r0, b - k * r1, c - k * l0, d - k * l1
            if abs(k) * math.sqrt(nrm) <= _CONVERGED_PX:  # moved by at most this: on the correlation to rounding
                break
        xl[i], xr[i] = (a, b), (c, d)
    return xl, xr


#: :func:`basic_points_on_correlation` stops moving a pair once a step is at most this (pixels).
_CONVERGED_PX = 1e-12
