"""Benchmark of measuring in the main window with many points: a click that completes a pair.

Figures printed:

* click latency — from the mouse press of the *second* click of a pair (the click in the
  right pane that completes a pair begun in the left pane) to the moment the new point is
  in the project, the re-solve has arrived and both panes have repainted (p50 / max over
  ``--clicks`` pairs), for projects of 24, 1,000 and 5,000 points;
* hover — after the clicks, mouse moves over the left pane to the repainted epipolar line in
  the right pane (the hover benchmark's timer), with that many markers in the panes;
* opening — ``MainWindow.open_project`` of a saved project with ``--open`` points (default
  20,000): until both panes show its points, and until it is solved and checked for mis-clicks
  (issue 9's target: < 5 s).

Real events all the way: ``QMouseEvent`` press/release sent to the panes' viewports, the
window's own signal path, the real solve (in the GUI thread or the worker, as the window
decides), ``viewport().repaint()``.

Run::

    QT_QPA_PLATFORM=offscreen python bench/bench_gui_click.py [--sizes 24 1000 5000] [--clicks 6] [--moves 60] [--open 20000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np

from bench_gui_hover import hover_latencies, scene_points, send_click  # noqa: E402 - the hover benchmark's scene, timer, click

WIDTH, HEIGHT = 4000, 3000


def _settle(window) -> None:
    from PySide6.QtWidgets import QApplication

    QApplication.processEvents()
    while window.solving:
        QApplication.processEvents()
        time.sleep(0.0005)
    QApplication.processEvents()
    for pane in window.panes.values():
        pane.view.viewport().repaint()


def click_latencies(window, n_points: int, clicks: int, hover_moves: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Seconds from the completing click's press to the solved, repainted window, per pair; then
    milliseconds of ``hover_moves`` mouse moves (to the repainted epipolar line in the other pane)."""
    from apdesk.project.model import Project

    points = scene_points(n_points + clicks, WIDTH, HEIGHT)
    project = Project()
    project.replace_points(points[:n_points])
    window.set_project(project)
    grey = np.full((HEIGHT, WIDTH), 90, np.uint8)
    for pane in window.panes.values():
        pane.set_image_array(grey)
    window.fit_all()
    _settle(window)
    times = []
    for p in points[n_points:]:
        send_click(window.panes["left"], p.left)
        _settle(window)
        before = len(window.project)
        t0 = time.perf_counter()
        send_click(window.panes["right"], p.right)
        _settle(window)
        times.append(time.perf_counter() - t0)
        assert len(window.project) == before + 1, "the click did not complete a pair"
    hover = hover_latencies(window, hover_moves)[0] if hover_moves else np.zeros(0)
    return np.array(times), hover


def open_seconds(window, n_points: int) -> tuple[float, float, float]:
    """Seconds of ``open_project`` of an ``n_points`` project: until its points are drawn, until it is
    solved, and of reading the file alone (``load_project``, the part that is not the window's)."""
    from PySide6.QtWidgets import QApplication

    from apdesk.io.project_file import load_project, save_project
    from apdesk.project.model import Project

    project = Project()
    project.replace_points(scene_points(n_points, WIDTH, HEIGHT))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.apdesk.json"
        save_project(project, path)
        t0 = time.perf_counter()
        load_project(path)
        reading = time.perf_counter() - t0
        window.set_project(Project())
        _settle(window)
        t0 = time.perf_counter()
        ok = window.open_project(path, interactive=False)
        QApplication.processEvents()
        for pane in window.panes.values():
            pane.view.viewport().repaint()
        shown = time.perf_counter() - t0
        _settle(window)
        solved = time.perf_counter() - t0
    assert ok and len(window.project) == n_points and window.solution
    return shown, solved, reading


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[24, 1000, 5000], help="points before the click")
    parser.add_argument("--clicks", type=int, default=6, help="pairs completed per size")
    parser.add_argument("--open", type=int, default=20000, help="points of the opened project (0: skip)")
    parser.add_argument("--moves", type=int, default=60, help="mouse moves timed per size after the clicks (0: skip)")
    args = parser.parse_args()

    from PySide6.QtTest import QTest

    from apdesk.qt.app import make_application
    from apdesk.qt.main_window import MainWindow

    make_application()
    window = MainWindow(persistent=False)
    window.resize(1600, 1000)
    window.show()
    QTest.qWaitForWindowExposed(window)
    print(f"apdesk click benchmark: {WIDTH} x {HEIGHT} photographs, {os.cpu_count()} cores, "
          f"QPA {os.environ.get('QT_QPA_PLATFORM')}")
    print("click completing a pair -> point added, re-solved, both panes repainted")
    for n in args.sizes:
        t, hover = click_latencies(window, n, args.clicks, args.moves)
        print(f"  {n:>6} points   p50 {np.median(t) * 1e3:9.1f} ms   max {t.max() * 1e3:9.1f} ms   (n={len(t)})")
        if len(hover):
            print(f"  {n:>6} points   hover: p50 {np.median(hover):6.1f} ms   p95 {np.percentile(hover, 95):6.1f} ms"
                  f"   (n={len(hover)})")
    if args.open:
        shown, solved, reading = open_seconds(window, args.open)
        print(f"open a {args.open}-point project: points drawn after {shown:.2f} s, solved and checked after "
              f"{solved:.2f} s (target < 5 s); reading the file alone {reading:.2f} s")
    window.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
