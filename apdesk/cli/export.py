"""``apdesk export``: the normal-case stereo pair (epipolar images, anaglyph, side-by-side, homographies).

Usage::

    apdesk export (--points CSV --left IMG --right IMG | PROJECT) --out DIR
                  [--method 3.3|3.2] [--format png|tif] [--interpolation linear|cubic|lanczos]
                  [--side-by-side] [--homographies-only] [--frame full|overlap]
                  [--no-projective-correction] [--max-vertical-parallax PX] [--json]

Writes ``left_normal.<fmt>``, ``right_normal.<fmt>``, ``anaglyph.png`` (optionally ``side_by_side.<fmt>``) and
``normal_case.json`` into DIR, all-or-nothing (temporary names, renamed at the end), through
:mod:`apdesk.export.pipeline` as the export dialog does: an output that would write over any input (the
photographs, the point CSV, the project file), whatever its name, or into apdesk's bundled data is refused.
``--homographies-only`` writes only the JSON and reads nothing of the images but their sizes. Exit 2 with a
one-line message (or a JSON error object with ``--json``) on bad input or when the normal case fails its
verification; a refusal for large residuals names the points the mis-click check flags. ``--method`` defaults
to the project's ``normal_case_method`` setting (else 3.3), as in ``apdesk solve``. A bug inside the export
is exit 3 with one line naming the log (:func:`apdesk.cli.main`); its unfinished files are removed all the same.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from apdesk.cli._common import (EXIT_OK, CliError, add_estimator_argument, add_pair_arguments, fail_for_pair_error,
                                pair_inputs_from_args, print_json, run_interruptible, write_text)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "export", help="export the normal-case stereo pair (epipolar images, anaglyph, homographies)",
        description="Resample a solved stereo pair into the normal case of Brandstaetter (1996), section 3.")
    add_pair_arguments(parser)
    parser.add_argument("--method", choices=("3.3", "3.2"), default=None,
                        help="normal case: 3.3 direct from Z, 3.2 via the relative orientation (default: the "
                             "project's normal_case_method setting, else 3.3)")
    parser.add_argument("--format", choices=("png", "tif"), default="png", dest="fmt",
                        help="format of the normal-case images (8/16 bit and colour preserved)")
    parser.add_argument("--interpolation", choices=("linear", "cubic", "lanczos"), default="linear")
    parser.add_argument("--side-by-side", action="store_true", help="also write side_by_side.<format>")
    parser.add_argument("--homographies-only", action="store_true",
                        help="write only normal_case.json (reads just the image sizes)")
    parser.add_argument("--frame", choices=("full", "overlap"), default="full",
                        help="canvas: both whole images (default) or their common overlap")
    parser.add_argument("--no-projective-correction", action="store_true",
                        help="keep the paper's normal-case plane (no Loop-Zhang correction about the base)")
    parser.add_argument("--max-vertical-parallax", type=float, default=None, metavar="PX",
                        help="fail when the rms vertical parallax of the measured points exceeds PX (default 1)")
    parser.add_argument("--allow-suspicious-points", action="store_true",
                        help="export even when the mis-click check flags measured points")
    add_estimator_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object (also for errors)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the export; Ctrl+C or SIGTERM remove the unfinished files and report, instead of a traceback."""
    return run_interruptible(_run, args, "export")


def _run(args: argparse.Namespace) -> int:
    from apdesk.demo.resources import installed_resources
    from apdesk.export.pipeline import ExportOptions, run_export
    from apdesk.io.images import image_size, load_image

    try:
        inputs = pair_inputs_from_args(args)
        limit = args.max_vertical_parallax
        if limit is not None and not (limit > 0):
            raise CliError("bad_arguments", "--max-vertical-parallax must be a positive number of pixels")
        options = ExportOptions(method=args.method, frame=args.frame,
                                projective_correction=not args.no_projective_correction,
                                fmt=args.fmt, interpolation=args.interpolation, with_side_by_side=args.side_by_side,
                                homographies_only=args.homographies_only, protected_dirs=installed_resources(),
                                allow_suspicious_points=args.allow_suspicious_points,
                                **({} if limit is None else {"max_vertical_parallax": limit}))
        out_dir = Path(args.out)
        result = run_export(inputs, options, out_dir, image_size=image_size, load_image=load_image)
        pair, written = result.pair, result.written
    except Exception as exc:  # bad input, a cancel, memory, I/O: exit 2; a bug: re-raised (exit 3, logged)
        code = fail_for_pair_error(exc, args.json, "export")
        if code is None:
            raise
        return code
    vp = pair.vertical_parallax_px
    if args.json:
        print_json({"ok": True, "out": str(out_dir), "files": [p.name for p in written],
                    "output_size": list(pair.output_size), "method": pair.method,
                    "vertical_parallax_px": vp, "horizontal_parallax_px": pair.horizontal_parallax_px})
    else:
        lines = [f"normal case {pair.method}: {pair.output_size[0]} x {pair.output_size[1]} px, vertical parallax "
                 f"{vp['rms']:.3f} px rms / {vp['max']:.3f} px max over {len(pair.points)} points"]
        lines += [f"wrote {path}" for path in written]
        write_text("\n".join(lines) + "\n")
    return EXIT_OK

