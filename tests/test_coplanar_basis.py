"""G3 must lie off the plane of G0, G1, G2 (1.2): measured in it, the orientation and the model are refused.

With real measurements a G3 in the plane is never exactly in it: its parallax against the plane is noise.
Before, such a pair was solved with a "weak" warning and a meaningless relative model (centres a few
hundredths apart); now the solve refuses the orientation with ``g3_in_basic_plane`` and keeps the
correlation, the epipoles and the residuals, unless asked (``allow_coplanar_basis``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core import critical
from apdesk.core.stereo import solve_stereo
from apdesk.project.model import Point, Project
from apdesk.project.solve import ALLOW_COPLANAR_BASIS_SETTING, solve_project

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402

HEADER = "id,role,left_x,left_y,right_x,right_y"


def basis_scene(seed: int = 0, n: int = 20, noise: float = 0.3, g3_height: float = 0.0,
                barycentric=(0.3, 0.3, 0.4)):
    """A convergent pair (1000 x 800 px, object 90 x 70 x 35 m seen from 250 m), G3 ``g3_height`` m above the
    plane G0G1G2 at the given barycentric place, Gaussian pixel noise; ``(ids, roles, xl, xr)``."""
    rng = np.random.default_rng(seed)
    w, h = 1000, 800
    K = np.array([[2.5 * w, 0, (w - 1) / 2], [0, 2.5 * w, (h - 1) / 2], [0, 0, 1]])
    X = np.vstack([[[-40.0, -30, 0], [40, -35, 5], [-35, 30, 3], [0, 0, 0]],
                   np.column_stack([rng.uniform(-45, 45, n - 4), rng.uniform(-35, 35, n - 4),
                                    rng.uniform(-5, 30, n - 4)])])
    X[3] = np.asarray(barycentric) @ X[:3] + [0.0, 0.0, g3_height]
    out = []
    for R, C in ((rs.rotation(0.05, -0.2, 0.02) @ rs.LOOK_DOWN, np.array([-60.0, 0, 250])),
                 (rs.rotation(-0.03, 0.25, -0.04) @ rs.LOOK_DOWN, np.array([60.0, 5, 240]))):
        v = (X - C) @ (K @ R.T).T
        out.append(v[:, :2] / v[:, 2:] + rng.normal(0.0, noise, (n, 2)))
    return [f"p{i}" for i in range(n)], ["G0", "G1", "G2", "G3"] + [None] * (n - 4), out[0], out[1]


def _csv(tmp_path, scene) -> str:
    ids, roles, xl, xr = scene
    rows = [HEADER] + [f"{i},{r or ''},{float(a[0])!r},{float(a[1])!r},{float(b[0])!r},{float(b[1])!r}"
                       for i, r, a, b in zip(ids, roles, xl, xr)]
    path = tmp_path / "points.csv"
    path.write_text("\n".join(rows) + "\n")
    return str(path)


@pytest.mark.parametrize("seed, noise", [(0, 0.3), (1, 0.3), (2, 1.0), (3, 0.1)])
def test_a_measured_coplanar_g3_refuses_the_orientation_and_keeps_the_correlation(seed, noise):
    sol = solve_stereo(*basis_scene(seed, noise=noise), full_diagnosis=True)
    assert not sol and sol.error_code == "g3_in_basic_plane" and sol.error_stage == "relative_orientation"
    assert "not measurably off the plane of G0, G1, G2" in sol.error_message
    # what holds without G3: the correlation, the epipoles, the residuals
    assert sol.F is not None and sol.Z is not None and sol.epipole_left is not None
    assert sol.residual_left_px is not None and len(sol.residual_ids) == 20 and sol.rms_epipolar_px < 3 * noise
    assert sol.relative_orientation is None and sol.model_y is None
    finding = sol.diagnosis.issue("g3_in_basic_plane")  # the finding any view can show
    assert finding.severity == "critical" and finding.figure < critical.G3_NOISE_FACTOR
    assert sol.to_json_dict()["error"]["code"] == "g3_in_basic_plane"


def test_the_fast_diagnosis_of_a_click_refuses_it_too():
    sol = solve_stereo(*basis_scene(0), full_diagnosis=False)
    assert sol.error_code == "g3_in_basic_plane" and sol.F is not None


def test_asked_for_it_the_pair_is_oriented_with_a_warning():
    sol = solve_stereo(*basis_scene(0), allow_coplanar_basis=True)
    assert sol, sol.error_message
    assert sol.relative_orientation is not None and sol.model_y is not None
    assert any("not measurably off the plane" in w and "not meaningful" in w for w in sol.warnings)
    assert sol.diagnosis.issue("g3_in_basic_plane").severity == "weak"


def test_exactly_coplanar_g3_keeps_the_correlation_as_well():
    sol = solve_stereo(*basis_scene(0, noise=0.0), full_diagnosis=True)
    assert sol.error_code == "g3_in_basic_plane" and sol.F is not None and sol.epipole_right is not None
    assert "lies in the plane of G0, G1, G2" in sol.error_message


@pytest.mark.parametrize("barycentric", [(0.3, 0.3, 0.4), (-0.3, 0.6, 0.7), (1.2, -0.1, -0.1)])
def test_seeded_coplanar_g3_is_always_refused_and_a_raised_one_never(barycentric):
    refused = [not solve_stereo(*basis_scene(seed, noise=0.5, barycentric=barycentric)) for seed in range(20)]
    assert all(refused)
    # 5 m above the plane (1/7 of the depth range): a parallax of tens of sigma, solved without a finding
    for seed in range(20):
        sol = solve_stereo(*basis_scene(seed, noise=0.5, g3_height=5.0, barycentric=barycentric))
        assert sol, (seed, sol.error_message)
        assert sol.diagnosis.issue("g3_in_basic_plane") is None


def test_a_g3_slightly_off_the_plane_but_clearly_above_the_noise_stays_a_warning():
    sol = solve_stereo(*basis_scene(0, noise=0.3, g3_height=1.0))
    assert sol, sol.error_message
    finding = sol.diagnosis.issue("g3_in_basic_plane")
    assert finding is not None and finding.severity == "weak"
    assert any("nearly in the plane" in w for w in sol.warnings)


def test_the_noise_estimate_is_robust_and_counts_the_redundancy():
    rng = np.random.default_rng(5)
    d = np.abs(rng.normal(0.0, 1.0, (2, 400)))
    assert critical.epipolar_noise_px(*d) == pytest.approx(1.0, rel=0.15)
    d[0, 0] = d[1, 0] = 500.0  # one mis-click
    assert critical.epipolar_noise_px(*d) == pytest.approx(1.0, rel=0.15)
    twelve = np.full((2, 12), 0.5)
    assert critical.epipolar_noise_px(*twelve) == pytest.approx(1.4826 * 0.5 * np.sqrt(12 / 4))
    assert critical.epipolar_noise_px(np.ones(8), np.ones(8)) is None  # no redundancy
    assert critical.epipolar_noise_px(np.zeros(20), np.zeros(20)) is None  # exact data


def test_the_window_s_project_solve_refuses_unless_the_setting_allows():
    ids, roles, xl, xr = basis_scene(1)
    project = Project()
    project.replace_points([Point(i, r, tuple(a), tuple(b)) for i, r, a, b in zip(ids, roles, xl, xr)])
    assert solve_project(project).error_code == "g3_in_basic_plane"
    project.set_setting(ALLOW_COPLANAR_BASIS_SETTING, True)
    assert solve_project(project)


def test_cli_refuses_with_exit_2_and_gives_the_correlation_labelled(tmp_path, capsys):
    csv = _csv(tmp_path, basis_scene(0))
    assert main(["solve", "--points", csv, "--json"]) == 2
    text = capsys.readouterr().out
    out = json.loads(text)
    assert "NaN" not in text and "Infinity" not in text
    assert out["ok"] is False and out["error"]["code"] == "g3_in_basic_plane"
    c = out["correlation"]
    assert "refused" in c["note"] and np.array(c["F"]).shape == (3, 3) and c["Z"][1][0] == 1.0
    assert c["epipole_left"]["affine"] is not None and len(c["residuals"]) == 20
    assert c["normal_case"]["method"] == "3.3" and c["normal_case"]["z_N"] is not None
    assert "relative_orientation" not in out and "model" not in out

    assert main(["solve", "--points", csv]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "not measurably off the plane" in captured.err
    assert captured.out.splitlines()[1].startswith("REFUSED (g3_in_basic_plane)")
    assert "c. Correlation Z" in captured.out and "d. Relative orientation" not in captured.out
    assert "--allow-coplanar-basis" in captured.out


def test_cli_flag_orients_anyway(tmp_path, capsys):
    csv = _csv(tmp_path, basis_scene(0))
    assert main(["solve", "--points", csv, "--json"]) == 2
    refused = json.loads(capsys.readouterr().out)["correlation"]
    assert main(["solve", "--points", csv, "--allow-coplanar-basis", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True and any("not meaningful" in w for w in out["warnings"])
    # the normal case given with the refusal is the one of the pair (it needs no G3 off the plane)
    assert refused["F"] == out["F"] and refused["Z"] == out["Z"]
    for key in ("z_N", "tau_left", "tau_right", "T_left", "T_right"):
        assert refused["normal_case"][key] == out["normal_case"][key], key
