"""Model and object points from the normal case and the x-parallax (Brandstätter 1996, sections 3.4 and 1.5).

In the normal case every epipolar line is a row: homologous points share ``x1 = u_N1 + z_N u_N2`` (the normal
case condition (3.2.3), kept by the output frame of (3.4.1): ``x'1 = x''1``, "no vertical parallax"). What is
left between the two images is the horizontal parallax of section 4 item i, ``p = x'2 − x''2``. In the output
pixels of an exported pair (``(1, col, row) ∝ M (1, u_N1, u_N2)``, rows the common epipolar coordinate) this
reads — *the parallax equation* used throughout this module::

    row'' = row',    col'' = col' − p                                          (3.4.1 with 3.2.3)

A left pixel and its parallax fix the right pixel, so the model point ``ȳ`` is a function of ``(col, row, p)``;
it follows from the two normal-case bundles by spatial intersection (2.3.4) (:func:`model_from_parallax`).

That function is itself a regular 3-D projectivity ``(1, ȳ) ∝ Q (1, col, row, p)``: two bundles whose
correlation is that of the normal case are projectively equivalent to the canonical pair ``[I | 0]``,
``[I | −e_col]``, which images ``(1, col, row, p)`` at ``(col, row)`` and ``(col − p, row)``. So ``Q`` is
fixed by five points, found here by least squares (1.5, :func:`apdesk.core.projectivity.projectivity_least_squares`)
from the corners of a box in ``(col, row, p)`` intersected by (2.3.4), and every pixel of a dense disparity map
costs a 4 × 4 product (:class:`ParallaxModel`). With ≥ 5 control points the model → object projectivity of
1.5 (:func:`apdesk.core.object_transform.object_from_model`) is composed with it: ``(1, X, Y, Z) ∝ M*·Q (1, col,
row, p)``.

Conventions (:mod:`apdesk.core.conventions`): 1-first quasi-homogeneous vectors; output pixels with integer =
pixel centre; ``p`` in output pixels (left column minus right column, as OpenCV's disparity).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from apdesk.core.normal_case import NormalCaseModel, reconstruct_from_normal_case
from apdesk.core.object_transform import ObjectTransform, object_from_model
from apdesk.core.projectivity import apply_projectivity, projectivity_least_squares

__all__ = [
    "ParallaxModel",
    "normal_case_from_output_pixels",
    "right_pixels_from_parallax",
    "parallax_from_output_pixels",
    "model_from_output_pixels",
    "model_from_parallax",
    "parallax_model",
    "parallax_model_with_control",
]

#: Largest rms (relative to the box size in model units) of the Q fit accepted as exact.
_FIT_TOLERANCE = 1e-6


@dataclass
class ParallaxModel:
    """Points from output pixels and x-parallax: ``(1, ȳ) ∝ Q (1, col, row, p)``; tests false on failure.

    Attributes
    ----------
    Q : ndarray (4, 4) or None
        Model from left output pixel and parallax (see the module docstring), 1-first.
    object_transform : ObjectTransform or None
        The model → object projectivity of 1.5 (set by :func:`parallax_model_with_control`).
    fit_rms : float
        rms of the fit of ``Q`` to the intersected box corners, in model units (≈ 1e-12 for exact data).
    error_code, error_message : str
        Why the model could not be built (empty on success).
    """

    Q: np.ndarray | None = None
    object_transform: ObjectTransform | None = None
    fit_rms: float = 0.0
    error_code: str = ""
    error_message: str = ""

    def __bool__(self) -> bool:
        return not self.error_code

    @property
    def frame(self) -> str:
        """``"object"`` when a model → object projectivity is attached, else ``"model"``."""
        return "object" if self.object_transform else "model"

    @property
    def matrix(self) -> np.ndarray:
        """``(1, point) ∝ matrix (1, col, row, p)`` in :attr:`frame`: ``M*·Q`` (1.5.1) or ``Q``."""
        if self.Q is None:
            raise ValueError(self.error_message or "no parallax model")
        return self.object_transform.M_star @ self.Q if self.object_transform else self.Q

    def points_of_rows(self, parallax: np.ndarray, row0: int, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points ``(N, 3)`` in :attr:`frame` of the ``valid`` pixels of a parallax raster's rows, and their flat indices.

        ``parallax`` ``(r, w)`` holds ``p`` of the left output pixels ``(col, row0 + i)``; ``valid`` ``(r, w)`` bool
        selects the pixels. The same projectivity as :meth:`points`, evaluated row-wise without a per-point design
        matrix: ``h_k = (m_k0 + m_k2 row) + m_k1 col + m_k3 p`` (1-first), ``point = h[1:] / h_0``. Points at
        infinity come back non-finite.
        """
        m = self.matrix
        r, w = parallax.shape
        rows = np.arange(row0, row0 + r, dtype=np.float64)[:, None]
        cols = np.arange(w, dtype=np.float64)[None, :]
        p = parallax[valid].astype(np.float64)
        flat = np.flatnonzero(valid)
        h = [((m[k, 0] + m[k, 2] * rows) + m[k, 1] * cols)[valid] + m[k, 3] * p for k in range(4)]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / h[0]
            xyz = np.empty((len(p), 3))
            for k in range(3):
                np.multiply(h[k + 1], inv, out=xyz[:, k])
        return xyz, flat

    def model_points(self, xy_left: np.ndarray, parallax: np.ndarray) -> np.ndarray:
        """Model points ``ȳ (N, 3)`` of left output pixels ``(N, 2)`` with parallaxes ``(N,)``; ``inf`` at infinity."""
        if self.Q is None:
            raise ValueError(self.error_message or "no parallax model")
        return apply_projectivity(self.Q, _stack(xy_left, parallax))

    def points(self, xy_left: np.ndarray, parallax: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` in :attr:`frame` (object X, Y, Z with control, else model ``ȳ``); ``inf`` at infinity."""
        return apply_projectivity(self.matrix, _stack(xy_left, parallax))

    def parallax_of_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inverse: left output pixels ``(N, 2)`` and parallaxes ``(N,)`` of points ``(N, 3)`` in :attr:`frame`."""
        q = apply_projectivity(np.linalg.inv(self.matrix), np.asarray(points, float).reshape(-1, 3))
        return q[:, :2], q[:, 2]

    def height_per_parallax(self, xy_left: np.ndarray, parallax: np.ndarray) -> np.ndarray:
        """``∂(third coordinate)/∂p`` ``(N,)`` at the given pixels (object Z per pixel of parallax with control).

        Exact derivative of the projectivity: with ``h = matrix (1, col, row, p)``,
        ``∂(h3/h0)/∂p = (m3p h0 − h3 m0p) / h0²``.
        """
        h = _stack(xy_left, parallax)
        h = np.column_stack([np.ones(len(h)), h]) @ self.matrix.T
        m = self.matrix
        with np.errstate(divide="ignore", invalid="ignore"):
            return (m[3, 3] * h[:, 0] - h[:, 3] * m[0, 3]) / h[:, 0] ** 2


def _stack(xy: np.ndarray, parallax: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, float).reshape(-1, 2)
    return np.column_stack([xy, np.asarray(parallax, float).reshape(len(xy))])


def normal_case_from_output_pixels(M: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Normal-case affine coordinates ``u_N (N, 2)`` of output pixels ``xy (N, 2)``: the inverse of (3.4.1).

    ``(1, col, row) ∝ M (1, u_N1, u_N2)`` with ``M`` the output frame of one image (the paper's ``A`` of
    (3.4.1) scaled to pixels, possibly with the common projective correction); 1-first.
    """
    xy = np.asarray(xy, float).reshape(-1, 2)
    q = np.column_stack([np.ones(len(xy)), xy]) @ np.linalg.inv(np.asarray(M, float)).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[:, 1:] / q[:, :1]


def right_pixels_from_parallax(xy_left: np.ndarray, parallax: np.ndarray) -> np.ndarray:
    """The parallax equation (3.4.1 with 3.2.3): ``(col'', row'') = (col' − p, row')`` ``(N, 2)``."""
    xy = np.asarray(xy_left, float).reshape(-1, 2)
    return np.column_stack([xy[:, 0] - np.asarray(parallax, float).reshape(len(xy)), xy[:, 1]])


def parallax_from_output_pixels(xy_left: np.ndarray, xy_right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p, vertical)`` ``(N,), (N,)``: the x-parallax ``col' − col''`` and the residual ``row' − row''``."""
    xl, xr = np.asarray(xy_left, float).reshape(-1, 2), np.asarray(xy_right, float).reshape(-1, 2)
    return xl[:, 0] - xr[:, 0], xl[:, 1] - xr[:, 1]


def model_from_output_pixels(bundles: NormalCaseModel, M_left: np.ndarray, M_right: np.ndarray,
                             xy_left: np.ndarray, xy_right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model points ``ȳ (N, 3)`` and residuals ``(N,)`` of homologous output pixels, by (2.3.4).

    The output pixels are taken to the normal-case coordinates of each image (inverse of 3.4.1,
    :func:`normal_case_from_output_pixels`) and intersected with the normal-case bundles
    (:func:`apdesk.core.normal_case.reconstruct_from_normal_case`: 3.3.8–3.3.9 or the bundles of 3.2 item f).
    """
    return reconstruct_from_normal_case(bundles, normal_case_from_output_pixels(M_left, xy_left),
                                        normal_case_from_output_pixels(M_right, xy_right))


def model_from_parallax(bundles: NormalCaseModel, M_left: np.ndarray, M_right: np.ndarray,
                        xy_left: np.ndarray, parallax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model points ``ȳ (N, 3)`` (and residuals) of left output pixels ``(N, 2)`` with x-parallaxes ``(N,)``.

    The right pixel by the parallax equation (:func:`right_pixels_from_parallax`), then (2.3.4)
    (:func:`model_from_output_pixels`). Exact, vectorised; for dense maps use :class:`ParallaxModel`.
    """
    return model_from_output_pixels(bundles, M_left, M_right, xy_left, right_pixels_from_parallax(xy_left, parallax))


def parallax_model(bundles: NormalCaseModel, M_left: np.ndarray, M_right: np.ndarray,
                   box: Sequence[float], parallax_range: Sequence[float]) -> ParallaxModel:
    """``Q`` of ``(1, ȳ) ∝ Q (1, col, row, p)`` for a normal-case pair (the module docstring).

    Parameters
    ----------
    bundles : NormalCaseModel
        The normal-case bundles (``NormalCase.model``).
    M_left, M_right : array (3, 3)
        Output frames, ``(1, col, row) ∝ M (1, u_N1, u_N2)``.
    box : (col0, row0, col1, row1)
        Output pixels where ``Q`` will be used (the canvas); the fit points are its corners.
    parallax_range : (p0, p1)
        Parallaxes to be used, ``p0 < p1`` [output px].

    Returns
    -------
    ParallaxModel
        Tests false with ``no_bundles``, ``bad_input`` or ``degenerate_model`` (the box's points do not
        intersect to a regular projectivity: a centre inside it, rays parallel).

    Notes
    -----
    Nine points — the eight corners of the box ``[col0, col1] × [row0, row1] × [p0, p1]`` and its centre — are
    intersected by (2.3.4) and ``Q`` fitted by the normalised least squares of 1.5; the rms of the fit is kept
    (``fit_rms``) and must vanish up to rounding, since the relation is exactly projective.
    """
    if bundles is None or not bundles:
        return ParallaxModel(error_code="no_bundles",
                             error_message=getattr(bundles, "error_message", "") or "the normal case has no bundles")
    c0, r0, c1, r1 = (float(v) for v in box)
    p0, p1 = (float(v) for v in parallax_range)
    if not all(np.isfinite([c0, r0, c1, r1, p0, p1])) or not (c1 > c0 and r1 > r0 and p1 > p0):
        return ParallaxModel(error_code="bad_input", error_message="the pixel box and the parallax range must be "
                                                                  "finite and non-empty")
    grid = np.array([(c, r, p) for c in (c0, c1) for r in (r0, r1) for p in (p0, p1)]
                    + [((c0 + c1) / 2, (r0 + r1) / 2, (p0 + p1) / 2)])
    y_bar, _ = model_from_parallax(bundles, M_left, M_right, grid[:, :2], grid[:, 2])
    if not np.all(np.isfinite(y_bar)):
        return ParallaxModel(error_code="degenerate_model", error_message="a corner of the pixel box does not "
                                                                          "intersect to a finite model point")
    fit = projectivity_least_squares(grid, y_bar)
    if not fit:
        return ParallaxModel(error_code="degenerate_model",
                             error_message=f"no projectivity from parallax to model: {fit.error_message}")
    size = float(np.linalg.norm(y_bar.max(0) - y_bar.min(0))) or 1.0
    if not fit.rms <= _FIT_TOLERANCE * size:
        return ParallaxModel(error_code="degenerate_model", fit_rms=float(fit.rms),
                             error_message=f"the rows of the two images are not common epipolar lines (fit rms "
                                           f"{fit.rms:.3g} of {size:.3g} model units)")
    return ParallaxModel(Q=fit.M_star, fit_rms=float(fit.rms))


def parallax_model_with_control(model: ParallaxModel, bundles: NormalCaseModel, M_left: np.ndarray,
                                M_right: np.ndarray, ids: Sequence[str], xy_left: np.ndarray, xy_right: np.ndarray,
                                control_xyz: Mapping[str, Sequence[float]],
                                check_ids: Iterable[str] = ()) -> ParallaxModel:
    """``model`` with the model → object projectivity of 1.5 from the control points among ``ids``.

    The measured points (output pixels of both images, ``(N, 2)`` each) are intersected by (2.3.4)
    (:func:`model_from_output_pixels`) and :func:`apdesk.core.object_transform.object_from_model` fits the
    projectivity (five points exactly, (1.5.2)–(1.5.5); more by least squares). When that fails (fewer than 5
    control points, coplanar control) the model is returned unchanged with ``object_transform`` set to the failed
    transform (it tests false and says why): the frame stays ``"model"``.
    """
    if not model:
        return model
    y_bar, _ = model_from_output_pixels(bundles, M_left, M_right, xy_left, xy_right)
    transform = object_from_model(list(ids), y_bar, control_xyz, check_ids)
    return ParallaxModel(Q=model.Q, object_transform=transform, fit_rms=model.fit_rms)
