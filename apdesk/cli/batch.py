"""``apdesk batch``: the stereo products of many pairs, each pair one task on Dask distributed.

Usage::

    apdesk batch (BLOCK | LIST.txt) --out DIR [--products normal,anaglyph,side-by-side,dense]
                 [--workers N | --scheduler ADDRESS] [--json]

A thin caller of :func:`apdesk.batch.engine.run_batch` (Tools ▸ Batch products… is the other): products of pair
``<name>`` go to ``DIR/<name>/``, each exactly what ``apdesk export PROJECT`` writes; a terminal progress bar on
stderr. Exit 0 when every pair is done (or was already done), 2 when a pair failed (each is reported with its
error code) or the batch cannot start, 3 when a pair hit a bug, 130 on Ctrl+C or SIGTERM (no partial pair left).
"""

from __future__ import annotations

import argparse
import atexit
import gc
import sys
from pathlib import Path
from typing import Any

from apdesk.cli._common import EXIT_OK, fail, print_json, run_interruptible
from apdesk.errors import EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR, EXIT_INTERRUPTED, error_line

DESCRIPTION = """\
Make the normal-case stereo products of many pairs: a LIST.txt naming one pair project (.apdesk.json) per line,
relative to the list (or a block project). Each pair is one task on Dask distributed: a local cluster of worker
processes (--workers, default: the number of cores) or an existing cluster (--scheduler ADDRESS of its scheduler;
the photographs must be readable, and DIR writable, at the same paths by every worker, and the workers must run
this version of apdesk). The products of pair <name> (the project file name without .apdesk.json) go to
DIR/<name>/, byte for byte what 'apdesk export PROJECT' writes (with dense: and what 'apdesk dense PROJECT'
writes); each pair's output is all-or-nothing. A failed
pair is reported with its error code and the others finish. DIR/batch_manifest.json records a content hash of each
pair's inputs and settings: a re-run skips the pairs already done and redoes the changed ones. Ctrl+C cancels
cleanly and leaves no partial pair."""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("batch", help="the stereo products of many pairs (Dask, one task per pair)",
                                   description=DESCRIPTION)
    parser.add_argument("input", metavar="BLOCK|LIST.txt",
                        help="a block project, or a text file naming one pair project per line")
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder (one sub-folder per pair)")
    parser.add_argument("--products", default="normal,anaglyph", metavar="LIST",
                        help="comma-separated: normal (the two normal-case images), anaglyph, side-by-side, dense "
                             "(default normal,anaglyph: what apdesk export writes; each writes its own files with "
                             "normal_case.json; dense: the files of apdesk dense)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the local cluster (default: the number of cores)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="use an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (the images must be readable "
                            "at the same paths by the workers)")
    parser.add_argument("--json", action="store_true", help="print one JSON object (also for errors)")
    parser.set_defaults(run=run)


class _TerminalProgress:
    """The progress bar on stderr: redrawn in place on a terminal, one line per finished pair otherwise."""

    def __init__(self, stream: Any = None):
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.drawn = False

    def __call__(self, progress: Any) -> None:
        from apdesk.batch.progress import progress_bar_text, progress_counts_text

        if self.tty:
            self.stream.write("\r\x1b[2K" + progress_bar_text(progress))
            self.drawn = True
        elif progress.last:
            self.stream.write(f"batch: {progress.last} ({progress_counts_text(progress)})\n")
        self.stream.flush()

    def finish(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()


def run(args: argparse.Namespace) -> int:
    """Run the batch; Ctrl+C cancels the tasks (reported by :func:`_run`); SIGTERM stops the workers and removes
    the unfinished pairs' files while it unwinds (reported by :func:`run_interruptible`). Exit 130 either way."""
    return run_interruptible(_run, args, "batch")


def _run(args: argparse.Namespace) -> int:
    from apdesk.batch.worker_host import import_task_code, prefer_single_threaded_blas, start_local_workers

    # at exit nothing needs collecting: without this the interpreter's last collection walks every object of Dask
    # (a fifth of a second after the last pair)
    atexit.unregister(gc.freeze)  # once, however often this runs in one process
    atexit.register(gc.freeze)
    prefer_single_threaded_blas()  # this process stays single-threaded: the engine forks the workers' host from it
    # or, where it cannot fork this process, a new host first: its imports run on another core meanwhile
    host = start_local_workers(args.workers) if args.scheduler is None and (args.workers or 1) >= 1 else None
    # Dask and the export code, imported once (a forked host inherits them), without the garbage collector's passes
    # over the many objects an import makes (a tenth of the import's time)
    collecting = gc.isenabled()
    try:
        gc.disable()
        try:
            import_task_code()
        finally:
            if collecting:
                gc.enable()
        return _run_with(args, host)
    finally:
        if host is not None:
            host.close()  # nothing more when the batch closed it


def _run_with(args: argparse.Namespace, host: Any) -> int:
    from apdesk.batch.engine import BatchSettings, run_batch
    from apdesk.batch.jobs import parse_products, read_batch_input
    from apdesk.demo.resources import installed_resources
    from apdesk.errors import ApdeskError

    try:
        if not args.out.strip():
            raise ApdeskError("bad_arguments", "--out is empty; name the output directory")
        if args.workers is not None and args.workers < 1:
            raise ApdeskError("bad_arguments", "--workers must be at least 1")
        settings = BatchSettings(products=parse_products(args.products), workers=args.workers,
                                 scheduler=args.scheduler, protected_dirs=installed_resources())
        jobs = read_batch_input(Path(args.input))
        progress = _TerminalProgress()
        try:
            report = run_batch(jobs, Path(args.out), settings, on_progress=progress, local_workers=host)
        finally:
            progress.finish()
    except ApdeskError as exc:
        return fail(exc.code, exc.message, args.json)
    summary = {"total": len(report.outcomes), "done": report.count("done"), "skipped": report.count("skipped"),
               "failed": report.count("failed"), "cancelled": report.count("cancelled"),
               "seconds": report.seconds, "pairs_per_minute": report.progress().pairs_per_minute}
    failed = [o for o in report.outcomes if o.status == "failed"]
    if report.cancelled:
        code, exit_code = ("interrupted" if report.interrupted else "cancelled"), EXIT_INTERRUPTED
        message = (f"batch {code}: {summary['done'] + summary['skipped']} of {summary['total']} pairs done, "
                   f"no partial pair left in {report.out_dir}")
    elif failed:
        internal = any(o.code == "internal_error" for o in failed)
        code, exit_code = ("internal_error" if internal else "pairs_failed"), (
            EXIT_INTERNAL_ERROR if internal else EXIT_BAD_INPUT)
        message = f"{len(failed)} of {summary['total']} pairs failed: " + "; ".join(
            f"{o.name}: {o.code}" for o in failed)
    else:
        code, exit_code, message = None, EXIT_OK, ""
    if args.json:
        doc: dict[str, Any] = {"ok": code is None, "out": str(report.out_dir), "products": list(report.products),
                               "workers": report.workers, "scheduler": report.scheduler, "summary": summary,
                               "pairs": [o.as_dict() for o in report.outcomes]}
        if code is not None:
            doc["error"] = {"code": code, "message": message}
        print_json(doc)
        return exit_code
    for o in report.outcomes:
        if o.status == "failed":
            sys.stderr.write(error_line(f"{o.name}: {o.code}: {o.message}") + "\n")
    lines = [f"{o.name}: {o.status}" + (f" ({o.code})" if o.code else "") for o in report.outcomes]
    lines.append(f"{summary['done']} done, {summary['skipped']} skipped, {summary['failed']} failed of "
                 f"{summary['total']} pairs in {report.seconds:.1f} s ({summary['pairs_per_minute']:.1f} pairs/min) "
                 f"into {report.out_dir}")
    sys.stdout.write("\n".join(lines) + "\n")
    if code is not None:
        sys.stderr.write(error_line(message) + "\n")
    return exit_code
