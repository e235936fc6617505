"""The manifest of a batch output folder: which pairs are done, for which inputs and settings.

``DIR/batch_manifest.json`` (written atomically after every finished pair, :func:`apdesk.io.atomic.write_text_atomic`)::

    {"format": "apdesk-batch-manifest", "version": 1,
     "pairs": {"<name>": {"key": "<sha256>", "status": "done" | "failed", "files": {"<file>": [size, mtime_ns]},
                          "error": {"code", "message"}}},
     "images": {"<path>": [size, mtime_ns, "<sha256>"]}}

The *key* of a pair (:func:`pair_key`) is a SHA-256 over everything its products depend on: the measured points
(ids, roles, coordinates, check flags), the settings, the content (SHA-256) and paths of both photographs, the
export options, the dense options (when dense products are made) and apdesk's version. A re-run skips a pair
whose recorded key is its current key, whose status is ``done`` and whose recorded files are all still there
unchanged (size and modification time); every other pair is redone. ``images`` caches the photographs' hashes by
(size, modification time) so that an unchanged photograph is not read again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import apdesk
from apdesk.export.dense import DenseOptions
from apdesk.export.pipeline import ExportInputs, ExportOptions
from apdesk.io.atomic import write_text_atomic
from apdesk.io.errors import FormatError
from apdesk.io.reading import read_regular_file

MANIFEST_NAME = "batch_manifest.json"
MANIFEST_FORMAT = "apdesk-batch-manifest"
MANIFEST_VERSION = 1

_HASH_CHUNK = 1 << 20


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of a file's content, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_HASH_CHUNK), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _file_record(path: Path) -> list[int] | None:
    try:
        status = os.stat(path)
    except OSError:
        return None
    return [int(status.st_size), int(status.st_mtime_ns)]


class Manifest:
    """The manifest of one output folder (see the module docstring); :meth:`load` it, query, record, :meth:`save`."""

    def __init__(self, out_dir: Path, pairs: dict[str, Any] | None = None, images: dict[str, Any] | None = None):
        self.out_dir = Path(out_dir)
        self.pairs: dict[str, Any] = pairs or {}
        self.images: dict[str, Any] = images or {}

    @property
    def path(self) -> Path:
        return self.out_dir / MANIFEST_NAME

    @classmethod
    def load(cls, out_dir: Path) -> "Manifest":
        """The manifest in ``out_dir`` (empty when there is none); a broken one is named, never guessed at."""
        path = Path(out_dir) / MANIFEST_NAME
        if not path.exists():
            return cls(out_dir)
        raw, _status = read_regular_file(path)
        try:
            doc = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise FormatError("bad_manifest", f"{path}: not a batch manifest (remove it to redo every pair)") \
                from None
        if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
            raise FormatError("bad_manifest", f"{path}: not a batch manifest (remove it to redo every pair)")
        if doc.get("version") != MANIFEST_VERSION:
            raise FormatError("bad_manifest", f"{path}: manifest version {doc.get('version')!r} is not "
                                              f"{MANIFEST_VERSION} (remove it to redo every pair)")
        pairs, images = doc.get("pairs"), doc.get("images")
        return cls(out_dir, pairs if isinstance(pairs, dict) else {}, images if isinstance(images, dict) else {})

    def save(self) -> None:
        """Write the manifest atomically (the folder is created when missing)."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "pairs": self.pairs, "images": self.images}
        write_text_atomic(self.path, json.dumps(doc, indent=1) + "\n")  # files in commit order

    # ---- the photographs' hashes ------------------------------------------------------------------------------
    def image_sha256(self, path: Path) -> str | None:
        """SHA-256 of a photograph, from the cache when its size and modification time are unchanged.

        ``None`` when it cannot be read: the pair is then never skipped and its export reports the error.
        """
        key = str(path)
        record = _file_record(path)
        if record is None:
            return None
        cached = self.images.get(key)
        if isinstance(cached, list) and len(cached) == 3 and cached[:2] == record:
            return str(cached[2])
        try:
            digest = file_sha256(path)
        except OSError:
            return None
        self.images[key] = [*record, digest]
        return digest

    # ---- the pairs ----------------------------------------------------------------------------------------------
    def is_done(self, name: str, key: str | None) -> bool:
        """The pair's products for ``key`` are in the folder, as recorded (size and modification time)."""
        entry = self.pairs.get(name)
        if key is None or not isinstance(entry, dict) or entry.get("status") != "done" or entry.get("key") != key:
            return False
        files = entry.get("files")
        if not isinstance(files, dict) or not files:
            return False
        folder = self.out_dir / name
        return all(_file_record(folder / file) == record for file, record in files.items())

    def record_done(self, name: str, key: str | None, files: Sequence[Path]) -> None:
        self.pairs[name] = {"key": key, "status": "done",
                            "files": {Path(f).name: _file_record(Path(f)) for f in files}}

    def record_failed(self, name: str, key: str | None, code: str, message: str) -> None:
        self.pairs[name] = {"key": key, "status": "failed", "error": {"code": code, "message": message}}


def _canonical(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return value


#: Export options recorded in a key only when they differ from their default (``True``): the key of every export
#: made before they existed is unchanged.
_RECORDED_WHEN_OFF = ("with_normal", "with_anaglyph")


def _options_record(options: Any) -> Any:
    if options is None:
        return None
    return _canonical({k: v for k, v in dataclasses.asdict(options).items()
                       if k != "protected_dirs" and not (k in _RECORDED_WHEN_OFF and v)})


def pair_key(inputs: ExportInputs, options: ExportOptions | None, image_hashes: tuple[str | None, str | None],
             dense: DenseOptions | None = None) -> str | None:
    """The content key of one pair: SHA-256 over its points, settings, photographs, the export options (``None``:
    no export) and the dense options (only when dense products are made: an export-only key is unchanged).

    ``None`` when a photograph's hash is unknown (it cannot be read): such a pair is never skipped.
    """
    if None in image_hashes:
        return None
    points = [[p.id, p.role, p.left, p.right, p.object_xyz, bool(p.check)] for p in inputs.points]
    doc = {"apdesk": apdesk.__version__, "points": points, "settings": _canonical(inputs.settings),
           "images": [[str(inputs.left_image), image_hashes[0]], [str(inputs.right_image), image_hashes[1]]],
           "options": _options_record(options)}
    if dense is not None:
        doc["dense"] = _options_record(dense)
    text = json.dumps(doc, sort_keys=True, allow_nan=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


__all__ = ["MANIFEST_NAME", "Manifest", "pair_key", "file_sha256"]
