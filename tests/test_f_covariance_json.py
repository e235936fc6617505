"""The ``F_covariance`` contract of ``apdesk solve --json``, checked where a user reads it: the JSON of a real process.

Both estimators: the optimal estimate's covariance is the solve's (H&Z Result 5.10); the linear one's is its
first-order covariance (:func:`apdesk.report.estimates.linear_fundamental_covariance`), which was null before.

Issue 10: ``"F_covariance"`` is the 9 × 9 covariance of the row-major entries of the JSON's ``F`` (the same unit
Frobenius norm and sign as printed), such that the first-order propagation through the point-to-line distance plus
σ₀² for the measured point gives the spread of held-out points. Checked on seeded synthetic scenes (known noise,
points held out of the CSV altogether) with nothing but the JSON's ``F``, ``F_covariance``, ``estimator.sigma0_px``
and ``estimator.dof``: the band is computed here, independently of apdesk's own band code.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from test_optimal import basic_points_first, noisy, scene

#: Points in the solve and held out of it, per scene; scenes per estimator; their noise (px).
FITTED, HELD_OUT, SCENES = 12, 60, 12
NOISE = (0.3, 0.6, 1.0)


def _csv(path, xl, xr) -> str:
    roles = ["G0", "G1", "G2", "G3"] + [""] * (len(xl) - 4)
    rows = ["id,role,left_x,left_y,right_x,right_y"] + [
        f"p{i},{r},{a[0]!r},{a[1]!r},{b[0]!r},{b[1]!r}" for i, (r, a, b) in enumerate(zip(roles, xl.tolist(),
                                                                                         xr.tolist()))]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def _solve(csv: str, estimator: str, text: bool) -> tuple[dict, str]:
    """``apdesk solve --points CSV --estimator E --json`` (and with ``text`` the readable report), real processes.

    ``--allow-coplanar-basis``: a random scene's G3 may lie within the noise of the plane of G0, G1, G2 (the
    orientation is then refused); the correlation and its covariance do not depend on the basis.
    """
    runs = []
    args = ("--estimator", estimator)
    for extra in (("--json",), ()) if text else (("--json",),):
        proc = subprocess.run([sys.executable, "-m", "apdesk", "solve", "--points", csv, "--allow-coplanar-basis",
                               *args, *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        runs.append(proc.stdout)
    assert "NaN" not in runs[0] and "Infinity" not in runs[0]
    return json.loads(runs[0]), runs[1] if text else ""


def _printed_F(text: str) -> np.ndarray:
    """The F of item c as the readable report prints it (10 decimals)."""
    lines = text.splitlines()
    k = next(i for i, line in enumerate(lines) if "the same correlation in pixels F" in line)
    return np.array([[float(v) for v in line.strip().strip("[]").split()] for line in lines[k + 1:k + 4]])


def _distance_and_sigma(F, C, sigma0, xl, xr):
    """Signed distance of ``xr`` from the epipolar line ``l = Fᵀ (xl, 1)`` and its σ: ``g_Fᵀ C g_F`` (the line),
    ``σ₀² ‖∂d/∂xl‖²`` (the measured point) and ``σ₀²`` (the measured partner), first order."""
    hl, hr = np.append(xl, 1.0), np.append(xr, 1.0)
    line = F.T @ hl
    m = math.hypot(line[0], line[1])
    d = float(hr @ line) / m
    # ∂d/∂F_jk = xl_j (xr_k − d l_k / m [k < 2]) / m
    g_F = np.outer(hl, hr - d * np.array([line[0], line[1], 0.0]) / m) / m
    # ∂d/∂xl_j = ((F xr)_j − d (l0 F_j0 + l1 F_j1) / m) / m
    g_x = ((F @ hr)[:2] - d * (F[:2, :2] @ line[:2]) / m) / m
    g = g_F.ravel()
    return d, math.sqrt(g @ C @ g + sigma0 ** 2 * (g_x @ g_x + 1.0))


#: Scenes whose readable report is also read (the printed F).
TEXT_SCENES = 3


@pytest.fixture(scope="module", params=["optimal", "linear"])
def solved_scenes(request, tmp_path_factory):
    """Per scene: the JSON (and readable output) of the solve with one estimator, its held-out pairs, the noise."""
    rng = np.random.default_rng(2026)
    out = []
    for s in range(SCENES):
        sigma = NOISE[s % len(NOISE)]
        xl, xr, _ = scene(rng, FITTED + HELD_OUT, relief=20.0)
        xl, xr = basic_points_first(xl, xr)
        nl, nr = noisy(rng, xl, sigma), noisy(rng, xr, sigma)
        csv = _csv(tmp_path_factory.mktemp(f"scene{s}") / "points.csv", nl[:FITTED], nr[:FITTED])
        result, text = _solve(csv, request.param, text=s < TEXT_SCENES)
        assert result["estimator"]["method"] == request.param
        out.append((result, text, nl[FITTED:], nr[FITTED:], sigma))
    return out


def test_the_json_covariance_is_of_the_printed_unit_F_and_tangent_to_rank_two(solved_scenes):
    for result, text, *_ in solved_scenes:
        method = result["estimator"]["method"]
        assert method in result["F_covariance_source"] and result["estimates"][method]["F_covariance"] == \
            result["F_covariance"]
        F, C = np.array(result["F"]), np.array(result["F_covariance"])
        assert C.shape == (9, 9) and np.allclose(C, C.T, rtol=0, atol=1e-12 * np.trace(C))
        assert np.linalg.eigvalsh(C).min() > -1e-9 * np.trace(C)
        assert np.linalg.norm(F) == pytest.approx(1.0, abs=1e-12)
        if text:
            assert np.array_equal(np.round(F, 10), _printed_F(text) + 0.0)  # the same sign and scale as printed
        # no spread along F itself (the unit norm) nor off the rank-2 manifold (∇det F = the cofactor matrix)
        cofactor = np.linalg.det(F) * np.linalg.inv(F).T if abs(np.linalg.det(F)) > 1e-300 else None
        U, s, Vt = np.linalg.svd(F)
        grad_det = s[0] * s[1] * np.linalg.det(U) * np.linalg.det(Vt) * np.outer(U[:, 2], Vt[2])
        assert cofactor is None or np.allclose(cofactor, grad_det, atol=1e-12)
        scale = np.trace(C)
        assert np.linalg.norm(C @ F.ravel()) < 1e-9 * scale
        assert np.linalg.norm(C @ (grad_det / np.linalg.norm(grad_det)).ravel()) < 1e-9 * scale


def _held_out_spread(solved_scenes) -> tuple[float, float, list[float]]:
    """``(share inside the 95 % band, median |d / σ| over its expectation, σ₀ / σ per scene)`` of the held-out
    points, from each scene's JSON alone (Student's t on ``dof``: σ₀ is estimated)."""
    inside, z, sigma_ratio = [], [], []
    for result, _, held_left, held_right, sigma in solved_scenes:
        F, C = np.array(result["F"]), np.array(result["F_covariance"])
        sigma0, dof = result["estimator"]["sigma0_px"], result["estimator"]["dof"]
        assert dof == FITTED - 7
        sigma_ratio.append(sigma0 / sigma)
        for a, b in zip(held_left, held_right):
            d, sd = _distance_and_sigma(F, C, sigma0, a, b)
            inside.append(abs(d) <= stats.t.ppf(0.975, dof) * sd)
            z.append(abs(d) / sd / stats.t.ppf(0.75, dof))
    return float(np.mean(inside)), float(np.median(z)), sigma_ratio


def test_the_95_percent_band_from_the_json_alone_holds_95_percent_of_held_out_points(solved_scenes):
    share, median_z, sigma_ratio = _held_out_spread(solved_scenes)
    linear = solved_scenes[0][0]["estimator"]["method"] == "linear"
    # σ₀ of the linear estimate: its Sampson errors over n − 7, above the noise with few points (the linear F is
    # not their minimum: 1.23 σ at 12 points, 1.05 σ at 20, in 24 seeded scenes; the optimal 1.03 and 0.99)
    assert 0.80 < float(np.median(sigma_ratio)) < (1.35 if linear else 1.2), sigma_ratio
    assert 0.90 <= share <= 0.98, share
    # and the spread itself, not only its tail: with 12 points the line's own uncertainty is most of it (optimal:
    # without F_covariance this is 1.49 and 83 % inside; with it scaled by 4, 0.68 and 97 % inside). The linear
    # band is wider by that σ₀ (0.72 here; 0.97 at 20 and 30 points)
    assert (0.6 if linear else 0.85) <= median_z <= 1.2, median_z
