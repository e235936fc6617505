"""From the relative (projectively distorted) model to object coordinates, section 1.5 (numpy only).

After relative orientation the model ``y_bar`` is a projective image of the object
(paper 2.4, item e). With >= 5 control points (X, Y, Z known) the regular 3-D
projectivity ``mu X = M_star y_bar`` is fixed: five points exactly as in
(1.5.2)–(1.5.5), more by normalised least squares. Every model point is then mapped
to object coordinates; residuals are reported at the control points (fit residuals)
and at check points (points with known X, Y, Z that were left out of the fit).

Entry point for ``apdesk solve``: :func:`object_from_model` and
:meth:`ObjectTransform.to_json_dict`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from apdesk.core.projectivity import (
    Outcome,
    Projectivity,
    apply_projectivity,
    projectivity_from_minimal_points,
    projectivity_least_squares,
    weights,
)


@dataclass
class ObjectTransform(Outcome):
    """Model -> object transformation; tests False when it cannot be determined.

    Attributes
    ----------
    M_star : ndarray, shape (4, 4)
        ``mu (1, X, Y, Z) = M_star (1, y_bar)`` (1-first, Eq. 1.5.1).
    method : str
        ``"five_points (1.5.2-1.5.5)"`` or ``"least_squares"``.
    control_ids, check_ids : list of str
        Points used in the fit / reported as checks.
    object_xyz : dict id -> ndarray (3,)
        Object coordinates of every model point that maps to a finite point.
    control_residuals, check_residuals : dict id -> ndarray (3,)
        Known minus transformed object coordinates [object units].
    """

    M_star: np.ndarray = field(default_factory=lambda: np.eye(4))
    method: str = ""
    control_ids: list[str] = field(default_factory=list)
    check_ids: list[str] = field(default_factory=list)
    object_xyz: dict[str, np.ndarray] = field(default_factory=dict)
    control_residuals: dict[str, np.ndarray] = field(default_factory=dict)
    check_residuals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def rms_control(self) -> float:
        return _rms(self.control_residuals.values())

    @property
    def rms_check(self) -> float:
        return _rms(self.check_residuals.values())

    def to_json_dict(self) -> dict:
        """``{"object": [{"id", "X": [X, Y, Z]}], "control_residuals": [{"id", "dX": [..], "check"}]}``.

        On failure: ``{"object_error": {"code", "message"}}`` (no NaN anywhere).
        """
        if not self.ok:
            return {"object_error": {"code": self.error_code, "message": self.error_message}}
        residuals = [{"id": i, "dX": [float(v) for v in self.control_residuals[i]], "check": False} for i in self.control_ids]
        residuals += [{"id": i, "dX": [float(v) for v in self.check_residuals[i]], "check": True} for i in self.check_ids]
        return {
            "object": [{"id": i, "X": [float(v) for v in X]} for i, X in self.object_xyz.items()],
            "control_residuals": residuals,
            "object_transform": {
                "method": self.method,
                "M_star": [[float(v) for v in row] for row in self.M_star],
                "rms_control": self.rms_control,
                "rms_check": self.rms_check,
            },
        }


def _rms(vectors: Iterable[np.ndarray]) -> float:
    v = list(vectors)
    return float(np.sqrt(np.mean([float(np.dot(x, x)) for x in v]))) if v else 0.0


def best_minimal_order(source: np.ndarray, target: np.ndarray) -> Projectivity:
    """Exact 5-point projectivity, choosing which point is the "fifth" one (1.5.3).

    Any four non-coplanar points can be the basic points; the fifth must not lie on a
    face of their tetrahedron. The choice whose fifth point lies farthest from the faces
    (largest smallest barycentric coordinate, in both spaces) is kept.
    """
    best: Projectivity | None = None
    n = len(source)
    for fifth in range(n - 1, -1, -1):
        order = [i for i in range(n) if i != fifth] + [fifth]
        candidate = projectivity_from_minimal_points(source[order], target[order])
        if candidate and (best is None or candidate.conditioning > best.conditioning):
            best = candidate
    return best if best is not None else projectivity_from_minimal_points(source, target)


def object_from_model(
    ids: Sequence[str],
    model_xyz: np.ndarray,
    control_xyz: Mapping[str, Sequence[float]],
    check_ids: Iterable[str] = (),
) -> ObjectTransform:
    """Object coordinates of every model point from >= 5 control points, section 1.5.

    Parameters
    ----------
    ids : sequence of str, length N
        Point ids of the model points.
    model_xyz : ndarray, shape (N, 3)
        Relative-model coordinates ``y_bar`` (e.g. ``intersect(...)`` of relative orientation).
    control_xyz : mapping id -> (X, Y, Z)
        Known object coordinates (ids not in ``ids`` are ignored).
    check_ids : iterable of str
        Ids among ``control_xyz`` to leave out of the fit and report as check points.

    Returns
    -------
    ObjectTransform
        Tests False with ``too_few_control`` (< 5 control points in the model),
        ``bad_input``, ``coplanar_points`` (control or model points on one plane),
        ``degenerate_configuration`` (the fifth point on a face) or ``point_at_infinity``.
    """
    ids = [str(i) for i in ids]
    model = np.asarray(model_xyz, float).reshape(-1, 3)
    if len(model) != len(ids):
        return ObjectTransform.failed("bad_input", f"{len(ids)} ids but {len(model)} model points")
    checks = {str(i) for i in check_ids}
    index = {pid: k for k, pid in enumerate(ids)}
    known = [pid for pid in ids if pid in control_xyz]
    control = [pid for pid in known if pid not in checks]
    check = [pid for pid in known if pid in checks]
    if len(control) < 5:
        return ObjectTransform.failed(
            "too_few_control",
            f"the model -> object projectivity needs at least 5 control points in the model, got {len(control)}",
        )
    src = model[[index[p] for p in control]]
    dst = np.array([control_xyz[p] for p in control], float).reshape(-1, 3)
    if not (np.all(np.isfinite(src)) and np.all(np.isfinite(dst))):
        return ObjectTransform.failed("bad_input", "model and control coordinates must be finite")
    if len(control) == 5:
        fit, method = best_minimal_order(src, dst), "five_points (1.5.2-1.5.5)"
    else:
        fit, method = projectivity_least_squares(src, dst), "least_squares"
    if not fit:
        return ObjectTransform.failed(fit.error_code, fit.error_message)
    finite = np.all(np.isfinite(model), axis=1)
    w = weights(fit.M_star, np.where(finite[:, None], model, 0.0))
    scale = np.abs(fit.M_star[0]).sum() * (1.0 + np.abs(np.where(finite[:, None], model, 0.0)).max())
    mapped = np.abs(w) > 1e-12 * scale
    obj = apply_projectivity(fit.M_star, np.where((finite & mapped)[:, None], model, 0.0))
    object_xyz = {pid: obj[k] for k, pid in enumerate(ids) if finite[k] and mapped[k]}
    control_residuals = {pid: res for pid, res in zip(control, fit.residuals)}
    check_residuals = {
        pid: np.asarray(control_xyz[pid], float) - object_xyz[pid] for pid in check if pid in object_xyz
    }
    return ObjectTransform(
        ok=True,
        M_star=fit.M_star,
        method=method,
        control_ids=control,
        check_ids=[p for p in check if p in check_residuals],
        object_xyz=object_xyz,
        control_residuals=control_residuals,
        check_residuals=check_residuals,
    )


__all__ = ["ObjectTransform", "object_from_model", "best_minimal_order"]
