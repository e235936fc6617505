"""Project file: round trips, old versions, forward compatibility, atomic save, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from apdesk.io import FormatError
from apdesk.io.project_file import FORMAT_VERSION, PAIR_FORMAT_VERSION, load_project, save_project
from apdesk.project.model import BASIC_ROLES, Point, Project

FIXTURES = Path(__file__).parent / "fixtures" / "projects"


def test_every_old_version_loads():
    files = sorted(FIXTURES.glob("project_v*.apdesk.json"))
    versions = {int(f.name.split("_v")[1].split(".")[0]) for f in files}
    assert versions == set(range(1, FORMAT_VERSION + 1)), "keep one fixture per format version"
    p = load_project(FIXTURES / "project_v1.apdesk.json")  # project_v2 (a block): tests/test_block_model.py
    assert [q.id for q in p.points] == ["1", "4", "5", "2", "tie a", "c1"]
    assert p.basic_point("G3").id == "2" and p.point("1").left == (10.5, 20.25)
    assert p.point("4").object_xyz == (577.5, 2295.0, 91.5)
    assert p.point("tie a").right is None and p.point("tie a").role is None
    assert p.point("c1").check and not p.point("1").check
    assert p.images["left"] == FIXTURES / "images" / "left.png"
    assert p.images["right"] == FIXTURES / "images" / "right.png"  # normalised
    assert p.settings == {"axis_point": [-1.0, 0.5, 3.5], "pixel_size_um": 12.5}
    assert p.extra_sections == {"future_section": {"kept": [1, 2, 3]}}
    assert p.path == (FIXTURES / "project_v1.apdesk.json").absolute()


def test_unknown_sections_survive_a_save(tmp_path):
    p = load_project(FIXTURES / "project_v1.apdesk.json")
    save_project(p, tmp_path / "copy.apdesk.json")
    data = json.loads((tmp_path / "copy.apdesk.json").read_text())
    assert data["future_section"] == {"kept": [1, 2, 3]}
    assert data["version"] == PAIR_FORMAT_VERSION and data["format"] == "apdesk-project"  # a pair stays version 1


def test_image_paths_are_stored_relative_to_the_project_file(tmp_path):
    p = Project()
    (tmp_path / "pair").mkdir()
    p.set_image("left", tmp_path / "pair" / "ä left.png")
    p.set_image("right", tmp_path / "r.png")
    save_project(p, tmp_path / "pair" / "x.apdesk.json")
    data = json.loads((tmp_path / "pair" / "x.apdesk.json").read_text(encoding="utf-8"))
    assert data["images"] == {"left": "ä left.png", "right": "../r.png"}
    back = load_project(tmp_path / "pair" / "x.apdesk.json")
    assert back.images == {"left": tmp_path / "pair" / "ä left.png", "right": tmp_path / "r.png"}


_finite = st.floats(allow_nan=False, allow_infinity=False)
_xy = st.none() | st.tuples(_finite, _finite)
_json_values = st.recursive(st.none() | st.booleans() | st.integers(-10**6, 10**6) | _finite | st.text(max_size=5),
                            lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                            max_leaves=8)


@st.composite
def _projects(draw):
    p = Project()
    ids = draw(st.lists(st.text(min_size=1, max_size=6).map(str.strip).filter(bool), unique=True, max_size=10))
    roles = list(draw(st.permutations(BASIC_ROLES)))
    for i, pid in enumerate(ids):
        xyz = draw(st.none() | st.tuples(_finite, _finite, _finite))
        p.add_point(Point(pid, roles[i] if i < 4 and draw(st.booleans()) else None, draw(_xy), draw(_xy), xyz,
                          draw(st.booleans())))
    p.settings = draw(st.dictionaries(st.text(max_size=6), _json_values, max_size=4))
    return p


@settings(max_examples=40, deadline=None)
@given(project=_projects())
def test_save_load_round_trip(tmp_path_factory, project):
    path = tmp_path_factory.mktemp("prj") / "p.apdesk.json"
    save_project(project, path)
    back = load_project(path)
    assert back.points == project.points
    assert back.settings == project.settings
    assert back.images == project.images


def test_newer_version_is_refused_clearly(tmp_path):
    path = tmp_path / "new.apdesk.json"
    path.write_text(json.dumps({"format": "apdesk-project", "version": FORMAT_VERSION + 1, "points": []}))
    with pytest.raises(FormatError) as info:
        load_project(path)
    assert info.value.code == "newer_version" and "newer apdesk" in info.value.message


@pytest.mark.parametrize(
    "text, code",
    [
        ("", "empty_file"),
        ("{\n  \"format\": \"apdesk-project\",\n  \"version\": 1,\n  oops\n}", "bad_json"),
        ('{"format": "apdesk-project", "version": 1, "settings": {"a": NaN}}', "bad_json"),
        ("[1, 2]", "not_a_project"),
        ('{"format": "something-else", "version": 1}', "not_a_project"),
        ('{"format": "apdesk-project", "version": "1"}', "bad_version"),
        ('{"format": "apdesk-project", "version": 1, "points": [{"id": "1"}, {"id": "1"}]}', "duplicate_id"),
        ('{"format": "apdesk-project", "version": 1, "points": [{"id": "1", "role": "G7"}]}', "bad_role"),
        ('{"format": "apdesk-project", "version": 1, "points": [{"id": "1", "left": [1]}]}', "bad_coordinate"),
        ('{"format": "apdesk-project", "version": 1, "points": [{"id": "1", "left": [1, "a"]}]}', "bad_coordinate"),
        ('{"format": "apdesk-project", "version": 1, "points": [{"id": "1", "role": "G0"}, '
         '{"id": "2", "role": "G0"}]}', "duplicate_role"),
        ('{"format": "apdesk-project", "version": 1, "images": {"left": 3}}', "bad_image_path"),
    ],
)
def test_malformed_project_files(tmp_path, text, code):
    path = tmp_path / "bad.apdesk.json"
    path.write_text(text)
    with pytest.raises(FormatError) as info:
        load_project(path)
    assert info.value.code == code
    assert str(path) in info.value.message


def test_json_syntax_error_names_the_line(tmp_path):
    path = tmp_path / "bad.apdesk.json"
    path.write_text('{\n  "format": "apdesk-project",\n  "version": 1,\n  oops\n}')
    with pytest.raises(FormatError) as info:
        load_project(path)
    assert info.value.line == 4 and "line 4" in info.value.message


@pytest.mark.parametrize("cut", [0.35, 0.6, 0.97])
def test_a_cut_off_project_file_says_it_looks_cut_off_in_a_whole_sentence(tmp_path, cut):
    """The new-user run got "...: Unterminated string starting at" (the sentence stops) for a truncated file."""
    whole = tmp_path / "whole.apdesk.json"
    p = Project()
    for k in range(6):
        p.add_point(Point(str(k), None, (10.0 * k, 2.0), (3.0, 4.0 * k)))
    save_project(p, whole)
    text = whole.read_text()
    path = tmp_path / "cut.apdesk.json"
    path.write_text(text[: int(cut * len(text))])
    with pytest.raises(FormatError) as info:
        load_project(path)
    message = info.value.message
    assert info.value.code == "bad_json" and "looks cut off" in message
    assert not message.rstrip().endswith((" at", "starting"))


def test_a_syntax_error_inside_a_whole_file_is_not_called_cut_off(tmp_path):
    path = tmp_path / "bad.apdesk.json"
    path.write_text('{"format": "apdesk-project",, "version": 1}')
    with pytest.raises(FormatError) as info:
        load_project(path)
    assert "cut off" not in info.value.message and "line 1" in info.value.message


def test_failed_save_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "p.apdesk.json"
    p = Project()
    p.add_point(Point("1", "G0", (1.0, 2.0), (3.0, 4.0)))
    save_project(p, path)
    before = path.read_bytes()
    p.add_point(Point("2", None, (5.0, 6.0), (7.0, 8.0)))

    def failing_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr("apdesk.io.atomic.os.fsync", failing_fsync)
    with pytest.raises(FormatError) as info:
        save_project(p, path)
    assert info.value.code == "unwritable_file"
    assert path.read_bytes() == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["p.apdesk.json"]
    assert load_project(path).points == [Point("1", "G0", (1.0, 2.0), (3.0, 4.0))]


def test_unserialisable_setting_is_refused_before_writing(tmp_path):
    path = tmp_path / "p.apdesk.json"
    p = Project()
    p.settings["bad"] = float("nan")
    with pytest.raises(FormatError) as info:
        save_project(p, path)
    assert info.value.code == "unserialisable" and not path.exists()
    p.settings["bad"] = object()
    with pytest.raises(FormatError):
        save_project(p, path)
    assert not path.exists()


def _project_doc_with_point_extras() -> dict:
    return {"format": "apdesk-project", "version": 1, "images": {"left": None, "right": None},
            "settings": {"pixel_size_um": 12.5}, "future_section": {"kept": True},
            "points": [{"id": "1", "role": "G0", "left": [1.0, 2.0], "right": [3.0, 4.0], "note": "kerb stone",
                        "colour": {"r": 255, "g": 0}},
                       {"id": "2", "role": None, "left": [5.5, 6.5], "right": None, "object": [1.0, 2.0, 3.0],
                        "check": True, "measured_by": ["ann", 3], "z_order": 7}]}


def test_unknown_keys_inside_a_point_survive_load_edit_save(tmp_path):
    path = tmp_path / "p.apdesk.json"
    path.write_text(json.dumps(_project_doc_with_point_extras(), indent=1))
    p = load_project(path)
    assert p.point("1").extra == {"note": "kerb stone", "colour": {"r": 255, "g": 0}}
    assert p.point("2").extra == {"measured_by": ["ann", 3], "z_order": 7}
    p.move_point("1", "left", (9.0, 9.0))
    p.rename_point("2", "two")
    save_project(p, tmp_path / "edited.apdesk.json")
    saved = {q["id"]: q for q in json.loads((tmp_path / "edited.apdesk.json").read_text())["points"]}
    assert saved["1"]["note"] == "kerb stone" and saved["1"]["colour"] == {"r": 255, "g": 0}
    assert saved["1"]["left"] == [9.0, 9.0]
    assert saved["two"]["measured_by"] == ["ann", 3] and saved["two"]["z_order"] == 7


def test_saving_an_unmodified_project_is_byte_identical(tmp_path):
    first = tmp_path / "first.apdesk.json"
    first.write_text(json.dumps(_project_doc_with_point_extras()))
    save_project(load_project(first), first)  # apdesk's own layout, extras included
    written = first.read_bytes()
    assert b'"note": "kerb stone", "colour": {"r": 255, "g": 0}' in written and b'"z_order": 7' in written
    for _ in range(2):
        save_project(load_project(first), first)
        assert first.read_bytes() == written
    fixture_copy = tmp_path / "v1.apdesk.json"
    save_project(load_project(FIXTURES / "project_v1.apdesk.json"), fixture_copy)
    again = tmp_path / "v1 again.apdesk.json"
    save_project(load_project(fixture_copy), again)
    assert again.read_bytes() == fixture_copy.read_bytes()


def test_loading_a_project_costs_about_what_reading_its_csv_costs(tmp_path):
    """10,000 points: project load within 3x the point-CSV read (it was ~100x: quadratic in the points)."""
    import time

    from apdesk.io.points_csv import read_points_csv, write_points_csv

    points = [Point(f"p{i}", ("G0", "G1", "G2", "G3")[i] if i < 4 else None, (i * 0.5, i * 0.25),
                    (i * 0.75, 3.0 + i), check=i % 97 == 0) for i in range(10_000)]
    project = Project()
    project.replace_points(points)
    save_project(project, tmp_path / "big.apdesk.json")
    write_points_csv(tmp_path / "big.csv", points)
    t_project, t_csv = [], []
    for _ in range(3):  # interleaved, best of 3
        start = time.perf_counter()
        loaded = load_project(tmp_path / "big.apdesk.json")
        t_project.append(time.perf_counter() - start)
        start = time.perf_counter()
        read = read_points_csv(tmp_path / "big.csv")
        t_csv.append(time.perf_counter() - start)
    assert loaded.points == read == points
    assert min(t_project) < 3 * min(t_csv), (min(t_project), min(t_csv))
