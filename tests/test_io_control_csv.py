"""The control-point CSV (resect / rectify / single-photo GUI): layouts, header, errors naming the line, round trip."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apdesk.io import FormatError
from apdesk.io.control_csv import (OBJECT_COLUMNS, PLANE_COLUMNS, RESECTION_COLUMNS, read_control_csv,
                                   write_control_csv)


def _write(tmp_path, text, name="ctl.csv"):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def test_reads_rows_with_or_without_header_comments_bom_crlf(tmp_path):
    text = "\ufeffID,x,y,X,Y,Z\r\n# a comment\r\n\r\n c1 , 10.5, -3 ,100,200,250\r\n\"c,2\",1e2,2E-1,1,2,3\r\n"
    table = read_control_csv(_write(tmp_path, text))
    assert table.ids == ["c1", "c,2"]
    assert table.columns == RESECTION_COLUMNS
    assert table.lines == [4, 5]
    np.testing.assert_array_equal(table.values, [[10.5, -3, 100, 200, 250], [100, 0.2, 1, 2, 3]])
    np.testing.assert_array_equal(table.column("X", "Z"), [[100, 250], [1, 3]])
    no_header = read_control_csv(_write(tmp_path, "c1,10.5,-3,100,200,250\n", "b.csv"))
    np.testing.assert_array_equal(no_header.values, table.values[:1])


def test_the_first_rows_width_chooses_among_layouts(tmp_path):
    layouts = (RESECTION_COLUMNS, OBJECT_COLUMNS)
    full = read_control_csv(_write(tmp_path, "id,x,y,X,Y,Z\na,1,2,3,4,5\n"), layouts)
    assert full.columns == RESECTION_COLUMNS
    objects = read_control_csv(_write(tmp_path, "id,X,Y,Z\na,3,4,5\n", "o.csv"), layouts)
    assert objects.columns == OBJECT_COLUMNS and objects.values.tolist() == [[3, 4, 5]]
    with pytest.raises(FormatError) as err:
        read_control_csv(_write(tmp_path, "a,1,2\n", "w.csv"), layouts)
    assert err.value.code == "bad_row"
    assert "line 1" in err.value.message and "id,x,y,X,Y,Z or id,X,Y,Z" in err.value.message


@pytest.mark.parametrize(
    "text, code, line, column",
    [
        ("id,x,y,X,Y,Z\na,1,2,3,4,5\nb,1,abc,3,4,5\n", "bad_number", 3, "y"),
        ("a,1,2,3,4,5\nb,1,2,nan,4,5\n", "bad_number", 2, "X"),
        ("a,1,2,3,4,inf\n", "bad_number", 1, "Z"),
        ("a,1,2,3,,5\n", "bad_number", 1, "Y"),
        ("c1,,,,,\n", "bad_number", 1, "x"),  # all empty is a data row, not a header
        ("a,1,abc,3,4,5\n", "bad_number", 1, "y"),  # a typo in the first row is not taken for a header
        ("a,1,2,3,4,5\n\n# c\na,6,7,8,9,10\n", "duplicate_id", 4, "id"),
        ("a,1,2,3,4,5\n,1,2,3,4,5\n", "missing_id", 2, "id"),
        ("a,1,2,3,4,5\nb,1,2,3,4\n", "bad_row", 2, None),
        ("id,col,y,X,Y,Z\na,1,2,3,4,5\n", "bad_header", 1, None),
        ("a,1,2,3,4,5\nb,\"1,2,3,4,5\n", "bad_row", 2, None),
        ("# only a comment\n\n", "no_points", None, None),
        ("id,x,y,X,Y,Z\n", "no_points", None, None),
    ],
)
def test_errors_name_the_file_line_and_column(tmp_path, text, code, line, column):
    path = _write(tmp_path, text)
    with pytest.raises(FormatError) as err:
        read_control_csv(path)
    e = err.value
    assert (e.code, e.line, e.column) == (code, line, column)
    assert e.message.startswith(f"{path}: ")
    if line is not None:
        assert f"line {line}" in e.message
    if column is not None:
        assert f"column {column}" in e.message
    if code == "duplicate_id":
        assert "line 1" in e.message  # where the id was first used


def test_file_problems(tmp_path):
    with pytest.raises(FormatError) as err:
        read_control_csv(tmp_path / "none.csv")
    assert err.value.code == "file_not_found" and "none.csv" in err.value.message
    path = tmp_path / "latin1.csv"
    path.write_bytes("a,1,2,3,4,5\nb\xe9,1,2,3,4,5\n".encode("latin-1"))
    with pytest.raises(FormatError) as err:
        read_control_csv(path)
    assert err.value.code == "bad_encoding" and "line 2" in err.value.message


def test_plane_layout_for_rectify(tmp_path):
    table = read_control_csv(_write(tmp_path, "id,x,y,X,Y\np,1,2,3,4\n"), PLANE_COLUMNS)
    assert table.columns == PLANE_COLUMNS and table.column("X", "Y").tolist() == [[3, 4]]
    with pytest.raises(FormatError) as err:
        read_control_csv(_write(tmp_path, "p,1,2,3,4,5\n", "six.csv"), PLANE_COLUMNS)
    assert err.value.code == "bad_row" and "id,x,y,X,Y" in err.value.message


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
_ids = st.text(st.characters(blacklist_categories=("Cs", "Cc")), min_size=1, max_size=8).filter(
    lambda s: s.strip() == s and s and not s.startswith("#"))


@settings(max_examples=40, deadline=None)
@given(rows=st.lists(st.tuples(_ids, st.lists(_finite, min_size=5, max_size=5)), min_size=1, max_size=6,
                     unique_by=lambda r: r[0]))
def test_write_then_read_gives_the_same_floats(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("rt") / "ctl.csv"
    ids = [r[0] for r in rows]
    values = np.array([r[1] for r in rows], float)
    write_control_csv(path, ids, values)
    back = read_control_csv(path)
    assert back.ids == ids
    np.testing.assert_array_equal(back.values, values)


def test_writer_refuses_what_it_cannot_write_and_keeps_the_old_file(tmp_path):
    path = tmp_path / "ctl.csv"
    write_control_csv(path, ["a"], [[1, 2, 3, 4, 5]])
    before = path.read_text()
    for ids, values, code in ((["a"], [[1, 2, np.nan, 4, 5]], "unwritable_value"),
                              (["a\nb"], [[1, 2, 3, 4, 5]], "unwritable_id"),
                              (["a", "a"], [[1, 2, 3, 4, 5]] * 2, "duplicate_id")):
        with pytest.raises(FormatError) as err:
            write_control_csv(path, ids, values)
        assert err.value.code == code
    assert path.read_text() == before
    with pytest.raises(FormatError) as err:
        write_control_csv(tmp_path / "no" / "dir.csv", ["a"], [[1, 2, 3, 4, 5]])
    assert err.value.code == "unwritable_file"
