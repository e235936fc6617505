"""Benchmark: what one edit of a block costs the window (the click's turnaround), and a block's solve.

Run from the repository root (offscreen)::

    QT_QPA_PLATFORM=offscreen python bench/bench_block_edit.py [--block resources/strip/strip.apdesk.json] [--edits 20]

Opens the block in a real main window, shows its second pair, and moves ``--edits`` points of it by 0.1 px, one undo
step each; for each edit it times the edit plus the handling of the events it queued (what the operator waits for:
the shown pair's re-solve, the overview and the lines), then lets the background solves finish before the next one.
Prints the median and the largest turnaround, and the time ``apdesk solve BLOCK`` spends on loading and solving
every pair in one process (:func:`apdesk.project.block.solve_block`).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--block", type=Path, default=ROOT / "resources" / "strip" / "strip.apdesk.json")
    parser.add_argument("--edits", type=int, default=20)
    args = parser.parse_args(argv)

    from apdesk.io.project_file import load_block
    from apdesk.project.block import solve_block

    t0 = time.perf_counter()
    block = load_block(args.block)
    t1 = time.perf_counter()
    solve_block(block)
    t2 = time.perf_counter()
    print(f"load {1e3 * (t1 - t0):.1f} ms; solve {len(block.pairs)} pairs {1e3 * (t2 - t1):.1f} ms "
          f"({1e3 * (t2 - t1) / max(1, len(block.pairs)):.1f} ms a pair)")

    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    from apdesk.commands.points import MovePointCommand
    from apdesk.qt.main_window import MainWindow

    window = MainWindow(persistent=False)
    window.resize(1600, 1000)
    window.show()

    def settle() -> None:
        deadline = time.perf_counter() + 10.0
        while time.perf_counter() < deadline:
            app.processEvents()
            if not (window.images_loading() or window.solving or window.block_mode.solver.busy):
                break
            time.sleep(0.005)
        app.processEvents()

    window.open_project(args.block, interactive=False)
    settle()
    window.block_mode.show_pair(window.workspace.block.pair_keys[min(1, len(block.pairs) - 1)])
    settle()
    points = [p.id for p in window.project if p.is_paired][:args.edits]
    times = []
    for pid in points:
        x, y = window.project.point(pid).left
        start = time.perf_counter()
        window.push_edit(MovePointCommand, window.project, pid, "left", (x + 0.1, y))
        app.processEvents()
        times.append(1e3 * (time.perf_counter() - start))
        settle()
    print(f"edit turnaround over {len(times)} edits: median {statistics.median(times):.1f} ms, "
          f"max {max(times):.1f} ms")
    window.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
