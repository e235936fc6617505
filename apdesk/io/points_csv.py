"""The point CSV: one measured point per row, written by hand or by other tools.

Format
------
A header row, then one point per row::

    id,role,left_x,left_y,right_x,right_y[,X,Y,Z][,check]

* ``id`` — non-empty, unique.
* ``role`` — ``G0``, ``G1``, ``G2``, ``G3`` (basic points, each at most once) or
  empty for a tie (homologous) point. Case is ignored.
* ``left_x, left_y, right_x, right_y`` — pixel coordinates (x right, y down,
  integer values at pixel centres, see :mod:`apdesk.core.conventions`). Both
  coordinates of a side empty: the point is not measured in that image.
* ``X, Y, Z`` — optional columns: object coordinates of a control point (all three
  or none per row).
* ``check`` — optional column: ``1`` marks a check point (excluded from the solve,
  its residual still reported), ``0`` or empty a normal point.

Every row has as many fields as the header. A side (or the object coordinates, or
the check flag) without a value is *explicitly empty*: its fields are present and
empty, e.g. ``7,,100.5,200.25,,`` for point 7 measured in the left image only. A row
with fewer fields is refused (``bad_row``, naming the line and the missing columns),
never read as a point measured in one image: a cut-off row is not a decision.

Header names are matched case-insensitively and may come in any order; the six
base columns are required, unknown columns are an error (a typo would otherwise
silently drop data). The reader tolerates a UTF-8 BOM, CRLF line ends, white
space around fields, blank lines and comment lines starting with ``#``. Fields
may be quoted as in RFC 4180 (an id containing a comma), but not span lines.

Errors raise :class:`apdesk.io.FormatError` whose message names the line and
column, e.g. ``line 7, column left_x: 'abc' is not a number``.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Iterable

from apdesk.io.atomic import write_text_atomic
from apdesk.io.control_csv import OBJECT_COLUMNS as CONTROL_OBJECT_COLUMNS, PLANE_COLUMNS, RESECTION_COLUMNS
from apdesk.io.csv_common import (content_lines, format_csv_number, parse_csv_number, quote_field, read_csv_text,
                                  split_csv_row)
from apdesk.io.errors import FormatError
from apdesk.project.model import BASIC_ROLES, Point

logger = logging.getLogger(__name__)

BASE_COLUMNS = ("id", "role", "left_x", "left_y", "right_x", "right_y")
OBJECT_COLUMNS = ("X", "Y", "Z")
CHECK_COLUMN = "check"
KNOWN_COLUMNS = BASE_COLUMNS + OBJECT_COLUMNS + (CHECK_COLUMN,)

_TRUE = {"1", "true", "yes", "y", "x"}
_FALSE = {"", "0", "false", "no", "n"}


#: The single-photograph CSVs (apdesk.io.control_csv, apdesk.io.fiducial_csv) by their columns after ``id``
#: (lower case): what each one is and where it is loaded.
_OTHER_CSVS = {
    tuple(c.lower() for c in RESECTION_COLUMNS):
        ("a control-point CSV of one photograph (image x, y and object X, Y, Z)",
         "Tools ▸ Single photograph… ▸ Control points ▸ Import CSV…, or apdesk resect --points"),
    tuple(c.lower() for c in PLANE_COLUMNS):
        ("a control-point CSV of a plane (image x, y and plane X, Y)", "apdesk rectify --points"),
    tuple(c.lower() for c in CONTROL_OBJECT_COLUMNS):
        ("a CSV of object coordinates (X, Y, Z) by point id",
         "Tools ▸ Single photograph… ▸ Control points ▸ Import CSV…, or add the columns X,Y,Z to a point CSV"),
    ("x", "y", "film_x", "film_y"):
        ("a fiducial CSV (measured marks and their calibrated film coordinates)",
         "Tools ▸ Single photograph… ▸ Fiducials ▸ Import fiducials CSV…, or apdesk resect --fiducials"),
    ("film_x", "film_y"):
        ("a fiducial calibration CSV (the marks' calibrated film coordinates)",
         "Tools ▸ Single photograph… ▸ Fiducials ▸ Import fiducials CSV…"),
}


def _not_a_point_csv(fields: list[str], number: int) -> FormatError | None:
    """The error for the header of a single-photograph CSV given as a point CSV: what it is, where it goes."""
    names = [name.lower() for name in fields]
    if not names or names[0] != "id" or tuple(names[1:]) not in _OTHER_CSVS:
        return None
    what, where = _OTHER_CSVS[tuple(names[1:])]
    return FormatError("not_a_point_csv",
                       f"line {number}: the header {','.join(fields)} is that of {what}, not a point CSV of a "
                       f"stereo pair (header {','.join(BASE_COLUMNS)}[,{','.join(OBJECT_COLUMNS)}][,{CHECK_COLUMN}]); "
                       f"load it with {where}", number)


def _header(fields: list[str], number: int) -> dict[str, int]:
    other = _not_a_point_csv(fields, number)
    if other is not None:
        raise other
    canonical = {c.lower(): c for c in KNOWN_COLUMNS}
    columns: dict[str, int] = {}
    for index, name in enumerate(fields):
        key = canonical.get(name.lower())
        if key is None:
            if not name:
                raise FormatError("bad_header", f"line {number}: header column {index + 1} is empty", number)
            for separator, called in ((";", "semicolons"), ("\t", "tabs")):
                if len(fields) == 1 and name.lower().split(separator)[:2] == ["id", "role"]:
                    raise FormatError("bad_header", f"line {number}: the columns are separated by {called}; a point "
                                                    f"CSV is comma-separated ({','.join(BASE_COLUMNS)})", number)
            raise FormatError(
                "unknown_column",
                f"line {number}: unknown header column {name!r} "
                f"(expected {','.join(BASE_COLUMNS)}[,{','.join(OBJECT_COLUMNS)}][,{CHECK_COLUMN}])",
                number,
                name,
            )
        if key in columns:
            raise FormatError("duplicate_column", f"line {number}: header column {key!r} appears twice", number, key)
        columns[key] = index
    missing = [c for c in BASE_COLUMNS if c not in columns]
    if missing:
        raise FormatError(
            "missing_column",
            f"line {number}: header lacks the column(s) {', '.join(missing)} "
            f"(a point CSV starts with the header {','.join(BASE_COLUMNS)})",
            number,
            missing[0],
        )
    present_object = [c for c in OBJECT_COLUMNS if c in columns]
    if present_object and len(present_object) != 3:
        absent = [c for c in OBJECT_COLUMNS if c not in columns]
        raise FormatError(
            "missing_column", f"line {number}: header has {','.join(present_object)} but not {','.join(absent)}",
            number, absent[0],
        )
    return columns


def _pair(values: dict[str, float | None], cx: str, cy: str, number: int) -> tuple[float, float] | None:
    x, y = values[cx], values[cy]
    if x is None and y is None:
        return None
    if x is None or y is None:
        given, absent = (cx, cy) if x is not None else (cy, cx)
        raise FormatError(
            "half_coordinate",
            f"line {number}, column {absent}: empty while {given} is given (leave both empty when not measured)",
            number, absent,
        )
    return (x, y)


def _short_row(fields: list[str], columns: dict[str, int], number: int) -> FormatError:
    """The error for a row cut off before the header's last columns (named in header order)."""
    missing = [name for name, index in sorted(columns.items(), key=lambda item: item[1]) if index >= len(fields)]
    return FormatError(
        "bad_row",
        f"line {number}, column {missing[0]}: {len(fields)} fields, but the header has {len(columns)} "
        f"({', '.join(missing)} missing); write what was not measured as empty fields "
        f"(e.g. '7,,100,200,,' for a point measured in the left image only)",
        number, missing[0])


def read_points_csv(path: str | os.PathLike) -> list[Point]:
    """Read a point CSV.

    Parameters
    ----------
    path : path-like
        The CSV file (UTF-8, optional BOM).

    Returns
    -------
    list of Point
        In file order; ``role`` is ``None`` for tie points, sides not measured are ``None``.

    Raises
    ------
    FormatError
        ``file_not_found``, ``unreadable_file``, ``file_too_large``, ``bad_encoding``, ``empty_file``,
        ``not_a_point_csv`` (JSON, or the header of a control-point or fiducial CSV: the message says
        which and where it is loaded),
        ``bad_header``, ``unknown_column``, ``duplicate_column``, ``missing_column``,
        ``bad_row`` (more or fewer fields than the header / broken quoting), ``missing_id``, ``duplicate_id``,
        ``unknown_role``, ``duplicate_role``, ``bad_number`` (malformed or non-finite),
        ``half_coordinate``, ``incomplete_object``, ``bad_flag``. The message names the line.
    """
    path = Path(path)
    lines = content_lines(read_csv_text(path))
    try:
        header_number, header_line = next(iter(lines))
    except StopIteration:
        raise FormatError("empty_file", f"{path}: the file is empty (expected the header "
                                        f"{','.join(BASE_COLUMNS)})") from None
    if header_line.lstrip().startswith(("{", "[")):
        raise FormatError("not_a_point_csv", f"{path}: line {header_number}: this looks like a JSON file (a project?), "
                                             f"not a point CSV (header {','.join(BASE_COLUMNS)})", header_number)
    columns = _header(split_csv_row(header_line, header_number), header_number)
    width = len(columns)
    numeric = [c for c in (BASE_COLUMNS[2:] + OBJECT_COLUMNS) if c in columns]

    points: list[Point] = []
    id_lines: dict[str, int] = {}
    role_lines: dict[str, tuple[int, str]] = {}
    for number, line in lines:
        fields = split_csv_row(line, number)
        if len(fields) > width:
            raise FormatError("bad_row", f"line {number}: {len(fields)} fields, but the header has {width}", number)
        if len(fields) < width:
            raise _short_row(fields, columns, number)
        cell = {name: fields[index] for name, index in columns.items()}

        pid = cell["id"]
        if not pid:
            raise FormatError("missing_id", f"line {number}, column id: the point id is empty", number, "id")
        if pid in id_lines:
            raise FormatError("duplicate_id", f"line {number}, column id: id {pid!r} already used on line "
                                              f"{id_lines[pid]}", number, "id")
        id_lines[pid] = number

        role: str | None = cell["role"].upper() or None
        if role is not None:
            if role not in BASIC_ROLES:
                raise FormatError("unknown_role", f"line {number}, column role: {cell['role']!r} is not a role "
                                                  f"(use {', '.join(BASIC_ROLES)} or leave empty)", number, "role")
            if role in role_lines:
                first_line, first_id = role_lines[role]
                raise FormatError("duplicate_role", f"line {number}, column role: {role} already given to point "
                                                    f"{first_id!r} on line {first_line}", number, "role")
            role_lines[role] = (number, pid)

        values = {c: parse_csv_number(cell[c], number, c) for c in numeric}
        left = _pair(values, "left_x", "left_y", number)
        right = _pair(values, "right_x", "right_y", number)
        xyz = None
        if "X" in columns:
            given = [values[c] for c in OBJECT_COLUMNS]
            if any(v is not None for v in given):
                if any(v is None for v in given):
                    absent = next(c for c in OBJECT_COLUMNS if values[c] is None)
                    raise FormatError("incomplete_object", f"line {number}, column {absent}: empty while other "
                                                           f"object coordinates are given", number, absent)
                xyz = tuple(given)

        check = False
        if CHECK_COLUMN in columns:
            flag = cell[CHECK_COLUMN].lower()
            if flag in _TRUE:
                check = True
            elif flag not in _FALSE:
                raise FormatError("bad_flag", f"line {number}, column check: {cell[CHECK_COLUMN]!r} is not 0 or 1",
                                  number, CHECK_COLUMN)
        points.append(Point(id=pid, role=role, left=left, right=right, object_xyz=xyz, check=check))
    logger.info("read %d points from %s", len(points), path)
    return points


def points_csv_text(points: Iterable[Point]) -> str:
    """The CSV text of ``points`` (see :func:`write_points_csv`)."""
    points = list(points)
    with_object = any(p.object_xyz is not None for p in points)
    with_check = any(p.check for p in points)
    header = list(BASE_COLUMNS) + (list(OBJECT_COLUMNS) if with_object else []) + ([CHECK_COLUMN] if with_check else [])
    rows = [",".join(header)]
    for p in points:
        if any(ch in p.id for ch in "\r\n") or not p.id.strip() or p.id != p.id.strip():
            # the reader strips white space around every field, quoted or not: such an id would not read back
            raise FormatError("unwritable_id", f"point id {p.id!r} cannot be written to a CSV row (line break, "
                                               f"empty, or white space at its ends)")
        fields = [quote_field(p.id), p.role or ""]
        for xy in (p.left, p.right):
            fields += [format_csv_number(xy[0]), format_csv_number(xy[1])] if xy is not None else ["", ""]
        if with_object:
            fields += [format_csv_number(v) for v in p.object_xyz] if p.object_xyz is not None else ["", "", ""]
        if with_check:
            fields.append("1" if p.check else "0")
        rows.append(",".join(fields))
    return "\n".join(rows) + "\n"


def write_points_csv(path: str | os.PathLike, points: Iterable[Point]) -> None:
    """Write ``points`` as a point CSV, atomically (temp file + ``os.replace``).

    The ``X,Y,Z`` columns are written when any point has object coordinates, the
    ``check`` column when any point is a check point. Numbers are written with
    ``repr`` so that :func:`read_points_csv` reads back exactly the same floats.

    Raises
    ------
    FormatError
        ``unwritable_id`` for an id containing a line break or with white space at its ends (which the
        reader would drop); ``unwritable_file`` when
        the file cannot be written (the old file is then intact).
    """
    text = points_csv_text(points)
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise FormatError("unwritable_file", f"{path}: cannot be written ({exc.strerror or exc})") from None
