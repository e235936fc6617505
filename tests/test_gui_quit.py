"""Quitting the window while photographs load: no traceback on stderr (a real process)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytestmark = pytest.mark.gui

SCRIPT = textwrap.dedent("""
    import sys
    from PySide6.QtCore import QTimer
    from apdesk.qt.app import make_application
    from apdesk.qt.main_window import MainWindow

    app = make_application()
    window = MainWindow(persistent=False)
    window.show()
    for side in ("left", "right"):
        window.panes[side].load_file(sys.argv[1])
    QTimer.singleShot(int(sys.argv[2]), window.close)  # what Ctrl+Q does
    QTimer.singleShot(int(sys.argv[2]) + 5, app.quit)
    app.exec()
    print("quit while loading:", any(p.loading for p in window.panes.values()) or "done", flush=True)
""")


@pytest.mark.parametrize("delay_ms", [30, 150])
def test_closing_while_a_large_image_loads_prints_no_traceback(tmp_path, delay_ms):
    import cv2

    big = tmp_path / "scan.png"  # ~0.3 s to decode and reduce: the loaders are still running at the close
    cv2.imwrite(str(big), np.random.default_rng(0).integers(0, 255, (4000, 6000), dtype=np.uint8))
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    run = subprocess.run([sys.executable, "-c", SCRIPT, str(big), str(delay_ms)], capture_output=True, text=True,
                         timeout=120, env=env)
    assert run.returncode == 0, run.stderr
    assert "quit while loading" in run.stdout
    assert "Traceback" not in run.stderr and "RuntimeError" not in run.stderr, run.stderr
