"""Benchmark of the measuring window with a 20000 x 20000 8-bit scan.

Figures printed:

* hover latency — from a mouse-move event sent to the left pane's viewport to the
  end of the repaint that shows the new epipolar line in the right pane (p50 / p95 /
  max over N moves), with the big scan in both panes, and the same with a
  1024 x 768 photograph as the baseline (ratio big / small);
* memory — RSS growth from loading the scan through the real loader
  (``apdesk.io.load_image`` + display pyramid, in the worker thread) and showing it,
  relative to the raw size (target ≤ 1.5);
* solve latency with 200 points — ``solve_project`` vs OpenCV's
  ``findFundamentalMat(FM_8POINT)`` on the same points (ratio).

Run::

    QT_QPA_PLATFORM=offscreen /work/venv/bin/python bench/bench_gui_hover.py [--size 20000] [--moves 300]

The move events are spaced 12 ms apart: pyqtgraph drops mouse moves that come
faster than its 100 Hz rate limit, and a display refreshes at 60 Hz anyway.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def make_scan(size: int) -> np.ndarray:
    """A size x size uint8 texture, built row block by row block (no big temporaries)."""
    rng = np.random.default_rng(1)
    tile = rng.integers(30, 220, (256, 256), dtype=np.uint8)
    img = np.empty((size, size), np.uint8)
    reps = -(-size // 256)
    row_block = np.tile(tile, (1, reps))[:, :size]
    for r in range(0, size, 256):
        img[r:r + 256] = row_block[:min(256, size - r)]
    return img


def scene_points(n: int, width: int, height: int):
    """``n`` exactly projected points of a seeded scene, scaled to a ``width x height`` image."""
    from apdesk.project.model import BASIC_ROLES, Point

    rng = np.random.default_rng(11)
    f = 1.1 * width
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1]])

    def look(C):
        fwd = (np.array([0, 0, 10.0]) - C)
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0, -1.0, 0])
        right /= np.linalg.norm(right)
        return K @ np.vstack([right, np.cross(fwd, right), fwd])

    cams = [(look(C), C) for C in (np.array([-1.2, 0.1, 0.0]), np.array([1.3, -0.2, 0.4]))]
    X = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(8, 12, n)])
    X[:4] = [[-2.5, -1.5, 9.0], [2.5, -1.2, 10.5], [-2.0, 1.6, 11.0], [1.8, 1.4, 8.2]]
    points = []
    for i, Xi in enumerate(X):
        xy = []
        for P, C in cams:
            v = P @ (Xi - C)
            xy.append((float(v[0] / v[2]), float(v[1] / v[2])))
        points.append(Point(str(i + 1), role=BASIC_ROLES[i] if i < 4 else None, left=xy[0], right=xy[1]))
    return points


class _PaintWatch:
    """Event filter that notes when a widget got a Paint event."""

    def __init__(self, widget):
        from PySide6.QtCore import QEvent, QObject

        class Filter(QObject):
            def eventFilter(inner, obj, ev):  # noqa: N805 - Qt override
                if ev.type() == QEvent.Type.Paint:
                    self.painted = True
                return False

        self.painted = False
        self._filter = Filter()
        widget.installEventFilter(self._filter)


def hover_latencies(window, moves: int, seed: int = 3) -> np.ndarray:
    """Milliseconds from each mouse-move event to the end of the repaint of the other pane."""
    from PySide6.QtCore import QPointF, Qt
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    left, right = window.panes["left"], window.panes["right"]
    vp = left.view.viewport()
    watch = _PaintWatch(right.view.viewport())
    rng = np.random.default_rng(seed)
    w, h = vp.width(), vp.height()
    times = []
    misses = 0
    for _ in range(moves):
        pos = QPointF(rng.uniform(0.1 * w, 0.9 * w), rng.uniform(0.1 * h, 0.9 * h))
        time.sleep(0.012)  # respect pyqtgraph's 100 Hz mouse rate limit
        QApplication.processEvents()
        watch.painted = False
        before = right.hover_line.line
        ev = QMouseEvent(QMouseEvent.Type.MouseMove, pos, QPointF(vp.mapToGlobal(pos.toPoint())),
                         Qt.MouseButton.NoButton, Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier)
        t0 = time.perf_counter()
        QApplication.sendEvent(vp, ev)
        deadline = t0 + 1.0
        while not (watch.painted and right.hover_line.line != before) and time.perf_counter() < deadline:
            QApplication.processEvents()
        if watch.painted and right.hover_line.line != before:
            times.append((time.perf_counter() - t0) * 1e3)
        else:
            misses += 1  # the move was dropped by the rate limit or gave the same line
    if misses:
        print(f"  ({misses} of {moves} moves produced no new line and are not timed)")
    return np.array(times)


def _grey_std(widget) -> float:
    """Standard deviation of the grey values of a rendered widget (central 60 %)."""
    image = widget.grab().toImage()
    w, h = image.width(), image.height()
    vals = [image.pixelColor(x, y).red() for x in range(int(0.2 * w), int(0.8 * w), 7)
            for y in range(int(0.2 * h), int(0.8 * h), 7)]
    return float(np.std(vals))


def naive_baseline(base: np.ndarray, size_px: tuple[int, int], repaints: int = 60) -> tuple[np.ndarray, float]:
    """A plain pyqtgraph view of the full array (uint8, fixed levels): repaint times and overview noise."""
    import pyqtgraph as pg
    from PySide6.QtCore import QRectF
    from PySide6.QtTest import QTest

    view = pg.GraphicsView()
    vb = pg.ViewBox(invertY=True, lockAspect=True)
    view.setCentralItem(vb)
    view.resize(*size_px)
    view.show()
    QTest.qWaitForWindowExposed(view)
    item = pg.ImageItem(base, axisOrder="row-major", autoLevels=False, levels=(0, 255))
    vb.addItem(item)
    line = pg.PlotCurveItem()
    vb.addItem(line)
    vb.setRange(QRectF(0, 0, base.shape[1], base.shape[0]), padding=0)
    view.viewport().repaint()
    times = []
    for k in range(repaints):
        line.setData(x=np.array([0.0, base.shape[1]]), y=np.array([k * 97.0, base.shape[0] - k * 97.0]))
        t0 = time.perf_counter()
        view.viewport().repaint()
        times.append((time.perf_counter() - t0) * 1e3)
    noise = _grey_std(view.viewport())
    view.close()
    return np.array(times), noise


def _report(name: str, t: np.ndarray) -> tuple[float, float]:
    p50, p95 = np.percentile(t, [50, 95])
    print(f"  {name:<34} p50 {p50:6.2f} ms   p95 {p95:6.2f} ms   max {t.max():6.2f} ms   (n={len(t)})")
    return float(p50), float(p95)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=20000, help="edge of the square scan [px]")
    parser.add_argument("--moves", type=int, default=300, help="mouse moves timed per case")
    args = parser.parse_args()

    import cv2
    import tifffile
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QApplication

    from apdesk.project.model import Project
    from apdesk.project.solve import solve_project
    from apdesk.qt.app import make_application
    from apdesk.qt.main_window import MainWindow

    make_application()
    size = args.size
    print(f"apdesk GUI benchmark: {size} x {size} uint8 scan, {os.cpu_count()} cores, QPA "
          f"{os.environ.get('QT_QPA_PLATFORM')}")

    with tempfile.TemporaryDirectory() as tmp:
        scan_path = Path(tmp) / "scan.tif"
        scan = make_scan(size)
        tifffile.imwrite(scan_path, scan)
        raw = scan.nbytes
        del scan

        window = MainWindow(persistent=False)
        window.resize(1600, 1000)
        window.show()
        QTest.qWaitForWindowExposed(window)
        project = Project()
        project.replace_points(scene_points(24, size, size))
        window.set_project(project)

        # ---- memory: load through the real loader (worker thread) -----------------------
        rss0 = rss_bytes()
        t0 = time.perf_counter()
        window.panes["right"].load_file(scan_path)
        while window.panes["right"].loading:
            QApplication.processEvents()
            time.sleep(0.01)
        load_s = time.perf_counter() - t0
        pyramid = window.panes["right"].pyramid
        window.panes["left"].set_pyramid(pyramid, scan_path)  # same scan, shared levels
        window.fit_all()
        while window.solving:
            QApplication.processEvents()
        QTest.qWait(100)
        rss1 = rss_bytes()
        print("memory")
        print(f"  raw scan {raw / 2**20:.0f} MiB; RSS growth after loading + showing it {(rss1 - rss0) / 2**20:.0f} MiB"
              f" = {(rss1 - rss0) / raw:.2f} x raw (target <= 1.5); pyramid {pyramid.nbytes / raw:.3f} x raw;"
              f" load + pyramid {load_s:.1f} s (worker thread)")

        # ---- hover: big scan vs a 1024 x 768 photograph ----------------------------------
        print("hover: mouse move in the left pane -> repainted epipolar line in the right pane")
        big = hover_latencies(window, args.moves)
        _, p95_big = _report(f"{size} x {size} scan, fitted", big)
        for pane in window.panes.values():
            pane.one_to_one()
            pane._refresh_patch()
        zoomed = hover_latencies(window, args.moves // 2, seed=4)
        _report(f"{size} x {size} scan, 1:1", zoomed)
        small_img = make_scan(1024)[:768]
        small_project = Project()
        small_project.replace_points(scene_points(24, 1024, 768))
        window.set_project(small_project)
        for pane in window.panes.values():
            pane.set_image_array(small_img)
        window.fit_all()
        while window.solving:
            QApplication.processEvents()
        small = hover_latencies(window, args.moves // 2, seed=5)
        _, p95_small = _report("1024 x 768 photograph (baseline)", small)
        print(f"  ratio p95 scan / photograph: {p95_big / p95_small:.2f}; target p95 < 16 ms: "
              f"{'met' if p95_big < 16.0 else 'NOT met'}")

        # ---- patch refresh on pan/zoom (not per hover) ------------------------------------
        window.panes["right"].set_pyramid(pyramid, scan_path)
        pane = window.panes["right"]
        QTest.qWait(50)
        ours_noise = _grey_std(pane.view.viewport())
        vp_size = (pane.view.width(), pane.view.height())
        pane.fit()
        pane._refresh_patch()
        ours = []
        for k in range(60):
            pane.set_hover_line((0.6, 0.8, -(0.6 * size / 2 + 0.8 * k * 97.0)))
            t0 = time.perf_counter()
            pane.view.viewport().repaint()
            ours.append((time.perf_counter() - t0) * 1e3)
        naive, naive_noise = naive_baseline(pyramid.base, vp_size)
        print("repaint only (line changed, viewport.repaint()), fitted, same viewport size")
        _report("apdesk pane (pyramid patch)", np.array(ours))
        _report("plain ImageItem, full array", naive)
        print(f"  overview grey std (texture averaged over ~{size // vp_size[0]} px): pyramid {ours_noise:.1f},"
              f" plain ImageItem {naive_noise:.1f} (nearest-neighbour aliasing); raw texture std "
              f"{float(np.std(pyramid.base[:512, :512])):.1f}")
        ts = []
        rng = np.random.default_rng(9)
        for _ in range(20):
            cx, cy = rng.uniform(0, size, 2)
            pane.centre_on(cx, cy)
            t0 = time.perf_counter()
            pane._refresh_patch()
            pane.view.viewport().repaint()
            ts.append((time.perf_counter() - t0) * 1e3)
        print(f"  pan to a new place (new patch + repaint): median {np.median(ts):.1f} ms, max {max(ts):.1f} ms")

    # ---- solve latency, 200 points -----------------------------------------------------
    points = scene_points(200, 4000, 3000)
    project = Project()
    project.replace_points(points)
    solve_project(project)
    ts = []
    for _ in range(15):
        t0 = time.perf_counter()
        solution = solve_project(project)
        ts.append((time.perf_counter() - t0) * 1e3)
    xl = np.array([p.left for p in points], np.float64)
    xr = np.array([p.right for p in points], np.float64)
    cv = []
    for _ in range(15):
        t0 = time.perf_counter()
        cv2.findFundamentalMat(xl, xr, cv2.FM_8POINT)
        cv.append((time.perf_counter() - t0) * 1e3)
    print("solve (200 points)")
    print(f"  solve_project median {np.median(ts):.2f} ms (min {min(ts):.2f}), ok={bool(solution)}; "
          f"OpenCV findFundamentalMat(8POINT) median {np.median(cv):.3f} ms; ratio {np.median(ts) / np.median(cv):.0f}x;"
          f" GUI thread if < 5 ms, else worker: {'GUI thread' if np.median(ts) < 5 else 'worker'}")
    window.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
