"""Lexical rules shared by apdesk's hand-written CSV formats (point CSV, control-point CSV).

Reading: UTF-8 with an optional BOM, CRLF or CR line ends, white space around fields,
blank lines and ``#`` comment lines skipped, RFC 4180 quoting within one line, decimal
numbers in ASCII only. Writing: fields quoted where a reader would otherwise split,
strip or skip them; floats as ``repr`` (they read back exactly).

Used by :mod:`apdesk.io.points_csv` and :mod:`apdesk.io.control_csv`, so that both
formats read alike. Errors raise :class:`apdesk.io.FormatError` naming the line.
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path
from typing import Iterable

from apdesk.io.errors import FormatError
from apdesk.io.reading import read_bytes_bounded

__all__ = ["content_lines", "format_csv_number", "parse_csv_number", "quote_field", "read_csv_text", "split_csv_row"]

# A decimal number as people and programs write it (ASCII digits only: no '_' separators, no hex, no 'nan',
# no Arabic-Indic or full-width digits, which float() would accept but other tools would not).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)


def _line_of_offset(raw: bytes, offset: int) -> int:
    return raw.count(b"\n", 0, offset) + 1


def read_csv_text(path: Path) -> str:
    """The text of a CSV file (UTF-8, optional BOM), read with a size bound.

    Raises
    ------
    FormatError
        ``unreadable_file`` (not a regular file: a directory, FIFO or device, refused before it is opened; a
        symbolic-link loop; an OS error), ``file_not_found``, ``file_too_large`` (see
        :func:`apdesk.io.reading.read_regular_file`), ``bad_encoding`` naming the line.
    """
    raw = read_bytes_bounded(path)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = _line_of_offset(raw, exc.start)
        raise FormatError("bad_encoding", f"line {line}: not UTF-8 text (byte {raw[exc.start]:#04x})", line) from None


def content_lines(text: str) -> Iterable[tuple[int, str]]:
    """(line number, line) of every line that is neither blank nor a comment."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    for number, line in enumerate(text.split("\n"), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            yield number, line


def split_csv_row(line: str, number: int) -> list[str]:
    """The fields of one CSV line (RFC 4180 quoting), each stripped; ``bad_row`` for broken quoting."""
    try:
        fields = next(csv.reader([line], skipinitialspace=True, strict=True))
    except csv.Error as exc:
        raise FormatError("bad_row", f"line {number}: not a valid CSV row ({exc})", number) from None
    return [f.strip() for f in fields]


def parse_csv_number(text: str, number: int, column: str) -> float | None:
    """A finite decimal number, or ``None`` for an empty field; ``bad_number`` naming line and column."""
    if text == "":
        return None
    if not _NUMBER.fullmatch(text):
        raise FormatError("bad_number", f"line {number}, column {column}: {text!r} is not a number", number, column)
    value = float(text)
    if not math.isfinite(value):
        raise FormatError("bad_number", f"line {number}, column {column}: {text!r} is not a finite number",
                          number, column)
    return value


def quote_field(field: str) -> str:
    """Quote a field when a reader would otherwise split, strip or skip it."""
    if (any(ch in field for ch in ',"') or field != field.strip() or field.startswith("#")):
        return '"' + field.replace('"', '""') + '"'
    return field


def format_csv_number(value: float | None) -> str:
    """``repr`` of a float (the shortest string that reads back to the same float); ``""`` for None."""
    return "" if value is None else repr(float(value))
