"""Detection of critical configurations of projective image correlation (Brandstätter 1996, 2.3).

The correlation ``Z`` is determined by the homogeneous system ``A vec(Z) = 0`` (2.1.3; the
paper's ``A8``, 2.2.4). It fails or becomes unstable when the homologous points and the
centres are in one of the critical configurations of section 2.3 (ERRATA reading guide,
items 6 and 7):

* fewer than 8 homologous points (including the basic points);
* the basic points G0, G1, G2 collinear in an image, or G3 in the plane G0G1G2 (found with
  the plane homography compatible with Z);
* the image of G3 on a line through two basic points (restriction a of 1.3: ``u31 = 0`` or
  ``u32 = 0``) or on the line G1G2 (``u30 = 0``: the centre lies in the plane E through G1,
  G2, G3, restriction b);
* all object points in one plane, or all but one ("7 coplanar + 1": at least two must be off
  the plane, as the paper says after det(A7));
* six coplanar points on one conic plus two others (a 2 × 3 raster lies on two lines — the
  paper's "Gruber raster" remark);
* all points and both centres on one ruled quadric (the critical surface: cylinder, cone,
  hyperbolic paraboloid; also a raster with rows parallel to the base).

The numeric figure is ``σ8/σ1`` of the Hartley-normalised ``n × 9`` design matrix (ERRATA
guide item 6; ``det A8`` alone depends on scale and is useless): below ``1e-9`` the
configuration is critical, below ``1e-3`` weak. The paper's example (points 1–8) scores
1.4e-2. The structural tests (plane by homographies, conic fit) name the cause.

With noisy measurements (n ≥ 9) the near-critical finding is a decision by significance with an
indifference zone (:func:`surface_p_value`, :func:`surface_noise_severity`): the statistic is the
whitened eigenvalue ratio ``Λ`` of ``diag(σ8², σ9²)``, H0 "the configuration is critical" (2.3), and
the verdict is critical when H0 cannot be rejected at α = 0.01, ok only when it is rejected at
α = 1e-4, weak ("not decided by these points — add points away from the surface") between; so a
sub-pixel change of the clicks moves a set into or out of the middle, never from ok to critical
(bench/bench_solve_critical_flips.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from apdesk.core.blocks import svd_of_tall
from apdesk.core.correlation import (MIN_POINTS, PixelDesign, affine_correlation_rows, correlation_design_rows,
                                     correlation_design_rows_checked, correlation_from_fundamental,
                                     hartley_normalisation, hartley_normalised_points, pixel_design)
from apdesk.core.misclick import robust_sigma

__all__ = ["Issue", "Diagnosis", "diagnose_configuration", "conditioning_figure", "g3_in_basic_plane",
           "g3_plane_transfer", "g3_within_noise", "epipolar_noise_px", "G3PlaneTest", "g3_plane_test",
           "g3_plane_issue", "g3_plane_parallax_px", "g3_refuse_limit", "G3_REFUSE_PROBABILITY", "G3_WEAK_Z",
           "basic_point_issues", "centre_issues", "G3_IN_BASIC_PLANE", "G3_NOISE_FACTOR",
           "CRITICAL_FIGURE", "WEAK_FIGURE", "MIN_POINTS", "RECOMMENDED_POINTS", "surface_p_value",
           "surface_noise_severity", "severity_of_figures", "SURFACE_OK_P", "SURFACE_CRITICAL_P", "SURFACE_RULE"]

#: ``σ8/σ1`` below this: critical (the system is numerically singular).
CRITICAL_FIGURE = 1e-9
#: ``σ8/σ1`` below this: weak (unstable correlation).
WEAK_FIGURE = 1e-3
#: With fewer points there is no redundancy to detect blunders.
RECOMMENDED_POINTS = 12
#: ``σ8/σ9`` (n ≥ 9, noisy data) below these: the eighth singular direction of the design
#: matrix is at the noise level, so Z is not determined beyond noise (critical / weak). In
#: seeded tests (0.1–1 px noise) planar, 7+1 and cylinder sets gave 1.0–5.4, general sets
#: 22–1600.
#: Used only with ``SURFACE_RULE = "ratio"`` (the former rule, kept for bench/bench_solve_critical_flips.py).
CRITICAL_NOISE_RATIO = 2.0
WEAK_NOISE_RATIO = 5.0
#: The near-critical finding of noisy data (2.3) is a decision by significance with an indifference zone
#: (:func:`surface_noise_severity`): "critical" when :func:`surface_p_value` exceeds ``SURFACE_CRITICAL_P``
#: (the test cannot reject "the configuration is critical" at α = 0.01), "ok" only when it is below
#: ``SURFACE_OK_P`` (criticality rejected at α = 1e-4), "weak" — not decided by these points — between.
SURFACE_CRITICAL_P = 0.01
SURFACE_OK_P = 1e-4
#: ``"significance"`` (the rule above) or ``"ratio"`` (fixed σ8/σ9 ratios 2 and 5, before session 6).
SURFACE_RULE = "significance"
#: G3's parallax against the plane G0G1G2 must exceed this many σ̂ of the measurements
#: (:func:`g3_within_noise`; seeded coplanar G3 with 12 or more points: 99 % quantile ≤ 6.6, maximum 7.6).
G3_NOISE_FACTOR = 10.0
#: The code of the finding "G3 in the plane of G0, G1, G2" (exactly, or within the noise).
G3_IN_BASIC_PLANE = "g3_in_basic_plane"
#: Relative geometric measures (affine units, sines) below this are "exactly" degenerate ...
_GEOMETRY_CRITICAL = 1e-6
#: ... and below this weak.
_GEOMETRY_WEAK = 0.02


@dataclass
class Issue:
    """One finding: a ``code``, ``"critical"`` or ``"weak"``, what to do, and the figure."""

    code: str
    severity: str
    message: str
    figure: float | None = None
    points: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {"code": self.code, "severity": self.severity, "message": self.message,
                "figure": self.figure, "points": list(self.points)}


@dataclass
class Diagnosis:
    """Result of :func:`diagnose_configuration`; tests false when a critical issue was found.

    Attributes
    ----------
    ok : bool
        No critical issue.
    issues : list of Issue
    conditioning : float or None
        ``σ8/σ1`` of the normalised design matrix (None with fewer than 8 points).
    noise_ratio : float or None
        ``σ8/σ9`` for n ≥ 9 noisy points (None for fewer points or exact data): near 1 the
        data do not determine Z beyond their noise.
    surface_p_value : float or None
        :func:`surface_p_value` of the points (None where ``noise_ratio`` is None).
    rank : int or None
        Number of singular values of the design matrix above ``CRITICAL_FIGURE · σ1`` (8 for a
        regular configuration, at most 8).
    n_points : int
    """

    ok: bool
    issues: list[Issue] = field(default_factory=list)
    conditioning: float | None = None
    rank: int | None = None
    n_points: int = 0
    noise_ratio: float | None = None
    surface_p_value: float | None = None

    def __bool__(self) -> bool:
        return self.ok

    def _first(self) -> Issue | None:
        crit = [i for i in self.issues if i.severity == "critical"]
        return (crit or self.issues or [None])[0]

    @property
    def code(self) -> str:
        """Code of the first critical issue (else of the first issue, else "")."""
        first = self._first()
        return first.code if first else ""

    @property
    def message(self) -> str:
        """Message of the first critical issue (else of the first issue, else "")."""
        first = self._first()
        return first.message if first else ""

    @property
    def codes(self) -> list[str]:
        return [i.code for i in self.issues]

    def issue(self, code: str) -> Issue | None:
        """The first issue with this code, or None."""
        return next((i for i in self.issues if i.code == code), None)

    def to_dict(self) -> dict:
        return {"ok": self.ok, "conditioning": self.conditioning, "noise_ratio": self.noise_ratio,
                "surface_p_value": self.surface_p_value, "rank": self.rank, "n_points": self.n_points,
                "issues": [i.to_dict() for i in self.issues]}


# ----------------------------------------------------------------------------------------


def _normalised(points: np.ndarray) -> np.ndarray:
    """Hartley-normalised ``(N, 2)`` coordinates (centroid 0, mean distance √2)."""
    T = hartley_normalisation(points)
    return points @ T[:2, :2].T + T[:2, 2]


def conditioning_figure(u_left: np.ndarray, u_right: np.ndarray) -> tuple[float, np.ndarray]:
    """``σ8/σ1`` of the Hartley-normalised ``n × 9`` design matrix of ``u'ᵀ Z u'' = 0``.

    Parameters
    ----------
    u_left, u_right : array (N, 2), N ≥ 8
        Homologous points in any consistent coordinates (pixels or image affine).

    Returns
    -------
    figure : float
        ``σ8/σ1`` (ERRATA guide item 6); 0 for a rank-deficient system.
    singular_values : ndarray (min(N, 9),)

    Raises
    ------
    ValueError
        Fewer than 8 points, or all points of an image coincide.
    """
    a = np.asarray(u_left, dtype=float).reshape(-1, 2)
    b = np.asarray(u_right, dtype=float).reshape(-1, 2)
    if len(a) < MIN_POINTS:
        raise ValueError(f"at least {MIN_POINTS} points are needed, got {len(a)}")
    a, b = hartley_normalised_points(a, b) if len(a) == len(b) else (_normalised(a), _normalised(b))
    s = svd_of_tall(correlation_design_rows_checked(a, b), vectors=False)  # both finite
    return (float(s[7] / s[0]) if s[0] > 0 else 0.0), s


def surface_p_value(x_left, x_right, design: PixelDesign | None = None) -> float | None:
    """Significance of ``σ8`` of the design against its noise level: the p-value of "the configuration is critical".

    Section 2.3: the correlation is undetermined when the points and both centres lie on a critical
    surface (ruled quadric through both centres; planes, 7 + 1, conic + 2 are special cases) — then the
    noise-free ``n × 9`` design ``A`` of ``u'ᵀ Z u'' = 0`` has a two-dimensional null space and its ``σ8``
    and ``σ9`` are both noise. H0 is that case. To first order ``diag(σ8², σ9²)`` is then the noise of
    ``m = n − 7`` rows projected on the null space: a 2 × 2 Wishart matrix ``W₂(m, σ²C̄)``, ``C̄`` the mean
    covariance (per unit σ² of a measured coordinate) of the rows' noise along ``v8``, ``v9`` (from each
    point's gradients; the rows are first weighted by their noise level). Whitened by ``C̄``, with
    ``Λ = λ₁/λ₂`` of its eigenvalues, ``u = (λ₁ − λ₂)/(λ₁ + λ₂)`` has ``u² ~ Beta(1, (m − 1)/2)`` whatever σ
    (Anderson, *An Introduction to Multivariate Statistical Analysis*, 13.3), so the statistic is ``Λ`` and

        ``p = P(Λ' ≥ Λ | H0) = (4Λ/(1 + Λ)²)^((n − 8)/2)``.

    σ9 is the noise level itself, so no separate σ₀ enters (it is the σ₀ the points give). Seeded noisy
    (0.3 px) cylinders through both centres and planes + G3, 12–50 points: p < 0.01 in 0–1.3 %
    (bench/bench_solve_critical_flips.py --calibration).

    Parameters
    ----------
    x_left, x_right : array (N, 2)
        The measured points (pixels: the noise is taken as isotropic and of one σ in both images).
    design : PixelDesign, optional
        Their Hartley-normalised design and its SVD (:func:`~apdesk.core.correlation.pixel_design`), when the
        solve has it already (the linear estimate reads the same decomposition).

    Returns
    -------
    float or None
        None for fewer than 9 points or exact data (``σ9 ≤ CRITICAL_FIGURE · σ1``: no noise to compare with).
    """
    if design is None:
        a0 = np.asarray(x_left, dtype=float).reshape(-1, 2)
        b0 = np.asarray(x_right, dtype=float).reshape(-1, 2)
        if len(a0) < 9 or len(b0) != len(a0):
            return None
        design = pixel_design(a0, b0)
    A, s, vt = design.matrix, design.s, design.vt
    n = len(A)
    if n < 9 or not s[8] > CRITICAL_FIGURE * s[0]:
        return None
    sl, sr = design.scales
    scale = np.array([sl, sl, sr, sr])
    ul, ur = A[:, 2::3], A[:, 6:9]  # the normalised 1-last points [x̂, ŷ, 1] of each row (x̂l_i · 1, 1 · x̂r_j)

    def gradients(v89):  # (2, N, 4): d(x̂lᵀ V x̂r) by the four measured coordinates of each point, V = v8, v9
        V = v89.reshape(2, 3, 3)
        return np.concatenate([ur @ V.transpose(0, 2, 1), ul @ V], axis=2)[:, :, [0, 1, 3, 4]] * scale

    g = gradients(vt[7:9])
    w = 1.0 / np.sqrt(np.maximum(0.5 * (g * g).sum(axis=(0, 2)), 1e-300))  # rows weighted by their noise
    s_w, vt_w = svd_of_tall(A * w[:, None])
    g = (gradients(vt_w[7:9]) * w[None, :, None]).reshape(2, -1)
    (c00, c01), (_, c11) = ((g @ g.T) / n).tolist()  # C̄ (2, 2)
    l8, l9 = float(s_w[7]) ** 2, float(s_w[8]) ** 2
    det_c = c00 * c11 - c01 * c01
    if not det_c > 1e-12 * max(c00 * c11, 1e-300):
        return None
    # eigenvalues of diag(l8, l9) relative to C̄: det(diag − λ C̄) = 0
    half_trace = 0.5 * (l8 * c11 + l9 * c00) / det_c
    root = math.sqrt(max(half_trace * half_trace - l8 * l9 / det_c, 0.0))
    small = half_trace - root
    if not small > 0:
        return 0.0
    ratio = (half_trace + root) / small
    return float((4.0 * ratio / (1.0 + ratio) ** 2) ** ((n - 8) / 2.0))


def surface_noise_severity(p: float | None) -> str | None:
    """The near-critical verdict of :func:`surface_p_value` with an indifference zone (2.3).

    ``"critical"`` when ``p > SURFACE_CRITICAL_P`` (the data cannot reject criticality at α = 0.01: σ8 is
    not significantly above its noise level), ``None`` (ok) only when ``p < SURFACE_OK_P`` (criticality
    rejected at α = 1e-4), ``"weak"`` between: not decided by these points. A sub-pixel change of the
    clicks moves a set between a verdict and the middle, not from "ok" to "critical". ``None`` for ``None``.
    """
    if p is None:
        return None
    if p > SURFACE_CRITICAL_P:
        return "critical"
    return "weak" if p >= SURFACE_OK_P else None


def _sampson_rms(an: np.ndarray, bn: np.ndarray) -> float:
    """RMS Sampson distance of the least-squares correlation (normalised units): a noise estimate."""
    a = np.column_stack([np.ones(len(an)), an])
    b = np.column_stack([np.ones(len(bn)), bn])
    A = correlation_design_rows(an, bn)
    Z = np.linalg.svd(A, full_matrices=len(A) < 9)[2][-1].reshape(3, 3)  # no N x N U
    e = np.einsum("ni,ij,nj->n", a, Z, b)
    g = np.sum((b @ Z.T)[:, 1:] ** 2, axis=1) + np.sum((a @ Z)[:, 1:] ** 2, axis=1)
    return float(np.sqrt(np.mean(e * e / np.maximum(g, 1e-300))))


def _collinearity(p0, p1, p2) -> float:
    """Height of the triangle over its longest side, relative to that side (0 = collinear); plain floats."""
    (x0, y0), (x1, y1), (x2, y2) = (float(p0[0]), float(p0[1])), (float(p1[0]), float(p1[1])), \
        (float(p2[0]), float(p2[1]))
    longest = math.sqrt(max((x1 - x0) ** 2 + (y1 - y0) ** 2, (x2 - x1) ** 2 + (y2 - y1) ** 2,
                            (x0 - x2) ** 2 + (y0 - y2) ** 2))
    if longest == 0.0:
        return 0.0
    area2 = abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0))
    return area2 / (longest * longest)


def _severity(value: float) -> str | None:
    if value < _GEOMETRY_CRITICAL:
        return "critical"
    if value < _GEOMETRY_WEAK:
        return "weak"
    return None


def _check_basic_points(u: dict[str, np.ndarray], basic: tuple[int, ...]) -> list[Issue]:
    issues = []
    for side, pts in u.items():
        g = pts[list(basic)].tolist()
        c = _collinearity(g[0], g[1], g[2])
        sev = _severity(c)
        if sev:
            issues.append(Issue(
                "collinear_basic_points", sev,
                f"the basic points G0, G1, G2 are {'nearly ' if sev == 'weak' else ''}collinear in "
                f"the {side} image: the affine image system is undefined or unstable — choose "
                "three basic points that form a large, well-shaped triangle", c, tuple(basic[:3])))
            continue
        if len(basic) < 4:
            continue
        u31, u32 = _affine_point(g[3], g[:3])
        u30 = 1.0 - u31 - u32
        if min(abs(u31), abs(u32), abs(u30)) >= _GEOMETRY_WEAK:
            continue  # the usual case: G3 well off the three lines
        lines = (
            ("g3_coplanar", u31, "G0G2", "u31", "restriction a): G3 is in a plane through the "
             "centre and G0G2 — choose G3 well off the plane G0G1G2 and off these lines"),
            ("g3_coplanar", u32, "G0G1", "u32", "restriction a): G3 is in a plane through the "
             "centre and G0G1 — choose G3 well off the plane G0G1G2 and off these lines"),
            ("centre_on_plane_E", u30, "G1G2", "u30", f"restriction b): the {side} centre is in "
             "the plane E through G1, G2, G3 — choose another G3"),
        )
        for code, value, line, name, advice in lines:
            sev = _severity(abs(value))
            if sev:
                issues.append(Issue(
                    code, sev, f"the image of G3 lies {'nearly ' if sev == 'weak' else ''}on the "
                    f"line {line} in the {side} image ({name} = {value:.3g}, {advice}",
                    abs(float(value)), (basic[3],)))
    return issues


def _check_g3_off_basic_plane(a: np.ndarray, b: np.ndarray, basic: tuple[int, ...]) -> list[Issue]:
    """G3 must lie off the plane G0G1G2: :func:`g3_in_basic_plane` for the least-squares ``Z`` of the points."""
    g = list(basic[:3])
    ul = _affine(a, a[g])
    ur = _affine(b, b[g])
    A = correlation_design_rows(ul, ur)
    Z = np.linalg.svd(A, full_matrices=len(A) < 9)[2][-1].reshape(3, 3)  # no N x N U
    issue = g3_in_basic_plane(Z, ul[basic[3]], ur[basic[3]])
    if issue is None:
        return []
    issue.points = (basic[3],)
    return [issue]


def g3_plane_transfer(Z, u3_left, u3_right) -> np.ndarray | None:
    """``H u'3 − u''3`` (2,), right image affine units: how far G3 is seen off the plane G0G1G2.

    The plane G0G1G2 induces the image homography ``u'' ∝ H u'`` that fixes the images of
    G0, G1, G2, so ``H`` has the structure (3.1.2) with two parameters ``τa``, ``τb``; it is
    compatible with the correlation when ``Z H`` is skew-symmetric (six linear conditions,
    solved by least squares). For a G3 in that plane ``H u'3 ∝ u''3``; otherwise the
    difference is the parallax of G3 against the plane (along its epipolar line, plus the
    measurement noise across it).

    Parameters
    ----------
    Z : array (3, 3)
        Correlation ``u'ᵀ Z u'' = 0`` in the basic-point affine systems (any scale).
    u3_left, u3_right : array (2,)
        Affine images of G3.

    Returns
    -------
    ndarray (2,) or None
        ``None`` when the plane's homography is undetermined by ``Z`` or maps G3 to infinity.
    """
    rows = Z if isinstance(Z, list) else np.asarray(Z, dtype=float).reshape(3, 3).tolist()
    (z00, z01, z02), (z10, z11, z12), (z20, z21, z22) = rows
    # upper triangles (00, 01, 02, 11, 12, 22) of Z K + (Z K)ᵀ etc., K, A, B as in (3.1.2):
    # sym_K = (k0, k1, k2, k3, k4, k5), sym_A = (0, a1, 0, a3, a4, 0), sym_B = (0, 0, b2, 0, b4, b5)
    k1, k2, k3, k4, k5 = z10 - z00, z20 - z00, -2 * z10, -z10 - z20, -2 * z20
    a1, a3, a4 = z00 + z01, 2 * (z10 + z11), z20 + z21
    b2, b4, b5 = z00 + z02, z10 + z12, 2 * (z20 + z22)
    aa = a1 * a1 + a3 * a3 + a4 * a4  # the sums over all six entries, their zero terms left out
    bb = b2 * b2 + b4 * b4 + b5 * b5
    ab = a4 * b4
    ak = -(a1 * k1 + a3 * k3 + a4 * k4)
    bk = -(b2 * k2 + b4 * k4 + b5 * k5)
    det = aa * bb - ab * ab
    if not det > 1e-24 * max(aa * bb, 1e-300):
        return None
    ta, tb = (bb * ak - ab * bk) / det, (aa * bk - ab * ak) / det
    u31, u32 = float(u3_left[0]), float(u3_left[1])
    h0 = 1.0 + (ta - 1.0) * u31 + (tb - 1.0) * u32
    h1, h2 = ta * u31, tb * u32
    if abs(h0) <= 1e-12 * max(abs(h0), abs(h1), abs(h2)):
        return None
    return np.array([h1 / h0 - float(u3_right[0]), h2 / h0 - float(u3_right[1])])


def g3_in_basic_plane(Z, u3_left, u3_right) -> Issue | None:
    """G3 must lie off the plane G0G1G2 (the object affine frame of 1.2 needs it).

    Parameters as :func:`g3_plane_transfer`, whose length (affine units of the right image) is
    the figure. Returns a ``g3_in_basic_plane`` :class:`Issue` (critical below 1e-6, weak below
    0.02), else None.
    """
    transfer = g3_plane_transfer(Z, u3_left, u3_right)
    if transfer is None:
        return None
    dist = math.hypot(float(transfer[0]), float(transfer[1]))
    sev = _severity(dist)
    if not sev:
        return None
    return Issue(G3_IN_BASIC_PLANE, sev,
                 f"G3 lies {'nearly ' if sev == 'weak' else ''}in the plane of G0, G1, G2 (its "
                 f"parallax against that plane is {dist:.3g} affine units): the object affine "
                 "system is undefined — choose a G3 clearly in front of or behind that plane",
                 dist)


def epipolar_noise_px(d_left, d_right) -> float | None:
    """The measurement noise σ̂ (pixels) from the epipolar distances of the points of a fit, or None.

    :func:`~apdesk.core.misclick.robust_sigma` (``1.4826 · median |d|``) over both images (robust: one mis-click does not inflate it), times
    ``sqrt(n / (n − 8))`` for the eight parameters the correlation took from the ``n`` points
    (with 12 points the distances are ~0.6 σ). ``None`` with 8 points or fewer (no redundancy)
    or when every distance is zero (exact data).
    """
    d = np.concatenate([np.asarray(d_left, dtype=float).ravel(), np.asarray(d_right, dtype=float).ravel()])
    n = int(np.count_nonzero(np.isfinite(d))) // 2
    sigma = robust_sigma(d)
    if n <= MIN_POINTS or sigma is None or not sigma > 0:
        return None
    return sigma * math.sqrt(n / (n - MIN_POINTS))


def g3_within_noise(Z, u3_left, u3_right, A_v_right, d_left, d_right) -> Issue | None:
    """G3 not measurably off the plane G0G1G2: its parallax against it is within the measurement noise.

    With real measurements a G3 in the plane never gives an exact zero: the parallax of
    :func:`g3_plane_transfer` is then noise, in affine units of the order of σ over the size
    of the basic triangle — "weakly" off the plane by the thresholds of :func:`g3_in_basic_plane`,
    and the relative orientation and model built on it are meaningless (the two centres a few
    hundredths apart). The object affine frame of 1.2 needs G3 off the plane; this refuses it
    when the parallax is both small in the frame (below the weak threshold, 0.02 affine units)
    and not clearly above the noise: ``|A_v'' (H u'3 − u''3)| < G3_NOISE_FACTOR · σ̂`` pixels,
    σ̂ by :func:`epipolar_noise_px` (only estimated when the parallax is small: a re-solve on
    every click pays ~40 µs for this test).

    Parameters
    ----------
    Z : array (3, 3)
        Correlation in the basic-point affine systems.
    u3_left, u3_right : array (2,)
        Affine images of G3.
    A_v_right : array (3, 3)
        Pixel ↔ affine transform of the right image (1.4.1), to measure the parallax in pixels.
    d_left, d_right : array (n,)
        Epipolar distances (pixels) of the points of the fit; without redundancy (or with exact
        data) there is no noise estimate and no test.

    Returns
    -------
    Issue or None
        A critical ``g3_in_basic_plane`` issue (figure: the parallax over σ̂), else None.

    Notes
    -----
    Seeded evaluation (``bench/bench_coplanar_basis.py``, 200 trials a row; a convergent pair
    1000 × 800 px, G3 exactly in the plane inside the basic triangle, beyond G1G2 or beyond G0,
    0.5 px noise): parallax / σ̂ had medians 0.8–1.7, 99 % quantiles 3.5–6.6 and maxima 3.7–7.6 with
    12–40 points (all 200 refused in every row), maxima 11.4–14.6 with 10 points (196–199 of 200
    refused). G3 raised above the plane (20 points; object depth range 35 m, seen from 250 m):
    1 m with 0.3 px noise gives a median ratio of 10 (94 of 200 refused, the rest solved with the
    "nearly in the plane" warning), 2 m 20 (2 refused), 5 m 52 (none; no warning); with 1 px noise
    2 m is refused 183 times, 5 m never. The Merton pair scores 221; the user-test sets with one
    gross mis-click 1.6–27, but their G3 parallaxes (26–56 px) exceed the weak threshold, so they
    are solved and the mis-click is named.
    """
    transfer = g3_plane_transfer(Z, u3_left, u3_right)
    if transfer is None:
        return None
    dist = math.hypot(float(transfer[0]), float(transfer[1]))
    if dist >= _GEOMETRY_WEAK:
        return None
    noise_px = epipolar_noise_px(d_left, d_right)
    if noise_px is None:
        return None
    B = np.asarray(A_v_right, dtype=float)[1:, 1:]
    parallax_px = float(np.hypot(*(B @ transfer)))
    if not parallax_px < G3_NOISE_FACTOR * noise_px:
        return None
    return Issue(G3_IN_BASIC_PLANE, "critical",
                 f"G3 is not measurably off the plane of G0, G1, G2: its parallax against that plane, "
                 f"{parallax_px:.3g} px ({dist:.3g} affine units), is within {G3_NOISE_FACTOR:g} times the "
                 f"measurement noise ({noise_px:.3g} px from the epipolar residuals) — the object affine system "
                 "(1.2) and with it the relative orientation and the model are undefined: choose a G3 clearly in "
                 "front of or behind that plane (or check the measurements for a mis-click)",
                 parallax_px / noise_px)


#: Probability that a G3 exactly in the plane G0G1G2 passes as "measurably off it" (:func:`g3_plane_test`):
#: the level of the test of the parallax against its noise (F(2, dof) quantile of ``d²/2``).
G3_REFUSE_PROBABILITY = 1e-4
#: Mahalanobis length of G3's parallax (in its own σ) below which G3 is "nearly in the plane" (a warning):
#: its height above the plane — the third axis of the object affine frame (1.2) — is then known to
#: worse than 1/G3_WEAK_Z ≈ 7 % (seeded scenes of tests/test_coplanar_basis.py, 20 seeds a row: G3 in the
#: plane z ≤ 5.8 (limit 6.4 at 13 dof), 1 m above it with 0.3 px noise 7.5–28, 5 m with 0.5 px 16–40).
G3_WEAK_Z = 15.0
#: A parallax above this many σ₀ needs no propagation: its own σ would have to exceed 6.7 σ₀ for the
#: Mahalanobis length to fall below G3_WEAK_Z (one σ₀ comes from G3's right image alone; a wide basic
#: triangle amplifies by 1.3–3).
G3_SCREEN_SIGMAS = 100.0


@dataclass(frozen=True)
class G3PlaneTest:
    """The significance test "G3 is off the plane G0G1G2" against the estimated noise (:func:`g3_plane_test`).

    Attributes
    ----------
    parallax_px : ndarray (2,)
        ``A''_v (H u'3 − u''3)``: G3's parallax against the plane, right-image pixels.
    covariance_px2 : ndarray (2, 2) or None
        Its first-order covariance from σ₀ (the eight measured coordinates of G0..G3) and the
        covariance of ``F``; ``None`` when screened (far above the noise).
    statistic : float
        Mahalanobis length ``z = sqrt(pᵀ Σ⁻¹ p)`` in σ (``inf`` when screened).
    limit : float
        ``z`` below which the parallax is not significant: ``sqrt(2 x)``, ``x`` the ``1 −``
        :data:`G3_REFUSE_PROBABILITY` quantile of F(2, dof).
    sigma0_px, dof :
        The noise the test used.
    affine_distance : float
        ``|H u'3 − u''3|`` in right affine units (the geometric figure of :func:`g3_in_basic_plane`).
    """

    parallax_px: np.ndarray
    covariance_px2: np.ndarray | None
    statistic: float
    limit: float
    sigma0_px: float
    dof: int
    affine_distance: float

    @property
    def significant(self) -> bool:
        """G3 is measurably off the plane (the parallax exceeds the noise at the test's level)."""
        return self.statistic >= self.limit


def _g3_parallax_batch(F: np.ndarray, gl: np.ndarray, gr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`g3_plane_transfer` in pixels for a batch: ``F`` (B, 3, 3), ``gl``, ``gr`` (B, 4, 2) → (B, 2), (B,).

    The same formulas vectorised (``Z = A'_vᵀ Sᵀ F S A''_v``, (2.1.4), at any scale; u3 by (1.4.1));
    NaN where the plane's homography is undetermined or maps G3 to infinity.
    """
    def frame(g):
        B = np.stack([g[:, 1] - g[:, 0], g[:, 2] - g[:, 0]], axis=2)  # (B, 2, 2): columns g1 − g0, g2 − g0
        det = B[:, 0, 0] * B[:, 1, 1] - B[:, 0, 1] * B[:, 1, 0]
        d = g[:, 3] - g[:, 0]
        u3 = np.stack([B[:, 1, 1] * d[:, 0] - B[:, 0, 1] * d[:, 1],
                       -B[:, 1, 0] * d[:, 0] + B[:, 0, 0] * d[:, 1]], axis=1) / det[:, None]
        A = np.zeros((len(g), 3, 3))
        A[:, 0, 0] = 1.0
        A[:, 1:, 0] = g[:, 0]
        A[:, 1:, 1:] = B
        return A, B, u3

    Al, _Bl, u3l = frame(gl)
    Ar, Br, u3r = frame(gr)
    order = [2, 0, 1]  # Sᵀ F S: the pixel F with the homogeneous 1 first
    Z = np.transpose(Al, (0, 2, 1)) @ F[:, order][:, :, order] @ Ar
    z00, z01, z02 = Z[:, 0, 0], Z[:, 0, 1], Z[:, 0, 2]
    z10, z11, z12 = Z[:, 1, 0], Z[:, 1, 1], Z[:, 1, 2]
    z20, z21, z22 = Z[:, 2, 0], Z[:, 2, 1], Z[:, 2, 2]
    sym_K = np.stack([2 * z00, z10 - z00, z20 - z00, -2 * z10, -z10 - z20, -2 * z20])
    zero = np.zeros_like(z00)
    sym_A = np.stack([zero, z00 + z01, zero, 2 * (z10 + z11), z20 + z21, zero])
    sym_B = np.stack([zero, zero, z00 + z02, zero, z10 + z12, 2 * (z20 + z22)])
    aa, bb, ab = (sym_A * sym_A).sum(0), (sym_B * sym_B).sum(0), (sym_A * sym_B).sum(0)
    ak, bk = -(sym_A * sym_K).sum(0), -(sym_B * sym_K).sum(0)
    det = aa * bb - ab * ab
    with np.errstate(all="ignore"):
        ta, tb = (bb * ak - ab * bk) / det, (aa * bk - ab * ak) / det
        u31, u32 = u3l[:, 0], u3l[:, 1]
        h0 = 1.0 + (ta - 1.0) * u31 + (tb - 1.0) * u32
        h1, h2 = ta * u31, tb * u32
        bad = ~(det > 1e-24 * np.maximum(aa * bb, 1e-300)) | (
            np.abs(h0) <= 1e-12 * np.maximum(np.maximum(np.abs(h0), np.abs(h1)), np.abs(h2)))
        transfer = np.stack([h1 / h0 - u3r[:, 0], h2 / h0 - u3r[:, 1]], axis=1)
    transfer[bad] = np.nan
    return np.einsum("bij,bj->bi", Br, transfer), np.hypot(transfer[:, 0], transfer[:, 1])


def _g3_parallax_scalar(F: np.ndarray, gl: np.ndarray, gr: np.ndarray) -> tuple[tuple[float, float], float] | None:
    """One evaluation of :func:`_g3_parallax_batch` in plain floats (the usual, screened case costs ~20 µs)."""
    def frame(g):
        (x0, y0), (x1, y1), (x2, y2), (x3, y3) = g.tolist()
        b00, b01, b10, b11 = x1 - x0, x2 - x0, y1 - y0, y2 - y0
        det = b00 * b11 - b01 * b10
        if det == 0.0:
            return None
        dx, dy = x3 - x0, y3 - y0
        return (((1.0, 0.0, 0.0), (x0, b00, b01), (y0, b10, b11)), (b00, b01, b10, b11),
                ((b11 * dx - b01 * dy) / det, (-b10 * dx + b00 * dy) / det))

    left, right = frame(gl), frame(gr)
    if left is None or right is None:
        return None
    transfer = g3_plane_transfer(affine_correlation_rows(F, left[0], right[0]), left[2], right[2])
    if transfer is None:
        return None
    t0, t1 = float(transfer[0]), float(transfer[1])
    b00, b01, b10, b11 = right[1]
    return (b00 * t0 + b01 * t1, b10 * t0 + b11 * t1), math.hypot(t0, t1)


def g3_plane_parallax_px(F, basic_left, basic_right) -> np.ndarray | None:
    """G3's parallax against the plane G0G1G2 in right-image pixels, ``A''_v (H u'3 − u''3)`` (2,).

    Parameters
    ----------
    F : array (3, 3)
        Pixel correlation ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``.
    basic_left, basic_right : array (4, 2)
        Measured pixels of G0, G1, G2, G3.

    Returns
    -------
    ndarray (2,) or None
        :func:`g3_plane_transfer` of ``Z`` (2.1.4) in the basic points' affine frames (1.4.1), mapped to
        pixels; ``None`` where that is undefined.
    """
    p, _ = _g3_parallax_batch(np.asarray(F, dtype=float).reshape(1, 3, 3),
                              np.asarray(basic_left, dtype=float).reshape(1, 4, 2),
                              np.asarray(basic_right, dtype=float).reshape(1, 4, 2))
    return p[0] if np.all(np.isfinite(p[0])) else None


def g3_refuse_limit(dof: int, probability: float = G3_REFUSE_PROBABILITY) -> float:
    """Mahalanobis length below which a 2-D parallax is noise: ``sqrt(2 x)``, ``x`` the F(2, dof) quantile.

    ``P(F(2, ν) > x) = (1 + 2x/ν)^(−ν/2)`` gives ``x = (ν/2)(α^(−2/ν) − 1)`` in closed form (the χ²₂
    limit ``−2 ln α`` for large ν); ``inf`` without redundancy.
    """
    if dof < 1:
        return math.inf
    nu = float(dof)
    return math.sqrt(nu * (probability ** (-2.0 / nu) - 1.0))


def g3_plane_test(F, F_covariance, sigma0_px: float, dof: int, basic_left, basic_right,
                  F_by_basic=None) -> G3PlaneTest | None:
    """Is G3 measurably off the plane of G0, G1, G2, given the estimated noise σ₀ (dof) of the measurements?

    Parameters
    ----------
    F : array (3, 3)
        The estimate (:attr:`apdesk.core.optimal.OptimalEstimate.F`).
    F_covariance : array (9, 9) or None
        Covariance of ``F.ravel()`` at σ₀ (scaled here if it was computed for another σ₀: pass the
        estimate's σ₀ in ``sigma0_px`` and its covariance as is only when they belong together).
    sigma0_px : float
        σ of one measured pixel coordinate (> 0).
    dof : int
        Degrees of freedom of σ₀.
    basic_left, basic_right : array (4, 2)
        Measured pixels of G0..G3.
    F_by_basic : array (4, 9, 4), optional
        ``∂F/∂(xl, yl, xr, yr)`` of G0..G3 when they are among the points ``F`` was fitted to
        (:func:`apdesk.core.optimal.fundamental_by_points`): the correlation of ``F`` with the basic
        points, which lowers the spread (without it, by about a quarter on a seeded 20-point scene).

    Returns
    -------
    G3PlaneTest or None
        ``None`` without noise information (σ₀ not positive, dof < 1) or where the parallax is undefined.

    Notes
    -----
    Under H0 (G3 in the plane) the parallax ``p`` of :func:`g3_plane_parallax_px` is pure noise:
    first order ``Σ_p = σ₀² J_x J_xᵀ + J_F Σ_F J_Fᵀ`` with ``J_x`` its derivative by the 16 measured
    coordinates of G0..G3 and ``J_F`` by the entries of ``F`` (forward differences; H&Z 5.2.1), so
    ``d² = pᵀ Σ_p⁻¹ p`` is ``2 F(2, dof)`` distributed (σ₀ estimated). G3 is measurably off the plane
    when ``d`` exceeds :func:`g3_refuse_limit` (level :data:`G3_REFUSE_PROBABILITY`), and well off
    when ``d ≥`` :data:`G3_WEAK_Z`. A parallax above :data:`G3_SCREEN_SIGMAS` σ₀ is not propagated.
    """
    if not (sigma0_px is not None and math.isfinite(sigma0_px) and sigma0_px > 0 and dof >= 1):
        return None
    F = np.asarray(F, dtype=float).reshape(3, 3)
    gl = np.asarray(basic_left, dtype=float).reshape(4, 2)
    gr = np.asarray(basic_right, dtype=float).reshape(4, 2)
    base = _g3_parallax_scalar(F, gl, gr)
    if base is None:
        return None
    p, affine = np.array(base[0]), base[1]
    limit = g3_refuse_limit(dof)
    if math.hypot(*base[0]) > G3_SCREEN_SIGMAS * sigma0_px:
        return G3PlaneTest(p, None, math.inf, limit, float(sigma0_px), int(dof), affine)
    # forward differences, one batch: the 16 measured coordinates (left G0..G3, right G0..G3), then F's 9 entries
    h, hF = 1e-4 * sigma0_px, 1e-7 * float(np.linalg.norm(F))
    Fs = np.repeat(F[None], 25, axis=0)
    gls, grs = np.repeat(gl[None], 25, axis=0), np.repeat(gr[None], 25, axis=0)
    for k in range(16):
        i, j = divmod(k % 8, 2)
        (gls if k < 8 else grs)[k, i, j] += h
    Fs[16:].reshape(9, 9)[np.arange(9), np.arange(9)] += hF
    with np.errstate(all="ignore"):
        moved, _ = _g3_parallax_batch(Fs, gls, grs)
    if not np.all(np.isfinite(moved)):
        return None
    J = ((moved[:16] - p) / h).T  # (2, 16)
    cov = sigma0_px ** 2 * (J @ J.T)
    if F_covariance is not None:
        JF = ((moved[16:] - p) / hF).T  # (2, 9)
        cov = cov + JF @ np.asarray(F_covariance, dtype=float).reshape(9, 9) @ JF.T
        if F_by_basic is not None:
            by = np.asarray(F_by_basic, dtype=float).reshape(4, 9, 4)
            # J columns: left G0x, G0y, ..., G3y, then right; ∂F/∂x_i is by (xl, yl, xr, yr)
            C = np.zeros((2, 16))
            for i in range(4):
                Ci = JF @ by[i]  # (2, 4)
                C[:, 2 * i:2 * i + 2] = Ci[:, :2]
                C[:, 8 + 2 * i:8 + 2 * i + 2] = Ci[:, 2:]
            cov = cov + sigma0_px ** 2 * (J @ C.T + C @ J.T)
    cov = 0.5 * (cov + cov.T)
    try:
        d2 = float(p @ np.linalg.solve(cov, p))
    except np.linalg.LinAlgError:
        return None
    if not (math.isfinite(d2) and d2 >= 0):
        return None
    return G3PlaneTest(p, cov, math.sqrt(d2), limit, float(sigma0_px), int(dof), affine)


def g3_plane_issue(test: G3PlaneTest) -> Issue | None:
    """The "nearly in the plane" warning of a :func:`g3_plane_test`: weak below :data:`G3_WEAK_Z` σ, else None.

    The refusal (critical) stays with :func:`g3_within_noise` (a parallax small in the frame *and* within
    ten times σ̂): where the propagated σ of the parallax is large (near-vertical aerial pairs over gentle
    terrain amplify σ₀ tenfold and more) a significance test alone would refuse pairs that orient, so
    there the finding is a warning that says how many σ the parallax is.
    """
    z, px = test.statistic, math.hypot(float(test.parallax_px[0]), float(test.parallax_px[1]))
    if z >= G3_WEAK_Z:
        return None
    how = (f"not significantly off it ({z:.2g} σ, {test.limit:.2g} σ needed)" if not test.significant
           else f"only {z:.3g} σ off it")
    return Issue(G3_IN_BASIC_PLANE, "weak",
                 f"G3 lies nearly in the plane of G0, G1, G2: its parallax against that plane, {px:.3g} px "
                 f"({test.affine_distance:.3g} affine units), is {how} given the measurement noise (σ₀ "
                 f"{test.sigma0_px:.3g} px, {test.dof} dof) — the object affine system and the orientation are "
                 f"poorly determined; choose a G3 clearly in front of or behind that plane ({G3_WEAK_Z:g} σ or more)",
                 z)


def basic_point_issues(u_left, u_right, basic: tuple[int, ...] = (0, 1, 2, 3)) -> list[Issue]:
    """The basic-point checks of :func:`diagnose_configuration` alone (collinear G0G1G2, restrictions a, b)."""
    return _check_basic_points({"left": np.asarray(u_left, dtype=float), "right": np.asarray(u_right, dtype=float)},
                               tuple(basic))


def centre_issues(centre_left, centre_right) -> list[Issue]:
    """Restriction b and the basic planes for the two centres of a relative orientation (``centre_on_plane_E``...)."""
    return _check_centres((centre_left, centre_right))


def _affine(points: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Affine coordinates of ``points (N, 2)`` w.r.t. the triangle ``g (3, 2)``."""
    frame = np.column_stack([g[1] - g[0], g[2] - g[0]])
    return np.linalg.solve(frame, (points - g[0]).T).T


def _affine_point(p, g) -> tuple[float, float]:
    """Affine coordinates of one point w.r.t. the triangle ``g`` (3 pairs) by Cramer's rule, plain floats."""
    (x0, y0), (x1, y1), (x2, y2) = g
    a, b, c, d = x1 - x0, x2 - x0, y1 - y0, y2 - y0
    det = a * d - b * c
    if det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    px, py = p[0] - x0, p[1] - y0
    return (d * px - b * py) / det, (a * py - c * px) / det


def _barycentric(y: np.ndarray) -> list[float]:
    """Barycentric ``Y`` (4) of an affine (3) or quasi-homogeneous (4) point, plain floats."""
    v = np.asarray(y, dtype=float).ravel().tolist()
    if not all(math.isfinite(x) for x in v) or not any(v):
        raise ValueError("a centre must be finite and non-zero")
    if len(v) == 3:
        return [1.0 - ((v[0] + v[1]) + v[2]), *v]  # numpy's sum order
    if len(v) == 4:
        return [v[0] - ((v[1] + v[2]) + v[3]), *v[1:]]
    raise ValueError("a centre needs 3 affine or 4 quasi-homogeneous coordinates")


def _check_centres(centres) -> list[Issue]:
    issues = []
    for side, c in zip(("left", "right"), centres):
        if c is None:
            continue
        Y = _barycentric(c)
        largest = max(abs(y) for y in Y)
        Y = [y / largest for y in Y]
        sev = _severity(abs(Y[0]))
        if sev:
            issues.append(Issue(
                "centre_on_plane_E", sev,
                f"the {side} centre lies {'nearly ' if sev == 'weak' else ''}in the plane E "
                f"y1 + y2 + y3 = 1 through G1, G2, G3 (y00 = {Y[0]:.3g} relative, restriction b): "
                "μ of (1.3.5) is undefined — choose another G3", abs(float(Y[0]))))
        for i, plane in ((1, "G0G2G3"), (2, "G0G1G3"), (3, "G0G1G2")):
            sev = _severity(abs(Y[i]))
            if sev:
                issues.append(Issue(
                    "centre_on_basic_plane", sev,
                    f"the {side} centre lies {'nearly ' if sev == 'weak' else ''}in the plane "
                    f"{plane} (y0{i} ≈ 0, E09) — choose other basic points", abs(float(Y[i]))))
    return issues


def _homography_dlt(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``H`` (3, 3) with ``(y, 1) ∝ H (x, 1)`` from ≥ 4 pairs, DLT."""
    n = len(x)
    X = np.column_stack([x, np.ones(n)])
    A = np.zeros((2 * n, 9))
    A[0::2, 3:6] = -X
    A[0::2, 6:9] = y[:, 1:2] * X
    A[1::2, 0:3] = X
    A[1::2, 6:9] = -y[:, 0:1] * X
    return np.linalg.svd(A, full_matrices=len(A) < 9)[2][-1].reshape(3, 3)  # no 2n x 2n U (70 ms at 160 points)


def _transfer_error(H: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    h = np.column_stack([x, np.ones(len(x))]) @ H.T
    w = h[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.linalg.norm(h[:, :2] / w[:, None] - y, axis=1)
    return np.where(np.abs(w) > 1e-12 * np.abs(h).max(axis=1), err, np.inf)


def plane_homography(x_left: np.ndarray, x_right: np.ndarray) -> np.ndarray:
    """The homography ``H`` (3, 3), ``(x_r, 1) ∝ H (x_l, 1)``, fitted to ≥ 4 pixel pairs (Hartley-normalised DLT)."""
    a, b = np.asarray(x_left, float), np.asarray(x_right, float)
    Ta, Tb = hartley_normalisation(a), hartley_normalisation(b)
    an = a @ Ta[:2, :2].T + Ta[:2, 2]
    bn = b @ Tb[:2, :2].T + Tb[:2, 2]
    return np.linalg.inv(Tb) @ _homography_dlt(an, bn) @ Ta


def plane_transfer_errors(x_left: np.ndarray, x_right: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Distances (N,) in the right image between ``x_right`` and ``H`` applied to ``x_left`` (inf at infinity)."""
    return _transfer_error(H, np.asarray(x_left, float), np.asarray(x_right, float))


def plane_transfer_ratio(x_left: np.ndarray, x_right: np.ndarray, F: np.ndarray) -> float:
    """How much better the correlation explains the points than one plane does (pixels in, unitless out).

    One homography is fitted to all pairs (Hartley-normalised DLT) and its rms transfer error
    is divided by the rms epipolar distance of ``F`` on the same pairs. Points on (or near) one
    plane are explained by the homography about as well as by ``F`` — the ratio is then ≈ 1–2
    (seeded noisy coplanar scenes: 1.2–1.96) — while real relief gives larger figures (seeded
    gentle aerial terrain, relief ≤ 5 % of the flying height: ≥ 2.29; general scenes: ≥ 8).

    Parameters
    ----------
    x_left, x_right : (N, 2) pixel coordinates, N ≥ 5.
    F : (3, 3) correlation in pixels, ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0``.
    """
    a, b = np.asarray(x_left, float), np.asarray(x_right, float)
    transfer = plane_transfer_errors(a, b, plane_homography(a, b))
    if not np.all(np.isfinite(transfer)):
        return float("inf")
    h_left = np.column_stack([a, np.ones(len(a))])
    h_right = np.column_stack([b, np.ones(len(b))])
    line_in_right = h_left @ F          # l'' = Fᵀ x' as a row: l''·x'' = 0
    line_in_left = h_right @ F.T
    d_right = np.abs(np.sum(line_in_right * h_right, axis=1)) / np.hypot(line_in_right[:, 0], line_in_right[:, 1])
    d_left = np.abs(np.sum(line_in_left * h_left, axis=1)) / np.hypot(line_in_left[:, 0], line_in_left[:, 1])
    epipolar = float(np.sqrt(np.mean(np.r_[d_left, d_right] ** 2)))
    rms_transfer = float(np.sqrt(np.mean(transfer ** 2)))
    if epipolar <= 1e-12 * max(1.0, rms_transfer):
        return float("inf") if rms_transfer > 0 else 1.0
    return rms_transfer / epipolar


def _largest_plane(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the largest set of pairs related by one homography (object points in a plane).

    Every 4-subset is tried for ``N ≤ 12``, otherwise 600 seeded random ones; the best
    consensus set is refitted.
    """
    n = len(a)
    if n <= 12:
        subsets = combinations(range(n), 4)
    else:
        rng = np.random.default_rng(0)
        subsets = (rng.choice(n, 4, replace=False) for _ in range(600))
    best = np.array([], dtype=int)
    for s in subsets:
        s = list(s)
        if min(_collinearity(*a[list(t)]) for t in combinations(s, 3)) < 1e-9:
            continue
        H = _homography_dlt(a[s], b[s])
        inliers = np.flatnonzero(_transfer_error(H, a, b) < tol)
        if len(inliers) > len(best):
            best = inliers
            if len(best) == n:
                break
    for _ in range(3):  # refit on the consensus set until it stops growing
        if len(best) < 4:
            break
        refined = np.flatnonzero(_transfer_error(_homography_dlt(a[best], b[best]), a, b) < tol)
        if len(refined) <= len(best):
            break
        best = refined
    return best


def _on_conic(p: np.ndarray, tol: float) -> bool:
    """True when the ≥ 6 points ``p (k, 2)`` lie on one conic (σ6/σ1 of the k × 6 design)."""
    x, y = p[:, 0], p[:, 1]
    A = np.column_stack([x * x, x * y, y * y, x, y, np.ones(len(p))])
    s = np.linalg.svd(A, compute_uv=False)
    return bool(s[5] <= tol * s[0])


def diagnose_configuration(u_left, u_right, basic: tuple[int, ...] | None = (0, 1, 2, 3),
                           centres=None, plane_tolerance: float = 1e-2,
                           critical_figure: float = CRITICAL_FIGURE,
                           weak_figure: float = WEAK_FIGURE, noise_points=None) -> Diagnosis:
    """Detect the critical configurations of section 2.3 before (or after) solving.

    Parameters
    ----------
    u_left, u_right : array (N, 2)
        Homologous points, pixels or image affine coordinates (the same in both images).
    basic : tuple of int, optional
        Row indices of G0, G1, G2 (and G3) in the arrays; ``None`` skips the basic-point
        checks. Default: the first four rows.
    centres : pair of arrays, optional
        ``(y'0, y''0)`` of a relative orientation (affine (3,) or quasi-homogeneous (4,)),
        or an object with ``centre_left`` / ``centre_right``; enables the restriction-b test
        on the centres themselves.
    plane_tolerance : float
        Transfer error (in Hartley-normalised units, image size ≈ 2) below which a pair
        counts as lying on a common plane; also the relative tolerance of the conic fit.
    critical_figure, weak_figure : float
        Thresholds for ``σ8/σ1`` (with noisy data and ``SURFACE_RULE = "significance"`` only the critical one:
        :func:`surface_noise_severity` decides the rest).
    noise_points : pair of arrays (N, 2), optional
        The measured pixels of the same points, for :func:`surface_p_value` (isotropic noise); default
        ``u_left``, ``u_right``.

    Returns
    -------
    Diagnosis
        ``ok`` unless a critical issue was found; ``conditioning`` is ``σ8/σ1``.
    """
    try:
        a = np.asarray(u_left, dtype=float).reshape(-1, 2)
        b = np.asarray(u_right, dtype=float).reshape(-1, 2)
    except ValueError:
        return Diagnosis(False, [Issue("bad_input", "critical",
                                       "the point arrays must have shape (N, 2)")])
    n = len(a)
    if len(b) != n or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return Diagnosis(False, [Issue("bad_input", "critical",
                                       "left and right need the same number of finite points")],
                         n_points=n)
    issues: list[Issue] = []
    if n < MIN_POINTS:
        issues.append(Issue("too_few_points", "critical",
                            f"only {n} homologous points: the correlation needs at least "
                            f"{MIN_POINTS} (including the basic points) — measure "
                            f"{MIN_POINTS - n} more, {RECOMMENDED_POINTS} or more are recommended",
                            float(n)))
    elif n < RECOMMENDED_POINTS:
        issues.append(Issue("too_few_points", "weak",
                            f"only {n} homologous points: no redundancy to detect blunders — "
                            f"measure {RECOMMENDED_POINTS} or more", float(n)))
    if basic is not None:
        if len(basic) < 3 or max(basic) >= n or min(basic) < 0:
            issues.append(Issue("bad_input", "critical",
                                f"basic point indices {tuple(basic)} do not fit {n} points"))
        else:
            issues += _check_basic_points({"left": a, "right": b}, tuple(basic))
    if centres is not None:
        if hasattr(centres, "centre_left"):
            centres = (centres.centre_left, centres.centre_right)
        try:
            issues += _check_centres(centres)
        except (ValueError, TypeError):
            issues.append(Issue("bad_input", "critical", "the centres must be two finite points "
                                "(3 affine or 4 quasi-homogeneous coordinates each)"))

    figure = rank = noise_ratio = p_value = None
    if n >= MIN_POINTS:
        try:
            figure, s = conditioning_figure(a, b)
        except ValueError as exc:
            issues.append(Issue("coincident_points", "critical",
                                f"{exc} — measure distinct, well-spread points"))
        else:
            rank = int(np.sum(s > critical_figure * s[0]))
            basic_ok = (basic is not None and len(basic) >= 4 and not any(
                i.severity == "critical" for i in issues
                if i.code in ("bad_input", "collinear_basic_points", "g3_coplanar",
                              "centre_on_plane_E")))
            if basic_ok and figure >= weak_figure:
                issues += _check_g3_off_basic_plane(a, b, tuple(basic))
            if len(s) > 8 and s[8] > critical_figure * s[0]:
                noise_ratio = float(s[7] / s[8])
                if SURFACE_RULE == "significance":
                    p_value = surface_p_value(*((a, b) if noise_points is None else noise_points))
            issues += _explain(a, b, figure, noise_ratio, plane_tolerance, critical_figure,
                               weak_figure, p_value)
    ok = not any(i.severity == "critical" for i in issues)
    return Diagnosis(ok, issues, figure, rank, n, noise_ratio, p_value)


def severity_of_figures(figure: float, noise_ratio: float | None, p_value: float | None = None,
                        critical_figure: float = CRITICAL_FIGURE, weak_figure: float = WEAK_FIGURE) -> str | None:
    """The near-critical severity of the design's figures (2.3): ``"critical"``, ``"weak"`` or None.

    ``σ8/σ1 < critical_figure``: critical (numerically singular). Noisy data with a p-value
    (:func:`surface_p_value`, ``SURFACE_RULE = "significance"``): :func:`surface_noise_severity` — a
    decision by significance with an indifference zone. Otherwise (exact data, fewer than 9 points, or the
    former ``"ratio"`` rule): ``σ8/σ1 < weak_figure`` weak, and ``σ8/σ9`` below ``CRITICAL_NOISE_RATIO`` /
    ``WEAK_NOISE_RATIO`` critical / weak.
    """
    if figure < critical_figure:
        return "critical"
    if p_value is not None:
        return surface_noise_severity(p_value)
    severity = "weak" if figure < weak_figure else None
    if noise_ratio is not None:
        if noise_ratio < CRITICAL_NOISE_RATIO:
            severity = "critical"
        elif noise_ratio < WEAK_NOISE_RATIO and severity is None:
            severity = "weak"
    return severity


def _explain(a, b, figure, noise_ratio, tol, critical_figure, weak_figure, p_value=None) -> list[Issue]:
    """Name the configuration behind the severity of :func:`severity_of_figures` (plane, conic, surface).

    With noisy data the plane and conic tolerances grow to a multiple of the noise estimated
    from the least-squares correlation (RMS Sampson distance).
    """
    an, bn = _normalised(a), _normalised(b)
    n = len(a)
    severity = severity_of_figures(figure, noise_ratio, p_value, critical_figure, weak_figure)
    if severity is None:  # nothing to explain: skip the (tens of ms) plane search
        return []
    noise = _sampson_rms(an, bn) if noise_ratio is not None else 0.0
    # seeded tests (0.3–2 px): second-largest homography transfer error / Sampson RMS was
    # 3.5–24 for noisy planes, ≥ 40 for cylinders and general sets
    tol = max(tol, 20.0 * noise)
    plane = _largest_plane(an, bn, tol)
    off = n - len(plane)
    undecided = (f" (not decided by these points: σ8 against its noise level p = {p_value:.2g}, ok below "
                 f"{SURFACE_OK_P:g})" if p_value is not None and severity == "weak" else "")
    if len(plane) >= 4 and off <= 1:
        sev = severity
        if off == 0:
            msg = ("all points lie nearly in one plane — measure points off the plane (at least "
                   "two, better many, clearly in front of or behind it)")
        else:
            outlier = sorted(set(range(n)) - set(plane.tolist()))
            msg = (f"all points but one (row {outlier[0]}) lie nearly in one plane (7 coplanar + 1) "
                   "— at least two points must be off the plane: measure more points off it")
        return [Issue("coplanar_points", sev, msg + undecided, figure, tuple(int(i) for i in plane))]
    if len(plane) >= 6 and off <= 2 and _on_conic(an[plane], tol):
        return [Issue("points_on_conic", severity,
                      "six or more coplanar points lie on one conic (e.g. a regular 2 x 3 raster "
                      "lies on two lines) with only two points off their plane — move points off "
                      "the conic or measure more points off the plane" + undecided, figure,
                      tuple(int(i) for i in plane))]
    surface = ("one ruled quadric (critical surface: cylinder, cone, hyperbolic paraboloid; also a regular raster "
               "with rows parallel to the base)")
    if undecided:
        return [Issue("critical_surface", severity,
                      f"weak: not decided by these points whether they and both projection centres lie on {surface} "
                      f"— σ8 of the design is not significantly above its noise level (p = {p_value:.2g}, ok "
                      f"below {SURFACE_OK_P:g}): add points away from the surface, at other heights and "
                      "irregularly spread", figure)]
    return [Issue("critical_surface", severity,
                  ("the points and both projection centres lie " +
                   ("" if severity == "critical" else "nearly ") +
                   f"on {surface} — add points off that surface, at other heights and irregularly spread"),
                  figure)]
