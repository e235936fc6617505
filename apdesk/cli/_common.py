"""Shared helpers of the subcommands: error reporting and strict JSON output."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

EXIT_OK = 0
EXIT_BAD_INPUT = 2


class CliError(Exception):
    """Bad input: reported as exit code 2 with a code and a one-line message."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


def to_jsonable(obj: Any) -> Any:
    """numpy arrays / scalars → lists / floats; non-finite floats are a bug, so refuse them."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        if not math.isfinite(value):
            raise ValueError("non-finite number in output")
        return value
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def print_json(obj: Any) -> None:
    """Print exactly one JSON object (``allow_nan=False``: NaN never reaches the output)."""
    sys.stdout.write(json.dumps(to_jsonable(obj), allow_nan=False) + "\n")


def fail(code: str, message: str, as_json: bool) -> int:
    """Report bad input and return exit code 2."""
    if as_json:
        print_json({"ok": False, "error": {"code": code, "message": message}})
    else:
        sys.stderr.write(f"apdesk: error: {message}\n")
    return EXIT_BAD_INPUT
