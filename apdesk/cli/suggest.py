"""``apdesk suggest PROJECT --out CSV``: where to measure next — suggested homologous points, best first.

Finds candidate pairs with OpenCV features (SIFT, or ORB, with Lowe's ratio test), keeps those inside the
95 % epipolar band of the project's current solution (before the pair is solved with redundancy: those of a
robust USAC estimate), refines each by correlation inside the band, drops duplicates of measured points,
and ranks them by how much each strengthens the solution, with its reasons:

  g3       a better G3 (only while G3 lies nearly in the plane of G0, G1, G2: it passes that test in G3's place)
  lifts    lifts a weak configuration (points nearly in one plane, near a critical surface): off that plane
  empty    fills an empty region of the image (a cell of a 4 x 4 grid without measured points)
  narrows  narrows the epipolar band over the image by the printed share (each after those before it)

The CSV is a point CSV in rank order (``id,role,left_x,left_y,right_x,right_y``; ids S1, S2, ... not used
by the project) that File > Import points reads; ``--ranking`` writes the rank and reasons of each id as a
second CSV, ``--json`` prints them. Nothing is added to the project — review the suggestions in the window
(Tools > Suggest homologous points..., the same list) or import the ones you accept.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from apdesk.cli._common import CliError, fail, print_json
from apdesk.errors import ApdeskError


def register(subparsers) -> None:
    from apdesk.matching.suggest import DEFAULT_MAX, FEATURES

    parser = subparsers.add_parser(
        "suggest",
        help="suggest homologous points to measure next (a point CSV)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("project", metavar="PROJECT", help="the project file (.apdesk.json) with both photographs")
    parser.add_argument("--out", required=True, metavar="CSV", help="the suggestions as a point CSV")
    parser.add_argument("--max", type=int, default=DEFAULT_MAX, metavar="N",
                        help=f"at most N suggestions (default {DEFAULT_MAX})")
    parser.add_argument("--features", choices=FEATURES, default="sift", help="feature detector (default sift)")
    parser.add_argument("--ranking", metavar="CSV",
                        help="also write each suggestion's rank and reasons (id,rank,reasons,reason,narrows,lift,"
                             "g3_sigma,empty_region,plane_px,ncc,off_line_px,band_px)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def run(args) -> int:
    from apdesk.export.pipeline import ExportInputs, refuse_writing_over_inputs
    from apdesk.io.atomic import write_text_atomic
    from apdesk.io.errors import FormatError
    from apdesk.io.images import load_image
    from apdesk.io.points_csv import write_points_csv
    from apdesk.io.project_file import load_project
    from apdesk.matching.suggest import accepted_point, fresh_ids, suggest_points
    from apdesk.project.solve import solve_project

    try:
        if args.max < 1:
            raise CliError("bad_arguments", f"--max must be at least 1, got {args.max}")
        project = load_project(args.project)
        inputs = ExportInputs.from_project(project)  # both photographs, and the files not to write over
        targets = [Path(args.out)] + ([Path(args.ranking)] if args.ranking else [])
        if args.ranking and Path(args.ranking).resolve() == Path(args.out).resolve():
            raise CliError("bad_arguments", "--ranking and --out must be different files")
        refuse_writing_over_inputs(targets, inputs.guarded_files(), "would_overwrite_input",
                                   "choose another --out / --ranking")
        left, right = load_image(inputs.left_image), load_image(inputs.right_image)
        solution = solve_project(project)
        found = suggest_points(left, right, project.points, solution, max_suggestions=args.max,
                               features=args.features)
        ids = fresh_ids([p.id for p in project.points], len(found))
        try:
            write_points_csv(args.out, [accepted_point(s, i) for s, i in zip(found.items, ids)])
            if args.ranking:
                write_text_atomic(args.ranking, ranking_csv_text(found.items, ids))
        except FormatError as exc:
            raise CliError(exc.code, exc.message) from None
    except ApdeskError as exc:
        return fail(exc.code, exc.message, args.json)
    out = {"ok": True, "out": str(args.out), "ranking": None if not args.ranking else str(args.ranking),
           "solved": bool(solution),
           "sigma0_px": solution.estimate.sigma0_px if solution and solution.estimate is not None else None,
           **found.to_json()}
    for item, pid in zip(out["suggestions"], ids):
        item["id"] = pid
    if args.json:
        print_json(out)
        return 0
    how = ("inside the 95 % epipolar band of the current solution" if found.method == "band" else
           "from a robust (USAC) estimate — no band yet: measure G0..G3 and at least 4 more points")
    print(f"{len(found)} suggestion(s) {how}; {found.counts.get('matches', 0)} {found.features.upper()} matches, "
          f"{found.counts.get('duplicates', 0)} duplicates dropped, {found.seconds:.2f} s")
    if not found:
        print(found.message)
    if found.weakness:
        print(f"weak configuration: {found.weakness} — the first suggestions are chosen to lift it")
    print(f"wrote {args.out}" + (f" and {args.ranking}" if args.ranking else ""))
    if found:
        print(f"  {'rank':>4} {'id':>6} {'left x':>9} {'left y':>9} {'right x':>9} {'right y':>9} {'NCC':>5} "
              f"{'off line':>8} {'band ±':>7} {'narrows':>8}  why")
    for s, pid in zip(found.items, ids):
        band = f"{s.band_px:7.2f}" if s.band_px is not None else f"{'-':>7}"
        gain = f"{100 * s.band_reduction:7.1f}%" if s.band_reduction is not None else f"{'-':>8}"
        print(f"  {s.rank:>4} {pid:>6} {s.left[0]:9.2f} {s.left[1]:9.2f} {s.right[0]:9.2f} {s.right[1]:9.2f} "
              f"{s.score:5.2f} {s.epipolar_px:8.2f} {band} {gain}  {s.reason}")
    return 0


RANKING_COLUMNS = ("id", "rank", "reasons", "reason", "narrows", "lift", "g3_sigma", "empty_region", "plane_px",
                   "ncc", "off_line_px", "band_px")


def ranking_csv_text(items, ids) -> str:
    """The ``--ranking`` CSV: one row per suggestion in rank order (``reasons`` space-separated keys)."""
    from apdesk.io.csv_common import format_csv_number, quote_field

    rows = [",".join(RANKING_COLUMNS)]
    for s, pid in zip(items, ids):
        fields = [pid, str(s.rank), " ".join(s.reasons), s.reason, s.band_reduction, s.lift, s.g3_sigma,
                  "1" if s.empty_region else "0", s.plane_px, s.score, s.epipolar_px, s.band_px]
        rows.append(",".join(quote_field(f) if isinstance(f, str) else format_csv_number(f) for f in fields))
    return "\n".join(rows) + "\n"
