"""The parallax model of an exported normal-case pair: output pixel + x-parallax → model or object point.

One function for every caller that turns a parallax into a point (the dense export, the stereo view's floating
mark, the CLI): :func:`parallax_model_of_pair` takes a verified
:class:`~apdesk.export.normal_case_pair.NormalCasePair` and the measured points, and returns the
:class:`~apdesk.core.parallax.ParallaxModel` of the core — ``Q`` of ``(1, ȳ) ∝ Q (1, col, row, p)`` (3.4.1 with
3.2.3, intersection 2.3.4) and, when ≥ 5 points measured in both images carry X, Y, Z, the model → object
projectivity of 1.5 (its frame is then ``"object"``).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from apdesk.core.parallax import ParallaxModel, parallax_from_output_pixels, parallax_model, \
    parallax_model_with_control
from apdesk.export.normal_case_pair import NormalCasePair

#: Parallax range beyond the measured points' used for the fit of ``Q`` [output px] (any range is exact).
FIT_PARALLAX_MARGIN = 64.0


def measured_parallaxes(pair: NormalCasePair) -> np.ndarray:
    """The x-parallaxes ``col' − col''`` ``(N,)`` of the pair's measured points (``pair.points``) [output px]."""
    if not pair.points:
        return np.zeros(0)
    left = np.array([p["left"] for p in pair.points], float)
    right = np.array([p["right"] for p in pair.points], float)
    return parallax_from_output_pixels(left, right)[0]


def parallax_model_of_pair(pair: NormalCasePair, points: Sequence[Any] = ()) -> ParallaxModel:
    """The :class:`ParallaxModel` of a verified pair; with control among ``points`` in the object frame.

    Parameters
    ----------
    pair : NormalCasePair
        A verified pair whose normal case carries its bundles (``pair.normal_case.model``: the solve's normal
        case with an axis point, as every export has).
    points : sequence of Point
        The measured points (``object_xyz`` of control points, ``check`` flags); those in ``pair.points`` are
        used at their output pixels.

    Returns
    -------
    ParallaxModel
        Tests false with a reason (``no_bundles``, ``degenerate_model``). Its ``object_transform`` is set when
        control exists and tests false (``too_few_control``, ``coplanar_points``, ...) when it cannot be used.
    """
    nc = getattr(pair, "normal_case", None)
    bundles = getattr(nc, "model", None)
    if not pair or bundles is None or not bundles:
        reason = getattr(bundles, "error_message", "") or getattr(pair, "error_message", "") or \
            "the normal case carries no bundles (no axis point)"
        return ParallaxModel(error_code="no_bundles", error_message=reason)
    width, height = pair.output_size
    p = measured_parallaxes(pair)
    lo, hi = (float(p.min()), float(p.max())) if len(p) else (0.0, 0.0)
    model = parallax_model(bundles, pair.M_left, pair.M_right, (0.0, 0.0, max(1.0, width - 1.0),
                                                                 max(1.0, height - 1.0)),
                           (lo - FIT_PARALLAX_MARGIN, hi + FIT_PARALLAX_MARGIN))
    control = {str(q.id): q.object_xyz for q in points if getattr(q, "object_xyz", None) is not None}
    if not model or not control:
        return model
    ids = [str(q["id"]) for q in pair.points]
    left = np.array([q["left"] for q in pair.points], float).reshape(-1, 2)
    right = np.array([q["right"] for q in pair.points], float).reshape(-1, 2)
    checks = [str(q.id) for q in points if getattr(q, "check", False)]
    return parallax_model_with_control(model, bundles, pair.M_left, pair.M_right, ids, left, right, control, checks)


__all__ = ["parallax_model_of_pair", "measured_parallaxes", "FIT_PARALLAX_MARGIN"]
