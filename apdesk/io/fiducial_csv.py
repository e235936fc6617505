"""Fiducial CSV: measured fiducial marks of a scanned photograph and their calibrated film coordinates.

Format (the lexical rules of :mod:`apdesk.io.control_csv`: optional header, ``#`` comments, UTF-8)::

    id,x,y,film_x,film_y     measured scanner pixels (x right, y down) and calibrated film mm   (FIDUCIAL_COLUMNS)
    id,film_x,film_y         calibrated film coordinates only (the camera's certificate)      (CALIBRATION_COLUMNS)

``film_x, film_y`` are the certificate's fiducial coordinates [mm] (x right, y up, in the calibrated fiducial
system); ``x, y`` where the mark was measured on the scan [px]. Errors name the file, line and column.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from apdesk.io.control_csv import ControlTable, read_control_csv, write_control_csv
from apdesk.io.errors import FormatError

FIDUCIAL_COLUMNS = ("x", "y", "film_x", "film_y")
CALIBRATION_COLUMNS = ("film_x", "film_y")


def read_fiducial_csv(path: str | os.PathLike,
                      layouts: Sequence[Sequence[str]] = (FIDUCIAL_COLUMNS, CALIBRATION_COLUMNS)) -> ControlTable:
    """Read a fiducial CSV (``id,x,y,film_x,film_y`` or ``id,film_x,film_y``; see the module docstring).

    Raises
    ------
    FormatError
        As :func:`apdesk.io.control_csv.read_control_csv`; ``no_points`` says "no fiducials".
    """
    try:
        return read_control_csv(path, [tuple(c) for c in layouts])
    except FormatError as exc:
        if exc.code == "no_points":
            raise FormatError("no_points", f"{path}: no fiducials (expected rows "
                              f"{' or '.join(','.join(('id', *c)) for c in layouts)})") from None
        raise


def write_fiducial_csv(path: str | os.PathLike, ids: Sequence[str], values: np.ndarray,
                       columns: Sequence[str] = FIDUCIAL_COLUMNS) -> None:
    """Write fiducials atomically with a header row (numbers read back bit for bit)."""
    write_control_csv(path, ids, values, columns)
