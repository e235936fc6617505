"""``apdesk report``: the paper's section 4 (items a–i) for a project, as a document to hand in.

::

    apdesk report PROJECT --out FILE.html|FILE.pdf [--method 3.2|3.3|both] [--estimator linear|optimal]
                  [--no-figures]

The HTML is one self-contained page (figures embedded as data URIs, opens offline); the PDF is laid out
by Qt's own PDF writer (offscreen, no browser). Exit codes: 0 written; 2 bad input (the project does not
solve, a wrong suffix, a missing folder, an output that is one of the inputs); 3 an internal error.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from apdesk.cli._common import EXIT_OK, CliError, add_estimator_argument, fail
from apdesk.errors import ApdeskError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="write the section-4 report of a project (.html or .pdf)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("project", metavar="PROJECT", help="project file (.apdesk.json)")
    parser.add_argument("--out", required=True, metavar="FILE", help="the report: FILE.html or FILE.pdf")
    parser.add_argument("--method", choices=("3.3", "3.2", "both"), default="both",
                        help="normal case: 3.2 (items f-h), 3.3 (item i) or both side by side (default)")
    parser.add_argument("--no-figures", action="store_true", help="text and tables only")
    add_estimator_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from apdesk.io import FormatError
    from apdesk.io.project_file import load_project
    from apdesk.report.build import project_report
    from apdesk.report.writing import report_format, write_report

    try:
        out = Path(args.out)
        report_format(out)  # refuse a wrong suffix before any work
        try:
            project = load_project(args.project)
        except FormatError as exc:
            raise CliError(exc.code, exc.message if str(args.project) in exc.message
                           else f"{args.project}: {exc.message}") from None
        inputs = [Path(args.project), *(Path(p) for p in project.images.values() if p is not None)]
        if out.exists() and any(p.exists() and out.samefile(p) for p in inputs):
            raise CliError("output_is_input", f"{out}: is an input of the report; choose another file")
        report = project_report(project, method=args.method, estimator=args.estimator,
                               figures=not args.no_figures, source=str(args.project))
        write_report(report, out)
    except ApdeskError as exc:
        return fail(exc.code, exc.message, as_json=False)
    print(f"apdesk report: wrote {out}")
    return EXIT_OK
