"""The window shows all of section 4 (items a–i) for the paper's example, as printed (issue 11).

The real window opens ``resources/paper/paper.apdesk.json``; the results panel is switched to the paper's
digits with every matrix and table open, and its plain text (what a student copies) is parsed and compared
with the printed values of the existing section-4 tests (errata applied there), to 1.5 units of the last
printed digit. Then the precision switch (six significant / paper / full: the full text reads back as the
same float), the labels (every caption from the one table), below eight points (A_v′, A_v″, u′, u″ from
real clicks) and never a NaN on screen.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from PySide6.QtWidgets import QApplication

from apdesk.core.affine import image_affine_from_pixels, image_affine_transform
from apdesk.demo.resources import demo_project_path, paper_project_path
from apdesk.project.labels import LABELS
from apdesk.qt.results_panel import LABELLED_KEYS
from test_core_correlation import Z_ITEM_C
from test_paper_section4_ae import (CENTRE_LEFT, CENTRE_RIGHT, M_ITEM_E, MU_LEFT, MU_RIGHT, TABLE_A,
                                    TABLE_B_U2_RIGHT, TABLE_E)
from test_paper_section4_fi import ITEM_G_TABLE, ITEM_I_DISPLAY, ITEM_I_TABLE, TABLE_IDS
from test_stereo_pipeline import PAPER_EPIPOLE_LEFT, PAPER_EPIPOLE_RIGHT, PAPER_Z_N
from pane_clicks import click_pane as _click

pytestmark = pytest.mark.gui

NOT_A_NUMBER = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)
NUMBER = re.compile(r"^-?\d+(\.\d+)?(e[-+]\d+)?$")


def symbol(key: str) -> str:
    """The symbol of ``key`` as the panel's plain text shows it (its HTML without tags)."""
    return re.sub(r"<[^>]+>", "", LABELS[key].html)


def block(text: str, caption: str) -> list[str]:
    """The lines of the opened matrix / table whose caption line starts with ``▾ caption (``."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith(f"▾ {caption} ("))
    out = []
    for line in lines[start + 1:]:
        if line.startswith(("▸ ", "▾ ")) or re.match(r"^[a-i]\) ", line) or line.startswith("Errata:"):
            break
        out.append(line)
    return out


def matrix(text: str, caption: str) -> np.ndarray:
    rows = [line.split() for line in block(text, caption)]
    return np.array([[float(v) for v in row] for row in rows if row and all(NUMBER.match(v) for v in row)])


def table(text: str, caption: str) -> dict[str, np.ndarray]:
    out = {}
    for line in block(text, caption):
        parts = line.split()
        if len(parts) > 1 and all(NUMBER.match(v) for v in parts[1:]):
            out[parts[0]] = np.array([float(v) for v in parts[1:]])
    return out


def vector(text: str, name: str) -> np.ndarray:
    """The numbers of the line ``name = (a, b, c) — …``."""
    line = next(line for line in text.splitlines() if line.startswith(f"{name} = "))
    inside = line.split(" = ", 1)[1].split(" — ")[0].strip("()")
    return np.array([float(v) for v in inside.split(", ")])


def decimals_of(text_value: str) -> int:
    return len(text_value.split(".")[1]) if "." in text_value else 0


@pytest.fixture(scope="module")
def paper_text(qapp, tmp_path_factory):
    """The panel's text for the paper's example: paper digits, everything open (and the window)."""
    from PySide6.QtCore import QSettings

    from apdesk.qt.main_window import MainWindow

    QSettings.setPath(QSettings.Format.IniFormat, QSettings.Scope.UserScope, str(tmp_path_factory.mktemp("s")))
    win = MainWindow(persistent=False)
    win.resize(1600, 1000)
    win.show()
    assert win.open_project(paper_project_path(), interactive=False)
    for _ in range(2000):
        QApplication.processEvents()
        if not win.solving and not win.images_loading():
            break
    assert win.solution, win.solution.error_message
    panel = win.results_panel
    panel.set_precision("paper")
    panel.open_all()
    text = panel.text()
    yield text, win
    win.undo_stack.setClean()
    win.close()
    win.deleteLater()


def close(got, printed, decimals: int):
    np.testing.assert_allclose(got, printed, rtol=0, atol=1.5 * 10.0 ** -decimals)


def test_items_a_to_e_as_printed(paper_text):
    text, _ = paper_text
    a = table(text, symbol("object_affine"))
    for pid, printed in TABLE_A.items():
        if pid in a:  # the table also prints O′, O″ (not measured points)
            close(a[pid], printed, 7)
    assert set(TABLE_IDS) <= set(a)
    b = table(text, "u′, u″")
    for pid, printed in TABLE_B_U2_RIGHT.items():
        if pid in b:
            close(b[pid][3], printed, 7)
    close(matrix(text, symbol("Z")), Z_ITEM_C, 8)
    det = next(line for line in text.splitlines() if line.startswith(f"{symbol('det_Z')} = "))
    assert det.split(" = ")[1].split(" ")[0] == "0.0000000000"  # printed det(Z) = 0.0000000000
    close(vector(text, symbol("epipole_left")), PAPER_EPIPOLE_LEFT, 5)
    close(vector(text, symbol("epipole_right")), PAPER_EPIPOLE_RIGHT, 5)
    close(vector(text, symbol("mu_left")), MU_LEFT, 7)
    close(vector(text, symbol("centre_left")), CENTRE_LEFT, 7)
    close(vector(text, symbol("mu_right")), MU_RIGHT, 7)
    close(vector(text, symbol("centre_right")), CENTRE_RIGHT, 7)
    close(vector(text, symbol("axis_point")), (-1.0, 0.5, 3.5), 1)
    e = table(text, symbol("model"))
    for pid, printed in TABLE_E.items():
        close(e[pid][:3], printed, 7)
    # M̄ → M in the paper's normalisation (fifth point 13); 9 decimals, to the 6e-9 of the section-4 test
    M = matrix(text, symbol("model_to_object_affine"))
    np.testing.assert_allclose(M, M_ITEM_E, rtol=0, atol=6e-9)
    mapped = table(text, "M̄ → M: y")
    for pid in TABLE_IDS:
        close(mapped[pid], TABLE_A[pid], 7)  # the right half of table e is table a again


def test_items_f_to_i_as_printed(paper_text):
    text, win = paper_text
    g = table(text, f"{symbol('u_N')} [3.2]")
    printed_g = dict(zip(TABLE_IDS, ITEM_G_TABLE))
    for pid in TABLE_IDS:
        close(g[pid], printed_g[pid], 8)
    # item f: G′3, G″3 in the normal case are point 2's row of item g's table (G3 = point 2)
    close(vector(text, f"{symbol('uN3_left')} [3.2]"), printed_g["2"][:2], 7)
    close(vector(text, f"{symbol('uN3_right')} [3.2]"), printed_g["2"][2:], 7)
    mu_N = vector(text, f"{symbol('mu_N_left')} [3.2]")
    close(vector(text, f"{symbol('mu_N_right')} [3.2]"), mu_N, 7)  # μ′N = μ″N: the normal case (item f)
    # item h: the model from the normal case is the relative model of item e
    h = table(text, f"{symbol('model_normal_case')} [3.2]")
    for pid, printed in TABLE_E.items():
        close(h[pid], printed, 7)
    # item i
    z_N = vector(text, f"{symbol('z_N')} [3.3]")
    close(z_N, [PAPER_Z_N], 8)
    i = table(text, f"{symbol('u_N')} [3.3]")
    display = table(text, f"{symbol('display')} [3.3]")
    for pid, row_u, row_x in zip(TABLE_IDS, ITEM_I_TABLE, ITEM_I_DISPLAY):
        close(i[pid], row_u, 6)
        np.testing.assert_allclose(display[pid], row_x, rtol=0, atol=0.06)  # as test_item_i_display_table
    A_right = matrix(text, f"{symbol('A_right')} [3.3]")
    assert A_right[1, 2] == pytest.approx(PAPER_Z_N, abs=1.5e-6)  # A″ = [[1,0,0],[0,1,z_N],[0,a21,1]]
    # 3.2 and 3.3 side by side: each column is that method's z_N, τ′1, τ′2, τ″1, τ″2
    both = table(text, "3.2 | 3.3")
    shown_32 = [both[k][0] for k in ("z_N", "τ′1", "τ′2", "τ″1", "τ″2")]
    shown_33 = [both[k][1] for k in ("z_N", "τ′1", "τ′2", "τ″1", "τ″2")]
    nc33 = win.solution.normal_case
    close(shown_33, [nc33.z_N, *nc33.tau_left, *nc33.tau_right], 8)
    assert shown_32[0] == pytest.approx(g_z_N(text), abs=1.5e-7)
    assert shown_32[0] != pytest.approx(shown_33[0], abs=1e-4)  # two normal cases, not one printed twice


def g_z_N(text: str) -> float:
    return float(vector(text, f"{symbol('z_N_32')} [3.2]")[0])


def test_every_caption_is_the_tables(paper_text):
    text, win = paper_text
    panel = win.results_panel
    keys = {q.key for step in panel.steps for q in step.quantities}
    assert keys <= set(LABELLED_KEYS) <= set(LABELS)
    for step in panel.steps:
        for q in step.quantities:
            if q.name:  # a derived quantity (pixels, singular values) names itself
                continue
            caption = f"{LABELS[q.key].name} {LABELS[q.key].reference()}".strip()
            assert caption in text, q.anchor
    assert not NOT_A_NUMBER.search(text)
    # the paper's order: the item headings a..i follow one another
    headings = [line[:2] for line in text.splitlines() if re.match(r"^[a-i]\) ", line)]
    assert headings == [f"{c})" for c in "abcdefghi"]


def test_the_precision_switch(paper_text):
    _, win = paper_text
    panel = win.results_panel
    mu = win.solution.relative_orientation.mu_left
    for precision, expected in (("six", f"{mu[2]:.6g}"), ("paper", f"{mu[2]:.7f}"), ("full", repr(float(mu[2])))):
        panel.set_precision(precision)
        assert panel.precision_box.currentData() == precision
        shown = vector(panel.text(), symbol("mu_left"))
        line = next(line for line in panel.text().splitlines() if line.startswith(f"{symbol('mu_left')} = "))
        assert expected in line, precision
        if precision == "full":  # every digit: the text reads back as the very float
            assert shown[2] == float(mu[2])
            Z = matrix(panel.text(), symbol("Z"))
            nonzero = np.abs(win.solution.Z) > 1e-12
            np.testing.assert_array_equal(Z[nonzero], np.asarray(win.solution.Z)[nonzero])
        if precision == "paper":
            assert decimals_of(line.split("(")[1].split(",")[0]) == 7
    # the combo box is the same switch
    panel.precision_box.setCurrentIndex(panel.precision_box.findData("six"))
    assert panel.precision == "six"
    panel.set_precision("paper")


def test_closing_and_opening_a_table(paper_text, qtbot):
    _, win = paper_text
    panel = win.results_panel
    anchor = "Z"
    panel.toggle(anchor)
    assert f"▸ {symbol('Z')} (" in panel.text() and anchor not in panel.opened
    panel.toggle(anchor)
    assert f"▾ {symbol('Z')} (" in panel.text()
    panel.close_all()
    assert "▾ " not in panel.text()
    panel.open_all()


def test_below_eight_points_what_can_already_be_computed(qtbot, make_main_window, stereo_scene, textured_image):
    win = make_main_window(persistent=False)
    for k, side in enumerate(("left", "right")):
        win.panes[side].set_image_array(textured_image(640, 480, seed=k + 1))
    win.fit_all()
    points = stereo_scene[0][:5]
    # G0 only in the left image: nothing can be computed yet
    _click(qtbot, win, "left", points[0].left)
    assert "A_v′ need" not in win.results_panel.text()
    _click(qtbot, win, "right", points[0].right)
    for p in points[1:]:
        _click(qtbot, win, "left", p.left)
        _click(qtbot, win, "right", p.right)
    qtbot.waitUntil(lambda: not win.solving, timeout=5000)
    assert not win.solution and len(win.project) == 5
    panel = win.results_panel
    panel.set_precision("full")
    panel.open_all()
    text = panel.text()
    assert "3 more homologous points needed" in text and "What can be computed already" in text
    measured = {p.id: p for p in win.project}
    g = [measured[p.id] for p in points[:3]]
    for key, side in (("A_v_left", "left"), ("A_v_right", "right")):
        shown = matrix(text, symbol(key))
        np.testing.assert_array_equal(shown, image_affine_transform(*(q.xy(side) for q in g)))
    u = table(text, "u′, u″")
    for pid, p in measured.items():
        left = image_affine_from_pixels(np.array([p.left]), *(q.left for q in g))[0]
        right = image_affine_from_pixels(np.array([p.right]), *(q.right for q in g))[0]
        np.testing.assert_allclose(u[pid], np.r_[left, right], rtol=0, atol=1e-12)
    assert not NOT_A_NUMBER.search(text)


@pytest.mark.parametrize("precision", ["six", "paper", "full"])
def test_never_nan_on_the_merton_demo(qtbot, make_main_window, precision):
    win = make_main_window(persistent=False)
    assert win.open_project(demo_project_path(), interactive=False)
    qtbot.waitUntil(lambda: not win.solving and not win.images_loading(), timeout=20000)
    panel = win.results_panel
    panel.set_precision(precision)
    panel.open_all()
    text = panel.text()
    assert win.solution and "Section 4 of the paper" in text
    assert not NOT_A_NUMBER.search(text)
    # no object coordinates in the demo: item a says what it needs instead of numbers
    assert "needs the object coordinates (X, Y, Z) of G0..G3" in text
