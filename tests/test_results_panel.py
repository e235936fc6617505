"""Results panel: the paper's symbols, point-count guidance, failure advice, never NaN."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import math
from types import SimpleNamespace

import numpy as np
import pytest

from apdesk.qt.results_panel import ResultsPanel, format_number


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
    assert format_number(-1.5, 2) == "−1.50"            # typographic minus
    assert format_number(1.23456789e-7) == "1.23457·10^-7".replace("-", "−")
    assert format_number(np.float32(2.5), 1) == "2.5"


@pytest.mark.parametrize("n, needed", [(0, 8), (3, 5), (7, 1)])
def test_points_needed_before_eight(panel, n, needed):
    panel.show_solution(Failed(error_code="too_few_points", error_message=""), n_points=n)
    text = panel.text()
    word = "point" if needed == 1 else "points"
    assert f"{needed} more homologous {word} needed (12 or more recommended)" in text
    panel.show_solution(None, n_points=n)
    assert f"{needed} more homologous {word} needed" in panel.text()


def test_failure_names_problem_and_what_to_do(panel):
    panel.show_solution(Failed(error_code="coplanar_points",
                               error_message="All measured points lie nearly in one plane.",
                               diagnostics=None))
    text = panel.text()
    assert "No solution" in text and "nearly in one plane" in text
    assert "What to do: All points lie nearly in one plane: measure points off the plane." in text
    assert "nan" not in text.lower()
