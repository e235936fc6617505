"""``apdesk rectify``: rectify a photograph of a plane into object coordinates (paper 1.6).

CSV: ``id,x,y,X,Y`` (header optional, see apdesk.io.control_csv) — x, y in pixels (x right,
y down, integers at pixel centres), X, Y on the plane (X east, Y north); at least 4 points,
no three on a line. Exactly 4 points give the projectivity of (1.6.5) exactly; more are
adjusted by normalised least squares.
The output image (format by extension: .png, .tif, .jpg) is north up at the ground sample
distance GSD and comes with a world file (.pgw / .tfw / .jgw: A, D, B, E, C, F with C, F the
centre of the upper-left pixel). Both are written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from apdesk.cli._common import CliError, fail, print_json
from apdesk.errors import ApdeskError
from apdesk.io.control_csv import PLANE_COLUMNS, read_control_csv


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "rectify",
        help="rectify a photograph of a plane (image + world file)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--image", required=True, metavar="IMG", help="the photograph")
    parser.add_argument("--points", required=True, metavar="CSV", help="control points: id,x,y,X,Y")
    parser.add_argument("--gsd", required=True, type=float, metavar="G", help="output pixel size [object units]")
    parser.add_argument("--out", required=True, metavar="FILE", help="rectified image (.png, .tif, .jpg)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def run(args) -> int:
    from apdesk.export.pipeline import CONTROL_CSV, refuse_writing_over_inputs
    from apdesk.export.rectify import rectify_plane, world_file_path, write_rectification
    from apdesk.io.images import load_image

    try:
        refuse_writing_over_inputs([Path(args.out), world_file_path(args.out)],
                                   [("the photograph", Path(args.image)), (CONTROL_CSV, Path(args.points))],
                                   "would_overwrite_input", "choose another --out")
        table = read_control_csv(args.points, PLANE_COLUMNS)
        ids = table.ids
        image = load_image(args.image)
        rect = rectify_plane(image, table.column("x", "y"), table.column("X", "Y"), args.gsd)
        if not rect:
            raise CliError(rect.error_code, rect.error_message)
        try:
            image_path, world_path = write_rectification(Path(args.out), rect)
        except ValueError as exc:
            raise CliError("bad_output", str(exc)) from None
        except OSError as exc:
            raise CliError("write_failed", f"{args.out}: cannot be written ({exc.strerror or exc})") from None
    except ApdeskError as exc:
        return fail(exc.code, exc.message, args.json)
    h, w = rect.image.shape[:2]
    out = {
        "ok": True,
        "image": str(image_path),
        "world_file": str(world_path),
        "size": [w, h],
        "gsd": rect.gsd,
        "upper_left_centre": list(rect.upper_left),
        "method": "four_points (1.6.5)" if len(ids) == 4 else "least_squares",
        "M_star": rect.M_star.tolist(),
        "rms_object": rect.rms_object,
        "rms_pixels": rect.rms_pixels,
        "residuals": [
            {"id": i, "object": list(ro), "pixels": list(rp)}
            for i, ro, rp in zip(ids, rect.residuals_object, rect.residuals_pixels)
        ],
        "vanishing_line_pixels": list(rect.vanishing_line),
        "vanishing_line_in_view": rect.vanishing_segment is not None,
    }
    if args.json:
        print_json(out)
    else:
        print(f"wrote {image_path} ({w} x {h} px, gsd {rect.gsd:g}) and {world_path}")
        print(f"rms residual: {rect.rms_object:.4g} object units, {rect.rms_pixels:.3g} px")
        for item in out["residuals"]:
            print(f"  {item['id']:>8}  dX={item['object'][0]: .4g} dY={item['object'][1]: .4g}  "
                  f"dx={item['pixels'][0]: .3g} dy={item['pixels'][1]: .3g} px")
    return 0
