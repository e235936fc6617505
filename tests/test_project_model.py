"""The project document: validation, events, guided roles, ids (no Qt)."""

import math

import pytest

from apdesk.project import Point, Project, ProjectError


def recorder(project):
    seen = []
    project.events.points_changed.connect(lambda kind, pid: seen.append((kind, pid)))
    return seen


def test_every_edit_emits_one_event_after_the_change():
    p = Project()
    seen = recorder(p)
    p.add_point(Point("1", "G0", (1.0, 2.0), (3.0, 4.0)))
    p.move_point("1", "left", (5.0, 6.0))
    p.rename_point("1", "A")
    p.set_role("A", None)
    p.set_check("A", True)
    p.set_object_xyz("A", (1, 2, 3))
    p.remove_point("A")
    assert seen == [("added", "1"), ("moved", "1"), ("renamed", "A"), ("role", "A"),
                    ("flags", "A"), ("object", "A"), ("removed", "A")]
    assert len(p) == 0


def test_refusals_leave_the_project_unchanged():
    p = Project()
    p.add_point(Point("1", "G0", (1.0, 2.0)))
    p.add_point(Point("2"))
    before = p.points
    for call, code in [
        (lambda: p.add_point(Point("1")), "duplicate_id"),
        (lambda: p.add_point(Point(" ")), "bad_id"),
        (lambda: p.add_point(Point("3", "G0")), "duplicate_role"),
        (lambda: p.add_point(Point("3", "G7")), "bad_role"),
        (lambda: p.add_point(Point("3", None, (math.nan, 1.0))), "bad_coordinate"),
        (lambda: p.move_point("2", "left", (math.inf, 0)), "bad_coordinate"),
        (lambda: p.move_point("2", "middle", (0, 0)), "bad_side"),
        (lambda: p.rename_point("2", "1"), "duplicate_id"),
        (lambda: p.set_role("2", "G0"), "duplicate_role"),
        (lambda: p.point("nope"), "unknown_point"),
        (lambda: p.replace_points([Point("a"), Point("a")]), "duplicate_id"),
    ]:
        with pytest.raises(ProjectError) as info:
            call()
        assert info.value.code == code
    assert p.points == before


def test_guided_basic_points_and_fresh_ids():
    p = Project()
    assert p.next_basic_role() == "G0" and p.next_id() == "1"
    p.add_point(Point("1", "G0", (0, 0), (0, 0)))
    p.add_point(Point("7", "G1", (1, 0)))  # left only: G1 still wanted
    assert p.next_basic_role() == "G1"
    p.move_point("7", "right", (1, 0))
    p.add_point(Point("x9", "G2", (0, 1), (0, 1)))
    p.add_point(Point("3", "G3", (1, 1), (1, 1)))
    assert p.next_basic_role() is None
    assert p.next_id() == "8"  # the last numbered id is "3" (plain integers): one more than the largest


def test_next_id_continues_a_prefixed_numbering():
    p = Project()
    for pid in ("M17", "M126", "A5", "M9"):
        p.add_point(Point(pid))
    assert p.next_id() == "M127"
    p.add_point(Point("M127"))
    p.add_point(Point("tie"))  # no trailing digits: the pattern stays with M
    assert p.next_id() == "M128"


def test_remove_returns_index_for_undo_and_add_restores_order():
    p = Project()
    for pid in "abc":
        p.add_point(Point(pid))
    point, index = p.remove_point("b")
    assert index == 1
    p.add_point(point, index=index)
    assert [q.id for q in p.points] == ["a", "b", "c"]


def test_blocked_signal_breaks_feedback_loops():
    p = Project()
    seen = recorder(p)
    with p.events.points_changed.blocked():
        p.add_point(Point("1"))
    assert seen == []
    p.add_point(Point("2"))
    assert seen == [("added", "2")]


def test_settings_set_and_remove_emit_once():
    p = Project()
    keys = []
    p.events.settings_changed.connect(keys.append)
    p.set_setting("pixel_size_um", 12.5)
    p.remove_setting("pixel_size_um")
    p.remove_setting("pixel_size_um")  # not set: no event
    assert keys == ["pixel_size_um", "pixel_size_um"] and "pixel_size_um" not in p.settings


def test_ids_that_would_read_as_another_basic_point_are_refused_everywhere(tmp_path):
    p = Project()
    p.add_point(Point("A", "G1", (0, 0), (0, 0)))
    for call in (lambda: p.add_point(Point("G1")),                  # a tie named after basic point G1
                 lambda: p.rename_point("A", "G2")):                # G1 named "G2"
        with pytest.raises(ProjectError) as info:
            call()
        assert info.value.code == "role_name_id"
    p.add_point(Point("G3"))
    with pytest.raises(ProjectError) as info:
        p.set_role("A", None) or p.add_point(Point("B", "G3"))     # role G3 while a tie is named "G3"
    assert info.value.code == "role_name_id"
    with pytest.raises(ProjectError) as info:
        p.add_point(Point("x" * 65))
    assert info.value.code == "long_id"
    q = Project()
    q.add_point(Point("G0", "G0"))  # a basic point named after its own role is fine
    q.rename_point("G0", "G0")

    # the point CSV goes through the same rules
    from apdesk.io.errors import FormatError
    from apdesk.io.points_csv import read_points_csv
    from apdesk.project.solve import solve_points  # noqa: F401  (import path of the GUI/CLI)

    csv = tmp_path / "p.csv"
    csv.write_text("id,role,left_x,left_y,right_x,right_y\nA,G1,0,0,0,0\nG1,,1,1,1,1\n")
    try:
        points = read_points_csv(csv)
    except FormatError as err:  # refused while reading, naming the id
        assert "G1" in err.message
    else:
        with pytest.raises(ProjectError) as info:
            Project().replace_points(points)
        assert info.value.code == "role_name_id"


def _build(points, seconds):
    import time

    start = time.perf_counter()
    p = Project()
    for point in points:
        p.add_point(point)
    seconds.append(time.perf_counter() - start)
    return p


def test_building_a_project_costs_linear_time_in_its_points():
    """Adding n points is O(n) in all (a dictionary rebuilt on every add made 10,000 points take ~10 s)."""
    small = [Point(f"p{i}", None, (i, i), (i, i)) for i in range(1_000)]
    large = [Point(f"p{i}", None, (i, i), (i, i)) for i in range(10_000)]
    t_small: list[float] = []
    t_large: list[float] = []
    for _ in range(3):  # interleaved, best of 3: the machine is shared
        _build(small, t_small)
        p = _build(large, t_large)
    ratio = min(t_large) / min(t_small)
    assert ratio < 30, f"10x the points took {ratio:.0f}x the time (quadratic would be ~100x)"
    assert len(p) == 10_000 and p.index_of("p9999") == 9_999 and p.index_of("p0") == 0


def test_large_project_queries_and_edits_stay_consistent():
    """Roles, order and indices stay right through every kind of edit (they are kept in indexes, not searched)."""
    p = Project()
    p.replace_points([Point(f"p{i}", None, (i, i), (i, i)) for i in range(5_000)]
                     + [Point("g0", "G0", (1, 1), (1, 1)), Point("g1", "G1", (2, 2), (2, 2))])
    assert p.basic_point("G0").id == "g0" and p.basic_point("G1").id == "g1" and p.basic_point("G2") is None
    p.set_role("p10", "G2")
    assert p.basic_point("G2").id == "p10"
    p.rename_point("p10", "c")
    assert p.basic_point("G2").id == "c" and p.index_of("c") == 10
    p.set_role("c", None)
    assert p.basic_point("G2") is None
    removed, index = p.remove_point("g0")
    assert index == 5_000 and p.basic_point("G0") is None
    p.add_point(removed, index=3)
    assert p.index_of("g0") == 3 and p.index_of("p3") == 4 and p.basic_point("G0").id == "g0"
    assert [q.id for q in p.points][:5] == ["p0", "p1", "p2", "g0", "p3"]
    with pytest.raises(ProjectError) as info:
        p.add_point(Point("x", "G0"))
    assert info.value.code == "duplicate_role"
    with pytest.raises(ProjectError) as info:
        p.index_of("nope")
    assert info.value.code == "unknown_point"
    assert all(p.index_of(q.id) == i for i, q in enumerate(p.points))
    p.replace_points([Point("a", "G3")])
    assert p.basic_point("G3").id == "a" and p.basic_point("G0") is None and p.index_of("a") == 0


def test_unknown_point_keys_ride_along_through_edits():
    p = Project()
    p.add_point(Point("1", None, (1, 2), (3, 4), extra={"note": "kerb", "colour": [255, 0, 0]}))
    p.move_point("1", "left", (5, 6))
    p.rename_point("1", "k")
    p.set_role("k", "G0")
    assert p.point("k").extra == {"note": "kerb", "colour": [255, 0, 0]}
    assert Point("1", extra={"note": "a"}) != Point("1")
    assert hash(Point("1", extra={"note": "a"})) == hash(Point("1"))  # still hashable, dicts inside
