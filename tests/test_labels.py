"""One table of labels and equation numbers (apdesk.project.labels) for the CLI, the report and the window."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.demo.resources import paper_project_path
from apdesk.project.labels import ASCII_SPELLING, ITEMS, LABELS, label, labels_of_item
from test_paper_section4_ae import M_ITEM_E, TABLE_E


def test_the_table_is_complete_and_well_formed():
    assert list(ITEMS) == list("abcdefghi")
    for key, row in LABELS.items():
        assert row.key == key and row.text and row.html and row.name, key
        assert row.equation == "" or re.fullmatch(r"\d\.\d\.\d", row.equation), (key, row.equation)
        assert row.equation or row.section, f"{key}: neither an equation nor a section"
        assert row.item == "" or row.item in ITEMS, key
        assert all(re.fullmatch(r"E\d\d", e) for e in row.errata), key
        assert row.note or not row.errata, f"{key}: errata cited without a note"
        assert row.ascii.isascii(), (key, row.ascii)
    for item in "abcdefgi":  # h prints a model only
        assert labels_of_item(item), item


def test_the_disagreements_of_issue_11_are_decided():
    # the epipoles are the paper's u'_0, u''_0 (not w', w''); w'0 is the normal case's epipole of (3.2.9)
    assert label("epipole_left").text == "u\u20320" and label("epipole_right").text == "u\u20330"
    assert label("w_left").equation == "3.2.9"
    # Z in the affine systems of the basic points is (2.2.3); its condition u'^T Z u'' = 0 is (2.1.3)
    assert label("Z").equation == "2.2.3" and "(2.1.3)" in label("Z").name
    # the bundles of the relative orientation: (2.3.2) / (2.3.3), printed numbers of subsection 2.4 (E21)
    assert label("mu_left").reference() == "(2.3.2; E21, E22, E40)"
    assert label("mu_right").equation == "2.3.3" and "E21" in label("mu_right").errata
    assert "E21" in label("mu_left").note and "2.4" in label("mu_left").note
    # (1.3.5) is μ from a known centre: the normal case's bundles, not the relative orientation's
    assert label("mu_N_left").equation == "1.3.5"


def test_ascii_spelling_of_the_symbols():
    assert label("mu_right").ascii == "mu''"
    assert label("model").ascii == "y_bar"
    assert "\u2032\u2033\u03bc".translate(ASCII_SPELLING) == "'''mu"


def _solve_text(capsys, *args) -> str:
    assert main(["solve", str(paper_project_path()), *args]) == 0
    return capsys.readouterr().out


#: What ``apdesk solve`` (method 3.3) labels from the table: the symbol and the citation appear on one line.
CLI_LABELLED = ("Z", "epipole_left", "epipole_right", "axis_point", "mu_left", "mu_right", "centre_left",
                "centre_right", "model_to_object_affine")


def test_the_cli_labels_its_quantities_from_the_table(capsys):
    lines = _solve_text(capsys).splitlines()
    for key in CLI_LABELLED:
        row = label(key)
        assert any(row.text in line and row.reference() in line for line in lines), key
    assert not any("w\u2032" in line or "w\u2033" in line for line in lines)  # the epipoles are not w


def test_the_cli_prints_m_bar_to_m_in_the_papers_normalisation(capsys):
    """Item e: M scaled so that the fifth point 13 has weight 1, as printed (9 decimals, within 6e-9).

    Before: scaled to point 3 (every entry ×1.101223 of the print).
    """
    text = _solve_text(capsys)
    block = text.split("Matrix of the transformation")[1].splitlines()[2:6]
    M = np.array([[float(v) for v in line.strip(" []").split()] for line in block])
    assert np.abs(M - M_ITEM_E).max() < 6e-9
    assert "point 13 has weight 1" in text
    assert main(["solve", str(paper_project_path()), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["model_to_object_affine"]
    assert out["scaled_to"] == "13"
    assert np.abs(np.array(out["M"]) - M_ITEM_E).max() < 6e-9


def test_without_the_setting_m_is_scaled_to_the_first_non_basic_control_point(tmp_path, capsys):
    doc = json.loads(paper_project_path().read_text(encoding="utf-8"))
    del doc["settings"]["fifth_point"]
    doc["images"] = {side: str(paper_project_path().parent / name) for side, name in doc["images"].items()}
    path = tmp_path / "p.apdesk.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    assert main(["solve", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["model_to_object_affine"]
    assert out["scaled_to"] == "3"
    M = np.array(out["M"])
    # the same matrix up to its scale: the paper's divided by the weight the paper's M gives point 3
    weight_of_3 = M_ITEM_E[0] @ np.r_[1.0, TABLE_E["3"]]
    np.testing.assert_allclose(M, M_ITEM_E / weight_of_3, rtol=0, atol=1e-7)


@pytest.mark.parametrize("key", ["Z", "epipole_left", "mu_left", "display"])
def test_captions(key):
    row = label(key)
    assert row.caption().startswith(row.text + " \u2014 ")
    assert row.reference() in row.caption()
    assert row.html in row.html_caption()


#: What the report (HTML) labels from the table: the symbol's HTML and the citation.
REPORT_LABELLED = ("Z", "det_Z", "F", "epipole_left", "epipole_right", "axis_point", "mu_left", "centre_left",
                   "mu_right", "centre_right", "model", "model_to_object_affine", "A_v_left", "A_v_right",
                   "T_left", "T_right", "Z_N", "u_N", "z_N", "tau_33", "A_left", "A_right", "display",
                   "normal_case_bundles", "normal_plane_projectivity", "conditioning", "object_affine")


def test_the_report_labels_its_quantities_from_the_table(tmp_path, capsys):
    import html

    out = tmp_path / "r.html"
    assert main(["report", str(paper_project_path()), "--out", str(out), "--no-figures"]) == 0
    page = out.read_text(encoding="utf-8")
    for key in REPORT_LABELLED:
        row = label(key)
        assert f"{row.html} <small>{html.escape(row.reference())}</small>" in page, key
    assert "w\u2032</" not in page.split("item-f")[0]  # the epipoles of items b, c are u′0, u″0
