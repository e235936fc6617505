"""The document model of a report: headings, paragraphs, matrices, tables and figures (Qt-free).

A :class:`Report` is a flat list of blocks in reading order; :mod:`apdesk.report.html` writes it as
one self-contained HTML page, :mod:`apdesk.report.pdf` as a PDF (Qt's own writer). Text of a block
is HTML already (symbols with ``<sub>``, from :mod:`apdesk.project.labels`); numbers are strings
formatted once, here, by :func:`number`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Decimals of the report's numbers: the paper prints up to 10 (det Z), 9 (M̄ → M), 8 (Z, T, u_N).
FULL_DECIMALS = 10


def number(value, decimals: int = FULL_DECIMALS) -> str:
    """Fixed point with ``decimals`` decimals; −0 prints as 0; a missing or infinite value as ``∞`` / ``—``."""
    if value is None:
        return "\u2014"
    v = float(value)
    if math.isnan(v):
        return "\u2014"
    if math.isinf(v):
        return "\u221e"
    text = f"{v:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


@dataclass
class Heading:
    html: str
    level: int = 2
    anchor: str = ""


@dataclass
class Paragraph:
    html: str
    kind: str = ""  # "", "note" (errata), "warn"


@dataclass
class Matrix:
    """A matrix under its symbol: ``symbol_html = [rows]`` with a caption (equation, errata)."""

    symbol_html: str
    values: np.ndarray
    caption_html: str = ""
    decimals: int = FULL_DECIMALS
    anchor: str = ""

    def cells(self) -> list[list[str]]:
        return [[number(v, self.decimals) for v in row] for row in np.atleast_2d(np.asarray(self.values, float))]


@dataclass
class Table:
    """A table: header cells (HTML) and rows of already formatted cells (text); the first column names the row."""

    header_html: list[str]
    rows: list[list[str]]
    caption_html: str = ""
    anchor: str = ""


@dataclass
class Figure:
    """An image (PNG bytes) with a caption."""

    png: bytes
    caption_html: str
    name: str
    width_px: int = 0


@dataclass
class Report:
    """A report: a title and its blocks in reading order."""

    title: str
    blocks: list = field(default_factory=list)

    def add(self, block) -> None:
        self.blocks.append(block)

    def figures(self) -> list[Figure]:
        return [b for b in self.blocks if isinstance(b, Figure)]


__all__ = ["FULL_DECIMALS", "number", "Heading", "Paragraph", "Matrix", "Table", "Figure", "Report"]
