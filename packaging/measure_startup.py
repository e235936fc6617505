"""Start-up time of the frozen apdesk against ``python -m apdesk``: same commands, same run, interleaved.

    python packaging/measure_startup.py FROZEN_EXE [--python PY] [--repeat N]

FROZEN_EXE is dist/apdesk/apdesk from build_frozen.sh; PY (default: this interpreter) must have
apdesk installed.  Each command is run N times (default 5) alternating frozen / python, and the
median and min wall times are printed with the ratio frozen / python.  The first run of each
is a warm-up (page cache) and is not counted.  QT_QPA_PLATFORM defaults to offscreen.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _time_once(argv: list[str], env: dict[str, str], cwd: str) -> float:
    start = time.perf_counter()
    subprocess.run(argv, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("frozen", type=Path)
    parser.add_argument("--python", default=sys.executable)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    env = dict(os.environ)
    env.setdefault("QT_QPA_PLATFORM", "offscreen")
    env.pop("APDESK_RESOURCES", None)
    demo = args.frozen.resolve().parent / "_internal" / "resources" / "demo.apdesk.json"
    with tempfile.TemporaryDirectory(prefix="apdesk-startup-") as cwd:
        png = str(Path(cwd) / "shot.png")
        cases = {
            "--version (no Qt)": ["--version"],
            "solve demo": ["solve", str(demo)],
            "--demo --screenshot": ["--demo", "--screenshot", png],
        }
        print(f"load average before: {os.getloadavg()[0]:.2f} (2-core machine shared with others)")
        print(f"{'command':24s} {'frozen median/min [s]':>22s} {'python -m median/min [s]':>25s} {'ratio':>6s}")
        for label, tail in cases.items():
            frozen_cmd = [str(args.frozen), *tail]
            python_cmd = [args.python, "-m", "apdesk", *tail]
            _time_once(frozen_cmd, env, cwd)
            _time_once(python_cmd, env, cwd)
            frozen, python = [], []
            for _ in range(args.repeat):
                frozen.append(_time_once(frozen_cmd, env, cwd))
                python.append(_time_once(python_cmd, env, cwd))
            fm, pm = statistics.median(frozen), statistics.median(python)
            print(f"{label:24s} {fm:14.3f} / {min(frozen):.3f} {pm:17.3f} / {min(python):.3f} {fm / pm:6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
