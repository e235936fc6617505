"""Plane geometry of the exports, numpy only: the frame of a normal-case pair (section 3.4) and of a plane
rectification (section 1.6).

For each image the pixel homography of the export is the composition (1-first vectors inside, pixels 1-last
outside)::

    H = P⁻¹ · M · T · A_v⁻¹ · P

* ``P`` reorders a pixel ``(x, y, 1)`` into the paper's ``(1, x, y)`` (:func:`apdesk.core.conventions.one_first`);
* ``A_v`` is the pixel ↔ basic-point affine transform of the image (Eq. 1.4.1, ``(1, x, y) = A_v (1, u1, u2)``);
* ``T`` is the projective normal-case transformation of section 3 (3.1.1, 3.1.2);
* ``M`` maps the affine normal-case coordinates ``(1, u_N1, u_N2)`` to the output pixel ``(1, col, row)``.

The row of the output is the common epipolar coordinate ``x1 = u_N1 + z_N u_N2`` of Eq. (3.4.1) (3.2.3: the
same for homologous points), scaled and shifted identically for both images, so homologous points share their
row. The paper leaves the rest of the output frame free (3.4, ERRATA E35, reading-guide item 9);
:func:`normal_case_frame` chooses it:

1. *Common projective correction* (optional, on by default): the normal-case plane may still turn about an
   axis parallel to the base — a common projectivity that keeps rows as rows (E32: both normal cases of the
   paper differ by exactly such a map), :func:`correction_matrix`. Its one parameter θ is chosen to minimise
   Loop & Zhang's projective distortion (:func:`projective_distortion`, the variance of the homogeneous
   weights over both images). This keeps the paper's T where it is well behaved and repairs it where its
   vanishing line runs near an image (the paper's T fixes the vanishing line parallel to G'0G'1, which can
   cross the image for a finite epipole).
2. *Row scale*: output pixel ≈ input pixel at the image centres (geometric mean of the two local scales,
   :func:`local_row_gradient`), the sign chosen so that "down" stays down.
3. *Columns* (per image, a horizontal shear and scale that keep rows invariant): Loop & Zhang's shearing
   transform (:func:`shear_columns`) — the warped image's midlines perpendicular and in the input's aspect
   ratio; orientation kept (never mirrored).
4. *Offsets*: the median horizontal parallax of the measured points is zero; the canvas is the bounding box of
   both warped images (or of their common overlap), without margin.

Nothing here depends on the epipoles being finite: the normal-case coordinates are used directly, so
near-vertical aerial pairs (epipoles at or near infinity) need no tolerance on the epipole.

The frame is verified as it is built: the homographies must not fold or nearly fold the images (homogeneous
weights of one sign and bounded ratio over each image, :data:`MAX_WEIGHT_RATIO`), the canvas must stay bounded
(:data:`MAX_CANVAS_FACTOR`), and :func:`parallax_figures` gives the residual vertical parallax of the measured
points. A failing frame tests false with ``error_code`` / ``error_message``.

Pixels follow :mod:`apdesk.core.conventions` (x right, y down, integers at pixel centres; the pixel area of a
``W x H`` image is ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``).

Plane rectification (1.6): :func:`plane_projectivity_from_control` fixes ``M*`` of (1.6.5) from control points,
:func:`output_extent` bounds what the photograph covers of the plane, :func:`north_up_grid` lays the output
pixels on it (the resampling and the world file are :mod:`apdesk.export.rectify`).

References
----------
C. Loop, Z. Zhang, "Computing rectifying homographies for stereo vision", CVPR 1999 (projective and shearing
criteria).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from apdesk.core.conventions import ONE_LAST_FROM_ONE_FIRST, one_first
from apdesk.core.projectivity import (Projectivity, apply_projectivity, projectivity_from_minimal_points,
                                      projectivity_least_squares, weights)

#: ``P`` with ``P (x, y, 1)ᵀ = (1, x, y)ᵀ``: the transpose of the conventions' ``S``.
ONE_FIRST = ONE_LAST_FROM_ONE_FIRST.T

#: Largest accepted ratio of homogeneous weights over one image (local scale change across the image).
MAX_WEIGHT_RATIO = 8.0
#: Largest accepted canvas, as a multiple of the larger input side (each direction).
MAX_CANVAS_FACTOR = 4.0
#: Candidates of θ in the coarse search of the projective correction (over [-π/2, π/2)).
CORRECTION_STEPS = 720
#: Golden-section steps refining θ inside ±1 coarse step: the bracket shrinks to 2·(π/720)·0.618^24 ≈ 1e-7 rad.
GOLDEN_STEPS = 24

Size = tuple[int, int]


class FrameError(Exception):
    """The frame cannot be built or fails a check; ``code`` names the class of failure."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code, self.message = code, message


def sorted_quantile(values: np.ndarray, q: float) -> float:
    """The ``q``-quantile (0..1, linear between order statistics, as ``np.quantile``) of a non-empty 1-D array.

    By sorting: ``np.median`` / ``np.percentile`` import ``numpy.ma`` on first use (tens of ms of an export's
    start-up for three medians).
    """
    v = np.sort(np.asarray(values, float).ravel())
    pos = q * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return float(v[lo] + (pos - lo) * (v[hi] - v[lo]))


# ---------------------------------------------------------------------------------------------------------
# homographies


def apply_homography(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixel points ``(N, 2)`` mapped by a pixel homography ``H`` (1-last): ``q ∝ H (x, y, 1)ᵀ``."""
    pts = np.asarray(xy, float).reshape(-1, 2)
    q = np.column_stack([pts, np.ones(len(pts))]) @ np.asarray(H, float).T
    return q[:, :2] / q[:, 2:3]


def normalized_homography(H: np.ndarray) -> np.ndarray:
    """``H`` scaled to ``H[2, 2] = 1`` (or to unit Frobenius norm when ``H[2, 2]`` is tiny)."""
    H = np.asarray(H, float)
    n = float(np.linalg.norm(H))
    if abs(H[2, 2]) > 1e-9 * n:
        return H / H[2, 2]
    return H / n


# ---------------------------------------------------------------------------------------------------------
# sample points of an image (1-last, pixel-centre convention)


def pixel_box_corners(size: Size) -> np.ndarray:
    """Corners of the pixel area ``[-0.5, W-0.5] x [-0.5, H-0.5]`` (1-last, (4, 3))."""
    w, h = size
    return np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1], [-0.5, h - 0.5, 1]], float)


def sample_grid(size: Size, n: int = 9) -> np.ndarray:
    """A regular ``n x n`` grid over the pixel area, border included (1-last, (n², 3))."""
    w, h = size
    xs, ys = np.meshgrid(np.linspace(-0.5, w - 0.5, n), np.linspace(-0.5, h - 0.5, n))
    return np.column_stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])


def image_centre(size: Size) -> np.ndarray:
    """The centre ``((W-1)/2, (H-1)/2, 1)`` of the pixel area (1-last)."""
    w, h = size
    return np.array([(w - 1) / 2.0, (h - 1) / 2.0, 1.0])


def midpoints(size: Size) -> np.ndarray:
    """Top, right, bottom, left midpoints of the pixel area's sides (1-last, (4, 3))."""
    w, h = size
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    return np.array([[cx, -0.5, 1], [w - 0.5, cy, 1], [cx, h - 0.5, 1], [-0.5, cy, 1]], float)


# ---------------------------------------------------------------------------------------------------------
# 1. the common projective correction (rotation of the normal-case plane about the base)


def normalised_weights(G: np.ndarray, size: Size, pts: np.ndarray) -> np.ndarray:
    """Homogeneous weights ``w = G[0] · p`` of pixels ``pts`` (1-last) relative to the image centre's.

    ``G`` maps 1-last pixels to 1-first vectors ``(w, w x1, w x2)``; ``w / w_c`` is the local scale change of
    the projective map relative to the centre (1 everywhere for an affine map). NaN when ``w_c = 0``.
    """
    w = pts @ G[0]
    wc = float(image_centre(size) @ G[0])
    return w / wc if wc != 0.0 else np.full(len(pts), np.nan)


def projective_distortion(Gs: Sequence[np.ndarray], sizes: Sequence[Size]) -> float:
    """Loop & Zhang's projective criterion ``Σ_images mean((w - w_c) / w_c)²``; ``inf`` if an image (nearly) folds.

    An image counts as folding when a normalised weight drops to ``1 / MAX_WEIGHT_RATIO`` or below.
    """
    total = 0.0
    for G, size in zip(Gs, sizes):
        wn = normalised_weights(G, size, sample_grid(size))
        if not np.all(np.isfinite(wn)) or np.min(wn) <= 1.0 / MAX_WEIGHT_RATIO:
            return math.inf
        total += float(np.mean((wn - 1.0) ** 2))
    return total


def correction_matrix(theta: float, x1_centre: float, x1_spread: float) -> np.ndarray:
    """Common projectivity ``C(θ)`` of the normal-case plane that keeps rows (``x1 = const``) as rows.

    Acting on ``(w, w x1, w x2)`` it replaces the weight by ``cos θ · w + sin θ · (w x1 - x1c w) / spread``
    and keeps the other two components; ``θ = 0`` is the identity. ``x1 = (w x1) / w`` changes by the same map
    in both images, so homologous rows stay equal (the epipolar lines 3.2.3 stay common).
    """
    c, s = math.cos(theta), math.sin(theta)
    C = np.eye(3)
    C[0] = [c - s * x1_centre / x1_spread, s / x1_spread, 0.0]
    return C


def choose_projective_correction(Gs: Sequence[np.ndarray], sizes: Sequence[Size]) -> tuple[np.ndarray, float]:
    """The correction ``C(θ)`` (3x3) minimising :func:`projective_distortion` of ``C G`` over both images, and θ.

    A coarse search over ``CORRECTION_STEPS`` values of θ in ``[-π/2, π/2)``, then a golden-section refinement
    around the best one, all on the same sample grids (:func:`_distortion_of_corrections`). The identity
    (θ = 0) when it is as good, or when every θ folds an image.
    """
    x1 = []
    for G, size in zip(Gs, sizes):
        q = sample_grid(size, 5) @ G.T
        x1.append(q[:, 1] / q[:, 0])
    x1 = np.concatenate(x1)
    finite = x1[np.isfinite(x1)]
    x1c = sorted_quantile(finite, 0.5) if finite.size else 0.0
    # robust spread: samples near a vanishing line that crosses an image have huge |x1|; a range dominated by
    # them squeezes the feasible θ window below the grid step (a fold that a correction would have repaired)
    spread = sorted_quantile(finite, 0.75) - sorted_quantile(finite, 0.25) if finite.size else 1.0
    if not (spread > 0 and math.isfinite(spread)):
        spread = float(np.ptp(finite)) if finite.size else 1.0
    if not (spread > 0 and math.isfinite(spread)):
        spread = 1.0
    samples = [(sample_grid(size), image_centre(size)) for size in sizes]

    def cost(theta: float) -> float:
        return float(_distortion_of_corrections(np.array([theta]), x1c, spread, Gs, samples)[0])

    thetas = np.linspace(-math.pi / 2, math.pi / 2, CORRECTION_STEPS + 1)[:-1]
    costs = _distortion_of_corrections(thetas, x1c, spread, Gs, samples)
    if not np.any(np.isfinite(costs)):
        return np.eye(3), 0.0
    k = int(np.argmin(costs))
    step = math.pi / CORRECTION_STEPS
    lo, hi = thetas[k] - step, thetas[k] + step
    golden = (math.sqrt(5) - 1) / 2
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    fa, fb = cost(a), cost(b)
    for _ in range(GOLDEN_STEPS):
        if fa <= fb:
            hi, b, fb = b, a, fa
            a = hi - golden * (hi - lo)
            fa = cost(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + golden * (hi - lo)
            fb = cost(b)
    theta = (lo + hi) / 2
    if cost(0.0) <= cost(theta) * (1 + 1e-9):
        theta = 0.0
    return correction_matrix(theta, x1c, spread), theta


def _distortion_of_corrections(thetas: np.ndarray, x1c: float, spread: float, Gs: Sequence[np.ndarray],
                               samples: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """:func:`projective_distortion` of ``C(θ) G`` for every θ at once (the weights are linear in cos θ, sin θ).

    ``samples`` holds per image the grid (:func:`sample_grid`) and the centre (:func:`image_centre`).
    """
    c, s = np.cos(thetas)[:, None], np.sin(thetas)[:, None]
    total = np.zeros(len(thetas))
    for G, (pts, centre) in zip(Gs, samples):
        w, wx1 = pts @ G[0], pts @ G[1]
        wc, wx1c = float(centre @ G[0]), float(centre @ G[1])
        lifted = (wx1 - x1c * w) / spread
        lifted_c = (wx1c - x1c * wc) / spread
        weight = c * w[None, :] + s * lifted[None, :]
        weight_c = c[:, 0] * wc + s[:, 0] * lifted_c
        with np.errstate(divide="ignore", invalid="ignore"):
            wn = weight / weight_c[:, None]
        finite = np.isfinite(wn)
        bad = ~np.all(finite, axis=1) | (np.min(np.where(finite, wn, -np.inf), axis=1) <= 1.0 / MAX_WEIGHT_RATIO)
        image_cost = np.mean((np.where(finite, wn, 0.0) - 1.0) ** 2, axis=1)
        total = total + np.where(bad, np.inf, image_cost)
    return total


# ---------------------------------------------------------------------------------------------------------
# 2., 3. row scale and column shear


def project_pixels(G: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply ``G`` (1-last pixel → 1-first) and dehomogenise: ``(N, 2)`` = ``(x1, x2)``."""
    q = pts @ G.T
    return q[:, 1:] / q[:, 0:1]


def local_row_gradient(G: np.ndarray, size: Size) -> np.ndarray:
    """Gradient ``(∂x1/∂x, ∂x1/∂y)`` of the row coordinate ``x1 = G[1]·p / G[0]·p`` at the image centre."""
    c = image_centre(size)
    w, n1 = float(c @ G[0]), float(c @ G[1])
    return np.array([(G[1, j] * w - n1 * G[0, j]) / w**2 for j in range(2)])


def shear_columns(G: np.ndarray, size: Size, row_scale: float) -> tuple[float, float]:
    """Loop & Zhang's shearing transform: ``col = a·u + b·v`` with the midlines perpendicular, aspect ``W/H``.

    ``u``, ``v`` are the pre-shear column (``x2``) and the scaled row coordinate (``row_scale · x1``) of the
    warped side midpoints; ``(a, b)`` solve ``(X, x_v) ⟂ (Y, y_v)`` with ``|.|/|.| = W/H`` and positive
    orientation (``X = (W/H) y_v``, ``Y = -(H/W) x_v``). Raises :class:`FrameError` when the warped image
    collapses to a line.
    """
    w, h = size
    q = project_pixels(G, midpoints(size))
    uv = np.column_stack([q[:, 1], row_scale * q[:, 0]])
    x = uv[1] - uv[3]  # left → right midline
    y = uv[2] - uv[0]  # top → bottom midline
    X, Y = (w / h) * y[1], -(h / w) * x[1]
    Msys = np.array([[x[0], x[1]], [y[0], y[1]]])
    det = float(np.linalg.det(Msys))
    if abs(det) <= 1e-12 * max(float(np.abs(Msys).max()) ** 2, 1e-300):
        raise FrameError("degenerate_frame", "the warped image collapses to a line (homography near singular)")
    a, b = np.linalg.solve(Msys, [X, Y])
    return float(a), float(b)


# ---------------------------------------------------------------------------------------------------------
# figures of a frame


def distortion_figures(H: np.ndarray, size: Size) -> dict[str, float]:
    """Shape figures of the warp ``H`` of one image.

    ``orthogonality_deg``: angle between the warped midlines (90 = no shear); ``aspect_ratio``: their length
    ratio relative to the input's ``W/H``; ``weight_ratio``: max/min of the homogeneous weights over the image
    (1 = affine).
    """
    q = apply_homography(H, midpoints(size)[:, :2])
    x, y = q[1] - q[3], q[2] - q[0]
    cosang = float(np.dot(x, y) / (np.linalg.norm(x) * np.linalg.norm(y)))
    w, h = size
    wn = normalised_weights(ONE_FIRST @ H, size, sample_grid(size))
    return {
        "orthogonality_deg": math.degrees(math.acos(max(-1.0, min(1.0, cosang)))),
        "aspect_ratio": float(np.linalg.norm(x) / np.linalg.norm(y)) / (w / h),
        "weight_ratio": float(np.max(wn) / np.min(wn)),
    }


def parallax_figures(H_left: np.ndarray, H_right: np.ndarray, left_xy: np.ndarray,
                     right_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, float], dict[str, float]]:
    """Homologous points in output pixels and their parallaxes.

    Returns ``(left_out (N, 2), right_out (N, 2), vertical, horizontal)`` with ``vertical = {"rms", "max"}`` of
    the row differences (0 for a perfect normal case) and ``horizontal = {"median", "min", "max"}`` of the
    column differences (left minus right).
    """
    pl, pr = apply_homography(H_left, left_xy), apply_homography(H_right, right_xy)
    dv, dh = pl[:, 1] - pr[:, 1], pl[:, 0] - pr[:, 0]
    vertical = {"rms": float(np.sqrt(np.mean(dv**2))), "max": float(np.max(np.abs(dv)))}
    horizontal = {"median": sorted_quantile(dh, 0.5), "min": float(dh.min()), "max": float(dh.max())}
    return pl, pr, vertical, horizontal


# ---------------------------------------------------------------------------------------------------------
# the frame


@dataclass
class NormalCaseFrame:
    """The output frame of a normal-case pair; tests false on failure.

    Attributes
    ----------
    H_left, H_right : ndarray (3, 3) or None
        Input pixel ``(x, y, 1)`` → output pixel (1-last, ``H[2, 2] = 1``).
    output_size : (int, int)
        ``(width, height)`` of both output images.
    M_left, M_right : ndarray (3, 3) or None
        ``(1, col, row) ∝ M (1, u_N1, u_N2)`` (1-first), so that ``H = P⁻¹ M T A_v⁻¹ P``.
    projective_correction : float
        θ [rad] of the common correction (0 = the paper's normal-case plane).
    error_code, error_message : str or None
        ``"bad_input"``, ``"folded"``, ``"too_distorted"`` or ``"degenerate_frame"`` and why.
    """

    H_left: np.ndarray | None = None
    H_right: np.ndarray | None = None
    output_size: Size = (0, 0)
    M_left: np.ndarray | None = None
    M_right: np.ndarray | None = None
    projective_correction: float = 0.0
    error_code: str | None = None
    error_message: str | None = None
    extra: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.error_code is None


def normal_case_frame(T_left: np.ndarray, T_right: np.ndarray, z_N: float, A_v_left: np.ndarray,
                      A_v_right: np.ndarray, left_size: Size, right_size: Size, left_xy: np.ndarray,
                      right_xy: np.ndarray, *, frame: str = "full",
                      projective_correction: bool = True) -> NormalCaseFrame:
    """The output homographies of a normal case (steps 1–4 of the module notes), checked for folding.

    Parameters
    ----------
    T_left, T_right : array_like (3, 3)
        ``τ u_N = T u`` (3.1.1) of each image (1-first).
    z_N : float
        The parameter of ``Z_N`` (3.2.1); rows are ``x1 = u_N1 + z_N u_N2`` (3.4.1).
    A_v_left, A_v_right : array_like (3, 3)
        ``(1, x, y) = A_v (1, u1, u2)`` (1.4.1).
    left_size, right_size : (int, int)
        ``(width, height)`` of the input images [px].
    left_xy, right_xy : array_like (N, 2)
        Measured homologous pixels (for the zero-median horizontal parallax), N ≥ 1.
    frame : {"full", "overlap"}
        Canvas: bounding box of both warped images, or their common part.
    projective_correction : bool
        Step 1 (:func:`choose_projective_correction`); False keeps the paper's plane.

    Returns
    -------
    NormalCaseFrame
        Tests false (``error_code``) when the normal case folds or over-distorts an image, the frame
        degenerates or the canvas exceeds ``MAX_CANVAS_FACTOR`` times the input.
    """
    result = NormalCaseFrame()
    try:
        T = [np.asarray(T_left, float), np.asarray(T_right, float)]
        A_v = [np.asarray(A_v_left, float), np.asarray(A_v_right, float)]
        sizes = [tuple(int(v) for v in left_size), tuple(int(v) for v in right_size)]
        xy = [np.asarray(left_xy, float).reshape(-1, 2), np.asarray(right_xy, float).reshape(-1, 2)]
        z_N = float(z_N)
        if not all(np.all(np.isfinite(m)) for m in T + A_v + xy) or not math.isfinite(z_N):
            raise FrameError("bad_input", "the normal case contains non-finite numbers")
        if len(xy[0]) != len(xy[1]) or len(xy[0]) == 0:
            raise FrameError("bad_input", "the measured points of the two images do not match up")
        if frame not in ("full", "overlap"):
            raise FrameError("bad_input", f"frame must be 'full' or 'overlap', got {frame!r}")
        if min(min(s) for s in sizes) < 2:
            raise FrameError("bad_input", f"image sizes {sizes} are too small")

        # (1, x1, x2) = B (1, u_N1, u_N2): rows x1 of 3.4.1, a provisional column x2 = u_N2 (always regular)
        B = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, z_N], [0.0, 0.0, 1.0]])
        G = [B @ T[i] @ np.linalg.inv(A_v[i]) @ ONE_FIRST for i in range(2)]
        for i in range(2):  # make the weights positive at the image centres (sign of a homogeneous matrix is free)
            if float(image_centre(sizes[i]) @ G[i][0]) < 0:
                G[i] = -G[i]
        C = np.eye(3)
        if projective_correction:
            C, result.projective_correction = choose_projective_correction(G, sizes)
        G = [C @ g for g in G]
        for i, side in enumerate(("left", "right")):
            wn = normalised_weights(G[i], sizes[i], sample_grid(sizes[i], 17))
            if not np.all(np.isfinite(wn)) or np.min(wn) <= 0:
                raise FrameError("folded", f"the normal-case transformation folds the {side} image "
                                           "(its vanishing line crosses the image)")
            if np.max(wn) / np.min(wn) > MAX_WEIGHT_RATIO:
                raise FrameError("too_distorted", f"the normal-case transformation distorts the {side} image "
                                                  f"too much (local scale varies by {np.max(wn) / np.min(wn):.1f}x)")

        # 2. common row scale: output pixel ≈ input pixel at the centres; sign keeps "down" down
        grads = [local_row_gradient(G[i], sizes[i]) for i in range(2)]
        norms = [float(np.linalg.norm(g)) for g in grads]
        if min(norms) <= 0 or not all(math.isfinite(n) for n in norms):
            raise FrameError("degenerate_frame", "the epipolar coordinate is constant over an image")
        s = 1.0 / math.sqrt(norms[0] * norms[1])
        g0 = grads[0] / norms[0]
        if g0[1] < -1e-6 or (abs(g0[1]) <= 1e-6 and g0[0] < 0):
            s = -s

        # 3. per-image shear and scale of the columns (Loop & Zhang), orientation kept
        M_frame = []
        for i in range(2):
            a, b = shear_columns(G[i], sizes[i], s)
            # (1, col, row) = F (1, x1, x2): col = a·x2 + b·s·x1, row = s·x1
            M_frame.append(np.array([[1.0, 0.0, 0.0], [0.0, b * s, a], [0.0, s, 0.0]]))
        H = [ONE_FIRST.T @ M_frame[i] @ G[i] for i in range(2)]

        # 4. offsets: zero median horizontal parallax, then the canvas
        pl, pr = apply_homography(H[0], xy[0]), apply_homography(H[1], xy[1])
        shift_right = sorted_quantile(pl[:, 0] - pr[:, 0], 0.5)
        H[1] = np.array([[1, 0, shift_right], [0, 1, 0], [0, 0, 1.0]]) @ H[1]
        boxes = []
        for i in range(2):
            c = apply_homography(H[i], pixel_box_corners(sizes[i])[:, :2])
            boxes.append((c[:, 0].min(), c[:, 1].min(), c[:, 0].max(), c[:, 1].max()))
        boxes = np.array(boxes)
        if frame == "full":
            lo, hi = boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)
        else:
            lo, hi = boxes[:, :2].max(axis=0), boxes[:, 2:].min(axis=0)
            if np.any(hi <= lo):
                raise FrameError("degenerate_frame", "the two warped images do not overlap")
        width, height = int(math.ceil(hi[0] - lo[0] - 1e-6)), int(math.ceil(hi[1] - lo[1] - 1e-6))
        limit = MAX_CANVAS_FACTOR * max(max(sz) for sz in sizes)
        if width > limit or height > limit:
            raise FrameError("too_distorted", f"the output canvas would be {width} x {height} px, more than "
                                              f"{MAX_CANVAS_FACTOR:g}x the input; the normal case is too oblique")
        offset = np.array([[1, 0, -0.5 - lo[0]], [0, 1, -0.5 - lo[1]], [0, 0, 1.0]])
        H = [normalized_homography(offset @ h) for h in H]
        result.H_left, result.H_right = H
        result.output_size = (max(width, 1), max(height, 1))
        # M: (1, col, row) ∝ M (1, u_N1, u_N2), so that H = P⁻¹ M T A_v⁻¹ P
        Ms = []
        for i in range(2):
            M = one_first(H[i]) @ A_v[i] @ np.linalg.inv(T[i])
            Ms.append(M / M[0, 0] if abs(M[0, 0]) > 1e-12 * np.linalg.norm(M) else M)
        result.M_left, result.M_right = Ms
        for i, side in enumerate(("left", "right")):
            if abs(np.linalg.det(H[i][:2, :2])) <= 0 or np.linalg.cond(H[i]) > 1e12:
                raise FrameError("degenerate_frame", f"the {side} homography is near singular")
    except FrameError as exc:
        result.error_code, result.error_message = exc.code, exc.message
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError) as exc:
        result.error_code, result.error_message = "degenerate_frame", f"the normal case cannot be computed: {exc}"
    return result


# ---------------------------------------------------------------------------------------------------------
# plane rectification of one photograph (section 1.6)


def plane_projectivity_from_control(pixel_xy: np.ndarray, object_xy: np.ndarray) -> Projectivity:
    """Image (pixels) -> plane projectivity ``mu (1, X, Y) = M_star (1, x, y)`` (1.6.5).

    Exactly 4 points: the paper's construction (basic points = the first three, the fourth fixes mu); more:
    normalised least squares. Tests False with the reason (``bad_input``, ``too_few_points``, ...).
    """
    px = np.asarray(pixel_xy, float).reshape(-1, 2)
    ob = np.asarray(object_xy, float).reshape(-1, 2)
    if len(px) != len(ob):
        return Projectivity.failed("bad_input", f"{len(px)} image points but {len(ob)} object points")
    if len(px) < 4:
        return Projectivity.failed("too_few_points",
                                   f"a plane rectification needs at least 4 control points, got {len(px)}")
    if len(px) == 4:
        return projectivity_from_minimal_points(px, ob)
    return projectivity_least_squares(px, ob)


def photo_corners(width: int, height: int) -> np.ndarray:
    """Corners ``(4, 2)`` of the pixel area ``[-0.5, W-0.5] x [-0.5, H-0.5]`` of a photograph."""
    return np.array([[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]])


def output_extent(M_star: np.ndarray, width: int, height: int,
                  object_xy: np.ndarray) -> tuple[float, float, float, float]:
    """``(xmin, ymin, xmax, ymax)`` on the plane covered by the photograph (through ``M*`` of 1.6.5).

    Limited to the control points' extent enlarged by its own size on every side, so that an oblique view
    towards the horizon does not ask for an endless output; when the horizon is inside the photograph (the
    corners' weights straddle 0, 1.6.4) that limit is the extent.
    """
    lo, hi = object_xy.min(axis=0), object_xy.max(axis=0)
    pad = np.maximum(hi - lo, 1e-9 * (1.0 + np.abs(hi)))
    lo, hi = lo - pad, hi + pad
    corners = photo_corners(width, height)
    w = weights(M_star, corners)
    if np.all(w > 0) or np.all(w < 0):
        pts = apply_projectivity(M_star, corners)
        lo = np.maximum(lo, pts.min(axis=0))
        hi = np.minimum(hi, pts.max(axis=0))
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def north_up_grid(extent: tuple[float, float, float, float], gsd: float) -> tuple[int, int, tuple[float, float],
                                                                                   np.ndarray]:
    """The output grid of a rectification: ``(cols, rows, upper_left, G)``.

    ``upper_left`` is the object ``(X, Y)`` of the centre of the upper-left output pixel; ``G`` maps an output
    pixel to the plane, ``(1, X, Y) = G (1, c, r)`` (1-first; X east, Y north, rows down).
    """
    xmin, ymin, xmax, ymax = extent
    cols = int(np.floor((xmax - xmin) / gsd)) + 1
    rows = int(np.floor((ymax - ymin) / gsd)) + 1
    upper_left = (xmin + 0.5 * gsd, ymax - 0.5 * gsd)
    G = np.array([[1.0, 0.0, 0.0], [upper_left[0], gsd, 0.0], [upper_left[1], 0.0, -gsd]])
    return cols, rows, upper_left, G


__all__ = [
    "ONE_FIRST", "sorted_quantile", "MAX_WEIGHT_RATIO", "MAX_CANVAS_FACTOR", "FrameError", "NormalCaseFrame",
    "apply_homography", "normalized_homography", "pixel_box_corners", "sample_grid",
    "image_centre", "midpoints", "normalised_weights", "projective_distortion", "correction_matrix",
    "choose_projective_correction", "project_pixels", "local_row_gradient", "shear_columns",
    "distortion_figures", "parallax_figures", "normal_case_frame",
    "plane_projectivity_from_control", "photo_corners", "output_extent", "north_up_grid",
]
