"""Write a report to ``FILE.html`` or ``FILE.pdf``, all or nothing (Qt-free; the PDF writer lazily)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from apdesk.export.pipeline import is_protected
from apdesk.io.atomic import write_text_atomic
from apdesk.report.document import Report
from apdesk.report.html import report_html
from apdesk.report.stereo import ReportError

logger = logging.getLogger(__name__)

#: The file types a report is written as.
REPORT_SUFFIXES = (".html", ".htm", ".pdf")


def report_format(path: str | Path) -> str:
    """``"html"`` or ``"pdf"`` from the file name; :class:`ReportError` for anything else."""
    suffix = Path(path).suffix.lower()
    if suffix not in REPORT_SUFFIXES:
        raise ReportError("bad_arguments", f"{path}: a report is written as .html or .pdf, not {suffix or 'no suffix'!r}")
    return "pdf" if suffix == ".pdf" else "html"


def write_report(report: Report, path: str | Path) -> Path:
    """Write ``report`` to ``path`` (.html: one self-contained page; .pdf: Qt's PDF writer), atomically.

    The PDF's bytes go through :func:`apdesk.io.atomic.write_text_atomic` as Latin-1 text without newline
    translation, which writes every byte as it is.
    """
    path = Path(path)
    kind = report_format(path)
    if not path.parent.is_dir():
        raise ReportError("bad_output", f"{path}: the folder {path.parent} does not exist")
    if is_protected(path.parent):
        raise ReportError("protected_output", f"{path}: is inside apdesk's own code or bundled demo data, which are "
                          "never written into; choose another folder")
    started = time.monotonic()
    if kind == "html":
        write_text_atomic(path, report_html(report))
    else:
        from apdesk.report.pdf import report_pdf_bytes

        write_text_atomic(path, report_pdf_bytes(report).decode("latin-1"), encoding="latin-1", newline="")
    logger.info("report written: %s (%s, %d figures, %d bytes, %.1f s)", path, kind, len(report.figures()),
                path.stat().st_size, time.monotonic() - started)
    return path


__all__ = ["write_report", "report_format", "REPORT_SUFFIXES"]
