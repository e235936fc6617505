"""The one Qt module outside ``apdesk/qt``: a report page laid out as PDF by Qt's own writer.

:func:`report_pdf_bytes` hands the HTML of :func:`apdesk.report.html.report_html` to a ``QTextDocument``
(the figures as named image resources, not data URIs) and prints it with ``QPdfWriter`` (A4, 300 dpi,
page numbers by Qt) — no browser. It needs a ``QGuiApplication``: one is made for the offscreen platform
when none runs (the command line; a ``QApplication``, see :func:`_application`); inside the window the window's application is used. Imported lazily,
only when a ``.pdf`` is asked for (``tests/test_layering.py``: ``REPORT_PDF``).
"""

from __future__ import annotations

import os

from PySide6.QtCore import QBuffer, QByteArray, QIODevice, QMarginsF, QSizeF, QUrl
from PySide6.QtGui import QGuiApplication, QImage, QPageLayout, QPageSize, QPdfWriter, QTextDocument

from apdesk.report.document import Report
from apdesk.report.html import report_html

#: Resolution of the PDF [dpi] and the width the page's layout assumes for the figures.
PDF_DPI = 300
#: How much wider than the paper (in points) the page is laid out: 10 pt text prints at about 6.7 pt.
LAYOUT_SCALE = 1.5


def _application() -> QGuiApplication:
    """The running Qt application, or a new one for the offscreen platform.

    A new one is a ``QApplication`` (widgets), not a bare ``QGuiApplication``: the process may show a window
    later (a test after ``apdesk report`` in the same process, a script), and Qt allows one application per
    process, which cannot be upgraded.
    """
    app = QGuiApplication.instance()
    if app is None:
        from PySide6.QtWidgets import QApplication

        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        app = QApplication([])
    return app


def report_pdf_bytes(report: Report) -> bytes:
    """The report as PDF bytes (A4 portrait, 15 mm margins)."""
    _application()
    document = QTextDocument()
    for figure in report.figures():
        image = QImage.fromData(QByteArray(figure.png), "PNG")
        document.addResource(QTextDocument.ResourceType.ImageResource, QUrl(f"figure:{figure.name}"), image)
    document.setHtml(report_html(report, image_source=lambda f: f"figure:{f.name}"))
    data = QByteArray()
    buffer = QBuffer(data)
    buffer.open(QIODevice.OpenModeFlag.WriteOnly)
    writer = QPdfWriter(buffer)
    writer.setResolution(PDF_DPI)
    writer.setTitle(report.title)
    writer.setCreator("apdesk")
    writer.setPageLayout(QPageLayout(QPageSize(QPageSize.PageSizeId.A4), QPageLayout.Orientation.Portrait,
                                     QMarginsF(15, 15, 15, 15), QPageLayout.Unit.Millimeter))
    # lay the page out LAYOUT_SCALE times wider than the paper's width in points (the print scales it back), so
    # that the tables of 10-decimal numbers fit their rows
    rect = writer.pageLayout().paintRect(QPageLayout.Unit.Point)
    document.setPageSize(QSizeF(rect.width() * LAYOUT_SCALE, rect.height() * LAYOUT_SCALE))
    document.print_(writer)
    del writer  # ends the PDF
    buffer.close()
    return bytes(data.data())


__all__ = ["report_pdf_bytes", "PDF_DPI"]
