"""Benchmark of the measuring window on a pair of two different 20000 x 20000 scans: 24 points against 5,000.

Everything goes the real way: a project file naming the two scans is opened with ``MainWindow.open_project``
(the images through the pane's loader thread and display pyramid), mouse events are sent to the panes'
viewports (``QApplication.sendEvent``), the event loop runs between them, the pane's own refresh timer
fetches new display patches (nothing private is called), and every move is timed (a move that never shows
its line counts with the timeout as its time). Each figure is printed for 24 points and for ``--points``
points, measured in the same run and the same window, interleaved (``--rounds`` rounds of 24 points, then the
large case, each opened anew), with their ratio and the issue's target:

* open — ``open_project`` until both scans are shown, the points drawn and the project solved (< 5 s);
* hover, fitted and at 1:1 — from a mouse move over the left pane to the end of the paint of the right
  pane that shows the new epipolar line (p95 < 16 ms); moves 16 ms apart (a 60 Hz mouse, slower than
  pyqtgraph's 100 Hz rate limit, so none is dropped by it);
* drag at 1:1 — a steady pan (press, a move every 16 ms, release) of the right pane: each move to the end
  of the repaint, and in a second drag with a grab of the viewport every few moves, the widest band of
  background (no image) at the leading edge (the target: none);
* click completing a pair — from the press of the second click (right pane) to the end of the first paint
  of both panes after the re-solve of the new point set arrived (< 100 ms); below it, how long of that the
  solve itself took in the worker (``Workspace.solve_ms``: on a loaded machine most of a click);
* sort — one click on a header of the points table to the end of the table's repaint (< 200 ms).

The scans are written once as tiled, uncompressed TIFFs (``--scans DIR``, default the temp folder) and kept
for the next run; the two have different textures (1000 px cells of seeded brightness under seeded noise).

Run::

    QT_QPA_PLATFORM=offscreen python bench/bench_gui_hover.py [--size 20000] [--points 5000] [--moves 200]
        [--rounds 2] [--only open hover drag click sort]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np

#: Seconds between two mouse moves (a 60 Hz mouse).
MOVE_INTERVAL = 0.016
#: A move (or click) whose repaint has not come after this long is counted with this time.
TIMEOUT = 5.0
#: Seeds of the left and the right scan (two different textures).
SCAN_SEEDS = (1, 2)
#: Background colour of an empty pane (what a blank band shows).
BACKGROUND = (38, 40, 44)


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def make_scan(size: int, seed: int = 1) -> np.ndarray:
    """A ``size x size`` uint8 texture: 1000 px cells of seeded brightness (70..200) under ±40 noise.

    Built in row blocks (no big temporaries); different seeds give different textures. No pixel of it
    is near the pane's background colour over a whole column, so a blank band is told from image.
    """
    rng = np.random.default_rng(seed)
    cell = 1000
    n = -(-size // cell)
    means = rng.integers(70, 200, (n, n)).astype(np.int16)
    img = np.empty((size, size), np.uint8)
    for r in range(0, size, 500):
        rows = min(500, size - r)
        block = rng.integers(-40, 41, (rows, size), dtype=np.int16)
        block += np.repeat(means[np.arange(r, r + rows) // cell], cell, axis=1)[:, :size]
        np.clip(block, 0, 255, out=block)
        img[r:r + rows] = block
    return img


def ensure_scans(directory: Path, size: int) -> tuple[Path, Path]:
    """The left and right scan of ``size``² as tiled TIFFs in ``directory``, written when not there yet."""
    import tifffile

    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in SCAN_SEEDS:
        path = directory / f"apdesk-bench-scan-{size}-{seed}.tif"
        if not path.exists():
            part = path.with_suffix(".part")
            tifffile.imwrite(part, make_scan(size, seed), tile=(512, 512))
            part.replace(path)
        paths.append(path)
    return paths[0], paths[1]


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


class PaintProbe:
    """Event filter noting each Paint event of a widget together with ``probe()`` at that moment.

    ``seen(value)`` is True once a paint *began* while ``probe()`` returned something other than ``value``
    (the paint then shows the new state: it is over when the event processing that ran it returns).
    """

    def __init__(self, widget, probe):
        from PySide6.QtCore import QEvent, QObject

        outer = self

        class Filter(QObject):
            def eventFilter(self, obj, ev):  # noqa: N802 - Qt override
                if ev.type() == QEvent.Type.Paint:
                    outer.painted.append(probe())
                return False

        self.painted: list = []
        self.widget = widget
        self._filter = Filter()
        widget.installEventFilter(self._filter)

    def reset(self) -> None:
        self.painted = []

    def seen_other_than(self, value) -> bool:
        return any(v is not value and v != value for v in self.painted)

    def remove(self) -> None:
        self.widget.removeEventFilter(self._filter)


#: The spinning loops wake at least this often (ms) to look at their condition (a deadline, say).
WAKE_MS = 1


def _wait_for_events(condition, deadline: float) -> bool:
    """Run the event loop, asleep between events as ``QApplication.exec`` is, until ``condition()`` or
    ``deadline`` (``time.perf_counter()``); a timer wakes it every :data:`WAKE_MS`. True when the condition held.
    """
    from PySide6.QtCore import QEventLoop, QTimer
    from PySide6.QtWidgets import QApplication

    wake = QTimer()
    wake.start(WAKE_MS)
    try:
        while not condition():
            if time.perf_counter() >= deadline:
                return False
            QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
        return True
    finally:
        wake.stop()


def spin_until(condition, timeout: float = TIMEOUT) -> tuple[float, bool]:
    """Run the event loop until ``condition()``; (seconds, met).

    The loop sleeps until the next event (or the :data:`WAKE_MS` timer), as the window's own event loop
    does: a loop that polled (processEvents, then a 0.1 ms sleep) woke ten thousand times a second and
    took the CPU and the GIL from the worker thread that solves, more so on a loaded machine.
    """
    t0 = time.perf_counter()
    met = _wait_for_events(condition, t0 + timeout)
    return time.perf_counter() - t0, met


def spin_for(seconds: float) -> None:
    """Run the event loop (timers fire) for ``seconds``."""
    _wait_for_events(lambda: False, time.perf_counter() + seconds)


def send_mouse(kind: str, widget, pos, button=None, buttons=None, modifiers=None) -> None:
    from PySide6.QtCore import QPointF, Qt
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    types = {"move": QMouseEvent.Type.MouseMove, "press": QMouseEvent.Type.MouseButtonPress,
             "release": QMouseEvent.Type.MouseButtonRelease}
    pos = QPointF(pos)
    ev = QMouseEvent(types[kind], pos, QPointF(widget.mapToGlobal(pos.toPoint())),
                     button if button is not None else Qt.MouseButton.NoButton,
                     buttons if buttons is not None else Qt.MouseButton.NoButton,
                     modifiers if modifiers is not None else Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(widget, ev)


def _visible_image_box(pane) -> tuple[float, float, float, float]:
    """The part of the photograph in view (pixel box), shrunk by 5 % each side."""
    (x0, x1), (y0, y1) = pane.viewbox.viewRange()
    ix0, iy0, ix1, iy1 = pane.image_rect()
    x0, x1, y0, y1 = max(x0, ix0), min(x1, ix1), max(y0, iy0), min(y1, iy1)
    dx, dy = 0.05 * (x1 - x0), 0.05 * (y1 - y0)
    return x0 + dx, y0 + dy, x1 - dx, y1 - dy


def hover_latencies(window, moves: int, seed: int = 3) -> tuple[np.ndarray, int]:
    """Milliseconds from each mouse move over the left pane to the end of the right pane's paint that shows
    the move's epipolar line; every move counted (one that never shows it counts :data:`TIMEOUT`).

    Returns the times and how many moves timed out.
    """
    from PySide6.QtWidgets import QApplication

    left, right = window.panes["left"], window.panes["right"]
    vp = left.view.viewport()
    probe = PaintProbe(right.view.viewport(), lambda: right.hover_line.line)
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = _visible_image_box(left)
    times, timeouts = [], 0
    last = time.perf_counter()
    for _ in range(moves):
        pos = left.pixel_to_widget(rng.uniform(x0, x1), rng.uniform(y0, y1)).toPoint()
        spin_until(lambda: time.perf_counter() - last >= MOVE_INTERVAL)
        QApplication.processEvents()
        before = right.hover_line.line
        probe.reset()
        last = t0 = time.perf_counter()
        send_mouse("move", vp, pos)
        _, ok = spin_until(lambda: probe.seen_other_than(before))
        times.append((time.perf_counter() - t0) * 1e3)
        timeouts += not ok
    probe.remove()
    return np.array(times), timeouts


def blank_band_px(widget) -> tuple[int, int]:
    """Widest band of background at the (left, right) edge of a grab of ``widget`` (columns all background)."""
    image = widget.grab().toImage().convertToFormat(widget.grab().toImage().Format.Format_RGB888)
    w, h = image.width(), image.height()
    buf = np.frombuffer(image.constBits(), np.uint8, count=image.bytesPerLine() * h)
    rgb = buf.reshape(h, image.bytesPerLine())[:, :3 * w].reshape(h, w, 3).astype(int)
    background = (np.abs(rgb - np.array(BACKGROUND)).max(axis=-1) <= 3)[::3]
    blank_column = background.all(axis=0)
    left = int(np.argmin(blank_column)) if not blank_column.all() else w
    right = int(np.argmin(blank_column[::-1])) if not blank_column.all() else w
    return left, right


def drag(pane, moves: int, step_px: int, grab_every: int = 0) -> tuple[np.ndarray, int, int]:
    """A steady left-button drag over ``pane`` (content moves left: the leading edge is the right one).

    Returns the milliseconds of each move to the end of the viewport's repaint, the widest blank band at
    the leading edge in grabs taken every ``grab_every`` moves (0: none) and the patches fetched meanwhile.
    """
    from PySide6.QtCore import QPoint, Qt

    vp = pane.view.viewport()
    w, h = vp.width(), vp.height()

    def free_spot() -> QPoint:  # press where no marker is (a press on one would drag the point, not the view)
        for dy in range(0, h // 2, 7):
            candidate = QPoint(int(0.8 * w), h // 2 + dy)
            if pane.markers.hit_test(pane.view.mapToScene(candidate)) is None:
                return candidate
        raise RuntimeError("no free spot to press")

    start = free_spot()
    probe = PaintProbe(vp, lambda: pane.viewbox.viewRange()[0][0])
    patches = [0]
    before_patch = pane.displayed_patch
    left_button = Qt.MouseButton.LeftButton
    send_mouse("press", vp, start, left_button, left_button)
    spin_for(MOVE_INTERVAL)
    markers_before = pane.markers.markers()
    times, widest, pos = [], 0, QPoint(start)
    last = time.perf_counter()
    for k in range(moves):
        if pos.x() - step_px < 0.1 * w:  # keep the cursor in the pane: release, press again at the right
            send_mouse("release", vp, pos, left_button, Qt.MouseButton.NoButton)
            spin_for(MOVE_INTERVAL)  # (as a hand does; the view is painted, so markers are where they show)
            pos = free_spot()
            send_mouse("press", vp, pos, left_button, left_button)
            spin_for(MOVE_INTERVAL)
        pos = QPoint(pos.x() - step_px, pos.y())
        spin_until(lambda: time.perf_counter() - last >= MOVE_INTERVAL)
        before = pane.viewbox.viewRange()[0][0]
        probe.reset()
        last = t0 = time.perf_counter()
        send_mouse("move", vp, pos, Qt.MouseButton.NoButton, left_button)
        spin_until(lambda: probe.seen_other_than(before))
        times.append((time.perf_counter() - t0) * 1e3)
        if pane.displayed_patch is not before_patch:
            patches[0] += 1
            before_patch = pane.displayed_patch
        if grab_every and k % grab_every == grab_every - 1:
            widest = max(widest, blank_band_px(vp)[1])
    send_mouse("release", vp, pos, left_button, Qt.MouseButton.NoButton)
    spin_for(0.1)
    probe.remove()
    changed = set(markers_before) ^ set(pane.markers.markers())
    assert not changed, f"the drag changed markers instead of the view: {sorted(changed, key=str)[:4]}"
    return np.array(times), widest, patches[0]


def send_click(pane, xy) -> None:
    """Ctrl+click (measure here even on a marker) at pixel ``xy`` of ``pane``."""
    from PySide6.QtCore import Qt

    vp = pane.view.viewport()
    pos = pane.pixel_to_widget(*xy).toPoint()
    ctrl, left = Qt.KeyboardModifier.ControlModifier, Qt.MouseButton.LeftButton
    send_mouse("press", vp, pos, left, left, ctrl)
    send_mouse("release", vp, pos, left, Qt.MouseButton.NoButton, ctrl)


def click_latencies(window, new_points, solves: list | None = None) -> tuple[np.ndarray, int]:
    """Milliseconds from the press of each pair's second click to the end of the first paint of both panes
    after the re-solve of the grown project arrived; and how many timed out.

    ``solves``, when given, receives each click's solve time as the window took it (``Workspace.solve_ms``:
    the solve alone, in the worker; on a loaded machine most of a click's time).
    """
    left, right = window.panes["left"], window.panes["right"]
    probes = [PaintProbe(p.view.viewport(), lambda: window.workspace.solution) for p in (left, right)]
    times, timeouts = [], 0
    for p in new_points:
        send_click(left, p.left)
        spin_until(lambda: window.pending is not None and not window.solving)
        spin_for(0.05)
        n, old = len(window.project), window.workspace.solution
        for probe in probes:
            probe.reset()
        t0 = time.perf_counter()
        send_click(right, p.right)
        _, ok = spin_until(lambda: len(window.project) == n + 1 and not window.solving
                           and window.workspace.solution is not old
                           and all(any(v is window.workspace.solution for v in pr.painted) for pr in probes))
        times.append((time.perf_counter() - t0) * 1e3)
        if solves is not None:
            solves.append(window.workspace.solve_ms)
        timeouts += not ok
        spin_for(0.05)
    for probe in probes:
        probe.remove()
    return np.array(times), timeouts


def sort_latencies(window, columns=("res_left", "id", "left_x")) -> np.ndarray:
    """Milliseconds from a click on a header of the points table to the end of the table's repaint."""
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    from apdesk.qt.points_table import COL

    table = window.table
    header = table.horizontalHeader()
    times = []
    for name in columns:
        col = COL[name]
        table.scrollTo(table.model().index(0, col))
        spin_for(0.05)
        x = header.sectionViewportPosition(col) + header.sectionSize(col) // 2
        probe = PaintProbe(table.viewport(), lambda: header.sortIndicatorSection())
        t0 = time.perf_counter()
        QTest.mouseClick(header.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                         QPoint(x, header.height() // 2))
        spin_until(lambda: any(v == col for v in probe.painted))
        times.append((time.perf_counter() - t0) * 1e3)
        probe.remove()
    return np.array(times)


def write_project(path: Path, n: int, scans: tuple[Path, Path], size: int) -> None:
    from apdesk.io.project_file import save_project
    from apdesk.project.model import Project

    project = Project()
    project.images = {"left": scans[0].resolve(), "right": scans[1].resolve()}
    project.replace_points(scene_points(n, size, size))
    save_project(project, path)


def open_seconds(window, path: Path) -> float:
    """``open_project`` until both scans are shown, the points drawn and the project solved."""
    from PySide6.QtWidgets import QApplication

    from apdesk.project.model import Project

    window.set_project(Project())
    spin_for(0.2)
    t0 = time.perf_counter()
    assert window.open_project(path, interactive=False)
    spin_until(lambda: not window.images_loading() and not window.solving
               and all(p.pyramid is not None for p in window.panes.values()), timeout=120)
    QApplication.processEvents()
    for pane in window.panes.values():
        pane.view.viewport().repaint()
    return time.perf_counter() - t0


#: The cases of :func:`main`, each selectable with ``--only``.
CASES = ("open", "hover", "drag", "click", "sort")


def _stats(t: np.ndarray) -> str:
    return f"p50 {np.percentile(t, 50):7.1f}  p95 {np.percentile(t, 95):7.1f}  max {t.max():7.1f} ms (n={len(t)})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=20000, help="edge of the square scans [px]")
    parser.add_argument("--points", type=int, default=5000, help="points of the large case (against 24)")
    parser.add_argument("--moves", type=int, default=200, help="mouse moves timed per hover case")
    parser.add_argument("--drag-moves", type=int, default=120, help="moves of each drag")
    parser.add_argument("--drag-step", type=int, default=12, help="device px per drag move (every 16 ms)")
    parser.add_argument("--clicks", type=int, default=6, help="pairs completed per case")
    parser.add_argument("--rounds", type=int, default=2,
                        help="rounds of 24 then the large case (each opens both; the moves, drags and clicks "
                             "are shared out over the rounds)")
    parser.add_argument("--scans", type=Path, default=Path(tempfile.gettempdir()), help="folder of the scans")
    parser.add_argument("--only", nargs="+", choices=CASES, default=list(CASES),
                        help="the cases to measure (default: all)")
    args = parser.parse_args()
    only = set(args.only)

    from PySide6.QtTest import QTest

    from apdesk.qt.app import make_application
    from apdesk.qt.main_window import MainWindow

    make_application()
    size = args.size
    t0 = time.perf_counter()
    scans = ensure_scans(args.scans, size)
    print(f"apdesk GUI benchmark: two different {size} x {size} uint8 scans (tiled TIFF, ready after "
          f"{time.perf_counter() - t0:.1f} s), {os.cpu_count()} cores, QPA {os.environ.get('QT_QPA_PLATFORM')}")
    cases = (24, args.points)
    window = MainWindow(persistent=False)
    window.resize(1600, 1000)
    window.show()
    QTest.qWaitForWindowExposed(window)
    results: dict[int, dict[str, tuple[list, str, int | None]]] = {n: {} for n in cases}

    def add(n: int, name: str, values, target: str, timeouts: int | None = None) -> None:
        """Collect a case's figures over the rounds (and its timed-out moves or clicks, when it counts them)."""
        before, _, timed_out = results[n].get(name, ([], "", None))
        if timeouts is not None:
            timed_out = (timed_out or 0) + timeouts
        results[n][name] = (before + list(np.atleast_1d(values)), target, timed_out)

    rounds = max(args.rounds, 1)
    per_round = lambda total: max(-(-total // rounds), 1)  # noqa: E731 - ceil(total / rounds), at least 1
    with tempfile.TemporaryDirectory() as tmp:
        paths = {n: Path(tmp) / f"pair-{n}.apdesk.json" for n in cases}
        for n in cases:
            write_project(paths[n], n, scans, size)
        rss0 = rss_bytes()
        open_seconds(window, paths[cases[0]])  # warm-up (file cache), not counted
        print(f"memory: RSS growth with the pair open {(rss_bytes() - rss0) / 2**20:.0f} MiB "
              f"= {(rss_bytes() - rss0) / (2 * size * size):.2f} x the raw size of the two scans")
        # the cases interleaved: each round opens 24, measures it, opens the large one, measures it (the
        # machine's load, shared with others, then weighs on both alike)
        for k in range(rounds):
            for n in cases:
                seconds = open_seconds(window, paths[n])
                if "open" in only:
                    add(n, "open", seconds * 1e3, "< 5000 ms")
                if "hover" in only:
                    t, timeouts = hover_latencies(window, per_round(args.moves), seed=3 + 10 * k)
                    add(n, "hover, fitted", t, "p95 < 16 ms", timeouts)
                if "hover" in only or "drag" in only:
                    window.one_to_one_all()
                    spin_for(0.3)  # the panes' refresh timer fetches the 1:1 patch
                if "hover" in only:
                    t, timeouts = hover_latencies(window, per_round(args.moves), seed=4 + 10 * k)
                    add(n, "hover, 1:1", t, "p95 < 16 ms", timeouts)
                if "drag" in only:
                    right = window.panes["right"]
                    t, _, patches = drag(right, per_round(args.drag_moves), args.drag_step)
                    add(n, "drag move, 1:1", t, f"patches fetched: {patches} (last drag)")
                    _, widest, _ = drag(right, per_round(args.drag_moves // 2), args.drag_step, grab_every=3)
                    add(n, "drag blank band", float(widest), "px at the leading edge; target 0")
                window.fit_all()
                spin_for(0.3)
                if "click" in only:
                    clicks = per_round(args.clicks)
                    new = scene_points(n + clicks * (k + 1), size, size)[n + clicks * k:]
                    solves: list[float] = []
                    t, timeouts = click_latencies(window, new, solves)
                    add(n, "click -> solved repaint", t, "< 100 ms", timeouts)
                    add(n, "  of it: the solve", solves, "in the worker (Workspace.solve_ms)")
                if "sort" in only:
                    add(n, "header click -> sorted", sort_latencies(window), "< 200 ms")
                print(f"  round {k + 1}/{rounds}: {n} points done")
    print(f"{'':26} {'24 points':>44} | {f'{args.points} points':>44} | ratio p50 / p95 | target")
    for name in results[cases[0]]:
        a, target, timed_out = results[cases[0]][name]
        b, _, timed_out_b = results[cases[1]][name]
        a, b = np.array(a), np.array(b)
        if timed_out is not None:
            target += f" ({timed_out} / {timed_out_b} timed out)"
        if name == "drag blank band":
            print(f"  {name:24} {a.max():40.0f} px | {b.max():40.0f} px | {'':15} | {target}")
            continue
        ratio = f"{np.median(b) / max(np.median(a), 1e-9):6.2f} / {np.percentile(b, 95) / max(np.percentile(a, 95), 1e-9):6.2f}"
        print(f"  {name:24} {_stats(a)} | {_stats(b)} | {ratio} | {target}")
    window.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
