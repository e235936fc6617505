"""Fault benchmark: many kill -9 of ``apdesk export`` at seeded moments, with larger images than the test suite.

The long variant of ``tests/test_faults_export.py`` (same trial code): an export into one folder, killed again
and again — at every step of the commit (the test-only hook ``APDESK_TEST_COMMIT_DELAY`` makes each step wait),
at seeded steps while the products are written and at seeded moments in time — then recovered, alternately by
``apdesk.export.writer.recover_output_directory`` and by the next export into the folder. Each trial records
what the folder showed right after the kill and after the recovery (the old set, the new set, a mix, neither) and
the hidden files left behind. Nothing is asserted: the counts are printed (and with ``--json`` one object), so
that the same script also measures a version before a fix.

Usage::

    python bench/bench_export_faults.py [--rounds 4] [--size 1280x960] [--delay 0.05] [--seed 1]
                                        [--times 10] [--extra-steps 5] [--next-export-every 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from test_faults_export import make_pair, references, run_kill_trials, summarise  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=4, help="passes over every commit step (default 4)")
    parser.add_argument("--size", default="1280x960", help="image size WxH (default 1280x960)")
    parser.add_argument("--delay", type=float, default=0.05, help="pause at each step, seconds (default 0.05)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--times", type=int, default=10, help="kills at seeded moments in time per round")
    parser.add_argument("--extra-steps", type=int, default=5, help="kills at seeded writing steps per round")
    parser.add_argument("--next-export-every", type=int, default=2,
                        help="every N-th trial is recovered by the next export (the others by the function)")
    parser.add_argument("--dir", help="work directory, kept (default: a temporary one, removed after)")
    parser.add_argument("--json", action="store_true", help="also print the counts as one JSON object")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    if args.dir is None:
        with tempfile.TemporaryDirectory(prefix="apdesk_faults_") as work:
            return _run(args, Path(work), width, height)
    return _run(args, Path(args.dir), width, height)


def _run(args: argparse.Namespace, work: Path, width: int, height: int) -> int:
    pair = make_pair(work / "pair", (width, height))
    refs = references(pair, work)
    started = time.monotonic()

    def progress(trial):
        mark = "BROKEN" if trial.problems else "ok"
        print(f"{trial.moment:>12}  {trial.landed_in:<30} {trial.after_kill:<8} -> {trial.after_recovery:<11} {mark}",
              flush=True)

    trials = run_kill_trials(pair, work / "out", refs, args.seed, args.extra_steps, args.times, rounds=args.rounds,
                             delay=args.delay, next_export_every=args.next_export_every, on_trial=progress)
    seconds = time.monotonic() - started
    print(summarise(trials).split("\n  ")[0])
    print(f"{seconds:.1f} s for {len(trials)} trials ({width} x {height} px, {args.delay} s per step)")
    if args.json:
        print(json.dumps({
            "trials": len(trials), "seconds": round(seconds, 1), "size": [width, height],
            "after_kill": Counter(t.after_kill for t in trials),
            "after_recovery": Counter(t.after_recovery for t in trials),
            "broken": sum(bool(t.problems) for t in trials),
            "with_leftovers": sum(bool(t.leftovers) for t in trials),
            "largest_leftover_bytes": max([t.leftover_bytes for t in trials] + [0]),
        }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
