"""Benchmark of the results panel (section 4's steps a–i) against the solve it shows.

Figures printed, for projects of 50, 2,000 and 20,000 points (the Merton demo's measured points, the
rest seeded copies of them moved by a few pixels):

* solve — ``solve_project`` (the window's solve), median over repeats;
* panel — one render of the panel following the workspace (``ResultsPanel.show_workspace``: the
  steps a–i with both normal cases, the tables, the HTML), with the default matrices open and with
  every matrix and table open (tables show their first rows);
* ratio panel / solve.

The panel renders once per event-loop turn and only while it is shown, after the panes; this is the
cost of that render.

Run::

    QT_QPA_PLATFORM=offscreen python bench/bench_results_panel.py [--sizes 50 2000 20000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np


def project_of_size(n: int, seed: int = 0):
    from apdesk.demo.resources import demo_project_path
    from apdesk.io.project_file import load_project
    from apdesk.project.model import Point, Project

    base = list(load_project(demo_project_path()))
    rng = np.random.default_rng(seed)
    points = list(base[:n])
    k = 0
    while len(points) < n:
        p = base[k % len(base)]
        k += 1
        d = rng.normal(0.0, 3.0, 2)
        points.append(Point(f"X{k}", left=(p.left[0] + d[0], p.left[1] + d[1]),
                            right=(p.right[0] + 0.9 * d[0], p.right[1] + d[1])))
    project = Project()
    project.replace_points(points)
    return project


def median_ms(f, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 2000, 20000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    from PySide6.QtWidgets import QApplication

    from apdesk.project.solve import solve_project
    from apdesk.project.workspace import Workspace
    from apdesk.qt.results_panel import ResultsPanel

    app = QApplication.instance() or QApplication([])
    for n in args.sizes:
        project = project_of_size(n)
        workspace = Workspace()
        workspace.set_project(project)
        solution = solve_project(project)
        solve = median_ms(lambda: solve_project(project), args.repeats)
        workspace.set_solution(solution, solve)
        panel = ResultsPanel()
        default = median_ms(lambda: panel.show_workspace(workspace), args.repeats)
        panel.open_all()
        everything = median_ms(lambda: panel.show_workspace(workspace), args.repeats)
        print(f"{n:6d} points: solve {solve:8.1f} ms   panel {default:7.1f} ms (default), "
              f"{everything:7.1f} ms (all open)   panel / solve {default / solve:5.2f}")
        panel.deleteLater()
        app.processEvents()


if __name__ == "__main__":
    main()
