"""``apdesk dense``: dense disparity, point cloud and (with control) surface model of a solved pair.

Usage::

    apdesk dense (PROJECT | --points CSV --left IMG --right IMG) --out DIR [--cell SIZE] [--max-pixels N]
                 [--method 3.3|3.2] [--allow-suspicious-points] [--estimator linear|optimal] [--json]

Writes ``disparity.tif``, ``disparity_mask.png``, ``disparity_preview.png``, ``points.ply`` and, with ≥ 5
control points (X, Y, Z), ``dsm.tif``, ``dsm.tfw``, ``dsm_hillshade.png``, then ``dense.json`` into DIR,
all-or-nothing, through :func:`apdesk.export.dense.run_dense` as Tools ▸ Dense model… does. The inputs are read
as by ``apdesk export`` (same solve, same refusals, never over an input). Exit 2 with one line (or one JSON error
object with ``--json``) on bad input; 130 when interrupted (the unfinished files are removed).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from apdesk.cli._common import (EXIT_OK, add_estimator_argument, add_pair_arguments, fail_for_pair_error,
                                pair_inputs_from_args, print_json, run_interruptible, write_text)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "dense", help="dense disparity (SGBM), point cloud (PLY) and surface model of the normal-case pair",
        description="Match the normal-case pair densely (OpenCV semi-global matching), turn every parallax into a "
                    "model point (Brandstaetter 1996, 3.4) and, with 5 or more control points, into object "
                    "coordinates (1.5) and a surface model.")
    add_pair_arguments(parser)
    parser.add_argument("--cell", type=float, default=None, metavar="SIZE",
                        help="surface-model cell size in object units (default: from the ground sampling distance)")
    parser.add_argument("--max-pixels", type=int, default=None, metavar="N",
                        help="match at a reduced scale so that the normal-case image has at most N pixels")
    parser.add_argument("--method", choices=("3.3", "3.2"), default=None,
                        help="normal case (default: the project's normal_case_method setting, else 3.3)")
    parser.add_argument("--allow-suspicious-points", action="store_true",
                        help="run even when the mis-click check flags measured points")
    add_estimator_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object (also for errors)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the dense model; Ctrl+C or SIGTERM remove the unfinished files and report, instead of a traceback."""
    return run_interruptible(_run, args, "dense model")


def _run(args: argparse.Namespace) -> int:
    from apdesk.demo.resources import installed_resources
    from apdesk.export.dense import DenseOptions, run_dense
    from apdesk.io.images import image_size, load_image

    try:
        inputs = pair_inputs_from_args(args)
        options = DenseOptions(method=args.method, cell=args.cell, max_pixels=args.max_pixels,
                               protected_dirs=installed_resources(),
                               allow_suspicious_points=args.allow_suspicious_points)
        out_dir = Path(args.out)
        result = run_dense(inputs, options, out_dir, image_size=image_size, load_image=load_image)
    except Exception as exc:  # bad input, a cancel, memory, I/O: exit 2; a bug: re-raised (exit 3, logged)
        code = fail_for_pair_error(exc, args.json, "dense model")
        if code is None:
            raise
        return code
    summary = result.summary
    if args.json:
        range_ = summary["disparity"]["min_disparity"], summary["disparity"]["num_disparities"]
        print_json({"ok": True, "out": str(out_dir), "files": [p.name for p in result.written],
                    "frame": summary["frame"], "points": summary["points"], "coverage": summary["coverage"],
                    "cell": summary["cell"], "disparity_range": [range_[0], range_[0] + range_[1] - 1]})
    else:
        cell = f", surface model cell {summary['cell']:g}" if summary["cell"] is not None else ""
        lines = [f"dense model in the {summary['frame']} frame: {summary['points']} points, "
                 f"{100 * summary['coverage']:.1f} % of the textured overlap{cell}"]
        lines += [f"wrote {path}" for path in result.written]
        write_text("\n".join(lines) + "\n")
    return EXIT_OK
