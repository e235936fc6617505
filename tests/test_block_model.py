"""Block projects: the file (version 2, version 1 kept), pair proposal, each pair as an ordinary pair project."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from apdesk.io import FormatError
from apdesk.io.project_file import (BLOCK_FORMAT_VERSION, PAIR_FORMAT_VERSION, load_block, load_document,
                                    load_project, save_block, save_project)
from apdesk.project.block import (PAIR_FAILED, PAIR_NEEDS_POINTS, PAIR_OK, Block, BlockPairProject,
                                  PairLink, pair_project, pair_roles, pair_status, propose_pairs, solve_block,
                                  solve_pair)
from apdesk.project.model import Point, Project
from apdesk.project.solve import solve_project

from block_scene import make_block

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "fixtures" / "projects"
PAIR_FILES = [ROOT / "resources" / "merton" / "merton.apdesk.json", ROOT / "resources" / "paper" / "paper.apdesk.json",
              FIXTURES / "project_v1.apdesk.json", FIXTURES / "single_photo_section.apdesk.json"]


# ---- version 1 stays version 1 -----------------------------------------------------------------------------
@pytest.mark.parametrize("source", PAIR_FILES, ids=lambda p: p.name)
def test_a_pair_project_loaded_as_a_block_saves_as_the_same_version_1_bytes(tmp_path, source):
    copy = tmp_path / source.name
    shutil.copy(source, copy)
    save_project(load_project(copy), copy)  # the bytes apdesk writes for this project (paths relative to the copy)
    expected = copy.read_bytes()
    block = load_block(copy)
    assert block.format_version == PAIR_FORMAT_VERSION and not block.uses_block_features()
    save_block(block, copy)  # the same file: its identity was recorded on load, nobody changed it
    assert copy.read_bytes() == expected
    assert json.loads(expected)["version"] == 1
    other = tmp_path / "elsewhere" / "again.apdesk.json"
    other.parent.mkdir()
    save_block(load_block(copy), other)
    assert load_project(other).points == load_project(copy).points


def test_the_pair_of_a_version_1_block_is_the_project(tmp_path):
    project = load_project(FIXTURES / "project_v1.apdesk.json")
    block = load_block(FIXTURES / "project_v1.apdesk.json")
    again = pair_project(block, block.pair_keys[0])
    assert again.points == project.points and again.images == project.images
    assert again.settings == project.settings and again.extra_sections == project.extra_sections


def test_a_block_feature_makes_the_save_version_2(tmp_path):
    path = tmp_path / "pair.apdesk.json"
    shutil.copy(ROOT / "resources" / "paper" / "paper.apdesk.json", path)
    shutil.copy(ROOT / "resources" / "paper" / "left.png", tmp_path / "left.png")
    shutil.copy(ROOT / "resources" / "paper" / "right.png", tmp_path / "right.png")
    block = load_block(path)
    from apdesk.project.block import BlockImage
    block.add_image(BlockImage("third", tmp_path / "third.png"))
    save_block(block, path)
    data = json.loads(path.read_text())
    assert data["version"] == BLOCK_FORMAT_VERSION
    assert [i["id"] for i in data["images"]] == ["left", "right", "third"]
    assert data["images"][2]["path"] == "third.png"
    with pytest.raises(FormatError) as info:
        load_project(path)
    assert info.value.code == "block_project" and "3 images, 1 pair" in info.value.message


# ---- version 2 ----------------------------------------------------------------------------------------------
def _block_with_pairs(tmp_path: Path) -> Block:
    block = make_block(4, directory=tmp_path / "photos")
    for key in [("img1", "img2"), ("img2", "img3"), ("img3", "img4")]:
        block.add_pair(key)
    return block


def test_version_2_round_trip_keeps_everything_and_saves_the_same_bytes(tmp_path):
    block = _block_with_pairs(tmp_path)
    t5 = block.point("t5")
    block.replace_point(replace(t5, object_xyz=(1.0, 2.0, 3.5), check=True, extra={"note": "kept"}))
    block.replace_pair(replace(block.pair(("img3", "img4")), basic={"G1": "t7", "G3": None},
                               settings={"axis_point": [0.1, 0.2, 0.3]}, extra={"colour": "red"}))
    block.extra_sections["future"] = {"kept": [1]}
    block.settings["estimator"] = "linear"
    path = tmp_path / "block.apdesk.json"
    save_block(block, path)
    data = json.loads(path.read_text())
    assert data["version"] == 2 and data["images"][0] == {"id": "img1", "path": "photos/img1.png"}
    back = load_block(path)
    assert back.points == block.points and back.pairs == block.pairs
    assert back.images == block.images and back.settings == block.settings
    assert back.extra_sections == {"future": {"kept": [1]}}
    first = path.read_bytes()
    save_block(back, path)
    assert path.read_bytes() == first
    assert isinstance(load_document(path), Block) and isinstance(load_document(FIXTURES / "project_v1.apdesk.json"),
                                                                 Project)


# ---- pairs --------------------------------------------------------------------------------------------------
def test_pairs_are_proposed_from_the_image_order_and_from_shared_points(tmp_path):
    block = make_block(5, directory=tmp_path)
    keep = {"img1": {"img1", "img2", "img5"}}  # img1 shares points with img2 (neighbour) and img5 only
    for p in block.points:
        images = set(p.xy)
        if "img1" in images:
            partner = "img5" if int(p.id[1:]) % 2 else "img2"
            images = {"img1", partner} & images if p.role is None else images & keep["img1"]
        block.replace_point(replace(p, xy={i: xy for i, xy in p.xy.items() if i in images}))
    shared_15 = sum(1 for p in block if "img1" in p.xy and "img5" in p.xy)
    assert shared_15 >= 8
    proposal = propose_pairs(block)
    assert proposal[:4] == [("img1", "img2"), ("img2", "img3"), ("img3", "img4"), ("img4", "img5")]
    assert ("img1", "img5") in proposal and ("img1", "img3") not in proposal and ("img1", "img4") not in proposal
    others = proposal[4:]
    counts = [sum(1 for p in block if a in p.xy and b in p.xy) for a, b in others]
    assert counts == sorted(counts, reverse=True) and min(counts) >= 8
    assert ("img1", "img5") not in propose_pairs(block, min_shared=shared_15 + 1)


def test_each_pair_solves_as_its_own_pair_project_file(tmp_path):
    block = _block_with_pairs(tmp_path)
    solutions = solve_block(block)
    assert list(solutions) == block.pair_keys
    for key, solution in solutions.items():
        assert solution, solution.error_message
        own = tmp_path / f"{key[0]}__{key[1]}.apdesk.json"
        save_project(pair_project(block, key), own)
        alone = solve_project(load_project(own))
        np.testing.assert_array_equal(solution.F, alone.F)
        assert solution.rms_epipolar_px == alone.rms_epipolar_px
        assert solution.used_ids == alone.used_ids
        both = {p.id for p in block if key[0] in p.xy and key[1] in p.xy}
        assert set(solution.used_ids) == both
        status = pair_status(block, key, solution)
        assert status.state == PAIR_OK and status.points == len(both) and status.rms_px < 1e-5


def test_a_pair_has_its_own_basic_points_where_it_overrides_the_block(tmp_path):
    block = _block_with_pairs(tmp_path)
    key = ("img3", "img4")
    default = pair_roles(block, key)
    assert default == {"G0": "b0", "G1": "b1", "G2": "b2", "G3": "b3"}
    both = [p.id for p in block if "img3" in p.xy and "img4" in p.xy and p.role is None]
    block.replace_pair(replace(block.pair(key), basic={"G1": both[0]}))
    roles = pair_roles(block, key)
    assert roles["G1"] == both[0] and roles["G0"] == "b0"
    project = pair_project(block, key)
    assert project.point("b1").role is None and project.point(both[0]).role == "G1"
    solution = solve_pair(block, key)
    assert solution.roles[solution.ids.index(both[0])] == "G1"
    assert pair_roles(block, ("img1", "img2"))["G1"] == "b1"  # the other pairs keep the block's


def test_a_pair_short_of_points_needs_points_and_a_degenerate_one_fails(tmp_path):
    block = _block_with_pairs(tmp_path)
    for p in block.points[4:]:
        if "img1" in p.xy and "img2" in p.xy and int(p.id[1:]) > 3:
            block.set_measurement(p.id, "img2", None)
    status = pair_status(block, ("img1", "img2"), solve_pair(block, ("img1", "img2")))
    assert status.state == PAIR_NEEDS_POINTS and status.code == "too_few_points" and status.points < 8
    key = ("img2", "img3")
    b2 = block.point("b2")
    block.set_measurement("b2", "img3", block.point("b0").xy["img3"])  # G2 on top of G0 in one image
    status = pair_status(block, key, solve_pair(block, key))
    assert status.state == PAIR_FAILED and status.code and status.message
    assert b2.xy["img3"] != block.point("b2").xy["img3"]


# ---- the pair project being edited writes into the block ----------------------------------------------------
def test_edits_of_a_linked_pair_project_go_into_the_block(tmp_path):
    block = _block_with_pairs(tmp_path)
    key = ("img2", "img3")
    project = BlockPairProject(block, key)
    link = PairLink(block, project)
    only_elsewhere = next(p for p in block if "img2" not in p.xy and "img3" not in p.xy)
    new_id = project.next_id()
    assert new_id not in block and new_id != only_elsewhere.id
    project.add_point(Point(new_id, left=(100.0, 120.0), right=(90.0, 121.0)))
    assert block.point(new_id).xy == {"img2": (100.0, 120.0), "img3": (90.0, 121.0)}
    # a point measured in img1 and img2 only: measured in img3 through the pair
    third = next(p for p in block if "img2" in p.xy and "img3" not in p.xy and "img1" in p.xy)
    assert project.point(third.id).right is None
    project.move_point(third.id, "right", (33.0, 44.0))
    assert block.point(third.id).xy["img3"] == (33.0, 44.0) and block.point(third.id).xy["img1"] == third.xy["img1"]
    with pytest.raises(Exception) as info:
        project.rename_point(new_id, only_elsewhere.id)
    assert getattr(info.value, "code", "") == "duplicate_id"
    project.rename_point(new_id, "renamed")
    assert "renamed" in block and new_id not in block
    project.remove_point(third.id)  # leaves the block's measurements in img1
    assert block.point(third.id).xy == {"img1": third.xy["img1"]}
    project.set_role("renamed", None)
    project.set_role("b1", None)
    project.set_role("renamed", "G1")
    assert block.pair(key).basic == {"G1": "renamed"} and block.point("b1").role == "G1"
    link.close()
    project.remove_point("renamed")
    assert "renamed" in block


# ---- bad files ----------------------------------------------------------------------------------------------
def _v2(**parts) -> str:
    data = {"format": "apdesk-project", "version": 2, "images": [{"id": "a", "path": "a.png"},
                                                                 {"id": "b", "path": "b.png"}],
            "pairs": [{"left": "a", "right": "b"}], "points": []}
    data.update(parts)
    return json.dumps(data)


@pytest.mark.parametrize("text, code, where", [
    (_v2(images={"left": "a.png"}), "bad_images", "\"images\""),
    (_v2(images=[{"id": "a", "path": "a.png"}], pairs=[]), "too_few_images", "two or more images"),
    (_v2(images=[{"id": "", "path": "a.png"}]), "bad_image_id", "images[0]"),
    (_v2(images=[{"id": "a"}, {"id": "a"}]), "duplicate_image", "images[1]"),
    (_v2(images=[{"id": "a", "path": 5}]), "bad_image_path", "images[0].path"),
    (_v2(pairs=[{"left": "a", "right": "x"}]), "unknown_image", "pairs[0]"),
    (_v2(pairs=[{"left": "a", "right": "b"}, {"left": "b", "right": "a"}]), "duplicate_pair", "pairs[1]"),
    (_v2(pairs=[{"left": "a", "right": "a"}]), "bad_pair", "pairs[0]"),
    (_v2(pairs=[{"left": "a"}]), "bad_pair", "pairs[0]"),
    (_v2(pairs=[{"left": "a", "right": "b", "basic": {"G0": "nobody"}}]), "unknown_point", "pairs[0]"),
    (_v2(pairs=[{"left": "a", "right": "b", "basic": {"G9": None}}]), "bad_role", "pairs[0]"),
    (_v2(points=[{"id": "1", "xy": {"zz": [1, 2]}}]), "unknown_image", "points[0]"),
    (_v2(points=[{"id": "1", "xy": {"a": [1, "x"]}}]), "bad_coordinate", "points[0]"),
    (_v2(points=[{"id": "1", "xy": [1, 2]}]), "bad_coordinate", "points[0]"),
    (_v2(points=[{"id": "1", "left": [1, 2]}]), "bad_point", "points[0]"),
    (_v2(points=[{"id": "1", "role": "G0"}, {"id": "2", "role": "G0"}]), "duplicate_role", "points[1]"),
    (_v2(points=[{"id": "G1"}, {"id": "2", "role": "G1", "xy": {"a": [1, 2]}}]), "role_name_id", "pair a – b"),
    ('{"format": "apdesk-project", "version": 3}', "newer_version", "version 3"),
])
def test_bad_block_files_are_refused_with_the_place(tmp_path, text, code, where):
    path = tmp_path / "bad.apdesk.json"
    path.write_text(text)
    with pytest.raises(FormatError) as info:
        load_block(path)
    assert info.value.code == code, info.value.message
    assert str(path) in info.value.message and where in info.value.message
    assert path.read_text() == text


def test_the_version_2_fixture_loads():
    block = load_block(FIXTURES / "project_v2.apdesk.json")
    assert block.image_ids == ["a", "b", "c"] and block.pair_keys == [("a", "b"), ("b", "c")]
    assert block.image("b").path == FIXTURES / "images" / "b.png" and block.image("c").path is None
    assert block.image("c").extra == {"exposure": "unknown image keys are kept"}
    assert block.pair(("b", "c")).basic == {"G2": "7", "G3": None} and block.pair(("b", "c")).extra == {"strip": 1}
    assert block.point("1").xy == {"a": (10.5, 20.25), "b": (30.0, 40.0), "c": (50.0, 60.0)}
    assert block.point("7").extra == {"note": "unknown point keys are kept"} and block.point("c1").check
    assert block.extra_sections == {"future_section": {"kept": [1, 2, 3]}}
    bc = pair_project(block, ("b", "c"))
    assert [p.id for p in bc.points] == ["1", "4", "5", "2", "7", "c1", "unplaced"]
    assert {r: bc.basic_point(r).id for r in ("G0", "G1", "G2") } == {"G0": "1", "G1": "4", "G2": "7"}
    assert bc.basic_point("G3") is None and bc.point("5").role is None
    assert bc.point("c1").left is None and bc.point("c1").right == (5.0, 6.0)
    assert bc.settings == {"pixel_size_um": 12.5, "estimator": "linear"}
    assert bc.images == {"left": FIXTURES / "images" / "b.png", "right": None}
    status = pair_status(block, ("b", "c"), solve_pair(block, ("b", "c")))
    assert status.state == PAIR_NEEDS_POINTS and status.points == 3


def test_a_pair_solved_elsewhere_is_kept_only_when_no_edit_touched_it_meanwhile(tmp_path):
    from apdesk.project.workspace import Workspace

    block = _block_with_pairs(tmp_path)
    workspace = Workspace()
    workspace.set_project(BlockPairProject(block, ("img1", "img2")))
    assert workspace.block is block and workspace.pair_key == ("img1", "img2")
    far, far_stamp = workspace.pair_solve_job(("img3", "img4"))
    near, near_stamp = workspace.pair_solve_job(("img2", "img3"))
    moved = next(p for p in workspace.project if p.is_paired and not {"img3", "img4"} & set(block.point(p.id).xy))
    workspace.project.move_point(moved.id, "left", (moved.left[0] + 1.0, moved.left[1]))  # an edit in img1
    assert workspace.store_pair_solution(("img3", "img4"), far_stamp, solve_project(far))
    assert workspace.cached_pair_solution(("img3", "img4")) is not None
    workspace.project.move_point(moved.id, "right", (moved.right[0] + 1.0, moved.right[1]))  # an edit in img2
    assert not workspace.store_pair_solution(("img2", "img3"), near_stamp, solve_project(near))
    assert workspace.cached_pair_solution(("img2", "img3")) is None
    statuses = workspace.pair_statuses(solve=False)
    assert [s.state for s in statuses] == ["not solved", "not solved", PAIR_OK]
    assert [s.state for s in workspace.pair_statuses()] == [PAIR_OK] * 3  # solved now, as apdesk solve does
    workspace.set_project(Project())
    assert workspace.block is None and workspace.pair_statuses() == []
