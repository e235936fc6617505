"""Regular projective transformations of the paper's sections 1.5 and 1.6 (numpy only).

Every matrix here acts on quasi-homogeneous vectors with the 1 *first*, as in the
paper: ``mu * (1, u1, .., un) = M_star @ (1, y1, .., yn)`` (Eq. 1.5.1, 1.6.5).
``n = 3`` is the space-to-space projectivity of 1.5, ``n = 2`` the plane-to-plane
projectivity of 1.6 (rectification). A hyperplane (a plane in 3-D, a line in 2-D)
is a coefficient vector ``a`` with ``a @ (1, y) = 0``.

Functions
---------
- :func:`projectivity_from_minimal_points` — n + 2 points exactly, the paper's way:
  affine frames on the first n + 1 points and the core (1.5.2) from the last one
  (1.5.3)–(1.5.5); for n = 2 the matrices of (1.6.5).
- :func:`projectivity_least_squares` — any number >= n + 2 of points, Hartley-normalised
  homogeneous least squares (SVD).
- :func:`apply_projectivity`, :func:`transform_hyperplane` (1.5.6/1.5.7 with ERRATA E12),
- :func:`vanishing_lines` (1.6.5, first components), the optical projection of 1.6:
  :func:`optical_projection_matrix` (1.6.1), :func:`optical_image_plane`,
  :func:`scheimpflug_line`, :func:`vanishing_line_in_object_plane` (1.6.3),
  :func:`horizon_line_in_image_plane` (1.6.4).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apdesk.core.conventions import one_last

#: Relative size below which a homogeneous weight or a frame determinant counts as zero.
DEGENERACY_TOLERANCE = 1e-10


@dataclass
class Outcome:
    """Base of the result objects of the single-photo tools: tests False on failure.

    ``error_code`` is a short machine-readable reason, ``error_message`` a sentence for
    the operator (both empty on success).
    """

    ok: bool
    error_code: str = field(default="", kw_only=True)
    error_message: str = field(default="", kw_only=True)

    def __bool__(self) -> bool:
        return self.ok

    @classmethod
    def failed(cls, code: str, message: str):
        """A failed result of this type."""
        return cls(ok=False, error_code=code, error_message=message)


@dataclass
class Projectivity(Outcome):
    """A fitted regular projectivity; tests False when the fit failed.

    Attributes
    ----------
    M_star : ndarray, shape (n+1, n+1)
        ``mu * (1, u) = M_star @ (1, y)`` (source ``y`` → target ``u``).
    residuals : ndarray, shape (N, n)
        ``target - apply(M_star, source)`` per point, target units.
    rms : float
        Root mean square of the residual vectors' lengths.
    conditioning : float
        sigma_min / sigma_max-like figure of the normalised problem (1 = ideal, ~0 = degenerate).
    """

    M_star: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    residuals: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    rms: float = 0.0
    conditioning: float = 0.0

    @property
    def M(self) -> np.ndarray:
        """The inverse matrix (target → source), the paper's ``M = M_star^-1``."""
        return np.linalg.inv(self.M_star)


def apply_projectivity(M_star: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map inhomogeneous points ``(N, n)`` through ``M_star`` (1-first), Eq. (1.5.5).

    Points mapped to infinity (zero weight) come back as ``inf`` (never NaN silently:
    callers check :func:`weights`).
    """
    M_star = np.asarray(M_star, float)
    pts = np.asarray(points, float).reshape(-1, M_star.shape[0] - 1)
    h = np.column_stack([np.ones(len(pts)), pts]) @ M_star.T
    w = h[:, :1]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(np.abs(w) > 0, h[:, 1:] / np.where(w == 0, 1.0, w), np.inf)
    return out


def weights(M_star: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The homogeneous weights ``m0 . (1, y)`` of the mapped points ``(N,)`` (0 = at infinity)."""
    M_star = np.asarray(M_star, float)
    pts = np.asarray(points, float).reshape(-1, M_star.shape[0] - 1)
    return M_star[0, 0] + pts @ M_star[0, 1:]


def affine_frame(basic: np.ndarray) -> np.ndarray:
    """Matrix ``A`` with ``(1, a) = A @ (1, x)``: affine coordinates w.r.t. n + 1 basic points.

    Parameters
    ----------
    basic : ndarray, shape (n+1, n)
        Basic points G0..Gn; ``x = G0 + sum_i a_i (G_i - G0)``.

    Raises
    ------
    ValueError
        When the basic points are degenerate (collinear / coplanar).
    """
    basic = np.asarray(basic, float)
    n = basic.shape[1]
    T = np.eye(n + 1)
    T[1:, 0] = basic[0]
    T[1:, 1:] = (basic[1:] - basic[0]).T
    edges = T[1:, 1:]
    scale = float(np.prod(np.linalg.norm(edges, axis=0)))
    if scale == 0.0 or abs(np.linalg.det(edges)) <= DEGENERACY_TOLERANCE * scale:
        raise ValueError("the basic points are degenerate (collinear or coplanar)")
    return np.linalg.inv(T)


def core_from_fifth_point(y4: np.ndarray, u4: np.ndarray) -> np.ndarray:
    """The core matrix (1.5.2) / (1.6.5) from one further point, Eq. (1.5.4) with mu_4 = 1.

    Parameters
    ----------
    y4, u4 : ndarray, shape (n,)
        Affine coordinates of the extra point in the source and the target frame.

    Returns
    -------
    ndarray, shape (n+1, n+1)
        ``[[mu0, mu1 - mu0, ..], [0, mu1, 0, ..], ..]``.

    Raises
    ------
    ValueError
        When the extra point lies on a face (edge) of the basic simplex in either frame.
    """
    y = np.r_[1.0 - np.sum(y4), np.asarray(y4, float)]
    u = np.r_[1.0 - np.sum(u4), np.asarray(u4, float)]
    if np.any(np.abs(y) <= DEGENERACY_TOLERANCE) or np.any(np.abs(u) <= DEGENERACY_TOLERANCE):
        raise ValueError("the extra point lies on a face of the basic simplex (one affine coordinate is 0)")
    mu = u / y  # mu_4 = 1: (1.5.4)
    core = np.diag(mu)
    core[0, 1:] = mu[1:] - mu[0]
    return core


def projectivity_from_minimal_points(source: np.ndarray, target: np.ndarray) -> Projectivity:
    """Regular projectivity from exactly n + 2 point pairs, Eq. (1.5.2)–(1.5.5) / (1.6.5).

    The first n + 1 points are the basic points of the affine frames in both spaces,
    the last one fixes the parameters mu (mu_4 = 1 as in the paper's section 4).

    Parameters
    ----------
    source, target : ndarray, shape (n+2, n)
        Corresponding points, e.g. relative model -> object (n = 3) or image -> plane (n = 2).

    Returns
    -------
    Projectivity
        ``M_star = A_target^-1 @ core @ A_source``; when both frames are the unit simplex
        this is exactly the paper's matrix (section 4, item e). ``conditioning`` is the
        extra point's smallest barycentric coordinate in either frame. Tests False when the
        basic points are degenerate or the extra point lies on a face.
    """
    src = np.asarray(source, float)
    dst = np.asarray(target, float)
    if src.ndim != 2 or src.shape != dst.shape or src.shape[0] != src.shape[1] + 2:
        return Projectivity.failed("bad_shape", f"need n + 2 point pairs of dimension n, got {src.shape} and {dst.shape}")
    if not (np.all(np.isfinite(src)) and np.all(np.isfinite(dst))):
        return Projectivity.failed("bad_input", "coordinates must be finite")
    too_large = _too_large(src, dst)
    if too_large is not None:
        return too_large
    n = src.shape[1]
    try:
        A_src = affine_frame(src[: n + 1])
        A_dst = affine_frame(dst[: n + 1])
        y4 = (A_src @ np.r_[1.0, src[n + 1]])[1:]
        u4 = (A_dst @ np.r_[1.0, dst[n + 1]])[1:]
        core = core_from_fifth_point(y4, u4)
    except ValueError as exc:
        return Projectivity.failed("degenerate_configuration", str(exc))
    M_star = np.linalg.inv(A_dst) @ core @ A_src
    # conditioning: the fifth point's smallest barycentric coordinate (its distance from the faces)
    barycentric = np.abs(np.r_[1.0 - y4.sum(), y4, 1.0 - u4.sum(), u4])
    return _with_residuals(M_star, src, dst, conditioning=float(barycentric.min()))


def _with_residuals(M_star: np.ndarray, src: np.ndarray, dst: np.ndarray, conditioning: float) -> Projectivity:
    w = weights(M_star, src)
    scale = np.abs(M_star[0]).sum() * (1.0 + np.abs(src).max())
    if np.any(np.abs(w) <= DEGENERACY_TOLERANCE * scale):
        return Projectivity.failed("point_at_infinity", "a control point is mapped to infinity by the fitted projectivity")
    res = dst - apply_projectivity(M_star, src)
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
    return Projectivity(ok=True, M_star=M_star, residuals=res, rms=rms, conditioning=conditioning)


#: Largest coordinate magnitude accepted: squares and products of the normalisation stay far from overflow.
MAX_COORDINATE = 1e100


def _too_large(src: np.ndarray, dst: np.ndarray) -> Projectivity | None:
    """A failed Projectivity when a coordinate exceeds :data:`MAX_COORDINATE` (a typing error, not data)."""
    for name, pts in (("source", src), ("target", dst)):
        if pts.size and float(np.abs(pts).max()) > MAX_COORDINATE:
            return Projectivity.failed("bad_input", f"the {name} coordinates reach {float(np.abs(pts).max()):.3g}; "
                                                    f"values beyond {MAX_COORDINATE:.0e} are not coordinates")
    return None


def normalising_similarity(points: np.ndarray) -> np.ndarray:
    """Hartley normalisation (1-first): centroid to 0, mean distance sqrt(n). Shape (n+1, n+1)."""
    pts = np.asarray(points, float)
    n = pts.shape[1]
    c = pts.mean(axis=0)
    d = float(np.mean(np.linalg.norm(pts - c, axis=1)))
    s = np.sqrt(n) / d if d > 0 else 1.0
    T = np.eye(n + 1)
    T[1:, 1:] *= s
    T[1:, 0] = -s * c
    return T


def projectivity_least_squares(source: np.ndarray, target: np.ndarray, min_conditioning: float = 1e-9) -> Projectivity:
    """Regular projectivity from N >= n + 2 point pairs by normalised homogeneous least squares.

    Both point sets are Hartley-normalised, the ``n (N)`` linear equations
    ``u_i (m0 . y) - (m_i . y) = 0`` are solved for the ``(n+1)^2`` entries by SVD and the
    normalisation is undone. For n = 2 this is the normalised DLT of the 8-parameter
    transformation; for n = 3 the 15-parameter space projectivity of 1.5.

    Parameters
    ----------
    source, target : ndarray, shape (N, n)
    min_conditioning : float
        Smallest accepted ``conditioning`` (see Returns), also the smallest accepted
        ratio of the point sets' centred singular values (else ``collinear_points`` /
        ``coplanar_points``).

    Returns
    -------
    Projectivity
        ``M_star`` normalised to ``M_star[0, 0] = 1`` (or to a largest entry of 1 when
        that entry is tiny). ``conditioning`` is
        sigma_{k-1} / sigma_1 of the normalised design matrix (k unknowns): near 0 means the
        points do not determine the projectivity (collinear / coplanar / too few).
    """
    src = np.asarray(source, float)
    dst = np.asarray(target, float)
    if src.ndim != 2 or src.shape != dst.shape:
        return Projectivity.failed("bad_shape", f"source and target must both be (N, n), got {src.shape} and {dst.shape}")
    N, n = src.shape
    if N < n + 2:
        return Projectivity.failed("too_few_points", f"a {n}-D projectivity needs at least {n + 2} points, got {N}")
    if not (np.all(np.isfinite(src)) and np.all(np.isfinite(dst))):
        return Projectivity.failed("bad_input", "coordinates must be finite")
    too_large = _too_large(src, dst)
    if too_large is not None:
        return too_large
    for name, pts in (("source", src), ("target", dst)):
        sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if sv[0] == 0.0 or sv[-1] / sv[0] < min_conditioning:
            flat = "collinear" if n == 2 else "coplanar"
            return Projectivity.failed(f"{flat}_points", f"the {name} points are {flat}: no regular projectivity")
    T_src = normalising_similarity(src)
    T_dst = normalising_similarity(dst)
    ys = np.column_stack([np.ones(N), src]) @ T_src.T
    us = (np.column_stack([np.ones(N), dst]) @ T_dst.T)[:, 1:]
    k = (n + 1) ** 2
    A = np.zeros((N * n, k))
    for i in range(n):
        rows = A[i::n]
        rows[:, 0 : n + 1] = us[:, i : i + 1] * ys  # u_i (m0 . y)
        rows[:, (i + 1) * (n + 1) : (i + 2) * (n + 1)] = -ys  # - m_i . y
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    if len(s) < k - 1 or s[0] == 0.0:
        return Projectivity.failed("too_few_points", "not enough independent equations")
    conditioning = float(s[k - 2] / s[0])
    if conditioning < min_conditioning:
        return Projectivity.failed(
            "degenerate_configuration",
            "the points do not determine the projectivity (collinear or coplanar points?)",
        )
    Mn = vt[-1].reshape(n + 1, n + 1)
    M_star = np.linalg.inv(T_dst) @ Mn @ T_src
    M_star = M_star / (M_star[0, 0] if abs(M_star[0, 0]) > 1e-12 * np.abs(M_star).max() else np.abs(M_star).max())
    if abs(np.linalg.det(Mn)) < 1e-12 * (n + 1) ** (-(n + 1) / 2):  # ||Mn||_F = 1: det of a well-posed one ~ that
        return Projectivity.failed("degenerate_configuration", "the fitted projectivity is singular (degenerate point sets)")
    return _with_residuals(M_star, src, dst, conditioning=conditioning)


def transform_hyperplane(M_star: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Coefficients of a plane (3-D) or line (2-D) after the projectivity, Eq. (1.5.6)/(1.5.7).

    With ``mu u = M_star y`` and ``a @ y = 0`` the image is ``a' @ u = 0`` with
    ``a' = M^T a``, ``M = M_star^-1`` (ERRATA E12: ``a = M_star^T a'``).

    Parameters
    ----------
    M_star : ndarray, shape (n+1, n+1)
    a : ndarray, shape (n+1,)
        ``(a0, a1, .., an)`` in the 1-first order.
    """
    a_prime = np.linalg.solve(np.asarray(M_star, float).T, np.asarray(a, float))
    return a_prime / np.linalg.norm(a_prime)


def vanishing_lines(M_star: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The images of the lines at infinity of a plane projectivity ``mu u' = M_star u``, after (1.6.5).

    Returns
    -------
    g : ndarray, shape (3,)
        The line of the *source* plane E mapped to infinity: the first row of ``M_star``
        (``mu0 + (mu1 - mu0) u1 + (mu2 - mu0) u2 = 0``).
    g_prime : ndarray, shape (3,)
        The line of the *target* plane E' that is the image of E's infinity: the first
        row of ``M = M_star^-1``.
    """
    M_star = np.asarray(M_star, float)
    return M_star[0].copy(), np.linalg.inv(M_star)[0]


def optical_projection_matrix(f: float) -> np.ndarray:
    """``M_f`` of Eq. (1.6.1) (1-first, 4 x 4): ``tau z' = M_f z``, ``z'_i = f z_i / (f + z3)``."""
    M = np.eye(4) * f
    M[0, 3] = 1.0
    return M


def optical_image_plane(a: np.ndarray, f: float) -> np.ndarray:
    """Plane E' conjugate to the object plane E (``a @ (1, z) = 0``) under (1.6.1).

    ``a'^T = a^T M_f^-1``, scaled by f^2: ``(f a0, f a1, f a2, f a3 - a0)``.
    """
    a0, a1, a2, a3 = np.asarray(a, float)
    return np.array([f * a0, f * a1, f * a2, f * a3 - a0])


def scheimpflug_line(a: np.ndarray) -> np.ndarray:
    """Line S = S' where E (and E') meet the principal plane H (z3 = 0): ``(a0, a1, a2)``."""
    a = np.asarray(a, float)
    return a[:3].copy()


def vanishing_line_in_object_plane(a: np.ndarray, f: float) -> np.ndarray:
    """Line V of E in the focal plane z3 = -f, Eq. (1.6.3): ``(a0 - f a3) + a1 z1 + a2 z2 = 0``."""
    a0, a1, a2, a3 = np.asarray(a, float)
    return np.array([a0 - f * a3, a1, a2])


def horizon_line_in_image_plane(a: np.ndarray, f: float) -> np.ndarray:
    """Line V' ("horizon") of E' in the focal plane z'3 = f, Eq. (1.6.4): ``f a3 + a1 z'1 + a2 z'2 = 0``."""
    _, a1, a2, a3 = np.asarray(a, float)
    return np.array([f * a3, a1, a2])


def line_segment_in_rectangle(line: np.ndarray, width: float, height: float) -> np.ndarray | None:
    """Clip the line ``l0 + l1 x + l2 y = 0`` (1-first) to ``[-0.5, w-0.5] x [-0.5, h-0.5]``.

    Returns the two end points ``(2, 2)`` or ``None`` when the line misses the rectangle
    (used to draw vanishing lines only where they fall in view).
    """
    l0, l1, l2 = (float(v) for v in line)
    x0, x1, y0, y1 = -0.5, width - 0.5, -0.5, height - 0.5
    pts = []
    if abs(l2) > 1e-15:
        for x in (x0, x1):
            y = -(l0 + l1 * x) / l2
            if y0 <= y <= y1:
                pts.append((x, y))
    if abs(l1) > 1e-15:
        for y in (y0, y1):
            x = -(l0 + l2 * y) / l1
            if x0 <= x <= x1:
                pts.append((x, y))
    unique: list[tuple[float, float]] = []
    for p in pts:
        if all(abs(p[0] - q[0]) + abs(p[1] - q[1]) > 1e-9 for q in unique):
            unique.append(p)
    if len(unique) < 2:
        return None
    return np.array(unique[:2])
