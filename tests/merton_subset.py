"""The Merton demo pair with fewer points measured, saved next to copies of its photographs (suggestion tests)."""

from __future__ import annotations

import shutil
from pathlib import Path

from apdesk.demo.resources import merton_project_path
from apdesk.io.project_file import load_project, save_project
from apdesk.project.model import Point, Project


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


def with_g3(path: Path, point_id: str = "M304") -> Project:
    """Make the demo's ``point_id`` G3 of the project at ``path`` (the old G3 a tie point), save it, return it.

    M304's image lies on the line G0G2 in both photographs (restriction a): a poorly placed G3.
    """
    project = load_project(path)
    new = next(p for p in load_project(merton_project_path()).points if p.id == point_id)
    project.replace_points([Point(p.id, None if p.role == "G3" else p.role, p.left, p.right) for p in project.points
                            if p.id != point_id] + [Point(new.id, "G3", new.left, new.right)])
    save_project(project, path)
    return project
