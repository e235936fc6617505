"""Project.next_id keeps its numbering up to date through every kind of edit (it is cached, not recounted)."""

from __future__ import annotations

import re

import numpy as np

from apdesk.project.model import Point, Project


def _next_id_by_definition(ids: list[str]) -> str:
    """The rule of :meth:`Project.next_id`, recounted from scratch: the last id ending in digits sets the
    prefix; one more than the largest number with that prefix, skipping ids that exist."""
    numbered = [re.match(r"^(.*?)(\d+)$", pid) for pid in ids]
    numbered = [m for m in numbered if m]
    prefix = numbered[-1].group(1) if numbered else ""
    candidate = max((int(m.group(2)) for m in numbered if m.group(1) == prefix), default=0) + 1
    while f"{prefix}{candidate}" in ids:
        candidate += 1
    return f"{prefix}{candidate}"


def test_next_id_follows_appends_inserts_removals_renames_and_imports():
    rng = np.random.default_rng(3)
    project = Project()
    project.replace_points([Point(str(k)) for k in range(1, 30)])
    for step in range(400):
        ids = [p.id for p in project.points]
        action = rng.choice(["append", "append", "click", "insert", "remove", "rename", "import"])
        if action == "click":  # what a measuring click does: the proposed id
            project.add_point(Point(project.next_id()))
        elif action == "append":
            prefix = rng.choice(["", "M", "a", "b-"])
            pid = f"{prefix}{int(rng.integers(0, 400))}" if rng.random() < 0.9 else f"x{step}y"
            if pid not in project:
                project.add_point(Point(pid))
        elif action == "insert" and ids:
            pid = f"M{int(rng.integers(0, 900))}"
            if pid not in project:
                project.add_point(Point(pid), index=int(rng.integers(0, len(ids))))
        elif action == "remove" and ids:
            project.remove_point(ids[int(rng.integers(0, len(ids)))])
        elif action == "rename" and ids:
            new = f"R{int(rng.integers(0, 900))}"
            if new not in project:
                project.rename_point(ids[int(rng.integers(0, len(ids)))], new)
        elif action == "import" and rng.random() < 0.2:
            project.replace_points([Point(pid) for pid in ids[::-1]])
        assert project.next_id() == _next_id_by_definition([p.id for p in project.points]), (step, action)
