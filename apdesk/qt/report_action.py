"""File ▸ Export report…: the section-4 report of the window's project as HTML or PDF.

A thin caller of the Qt-free report (:func:`apdesk.report.stereo.stereo_report`,
:func:`apdesk.report.writing.write_report`) — the same document ``apdesk report`` writes. The report is
built on the GUI thread under a wait cursor (a solve of each normal-case method, the figures and the
layout take about a second for the paper's example).
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QFileDialog, QMessageBox, QWidget

from apdesk.errors import ApdeskError
from apdesk.report.build import project_report
from apdesk.export.pipeline import is_protected
from apdesk.qt.export_dialog import documents_dir
from apdesk.report.writing import report_format, write_report

#: The file dialog's filters; the first is the default.
REPORT_FILTERS = "PDF document (*.pdf);;HTML page, self-contained (*.html)"
TITLE = "Export report"


def write_window_report(project, path: str | Path, method: str = "both") -> Path:
    """Write the report of ``project`` to ``path`` (.pdf or .html); :class:`ApdeskError` for bad input."""
    report_format(path)
    source = str(project.path) if project.path else "unsaved project"
    return write_report(project_report(project, method=method, source=source), path)


def report_file_proposed(project) -> Path:
    """Next to the project, unless that is apdesk's bundled demo data (never written into): then Documents."""
    if project.path is not None and not is_protected(Path(project.path).parent):
        return Path(project.path).with_suffix("").with_suffix(".pdf")
    name = Path(project.path).with_suffix("").with_suffix(".pdf").name if project.path else "report.pdf"
    return documents_dir() / name


def export_report(window: QWidget) -> Path | None:
    """Ask for a file and write the report of ``window.project``; a message box says what went wrong."""
    project = getattr(window, "project", None)
    if project is None or not len(project):
        QMessageBox.information(window, TITLE, "Measure or open a project first.")
        return None
    base = report_file_proposed(project)
    name, chosen = QFileDialog.getSaveFileName(window, TITLE, str(base), REPORT_FILTERS)
    if not name:
        return None
    path = Path(name)
    if not path.suffix:
        path = path.with_suffix(".html" if "html" in chosen else ".pdf")
    QGuiApplication.setOverrideCursor(Qt.CursorShape.WaitCursor)
    try:
        written = write_window_report(project, path)
    except ApdeskError as exc:
        QGuiApplication.restoreOverrideCursor()
        QMessageBox.warning(window, TITLE, exc.message)
        return None
    QGuiApplication.restoreOverrideCursor()
    status = getattr(window, "statusBar", None)
    if callable(status):
        status().showMessage(f"Report written: {written}", 8000)
    return written


__all__ = ["export_report", "write_window_report", "REPORT_FILTERS"]
