"""Control-point CSV of the single-photograph tools (``apdesk resect``, ``apdesk rectify``, GUI).

Format
------
One control point per row, an optional header row first::

    id,x,y,X,Y,Z        resection: image x, y and object X, Y, Z   (RESECTION_COLUMNS)
    id,x,y,X,Y          plane rectification: image x, y and plane X, Y   (PLANE_COLUMNS)
    id,X,Y,Z            object coordinates only, matched to measured points by id   (OBJECT_COLUMNS)

* ``id`` — non-empty, unique.
* ``x, y`` — image coordinates as the caller states them (pixels x right, y down with
  integers at pixel centres, see :mod:`apdesk.core.conventions`, or film mm for
  ``apdesk resect --film``); ``X, Y, Z`` — object coordinates (Z up).
* Every number is a finite decimal (``nan``, ``inf``, hex and empty fields are errors).

The header is optional: a first row whose coordinate fields are all non-numeric is read
as the header and must name the columns in this order (case is ignored, since ``x`` and
``X`` differ only by case). A first row mixing numbers and text is a data row with a bad
number, so a typo is never dropped silently. The reader shares the lexical rules of
:mod:`apdesk.io.points_csv` (both use :mod:`apdesk.io.csv_common`: UTF-8 with optional BOM,
CRLF, white space around fields, blank lines and ``#`` comment lines skipped, RFC 4180
quoting within a line).

Errors raise :class:`apdesk.io.FormatError` whose message starts with the file and
names the line and column, e.g. ``ctl.csv: line 7, column y: 'abc' is not a number``.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from apdesk.io.atomic import write_text_atomic
from apdesk.io.csv_common import (content_lines, format_csv_number, parse_csv_number, quote_field, read_csv_text,
                                  split_csv_row)
from apdesk.io.errors import FormatError

logger = logging.getLogger(__name__)

RESECTION_COLUMNS = ("x", "y", "X", "Y", "Z")
PLANE_COLUMNS = ("x", "y", "X", "Y")
OBJECT_COLUMNS = ("X", "Y", "Z")


@dataclass(frozen=True)
class ControlTable:
    """The rows of a control-point CSV.

    Attributes
    ----------
    ids : list of str
        Point ids in file order.
    values : ndarray, shape (N, len(columns))
        The numbers of each row, finite floats.
    columns : tuple of str
        The layout read (without ``id``), e.g. :data:`RESECTION_COLUMNS`.
    lines : list of int
        1-based line number of each row in the file.
    """

    ids: list[str]
    values: np.ndarray
    columns: tuple[str, ...]
    lines: list[int]

    def __len__(self) -> int:
        return len(self.ids)

    def column(self, *names: str) -> np.ndarray:
        """The named columns as an ``(N, len(names))`` array, e.g. ``table.column("x", "y")``."""
        return self.values[:, [self.columns.index(n) for n in names]]


def _layout_text(columns: Sequence[str]) -> str:
    return ",".join(("id", *columns))


@contextmanager
def _in_file(path: Path) -> Iterator[None]:
    """Prefix the file name to the messages of errors raised by the shared helpers."""
    try:
        yield
    except FormatError as exc:
        if exc.message.startswith(str(path)):
            raise
        raise FormatError(exc.code, f"{path}: {exc.message}", exc.line, exc.column) from None


def _is_header(fields: list[str]) -> bool:
    for field in fields[1:]:
        if not field:
            return False
        try:
            if parse_csv_number(field, 0, "") is not None:
                return False
        except FormatError:
            pass
    return True


def read_control_csv(path: str | os.PathLike,
                     columns: Sequence[str] | Sequence[Sequence[str]] = RESECTION_COLUMNS) -> ControlTable:
    """Read a control-point CSV.

    Parameters
    ----------
    path : path-like
        The CSV file.
    columns : tuple of str, or a sequence of such tuples
        The expected layout without ``id`` (e.g. :data:`RESECTION_COLUMNS`), or several
        layouts of different widths: the first content row's field count chooses one
        (the GUI accepts ``id,x,y,X,Y,Z`` and ``id,X,Y,Z``).

    Returns
    -------
    ControlTable
        At least one row.

    Raises
    ------
    FormatError
        ``file_not_found``, ``unreadable_file``, ``bad_encoding``, ``no_points`` (no data
        row), ``bad_row`` (wrong number of fields, broken quoting), ``bad_header``,
        ``missing_id``, ``duplicate_id``, ``bad_number`` (malformed, empty or non-finite).
        The message names the file, the line and the column.
    """
    path = Path(path)
    layouts = [tuple(columns)] if isinstance(columns[0], str) else [tuple(c) for c in columns]
    expected = " or ".join(_layout_text(c) for c in layouts)
    with _in_file(path):
        lines = iter(content_lines(read_csv_text(path)))
        ids: list[str] = []
        rows: list[list[float]] = []
        numbers: list[int] = []
        id_lines: dict[str, int] = {}
        layout: tuple[str, ...] | None = None
        for number, line in lines:
            fields = split_csv_row(line, number)
            if layout is None:
                layout = next((c for c in layouts if len(fields) == 1 + len(c)), None)
                if layout is None:
                    raise FormatError("bad_row", f"line {number}: {len(fields)} fields, expected {expected}", number)
                if _is_header(fields):
                    if [f.lower() for f in fields] != [c.lower() for c in ("id", *layout)]:
                        raise FormatError("bad_header", f"line {number}: header {','.join(fields)!r} is not "
                                                        f"{_layout_text(layout)}", number)
                    continue
            if len(fields) != 1 + len(layout):
                raise FormatError("bad_row", f"line {number}: {len(fields)} fields, expected "
                                             f"{1 + len(layout)} ({_layout_text(layout)})", number)
            pid = fields[0]
            if not pid:
                raise FormatError("missing_id", f"line {number}, column id: the point id is empty", number, "id")
            if pid in id_lines:
                raise FormatError("duplicate_id", f"line {number}, column id: id {pid!r} already used on line "
                                                  f"{id_lines[pid]}", number, "id")
            values = []
            for name, text in zip(layout, fields[1:]):
                value = parse_csv_number(text, number, name)
                if value is None:
                    raise FormatError("bad_number", f"line {number}, column {name}: empty (a number is needed)",
                                      number, name)
                values.append(value)
            id_lines[pid] = number
            ids.append(pid)
            rows.append(values)
            numbers.append(number)
        if not rows:
            raise FormatError("no_points", f"no control points (expected rows {expected})")
    logger.info("read %d rows (%s) from %s", len(ids), ",".join(layout), path)
    return ControlTable(ids, np.array(rows, float), layout, numbers)


def control_csv_text(ids: Sequence[str], values: np.ndarray, columns: Sequence[str] = RESECTION_COLUMNS) -> str:
    """The CSV text (header + one row per point) of :func:`write_control_csv`."""
    values = np.asarray(values, float).reshape(len(ids), len(columns))
    if not np.isfinite(values).all():
        bad = ids[int(np.argwhere(~np.isfinite(values))[0, 0])]
        raise FormatError("unwritable_value", f"point {bad!r}: coordinates must be finite to be written")
    seen: set[str] = set()
    rows = [_layout_text(columns)]
    for pid, row in zip(ids, values):
        if any(ch in pid for ch in "\r\n") or not pid.strip():
            raise FormatError("unwritable_id", f"point id {pid!r} cannot be written to a CSV row")
        if pid in seen:
            raise FormatError("duplicate_id", f"point id {pid!r} appears twice")
        seen.add(pid)
        rows.append(",".join([quote_field(pid), *(format_csv_number(v) for v in row)]))
    return "\n".join(rows) + "\n"


def write_control_csv(path: str | os.PathLike, ids: Sequence[str], values: np.ndarray,
                      columns: Sequence[str] = RESECTION_COLUMNS) -> None:
    """Write control points atomically (temp file + ``os.replace``) with a header row.

    Numbers are written with ``repr``, so :func:`read_control_csv` reads back the same floats.

    Raises
    ------
    FormatError
        ``unwritable_value`` (a non-finite number), ``unwritable_id``, ``duplicate_id``;
        ``unwritable_file`` when the file cannot be written (the old file is then intact).
    """
    text = control_csv_text(ids, values, columns)
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise FormatError("unwritable_file", f"{path}: cannot be written ({exc.strerror or exc})") from None
