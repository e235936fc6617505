"""A process that saves one project file in a loop, for the fault tests of ``tests/test_faults_save.py``.

Run as ``python tests/save_worker.py MODE PATH [ARGS]``; every line it prints is one JSON object, flushed at once,
so that whoever kills it knows what it had done. It uses only the Qt-free file layer (``load_project`` /
``save_project``), as the window does.

Modes
-----
loop PATH
    Load PATH, then forever: ``generation += 1``, add the point ``g<generation>``, save; print
    ``{"saved": generation}`` after each save returned. ``os.fsync`` and ``os.replace`` are slowed by a few
    milliseconds in this process only, so that a kill lands inside the write and the commit often enough.
race PATH TAG COUNT GO
    Wait for the file GO to exist, load PATH, then COUNT times: add the point ``<TAG><i>`` and save. When the
    save is refused because another process changed the file, print ``{"conflict": code}``, reload, add this
    process's points the file lacks, and save again. Print ``{"saved": [ids]}`` after each save returned and
    ``{"done": ...}`` at the end.
hold PATH SECONDS
    Start a save of PATH whose temp file stays open (fsync sleeps SECONDS), print ``{"writing": true}`` when the
    temp file is being written. The test kills it or lets it finish.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from apdesk.io.errors import FormatError
from apdesk.io.project_file import load_project, save_project
from apdesk.project.model import Point


def say(**fields) -> None:
    print(json.dumps(fields), flush=True)


def slow_os(fsync_s: float, replace_s: float) -> None:
    """Widen the write and the commit of this process's saves (``os`` is shared by the file layer)."""
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        time.sleep(fsync_s)
        real_fsync(fd)

    def replace(src, dst):
        time.sleep(replace_s)
        real_replace(src, dst)
        time.sleep(replace_s)

    os.fsync, os.replace = fsync, replace


def loop(path: Path) -> None:
    slow_os(0.015, 0.005)
    project = load_project(path)
    generation = int(project.settings.get("generation", 0))
    say(ready=generation)
    while True:
        generation += 1
        project.add_point(Point(f"g{generation}", None, (float(generation), 1.0), (float(generation), 2.0)))
        project.set_setting("generation", generation)
        save_project(project, path)
        say(saved=generation)


def race(path: Path, tag: str, count: int, go: Path) -> None:
    while not go.exists():
        time.sleep(0.001)
    project = load_project(path)
    mine: list[Point] = []
    conflicts = 0
    for i in range(count):
        point = Point(f"{tag}{i}", None, (float(i), 1.0), (float(i), 2.0))
        mine.append(point)
        project.add_point(point)
        while True:
            try:
                save_project(project, path)
                break
            except FormatError as exc:
                if exc.code not in ("file_changed", "file_locked"):
                    raise
                conflicts += 1
                say(conflict=exc.code, message=exc.message)
                project = load_project(path)  # what a user does: reopen, redo the lost edits, save again
                for own in mine:
                    if own.id not in project:
                        project.add_point(own)
        say(saved=[p.id for p in mine])
    say(done=len(mine), conflicts=conflicts)


def hold(path: Path, seconds: float) -> None:
    project = load_project(path)
    real_fsync = os.fsync

    def fsync(fd):
        say(writing=True)
        time.sleep(seconds)
        real_fsync(fd)

    os.fsync = fsync
    save_project(project, path)
    say(saved=True)


if __name__ == "__main__":
    mode, target = sys.argv[1], Path(sys.argv[2])
    if mode == "loop":
        loop(target)
    elif mode == "race":
        race(target, sys.argv[3], int(sys.argv[4]), Path(sys.argv[5]))
    elif mode == "hold":
        hold(target, float(sys.argv[3]))
    else:
        raise SystemExit(f"unknown mode {mode!r}")
