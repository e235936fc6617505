"""The Merton demo pair with fewer points measured, saved next to copies of its photographs (suggestion tests)."""

from __future__ import annotations

import shutil
from pathlib import Path

from apdesk.demo.resources import merton_project_path
from apdesk.io.project_file import load_project, save_project


def merton_with_ties(directory: Path, ties: int = 8) -> Path:
    """Save the demo with G0..G3 and its first ``ties`` tie points (no check points) in ``directory``; its path."""
    project = load_project(merton_project_path())
    keep = [p for p in project.points if p.role] + [p for p in project.points if not p.role and not p.check][:ties]
    project.replace_points(keep)
    for side in ("left", "right"):
        shutil.copy(project.images[side], directory / project.images[side].name)
        project.images[side] = directory / project.images[side].name
    path = directory / f"merton_{4 + ties}.apdesk.json"
    save_project(project, path)
    return path
