"""Both estimates of the correlation, optimal and linear, side by side in ``apdesk solve`` (text, JSON) and
``apdesk report`` (HTML, PDF), each with its σ₀, rms, Z, F and every point's epipolar residual (issue 10: "the linear
estimate stays available ... the report shows both with their residuals").

The reference figures are those of the two solves themselves: the default (optimal) ``apdesk solve`` and
``apdesk solve --estimator linear`` of the Merton demo (44 points, 6 check points).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import merton_project_path
from apdesk.report.document import number
from test_report import _Tables

MERTON = str(merton_project_path())


def _lines_from(text: str, start: str, end: str | None = None) -> list[str]:
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(start))
    j = next((k for k, line in enumerate(lines[i + 1:], i + 1) if end is not None and line.startswith(end)), len(lines))
    return lines[i:j]


def _matrix_rows(lines: list[str], title: str) -> list[list[str]]:
    """The three printed rows ``[ a b c ]`` under the line starting with ``title`` (a name, ``F (linear) =``, or
    several matrices side by side: each as its cells, in the order printed)."""
    k = next(i for i, line in enumerate(lines) if line.lstrip().startswith(title))
    return [re.findall(r"\[([^\]]*)\]", line) for line in lines[k + 1:k + 4]]


def _table(lines: list[str], header_start: str) -> dict[str, list[str]]:
    """The rows of the aligned table whose header starts with ``header_start``, by their first cell."""
    k = next(i for i, line in enumerate(lines) if line.strip().startswith(header_start))
    rows = {}
    for line in lines[k + 1:]:
        cells = line.split()
        if not line.startswith("    ") or not cells or cells[-1] not in ("used", "check"):
            break
        rows[cells[0]] = cells
    return rows


def _run(*args) -> str:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["solve", MERTON, *args]) == 0
    return out.getvalue()


@pytest.fixture(scope="module")
def merton():
    return {"default": _run(), "linear": _run("--estimator", "linear"),
            "default_json": json.loads(_run("--json")), "linear_json": json.loads(_run("--estimator", "linear", "--json"))}


def test_the_readable_solve_prints_the_linear_estimate_with_the_digits_of_the_linear_solve(merton):
    default, linear = merton["default"], merton["linear"]
    side = _lines_from(default, "Both estimates of the correlation")
    # F and Z of the linear solve's item c, digit for digit, beside the optimal ones of the default's item c
    item_c_default, item_c_linear = _lines_from(default, "c.", "d."), _lines_from(linear, "c.", "d.")
    F_rows = _matrix_rows(side, "F (optimal) =")
    printed_F = {"optimal": [r[0] for r in F_rows], "linear": [r[1] for r in F_rows]}
    Z_rows = _matrix_rows(side, "Z (optimal) =")
    printed_Z = {"optimal": [r[0] for r in Z_rows], "linear": [r[1] for r in Z_rows]}
    for estimator, item_c in (("optimal", item_c_default), ("linear", item_c_linear)):
        assert printed_F[estimator] == [r[0] for r in _matrix_rows(item_c, "the same correlation in pixels F")]
        k = next(i for i, line in enumerate(item_c) if line.lstrip().startswith("[")) - 1  # Z follows the heading
        assert printed_Z[estimator] == [r[0] for r in _matrix_rows(item_c[k:], item_c[k].strip())]
    assert printed_F["optimal"] != printed_F["linear"]
    # σ₀ and the rms of each, as each solve prints them
    sigma_line = next(line for line in side if line.strip().startswith("sigma0"))
    rms_line = next(line for line in side if line.strip().startswith("rms epipolar distance, points used"))
    check_line = next(line for line in side if line.strip().startswith("rms epipolar distance, check points"))
    for text, column in ((default, 0), (linear, 1)):
        sigma0 = re.search(r"sigma0 \(a-posteriori std\. dev\. of a measured coordinate\) ([\d.]+) px", text).group(1)
        rms, rms_check = re.search(r"rms ([\d.]+) px over the points used, check points ([\d.]+) px", text).groups()
        assert re.findall(r"([\d.]+) px", sigma_line)[column] == sigma0
        assert re.findall(r"([\d.]+) px", rms_line)[column] == rms
        assert re.findall(r"([\d.]+) px", check_line)[column] == rms_check


def test_each_points_residual_under_each_estimate_is_that_of_its_solve(merton):
    default, linear = merton["default"], merton["linear"]
    both = _table(_lines_from(default, "Both estimates of the correlation"), "id    role  optimal left")
    own = {"optimal": _table(_lines_from(default, "  Epipolar residuals", "d."), "id    role  left px"),
           "linear": _table(_lines_from(linear, "  Epipolar residuals", "d."), "id    role  left px")}
    assert len(both) == 50 and set(both) == set(own["optimal"]) == set(own["linear"])
    for pid, cells in both.items():
        numbers = [c for c in cells if re.fullmatch(r"\d+\.\d+", c)]
        assert numbers[0:2] == [c for c in own["optimal"][pid] if re.fullmatch(r"\d+\.\d+", c)], pid
        assert numbers[2:4] == [c for c in own["linear"][pid] if re.fullmatch(r"\d+\.\d+", c)], pid
        assert cells[-1] == own["optimal"][pid][-1]  # used / check
    assert sum(cells[-1] == "check" for cells in both.values()) == 6
    # the linear run shows both too, the optimal one first, the linear one used
    side = _lines_from(linear, "Both estimates of the correlation")
    assert any(line.strip().startswith("optimal (not used)") for line in side)
    assert any(line.strip().startswith("linear (used)") for line in side)
    assert _table(side, "id    role  optimal left") == both


def test_item_c_names_the_estimator_it_prints(merton):
    for text, estimator in ((merton["default"], "optimal"), (merton["linear"], "linear")):
        heading = " ".join(line.strip() for line in _lines_from(text, "c.", "    ["))
        if estimator == "optimal":
            assert "optimal estimate: minimum geometric (Sampson) error" in heading, heading
            assert "Hartley-normalised, rank 2 enforced" not in heading, heading
        else:
            assert "least squares in pixels, Hartley-normalised, rank 2 enforced" in heading, heading
            assert "optimal" not in heading, heading


def test_the_json_gives_the_linear_residuals_of_each_point_and_keeps_its_keys(merton, capsys):
    default, linear = merton["default_json"], merton["linear_json"]
    assert default["residuals_linear"] == linear["residuals"]  # every point, used and check, full precision
    assert linear["residuals_linear"] == linear["residuals"]
    assert default["estimates"]["used"] == "optimal" and linear["estimates"]["used"] == "linear"
    for out in (default, linear):
        est = out["estimates"]
        assert est["optimal"]["F"] == default["F"] and est["linear"]["F"] == linear["F"]
        assert est["optimal"]["Z"] == default["Z"] and est["linear"]["Z"] == linear["Z"]
        assert est["optimal"]["residuals"] == default["residuals"]
        assert est["linear"]["residuals"] == linear["residuals"]
        assert est["optimal"]["sigma0_px"] == default["estimator"]["sigma0_px"]
        assert est["linear"]["sigma0_px"] == linear["estimator"]["sigma0_px"]
        assert est["linear"]["rms_px"] == linear["rms_epipolar_px"] and est["linear"]["rms_check_px"] == linear[
            "rms_check_px"]
    # the keys of before stay, with their values
    assert default["F_linear"] == linear["F"] and default["rms_linear_px"] == linear["rms_epipolar_px"]
    assert "F_linear" not in linear
    # a block: every pair's solution has them too
    strip = Path(__file__).resolve().parents[1] / "resources" / "strip" / "strip.apdesk.json"
    assert main(["solve", str(strip), "--json"]) == 0
    pairs = json.loads(capsys.readouterr().out)["pairs"]
    assert pairs and all(p["solution"]["residuals_linear"] is not None for p in pairs if p["solution"]["ok"])


def _report_rows(text: str) -> str:
    return re.sub(r"\s+", " ", text)


@pytest.fixture(scope="module")
def merton_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("estimates")
    for name in ("r.html", "r.pdf"):
        assert main(["report", MERTON, "--out", str(out / name), "--no-figures"]) == 0
    return out


def test_the_report_shows_both_estimates_with_their_residuals(merton, merton_report):
    from pypdf import PdfReader

    default, linear = merton["default_json"], merton["linear_json"]
    pdf = _report_rows(" ".join(page.extract_text() for page in PdfReader(str(merton_report / "r.pdf")).pages))
    page = _Tables()
    page.feed((merton_report / "r.html").read_text(encoding="utf-8"))
    html_text = _report_rows(" ".join(page.text))
    for text in (pdf, html_text):
        start = text.index("Both estimates of the correlation")
        part = text[start:]
        assert part.index("optimal (used in items d") < part.index("linear (for comparison)")
        # F and Z of each, at the report's digits
        for name, out in (("optimal", default), ("linear", linear)):
            F_at = part.index(f"F ({name})")
            for value in np.ravel(out["F"]):
                assert number(value, 12) in part[F_at:F_at + 600], (name, value)
            Z_at = part.index(f"Z ({name})")
            for value in np.ravel(out["Z"]):
                assert number(value) in part[Z_at:Z_at + 600], (name, value)
        # σ₀ and rms of each
        for key, ref in (("σ₀ [px]", "sigma0"), ("rms, points used [px]", "rms"), ("rms, check points [px]", "check")):
            values = {"sigma0": (default["estimator"]["sigma0_px"], linear["estimator"]["sigma0_px"]),
                      "rms": (default["rms_epipolar_px"], linear["rms_epipolar_px"]),
                      "check": (default["rms_check_px"], linear["rms_check_px"])}[ref]
            assert f"{key} {number(values[0], 4)} {number(values[1], 4)}" in part, key
        # each point's residual under each estimate
        for opt, lin in zip(default["residuals"], linear["residuals"]):
            assert opt["id"] == lin["id"]
            row = " ".join([opt["id"], *(number(v, 4) for v in (opt["epipolar_left_px"], opt["epipolar_right_px"],
                                                                   lin["epipolar_left_px"], lin["epipolar_right_px"])),
                            "used" if opt["used"] else "check"])
            assert re.search(re.escape(opt["id"]) + r"( G\d)? " + re.escape(row[len(opt["id"]) + 1:]), part), row
    table = page.tables["residuals-both"]
    assert len(table) == 1 + 50 and table[0][2:6] == ["optimal left [px]", "optimal right [px]", "linear left [px]",
                                                      "linear right [px]"]


def test_a_refused_orientation_still_gives_both_estimates_of_the_correlation_that_stands(tmp_path, capsys):
    from test_coplanar_basis import _csv, basis_scene

    csv = _csv(tmp_path, basis_scene(0))
    assert main(["solve", "--points", csv, "--json"]) == 2
    refused = json.loads(capsys.readouterr().out)["correlation"]
    assert main(["solve", "--points", csv, "--json", "--estimator", "linear"]) == 2
    refused_linear = json.loads(capsys.readouterr().out)["correlation"]
    assert refused["estimates"]["used"] == "optimal" and refused["estimates"]["optimal"]["F"] == refused["F"]
    assert refused["residuals_linear"] == refused_linear["residuals"] and len(refused["residuals_linear"]) == 20
    assert main(["solve", "--points", csv]) == 2
    text = capsys.readouterr().out
    assert text.splitlines()[1].startswith("REFUSED") and "Both estimates of the correlation" in text


def test_the_linear_estimates_covariance_matches_its_monte_carlo_spread():
    """:func:`linear_fundamental_covariance` against the spread of the linear F over noise draws (seeded scene, 30
    points, σ = 0.6 px): the trace and the three leading directions, and no spread along F nor off det F = 0."""
    from apdesk.core import correlation
    from apdesk.report.estimates import linear_fundamental_covariance
    from test_optimal import noisy, scene

    rng = np.random.default_rng(5)
    xl, xr, _ = scene(rng, 30, relief=20.0)
    draws = np.array([correlation.fundamental_from_pixels(noisy(rng, xl, 0.6), noisy(rng, xr, 0.6)).ravel()
                      for _ in range(400)])
    mean = draws.mean(axis=0)
    draws *= np.sign(draws @ mean)[:, None]
    empirical = np.cov(draws.T)
    nl, nr = noisy(rng, xl, 0.6), noisy(rng, xr, 0.6)
    F = correlation.fundamental_from_pixels(nl, nr)
    predicted = linear_fundamental_covariance(nl, nr, F, 0.6)
    assert 0.75 < np.trace(empirical) / np.trace(predicted) < 1.3
    w, V = np.linalg.eigh(empirical)
    ratio = np.diag(V[:, -3:].T @ predicted @ V[:, -3:]) / w[-3:]
    assert np.all((ratio > 0.65) & (ratio < 1.5)), ratio
    U, _, Vt = np.linalg.svd(F)
    assert np.linalg.norm(predicted @ F.ravel()) < 1e-12 * np.trace(predicted)
    assert np.linalg.norm(predicted @ np.outer(U[:, 2], Vt[2]).ravel()) < 1e-12 * np.trace(predicted)
    # not the linear estimate of these points: none
    assert linear_fundamental_covariance(nl, nr, np.roll(F, 1), 0.6) is None
    assert linear_fundamental_covariance(nl[:8], nr[:8], F, 0.6) is None


def test_a_linear_solve_gives_the_epipoles_a_sigma_that_matches_their_spread(merton):
    """Merton demo, linear estimate: the epipole σ of the JSON against re-solves of re-noised points on its F
    (Result 5.10 at the linear F gave 1.8 px against a spread of 45 px; none was given)."""
    from apdesk.core import correlation
    from apdesk.io.project_file import load_project

    out = merton["linear_json"]
    assert out["F_covariance_source"].startswith("linear estimate") and out["F_covariance"] is not None
    sigma = np.sqrt(np.diag(out["epipole_left_pixel_covariance"]))
    project = load_project(merton_project_path())
    by_id = {p.id: p for p in project.points}
    used = [r["id"] for r in out["residuals"] if r["used"]]
    xl, xr = np.array([by_id[i].left for i in used]), np.array([by_id[i].right for i in used])
    F = np.array(out["F"])
    on_left, on_right = correlation.basic_points_on_correlation(F, xl, xr)  # the points moved onto F
    rng = np.random.default_rng(7)
    s0 = out["estimator"]["sigma0_px"]
    epipoles = []
    for _ in range(200):
        again = correlation.fundamental_from_pixels(on_left + rng.normal(0, s0, xl.shape),
                                                    on_right + rng.normal(0, s0, xr.shape))
        e = np.linalg.svd(again)[0][:, 2]
        epipoles.append(e[:2] / e[2])
    spread = np.std(epipoles, axis=0)
    assert np.all(np.abs(sigma / spread - 1.0) < 0.3), (sigma, spread)
    readable = [line for line in merton["linear"].splitlines() if line.startswith("  epipole") and "\u00b1" in line]
    assert len(readable) == 2
