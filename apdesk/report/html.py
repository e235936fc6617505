"""A :class:`~apdesk.report.document.Report` as one self-contained HTML page (Qt-free).

Images are embedded as ``data:image/png;base64`` URIs, so the page opens offline with nothing beside
it. The markup keeps to what Qt's rich-text engine also renders (tables with ``border`` /
``cellpadding`` attributes, ``<sub>``, ``<pre>``), so :mod:`apdesk.report.pdf` lays out the same
page, with the images handed over as named resources instead (``image_source``).
"""

from __future__ import annotations

import base64
import html as _html
import re
from typing import Callable

from apdesk.report.document import Figure, Heading, Matrix, Paragraph, Report, Table

_NUMBER = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?|\u221e|\u2014")

STYLE = """
body { font-family: 'DejaVu Sans', Arial, sans-serif; font-size: 10pt; }
h1 { font-size: 16pt; } h2 { font-size: 13pt; margin-top: 14pt; } h3 { font-size: 11pt; }
table { border-collapse: collapse; margin-bottom: 6pt; }
td, th { padding: 2px 5px; text-align: right; font-family: 'DejaVu Sans Mono', monospace; font-size: 8pt; }
th { font-family: 'DejaVu Sans', sans-serif; background: #eeeeee; }
td.id { text-align: left; font-family: 'DejaVu Sans', sans-serif; }
td.text { text-align: left; font-family: 'DejaVu Sans', sans-serif; }
p.note { color: #7a4a00; font-size: 9pt; }
p.warn { color: #a00000; }
.caption { font-size: 9pt; color: #333333; }
"""


def data_uri(png: bytes) -> str:
    """The PNG bytes as a ``data:`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def report_html(report: Report, image_source: Callable[[Figure], str] | None = None) -> str:
    """The whole page. ``image_source(figure)`` gives an ``<img src>`` (default: the data URI)."""
    source = image_source or (lambda f: data_uri(f.png))
    parts = ["<!DOCTYPE html>", "<html><head><meta charset=\"utf-8\">",
             f"<title>{_html.escape(report.title)}</title>", f"<style>{STYLE}</style></head><body>",
             f"<h1>{_html.escape(report.title)}</h1>"]
    for block in report.blocks:
        parts.append(block_html(block, source))
    parts.append("</body></html>")
    return "\n".join(parts)


def block_html(block, source: Callable[[Figure], str]) -> str:
    if isinstance(block, Heading):
        anchor = f' id="{block.anchor}"' if block.anchor else ""
        return f"<h{block.level}{anchor}>{block.html}</h{block.level}>"
    if isinstance(block, Paragraph):
        kind = f' class="{block.kind}"' if block.kind else ""
        return f"<p{kind}>{block.html}</p>"
    if isinstance(block, Matrix):
        return _matrix_html(block)
    if isinstance(block, Table):
        return _table_html(block)
    if isinstance(block, Figure):
        width = f' width="{block.width_px}"' if block.width_px else ""
        return (f'<p><img src="{source(block)}" alt="{_html.escape(block.name)}"{width}><br>'
                f'<span class="caption">{block.caption_html}</span></p>')
    raise TypeError(f"not a report block: {block!r}")


def _matrix_html(m: Matrix) -> str:
    anchor = f' id="{m.anchor}"' if m.anchor else ""
    rows = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in m.cells())
    caption = f' <span class="caption">{m.caption_html}</span>' if m.caption_html else ""
    return (f'<p>{m.symbol_html} ={caption}</p>'
            f'<table{anchor} class="matrix" border="1" cellspacing="0" cellpadding="2">{rows}</table>')


def _cell_class(column: int, text: str) -> str:
    """Names (first column) and words left-aligned, numbers right-aligned."""
    if column == 0:
        return ' class="id"'
    return "" if _NUMBER.fullmatch(text) or not text else ' class="text"'


def _table_html(t: Table) -> str:
    anchor = f' id="{t.anchor}"' if t.anchor else ""
    head = "<tr>" + "".join(f"<th>{h}</th>" for h in t.header_html) + "</tr>"
    body = "".join("<tr>" + "".join(f"<td{_cell_class(k, c)}>{_html.escape(c)}</td>"
                                    for k, c in enumerate(row)) + "</tr>" for row in t.rows)
    caption = f'<p class="caption">{t.caption_html}</p>' if t.caption_html else ""
    return f'{caption}<table{anchor} border="1" cellspacing="0" cellpadding="2">{head}{body}</table>'


__all__ = ["report_html", "data_uri", "block_html", "STYLE"]
