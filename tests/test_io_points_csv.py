"""Point CSV: round trips, tolerance of hand-written files, and one test per error class."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from apdesk.io import FormatError
from apdesk.io.points_csv import read_points_csv, write_points_csv
from apdesk.project.model import BASIC_ROLES, Point

HEADER = "id,role,left_x,left_y,right_x,right_y\n"


def _write(tmp_path, text, name="p.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def _error(tmp_path, text) -> FormatError:
    with pytest.raises(FormatError) as info:
        read_points_csv(_write(tmp_path, text))
    return info.value


def test_reads_base_format(tmp_path):
    pts = read_points_csv(_write(tmp_path, HEADER + "1,G0,10,20,30.5,40\n7,,1e2,-3.25,,\n"))
    assert pts == [Point("1", "G0", (10.0, 20.0), (30.5, 40.0)), Point("7", None, (100.0, -3.25), None)]


def test_tolerates_bom_crlf_whitespace_blank_and_comment_lines(tmp_path):
    text = "# exported by hand\r\n\r\n id , ROLE , left_x,left_y , right_x,right_y \r\n" \
           "  a , g1 , 1 , 2 , 3 , 4 \r\n\r\n   # a comment\r\nb,,5,6,7,8\r\n"
    pts = read_points_csv(_write(tmp_path, text, encoding="utf-8-sig"))
    assert [p.id for p in pts] == ["a", "b"]
    assert pts[0].role == "G1" and pts[0].left == (1.0, 2.0) and pts[1].right == (7.0, 8.0)


def test_columns_in_any_order_with_object_and_check(tmp_path):
    text = "right_y,right_x,left_y,left_x,role,id,Z,Y,X,check\n4,3,2,1,G3,p,30,20,10,1\n"
    (p,) = read_points_csv(_write(tmp_path, text))
    assert p.left == (1.0, 2.0) and p.right == (3.0, 4.0) and p.object_xyz == (10.0, 20.0, 30.0) and p.check


def test_quoted_id_with_comma(tmp_path):
    (p,) = read_points_csv(_write(tmp_path, HEADER + '"corner, north",,1,2,3,4\n'))
    assert p.id == "corner, north"


@pytest.mark.parametrize(
    "text, code, line, column",
    [
        ("", "empty_file", None, None),
        ("\n# only a comment\n\n", "empty_file", None, None),
        ("id,role,left_x,left_y,right_x\n", "missing_column", 1, "right_y"),
        ("id,role,left_x,left_y,right_x,right_y,colour\n", "unknown_column", 1, "colour"),
        ("id,role,left_x,left_y,right_x,right_y,left_x\n", "duplicate_column", 1, "left_x"),
        ("id,role,left_x,left_y,right_x,right_y,X,Y\n", "missing_column", 1, "Z"),
        (HEADER + "1,,1,2,3,4\n2,,1,2,3,4\n\n# c\n3,,1,2,3,abc\n", "bad_number", 6, "right_y"),
        (HEADER + "1,,1,2,nan,4\n", "bad_number", 2, "right_x"),
        (HEADER + "1,,1,2,inf,4\n", "bad_number", 2, "right_x"),
        (HEADER + "1,,1,2,1e999,4\n", "bad_number", 2, "right_x"),
        (HEADER + "1,,1_0,2,3,4\n", "bad_number", 2, "left_x"),
        (HEADER + "1,,1,2,3,4\n1,,5,6,7,8\n", "duplicate_id", 3, "id"),
        (HEADER + "1,G0,1,2,3,4\n2,G0,5,6,7,8\n", "duplicate_role", 3, "role"),
        (HEADER + "1,G4,1,2,3,4\n", "unknown_role", 2, "role"),
        (HEADER + "1,,1,,3,4\n", "half_coordinate", 2, "left_y"),
        (HEADER + "1,,1,2,,4\n", "half_coordinate", 2, "right_x"),
        (HEADER + ",,1,2,3,4\n", "missing_id", 2, "id"),
        (HEADER + "1,,1,2,3,4,5\n", "bad_row", 2, None),
        (HEADER + '1,,"1,2,3,4\n', "bad_row", 2, None),
        ("id,role,left_x,left_y,right_x,right_y,X,Y,Z\n1,,1,2,3,4,5,,7\n", "incomplete_object", 2, "Y"),
        ("id,role,left_x,left_y,right_x,right_y,check\n1,,1,2,3,4,maybe\n", "bad_flag", 2, "check"),
    ],
)
def test_malformed_input_names_code_line_and_column(tmp_path, text, code, line, column):
    err = _error(tmp_path, text)
    assert err.code == code
    assert err.line == line
    if line is not None:
        assert err.message.startswith(f"line {line}")
    if column is not None:
        assert err.column == column
        if code not in ("missing_column", "unknown_column", "duplicate_column"):
            assert f"column {column}" in err.message


def test_bad_number_message_reads_naturally(tmp_path):
    text = HEADER + "\n".join(f"{i},,1,2,3,4" for i in range(1, 6)) + "\n6,,abc,2,3,4\n"
    assert _error(tmp_path, text).message == "line 7, column left_x: 'abc' is not a number"


def test_missing_and_unreadable_and_non_utf8(tmp_path):
    with pytest.raises(FormatError) as info:
        read_points_csv(tmp_path / "nope.csv")
    assert info.value.code == "file_not_found"
    with pytest.raises(FormatError) as info:
        read_points_csv(tmp_path)
    assert info.value.code == "unreadable_file"
    path = tmp_path / "latin.csv"
    path.write_bytes((HEADER + "1,,1,2,3,4\nm\xfcller,,1,2,3,4\n").encode("latin-1"))
    with pytest.raises(FormatError) as info:
        read_points_csv(path)
    assert info.value.code == "bad_encoding" and info.value.line == 3


def test_a_side_is_explicitly_empty_never_cut_off(tmp_path):
    """A point measured in one image has both fields of the other side present and empty (``1,,1,2,,``);
    a row with fewer fields than the header is refused, naming the line and the missing columns."""
    (p,) = read_points_csv(_write(tmp_path, HEADER + "1,,1,2,,\n"))
    assert p.left == (1.0, 2.0) and p.right is None
    (p,) = read_points_csv(_write(tmp_path, HEADER + "1,,,,3,4\n"))
    assert p.left is None and p.right == (3.0, 4.0)
    for text, line, missing in [(HEADER + "1,,1,2,3,4\n2,,1,2\n", 3, ("right_x", "right_y")),
                                (HEADER + "1,,1,2,3\n", 2, ("right_y",)),
                                (HEADER + "1\n", 2, ("role", "left_x", "left_y", "right_x", "right_y")),
                                ("id,role,left_x,left_y,right_x,right_y,X,Y,Z,check\n1,,1,2,3,4\n", 2,
                                 ("X", "Y", "Z", "check")),
                                ("right_x,right_y,id,left_x,left_y,role\n3,4,7,1,2\n", 2, ("role",))]:
        err = _error(tmp_path, text)
        assert err.code == "bad_row" and err.line == line and err.column == missing[0]
        assert err.message.startswith(f"line {line}, column {missing[0]}:"), err.message
        assert all(name in err.message for name in missing) and "empty" in err.message


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
_xy = st.none() | st.tuples(_finite, _finite)
_ids = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\n\x00"), min_size=1,
               max_size=8).map(str.strip).filter(bool)


@st.composite
def _point_lists(draw):
    ids = draw(st.lists(_ids, unique=True, max_size=12))
    roles = list(draw(st.permutations(BASIC_ROLES)))[: draw(st.integers(0, 4))]
    points = []
    for i, pid in enumerate(ids):
        role = roles[i] if i < len(roles) else None
        xyz = draw(st.none() | st.tuples(_finite, _finite, _finite))
        points.append(Point(pid, role, draw(_xy), draw(_xy), xyz, draw(st.booleans())))
    return points


@settings(max_examples=60, deadline=None)
@given(points=_point_lists())
def test_write_read_round_trip_is_exact(tmp_path_factory, points):
    path = tmp_path_factory.mktemp("rt") / "points.csv"
    write_points_csv(path, points)
    back = read_points_csv(path)
    assert back == points
    for a, b in zip(points, back):  # exact floats, including the sign of zero
        for u, v in zip(a.left or (), b.left or ()):
            assert math.copysign(1, u) == math.copysign(1, v)


def test_write_is_atomic_when_replace_fails(tmp_path, monkeypatch):
    path = tmp_path / "points.csv"
    write_points_csv(path, [Point("1", None, (1.0, 2.0), (3.0, 4.0))])
    before = path.read_bytes()

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("apdesk.io.atomic.os.replace", broken_replace)
    with pytest.raises(FormatError) as info:
        write_points_csv(path, [Point("2", None, (5.0, 6.0), None)])
    assert info.value.code == "unwritable_file"
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["points.csv"]  # no temp file left behind
