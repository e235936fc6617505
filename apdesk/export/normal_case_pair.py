"""Homographies of a normal-case stereo pair: input pixel → output pixel, one per image.

For each image the homography is the composition (1-first vectors inside, pixels 1-last outside)::

    H = P⁻¹ · M · T · A_v⁻¹ · P

* ``P`` reorders a pixel ``(x, y, 1)`` into the paper's ``(1, x, y)`` (:func:`one_first`);
* ``A_v`` is the pixel ↔ basic-point affine transform of the image (Eq. 1.4.1, ``(1, x, y) = A_v (1, u1, u2)``);
* ``T`` is the projective normal-case transformation of section 3 (3.3: direct from Z, 3.2: by orientation);
* ``M`` maps the affine normal-case coordinates ``(1, u_N1, u_N2)`` to the output pixel ``(1, col, row)``.

The row of the output is the common epipolar coordinate ``x1 = u_N1 + z_N u_N2`` of Eq. (3.4.1), scaled and
shifted identically for both images, so homologous points share their row. The paper leaves the rest of the
output frame free (3.4, E35, reading-guide item 9); it is chosen here as follows:

1. *Common projective correction* (optional, on by default): the normal-case plane may still turn about an
   axis parallel to the base — a common projectivity that keeps rows as rows (E32: both normal cases of the
   paper differ by exactly such a map). Its one parameter is chosen to minimise Loop & Zhang's projective
   distortion (the variance of the homogeneous weights over both images). This keeps the paper's T where it is
   well behaved and repairs it where its vanishing line runs near an image (the paper's T fixes the vanishing
   line parallel to G'0G'1, which can cross the image for a finite epipole).
2. *Row scale*: output pixel ≈ input pixel at the image centres (geometric mean of the two local scales), the
   sign chosen so that "down" stays down.
3. *Columns* (per image, a horizontal shear and scale that keep rows invariant): Loop & Zhang's shearing
   transform — the warped image's midlines perpendicular and in the input's aspect ratio; orientation kept
   (never mirrored).
4. *Offsets*: the median horizontal parallax of the measured points is zero; the canvas is the bounding box of
   both warped images (or of their common overlap), without margin.

Nothing here depends on the epipoles being finite: the normal-case coordinates are used directly, so
near-vertical aerial pairs (epipoles at or near infinity) need no tolerance on the epipole.

After the frame is chosen, :func:`normal_case_pair` verifies it: the homographies must not fold or nearly fold
the images (homogeneous weights of one sign and bounded ratio over each image), the canvas must stay bounded,
and the residual vertical parallax of all measured points is computed; a failing check returns a result that
tests false with ``error_code`` / ``error_message`` (no silent export).

References
----------
C. Loop, Z. Zhang, "Computing rectifying homographies for stereo vision", CVPR 1999 (projective and shearing
criteria).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from apdesk.core.correlation import basic_points_on_correlation

#: ``P`` with ``P (x, y, 1)ᵀ = (1, x, y)ᵀ``.
_ONE_FIRST = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

#: Default upper bound of the rms vertical parallax of the measured points [px].
MAX_VERTICAL_PARALLAX_RMS = 1.0
#: Largest accepted ratio of homogeneous weights over one image (local scale change across the image).
MAX_WEIGHT_RATIO = 8.0
#: Largest accepted canvas, as a multiple of the larger input side (each direction).
MAX_CANVAS_FACTOR = 4.0


def one_first(H_pixels: np.ndarray) -> np.ndarray:
    """Express a 3x3 map of 1-last pixel vectors ``(x, y, 1)`` in the paper's 1-first order ``(1, x, y)``."""
    return _ONE_FIRST @ np.asarray(H_pixels, float) @ _ONE_FIRST.T


def one_last(M_paper: np.ndarray) -> np.ndarray:
    """Inverse of :func:`one_first`: a map of ``(1, x, y)`` vectors as a map of pixel vectors ``(x, y, 1)``."""
    return _ONE_FIRST.T @ np.asarray(M_paper, float) @ _ONE_FIRST


def apply_homography(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pixel points ``(N, 2)`` mapped by a pixel homography ``H`` (1-last)."""
    p = np.column_stack([np.asarray(xy, float).reshape(-1, 2), np.ones(len(np.asarray(xy).reshape(-1, 2)))])
    q = p @ np.asarray(H, float).T
    return q[:, :2] / q[:, 2:3]


def normalized_homography(H: np.ndarray) -> np.ndarray:
    """``H`` scaled to ``H[2, 2] = 1`` (or to unit Frobenius norm when ``H[2, 2]`` is tiny)."""
    H = np.asarray(H, float)
    n = float(np.linalg.norm(H))
    if abs(H[2, 2]) > 1e-9 * n:
        return H / H[2, 2]
    return H / n


@dataclass
class NormalCasePair:
    """The two homographies of a normal-case pair with their verification (tests false on failure).

    Attributes
    ----------
    H_left, H_right : ndarray (3, 3)
        Input pixel ``(x, y, 1)`` → output pixel (1-last, normalised ``H[2, 2] = 1``).
    output_size : (int, int)
        ``(width, height)`` of both output images.
    T_left, T_right : ndarray (3, 3)
        The paper's normal-case transformations ``τ u_N = T u`` (3.1.1), 1-first.
    A_left, A_right : ndarray (3, 3) or None
        The paper's output affine transforms (3.4.1), informational (None where 3.4.1 is undefined, τ2 = 1).
    A_v_left, A_v_right : ndarray (3, 3)
        Pixel ↔ basic-point affine transforms ``(1, x, y) = A_v (1, u1, u2)`` (1.4.1).
    M_left, M_right : ndarray (3, 3)
        ``(1, col, row) ∝ M (1, u_N1, u_N2)``: the output frame chosen here (1-first).
    z_N : float
    method : str
        ``"3.3"`` or ``"3.2"``.
    vertical_parallax_px : dict
        ``{"rms", "max"}`` over all measured points.
    points : list of dict
        ``{"id", "left": [x, y], "right": [x, y]}`` in output pixels.
    distortion : dict
        Per image: orthogonality of the warped midlines [deg] and their aspect ratio relative to the input's,
        and the weight ratio over the image (1 = affine).
    projective_correction : float
        The parameter θ [rad] of the common projectivity (0 = the paper's normal-case plane).
    error_code, error_message : str or None
        Why the pair failed its checks (then ``bool(pair)`` is False; the matrices are still filled if they
        could be computed, for diagnosis).
    """

    H_left: np.ndarray | None = None
    H_right: np.ndarray | None = None
    output_size: tuple[int, int] = (0, 0)
    T_left: np.ndarray | None = None
    T_right: np.ndarray | None = None
    A_left: np.ndarray | None = None
    A_right: np.ndarray | None = None
    A_v_left: np.ndarray | None = None
    A_v_right: np.ndarray | None = None
    M_left: np.ndarray | None = None
    M_right: np.ndarray | None = None
    z_N: float = float("nan")
    method: str = "3.3"
    vertical_parallax_px: dict[str, float] = field(default_factory=dict)
    horizontal_parallax_px: dict[str, float] = field(default_factory=dict)
    points: list[dict[str, Any]] = field(default_factory=list)
    distortion: dict[str, dict[str, float]] = field(default_factory=dict)
    projective_correction: float = 0.0
    frame: str = "full"
    extra: dict[str, Any] = field(default_factory=dict)
    error_code: str | None = None
    error_message: str | None = None

    def __bool__(self) -> bool:
        return self.error_code is None

    def to_json_dict(self) -> dict[str, Any]:
        """The ``normal_case.json`` object (finite numbers only; matrices as nested lists)."""
        def mat(m: np.ndarray | None) -> Any:
            return None if m is None else np.asarray(m, float).tolist()

        out: dict[str, Any] = {
            "format": "apdesk-normal-case",
            "version": 1,
            "ok": bool(self),
            "H_left": mat(self.H_left),
            "H_right": mat(self.H_right),
            "output_size": [int(self.output_size[0]), int(self.output_size[1])],
            "T_left": mat(self.T_left),
            "T_right": mat(self.T_right),
            "A_left": mat(self.A_left),
            "A_right": mat(self.A_right),
            "A_v_left": mat(self.A_v_left),
            "A_v_right": mat(self.A_v_right),
            "M_left": mat(self.M_left),
            "M_right": mat(self.M_right),
            "z_N": float(self.z_N) if math.isfinite(self.z_N) else None,
            "method": self.method,
            "frame": self.frame,
            "projective_correction_rad": float(self.projective_correction),
            "vertical_parallax_px": dict(self.vertical_parallax_px),
            "horizontal_parallax_px": dict(self.horizontal_parallax_px),
            "distortion": {k: dict(v) for k, v in self.distortion.items()},
            "points": list(self.points),
            "conventions": "H maps input pixel (x, y, 1) to output pixel (x, y, 1); integer = pixel centre; "
                           "T, A, A_v, M act on the paper's 1-first vectors (1, u1, u2)",
        }
        out.update(self.extra)
        if not self:
            out["error"] = {"code": self.error_code, "message": self.error_message}
        return out


# ---------------------------------------------------------------------------------------------------------
# frame choice


def _pixel_box_corners(size: tuple[int, int]) -> np.ndarray:
    """Corners of the pixel area ``[-0.5, W-0.5] x [-0.5, H-0.5]`` (1-last, (4, 3))."""
    w, h = size
    return np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1], [-0.5, h - 0.5, 1]], float)


def _sample_grid(size: tuple[int, int], n: int = 9) -> np.ndarray:
    """A regular ``n x n`` grid over the pixel area, border included (1-last, (n², 3))."""
    w, h = size
    xs, ys = np.meshgrid(np.linspace(-0.5, w - 0.5, n), np.linspace(-0.5, h - 0.5, n))
    return np.column_stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])


def _centre(size: tuple[int, int]) -> np.ndarray:
    w, h = size
    return np.array([(w - 1) / 2.0, (h - 1) / 2.0, 1.0])


def _midpoints(size: tuple[int, int]) -> np.ndarray:
    """Top, right, bottom, left midpoints of the pixel area (1-last, (4, 3))."""
    w, h = size
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    return np.array([[cx, -0.5, 1], [w - 0.5, cy, 1], [cx, h - 0.5, 1], [-0.5, cy, 1]], float)


def _weights_normalised(G: np.ndarray, size: tuple[int, int], pts: np.ndarray) -> np.ndarray:
    """Homogeneous weights of ``pts`` under ``G`` (1-last in, 1-first out) relative to the image centre."""
    w = pts @ G[0]
    wc = float(_centre(size) @ G[0])
    return w / wc if wc != 0.0 else np.full(len(pts), np.nan)


def _projective_distortion(Gs: Sequence[np.ndarray], sizes: Sequence[tuple[int, int]]) -> float:
    """Loop & Zhang's projective criterion: Σ over both images of mean((w - w_c)/w_c)², inf if it folds."""
    total = 0.0
    for G, size in zip(Gs, sizes):
        wn = _weights_normalised(G, size, _sample_grid(size))
        if not np.all(np.isfinite(wn)) or np.min(wn) <= 1.0 / MAX_WEIGHT_RATIO:
            return math.inf
        total += float(np.mean((wn - 1.0) ** 2))
    return total


def _correction_matrix(theta: float, x1_centre: float, x1_spread: float) -> np.ndarray:
    """Common projectivity of the normal-case plane that keeps rows (x1 = const) as rows.

    Acting on ``(w, w x1, w x2)`` it replaces the weight by ``cos θ · w + sin θ · (w x1 - x1c w) / spread``;
    ``θ = 0`` is the identity. Rows stay the same function of x1 in both images, so alignment is kept.
    """
    c, s = math.cos(theta), math.sin(theta)
    C = np.eye(3)
    C[0] = [c - s * x1_centre / x1_spread, s / x1_spread, 0.0]
    return C


def _choose_projective_correction(Gs: Sequence[np.ndarray],
                                  sizes: Sequence[tuple[int, int]]) -> tuple[np.ndarray, float]:
    """The correction (3x3) minimising :func:`_projective_distortion` and its θ; identity if θ = 0 is best."""
    x1 = []
    for G, size in zip(Gs, sizes):
        q = _sample_grid(size, 5) @ G.T
        x1.append(q[:, 1] / q[:, 0])
    x1 = np.concatenate(x1)
    finite = x1[np.isfinite(x1)]
    x1c = float(np.median(finite)) if finite.size else 0.0
    # robust spread: samples near a vanishing line that crosses an image have huge |x1|; a range dominated by
    # them squeezes the feasible θ window below the grid step (a fold that a correction would have repaired)
    spread = float(np.subtract(*np.percentile(finite, [75, 25]))) if finite.size else 1.0
    if not (spread > 0 and math.isfinite(spread)):
        spread = float(np.ptp(finite)) if finite.size else 1.0
    if not (spread > 0 and math.isfinite(spread)):
        spread = 1.0

    def cost(theta: float) -> float:
        C = _correction_matrix(theta, x1c, spread)
        return _projective_distortion([C @ G for G in Gs], sizes)

    thetas = np.linspace(-math.pi / 2, math.pi / 2, 721)[:-1]
    costs = np.array([cost(t) for t in thetas])
    if not np.any(np.isfinite(costs)):
        return np.eye(3), 0.0
    k = int(np.argmin(costs))
    lo, hi = thetas[k] - math.pi / 720, thetas[k] + math.pi / 720
    golden = (math.sqrt(5) - 1) / 2
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    fa, fb = cost(a), cost(b)
    for _ in range(40):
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
    return _correction_matrix(theta, x1c, spread), theta


def _project(G: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply ``G`` (1-last pixel → 1-first) and dehomogenise: ``(N, 2)`` = (x1-like, x2-like)."""
    q = pts @ G.T
    return q[:, 1:] / q[:, 0:1]


def _local_row_gradient(G: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Gradient ``(∂x1/∂x, ∂x1/∂y)`` of the row coordinate at the image centre (analytic)."""
    c = _centre(size)
    w, n1 = float(c @ G[0]), float(c @ G[1])
    return np.array([(G[1, j] * w - n1 * G[0, j]) / w**2 for j in range(2)])


def _shear_columns(G: np.ndarray, size: tuple[int, int], row_scale: float) -> tuple[float, float]:
    """Loop & Zhang's shearing transform: ``col = a·u + b·v`` with the midlines perpendicular, aspect W/H.

    ``u``, ``v`` are the pre-shear column (x2) and the scaled row coordinate; orientation is kept.
    """
    w, h = size
    q = _project(G, _midpoints(size))
    uv = np.column_stack([q[:, 1], row_scale * q[:, 0]])
    x = uv[1] - uv[3]  # left → right midline
    y = uv[2] - uv[0]  # top → bottom midline
    # want (X, x_v) ⟂ (Y, y_v) with |.|/|.| = W/H and positive orientation: X = (w/h) y_v, Y = -(h/w) x_v
    X, Y = (w / h) * y[1], -(h / w) * x[1]
    Msys = np.array([[x[0], x[1]], [y[0], y[1]]])
    det = float(np.linalg.det(Msys))
    if abs(det) <= 1e-12 * max(float(np.abs(Msys).max()) ** 2, 1e-300):
        raise _FrameError("degenerate_frame", "the warped image collapses to a line (homography near singular)")
    a, b = np.linalg.solve(Msys, [X, Y])
    return float(a), float(b)


class _FrameError(Exception):
    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code, self.message = code, message


def _distortion_figures(H: np.ndarray, size: tuple[int, int]) -> dict[str, float]:
    q = apply_homography(H, _midpoints(size)[:, :2])
    x, y = q[1] - q[3], q[2] - q[0]
    cosang = float(np.dot(x, y) / (np.linalg.norm(x) * np.linalg.norm(y)))
    w, h = size
    wn = _weights_normalised(_ONE_FIRST @ H, size, _sample_grid(size))
    return {
        "orthogonality_deg": math.degrees(math.acos(max(-1.0, min(1.0, cosang)))),
        "aspect_ratio": float(np.linalg.norm(x) / np.linalg.norm(y)) / (w / h),
        "weight_ratio": float(np.max(wn) / np.min(wn)),
    }


def normal_case_pair(
    T_left: np.ndarray,
    T_right: np.ndarray,
    z_N: float,
    A_v_left: np.ndarray,
    A_v_right: np.ndarray,
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    ids: Sequence[str],
    left_xy: np.ndarray,
    right_xy: np.ndarray,
    *,
    method: str = "3.3",
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
    A_left: np.ndarray | None = None,
    A_right: np.ndarray | None = None,
) -> NormalCasePair:
    """The homographies of the normal-case pair and their verification.

    Parameters
    ----------
    T_left, T_right : array_like (3, 3)
        Normal-case transformations ``τ u_N = T u`` (3.1.1) of the left and right image (1-first).
    z_N : float
        The normal-case parameter of ``Z_N`` (3.2.1); rows are ``x1 = u_N1 + z_N u_N2`` (3.4.1).
    A_v_left, A_v_right : array_like (3, 3)
        ``(1, x, y) = A_v (1, u1, u2)`` of each image (1.4.1).
    left_size, right_size : (int, int)
        ``(width, height)`` of the input images [px].
    ids, left_xy, right_xy : sequence (N,), (N, 2), (N, 2)
        The measured homologous points (pixels), for the parallax offset and the verification.
    method : {"3.3", "3.2"}
        Recorded in the result.
    frame : {"full", "overlap"}
        Canvas: bounding box of both warped images, or of their common part.
    projective_correction : bool
        Turn the normal-case plane about the base to minimise projective distortion (see module notes).
    max_vertical_parallax : float
        rms vertical parallax [px] above which the pair fails its check.
    A_left, A_right : array_like (3, 3), optional
        The paper's 3.4.1 transforms, only recorded.

    Returns
    -------
    NormalCasePair
        Tests false with ``error_code`` in ``{"bad_input", "folded", "too_distorted", "degenerate_frame",
        "vertical_parallax"}``.
    """
    result = NormalCasePair(method=method, frame=frame, A_left=A_left, A_right=A_right)
    try:
        T = [np.asarray(T_left, float), np.asarray(T_right, float)]
        A_v = [np.asarray(A_v_left, float), np.asarray(A_v_right, float)]
        sizes = [tuple(int(v) for v in left_size), tuple(int(v) for v in right_size)]
        xy = [np.asarray(left_xy, float).reshape(-1, 2), np.asarray(right_xy, float).reshape(-1, 2)]
        z_N = float(z_N)
        result.T_left, result.T_right, result.A_v_left, result.A_v_right, result.z_N = T[0], T[1], A_v[0], A_v[1], z_N
        if not all(np.all(np.isfinite(m)) for m in T + A_v + xy) or not math.isfinite(z_N):
            raise _FrameError("bad_input", "the normal case contains non-finite numbers")
        if len(ids) != len(xy[0]) or len(xy[0]) != len(xy[1]) or len(xy[0]) == 0:
            raise _FrameError("bad_input", "the measured points of the two images do not match up")
        if frame not in ("full", "overlap"):
            raise _FrameError("bad_input", f"frame must be 'full' or 'overlap', got {frame!r}")
        if min(min(s) for s in sizes) < 2:
            raise _FrameError("bad_input", f"image sizes {sizes} are too small")

        # (1, x1, x2) = B (1, u_N1, u_N2): rows x1 of 3.4.1, a provisional column x2 = u_N2 (always regular)
        B = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, z_N], [0.0, 0.0, 1.0]])
        G = [B @ T[i] @ np.linalg.inv(A_v[i]) @ _ONE_FIRST for i in range(2)]
        for i in range(2):  # make the weights positive at the image centres (sign of a homogeneous matrix is free)
            if float(_centre(sizes[i]) @ G[i][0]) < 0:
                G[i] = -G[i]
        C = np.eye(3)
        if projective_correction:
            C, result.projective_correction = _choose_projective_correction(G, sizes)
        G = [C @ g for g in G]
        for i, side in enumerate(("left", "right")):
            wn = _weights_normalised(G[i], sizes[i], _sample_grid(sizes[i], 17))
            if not np.all(np.isfinite(wn)) or np.min(wn) <= 0:
                raise _FrameError("folded", f"the normal-case transformation folds the {side} image "
                                            "(its vanishing line crosses the image)")
            if np.max(wn) / np.min(wn) > MAX_WEIGHT_RATIO:
                raise _FrameError("too_distorted", f"the normal-case transformation distorts the {side} image "
                                                   f"too much (local scale varies by {np.max(wn) / np.min(wn):.1f}x)")

        # common row scale: output pixel ≈ input pixel at the centres; sign keeps "down" down
        grads = [_local_row_gradient(G[i], sizes[i]) for i in range(2)]
        norms = [float(np.linalg.norm(g)) for g in grads]
        if min(norms) <= 0 or not all(math.isfinite(n) for n in norms):
            raise _FrameError("degenerate_frame", "the epipolar coordinate is constant over an image")
        s = 1.0 / math.sqrt(norms[0] * norms[1])
        g0 = grads[0] / norms[0]
        if g0[1] < -1e-6 or (abs(g0[1]) <= 1e-6 and g0[0] < 0):
            s = -s

        # per-image shear and scale of the columns (Loop & Zhang), orientation kept
        M_frame = []
        for i in range(2):
            a, b = _shear_columns(G[i], sizes[i], s)
            # (1, col, row) = F (1, x1, x2): col = a·x2 + b·s·x1, row = s·x1
            M_frame.append(np.array([[1.0, 0.0, 0.0], [0.0, b * s, a], [0.0, s, 0.0]]))
        H = [_ONE_FIRST.T @ M_frame[i] @ G[i] for i in range(2)]

        # offsets: zero median horizontal parallax, then the canvas
        pl, pr = apply_homography(H[0], xy[0]), apply_homography(H[1], xy[1])
        shift_right = float(np.median(pl[:, 0] - pr[:, 0]))
        H[1] = np.array([[1, 0, shift_right], [0, 1, 0], [0, 0, 1.0]]) @ H[1]
        boxes = []
        for i in range(2):
            c = apply_homography(H[i], _pixel_box_corners(sizes[i])[:, :2])
            boxes.append((c[:, 0].min(), c[:, 1].min(), c[:, 0].max(), c[:, 1].max()))
        boxes = np.array(boxes)
        if frame == "full":
            lo, hi = boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)
        else:
            lo, hi = boxes[:, :2].max(axis=0), boxes[:, 2:].min(axis=0)
            if np.any(hi <= lo):
                raise _FrameError("degenerate_frame", "the two warped images do not overlap")
        width, height = int(math.ceil(hi[0] - lo[0] - 1e-6)), int(math.ceil(hi[1] - lo[1] - 1e-6))
        limit = MAX_CANVAS_FACTOR * max(max(sz) for sz in sizes)
        if width > limit or height > limit:
            raise _FrameError("too_distorted", f"the output canvas would be {width} x {height} px, more than "
                                               f"{MAX_CANVAS_FACTOR:g}x the input; the normal case is too oblique")
        offset = np.array([[1, 0, -0.5 - lo[0]], [0, 1, -0.5 - lo[1]], [0, 0, 1.0]])
        H = [normalized_homography(offset @ h) for h in H]
        result.H_left, result.H_right = H
        result.output_size = (max(width, 1), max(height, 1))
        # M: (1, col, row) ∝ M (1, u_N1, u_N2), so that H = P⁻¹ M T A_v⁻¹ P
        for i, side in enumerate(("left", "right")):
            M = one_first(H[i]) @ A_v[i] @ np.linalg.inv(T[i])
            setattr(result, f"M_{side}", M / M[0, 0] if abs(M[0, 0]) > 1e-12 * np.linalg.norm(M) else M)

        # verification
        pl, pr = apply_homography(H[0], xy[0]), apply_homography(H[1], xy[1])
        dv = pl[:, 1] - pr[:, 1]
        dh = pl[:, 0] - pr[:, 0]
        result.vertical_parallax_px = {"rms": float(np.sqrt(np.mean(dv**2))), "max": float(np.max(np.abs(dv)))}
        result.horizontal_parallax_px = {"median": float(np.median(dh)), "min": float(dh.min()),
                                         "max": float(dh.max())}
        result.points = [{"id": str(pid), "left": [float(a), float(b)], "right": [float(c), float(d)]}
                         for pid, (a, b), (c, d) in zip(ids, pl, pr)]
        result.distortion = {side: _distortion_figures(H[i], sizes[i]) for i, side in enumerate(("left", "right"))}
        for i, side in enumerate(("left", "right")):
            if abs(np.linalg.det(H[i][:2, :2])) <= 0 or np.linalg.cond(H[i]) > 1e12:
                raise _FrameError("degenerate_frame", f"the {side} homography is near singular")
        if not all(math.isfinite(v) for v in result.vertical_parallax_px.values()):
            raise _FrameError("degenerate_frame", "a measured point maps to infinity")
        if result.vertical_parallax_px["rms"] > max_vertical_parallax:
            raise _FrameError(
                "vertical_parallax",
                f"residual vertical parallax of the measured points is {result.vertical_parallax_px['rms']:.2f} px "
                f"rms (max {result.vertical_parallax_px['max']:.2f} px), above {max_vertical_parallax:g} px: "
                "the correlation does not fit the points; check the measurements")
    except _FrameError as exc:
        result.error_code, result.error_message = exc.code, exc.message
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError) as exc:
        result.error_code, result.error_message = "degenerate_frame", f"the normal case cannot be computed: {exc}"
    return result


# ---------------------------------------------------------------------------------------------------------
# from the solved correlation


def normal_case_pair_from_correlation(
    Z: np.ndarray,
    basic_left: np.ndarray,
    basic_right: np.ndarray,
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    ids: Sequence[str],
    left_xy: np.ndarray,
    right_xy: np.ndarray,
    *,
    method: str = "3.3",
    centre_left: np.ndarray | None = None,
    centre_right: np.ndarray | None = None,
    axis_point: np.ndarray | None = None,
    frame: str = "full",
    projective_correction: bool = True,
    max_vertical_parallax: float = MAX_VERTICAL_PARALLAX_RMS,
) -> NormalCasePair:
    """The verified normal-case pair from a correlation ``Z`` (affine, ``u'ᵀ Z u'' = 0``) and the basic points.

    Parameters
    ----------
    Z : array_like (3, 3)
        The correlation of section 2 in the basic-point affine systems.
    basic_left, basic_right : array_like (4, 2) or (3, 2)
        Pixel coordinates of G0, G1, G2 (and G3, needed for method 3.2) in each image.
    method : {"3.3", "3.2"}
        3.3: T directly from Z (:func:`apdesk.core.normal_case.normal_case_direct`); 3.2: from the relative
        orientation (``centre_left``, ``centre_right``, affine object coordinates, and optionally ``axis_point``;
        :func:`apdesk.core.normal_case.normal_case_by_orientation`).
    Other parameters as :func:`normal_case_pair`.
    """
    from apdesk.core.affine import image_affine_from_pixels, image_affine_transform
    from apdesk.core.normal_case import normal_case_by_orientation, normal_case_direct, output_affine_transform

    fail = NormalCasePair(method=method, frame=frame)
    try:
        gl, gr = np.asarray(basic_left, float), np.asarray(basic_right, float)
        A_v_left, A_v_right = image_affine_transform(*gl[:3]), image_affine_transform(*gr[:3])
    except (ValueError, TypeError, IndexError) as exc:
        fail.error_code, fail.error_message = "bad_input", f"basic points: {exc}"
        return fail
    if method == "3.3":
        nc = normal_case_direct(Z)
    elif method == "3.2":
        if centre_left is None or centre_right is None or len(gl) < 4 or len(gr) < 4:
            fail.error_code = "bad_input"
            fail.error_message = "method 3.2 needs the relative orientation (both centres) and G3 in both images"
            return fail
        u3l = image_affine_from_pixels(gl[3:4], *gl[:3])[0]
        u3r = image_affine_from_pixels(gr[3:4], *gr[:3])[0]
        nc = normal_case_by_orientation(centre_left, centre_right, u3l, u3r, axis_point)
    else:
        fail.error_code, fail.error_message = "bad_input", f"method must be '3.3' or '3.2', got {method!r}"
        return fail
    if not nc:
        fail.error_code, fail.error_message = nc.error_code or "no_normal_case", nc.error_message
        return fail
    A_left = output_affine_transform(nc.z_N, nc.tau_left)
    A_right = output_affine_transform(nc.z_N, nc.tau_right)
    pair = normal_case_pair(nc.T_left, nc.T_right, nc.z_N, A_v_left, A_v_right, left_size, right_size, ids,
                            left_xy, right_xy, method=method, frame=frame,
                            projective_correction=projective_correction,
                            max_vertical_parallax=max_vertical_parallax, A_left=A_left, A_right=A_right)
    pair.extra["normal_case_residual"] = float(nc.residual)
    if pair.A_left is not None and pair.A_right is not None:
        pair.extra["paper_display_table"] = _paper_display_table(pair, ids, left_xy, right_xy)
    if len(gl) >= 4 and len(gr) >= 4 and axis_point is not None:
        pair.extra["normal_case_model"] = _normal_case_model(pair, gl[3], gr[3], axis_point, ids, left_xy, right_xy)
    return pair


def _u_normal(T: np.ndarray, A_v: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Affine normal-case coordinates ``u_N (N, 2)`` of pixels (3.1.3 after 1.4.1)."""
    q = np.column_stack([np.ones(len(xy)), np.asarray(xy, float).reshape(-1, 2)]) @ (T @ np.linalg.inv(A_v)).T
    return q[:, 1:] / q[:, :1]


def _normal_case_model(pair: NormalCasePair, g3_left: np.ndarray, g3_right: np.ndarray, axis_point: np.ndarray,
                       ids: Sequence[str], left_xy: np.ndarray, right_xy: np.ndarray) -> dict[str, Any]:
    """The relative orientation and model from the normal case, (3.3.8)–(3.3.9) and (2.3.4)."""
    from apdesk.core.normal_case import model_from_normal_case, reconstruct_from_normal_case

    uN3_l = _u_normal(pair.T_left, pair.A_v_left, np.asarray(g3_left)[None])[0]
    uN3_r = _u_normal(pair.T_right, pair.A_v_right, np.asarray(g3_right)[None])[0]
    try:
        model = model_from_normal_case(pair.z_N, uN3_l, uN3_r, np.asarray(axis_point, float))
        if not model:
            return {"error": {"code": model.error_code, "message": model.error_message}}
        y_bar, residual = reconstruct_from_normal_case(
            model, _u_normal(pair.T_left, pair.A_v_left, left_xy), _u_normal(pair.T_right, pair.A_v_right, right_xy))
    except (ValueError, np.linalg.LinAlgError) as exc:
        return {"error": {"code": "model_failed", "message": str(exc)}}
    y_bar, residual = np.asarray(y_bar, float), np.asarray(residual, float)
    finite = np.all(np.isfinite(y_bar), axis=1) & np.isfinite(residual)
    return {
        "axis_point": np.asarray(axis_point, float).tolist(),
        "mu_left": np.asarray(model.mu_left, float).tolist(), "mu_right": np.asarray(model.mu_right, float).tolist(),
        "centre_left_h": np.asarray(model.centre_left_h, float).tolist(),
        "centre_right_h": np.asarray(model.centre_right_h, float).tolist(),
        "points": [{"id": str(pid), "y_bar": y.tolist(), "residual": float(r)}
                   for pid, y, r, ok in zip(ids, y_bar, residual, finite) if ok],
        "note": "relative (projectively distorted) model in basic-point affine coordinates, 3.3.8-3.3.9 and 2.3.4",
    }


def _paper_display_table(pair: NormalCasePair, ids: Sequence[str], left_xy: np.ndarray,
                         right_xy: np.ndarray) -> dict[str, Any]:
    """Normal-case coordinates (3.1.3) and the display table of section 4 item i (3.4.1, field 512, E44)."""
    from apdesk.core.normal_case import display_table

    uN_l = _u_normal(pair.T_left, pair.A_v_left, left_xy)
    uN_r = _u_normal(pair.T_right, pair.A_v_right, right_xy)
    table = display_table(pair.A_left, pair.A_right, uN_l, uN_r)
    rows = [{"id": str(pid), "uN_left": list(map(float, a)), "uN_right": list(map(float, b)),
             "X_left": list(map(float, xl)), "X_right": list(map(float, xr)), "parallax": float(d)}
            for pid, a, b, xl, xr, d in zip(ids, uN_l, uN_r, table.X_left, table.X_right, table.parallax)]
    return {"offset": 100.0, "scale": 256.0, "shift": float(table.shift), "rows": rows,
            "note": "x = A u_N (3.4.1), X = 100 + 256 x as in section 4 item i; parallax X'2 - X''2"}


def _paired(points: Sequence[Any]) -> list[Any]:
    return [p for p in points if p.left is not None and p.right is not None]


def _basic_pixels(points: Sequence[Any]) -> tuple[np.ndarray, np.ndarray] | None:
    by_role = {p.role: p for p in _paired(points) if p.role}
    if any(r not in by_role for r in ("G0", "G1", "G2")):
        return None
    roles = [r for r in ("G0", "G1", "G2", "G3") if r in by_role]
    return (np.array([by_role[r].left for r in roles], float), np.array([by_role[r].right for r in roles], float))


def solve_points(points: Sequence[Any]) -> Any:
    """The stereo solution of measured points (:func:`apdesk.project.solve.solve_points`); tests false on failure."""
    from apdesk.project.solve import solve_points as solve

    return solve(list(points))


def normal_case_pair_from_solution(
    solution: Any,
    points: Sequence[Any],
    left_size: tuple[int, int],
    right_size: tuple[int, int],
    **options: Any,
) -> NormalCasePair:
    """The verified normal-case pair of a stereo solution (its ``Z``; for method 3.2 its relative orientation).

    ``points`` are the measured points (:class:`apdesk.project.model.Point`): the basic points give ``A_v``, all
    points measured in both images (check points included) are verified. ``options`` as
    :func:`normal_case_pair_from_correlation`.
    """
    method = options.get("method", "3.3")
    if not solution:
        pair = NormalCasePair(method=method)
        pair.error_code = getattr(solution, "error_code", None) or "solve_failed"
        pair.error_message = getattr(solution, "error_message", None) or "the stereo solution failed"
        return pair
    basic = _basic_pixels(points)
    if basic is None:
        pair = NormalCasePair(method=method)
        pair.error_code, pair.error_message = "missing_basic_points", "G0, G1 and G2 must be measured in both images"
        return pair
    ro = getattr(solution, "relative_orientation", None)
    axis = getattr(solution, "axis_point", None)
    options.setdefault("axis_point", axis if axis is not None else getattr(ro, "axis_point", None))
    pts = _paired(points)
    Z, gl, gr = np.asarray(solution.Z, float), basic[0], basic[1]
    F = getattr(solution, "F", None)
    adjusted = None
    if F is not None:
        # T keeps G0, G1, G2 fixed (3.1.2) and maps G3 to its normal-case image, which is exact only if the basic
        # points satisfy the correlation; the least-squares F leaves them residuals, so move them onto it
        # (sub-pixel) and take Z from F in that frame
        from apdesk.core.affine import image_affine_transform
        from apdesk.core.correlation import correlation_from_fundamental

        F = np.asarray(F, float)
        gl_fit, gr_fit = basic_points_on_correlation(F, gl, gr)
        adjusted = float(max(np.abs(gl_fit - gl).max(), np.abs(gr_fit - gr).max()))
        gl, gr = gl_fit, gr_fit
        Z = correlation_from_fundamental(F, image_affine_transform(*gl[:3]), image_affine_transform(*gr[:3]))
    if method == "3.2" and "centre_left" not in options:
        centres = _centres_for(Z, gl, gr, options.get("axis_point"), ro)
        if isinstance(centres, str):
            pair = NormalCasePair(method=method)
            pair.error_code, pair.error_message = "relative_orientation_failed", centres
            return pair
        options["centre_left"], options["centre_right"] = centres
    pair = normal_case_pair_from_correlation(
        Z, gl, gr, left_size, right_size, [p.id for p in pts],
        np.array([p.left for p in pts], float), np.array([p.right for p in pts], float), **options)
    if adjusted is not None:
        pair.extra["basic_points_adjusted_px"] = adjusted
    return pair


def _centres_for(Z: np.ndarray, gl: np.ndarray, gr: np.ndarray, axis_point: Any, ro: Any) -> tuple | str:
    """Projection centres of the relative orientation (2.4) for ``Z`` in the frame of ``gl``, ``gr``."""
    if len(gl) < 4 or axis_point is None:
        if ro is None:
            return "method 3.2 needs the relative orientation (G3 and an axis point)"
        return getattr(ro, "centre_left", None), getattr(ro, "centre_right", None)
    from apdesk.core.affine import image_affine_from_pixels
    from apdesk.core.epipoles import epipoles_from_correlation
    from apdesk.core.relative_orientation import relative_orientation

    try:
        w_left, w_right = epipoles_from_correlation(Z)
        u3l = image_affine_from_pixels(gl[3:4], *gl[:3])[0]
        u3r = image_affine_from_pixels(gr[3:4], *gr[:3])[0]
        r = relative_orientation(w_left, w_right, u3l, u3r, np.asarray(axis_point, float))
    except (ValueError, np.linalg.LinAlgError) as exc:  # RelativeOrientationError is a ValueError
        return f"the relative orientation failed: {getattr(exc, 'message', exc)}"
    centre = lambda c_h, c: c if c is not None else c_h  # noqa: E731 (homogeneous where at infinity)
    return (centre(getattr(r, "centre_left_h", None), r.centre_left),
            centre(getattr(r, "centre_right_h", None), r.centre_right))
