"""The figures of the paper's section 4 that a solution does not hold itself, for every view of it.

``apdesk solve``'s readable report and JSON, ``apdesk report`` and the window all print these from
here, so they agree:

- :func:`model_to_object_affine` — item e: the matrix M̄ → M of the relative model onto the
  object affine model (1.5.4) and the affine object coordinates y of the model points, in the
  paper's normalisation (the fifth point of the 5-point transform has weight 1; the paper's is
  point 13, ``settings["fifth_point"]``);
- :func:`normal_case_figures` — items g / i: A′, A″ (3.4.1), the normal-case coordinates u_N
  (3.1.1, 3.3.1) of the paired points and the 512 × 512 display table (3.4, E44).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

#: The settings key naming the fifth point of the transformation M̄ → M (item e: "basic points 1-4-5-2,
#: fifth point 13"); absent: the first control point that is not a basic point.
FIFTH_POINT_SETTING = "fifth_point"

#: Display field of section 4 item i: X = offset + scale · x (512 × 512 px, G0 at (100, 100)).
DISPLAY_OFFSET, DISPLAY_SCALE = 100.0, 256.0


def fifth_point_from_settings(settings: Mapping[str, Any]) -> str | None:
    """The point id of ``settings["fifth_point"]`` (as text), ``None`` when not set."""
    value = settings.get(FIFTH_POINT_SETTING)
    return None if value is None else str(value)


@dataclass
class ObjectAffineModel:
    """Item e: the relative model mapped onto the object affine system of G0..G3.

    Attributes
    ----------
    M : ndarray (4, 4)
        ``(1, y)ᵀ ∝ M (1, ȳ)ᵀ`` (1.5.4), fixing the basic points, scaled so that
        ``M[0] @ (1, ȳ_fifth) = 1``.
    fifth : str or None
        The point M is scaled to (None: no non-basic control point, M as the transform gives it).
    y : dict id -> ndarray (3,)
        Object affine coordinates of every model point with finite object coordinates (from the
        control points' transformation, 1.5).
    """

    M: np.ndarray
    fifth: str | None
    y: dict[str, np.ndarray]


def model_to_object_affine(solution, fifth_point: str | None = None) -> ObjectAffineModel | None:
    """M̄ → M and y of item e from ``solution.object_transform`` (None when there is none).

    ``fifth_point`` names the point M is scaled to (the paper: 13, :data:`FIFTH_POINT_SETTING`);
    when it is None or not a model point, the first control point that is not a basic point.
    Available when the transform to object coordinates succeeded and maps all four basic points.
    """
    from apdesk.core.affine import object_affine_from_cartesian, object_affine_transform

    ot = getattr(solution, "object_transform", None)
    role_ids = {role: pid for pid, role in zip(solution.ids, solution.roles) if role}
    if ot is None or not ot or any(role_ids.get(r) not in ot.object_xyz for r in ("G0", "G1", "G2", "G3")):
        return None
    basic = np.array([ot.object_xyz[role_ids[r]] for r in ("G0", "G1", "G2", "G3")], dtype=float)
    try:
        A_X = object_affine_transform(*basic)
        M = np.linalg.solve(A_X, np.asarray(ot.M_star, dtype=float))
        finite = [pid for pid in solution.model_ids if pid in ot.object_xyz]
        y = object_affine_from_cartesian(np.array([ot.object_xyz[p] for p in finite]), basic)
    except (ValueError, np.linalg.LinAlgError):
        return None
    index = {pid: k for k, pid in enumerate(solution.model_ids)}
    if fifth_point is not None and fifth_point in index and fifth_point not in role_ids.values():
        fifth: str | None = fifth_point
    else:
        fifth = next((p for p in ot.control_ids if p not in role_ids.values() and p in index), None)
    if fifth is not None:
        weight = float(M[0] @ np.r_[1.0, solution.model_y[index[fifth]]])
        if abs(weight) > 1e-12 * np.abs(M).max():
            M = M / weight
        else:
            fifth = None
    return ObjectAffineModel(M=M, fifth=fifth, y=dict(zip(finite, y)))


@dataclass
class NormalCaseFigures:
    """What items g / i print below T′, T″: A′, A″ (3.4.1), u_N of the points and the display table.

    ``ids`` are the paired points (the solution's residual order); ``finite[k]`` is False for a
    point on the vanishing line of T′ or T″ (no u_N); ``table`` (:func:`core.normal_case.display_table`)
    has one row per finite point.
    """

    A_left: np.ndarray
    A_right: np.ndarray
    ids: list[str]
    uN_left: np.ndarray
    uN_right: np.ndarray
    finite: np.ndarray
    table: Any


def normal_case_figures(solution, nc) -> NormalCaseFigures:
    """A′, A″, ``u_N`` (3.3.1, 3.1.3) of the paired points and their display (3.4, E44)."""
    from apdesk.core.normal_case import display_table, output_affine_transform

    A_left = output_affine_transform(nc.z_N, nc.tau_left)
    A_right = output_affine_transform(nc.z_N, nc.tau_right)
    index = {pid: k for k, pid in enumerate(solution.ids)}
    ids = [pid for pid in solution.residual_ids if pid in index]
    rows = [index[p] for p in ids]  # in the frame of the normal case (its basic points lie on the correlation)
    uN_left, uN_right, finite = normal_case_rows(
        nc, nc.affine_in_frame("left", solution.u_left[rows], solution.A_v_left),
        nc.affine_in_frame("right", solution.u_right[rows], solution.A_v_right))
    table = display_table(A_left, A_right, uN_left[finite], uN_right[finite], offset=DISPLAY_OFFSET,
                          scale=DISPLAY_SCALE)
    return NormalCaseFigures(A_left, A_right, ids, uN_left, uN_right, finite, table)


def normal_case_rows(nc, u_left: np.ndarray, u_right: np.ndarray):
    """``(uN_left (M, 2), uN_right (M, 2), finite (M,) bool)``: points that ``T`` maps to infinity are flagged."""
    from apdesk.core.normal_case import normal_case_coordinates

    try:
        return (normal_case_coordinates(nc.T_left, u_left), normal_case_coordinates(nc.T_right, u_right),
                np.ones(len(u_left), dtype=bool))
    except ValueError:  # some point lies on the vanishing line of T' or T'': one by one
        pass
    uN = np.zeros((2, len(u_left), 2))
    finite = np.ones(len(u_left), dtype=bool)
    for k in range(len(u_left)):
        try:
            uN[0, k] = normal_case_coordinates(nc.T_left, u_left[k:k + 1])[0]
            uN[1, k] = normal_case_coordinates(nc.T_right, u_right[k:k + 1])[0]
        except ValueError:
            finite[k] = False
    return uN[0], uN[1], finite


__all__ = ["FIFTH_POINT_SETTING", "DISPLAY_OFFSET", "DISPLAY_SCALE", "fifth_point_from_settings",
           "ObjectAffineModel", "model_to_object_affine", "NormalCaseFigures", "normal_case_figures",
           "normal_case_rows"]
