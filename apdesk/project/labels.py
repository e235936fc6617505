"""The paper's symbols, names and equation numbers of every quantity apdesk shows: one table.

The window's results panel, ``apdesk solve``'s readable output and ``apdesk report`` all label a
quantity from :data:`LABELS` (a test holds them equal), so a symbol or an equation number is
decided here once. Equation numbers are the paper's as printed (Brandstätter 1996); where the
print is wrong the errata entries are named (``ERRATA.md``), e.g. E21: the equations of
subsection 2.4 (relative orientation) are printed as (2.3.0)–(2.3.4), and apdesk cites them
under those printed numbers.

Conventions of the symbols: ′ marks the left image P′, ″ the right image P″; component
indices are written as plain digits in text (``u′01``, ``μ′1``) and as subscripts in HTML.

Examples
--------
>>> LABELS["epipole_left"].text, LABELS["epipole_left"].equation
('u′0', '2.1.6')
>>> LABELS["Z"].reference()
'(2.2.3)'
"""

from __future__ import annotations

import html as _html
from dataclasses import dataclass

PRIME, DPRIME = "\u2032", "\u2033"

#: The items of the paper's section 4, in its order, with its headings.
ITEMS: dict[str, str] = {
    "a": "Computation of the spatial model from assumed data",
    "b": "Computation of image coordinates",
    "c": "Result of correlation with affine coordinates",
    "d": "Relative orientation of the two projective bundles",
    "e": "Projectively distorted model from relatively oriented images and projective transformation",
    "f": "First transformation to the normal case (subsection 3.2)",
    "g": "Transformed affine coordinates",
    "h": "Reconstruction of M\u0304 from normal case",
    "i": "Second normal case transformation (subsection 3.3)",
}

#: How the symbols are spelled where only ASCII can be written (a cp1252 console, a file name).
ASCII_SPELLING = str.maketrans({PRIME: "'", DPRIME: "''", "\u03bc": "mu", "\u03c4": "tau", "\u03c3": "sigma",
                                "\u0233": "y_bar", "\u1d40": "^T", "\u207b": "^-", "\u00b9": "1", "\u2212": "-",
                                "\u2014": "-", "\u2192": "->", "\u221d": "~", "\u21d2": "=>", "\u00d7": "x",
                                "\u00e4": "ae", "\u0304": "_bar", "\u221e": "oo", "\u00b1": "+/-",
                                "\u03c7": "chi", "\u2013": "-"})


@dataclass(frozen=True)
class Label:
    """One quantity of the paper: how it is written, called and cited.

    Attributes
    ----------
    key : str
        apdesk's stable name of the quantity (also used by the JSON where it names the same thing).
    text : str
        The symbol in Unicode text, e.g. ``"u′0"`` (indices as plain digits).
    html : str
        The same symbol in HTML (indices as ``<sub>``).
    name : str
        What it is, in plain words.
    equation : str
        The paper's equation number as printed, without parentheses (``"2.2.3"``); ``""`` when the
        paper gives none (then ``section`` says where it is defined).
    item : str
        The section-4 item (``"a"``..``"i"``) that prints it, ``""`` if none.
    errata : tuple of str
        The errata entries (``"E18"``) that concern the equation or the printed value.
    note : str
        What the errata change, in one sentence (empty when the print is right).
    section : str
        The paper's (sub)section, for quantities without an equation number.
    """

    key: str
    text: str
    html: str
    name: str
    equation: str = ""
    item: str = ""
    errata: tuple[str, ...] = ()
    note: str = ""
    section: str = ""

    @property
    def ascii(self) -> str:
        """The symbol spelled in ASCII (``u'0``, ``mu'1``)."""
        return self.text.translate(ASCII_SPELLING)

    def reference(self) -> str:
        """The citation: ``"(2.2.6; E18)"``, ``"(subsection 1.3; E07)"``, or ``""``."""
        where = self.equation or (f"subsection {self.section}" if self.section else "")
        parts = [p for p in (where, ", ".join(self.errata)) if p]
        return f"({'; '.join(parts)})" if parts else ""

    def caption(self) -> str:
        """``"u′0 — epipole in the left image P′ (2.1.6; E18)"`` (text)."""
        ref = self.reference()
        return f"{self.text} \u2014 {self.name}" + (f" {ref}" if ref else "")

    def html_caption(self) -> str:
        """:meth:`caption` in HTML (the symbol with subscripts, the words escaped)."""
        ref = self.reference()
        return f"{self.html} \u2014 {_html.escape(self.name)}" + (f" {_html.escape(ref)}" if ref else "")


def _label(key, text, html, name, equation="", item="", errata=(), note="", section="") -> Label:
    return Label(key, text, html, name, equation, item, tuple(errata), note, section)


_E21 = "E21: subsection 2.4 is printed with the numbers (2.3.0)–(2.3.4); cited here as printed"

_ROWS = [
    # item a: the object in the affine system of the basic points
    _label("object_affine", "y", "<b>y</b>", "object affine coordinates (1, y1, y2, y3) w.r.t. the basic points G0..G3",
           "1.1.4", "a", ("E36", "E37"),
           "the printed table a has point 6 y2 = 0.8981410 (read 0.8081410, E36) and lost the minus signs of "
           "y1 of O′, O″ (E37)"),
    # item b: image affine coordinates
    _label("A_v_left", f"A_v{PRIME}", f"<b>A</b><sub>v</sub>{PRIME}",
           "affine transformation (1, x, y) = A_v (1, u1, u2) of the left image", "1.4.1", "b", ("E11",),
           "the last matrix of (1.4.1) is printed with x1−xC, x2−xC; read x1−x0, x2−x0 (E11)"),
    _label("A_v_right", f"A_v{DPRIME}", f"<b>A</b><sub>v</sub>{DPRIME}",
           "affine transformation (1, x, y) = A_v (1, u1, u2) of the right image", "1.4.1", "b", ("E11",),
           "the last matrix of (1.4.1) is printed with x1−xC, x2−xC; read x1−x0, x2−x0 (E11)"),
    _label("u_left", f"u{PRIME}", f"<b>u</b>{PRIME}",
           "image affine coordinates (1, u1, u2) w.r.t. the images of G0, G1, G2, left", "1.4.1", "b", ("E39",),
           "the printed table b survived only as its u″2 column; point 4 reads 1.0000000 there (read 0, E39)"),
    _label("u_right", f"u{DPRIME}", f"<b>u</b>{DPRIME}",
           "image affine coordinates (1, u1, u2) w.r.t. the images of G0, G1, G2, right", "1.4.1", "b", ("E39",),
           "the printed table b survived only as its u″2 column; point 4 reads 1.0000000 there (read 0, E39)"),
    # item c: correlation and epipoles
    _label("Z", "Z", "<b>Z</b>",
           f"correlation matrix in the affine systems of the basic points, u{PRIME}\u1d40 Z u{DPRIME} = 0 (2.1.3), "
           "scaled to z10 = 1", "2.2.3", "c"),
    _label("det_Z", "det Z", "det <b>Z</b>", "determinant of Z (0: rank 2, all epipolar lines meet)", "", "c",
           section="2.1 (property 1 of C)"),
    _label("F", "F", "<b>F</b>", f"the correlation in pixels, [x{PRIME}, y{PRIME}, 1] F [x{DPRIME}, y{DPRIME}, 1]\u1d40 = 0",
           "", "c", section="2.2"),
    _label("epipole_left", f"u{PRIME}0", f"<b>u</b>{PRIME}<sub>0</sub>",
           f"epipole in the left image P{PRIME}, Z\u1d40 u{PRIME}0 = 0", "2.1.6", "c", ("E18",),
           "the closed form (2.2.6) is printed with both numerators' signs reversed (E18)"),
    _label("epipole_right", f"u{DPRIME}0", f"<b>u</b>{DPRIME}<sub>0</sub>",
           f"epipole in the right image P{DPRIME}, Z u{DPRIME}0 = 0", "2.1.6", "c", ("E19",),
           "the closed form (2.2.7) is printed with both numerators' signs reversed (E19)"),
    _label("epipolar_residual", "d", "d", "distance of a point from the epipolar line of its partner [px]",
           "2.2.5", "c"),
    _label("conditioning", "\u03c38/\u03c31", "\u03c3<sub>8</sub>/\u03c3<sub>1</sub>",
           "conditioning of the normalised design matrix (< 1e-9 critical, < 1e-3 weak)", "", "c",
           section="2.3 (ERRATA guide item 6)"),
    _label("rms", "rms", "rms", "root mean square of the epipolar residuals of the points used [px]", "2.2.5", "c"),
    _label("sigma0", "\u03c30", "\u03c3<sub>0</sub>",
           "a-posteriori standard deviation of a measured coordinate of the optimal estimate of Z [px]", "", "c",
           section="2.2 (not in the paper: apdesk's minimum-geometric-error estimate)"),
    _label("svd", "\u03c3i", "\u03c3<sub>i</sub>",
           "singular values of the normalised design matrix of (2.2.4) and of Z (rank 2: \u03c33 of Z = 0)", "2.2.4",
           "c", section="ERRATA guide items 1, 2, 6"),
    # item d: relative orientation
    _label("axis_point", "y_A", "<b>y</b><sub>A</sub>", "a point of the epipolar axis (the base line)",
           "2.3.1", "d", ("E21",), _E21),
    _label("mu_left", f"\u03bc{PRIME}", f"\u03bc{PRIME}",
           f"projective parameters (\u03bc{PRIME}0 = 1, \u03bc{PRIME}1 = \u03bc{PRIME}2, \u03bc{PRIME}3) of the "
           "left bundle", "2.3.2", "d", ("E21", "E22", "E40"),
           "item d cites \u201cEq. (3.2.2)\u201d: read (2.3.2) (E40); second (2.3.1) lacks a \u03bc2 (E22); " + _E21),
    _label("centre_left", f"y{PRIME}0", f"<b>y</b>{PRIME}<sub>0</sub>",
           "left centre of projection, object affine coordinates", "1.3.4", "d", ("E07",),
           "(1.3.4) is printed as one merged line; it is three equations (E07)", "1.3"),
    _label("mu_right", f"\u03bc{DPRIME}", f"\u03bc{DPRIME}",
           f"projective parameters (\u03bc{DPRIME}0 = 1, \u03bc{DPRIME}1, \u03bc{DPRIME}2, \u03bc{DPRIME}3) of the "
           "right bundle", "2.3.3", "d", ("E21", "E23", "E40"),
           "item d cites \u201c(3.2.4) and (3.2.3)\u201d: read (2.3.3) (E40); \u03bc′1 there is \u03bc″1 (E23); " + _E21),
    _label("centre_right", f"y{DPRIME}0", f"<b>y</b>{DPRIME}<sub>0</sub>",
           "right centre of projection, object affine coordinates", "1.3.4", "d", ("E07",),
           "(1.3.4) is printed as one merged line; it is three equations (E07)", "1.3"),
    # item e: relative model and M̄ → M
    _label("model", "\u0233", "<b>\u0233</b>", "relative (projectively distorted) model by spatial intersection",
           "2.3.4", "e", ("E21", "E26"), "Table 2.3 (its coefficients) has OCR damage, corrected by E26; " + _E21),
    _label("model_residual", "r", "r", "rms of the four intersection equations (2.3.4) of a point", "2.3.4", "e",
           ("E21",), _E21),
    _label("model_to_object_affine", "M\u0304 \u2192 M", "<b>M\u0304</b> \u2192 <b>M</b>",
           "regular 3-D projectivity of the relative model onto the object affine model, (1, y) \u221d M (1, \u0233), "
           "fixing G0..G3, scaled so that the fifth point has weight 1", "1.5.4", "e"),
    _label("object", "X", "<b>X</b>", "object coordinates (X, Y, Z) from the control points", "1.5.1", "",
           section="1.5"),
    # item f: the normal case by the relative orientation (3.2)
    _label("uN3_left", f"u{PRIME}N3", f"<b>u</b>{PRIME}<sub>N3</sub>",
           f"G{PRIME}3 in the normal case (u{PRIME}N31 = u{PRIME}31)", "3.2.7", "f"),
    _label("mu_N_left", f"\u03bc{PRIME}N", f"\u03bc{PRIME}<sub>N</sub>",
           f"projective parameters of P{PRIME}_N from its centre", "1.3.5", "f"),
    _label("w_left", f"w{PRIME}0", f"<b>w</b>{PRIME}<sub>0</sub>",
           "homogeneous epipole of the normal case, at infinity, w′0 = M*′_N y_A", "3.2.9", "f", ("E33",),
           "3.3 cites it as (2.3.9): read (3.2.9) (E33)"),
    _label("z_N_32", "z_N", "z<sub>N</sub>", "parameter of the normal-case correlation, z_N = \u2212w01/w02",
           "3.2.9", "f"),
    _label("uN3_right", f"u{DPRIME}N3", f"<b>u</b>{DPRIME}<sub>N3</sub>",
           f"G{DPRIME}3 in the normal case", "3.2.8", "f", ("E29", "E41"),
           "item f prints \u201cCoordinates of G′3 from (3.3.8)\u201d: these are G″3 from (3.2.8) (E41, E29)"),
    _label("mu_N_right", f"\u03bc{DPRIME}N", f"\u03bc{DPRIME}<sub>N</sub>",
           f"projective parameters of P{DPRIME}_N from its centre (equal to \u03bc{PRIME}N: the normal case)",
           "1.3.5", "f", ("E41",), "item f names this bundle P′_N: read P″_N (E41)"),
    # item g
    _label("T_left", f"T{PRIME}", f"<b>T</b>{PRIME}", f"projective normal-case transformation of P{PRIME}, "
           f"\u03c4 u_N = T{PRIME} u{PRIME}", "3.1.2", "g"),
    _label("T_right", f"T{DPRIME}", f"<b>T</b>{DPRIME}", f"projective normal-case transformation of P{DPRIME}",
           "3.1.2", "g"),
    _label("tau_left", f"\u03c4{PRIME}", f"\u03c4{PRIME}", f"(\u03c4{PRIME}1, \u03c4{PRIME}2) of T{PRIME}",
           "3.1.2", "g"),
    _label("tau_right", f"\u03c4{DPRIME}", f"\u03c4{DPRIME}", f"(\u03c4{DPRIME}1, \u03c4{DPRIME}2) of T{DPRIME}",
           "3.1.2", "g"),
    _label("u_N", "u_N", "<b>u</b><sub>N</sub>", "normal-case affine image coordinates, \u03c4 u_N = T u",
           "3.1.1", "g"),
    _label("Z_N", "Z_N", "<b>Z</b><sub>N</sub>", "correlation matrix of the normal case", "3.2.1", "g"),
    # item h
    _label("model_normal_case", "\u0233", "<b>\u0233</b>", "relative model from the normal-case images",
           "2.3.4", "h", ("E21",), "equal to the direct model of item e; " + _E21),
    # item i: the direct normal case (3.3)
    _label("z_N", "z_N", "z<sub>N</sub>", "parameter of the normal-case correlation Z_N, from Z", "3.3.5", "i",
           ("E45",), "the per-point column z_N of the table scatters by the paper's arithmetic only: it is "
           "exactly one value (E45)"),
    _label("tau_33", "\u03c4", "\u03c4", "\u03c4′1 = 1, \u03c4′2, \u03c4″1, \u03c4″2 of T′, T″ from Z",
           "3.3.6", "i", ("E31", "E42"),
           "(3.3.7) is printed inverted (E31); the printed \u03c4′2, \u03c4″1, \u03c4″2 (and T′(2,2), T″(1,1), "
           "T″(2,2)) contradict the first rows of T′, T″: 1.07959116, 0.97340074, 1.07973035 (E42)"),
    _label("T_33", "T", "<b>T</b>", "the projective matrices of the direct normal case", "3.3.3", "i", ("E42",),
           "T′(2,2), T″(1,1), T″(2,2) are printed with wrong last digits (E42)"),
    _label("normal_case_bundles", f"\u03bc_N, y{PRIME}0, y{DPRIME}0",
           f"\u03bc<sub>N</sub>, <b>y</b>{PRIME}<sub>0</sub>, <b>y</b>{DPRIME}<sub>0</sub>",
           "centres and projective parameters of the normal-case bundles", "3.3.8", "i", ("E33", "E43"),
           "(3.3.8)/(3.3.9); y″03 and \u03bc″N3 differ in the last printed digit (E43)"),
    _label("A_left", f"A{PRIME}", f"<b>A</b>{PRIME}", "affine transformation to rectangular image coordinates, left",
           "3.4.1", "i", ("E34", "E35"),
           "the paper's frame direction is not the vanishing line's (E35): a″21 = −0.333615 as used"),
    _label("A_right", f"A{DPRIME}", f"<b>A</b>{DPRIME}", "affine transformation to rectangular image coordinates, "
           "right", "3.4.1", "i", ("E34", "E35"),
           "the paper's frame direction is not the vanishing line's (E35): a″21 = −0.333615 as used"),
    _label("display", "X, d", "<b>X</b>, d",
           "display coordinates X = 100 + 256 x of the 512 \u00d7 512 field and horizontal parallaxes d",
           "", "i", ("E44", "E46"),
           "point 1's parallax is printed 45.7 (read \u221245.7) and the shift 45.4 (read 45.70) (E44); rows "
           "labelled 0, \u042d., 9, 2 are points 2, 3, 6, 7 (E46)", "3.4"),
    _label("normal_plane_projectivity", "H", "<b>H</b>", "the one plane projectivity T_3.3 = H T_3.2 of both images",
           "", "i", ("E32",), "3.3's last paragraph claims the second solution is the first divided by \u03c710: "
           "only H relates them (E32)", "3.3"),
]

#: Every quantity by its key.
LABELS: dict[str, Label] = {row.key: row for row in _ROWS}


def label(key: str) -> Label:
    """The :class:`Label` of ``key``; ``KeyError`` names the unknown key."""
    try:
        return LABELS[key]
    except KeyError:
        raise KeyError(f"no label for {key!r}; known: {', '.join(LABELS)}") from None


def labels_of_item(item: str) -> list[Label]:
    """The labels printed in section-4 item ``item`` (``"a"``..``"i"``), in the table's order."""
    return [row for row in _ROWS if row.item == item]


__all__ = ["ITEMS", "LABELS", "ASCII_SPELLING", "Label", "label", "labels_of_item", "PRIME", "DPRIME"]
