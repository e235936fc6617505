"""``apdesk report``: the paper's section 4, items a–i, in HTML and PDF — every printed value, errata applied.

The printed values are the tables of the section-4 tests (test_paper_section4_ae/fi, test_core_correlation);
tolerances as there (ERRATA.md: 1.5 units of the last printed digit; 6e-9 for M̄ → M, see item e's test).
The HTML is parsed with html.parser (its tables by id), the PDF's text with pypdf (a table row is one line).
"""

from __future__ import annotations

import re
from html.parser import HTMLParser

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core.normal_case import normal_case_correlation
from apdesk.demo.resources import paper_project_path
from test_core_correlation import Z_ITEM_C
from test_paper_section4_ae import (CARTESIAN_A, CENTRE_LEFT, CENTRE_RIGHT, EPIPOLES_ITEM_C, M_ITEM_E, MU_LEFT, MU_RIGHT,
                                    TABLE_A, TABLE_B_U2_RIGHT, TABLE_E)
from test_paper_section4_fi import (A_ITEM_I, ITEM_E_MODEL, ITEM_F, ITEM_G_TABLE, ITEM_I, ITEM_I_BUNDLES,
                                    ITEM_I_DISPLAY, ITEM_I_TABLE, T_ITEM_G, TABLE_IDS)

PRIMED = {"O'": "O\u2032", "O''": "O\u2033"}


class _Tables(HTMLParser):
    """Every ``<table id=...>`` of a page as rows of cell texts; the image sources; the whole text."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self.images: list[str] = []
        self.text: list[str] = []
        self._table = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(attrs.get("id") or f"anonymous{len(self.tables)}", [])
        elif tag == "tr" and self._table is not None:
            self._table.append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(attrs.get("src", ""))

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag in ("td", "th") and self._cell is not None:
            self._table[-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    for name in ("r.html", "r.pdf"):
        assert main(["report", str(paper_project_path()), "--out", str(out / name)]) == 0
    return out


@pytest.fixture(scope="module")
def html_tables(written):
    parser = _Tables()
    parser.feed((written / "r.html").read_text(encoding="utf-8"))
    return parser


@pytest.fixture(scope="module")
def pdf_lines(written):
    from pypdf import PdfReader

    reader = PdfReader(str(written / "r.pdf"))
    return [re.sub(r"\s+", " ", line).strip() for page in reader.pages for line in page.extract_text().splitlines()]


def _numbers(cells) -> np.ndarray:
    return np.array([float(c) for c in cells if re.fullmatch(r"-?\d+\.\d+", c)])


def _after_name(line: str, name: str) -> str | None:
    """The rest of ``line`` when it starts with ``name`` (spaces inside the name ignored: PDF subscripts), else None."""
    k = 0
    for ch in name.replace(" ", ""):
        while k < len(line) and line[k] == " ":
            k += 1
        if k >= len(line) or line[k] != ch:
            return None
        k += 1
    return line[k:] if k == len(line) or line[k] == " " else None


class _Source:
    """Rows of the report by their first cell, from the HTML tables or the PDF's lines."""

    def __init__(self, kind, html_tables, pdf_lines):
        self.kind, self.html, self.pdf = kind, html_tables, pdf_lines

    def row(self, table: str, name: str, after: str = "") -> np.ndarray:
        if self.kind == "html":
            rows = [r for r in self.html.tables[table] if r and r[0] == name]
            assert rows, (table, name)
            return _numbers(rows[0][1:])
        lines = self.pdf[self._start(after):] if after else self.pdf
        for line in lines:
            rest = _after_name(line, name)
            if rest is not None and len(_numbers(rest.split(" "))):
                return _numbers(rest.split(" "))
        raise AssertionError((table, name))

    def matrix(self, table: str, after: str, size: int = 3) -> np.ndarray:
        if self.kind == "html":
            return np.array([_numbers(r) for r in self.html.tables[table]])
        lines = self.pdf[self._start(after) + 1:]
        rows = [_numbers(ln.split(" ")) for ln in lines]
        return np.array([r for r in rows if len(r) == size][:size])

    def _start(self, needle: str) -> int:
        return next(k for k, ln in enumerate(self.pdf) if needle in ln)


@pytest.fixture(scope="module", params=["html", "pdf"])
def report(request, html_tables, pdf_lines):
    return _Source(request.param, html_tables, pdf_lines)


def _close(got, expected, tol, what):
    got, expected = np.asarray(got, float), np.asarray(expected, float)
    assert got.shape == expected.shape, (what, got, expected)
    assert np.abs(got - expected).max() < tol, (what, got, expected)


def test_item_a_object_affine_coordinates(report):
    for pid, y in TABLE_A.items():  # E36 (point 6) and E37 (O', O'') applied in the table
        row = report.row("table-a", PRIMED.get(pid, pid), after="a. Computation")
        _close(row[-3:], y, 1.5e-7, pid)
        if pid in CARTESIAN_A:  # the assumed cartesian model [m], the input of the example
            _close(row[:3], CARTESIAN_A[pid], 1e-9, pid)


def test_item_b_image_coordinates(report):
    for pid, u2 in TABLE_B_U2_RIGHT.items():  # E39: point 4 is 0; O' is the epipole in the right image
        row = report.row("table-b", PRIMED.get(pid, pid), after="b. Computation")
        _close(row[-1], u2, 1.5e-7, pid)


def test_item_c_correlation_and_epipoles(report):
    _close(report.matrix("Z", "c. Result of correlation"), Z_ITEM_C, 1.5e-8, "Z")
    text = " ".join(report.pdf) if report.kind == "pdf" else "".join(report.html.text)
    det = float(re.search(r"det Z \(subsection 2\.1 \(property 1 of C\)\) = (-?\d+\.\d+)", re.sub(r"\s+", " ", text))
                .group(1))
    assert abs(det) < 5e-11  # printed 0.0000000000
    for name, printed in zip(("u\u20320", "u\u20330"), EPIPOLES_ITEM_C):
        _close(report.row("epipoles", name, after="Epipoles")[:2], printed, 1.5e-5, name)


def test_item_d_relative_orientation(report):
    for name, printed in (("\u03bc\u2032", MU_LEFT), ("y\u20320", CENTRE_LEFT), ("\u03bc\u2033", MU_RIGHT),
                          ("y\u20330", CENTRE_RIGHT)):
        row = report.row("item-d-table", name, after="d. Relative orientation")
        _close(row[-3:], printed, 1.5e-7, name)


def test_item_e_model_and_m_bar_to_m_in_the_papers_normalisation(report):
    for pid, yb in TABLE_E.items():
        row = report.row("table-e", pid, after="e. Projectively")
        _close(row[:3], yb, 1.5e-7, pid)
        _close(row[-3:], TABLE_A[pid], 1.5e-7, pid)  # the right half: Transformation M̄ → M
    M = report.matrix("M", "M\u0304 \u2192 M", size=4) if report.kind == "html" else \
        report.matrix("M", "M\u0304 \u2192 M (1.5.4) =", size=4)
    _close(M, M_ITEM_E, 6e-9, "M")  # scaled to point 13 as printed (before: to point 3, x1.1012)


def test_item_f_first_normal_case(report):
    after = "f. First transformation"
    for name, printed in (("u\u2032N31, u\u2032N32", ITEM_F["uN3_left"]), ("\u03bc\u2032N", ITEM_F["mu_N"]),
                          ("w\u203201, w\u203202", ITEM_F["w"]), ("z_N", [ITEM_F["z_N"]]),
                          ("u\u2033N31, u\u2033N32", ITEM_F["uN3_right"]), ("\u03bc\u2033N", ITEM_F["mu_N"]),
                          ("y\u20320", CENTRE_LEFT), ("y\u20330", CENTRE_RIGHT)):
        row = report.row("item-f", name, after=after)
        _close(row[:len(printed)], printed, 1.5e-7, name)


def test_item_g_transformed_coordinates(report):
    _close(report.matrix("T_left_32", "g. Transformed"), T_ITEM_G[0], 1.5e-7, "T'")
    _close(report.matrix("T_right_32", "g. Transformed") if report.kind == "html" else
           report.matrix("T_right_32", "T\u2033 (3.1.2)"), T_ITEM_G[1], 1.5e-7, "T''")
    for pid, printed in zip(TABLE_IDS, ITEM_G_TABLE):
        _close(report.row("table-g", pid, after="of the normal case 3.2"), printed, 1.5e-8, pid)
    ZN = report.matrix("Z_N_32", "control: the correlation")
    _close(ZN, normal_case_correlation(ITEM_F["z_N"]), 1.5e-7, "Z_N")


def test_item_h_model_from_the_normal_case(report):
    for pid, yb in ITEM_E_MODEL.items():
        _close(report.row("table-h", pid, after="h. Reconstruction"), yb, 1.5e-7, pid)


def test_item_i_second_normal_case(report, html_tables):
    text = "".join(html_tables.text) if report.kind == "html" else " ".join(report.pdf)
    flat = re.sub(r"\s+", " ", text)
    z = float(re.search(r"z_?N \(3\.3\.5; E45\) = (-?\d+\.\d+)", flat).group(1))
    _close(z, ITEM_I["z_N"], 1.5e-8, "z_N")
    taus = [float(v) for v in re.findall(r"\u03c4[\u2032\u2033] ?[12] = (-?\d+\.\d+)", flat)[:4]]
    _close(taus, [*ITEM_I["tau_left"], *ITEM_I["tau_right"]], 1.5e-8, "tau (E42)")
    _close(report.matrix("T_left_33", "i. Second normal"), ITEM_I["T_left"], 1.5e-8, "T' 3.3")
    _close(report.matrix("T_right_33", "T\u2033 (3.1.2) = (3.3.3; E42)") if report.kind == "pdf" else
           report.matrix("T_right_33", ""), ITEM_I["T_right"], 1.5e-8, "T'' 3.3")
    for name, printed, tol in (("\u03bc\u2032N", ITEM_I_BUNDLES["mu"], 1.5e-7), ("\u03bc\u2033N", ITEM_I_BUNDLES["mu"], 1.5e-7),
                               ("y\u20320", ITEM_I_BUNDLES["centre_left"], 1.5e-7),
                               ("y\u20330", ITEM_I_BUNDLES["centre_right"], 1.5e-7)):
        _close(report.row("item-i-bundles", name, after="same y_A as item d"), printed, tol, name)
    for pid, printed, display in zip(TABLE_IDS, ITEM_I_TABLE, ITEM_I_DISPLAY):
        row = report.row("table-i", pid, after="of the normal case 3.3")
        _close(row[:4], printed, 1.5e-6, pid)
        if len(row) == 5:  # E45: exactly one z_N for every moving point
            _close(row[4], ITEM_I["z_N"], 1.5e-8, pid)
        _close(report.row("table-display", pid, after="shifted by"), display, 0.06, pid)  # E44
    _close(report.matrix("A_left", "A\u2032 (3.4.1"), A_ITEM_I[0], 1.5e-6, "A'")
    _close(report.matrix("A_right", "A\u2033 (3.4.1"), A_ITEM_I[1], 1.5e-6, "A''")


def test_the_html_opens_offline(html_tables, written):
    """Every image is embedded; nothing refers to another file or the network."""
    names = [src for src in html_tables.images]
    assert len(names) >= 5 and all(src.startswith("data:image/png;base64,") for src in names)
    page = (written / "r.html").read_text(encoding="utf-8")
    assert "http:" not in page and "https:" not in page and "src=\"figure:" not in page


def test_the_pdf_is_qts_and_has_the_figures(written):
    from pypdf import PdfReader

    reader = PdfReader(str(written / "r.pdf"))
    assert len(reader.pages) >= 5
    assert "Qt" in str(reader.metadata.get("/Producer", "")) and reader.metadata.get("/Creator") == "apdesk"
    images = sum(len(page.images) for page in reader.pages)
    assert images >= 5


@pytest.mark.parametrize("args, code", [
    (["--out", "r.txt"], "bad_arguments"),
    (["--out", "missing-folder/r.html"], "bad_output"),
    (["--out", "r.html", "--method", "3.4"], None),
])
def test_bad_requests_exit_2_with_one_line(tmp_path, capsys, monkeypatch, args, code):
    monkeypatch.chdir(tmp_path)
    assert main(["report", str(paper_project_path()), *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("apdesk")
    assert not list(tmp_path.iterdir())  # nothing written


def _decoded(figure):
    import cv2

    return cv2.imdecode(np.frombuffer(figure.png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]


def _pixels_of(rgb_image, colour, tolerance=40):
    return np.argwhere(np.abs(rgb_image.astype(int) - colour).max(axis=2) <= tolerance)


def test_photograph_figures_show_lines_residual_vectors_and_the_far_epipole():
    """Pixel probes on the Merton pair: green epipolar lines, magenta residual vectors, and an arrow at the left
    border towards the epipoles (both far to the left, x < 0)."""
    from apdesk.demo.resources import demo_project_path
    from apdesk.io.images import load_image
    from apdesk.io.project_file import load_project
    from apdesk.project.solve import solve_project
    from apdesk.report.figures import EPIPOLE_RGB, LINE_RGB, RESIDUAL_RGB, photograph_figure

    project = load_project(demo_project_path())
    sol = solve_project(project)
    for side, epipole in (("left", sol.epipole_left_pixel), ("right", sol.epipole_right_pixel)):
        assert epipole[0] < 0
        figure = photograph_figure(sol, project.points, load_image(project.images[side]), side)
        img = _decoded(figure)
        arrow = _pixels_of(img, EPIPOLE_RGB, 30)
        assert len(arrow) > 50 and arrow[:, 1].mean() < 0.2 * img.shape[1], side  # at the left border
        assert len(_pixels_of(img, LINE_RGB, 30)) > 2000, side
        assert len(_pixels_of(img, RESIDUAL_RGB, 30)) > 100, side
        assert "outside the figure" in figure.caption_html and "\u00d7" in figure.caption_html


def test_a_project_that_does_not_solve_is_refused_with_its_reason(tmp_path, capsys):
    import json

    doc = json.loads(paper_project_path().read_text(encoding="utf-8"))
    doc["points"] = doc["points"][:6]  # basic points and two more: no correlation
    doc["images"] = {side: None for side in doc["images"]}
    path = tmp_path / "few.apdesk.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    assert main(["report", str(path), "--out", str(tmp_path / "r.pdf")]) == 2
    err = capsys.readouterr().err
    assert "does not solve" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.pdf").exists()
