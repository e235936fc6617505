"""The report of a project: its stereo pair (section 4, items a–i) and its single photograph, as it has them."""

from __future__ import annotations

import html as _html
import logging

from apdesk.report.document import Paragraph, Report
from apdesk.report.single import add_single_photo, single_photo_state
from apdesk.report.stereo import ReportError, stereo_report

logger = logging.getLogger(__name__)


def project_report(project, method: str = "both", estimator: str | None = None, figures: bool = True,
                   source: str = "") -> Report:
    """The stereo report (:func:`~apdesk.report.stereo.stereo_report`) and, when the project has a
    ``single_photo`` section, the single-photograph part (:func:`~apdesk.report.single.add_single_photo`).

    A project whose pair does not solve but that has a single photograph is reported as a single photograph
    (the stereo part says why it is missing); with neither, :class:`ReportError`.
    """
    state = single_photo_state(project)
    logger.debug("building the report of %s (method %s, figures %s)", source or "a project", method, figures)
    try:
        report = stereo_report(project, method=method, estimator=estimator, figures=figures, source=source)
    except ReportError as exc:
        if state is None or exc.code == "bad_arguments":
            logger.info("no report: %s: %s", exc.code, exc.message)
            raise
        logger.info("report without its stereo part: %s: %s", exc.code, exc.message)
        title = str(project.settings.get("title") or source or "apdesk project")
        report = Report(f"apdesk report: {title}")
        report.add(Paragraph(f"Project <code>{_html.escape(source)}</code>. Stereo pair: not reported \u2014 "
                             f"{_html.escape(exc.message)}", "warn"))
    if state is not None:
        add_single_photo(report, project, state, figures=figures)
    return report


__all__ = ["project_report"]
