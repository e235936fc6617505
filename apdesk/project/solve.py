"""Solve a :class:`~apdesk.project.model.Project`: the stereo pipeline over the document.

:func:`solve_project` hands the project's points to :func:`apdesk.core.stereo.solve_stereo`:
basic points by their roles, check points excluded from the correlation (their residuals
are still reported), points measured in one image only left out. The axis point ``y_A``
comes from ``project.settings["axis_point"]`` when set (three numbers), else the core
chooses it; the normal-case method from ``project.settings["normal_case_method"]`` ("3.3" or
"3.2", default 3.3) unless the caller names one (``apdesk solve/export --method``); the estimator of the
correlation from ``project.settings["estimator"]`` ("optimal" unless "linear"; ``--estimator``). Points with object coordinates (X, Y, Z) are control points: with five or more in
the model, :func:`solve_points` adds the transformation of the relative model to object
coordinates (paper 1.5) as ``solution.object_transform``.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from apdesk.core.normal_case import DEFAULT_NORMAL_CASE_METHOD, NORMAL_CASE_METHODS
from apdesk.core.object_transform import object_from_model
from apdesk.core.stereo import DEFAULT_ESTIMATOR, ESTIMATORS, StereoSolution, solve_stereo
from apdesk.project.model import Point, Project

logger = logging.getLogger(__name__)

#: The settings key holding y_A (object affine coordinates, list of 3 floats) or ``None``.
AXIS_POINT_SETTING = "axis_point"
#: The settings key holding the normal-case method, "3.3" or "3.2" (absent: 3.3).
NORMAL_CASE_METHOD_SETTING = "normal_case_method"


def normal_case_method_from_settings(settings: dict[str, Any]) -> str:
    """The normal-case method of the settings (``"3.3"`` when absent); ``ValueError`` for another value."""
    value = settings.get(NORMAL_CASE_METHOD_SETTING)
    if value is None:
        return DEFAULT_NORMAL_CASE_METHOD
    method = str(value)
    if method not in NORMAL_CASE_METHODS:
        raise ValueError(f"settings.{NORMAL_CASE_METHOD_SETTING} must be one of "
                         f"{', '.join(NORMAL_CASE_METHODS)}, got {value!r}")
    return method

#: The settings key naming the estimator of the correlation: ``"optimal"`` (default) or ``"linear"``.
ESTIMATOR_SETTING = "estimator"


def estimator_from_settings(settings: dict[str, Any]) -> str:
    """The estimator of the settings (``"optimal"`` when absent); ``ValueError`` for another value."""
    value = settings.get(ESTIMATOR_SETTING)
    if value is None:
        return DEFAULT_ESTIMATOR
    if value not in ESTIMATORS:
        raise ValueError(f"settings.{ESTIMATOR_SETTING} must be one of {', '.join(ESTIMATORS)}, got {value!r}")
    return value


#: The settings key that, set to ``true``, orients a pair whose G3 is not measurably off the plane of G0, G1, G2.
ALLOW_COPLANAR_BASIS_SETTING = "allow_coplanar_basis"


def axis_point_from_settings(settings: dict[str, Any]) -> np.ndarray | None | str:
    """``y_A`` from the settings: an array (3,), ``None`` (not set), or an error message (str)."""
    value = settings.get(AXIS_POINT_SETTING)
    if value is None:
        return None
    try:
        vals = [float(v) for v in value]
    except (TypeError, ValueError):
        return f"settings.axis_point must be three numbers, got {value!r}"
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        return f"settings.axis_point must be three finite numbers, got {value!r}"
    return np.array(vals)


def solve_points(points: list[Point], axis_point: Any = None, full_diagnosis: bool = False,
                 allow_coplanar_basis: bool = False,
                 method: str = DEFAULT_NORMAL_CASE_METHOD, estimator: str = DEFAULT_ESTIMATOR) -> StereoSolution:
    """Solve a list of :class:`Point` (check points excluded from the correlation).

    ``full_diagnosis``, ``allow_coplanar_basis``, ``estimator``: see :func:`apdesk.core.stereo.solve_stereo`;
    ``method``: the normal case ("3.3" / "3.2").
    """
    nan = (math.nan, math.nan)
    ids = [p.id for p in points]
    roles = [p.role for p in points]
    left = np.array([p.left if p.left is not None else nan for p in points], dtype=float).reshape(-1, 2)
    right = np.array([p.right if p.right is not None else nan for p in points], dtype=float).reshape(-1, 2)
    exclude = [p.id for p in points if p.check]
    solution = solve_stereo(ids, roles, left, right, axis_point=axis_point, exclude=exclude,
                            full_diagnosis=full_diagnosis, allow_coplanar_basis=allow_coplanar_basis,
                            normal_case_method=method, estimator=estimator)
    control = {p.id: p.object_xyz for p in points if p.object_xyz is not None}
    if solution and control and solution.model_y is not None:
        # the relative model -> object coordinates by the regular 3-D projectivity (1.5.2-1.5.5 / LSQ)
        solution.object_transform = object_from_model(solution.model_ids, solution.model_y, control,
                                                      check_ids=[p.id for p in points if p.check])
    _log_outcome(solution, len(points), method, estimator)
    return solution


#: Refusals every measuring session passes through (the first clicks): logged at DEBUG, the rest at INFO.
EXPECTED_REFUSALS = ("too_few_points",)


def _log_outcome(solution: StereoSolution, count: int, method: str, estimator: str) -> None:
    """One log line per solve: the figures at DEBUG (a live solve runs on every click), a refusal at INFO."""
    if solution:
        logger.debug("solved %d of %d points (%s, normal case %s): rms %.3f px", solution.points_used, count,
                     estimator, method, solution.rms_epipolar_px if solution.rms_epipolar_px is not None else math.nan)
        return
    level = logging.DEBUG if solution.error_code in EXPECTED_REFUSALS else logging.INFO
    logger.log(level, "solve of %d points refused at %s: %s: %s", count, solution.error_stage, solution.error_code,
               solution.error_message)


def solve_project(project: Project, axis_point: Any = None, full_diagnosis: bool = False,
                  allow_coplanar_basis: bool | None = None, method: str | None = None,
                  estimator: str | None = None) -> StereoSolution:
    """Solve the stereo pair of ``project``.

    Parameters
    ----------
    project : Project
        The document.
    axis_point : array_like (3,), optional
        Overrides ``project.settings["axis_point"]``.
    full_diagnosis : bool
        The complete critical-configuration search (slower; see ``solve_stereo``).
    allow_coplanar_basis : bool, optional
        Orient even when G3 is not measurably off the plane of G0, G1, G2 (see ``solve_stereo``);
        default: ``project.settings["allow_coplanar_basis"]`` (refused unless it is true).
    method : {"3.3", "3.2"}, optional
        The normal-case method; overrides ``project.settings["normal_case_method"]``.
    estimator : {"optimal", "linear"}, optional
        The correlation's estimator; overrides ``project.settings["estimator"]`` (default "optimal").

    Returns
    -------
    StereoSolution
        Tests false with a code and message on bad input or a degenerate configuration
        (``bad_setting`` for an unusable ``axis_point``, ``normal_case_method`` or ``estimator`` setting).
    """
    return solve_with_settings(project.points, project.settings, axis_point=axis_point,
                               full_diagnosis=full_diagnosis, allow_coplanar_basis=allow_coplanar_basis,
                               method=method, estimator=estimator)


def solve_with_settings(points: list[Point], settings: dict[str, Any], axis_point: Any = None,
                        full_diagnosis: bool = False, allow_coplanar_basis: bool | None = None,
                        method: str | None = None, estimator: str | None = None) -> StereoSolution:
    """:func:`solve_points` with what the arguments leave open taken from a project's ``settings``.

    ``axis_point``, ``allow_coplanar_basis``, ``method`` and ``estimator`` default to the settings' ``axis_point``,
    ``allow_coplanar_basis``, ``normal_case_method`` and ``estimator`` (see :func:`solve_project`); an unusable setting gives a
    solution that tests false with ``bad_setting``.
    """
    if axis_point is None:
        setting = axis_point_from_settings(settings)
        if isinstance(setting, str):
            return StereoSolution(error_code="bad_setting", error_message=setting, error_stage="input")
        axis_point = setting
    if allow_coplanar_basis is None:
        allow_coplanar_basis = settings.get(ALLOW_COPLANAR_BASIS_SETTING) is True
    if method is None:
        try:
            method = normal_case_method_from_settings(settings)
        except ValueError as exc:
            return StereoSolution(error_code="bad_setting", error_message=str(exc), error_stage="input")
    if estimator is None:
        try:
            estimator = estimator_from_settings(settings)
        except ValueError as exc:
            return StereoSolution(error_code="bad_setting", error_message=str(exc), error_stage="input")
    return solve_points(points, axis_point=axis_point, full_diagnosis=full_diagnosis,
                        allow_coplanar_basis=allow_coplanar_basis, method=method, estimator=estimator)
