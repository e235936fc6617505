"""The estimator through the project settings and the command line (``--estimator linear|optimal``)."""

from __future__ import annotations

import json

import numpy as np

from apdesk.cli import main
from apdesk.core import correlation
from apdesk.demo.resources import merton_project_path, paper_project_path
from apdesk.io.project_file import load_project, save_project
from apdesk.project.solve import ESTIMATOR_SETTING, solve_project


def _json(capsys, *args):
    assert main(["solve", *args, "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    return json.loads(text)


def test_merton_is_solved_optimally_by_default_and_linearly_on_request(capsys):
    optimal_out = _json(capsys, str(merton_project_path()))
    linear_out = _json(capsys, str(merton_project_path()), "--estimator", "linear")
    est = optimal_out["estimator"]
    assert est["method"] == "optimal" and est["converged"] and est["iterations"] >= 1
    assert est["dof"] == optimal_out["points_used"] - 7 and 0 < est["sigma0_px"] < 1
    assert linear_out["estimator"]["method"] == "linear" and linear_out["estimator"]["iterations"] == 0
    cov = np.array(optimal_out["F_covariance"])
    assert cov.shape == (9, 9) and np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > -1e-15)
    # the linear F of the optimal run is the F of the linear run; the optimal F differs from it
    assert np.allclose(optimal_out["F_linear"], linear_out["F"], atol=1e-15)
    assert not np.allclose(optimal_out["F"], linear_out["F"], atol=1e-9)
    # and Z follows F in each (the paper's Z of the same data)
    project = load_project(merton_project_path())
    sol = solve_project(project)
    assert np.allclose(optimal_out["Z"], correlation.correlation_from_fundamental(
        np.array(optimal_out["F"]), sol.A_v_left, sol.A_v_right))
    assert optimal_out["epipole_left_pixel_covariance"] is not None


def test_the_paper_project_gives_the_linear_digits_with_either_estimator(capsys):
    """Section 4 of the paper is the linear solution; its data are exact, where that is also the optimum."""
    linear = _json(capsys, str(paper_project_path()), "--estimator", "linear")
    default = _json(capsys, str(paper_project_path()))
    assert linear["estimator"]["method"] == "linear" and default["estimator"]["method"] == "optimal"
    assert default["estimator"]["iterations"] == 0 and default["estimator"]["converged"]
    assert default["Z"] == linear["Z"] and default["F"] == linear["F"]  # digit for digit
    assert default["epipole_left"] == linear["epipole_left"] and default["model"] == linear["model"]
    assert default["estimator"]["sigma0_px"] < 1e-9


def test_a_bad_estimator_setting_is_one_clear_error(tmp_path, capsys):
    project = load_project(merton_project_path())
    project.settings[ESTIMATOR_SETTING] = "bundle"
    path = tmp_path / "bad.apdesk.json"
    save_project(project, path)
    assert main(["solve", str(path), "--json"]) == 2
    out = json.loads(capsys.readouterr().out)
    assert out["error"]["code"] == "bad_setting" and "estimator" in out["error"]["message"]
    assert main(["solve", str(path), "--estimator", "linear", "--json"]) == 0  # the flag overrides the setting


def test_the_readable_report_gives_sigma0_and_the_epipoles_with_their_sigma(capsys):
    assert main(["solve", str(merton_project_path())]) == 0
    text = capsys.readouterr().out
    assert "estimator optimal" in text and "linear estimate rms" in text
    sigma0_line = next(line for line in text.splitlines() if "sigma0" in line)
    assert "px, dof 37" in sigma0_line
    assert sum("epipole" in line and ("\u00b1" in line or "+/-" in line) for line in text.splitlines()) == 2


def test_export_homographies_follow_the_estimator(tmp_path, capsys):
    H = {}
    for estimator in ("optimal", "linear"):
        out = tmp_path / estimator
        assert main(["export", str(merton_project_path()), "--out", str(out), "--homographies-only",
                     "--estimator", estimator, "--json"]) == 0
        capsys.readouterr()
        saved = json.loads((out / "normal_case.json").read_text())
        H[estimator] = np.array(saved["H_left"])
    sol = solve_project(load_project(merton_project_path()), estimator="optimal")
    assert sol.estimate.method == "optimal"
    assert not np.allclose(H["optimal"], H["linear"], rtol=0, atol=1e-9 * np.abs(H["linear"]).max())
