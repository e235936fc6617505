"""The rendered strip as one block project (resources/strip/strip.apdesk.json): made from the strip's measurements,
every pair is the strip's own pair project, every pair solves."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from apdesk.cli import main
from apdesk.demo.strip_block import BLOCK_NAME, strip_block
from apdesk.io.project_file import block_json_text, load_block, load_project
from apdesk.project.block import PAIR_OK, pair_project, pair_status, solve_pair
from apdesk.project.solve import solve_project

STRIP = Path(__file__).resolve().parents[1] / "resources" / "strip"


def test_the_bundled_strip_block_is_what_its_builder_makes_of_the_strip():
    bundled = STRIP / BLOCK_NAME
    assert block_json_text(strip_block(STRIP), bundled) == bundled.read_text(encoding="utf-8")
    block = load_block(bundled)
    assert len(block.images) >= 6 and json.loads(bundled.read_text())["version"] == 2
    assert all(image.path.is_file() for image in block.images)
    assert any(len(p.xy) >= 3 for p in block), "points measured in three photographs"


def test_every_pair_of_the_strip_block_is_the_strips_pair_project_and_solves_alike():
    block = load_block(STRIP / BLOCK_NAME)
    names = (STRIP / "LIST.txt").read_text().split()
    assert len(names) == len(block.pairs)
    for name, key in zip(names, block.pair_keys):
        own = load_project(STRIP / name)
        ours = pair_project(block, key)
        assert ours.images == own.images and ours.settings == own.settings
        paired = {p.id: p for p in ours if p.is_paired}
        assert paired == {p.id: p for p in own}  # ids, roles, both positions: point for point
        assert all(not p.is_paired for p in ours if p.id not in paired)
        solution, alone = solve_pair(block, key), solve_project(own)
        assert solution and alone and solution.points_used == alone.points_used
        F, G = solution.F / np.linalg.norm(solution.F), alone.F / np.linalg.norm(alone.F)
        np.testing.assert_allclose(F * np.sign(F[2, 2]), G * np.sign(G[2, 2]), rtol=0, atol=1e-9)
        assert pair_status(block, key, solution).state == PAIR_OK


def test_apdesk_solve_of_the_strip_block_solves_every_pair(capsys):
    rc = main(["solve", str(STRIP / BLOCK_NAME), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0 and data["ok"] is True
    assert [p["status"]["state"] for p in data["pairs"]] == [PAIR_OK] * len(data["pairs"])
    assert all(p["status"]["rms_px"] < 1.0 for p in data["pairs"])  # the strip's noise is 0.25 px
