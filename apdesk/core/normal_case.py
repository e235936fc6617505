"""Transformation of a stereo pair to the projective normal case (Brandstätter 1996, section 3).

Two methods are implemented:

* :func:`normal_case_direct` — section 3.3: ``z_N``, ``τ'``, ``τ''`` straight from the
  correlation matrix ``Z`` (Eqs. 3.3.3–3.3.7, with ERRATA E30 and E31).
* :func:`normal_case_by_orientation` — section 3.2: from the relative orientation (the two
  centres and a point of the epipolar axis), Eqs. (3.2.4)–(3.2.9), ERRATA E28/E29/E40/E41.

Both give a :class:`NormalCase` with the two plane projectivities ``T'``, ``T''`` of
(3.1.2) such that ``T'ᵀ Z_N T'' ∝ Z`` (3.3.3). They differ by one projectivity of the
normal-case plane (ERRATA E32, :func:`normal_plane_projectivity`).

:func:`normal_case_of_pair` is *the* normal case of a solved pair, for every caller (the
solve's stage 9, ``apdesk solve``, the export, the window): the chosen method
(:data:`NORMAL_CASE_METHODS`) from the pixel correlation ``F`` and the measured basic points,
which are first moved onto ``F`` (see there), with the normal-case bundles
(:func:`normal_case_bundles`: item h for 3.2, item i for 3.3).

Further: normal-case coordinates (3.1.3), the normal-case correlation (3.2.1), the
relative orientation and model in the normal case (3.3.8–3.3.9, written as homogeneous
linear conditions, valid with the epipoles at infinity), and the affine transformation to
a rectangular output frame (3.4.1, Table 3.4, ERRATA E34/E35) with the paper's display
table convention (section 4 item i, ERRATA E44).

Conventions (see :mod:`apdesk.core.conventions`): image points ``u = (1, u1, u2)``, object
points ``y = (1, y1, y2, y3)``, the 1 first; ``u'ᵀ Z u'' = 0`` with the left image primed.
Internally the homogeneous *barycentric* coordinates ``U = (u0, u1, u2)`` with
``u0 = 1 - u1 - u2`` and ``Y = (y0, y1, y2, y3)`` with ``y0 = 1 - y1 - y2 - y3`` are used:
in them the projection of 1.3 is diagonal, ``U_i ∝ μ_i Y_i + u3i μ3 Y3`` (``μ0 = 1``,
``u33 := 0``), which keeps every formula finite for points at infinity.
"""

from __future__ import annotations

import copy
import math
import operator
from dataclasses import dataclass, field

import numpy as np

from apdesk.core.affine import DEGENERATE_FRAME_TOLERANCE
from apdesk.core.correlation import basic_points_on_correlation, correlation_from_fundamental
from apdesk.core.epipoles import epipoles_from_correlation
from apdesk.core.projective import M_star_from_mu, centre_homogeneous_from_M_star
from apdesk.core.relative_orientation import (RelativeOrientation, RelativeOrientationError, intersect,
                                              relative_orientation)

__all__ = [
    "WEAK_CONDITIONING",
    "NORMAL_CASE_METHODS",
    "DEFAULT_NORMAL_CASE_METHOD",
    "normal_case_of_pair",
    "normal_case_bundles",
    "frame_and_u3_from_basic_points",
    "NormalCase",
    "NormalCaseModel",
    "DisplayTable",
    "normal_case_transform",
    "tau_from_fourth_point",
    "normal_case_coordinates",
    "normal_case_correlation",
    "normal_case_direct",
    "normal_case_by_orientation",
    "normal_case_from_orientation",
    "normal_plane_projectivity",
    "model_from_normal_case",
    "reconstruct_from_normal_case",
    "output_affine_transform",
    "display_table",
]

#: The two methods of section 3: ``"3.3"`` direct from Z, ``"3.2"`` via the relative orientation.
NORMAL_CASE_METHODS = ("3.3", "3.2")
#: The method used when nothing chooses one (the settings, ``--method``).
DEFAULT_NORMAL_CASE_METHOD = "3.3"

#: Relative size below which a quantity that must be divided by counts as zero.
_SINGULAR = 1e-12
#: Below this ``min(|z10|, |z01|) / max|z|`` the direct normal case is flagged as weak: in a
#: seeded test (0.5 px noise) the vertical parallax then grew to 60–600 × the epipolar residual,
#: against ~1.5 × for a base across G0G1.
WEAK_CONDITIONING = 0.05


# ----------------------------------------------------------------------------------------
# Result objects
# ----------------------------------------------------------------------------------------


@dataclass
class NormalCase:
    """A transformation of both images to the normal case; tests false on failure.

    Attributes
    ----------
    method : str
        ``"3.3"`` (direct, from Z) or ``"3.2"`` (via the relative orientation).
    z_N : float or None
        The single parameter of the normal-case correlation (3.2.1).
    tau_left, tau_right : ndarray (2,) or None
        ``(τ1, τ2)`` of ``T'`` and ``T''`` (3.1.2).
    T_left, T_right : ndarray (3, 3) or None
        ``τ u_N = T u`` (3.1.1), structure (3.1.2).
    uN3_left, uN3_right : ndarray (2,) or None
        Affine coordinates of the image of G3 in the normal case (set when known).
    mu_N : ndarray (3,) or None
        ``(μ_N1, μ_N2, μ_N3)`` of the normal-case bundles (method 3.2 only; equal for both).
    mu_N_right : ndarray (3,) or None
        The same, recomputed from the right centre by (1.3.5) as the paper's check (3.2 only).
    w_left : ndarray (3,) or None
        Homogeneous epipole ``w'_0 = M*_N' y_A`` in the left normal-case image (3.2 only).
    residual : float
        ``‖s Z − T'ᵀ Z_N T''‖ / ‖s Z‖`` for the best scale ``s`` (0 for an exact decomposition;
        only set when ``Z`` was given).
    conditioning : float or None
        Method 3.3: ``min(|z10|, |z01|) / max |z_jk|``. It vanishes when the base meets the
        line G0G1 (no normal case); small values amplify measurement errors.
    warning : str
        Set when ``conditioning`` is below :data:`WEAK_CONDITIONING` (say what to do).
    centre_left, centre_right : ndarray (3,) or (4,) or None
        Method 3.2: the centres of the relative orientation it was built from (the normal-case
        bundles keep them, item f).
    axis_point : ndarray (3,) or None
        ``y_A`` of the bundles (set by :func:`normal_case_of_pair`).
    basic_left, basic_right : ndarray (4, 2) or None
        Pixels of G0..G3 that ``T'``, ``T''`` refer to: the measured basic points moved onto the
        correlation (set by :func:`normal_case_of_pair`).
    A_v_left, A_v_right : ndarray (3, 3) or None
        ``(1, x, y) = A_v (1, u1, u2)`` (1.4.1) of ``basic_left``, ``basic_right``: pixels to the
        affine coordinates that ``T`` acts on.
    basic_points_adjusted_px : float
        Largest move of a basic point onto the correlation [px].
    model : NormalCaseModel or None
        The normal-case bundles (:func:`normal_case_bundles`), ``None`` without ``y_A``. A normal case of
        :func:`normal_case_of_pair` builds them on first access (the solve on every click does not read them;
        the report, the export and ``apdesk solve`` get the same values as an eager build).
    error_code, error_message : str
        Why the normal case could not be built (empty on success).
    """

    method: str
    z_N: float | None = None
    tau_left: np.ndarray | None = None
    tau_right: np.ndarray | None = None
    T_left: np.ndarray | None = None
    T_right: np.ndarray | None = None
    uN3_left: np.ndarray | None = None
    uN3_right: np.ndarray | None = None
    mu_N: np.ndarray | None = None
    mu_N_right: np.ndarray | None = None
    w_left: np.ndarray | None = None
    residual: float = 0.0
    conditioning: float | None = None
    warning: str = ""
    centre_left: np.ndarray | None = None
    centre_right: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    basic_left: np.ndarray | None = None
    basic_right: np.ndarray | None = None
    A_v_left: np.ndarray | None = None
    A_v_right: np.ndarray | None = None
    basic_points_adjusted_px: float = 0.0
    error_code: str = ""
    error_message: str = ""
    _model: "NormalCaseModel | None" = field(default=None, repr=False)
    _model_inputs: tuple | None = field(default=None, repr=False, compare=False)

    def __bool__(self) -> bool:
        return not self.error_code

    @property
    def model(self) -> "NormalCaseModel | None":
        """The normal-case bundles, built from the inputs :func:`normal_case_of_pair` kept, on first access."""
        if self._model_inputs is not None:
            inputs, self._model_inputs = self._model_inputs, None
            self._model = normal_case_bundles(*inputs)
        return self._model

    @model.setter
    def model(self, value: "NormalCaseModel | None") -> None:
        self._model, self._model_inputs = value, None

    def coordinates_of_pixels(self, side: str, xy: np.ndarray) -> np.ndarray:
        """Normal-case affine coordinates ``u_N (N, 2)`` of pixels ``(N, 2)`` of one image (1.4.1, 3.1.3).

        ``τ u_N = T A_v⁻¹ (1, x, y)``; needs ``A_v`` (a normal case of :func:`normal_case_of_pair`).
        Raises ``ValueError`` for points on the vanishing line of ``T``.
        """
        T, A_v = (self.T_left, self.A_v_left) if side == "left" else (self.T_right, self.A_v_right)
        if T is None or A_v is None:
            raise ValueError("this normal case has no pixel frame (A_v)")
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        u = np.column_stack([np.ones(len(xy)), xy]) @ np.linalg.inv(A_v).T
        return normal_case_coordinates(T, u[:, 1:] / u[:, :1])

    def affine_in_frame(self, side: str, u: np.ndarray, A_v: np.ndarray) -> np.ndarray:
        """Affine coordinates ``u (N, 2)`` given for the pixel frame ``A_v`` (1.4.1), in this normal case's frame.

        ``A_v⁻¹_N A_v (1, u1, u2)``: the measured basic points' coordinates carried into those of the basic
        points moved onto the correlation (:func:`normal_case_of_pair`), the frame ``T`` acts on. Unchanged when
        this normal case has no pixel frame of its own.
        """
        own = self.A_v_left if side == "left" else self.A_v_right
        u = np.asarray(u, dtype=float).reshape(-1, 2)
        if own is None:
            return u
        q = np.column_stack([np.ones(len(u)), u]) @ (np.linalg.solve(own, np.asarray(A_v, dtype=float))).T
        return q[:, 1:] / q[:, :1]

    @property
    def Z_N(self) -> np.ndarray | None:
        """The normal-case correlation matrix (3.2.1)."""
        return None if self.z_N is None else normal_case_correlation(self.z_N)


@dataclass
class NormalCaseModel:
    """Relative orientation of the two normal-case bundles (3.3.8–3.3.9).

    Attributes
    ----------
    mu_left, mu_right : ndarray (3,)
        ``(μ_N1, μ_N2, μ_N3)`` with ``μ_N0 = 1``; the normal case requires them equal.
    centre_left_h, centre_right_h : ndarray (4,)
        Projection centres, quasi-homogeneous ``(c0, c1, c2, c3)`` with ``y = c[1:] / c0``;
        scaled to ``c0 = 1`` when finite, to unit norm when at infinity (``c0 = 0``).
    centre_left, centre_right : ndarray (3,) or None
        Affine centres, ``None`` at infinity.
    M_star_left, M_star_right : ndarray (3, 4)
        Core projection matrices (1.2.3) in ``(1, y1, y2, y3)`` coordinates.
    axis_point : ndarray (3,)
        The point ``y_A`` of the epipolar axis used as gauge.
    uN3_left, uN3_right : ndarray (2,)
        Normal-case images of G3.
    error_code, error_message : str
        Why the model could not be built (empty on success).
    """

    mu_left: np.ndarray | None = None
    mu_right: np.ndarray | None = None
    centre_left_h: np.ndarray | None = None
    centre_right_h: np.ndarray | None = None
    centre_left: np.ndarray | None = None
    centre_right: np.ndarray | None = None
    M_star_left: np.ndarray | None = None
    M_star_right: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    uN3_left: np.ndarray | None = None
    uN3_right: np.ndarray | None = None
    error_code: str = ""
    error_message: str = ""

    def __bool__(self) -> bool:
        return not self.error_code

    def as_relative_orientation(self) -> RelativeOrientation:
        """The normal-case bundles as a :class:`RelativeOrientation` (for ``intersect``).

        ``u3`` are the normal-case images of G3; a centre at infinity is passed as ``None``.
        """
        return RelativeOrientation(
            mu_left=self.mu_left, mu_right=self.mu_right, centre_left=self.centre_left,
            centre_right=self.centre_right, M_star_left=self.M_star_left,
            M_star_right=self.M_star_right, axis_point=self.axis_point,
            u3_left=self.uN3_left, u3_right=self.uN3_right)


@dataclass
class DisplayTable:
    """Rectangular display coordinates of a normal-case pair (section 4 item i, E44).

    ``X_left``, ``X_right`` are ``(N, 2)`` arrays ``(X1, X2)`` in display pixels,
    ``parallax = X'2 − X''2`` ``(N,)``, ``shift`` the value added to every ``X''2``.
    """

    X_left: np.ndarray
    X_right: np.ndarray
    parallax: np.ndarray
    shift: float
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------------
# Small helpers
# ----------------------------------------------------------------------------------------


def _as_image_point(u: np.ndarray) -> np.ndarray:
    """``(u1, u2)`` → barycentric ``(u0, u1, u2)``."""
    u = np.asarray(u, dtype=float).reshape(2)
    if not np.all(np.isfinite(u)):
        raise ValueError("the image point must be finite (u1, u2)")
    return np.array([1.0 - u[0] - u[1], u[0], u[1]])


def _as_object_point(y: np.ndarray) -> np.ndarray:
    """Affine ``(y1, y2, y3)`` or quasi-homogeneous ``(c0, c1, c2, c3)`` → barycentric ``Y (4,)``.

    For a quasi-homogeneous point ``Y = (c0 − c1 − c2 − c3, c1, c2, c3)``; a point at
    infinity (``c0 = 0``) has ``ΣY = 0``.
    """
    y = np.asarray(y, dtype=float).ravel()
    if not np.all(np.isfinite(y)) or not np.any(y):
        raise ValueError("an object point must be finite and non-zero")
    if y.size == 3:
        return np.array([1.0 - y.sum(), y[0], y[1], y[2]])
    if y.size == 4:
        return np.array([y[0] - y[1:].sum(), y[1], y[2], y[3]])
    raise ValueError(f"an object point needs 3 affine or 4 homogeneous coordinates, got {y.size}")


def _affine_or_none(c: np.ndarray) -> np.ndarray | None:
    """Affine part of a centre normalised by ``centre_homogeneous_from_M_star`` (None at infinity)."""
    return c[1:].copy() if c[0] == 1.0 else None


def _rows_of(M) -> list:
    """The rows of a 3 × 3 matrix (array or nested sequence) as lists of plain floats."""
    return M.reshape(3, 3).tolist() if isinstance(M, np.ndarray) else [[float(x) for x in row] for row in M]


def _tiny(x: float, scale: float) -> bool:
    return abs(x) <= _SINGULAR * max(scale, 1e-300)


# ----------------------------------------------------------------------------------------
# 3.1 Principles
# ----------------------------------------------------------------------------------------


def normal_case_transform(tau: np.ndarray) -> np.ndarray:
    """``T`` of the normal case from ``(τ1, τ2)``, Eq. (3.1.2).

    ``T = [[1, τ1−1, τ2−1], [0, τ1, 0], [0, 0, τ2]]``; it keeps the images of G0, G1, G2
    and moves the image of G3.
    """
    t1, t2 = np.asarray(tau, dtype=float).reshape(2)
    return np.array([[1.0, t1 - 1.0, t2 - 1.0], [0.0, t1, 0.0], [0.0, 0.0, t2]])


def tau_from_fourth_point(u3: np.ndarray, uN3: np.ndarray) -> np.ndarray:
    """``τ_i = (u30 / u_N30)(u_N3i / u3i)``, Eq. (3.1.2), so that ``T u3 ∝ u_N3``.

    Parameters
    ----------
    u3, uN3 : array (2,)
        Affine coordinates of the image of G3 in the original image and in the normal case.

    Raises
    ------
    ValueError
        If a coordinate of ``u3`` or ``u_N30`` vanishes (restriction a of 1.3 / E09).
    """
    U = _as_image_point(u3)
    UN = _as_image_point(uN3)
    if np.any(np.abs(U[1:]) <= _SINGULAR) or abs(UN[0]) <= _SINGULAR:
        raise ValueError("the image of G3 lies on a line through two basic points: T of (3.1.2) "
                         "is undefined (restriction a); choose G3 off the planes of G0, G1, G2")
    return (U[0] / UN[0]) * UN[1:] / U[1:]


def normal_case_coordinates(T: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Normal-case affine coordinates ``u_N (N, 2)`` of image points ``u (N, 2)``, Eq. (3.1.3).

    ``u_Ni = τ_i u_i / (1 + (τ1−1) u1 + (τ2−1) u2)`` i.e. ``τ u_N = T u`` (3.1.1, 3.3.1).

    Raises
    ------
    ValueError
        Naming the points that ``T`` maps to infinity (they lie on its vanishing line) or
        that have non-finite coordinates.
    """
    u = np.asarray(u, dtype=float).reshape(-1, 2)
    nonfinite = np.flatnonzero(~np.isfinite(u).all(axis=1))
    if nonfinite.size:
        raise ValueError(f"points {nonfinite.tolist()} have non-finite coordinates")
    h = np.column_stack([np.ones(len(u)), u]) @ np.asarray(T, dtype=float).T
    scale = np.abs(h).max(axis=1)
    bad = np.flatnonzero(np.abs(h[:, 0]) <= _SINGULAR * np.maximum(scale, 1e-300))
    if bad.size:
        raise ValueError(f"points {bad.tolist()} lie on the vanishing line of T and go to "
                         "infinity in the normal case")
    return h[:, 1:] / h[:, :1]


def normal_case_correlation(z_N: float) -> np.ndarray:
    """``Z_N = [[0, −1, −z_N], [1, 0, 0], [z_N, 0, 0]]``, Eq. (3.2.1).

    Epipolar lines of the normal case: ``u'_N1 + z_N u'_N2 = u''_N1 + z_N u''_N2`` (3.2.3).
    """
    z = float(z_N)
    return np.array([[0.0, -1.0, -z], [1.0, 0.0, 0.0], [z, 0.0, 0.0]])


def _decomposition_residual(Z, T_left, T_right, z_N) -> float:
    """``min_s ‖s Z − T'ᵀ Z_N T''‖ / ‖T'ᵀ Z_N T''‖`` — 0 when (3.3.3) holds exactly (plain floats).

    ``T'``, ``T''`` of the structure (3.1.2), ``Z_N`` of (3.2.1): ``T'ᵀ Z_N T''`` in closed form.
    """
    zf = [x for row in _rows_of(Z) for x in row]
    (_, p1, p2), _, _ = _rows_of(T_left)  # τ'1 − 1, τ'2 − 1
    (_, q1, q2), _, _ = _rows_of(T_right)
    l1, l2, r1, r2, z = p1 + 1.0, p2 + 1.0, q1 + 1.0, q2 + 1.0, float(z_N)
    # Z_N T'' rows: (0, −τ''1, −z τ''2), (1, τ''1 − 1, τ''2 − 1), (z, z (τ''1 − 1), z (τ''2 − 1)); then T'ᵀ
    n0, n1 = (0.0, -r1, -z * r2), (1.0, q1, q2)
    n2 = (z, z * q1, z * q2)
    m = [*n0, *[p1 * a + l1 * b for a, b in zip(n0, n1)], *[p2 * a + l2 * c for a, c in zip(n0, n2)]]
    s = sum(map(operator.mul, m, zf)) / sum(map(operator.mul, zf, zf))
    return math.sqrt(sum([(s * b - a) ** 2 for a, b in zip(m, zf)])) / math.sqrt(sum(map(operator.mul, m, m)))


# ----------------------------------------------------------------------------------------
# 3.3 Direct method
# ----------------------------------------------------------------------------------------


def _direct_parameters(Z: np.ndarray, tau1_left: float):
    """Solve ``s Z = T'ᵀ Z_N T''`` (3.3.3/3.3.4, E30) for the gauge ``τ'1 = s z10``.

    From the first row and column and positions (1,2), (2,1) of the product (3.3.4):
    ``τ'1 = s z10``, ``τ''1 = −s z01``,
    ``τ'2 = 1 + (z21 + z20 + s z01 z20) / z01``,
    ``τ''2 = 1 + (z12 − (τ'1 − 1) z02) / z10``,
    and ``z_N`` from ``τ'2 z_N = s z20``, ``τ''2 z_N = −s z02`` (3.3.5) in least squares.
    With ``s = 1/z10 = 1`` these are (3.3.5)–(3.3.7) with (3.3.7) inverted (E31).
    """
    (_, z01, z02), (z10, _, z12), (z20, z21, _) = _rows_of(Z)  # plain floats
    s = tau1_left / z10
    t1l = tau1_left
    t1r = -s * z01
    t2l = 1.0 + (z21 + z20 + s * z01 * z20) / z01
    t2r = 1.0 + (z12 - (t1l - 1.0) * z02) / z10
    # τ'2 z_N = s z20 and τ''2 z_N = −s z02 (first column / first row of 3.3.4)
    zN = s * (t2l * z20 - t2r * z02) / (t2l * t2l + t2r * t2r)
    return zN, np.array([t1l, t2l]), np.array([t1r, t2r])


def normal_case_direct(Z: np.ndarray, tau1_left: float | None = None) -> NormalCase:
    """The normal case straight from the correlation matrix, section 3.3.

    Parameters
    ----------
    Z : array (3, 3)
        Correlation ``u'ᵀ Z u'' = 0`` in the affine systems of the basic points, any scale
        and sign (it need not be normalised to ``z10 = 1``).
    tau1_left : float, optional
        Gauge of the one-parameter family of normal cases: the value of ``τ'1``. Default 1,
        the paper's choice (3.3.5). All gauges differ by one projectivity of the normal-case
        plane (E32); whether ``T'``, ``T''`` are regular does not depend on it.

    Returns
    -------
    NormalCase
        ``method="3.3"``; tests false with ``error_code`` when the correlation has no
        normal case keeping G0, G1, G2 fixed.

    Notes
    -----
    ``Z = T'ᵀ Z_N T''`` (3.3.3). The closed forms (ERRATA E30, E31):
    ``τ'1 = 1``, ``τ''1 = −z01``, ``τ'2 = (z01 + z20 + z21 + z01 z20)/z01 = z20/z_N``,
    ``τ''2 = 1 + z12 = −z02/z_N``, ``z_N = −z02/(1 + z12) = z01 z20/(z01 + z20 + z21 + z01 z20)``
    (3.3.5)–(3.3.7), for ``Z`` scaled to ``z10 = 1``. Nothing here involves the epipoles,
    so epipoles at or near infinity are no special case. The decomposition is exact when
    ``Z`` has rank 2 and respects the basic points (``z00 = 0``, ``z01 + z10 + z11 = 0``,
    ``z02 + z20 + z22 = 0``); otherwise ``residual`` reports the misfit.
    """
    Z = np.asarray(Z, dtype=float)
    if Z.shape != (3, 3) or not np.isfinite(Z).all():
        return NormalCase("3.3", error_code="bad_input",
                          error_message="Z must be a finite 3x3 matrix")
    rows = Z.tolist()  # plain floats from here (this runs on every solve)
    nz = math.sqrt(sum([x * x for row in rows for x in row]))
    if nz == 0.0:
        return NormalCase("3.3", error_code="bad_input", error_message="Z is the zero matrix")
    rows = [[x / nz for x in row] for row in rows]
    if _tiny(rows[1][0], 1.0) or _tiny(rows[0][1], 1.0):
        return NormalCase(
            "3.3", error_code="no_normal_case",
            error_message="z10 or z01 vanishes: the epipolar line of G0 is the line G0G1, i.e. the "
            "base meets the line G0G1, so no normal case keeps the basic points G0, G1, G2 fixed "
            "(T' would be singular); choose other basic points")
    gauge = 1.0 if tau1_left is None else float(tau1_left)
    if not np.isfinite(gauge) or gauge == 0.0:
        return NormalCase("3.3", error_code="bad_input",
                          error_message="the gauge tau1_left must be a finite non-zero number")
    zN, tl, tr = _direct_parameters(rows, gauge)
    # singularity of T' or T'' does not depend on the gauge (T_g = H_g T_1, H_g regular)
    taus = (*tl.tolist(), *tr.tolist())
    if min(abs(t) for t in taus) <= 1e-9 or not all(math.isfinite(v) for v in (zN, *taus)):
        return NormalCase("3.3", error_code="no_normal_case",
                          error_message="tau'2 or tau''2 vanishes: T' or T'' of (3.1.2) would be "
                          "singular, so the correlation has no regular normal case keeping G0, G1, "
                          "G2 fixed; choose other basic points")
    T_left, T_right = normal_case_transform(tl), normal_case_transform(tr)
    conditioning = float(min(abs(rows[1][0]), abs(rows[0][1])) / max(abs(x) for row in rows for x in row))
    warning = ""
    if conditioning < WEAK_CONDITIONING:
        warning = ("the base nearly meets the line G0G1 (epipolar lines nearly parallel to G0G1): "
                   "the normal case amplifies measurement errors — choose basic points with G0G1 "
                   "across the base direction")
    return NormalCase("3.3", z_N=float(zN), tau_left=tl, tau_right=tr, T_left=T_left,
                      T_right=T_right, residual=_decomposition_residual(rows, T_left, T_right, zN),
                      conditioning=conditioning, warning=warning)


# ----------------------------------------------------------------------------------------
# 3.2 Method via the relative orientation
# ----------------------------------------------------------------------------------------


def _mu_from_barycentric(Y: np.ndarray, U3: np.ndarray) -> np.ndarray:
    """``(μ1, μ2, μ3)`` (``μ0 = 1``) from a barycentric centre ``Y (4,)`` and ``U3 (3,)``, Eq. (1.3.5).

    ``μ_i = u3i y00 / (u30 y0i)`` (i = 1, 2), ``μ3 = −y00 / (u30 y03)``; in barycentric form
    ``μ_i ∝ u3i / Y_i``, ``μ3 ∝ −1/Y3``, so a centre at infinity is allowed (unlike the
    affine ``projective.mu_from_centre``). Raises ``ValueError`` when the centre lies on a
    face plane of the basic tetrahedron (restriction b, E09) or ``u30 = 0``.
    """
    if np.any(np.abs(Y) <= _SINGULAR * np.abs(Y).max()) or abs(U3[0]) <= _SINGULAR:
        raise ValueError("the projection centre lies on a plane through three basic points "
                         "(restriction b): μ of (1.3.5) is undefined")
    return np.array([U3[1] * Y[0] / (U3[0] * Y[1]), U3[2] * Y[0] / (U3[0] * Y[2]),
                     -Y[0] / (U3[0] * Y[3])])


def normal_case_by_orientation(centre_left: np.ndarray, centre_right: np.ndarray,
                               u3_left: np.ndarray, u3_right: np.ndarray,
                               axis_point: np.ndarray | None = None) -> NormalCase:
    """The normal case of section 3.2, from the relative orientation.

    Parameters
    ----------
    centre_left, centre_right : array (3,) affine or (4,) quasi-homogeneous
        Projection centres ``y'0``, ``y''0`` of the relative orientation (2.3.0–2.3.3 / 2.4).
    u3_left, u3_right : array (2,)
        Affine image coordinates of G3 in the original images.
    axis_point : array (3,) or (4,), optional
        A point ``y_A`` of the epipolar axis (base) other than ``y'0``; default ``y''0``.
        Only the base direction matters; the paper's ``y_A`` reproduces its ``w'0`` (item f).

    Returns
    -------
    NormalCase
        ``method="3.2"`` with ``mu_N`` (equal in both images), ``w_left``, ``uN3_left``,
        ``uN3_right`` and ``T'``, ``T''`` of (3.1.2).

    Notes
    -----
    1. ``u'_N31 = u'_31`` (assumption of 3.2).
    2. ``u'_N32`` from (3.2.7): the axis point must project to infinity in ``P'_N``,
       ``y_A0 + y_A1 μ1 + y_A2 μ2 + y_A3 μ3 = 0`` (3.2.5) with the ``μ`` of (1.3.5).
    3. ``μ_N`` from the left centre and ``u'_N3`` (1.3.5); ``μ''_N = μ'_N``.
    4. ``u''_N3`` from (3.2.6)/(3.2.8) (ERRATA E29: these are the coordinates of G''3),
       here in the equivalent barycentric form ``U''_N3 ∝ (Y''0, μ1 Y''1, μ2 Y''2)``.
    5. ``w'0 = M*'_N y_A = (0, y_A1 μ1 + y_A3 u'_N31 μ3, y_A2 μ2 + y_A3 u'_N32 μ3)`` and
       ``z_N = −w'01 / w'02`` (3.2.9).
    6. ``T'``, ``T''`` by (3.1.2) from ``u3`` and ``u_N3``.
    """
    try:
        Yl = _as_object_point(centre_left)
        Yr = _as_object_point(centre_right)
        YA = _as_object_point(centre_right if axis_point is None else axis_point)
        U3l = _as_image_point(u3_left)
        _as_image_point(u3_right)
    except ValueError as exc:
        return NormalCase("3.2", error_code="bad_input", error_message=str(exc))
    for name, Y in (("left", Yl), ("right", Yr)):
        if np.any(np.abs(Y) <= _SINGULAR * np.abs(Y).max()):
            return NormalCase("3.2", error_code="centre_on_basic_plane",
                              error_message=f"the {name} centre lies on a plane through three "
                              "basic points (restriction b): move the basic points or the camera")
    # (3.2.7): (1 − a − b) c0 + a c1 + b c2 = c3 with c_j = Y_Aj / Y'_j, a = u'_N31
    c = YA / Yl
    a = U3l[1]
    if _tiny(c[2] - c[0], np.abs(c).max()):
        return NormalCase("3.2", error_code="no_normal_case",
                          error_message="(3.2.7) does not fix u'N32 (its coefficient "
                          "y_A2 y'00/y'02 - y_A0 vanishes): with u'N31 = u'31 the normal-case plane "
                          "cannot be made parallel to the base; choose other basic points")
    b = (c[3] - c[0] - a * (c[1] - c[0])) / (c[2] - c[0])
    uN3_left = np.array([a, b])
    try:
        mu = _mu_from_barycentric(Yl, _as_image_point(uN3_left))
    except ValueError as exc:
        return NormalCase("3.2", error_code="no_normal_case", error_message=str(exc))
    # (3.2.8) in barycentric form: U''_N3 ∝ (μ0 Y''0, μ1 Y''1, μ2 Y''2)
    Ur = np.array([Yr[0], mu[0] * Yr[1], mu[1] * Yr[2]])
    if _tiny(Ur.sum(), np.abs(Ur).max()):
        return NormalCase("3.2", error_code="no_normal_case",
                          error_message="the image of G3 goes to infinity in the right normal case")
    uN3_right = Ur[1:] / Ur.sum()
    # (3.2.9): the epipole at infinity of P'_N
    yA = np.array([YA.sum(), YA[1], YA[2], YA[3]])
    w = M_star_from_mu(mu, uN3_left) @ yA
    if _tiny(w[2], np.linalg.norm(w)):
        return NormalCase("3.2", error_code="no_normal_case",
                          error_message="w'02 = 0: the normal-case epipolar lines are parallel to "
                          "G0G1 (z_N infinite); choose other basic points")
    zN = -w[1] / w[2]
    try:
        mu_right = _mu_from_barycentric(Yr, _as_image_point(uN3_right))
        tl = tau_from_fourth_point(u3_left, uN3_left)
        tr = tau_from_fourth_point(u3_right, uN3_right)
    except ValueError as exc:
        return NormalCase("3.2", error_code="no_normal_case", error_message=str(exc))
    return NormalCase("3.2", z_N=float(zN), tau_left=tl, tau_right=tr,
                      T_left=normal_case_transform(tl), T_right=normal_case_transform(tr),
                      uN3_left=uN3_left, uN3_right=uN3_right, mu_N=mu, mu_N_right=mu_right,
                      w_left=w, centre_left=np.asarray(centre_left, dtype=float).ravel(),
                      centre_right=np.asarray(centre_right, dtype=float).ravel())


def normal_case_from_orientation(ro) -> NormalCase:
    """Method 3.2 for a :class:`~apdesk.core.relative_orientation.RelativeOrientation`.

    Uses its centres, images of G3 and axis point; see :func:`normal_case_by_orientation`.
    """
    return normal_case_by_orientation(ro.centre_left, ro.centre_right, ro.u3_left, ro.u3_right,
                                      ro.axis_point)


def normal_plane_projectivity(first: NormalCase, second: NormalCase) -> tuple[np.ndarray, float]:
    """The one projectivity ``H`` of the normal-case plane with ``T_second ∝ H T_first`` (E32).

    Returns
    -------
    H : ndarray (3, 3)
        Scaled to ``h00 = 1``; it has the structure (3.1.2) (it fixes G0, G1, G2).
    mismatch : float
        Relative difference between ``H`` computed from the left and from the right image
        (0 when one ``H`` serves both, as ERRATA E32 states).
    """
    Hl = second.T_left @ np.linalg.inv(first.T_left)
    Hr = second.T_right @ np.linalg.inv(first.T_right)
    Hl, Hr = Hl / Hl[0, 0], Hr / Hr[0, 0]
    return Hl, float(np.linalg.norm(Hl - Hr) / np.linalg.norm(Hl))


# ----------------------------------------------------------------------------------------
# 3.3 Relative orientation and model in the normal case (3.3.8, 3.3.9)
# ----------------------------------------------------------------------------------------


def _normal_conditions(Y: np.ndarray, uN3: np.ndarray, z_N: float) -> np.ndarray:
    """Rows of the conditions on ``(1, μ1, μ2, μ3)`` that ``Y`` projects to ``w = (0, −z_N, 1)``.

    ``Σ μ_j Y_j = 0`` (first row of (2.3.0) equals 0, 3.2.5) and ``n1 + z_N n2 = 0`` with
    ``n_i = μ_i Y_i + u_N3i μ3 Y3`` (the epipole lies on ``h_N0 = (0, 1, z_N)``, 3.2.9).
    """
    return np.array([
        [Y[0], Y[1], Y[2], Y[3]],
        [0.0, Y[1], z_N * Y[2], (uN3[0] + z_N * uN3[1]) * Y[3]],
    ])


def model_from_normal_case(z_N: float, uN3_left: np.ndarray, uN3_right: np.ndarray,
                           axis_point: np.ndarray) -> NormalCaseModel:
    """Relative orientation of the normal-case bundles, Eqs. (3.3.8)–(3.3.9).

    Parameters
    ----------
    z_N : float
        Normal-case parameter (3.2.1).
    uN3_left, uN3_right : array (2,)
        Images of G3 in the normal case (``T u3`` by 3.1.3).
    axis_point : array (3,)
        The point ``y_A`` of the epipolar axis (gauge, as in 2.4); ``μ'_N1 = μ'_N2``.

    Returns
    -------
    NormalCaseModel
        ``μ'_N``, ``μ''_N`` (equal in the normal case), the centres (homogeneous, valid at
        infinity) and the core matrices ``M*``.

    Notes
    -----
    The epipoles of the normal case are ``w = (0, −z_N, 1)`` in both images (at infinity).
    The conditions "``M*(μ) y ∝ w``" for ``y = y_A`` (left, with ``μ1 = μ2``) and for
    ``y = y_A, y'0`` (right) are linear in ``(1, μ1, μ2, μ3)`` and are solved as null vectors.
    For the left bundle this is exactly (3.3.8):
    ``μ'_N1 = μ'_N2 = −y_A0 y_A3 (u_N31 + z_N u_N32)/D'_N``, ``μ'_N3 = y_A0 (y_A1 + z_N y_A2)/D'_N``,
    ``D'_N = y_A3 {(y_A1 + y_A2)(u_N31 + z_N u_N32) − y_A1 − z_N y_A2}``; for the right it
    is (3.3.9) without its divisions by ``y_A1 y_A2 (z_N − 1)`` (ERRATA guide item 4).
    Centres from (1.3.4), ``Y_i ∝ u_N3i/μ_i``, ``Y3 ∝ −1/μ3``.
    """
    try:
        YA = _as_object_point(axis_point)
        _as_image_point(uN3_left)
        _as_image_point(uN3_right)
    except ValueError as exc:
        return NormalCaseModel(error_code="bad_input", error_message=str(exc))
    if not np.isfinite(z_N):
        return NormalCaseModel(error_code="bad_input", error_message="z_N must be finite")
    uN3_left = np.asarray(uN3_left, dtype=float).reshape(2)
    uN3_right = np.asarray(uN3_right, dtype=float).reshape(2)
    # left bundle, μ1 = μ2: columns (1, μ1 + μ2 merged, μ3)
    rows = _normal_conditions(YA, uN3_left, z_N)
    A = np.column_stack([rows[:, 0], rows[:, 1] + rows[:, 2], rows[:, 3]])
    _, s_A, vt_A = np.linalg.svd(A)  # one SVD: its null vector and its rank test
    v = vt_A[-1]
    if s_A[1] <= _SINGULAR * np.abs(A).max() or _tiny(v[0], 1.0):
        return NormalCaseModel(error_code="bad_axis_point",
                               error_message="D'_N of (3.3.8) vanishes: the axis point y_A lies in "
                               "the plane G0 G1 G2 (y_A3 = 0) or on the e3 axis; choose another y_A")
    mu_left = np.array([v[1], v[1], v[2]]) / v[0]
    if np.any(np.abs(mu_left) <= _SINGULAR):
        return NormalCaseModel(error_code="bad_axis_point",
                               error_message="a μ'_N vanishes for this axis point; choose another y_A")
    M_left = M_star_from_mu(mu_left, uN3_left)
    c_left = centre_homogeneous_from_M_star(M_left)
    # right bundle: y_A and y'0 both project to the epipole
    Yl = _as_object_point(c_left)
    B = np.vstack([_normal_conditions(YA, uN3_right, z_N), _normal_conditions(Yl, uN3_right, z_N)])
    B = B / np.linalg.norm(B, axis=1, keepdims=True)
    _, s, vt_B = np.linalg.svd(B)
    v = vt_B[-1]
    if s[2] <= 1e-10 * s[0] or _tiny(v[0], 1.0):
        return NormalCaseModel(error_code="degenerate_right_bundle",
                               error_message="the right normal-case bundle is not determined: the "
                               "axis point y_A coincides with the left centre or lies on the e3 axis")
    mu_right = v[1:] / v[0]
    if np.any(np.abs(mu_right) <= _SINGULAR):
        return NormalCaseModel(error_code="degenerate_right_bundle",
                               error_message="a μ''_N vanishes: the right centre lies on a plane "
                               "through three basic points")
    M_right = M_star_from_mu(mu_right, uN3_right)
    c_right = centre_homogeneous_from_M_star(M_right)
    return NormalCaseModel(mu_left=mu_left, mu_right=mu_right, centre_left_h=c_left,
                           centre_right_h=c_right, centre_left=_affine_or_none(c_left),
                           centre_right=_affine_or_none(c_right),
                           M_star_left=M_left, M_star_right=M_right,
                           axis_point=np.asarray(axis_point, dtype=float).ravel()[-3:],
                           uN3_left=uN3_left, uN3_right=uN3_right)


def reconstruct_from_normal_case(model: NormalCaseModel, uN_left: np.ndarray,
                                 uN_right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relative model ``ȳ (N, 3)`` from normal-case coordinates by (2.3.4), least squares.

    Delegates to :func:`apdesk.core.relative_orientation.intersect` with the normal-case
    bundles of ``model`` (3.3, last paragraph: "the reconstruction itself follows from the
    application of equations (2.3.4)"). Returns ``(y_bar (N, 3), residual (N,))``.
    """
    return intersect(model.as_relative_orientation(), uN_left, uN_right)


def normal_case_bundles(nc: NormalCase, u3_left: np.ndarray, u3_right: np.ndarray,
                        axis_point: np.ndarray) -> NormalCaseModel:
    """The two projective bundles of a normal case: its relative orientation, for reconstruction.

    Parameters
    ----------
    nc : NormalCase
        A successful normal case of either method.
    u3_left, u3_right : array (2,)
        Affine image coordinates of G3 in the frame ``nc.T`` acts on.
    axis_point : array (3,)
        ``y_A`` (the gauge of 2.4, the one of the relative orientation).

    Returns
    -------
    NormalCaseModel
        Method 3.2 (section 3.2, item f): the bundles keep the centres of the relative orientation
        (``P'_N`` has the centre of ``P'``, ``P''_N`` that of ``P''``) with ``μ'_N = μ''_N`` of
        (1.3.5) and ``M*_N`` of (1.2.3) from ``u_N3``; reconstruction by (2.3.4) then gives *the*
        relative model of item e (item h: "exactly equivalent to those of direct reconstruction").
        Method 3.3 (item i): the bundles of (3.3.8)–(3.3.9) (:func:`model_from_normal_case`), a
        model projectively equivalent to item e (ERRATA guide item 8). Tests false with a reason.
    """
    if not nc:
        return NormalCaseModel(error_code=nc.error_code or "no_normal_case", error_message=nc.error_message)
    try:
        uN3_left = normal_case_coordinates(nc.T_left, np.asarray(u3_left, dtype=float)[None])[0]
        uN3_right = normal_case_coordinates(nc.T_right, np.asarray(u3_right, dtype=float)[None])[0]
    except ValueError as exc:
        return NormalCaseModel(error_code="bad_input", error_message=f"G3 in the normal case: {exc}")
    axis = np.asarray(axis_point, dtype=float).ravel()[-3:]
    if nc.method != "3.2":
        return model_from_normal_case(nc.z_N, uN3_left, uN3_right, axis)
    if nc.mu_N is None or nc.centre_left is None or nc.centre_right is None:
        return NormalCaseModel(error_code="bad_input",
                               error_message="the 3.2 normal case carries no centres or mu_N")
    mu = np.asarray(nc.mu_N, dtype=float)
    mu_right = np.asarray(nc.mu_N if nc.mu_N_right is None else nc.mu_N_right, dtype=float)
    M_left, M_right = M_star_from_mu(mu, uN3_left), M_star_from_mu(mu_right, uN3_right)
    c_left, c_right = centre_homogeneous_from_M_star(M_left), centre_homogeneous_from_M_star(M_right)
    return NormalCaseModel(mu_left=mu, mu_right=mu_right, centre_left_h=c_left, centre_right_h=c_right,
                           centre_left=_affine_or_none(c_left), centre_right=_affine_or_none(c_right),
                           M_star_left=M_left, M_star_right=M_right, axis_point=axis,
                           uN3_left=uN3_left, uN3_right=uN3_right)


def _pixel_frame(g: np.ndarray) -> np.ndarray:
    """``A_v`` (3, 3) of (1.4.1) from G0, G1, G2 (rows of ``g``), in plain floats.

    The matrix of :func:`apdesk.core.affine.image_affine_transform` and its refusal of collinear points
    (``|det| ≤ DEGENERATE_FRAME_TOLERANCE · ‖g1 − g0‖ ‖g2 − g0‖``), without its array round trips: this
    runs on every solve.
    """
    (x0, y0), (x1, y1), (x2, y2) = np.asarray(g, dtype=float)[:3].tolist()
    a1x, a1y, a2x, a2y = x1 - x0, y1 - y0, x2 - x0, y2 - y0
    scale = max(math.hypot(a1x, a1y), 1e-300) * max(math.hypot(a2x, a2y), 1e-300)
    if not math.isfinite(scale) or abs(a1x * a2y - a2x * a1y) <= DEGENERATE_FRAME_TOLERANCE * scale:
        raise ValueError("the basic points are collinear; they do not define an affine frame")
    return np.array([[1.0, 0.0, 0.0], [x0, a1x, a2x], [y0, a1y, a2y]])


def frame_and_u3_from_basic_points(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A_v`` (3, 3) of (1.4.1) from G0, G1, G2 and the affine image ``u3`` (2,) of G3 in it.

    ``g`` (4, 2): pixels of G0..G3 (rows). ``A_v`` as :func:`_pixel_frame` (refusing collinear points); ``u3`` solves
    ``(1, x3, y3) = A_v (1, u31, u32)`` by Cramer's rule (the frame's 2 × 2 part), in plain floats.
    """
    A_v = _pixel_frame(g)
    (x0, y0), _, _, (x3, y3) = g[:4].tolist()
    (_, a1x, a2x), (_, a1y, a2y) = A_v[1:].tolist()
    det = a1x * a2y - a2x * a1y
    dx, dy = x3 - x0, y3 - y0
    return A_v, np.array([(a2y * dx - a2x * dy) / det, (a1x * dy - a1y * dx) / det])


def normal_case_of_pair(F: np.ndarray, basic_left: np.ndarray, basic_right: np.ndarray,
                        method: str = DEFAULT_NORMAL_CASE_METHOD,
                        axis_point: np.ndarray | None = None) -> NormalCase:
    """The normal case of a solved pair, by either method, with its pixel frame and its bundles.

    Parameters
    ----------
    F : array (3, 3)
        Pixel correlation ``[xl, yl, 1] F [xr, yr, 1]ᵀ = 0`` (rank 2, e.g. least squares).
    basic_left, basic_right : array (4, 2)
        Measured pixels of G0, G1, G2, G3 in the left and right image.
    method : {"3.3", "3.2"}
        3.3: :func:`normal_case_direct`; 3.2: the relative orientation (2.4) for ``axis_point``,
        then :func:`normal_case_by_orientation`.
    axis_point : array (3,), optional
        ``y_A``; needed for 3.2 and for the bundles (``nc.model``; ``None`` without it).

    Returns
    -------
    NormalCase
        With ``basic_left``, ``basic_right``, ``A_v_left``, ``A_v_right``,
        ``basic_points_adjusted_px``, ``axis_point`` and ``model`` set; tests false with a reason.

    Notes
    -----
    ``T`` of (3.1.2) keeps the images of G0, G1, G2 and moves G3 to its normal-case image; that is
    exact only for basic points that satisfy the correlation, and a least-squares ``F`` leaves them
    residuals. So the basic points are first moved onto ``F`` (the nearest pairs satisfying it,
    iterated Sampson correction, :func:`apdesk.core.correlation.basic_points_on_correlation`;
    sub-pixel, by about their epipolar residual) and ``Z = A'_vᵀ Sᵀ F S A''_v`` (2.1.4) is taken in
    that frame: then ``Z`` decomposes exactly (3.3.3) and the rows of the normal case follow ``F``, so
    the vertical parallax of the measured points is their epipolar residual and no more. For exact
    data (the paper's example) the move is zero and the figures are the paper's. This is the one
    normal case of a pair: ``apdesk solve`` reports it and the export resamples with it.
    """
    if method not in NORMAL_CASE_METHODS:
        return NormalCase(str(method), error_code="bad_input",
                          error_message=f"the normal-case method must be '3.3' or '3.2', got {method!r}")
    try:
        F = np.asarray(F, dtype=float).reshape(3, 3)
        gl = np.asarray(basic_left, dtype=float).reshape(-1, 2)
        gr = np.asarray(basic_right, dtype=float).reshape(-1, 2)
        if len(gl) < 4 or len(gr) < 4 or not (np.isfinite(F).all() and np.isfinite(gl).all()
                                              and np.isfinite(gr).all()):
            raise ValueError("F and G0..G3 in both images must be given as finite numbers")
        gl_fit, gr_fit = basic_points_on_correlation(F, gl[:4], gr[:4])
        A_v_left, u3_left = frame_and_u3_from_basic_points(gl_fit)
        A_v_right, u3_right = frame_and_u3_from_basic_points(gr_fit)
        Z = correlation_from_fundamental(F, A_v_left, A_v_right)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return NormalCase(method, error_code="bad_input", error_message=f"the basic points: {exc}")
    axis = None if axis_point is None else np.asarray(axis_point, dtype=float).reshape(3)
    if method == "3.3":
        nc = normal_case_direct(Z)
    elif axis is None:
        return NormalCase(method, error_code="bad_input",
                          error_message="method 3.2 needs the axis point y_A of the relative orientation")
    else:
        try:
            ro = relative_orientation(*epipoles_from_correlation(Z), u3_left, u3_right, axis)
        except (RelativeOrientationError, ValueError, np.linalg.LinAlgError) as exc:
            return NormalCase(method, error_code="relative_orientation_failed",
                              error_message=f"the relative orientation failed: {getattr(exc, 'message', exc)}")
        nc = normal_case_by_orientation(ro.centre_left, ro.centre_right, u3_left, u3_right, axis)
        if nc:
            nc.residual = _decomposition_residual(Z, nc.T_left, nc.T_right, nc.z_N)
    nc.basic_left, nc.basic_right, nc.A_v_left, nc.A_v_right = gl_fit, gr_fit, A_v_left, A_v_right
    nc.basic_points_adjusted_px = float(np.abs(np.concatenate((gl_fit - gl[:4], gr_fit - gr[:4]))).max())
    nc.axis_point = axis
    if nc and axis is not None:
        # built on first access of nc.model, from a snapshot of this normal case (later edits of nc do not leak in)
        nc._model_inputs = (copy.copy(nc), u3_left, u3_right, axis)
    return nc


# ----------------------------------------------------------------------------------------
# 3.4 Output images
# ----------------------------------------------------------------------------------------


def output_affine_transform(z_N: float, tau: np.ndarray, frame: str = "paper") -> np.ndarray:
    """Affine transformation ``x = A u_N`` to a rectangular output frame, Eq. (3.4.1).

    Parameters
    ----------
    z_N : float
    tau : array (2,)
        ``(τ1, τ2)`` of the image's ``T``.
    frame : {"paper", "vanishing_line"}
        ``"paper"``: the line family ``g_N = (τ1−1) u1 + (τ2−1) u2`` of 3.4, so
        ``a21 = (τ1−1)/(τ2−1)`` (3.4.1; the paper's numbers). ``"vanishing_line"``: the true
        direction of the vanishing line of ``T`` (first row of ``T⁻¹``, ERRATA E35),
        ``a21 = (1/τ1 − 1)/(1/τ2 − 1)``.

    Returns
    -------
    A : ndarray (3, 3)
        ``[[1, 0, 0], [0, 1, z_N], [0, a21, 1]]``. ``x1 = u_N1 + z_N u_N2`` is the same in
        both images for homologous points (3.2.3): no vertical parallax. When the chosen
        family is undefined or parallel to the epipolar lines (``τ2 = 1`` or ``δ = 0`` of
        Table 3.4) ``a21 = 0`` is used, which keeps ``A`` regular.
    """
    t1, t2 = np.asarray(tau, dtype=float).reshape(2)
    if frame == "paper":
        num, den = t1 - 1.0, t2 - 1.0
    elif frame == "vanishing_line":
        num, den = 1.0 / t1 - 1.0, 1.0 / t2 - 1.0
    else:
        raise ValueError(f"unknown frame {frame!r}; use 'paper' or 'vanishing_line'")
    a21 = 0.0
    if abs(den) > 1e-12 * max(1.0, abs(num)):
        a21 = num / den
        if abs(1.0 - z_N * a21) <= 1e-9:  # δ = 0: family parallel to the epipolar lines
            a21 = 0.0
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, float(z_N)], [0.0, a21, 1.0]])


def display_table(A_left: np.ndarray, A_right: np.ndarray, uN_left: np.ndarray,
                  uN_right: np.ndarray, offset: float = 100.0, scale: float = 256.0,
                  shift: float | None = None) -> DisplayTable:
    """Display coordinates of a normal-case pair as in section 4 item i (ERRATA E44).

    ``X = offset + scale · x`` with ``x = A u_N`` (3.4.1); the paper's 512 × 512 field uses
    ``offset = 100``, ``scale = 256`` (G0 at (100, 100), G1 at X1 = 356). ``shift`` is added
    to every ``X''2``; by default it is the value that makes the mean parallax zero
    (45.70 in the example, E44). Parallax ``d = X'2 − X''2``.
    """
    def to_x(A, u):
        u = np.asarray(u, dtype=float).reshape(-1, 2)
        return (np.column_stack([np.ones(len(u)), u]) @ A.T)[:, 1:]

    Xl = offset + scale * to_x(A_left, uN_left)
    Xr = offset + scale * to_x(A_right, uN_right)
    if shift is None:
        shift = float(np.mean(Xl[:, 1] - Xr[:, 1])) if len(Xl) else 0.0
    Xr[:, 1] += shift
    return DisplayTable(X_left=Xl, X_right=Xr, parallax=Xl[:, 1] - Xr[:, 1], shift=float(shift))
