"""The project file: versioned JSON (``*.apdesk.json``).

Layout (version 1)
------------------
::

    {
      "format": "apdesk-project",
      "version": 1,
      "images": {"left": "images/001.jpg", "right": "images/002.jpg"},
      "points": [
        {"id": "1", "role": "G0", "left": [x, y], "right": [x, y],
         "object": [X, Y, Z], "check": false},
        {"id": "7", "role": null, "left": [x, y], "right": null}
      ],
      "settings": {"axis_point": [y1, y2, y3], ...}
    }

* Image paths are stored relative to the directory of the project file with ``/``
  separators (absolute when no relative path exists, e.g. another drive); ``null``
  when no image is set. In memory (:class:`apdesk.project.Project`) they are absolute.
* Point keys ``role``, ``left``, ``right``, ``object`` and ``check`` may be omitted
  (``null`` / ``false``). Pixel convention: :mod:`apdesk.core.conventions`.
* Other keys of a point (``"note"``, ``"colour"``, ... from another tool or a newer apdesk) are kept in
  ``Point.extra`` and written back after the known keys, in their order: nothing is dropped on save.
* ``settings`` is a free JSON object (the known keys are listed in the model).

Growing the format
------------------
* New *optional* sections (``"single_photo"``, ``"export"``, ...) do not need a new
  version: a reader that does not know a top-level key keeps it verbatim in
  ``Project.extra_sections`` and writes it back on save; unknown keys inside a
  point likewise (``Point.extra``). A file apdesk wrote, loaded and saved unchanged,
  is byte for byte the same.
* A change old readers would misread bumps :data:`FORMAT_VERSION`; add a function
  to :data:`_UPGRADES` that turns the previous version's dict into the next one, and
  keep a file of every old version under ``tests/fixtures/`` (they must load forever).
* A file of a newer version than this program reads is refused with the code
  ``newer_version`` (never half-read).

Saving is atomic and safe with other writers (:mod:`apdesk.io.atomic`): a temp file in the same
directory, fsync, then under the file's lock a check that nobody changed the file since this project
loaded or last saved it, and ``os.replace``. When anything fails the old file is left intact; another
writer in between makes the save fail (``file_changed``) instead of overwriting its work. Reading
accepts regular files only (:mod:`apdesk.io.reading`). Saving and loading remove the temp files that
killed writers of the same file left behind.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path, PurePosixPath
from typing import Any, Callable

from apdesk.io.atomic import FileIdentity, remove_stale_temp_files, write_text_atomic
from apdesk.io.errors import FormatError
from apdesk.io.reading import read_regular_file
from apdesk.project.model import SIDES, Point, Project, ProjectError

FORMAT_NAME = "apdesk-project"
FORMAT_VERSION = 1
#: Usual file-name ending of a project file.
PROJECT_SUFFIX = ".apdesk.json"

_KNOWN_TOP = {"format", "version", "images", "points", "settings"}
#: The keys of a point this version reads; any other is kept in ``Point.extra``.
_KNOWN_POINT_KEYS = frozenset(("id", "role", "left", "right", "object", "check"))

#: ``version -> function(dict) -> dict`` upgrading a file of that version by one step.
_UPGRADES: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {}


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed in a project file")


def _parse(text: str, path: Path) -> dict[str, Any]:
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        hint = ""
        if exc.pos == 0 and text.lstrip().lower().startswith("id,"):
            hint = " (this looks like a point CSV, not a project file: give it with --points)"
        raise FormatError("bad_json", f"{path}: line {exc.lineno}, column {exc.colno}: {exc.msg}{hint}",
                          exc.lineno) from None
    except ValueError as exc:  # NaN / Infinity
        raise FormatError("bad_json", f"{path}: {exc}") from None
    except RecursionError:
        raise FormatError("bad_json", f"{path}: the JSON is nested too deeply to be a project file") from None
    if not isinstance(data, dict):
        raise FormatError("not_a_project", f"{path}: not an apdesk project (the top level is not a JSON object)")
    return data


def _check_header(data: dict[str, Any], path: Path) -> int:
    if data.get("format") != FORMAT_NAME:
        raise FormatError("not_a_project", f"{path}: not an apdesk project (\"format\" is {data.get('format')!r}, "
                                           f"expected {FORMAT_NAME!r})")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise FormatError("bad_version", f"{path}: \"version\" must be a positive integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise FormatError("newer_version", f"{path}: written by a newer apdesk (project format version {version}); "
                                           f"this apdesk reads up to version {FORMAT_VERSION} — please update apdesk")
    return version


def _upgrade(data: dict[str, Any], version: int) -> dict[str, Any]:
    while version < FORMAT_VERSION:
        data = _UPGRADES[version](data)
        version += 1
        data["version"] = version
    return data


def _image_path(value: Any, base: Path, side: str, path: Path) -> Path | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip():
        raise FormatError("bad_image_path", f"{path}: images.{side} must be a path string or null, got {value!r}")
    p = Path(value)
    return Path(os.path.normpath(p if p.is_absolute() else base / p))


def _finite_numbers(values: list[Any]) -> tuple[float, ...] | None:
    """The values as finite floats, ``None`` when one is not a number, huge (``1e400``) or not finite."""
    floats = []
    for v in values:  # one pass: this runs for every coordinate of every point
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        try:
            value = float(v)
        except OverflowError:  # an integer literal beyond the float range
            return None
        if not math.isfinite(value):
            return None
        floats.append(value)
    return tuple(floats)


def _xy(value: Any, index: int, pid: str, side: str, path: Path) -> Any:
    if value is None:
        return None
    xy = _finite_numbers(value) if isinstance(value, list) and len(value) == 2 else None
    if xy is None:
        raise FormatError("bad_coordinate", f"{path}: {_where(index, pid)}.{side} must be [x, y] (finite numbers) "
                                            f"or null, got {_short_repr(value)}")
    return xy


def _short_repr(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _point(item: Any, index: int, path: Path) -> Point:
    if not isinstance(item, dict):
        raise FormatError("bad_point", f"{path}: points[{index}] is not an object")
    pid = item.get("id")
    if isinstance(pid, (int, float)) and not isinstance(pid, bool):
        pid = str(pid)
    if not isinstance(pid, str):
        raise FormatError("bad_id", f"{path}: points[{index}].id must be a string, got {pid!r}")
    role = item.get("role")
    if role is not None and not isinstance(role, str):
        raise FormatError("bad_role", f"{path}: {_where(index, pid)}.role must be a string or null")
    obj = item.get("object")
    if obj is not None:
        xyz = _finite_numbers(obj) if isinstance(obj, list) and len(obj) == 3 else None
        if xyz is None:
            raise FormatError("bad_coordinate", f"{path}: {_where(index, pid)}.object must be [X, Y, Z] (finite "
                                                f"numbers) or null")
        obj = xyz
    check = item.get("check", False)
    if not isinstance(check, bool):
        raise FormatError("bad_flag", f"{path}: {_where(index, pid)}.check must be true or false")
    extra = {k: v for k, v in item.items() if k not in _KNOWN_POINT_KEYS}
    return Point(id=pid, role=role or None, left=_xy(item.get("left"), index, pid, "left", path),
                 right=_xy(item.get("right"), index, pid, "right", path), object_xyz=obj, check=check, extra=extra)


def _where(index: int, pid: str) -> str:
    return f"points[{index}] (id {pid!r})"


def project_from_dict(data: dict[str, Any], path: Path) -> Project:
    """Build a :class:`Project` from a parsed (and upgraded) project dict; ``path`` locates the images."""
    base = path.parent
    images = data.get("images", {}) or {}
    if not isinstance(images, dict):
        raise FormatError("bad_images", f"{path}: \"images\" must be an object with \"left\" and \"right\"")
    settings = data.get("settings", {}) or {}
    if not isinstance(settings, dict):
        raise FormatError("bad_settings", f"{path}: \"settings\" must be an object")
    raw_points = data.get("points", []) or []
    if not isinstance(raw_points, list):
        raise FormatError("bad_points", f"{path}: \"points\" must be a list")

    project = Project()
    for index, item in enumerate(raw_points):  # one add each, O(1): loading n points is O(n)
        point = _point(item, index, path)
        try:
            project.add_point(point)
        except ProjectError as exc:
            raise FormatError(exc.code, f"{path}: points[{index}]: {exc.message}") from None
    for side in SIDES:
        project.images[side] = _image_path(images.get(side), base, side, path)
    project.settings = dict(settings)
    project.extra_sections = {k: v for k, v in data.items() if k not in _KNOWN_TOP}
    project.path = path
    return project


def load_project(path: str | os.PathLike) -> Project:
    """Load a project file of any version up to :data:`FORMAT_VERSION`.

    Parameters
    ----------
    path : path-like
        The project file.

    Returns
    -------
    Project
        With absolute image paths, ``project.path`` set, unknown top-level sections in
        ``project.extra_sections``, the identity of the file read in ``project.file_states``
        (the next :func:`save_project` to this path checks it).

    Raises
    ------
    FormatError
        ``file_not_found``, ``unreadable_file`` (also: not a regular file — a FIFO, a device —
        refused before it is opened; a loop of symbolic links), ``file_too_large``, ``bad_encoding``,
        ``bad_json`` (with line and column), ``not_a_project``, ``bad_version``, ``newer_version``,
        and the point codes of the model (``duplicate_id``, ``duplicate_role``, ``bad_role``,
        ``bad_coordinate``, ...).
    """
    path = Path(path)
    raw, status = read_regular_file(path)
    remove_stale_temp_files(path)
    if not raw.strip():
        raise FormatError("empty_file", f"{path}: the file is empty")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise FormatError("bad_encoding", f"{path}: not UTF-8 text") from None
    data = _parse(text, path)
    version = _check_header(data, path)
    project = project_from_dict(_upgrade(data, version), path.absolute())
    project.file_states[_state_key(path)] = FileIdentity.from_stat(status)
    return project


def _state_key(path: Path) -> Path:
    """The key of a file in ``Project.file_states``: links resolved, so that every spelling of it agrees."""
    return Path(os.path.realpath(path))


def _relative_image_path(image: Path | None, base: Path) -> str | None:
    if image is None:
        return None
    image = Path(image).absolute()
    try:
        rel = os.path.relpath(image, base)
    except ValueError:  # another drive (Windows)
        return image.as_posix()
    return PurePosixPath(*Path(rel).parts).as_posix()


def project_to_dict(project: Project, path: Path) -> dict[str, Any]:
    """The JSON-ready dict of ``project`` as if saved to ``path`` (image paths relative to it)."""
    base = path.absolute().parent
    points = []
    for p in project.points:
        item: dict[str, Any] = {"id": p.id, "role": p.role,
                                "left": list(p.left) if p.left is not None else None,
                                "right": list(p.right) if p.right is not None else None}
        if p.object_xyz is not None:
            item["object"] = list(p.object_xyz)
        if p.check:
            item["check"] = True
        for key, value in p.extra.items():
            if key not in _KNOWN_POINT_KEYS:
                item[key] = value
        points.append(item)
    data: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "images": {side: _relative_image_path(project.images.get(side), base) for side in SIDES},
        "points": points,
        "settings": project.settings,
    }
    for key, value in project.extra_sections.items():
        if key not in _KNOWN_TOP:
            data[key] = value
    return data


def _check_finite(obj: Any, where: str) -> None:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise FormatError("unserialisable", f"{where} is {obj}, which a project file cannot hold")
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_finite(v, f"{where}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{where}[{i}]")


def project_json_text(project: Project, path: str | os.PathLike) -> str:
    """The file text :func:`save_project` writes (indented JSON, one point per line, LF)."""
    data = project_to_dict(project, Path(path))
    _check_finite(data, "project")
    try:
        head = {k: v for k, v in data.items() if k != "points"}
        text = json.dumps(head, indent=2, ensure_ascii=False, allow_nan=False)
        rows = ",\n".join("    " + json.dumps(p, ensure_ascii=False, allow_nan=False) for p in data["points"])
    except (TypeError, ValueError) as exc:
        raise FormatError("unserialisable", f"the project cannot be written as JSON: {exc}") from None
    points_block = '  "points": [\n' + rows + "\n  ]" if rows else '  "points": []'
    # the points go last, one per line, so that diffs of a project file stay readable
    head_lines = text.rstrip("}").rstrip()
    return head_lines + ",\n" + points_block + "\n}\n"


def save_project(project: Project, path: str | os.PathLike, *, replace_changed: bool = False) -> None:
    """Save ``project`` to ``path`` atomically and set ``project.path``.

    The file is first written completely to a temp file in the same directory, flushed
    and fsynced, then renamed over ``path``; on any failure the old file is intact.

    When this project was loaded from ``path`` or last saved there, the save goes through only
    if the file is still the one it read or wrote (identity in ``project.file_states``, compared
    under the file's lock right before the rename, see :mod:`apdesk.io.atomic`): a save of
    another process, or an edit by another program, in between makes this save fail with
    ``file_changed`` instead of silently overwriting that work. Saving to any other path
    (Save As, a new file) replaces what is there.

    Parameters
    ----------
    project : Project
    path : path-like
    replace_changed : bool
        Write even when the file changed since (the user chose to overwrite the other version).

    Raises
    ------
    ConcurrentWriteError
        (a :class:`FormatError`) ``file_changed``: another writer changed the file since this
        project read or wrote it; ``file_locked``: another process's save of the file does not
        end. Nothing was written; the caller may offer Save As.
    FormatError
        ``unserialisable`` (a setting that is not JSON, a NaN), ``unwritable_file``.
    """
    path = Path(path)
    text = project_json_text(project, path)
    key = _state_key(path)
    expected = None if replace_changed else project.file_states.get(key)
    try:
        written = write_text_atomic(path, text, expected=expected)
    except OSError as exc:
        raise FormatError("unwritable_file", f"{path}: cannot be written ({exc.strerror or exc})") from None
    project.file_states[_state_key(path)] = written
    project.path = path.absolute()
