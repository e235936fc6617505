"""Results panel: the paper's symbols, point-count guidance, failure advice, never NaN."""

import os
import re

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import math
from types import SimpleNamespace

import numpy as np
import pytest

from apdesk.project.labels import LABELS
from apdesk.qt.results_panel import ResultsPanel, format_number
from apdesk.qt.results_steps import denoised, format_value

#: "nan" / "inf" as a number (not inside "determinant" or "infinity").
NOT_A_NUMBER = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)


def shown_symbol(key: str) -> str:
    """What the panel's plain text shows for the symbol of ``key`` (its HTML without the tags)."""
    return re.sub(r"<[^>]+>", "", LABELS[key].html)


class Failed(SimpleNamespace):
    def __bool__(self):
        return False


@pytest.fixture
def panel(qtbot):
    p = ResultsPanel()
    qtbot.addWidget(p)
    p.resize(520, 700)
    return p


def test_format_number_refuses_non_finite():
    assert format_number(float("nan")) == ""
    assert format_number(math.inf, missing="–") == "–"
    assert format_number(None) == "" and format_number("x") == ""
    assert format_number(-0.001, 2) == "0.00"           # no "-0.00"
    assert format_number(-1.5, 2) == "-1.50"            # ASCII: copies into Python as is
    assert format_number(1.23456789e-7) == "1.23457e-07"
    assert float(format_number(-2.5e-12)) == -2.5e-12
    assert format_number(np.float32(2.5), 1) == "2.5"


@pytest.mark.parametrize("n, needed", [(0, 8), (3, 5), (7, 1)])
def test_points_needed_before_eight(panel, n, needed):
    panel.show_solution(Failed(error_code="too_few_points", error_message=""), n_points=n)
    text = panel.text()
    word = "point" if needed == 1 else "points"
    assert f"{needed} more homologous {word} needed (12 or more recommended)" in text
    panel.show_solution(None, n_points=n)
    assert f"{needed} more homologous {word} needed" in panel.text()


def test_failure_without_own_advice_gets_what_to_do(panel):
    panel.show_solution(Failed(error_code="duplicate_point",
                               error_message="points '7' and '9' have the same coordinates in both images"))
    text = panel.text()
    assert "No solution" in text and "'7' and '9'" in text
    assert "What to do: Delete one of the two points, or re-measure it." in text


# ---- real solves -------------------------------------------------------------------

ROLES = ["G0", "G1", "G2", "G3"]


def solve(left, right, n=None):
    from apdesk.core.stereo import solve_stereo

    n = len(left) if n is None else n
    return solve_stereo([str(i) for i in range(n)], ROLES + [None] * (n - 4), left[:n], right[:n])


@pytest.fixture(scope="module")
def demo_solution():
    from apdesk.demo.resources import demo_project_path
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_project

    solution = solve_project(load_project(demo_project_path()))
    assert solution, solution.error_message
    return solution


def test_demo_solution_with_paper_symbols(panel, demo_solution):
    s = demo_solution
    panel.show_solution(s)
    text = panel.text()
    for key in ("Z", "det_Z", "F", "epipole_left", "epipole_right", "mu_left", "mu_right", "centre_left",
                "centre_right", "axis_point", "z_N", "T_left", "T_right", "model", "conditioning"):
        assert f"{shown_symbol(key)} " in text, key
        assert LABELS[key].reference() in text, key  # the paper's equation number (and errata) with it
    assert "w′ (left)" not in text  # the epipoles are u′0, u″0 (w′0 is only 3.2's epipole at infinity, 3.2.9)
    assert f"Solved with {s.points_used} points, rms {format_number(s.rms_epipolar_px, 2)} px" in text
    assert format_number(s.normal_case.z_N) in text
    rows = [" ".join(format_number(v) for v in row) for row in denoised(np.asarray(s.Z))]
    flat = " ".join(text.split())
    for row in rows:  # one matrix row per line of the copied text
        assert row in flat
    for value in s.relative_orientation.mu_left:
        assert format_number(value) in text
    assert format_value(s.epipole_left_pixel[0]) in text    # finite epipoles in pixels
    assert not NOT_A_NUMBER.search(text)


def test_text_is_selectable_and_copyable(panel, demo_solution, qapp):
    from PySide6.QtCore import Qt

    panel.show_solution(demo_solution)
    assert panel.view.textInteractionFlags() & Qt.TextInteractionFlag.TextSelectableByMouse
    panel.view.selectAll()
    panel.view.copy()
    assert format_number(demo_solution.normal_case.z_N) in qapp.clipboard().text()


def test_normal_case_pair_epipoles_at_infinity(panel):
    rng = np.random.default_rng(2)
    left = rng.uniform(50, 950, (20, 2))
    right = left - np.column_stack([rng.uniform(20, 80, 20), np.zeros(20)])  # x-parallax only
    s = solve(left, right)
    assert s, s.error_message
    panel.show_solution(s)
    text = panel.text()
    assert f"{shown_symbol('epipole_left')} = at infinity" in text
    assert f"{shown_symbol('epipole_right')} = at infinity" in text
    assert not NOT_A_NUMBER.search(text)


def test_coplanar_points_message_names_problem_and_remedy(panel):
    rng = np.random.default_rng(2)
    left = rng.uniform(50, 950, (20, 2))
    H = np.array([[1.1, 0.05, 10], [0.02, 0.95, -5], [1e-5, 2e-5, 1]])
    right_h = np.column_stack([left, np.ones(20)]) @ H.T
    s = solve(left, right_h[:, :2] / right_h[:, 2:] + rng.normal(0, 1e-9, (20, 2)))
    assert not s
    panel.show_solution(s)
    text = panel.text()
    assert "No solution" in text
    assert "all points lie nearly in one plane — measure points off the plane" in text


def test_real_too_few_and_weak(panel):
    rng = np.random.default_rng(4)
    left = rng.uniform(50, 950, (10, 2))
    right = left - np.column_stack([rng.uniform(20, 80, 10), rng.uniform(-3, 3, 10)])
    panel.show_solution(solve(left, right, 6))
    assert "2 more homologous points needed (12 or more recommended)" in panel.text()
    s = solve(left, right, 10)
    assert s, s.error_message
    panel.show_solution(s)  # ten points: solved, but the panel says it is fragile
    text = panel.text()
    assert "Solved with 10 points" in text
    assert "weak: only 10 homologous points: no redundancy to detect blunders — measure 12 or more" in text
    assert text.count("no redundancy to detect blunders") == 1  # not repeated as a warning


def test_object_coordinates_section_names_control_and_check(qtbot):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_solve_object import _paper_with_control

    from apdesk.project.solve import solve_project
    from apdesk.qt.results_panel import ResultsPanel

    panel = ResultsPanel()
    qtbot.addWidget(panel)
    panel.show_solution(solve_project(_paper_with_control({"1", "4", "5", "2", "13"}, {"7"})))
    text = panel.view.toPlainText()
    assert f"{shown_symbol('object')} (14 rows) — {LABELS['object'].name} {LABELS['object'].reference()}" in text
    assert "from 5 control points" in text and "1 check points" in text
    panel.show_solution(solve_project(_paper_with_control({"1", "4", "5"})))
    text = panel.view.toPlainText()
    assert "at least 5 control points" in text and not NOT_A_NUMBER.search(text)


def test_mis_click_note_in_place_of_suspicious_points(panel):
    from apdesk.core.misclick import NOT_ENOUGH_REDUNDANCY, flag_large_residuals

    rng = np.random.default_rng(4)
    left = rng.uniform(50, 950, (10, 2))
    right = left - np.column_stack([rng.uniform(20, 80, 10), rng.uniform(-3, 3, 10)])
    s = solve(left, right, 10)
    assert s, s.error_message
    flags = flag_large_residuals(left, right)
    assert not flags.checked and flags.reason.startswith(NOT_ENOUGH_REDUNDANCY)
    panel.show_solution(s, check_note=flags.reason)
    text = panel.text()
    assert "Mis-click check: Not enough redundancy to check for mis-clicks (10 points, 12 needed)" in text
    assert "Suspicious points" not in text
    assert text.index("Mis-click check") < text.index("Section 4")  # where the flags would be
    panel.show_solution(s, suspicious=[("7", 4.256)], threshold=2.5, check_note="")
    text = panel.text()
    assert "Suspicious points: 7 (4.26 px)" in text and "Mis-click check" not in text
    assert "studentised residual above the 1 % limit (for a point of low leverage: a residual above 2.50 px)" in text
    panel.show_solution(s)  # no note, no flags: neither line
    assert "Mis-click check" not in panel.text() and "Suspicious points" not in panel.text()


def test_matrix_rounding_noise_prints_as_zero(panel):
    Z = np.array([[-4.02e-16, -0.97, -0.13], [1.0, -0.027, 0.08], [0.13, -0.081, 1.69e-5]])
    cells = [format_value(v) for v in denoised(Z).ravel()]
    assert "0" == cells[0] and "1.69e-05" in cells  # noise gone, a small real entry kept
