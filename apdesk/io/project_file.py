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
import logging
import math
import os
from pathlib import Path, PurePosixPath
from typing import Any, Callable

from apdesk.io.atomic import FileIdentity, remove_stale_temp_files, write_text_atomic
from apdesk.io.errors import FormatError
from apdesk.io.reading import read_regular_file
from apdesk.project.block import Block, BlockImage, BlockPair, BlockPoint, block_from_project, pair_project
from apdesk.project.model import SIDES, Point, Project, ProjectError

logger = logging.getLogger(__name__)

FORMAT_NAME = "apdesk-project"
#: The newest project-file version this apdesk reads and writes: 2, block projects (:func:`load_block`).
FORMAT_VERSION = 2
#: The version of a pair project (two images): what :func:`save_project` writes, whatever :data:`FORMAT_VERSION` is.
PAIR_FORMAT_VERSION = 1
#: The version of a block project (N images, the pairs to orient).
BLOCK_FORMAT_VERSION = 2
#: Usual file-name ending of a project file.
PROJECT_SUFFIX = ".apdesk.json"

_KNOWN_TOP = {"format", "version", "images", "points", "settings"}
#: The keys of a point this version reads; any other is kept in ``Point.extra``.
_KNOWN_POINT_KEYS = frozenset(("id", "role", "left", "right", "object", "check"))

#: ``version -> function(dict) -> dict`` upgrading a file of that version by one step.
_UPGRADES: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {}


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed in a project file")


#: The json module's messages that end in "at" (the position follows in our own words), as whole sentences.
_JSON_MESSAGES = {"Unterminated string starting at": "a string starts here and is never closed",
                  "Unterminated string starting": "a string starts here and is never closed"}


def _json_problem(exc: json.JSONDecodeError, text: str) -> str:
    """The decoder's message as a sentence, and whether the file simply stops (a cut copy, a full disk)."""
    problem = _JSON_MESSAGES.get(exc.msg, exc.msg[:1].lower() + exc.msg[1:])
    if _ends_inside_json(text):
        problem += " — the file ends before the project does: it looks cut off (an interrupted copy or a full disk?)"
    return problem


def _ends_inside_json(text: str) -> bool:
    """True when the text stops inside a string or with an object/array still open."""
    depth, in_string, escaped = 0, False, False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "{[":
            depth += 1
        elif char in "}]":
            depth -= 1
    return in_string or depth > 0


def _parse(text: str, path: Path) -> dict[str, Any]:
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        hint = ""
        if exc.pos == 0 and text.lstrip().lower().startswith("id,"):
            hint = " (this looks like a point CSV, not a project file: give it with --points)"
        raise FormatError("bad_json", f"{path}: line {exc.lineno}, column {exc.colno}: {_json_problem(exc, text)}{hint}",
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
    """A pair project's dict of an older pair version, upgraded to :data:`PAIR_FORMAT_VERSION` (none so far)."""
    while version < PAIR_FORMAT_VERSION:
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


def _section(data: dict[str, Any], key: str, kind: type, what: str, path: Path) -> Any:
    """``data[key]`` (empty when absent or null), refused with ``bad_<key>`` unless it is a ``kind``."""
    value = data.get(key) or kind()
    if not isinstance(value, kind):
        raise FormatError(f"bad_{key}", f"{path}: \"{key}\" must be {what}")
    return value


def _settings_and_points(data: dict[str, Any], path: Path) -> tuple[dict[str, Any], list[Any]]:
    return _section(data, "settings", dict, "an object", path), _section(data, "points", list, "a list", path)


def project_from_dict(data: dict[str, Any], path: Path) -> Project:
    """Build a :class:`Project` from a parsed (and upgraded) project dict; ``path`` locates the images."""
    base = path.parent
    images = _section(data, "images", dict, "an object with \"left\" and \"right\"", path)
    settings, raw_points = _settings_and_points(data, path)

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
    """Load a pair project file (version 1; a block project, version 2, is refused with ``block_project``:
    :func:`load_block` or :func:`load_document` read it).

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
    data, status = _read_project_dict(path)
    version = data["version"]
    if version == BLOCK_FORMAT_VERSION:
        raise FormatError("block_project", f"{path}: a block project ({_block_summary(data)}), not one pair: open it "
                                           f"in the window, or give it to apdesk solve or apdesk batch")
    project = project_from_dict(_upgrade(data, version), path.absolute())
    project.file_states[_state_key(path)] = FileIdentity.from_stat(status)
    return project


def _read_project_dict(path: Path) -> tuple[dict[str, Any], os.stat_result]:
    """The parsed dict of a project file of any version (header checked) and the file's status as read."""
    raw, status = read_regular_file(path)
    remove_stale_temp_files(path)
    if not raw.strip():
        raise FormatError("empty_file", f"{path}: the file is empty")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise FormatError("bad_encoding", f"{path}: not UTF-8 text") from None
    data = _parse(text, path)
    data["version"] = _check_header(data, path)
    logger.info("read %s (project version %s, %d bytes)", path, data["version"], len(raw))
    return data, status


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
        "version": PAIR_FORMAT_VERSION,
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
    _write_checked(project_json_text(project, path), path, project.file_states, replace_changed)
    project.path = path.absolute()


def _write_checked(text: str, path: Path, file_states: dict[Path, Any], replace_changed: bool) -> None:
    """Write ``text`` atomically to ``path`` unless the file changed since ``file_states`` saw it; record it there."""
    key = _state_key(path)
    expected = None if replace_changed else file_states.get(key)
    try:
        written = write_text_atomic(path, text, expected=expected)
    except OSError as exc:
        logger.warning("cannot write %s: %s", path, exc)
        raise FormatError("unwritable_file", f"{path}: cannot be written ({exc.strerror or exc})") from None
    file_states[key] = written
    logger.info("saved %s (%d characters)", path, len(text))


# ---- block projects (version 2) -------------------------------------------------------------------------------
#
# Layout (version 2)::
#
#     {
#       "format": "apdesk-project",
#       "version": 2,
#       "images": [{"id": "001", "path": "images/001.png"}, {"id": "002", "path": "images/002.png"}, ...],
#       "pairs": [{"left": "001", "right": "002"},
#                 {"left": "002", "right": "003", "basic": {"G0": "17", "G3": null}, "settings": {...}}, ...],
#       "settings": {...},
#       "points": [
#         {"id": "1", "role": "G0", "xy": {"001": [x, y], "002": [x, y], "003": [x, y]}},
#         {"id": "7", "role": null, "xy": {"002": [x, y]}, "object": [X, Y, Z], "check": true}
#       ]
#     }
#
# * ``images``: the block's photographs in order, each an id (unique, non-empty) and a path (relative to the file,
#   or null); ``pairs``: the pairs to orient, by image id, with the pair's own basic points (``basic``: role ->
#   point id or null, overriding the block's) and settings over the block's (both optional).
# * A point's ``xy`` maps image ids to pixel positions: one id is one object point, measured in any number of
#   images. ``role``, ``object``, ``check`` as in version 1.
# * Unknown top-level sections and unknown keys of a point, an image or a pair are kept and written back.
# * A block read from a version-1 file is saved as version 1 as long as it uses no block feature
#   (:meth:`apdesk.project.block.Block.uses_block_features`): two images, the one plain pair.

_KNOWN_BLOCK_TOP = {"format", "version", "images", "pairs", "points", "settings"}
_KNOWN_BLOCK_POINT_KEYS = frozenset(("id", "role", "xy", "object", "check"))
_KNOWN_IMAGE_KEYS = frozenset(("id", "path"))
_KNOWN_PAIR_KEYS = frozenset(("left", "right", "basic", "settings"))


def _block_summary(data: dict[str, Any]) -> str:
    images, pairs = data.get("images"), data.get("pairs")
    n_images = len(images) if isinstance(images, list) else 0
    n_pairs = len(pairs) if isinstance(pairs, list) else 0
    return f"{n_images} image{'' if n_images == 1 else 's'}, {n_pairs} pair{'' if n_pairs == 1 else 's'}"


def _block_image(item: Any, index: int, base: Path, path: Path) -> BlockImage:
    if not isinstance(item, dict):
        raise FormatError("bad_image", f"{path}: images[{index}] is not an object with \"id\" and \"path\"")
    image_id = item.get("id")
    if not isinstance(image_id, str) or not image_id.strip():
        raise FormatError("bad_image_id", f"{path}: images[{index}].id must be a non-empty string, got "
                                          f"{_short_repr(image_id)}")
    raw_path = item.get("path")
    if raw_path is not None and (not isinstance(raw_path, str) or not raw_path.strip()):
        raise FormatError("bad_image_path", f"{path}: images[{index}].path must be a path string or null, got "
                                            f"{_short_repr(raw_path)}")
    image_path = _image_path(raw_path, base, "", path)
    return BlockImage(image_id, image_path, {k: v for k, v in item.items() if k not in _KNOWN_IMAGE_KEYS})


def _block_point(item: Any, index: int, path: Path) -> BlockPoint:
    if not isinstance(item, dict):
        raise FormatError("bad_point", f"{path}: points[{index}] is not an object")
    if "left" in item or "right" in item:
        raise FormatError("bad_point", f"{path}: {_where(index, str(item.get('id')))} has \"left\"/\"right\": a block "
                                       f"project measures a point in images by id (\"xy\": {{\"IMAGE\": [x, y]}})")
    pair_form = _point({k: v for k, v in item.items() if k != "xy"}, index, path)  # id, role, object, check
    raw_xy = item.get("xy", {}) or {}
    if not isinstance(raw_xy, dict):
        raise FormatError("bad_coordinate", f"{path}: {_where(index, pair_form.id)}.xy must be an object "
                                            f"{{image id: [x, y]}}")
    xy = {}
    for image_id, value in raw_xy.items():
        xy_value = _xy(value, index, pair_form.id, f"xy[{image_id!r}]", path)
        if xy_value is not None:
            xy[image_id] = xy_value
    extra = {k: v for k, v in item.items() if k not in _KNOWN_BLOCK_POINT_KEYS}
    return BlockPoint(pair_form.id, pair_form.role, xy, pair_form.object_xyz, pair_form.check, extra)


def _block_pair(item: Any, index: int, path: Path) -> BlockPair:
    if not isinstance(item, dict):
        raise FormatError("bad_pair", f"{path}: pairs[{index}] is not an object with \"left\" and \"right\"")
    left, right = item.get("left"), item.get("right")
    if not isinstance(left, str) or not isinstance(right, str):
        raise FormatError("bad_pair", f"{path}: pairs[{index}] must name its \"left\" and \"right\" image ids "
                                      f"(strings), got {_short_repr(left)} and {_short_repr(right)}")
    basic = item.get("basic", {}) or {}
    if not isinstance(basic, dict) or not all(v is None or isinstance(v, str) for v in basic.values()):
        raise FormatError("bad_pair", f"{path}: pairs[{index}].basic must be an object {{\"G0\": point id or "
                                      f"null, ...}}")
    settings = item.get("settings", {}) or {}
    if not isinstance(settings, dict):
        raise FormatError("bad_settings", f"{path}: pairs[{index}].settings must be an object")
    return BlockPair(left, right, dict(basic), dict(settings),
                     {k: v for k, v in item.items() if k not in _KNOWN_PAIR_KEYS})


def block_from_dict(data: dict[str, Any], path: Path) -> Block:
    """Build a :class:`Block` from a parsed version-2 project dict; ``path`` locates the images.

    Every pair is checked to make a valid pair project (:func:`apdesk.project.block.pair_project`).
    """
    base = path.parent
    images = _section(data, "images", list, "a list of {\"id\", \"path\"} objects in a block project", path)
    pairs = _section(data, "pairs", list, "a list of {\"left\", \"right\"} objects", path)
    settings, raw_points = _settings_and_points(data, path)

    block = Block(format_version=BLOCK_FORMAT_VERSION, path=path)
    for index, item in enumerate(images):
        try:
            block.add_image(_block_image(item, index, base, path))
        except ProjectError as exc:
            raise FormatError(exc.code, f"{path}: images[{index}]: {exc.message}") from None
    for index, item in enumerate(raw_points):
        try:
            block.add_point(_block_point(item, index, path))
        except ProjectError as exc:
            raise FormatError(exc.code, f"{path}: points[{index}]: {exc.message}") from None
    for index, item in enumerate(pairs):
        try:
            block.add_pair(_block_pair(item, index, path))
        except ProjectError as exc:
            raise FormatError(exc.code, f"{path}: pairs[{index}]: {exc.message}") from None
    if len(block.images) < 2:
        raise FormatError("too_few_images", f"{path}: a block project needs two or more images, it has "
                                            f"{len(block.images)}")
    block.settings = dict(settings)
    block.extra_sections = {k: v for k, v in data.items() if k not in _KNOWN_BLOCK_TOP}
    for key in block.pair_keys:
        try:
            pair_project(block, key)
        except ProjectError as exc:
            raise FormatError(exc.code, f"{path}: pair {key[0]} – {key[1]}: {exc.message}") from None
    return block


def load_block(path: str | os.PathLike) -> Block:
    """Load a project file as a :class:`~apdesk.project.block.Block`: a block project, or a pair project.

    A version-1 (pair) project becomes a block of its two images (ids ``"left"``, ``"right"``) oriented as one pair
    (:func:`apdesk.project.block.block_from_project`), which :func:`save_block` writes back as version 1, byte for
    byte, unless block features are used. Each pair as an ordinary pair project:
    :func:`apdesk.project.block.pair_project`.

    Raises
    ------
    FormatError
        The codes of :func:`load_project`, and for a block: ``bad_images``, ``bad_image``, ``bad_image_id``,
        ``duplicate_image``, ``too_few_images``, ``bad_pairs``, ``bad_pair``, ``duplicate_pair``, ``unknown_image`` (a point or pair
        naming an image the block does not hold), ``unknown_point`` (a pair's basic point), ...; every message
        names the file and the place.
    """
    path = Path(path)
    data, status = _read_project_dict(path)
    if data["version"] == BLOCK_FORMAT_VERSION:
        block = block_from_dict(data, path.absolute())
    else:
        block = block_from_project(project_from_dict(_upgrade(data, data["version"]), path.absolute()))
    block.file_states[_state_key(path)] = FileIdentity.from_stat(status)
    return block


def save_document(document: Project | Block, path: str | os.PathLike, *, replace_changed: bool = False) -> None:
    """Save a pair project (:func:`save_project`) or a block (:func:`save_block`)."""
    if isinstance(document, Block):
        save_block(document, path, replace_changed=replace_changed)
    else:
        save_project(document, path, replace_changed=replace_changed)


def load_document(path: str | os.PathLike) -> Project | Block:
    """A pair project file as a :class:`Project`, a block project file as a :class:`Block` (one read)."""
    path = Path(path)
    data, status = _read_project_dict(path)
    if data["version"] == BLOCK_FORMAT_VERSION:
        document: Project | Block = block_from_dict(data, path.absolute())
    else:
        document = project_from_dict(_upgrade(data, data["version"]), path.absolute())
    document.file_states[_state_key(path)] = FileIdentity.from_stat(status)
    return document


def block_to_dict(block: Block, path: Path) -> dict[str, Any]:
    """The JSON-ready version-2 dict of ``block`` as if saved to ``path`` (image paths relative to it)."""
    base = path.absolute().parent
    images = [{"id": image.id, "path": _relative_image_path(image.path, base), **image.extra} for image in block.images]
    pairs = []
    for pair in block.pairs:
        item: dict[str, Any] = {"left": pair.left, "right": pair.right}
        if pair.basic:
            item["basic"] = dict(pair.basic)
        if pair.settings:
            item["settings"] = pair.settings
        item.update({k: v for k, v in pair.extra.items() if k not in _KNOWN_PAIR_KEYS})
        pairs.append(item)
    points = []
    for p in block.points:
        row: dict[str, Any] = {"id": p.id, "role": p.role, "xy": {i: list(xy) for i, xy in p.xy.items()}}
        if p.object_xyz is not None:
            row["object"] = list(p.object_xyz)
        if p.check:
            row["check"] = True
        row.update({k: v for k, v in p.extra.items() if k not in _KNOWN_BLOCK_POINT_KEYS})
        points.append(row)
    data: dict[str, Any] = {"format": FORMAT_NAME, "version": BLOCK_FORMAT_VERSION, "images": images,
                            "pairs": pairs, "settings": block.settings}
    data.update({k: v for k, v in block.extra_sections.items() if k not in _KNOWN_BLOCK_TOP})
    data["points"] = points
    return data


def _json_text_points_last(data: dict[str, Any], row_lists: tuple[str, ...], what: str) -> str:
    """Indented JSON with the lists ``row_lists`` one item per line, the ``"points"`` list last."""
    _check_finite(data, what)
    try:
        parts = []
        for key, value in data.items():
            if key in row_lists and isinstance(value, list) and value:
                rows = ",\n".join("    " + json.dumps(v, ensure_ascii=False, allow_nan=False) for v in value)
                parts.append(f"  {json.dumps(key)}: [\n{rows}\n  ]")
            else:
                text = json.dumps(value, indent=2, ensure_ascii=False, allow_nan=False).replace("\n", "\n  ")
                parts.append(f"  {json.dumps(key, ensure_ascii=False)}: {text}")
    except (TypeError, ValueError) as exc:
        raise FormatError("unserialisable", f"the {what} cannot be written as JSON: {exc}") from None
    return "{\n" + ",\n".join(parts) + "\n}\n"


def block_json_text(block: Block, path: str | os.PathLike) -> str:
    """The file text :func:`save_block` writes: version 1 for a block that is one plain pair read from version 1,
    else version 2 (indented JSON; images, pairs and points one per line, points last; LF)."""
    if block.format_version == PAIR_FORMAT_VERSION and not block.uses_block_features():
        return project_json_text(pair_project(block, block.pair_keys[0]), path)
    return _json_text_points_last(block_to_dict(block, Path(path)), ("images", "pairs", "points"), "block project")


def save_block(block: Block, path: str | os.PathLike, *, replace_changed: bool = False) -> None:
    """Save ``block`` to ``path`` atomically (as :func:`save_project`: temp file, fsync, rename; another writer in
    between refused with ``file_changed``) and set ``block.path``.

    Written as version 1 when the block came from a version-1 file and uses no block feature (the same bytes as
    the pair project), else as version 2 (:func:`block_json_text`).
    """
    path = Path(path)
    _write_checked(block_json_text(block, path), path, block.file_states, replace_changed)
    block.path = path.absolute()
