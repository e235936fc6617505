"""Writing the products of a normal-case export into one directory, all-or-nothing.

:class:`OutputSet` writes every file under a temporary name inside the output directory and renames them all to
their final names only at :meth:`OutputSet.commit` (``normal_case.json`` last, so its presence marks a complete
export). On any failure or cancellation the temporary files are removed; files already in the directory under
the final names are untouched until the commit replaces them. Only fixed plain file names are written, so
nothing outside the directory is ever touched.

:func:`export_normal_case_pair` is the whole export used by the CLI, the GUI worker and the benchmark.
"""

from __future__ import annotations

import json
import os
import secrets
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable

import cv2
import numpy as np

from apdesk.errors import ApdeskError
from apdesk.export.anaglyph import anaglyph, side_by_side
from apdesk.export.normal_case_pair import NormalCasePair
from apdesk.export.resample import ExportCancelled, warp_to_normal_case

#: PNG compression level of every exported PNG (zlib 0-9; 1 = fast, as the benchmark baseline).
PNG_COMPRESSION = 1

IMAGE_FORMATS = ("png", "tif")

NORMAL_CASE_JSON = "normal_case.json"


class ExportError(ApdeskError):
    """A product could not be written (disk full, permission, bad directory); ``code`` names the class."""


def output_names(fmt: str = "png", with_side_by_side: bool = False, homographies_only: bool = False) -> list[str]:
    """The file names an export writes, in commit order (the JSON last)."""
    if homographies_only:
        return [NORMAL_CASE_JSON]
    names = [f"left_normal.{fmt}", f"right_normal.{fmt}", "anaglyph.png"]
    if with_side_by_side:
        names.append(f"side_by_side.{fmt}")
    return names + [NORMAL_CASE_JSON]


class OutputSet:
    """A group of files written into ``directory`` that appear together or not at all.

    Use as a context manager: leaving the block with an exception removes every temporary file;
    call :meth:`commit` at the end of a successful block.
    """

    def __init__(self, directory: str | os.PathLike):
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ExportError("bad_output", f"{self.directory}: exists and is not a directory")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ExportError("bad_output", f"{self.directory}: cannot create the output directory "
                                            f"({exc.strerror or exc})") from None
        try:  # a read-only directory is named now, before any work, not as a hidden temporary file later
            fd, probe = tempfile.mkstemp(prefix=".apdesk-write-test-", dir=self.directory)
            os.close(fd)
            os.unlink(probe)
        except OSError as exc:
            raise ExportError("bad_output", f"{self.directory}: cannot write into the output directory "
                                            f"({exc.strerror or exc})") from None
        self._token = secrets.token_hex(4)
        self._pending: dict[str, Path] = {}
        self.committed: list[Path] = []

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None or self._pending:
            self.abort()

    def final_path(self, name: str) -> Path:
        if not name or os.sep in name or (os.altsep and os.altsep in name) or name in (".", ".."):
            raise ValueError(f"not a plain file name: {name!r}")
        return self.directory / name

    def temp_path(self, name: str) -> Path:
        """A temporary path in the directory; it keeps the extension (OpenCV picks the encoder by it)."""
        final = self.final_path(name)
        return final.with_name(f".{final.stem}.partial-{self._token}{final.suffix}")

    def write_image(self, name: str, image: np.ndarray, bgr: bool = False) -> None:
        """Write an image (RGB order unless ``bgr``); PNG with :data:`PNG_COMPRESSION`."""
        tmp = self.temp_path(name)
        self._pending[name] = tmp
        colour = image.ndim == 3 and image.shape[2] == 3
        if tmp.suffix in (".tif", ".tiff"):
            # tifffile with deflate: readable without extra codecs (OpenCV would write LZW)
            _encode_tiff(tmp, image[..., ::-1] if colour and bgr else image)
            return
        if colour and not bgr:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        _encode_to_file(tmp, image, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])

    def write_json(self, name: str, obj: Any) -> None:
        tmp = self.temp_path(name)
        self._pending[name] = tmp
        text = json.dumps(obj, indent=1, allow_nan=False) + "\n"
        try:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise ExportError("write_failed", f"{tmp}: cannot be written ({exc.strerror or exc})") from None

    def backup_path(self, name: str) -> Path:
        """Where the previous file of that name waits during :meth:`commit` (restored if the commit fails)."""
        final = self.final_path(name)
        return final.with_name(f".{final.stem}.previous-{self._token}{final.suffix}")

    def commit(self, order: Iterable[str] | None = None) -> list[Path]:
        """Rename all temporary files to their final names (``order`` first, the rest after, JSON last).

        All or nothing: files already under the final names are first moved aside; if any rename fails they
        are put back, the new files removed, and :class:`ExportError` is raised — never a mix of old and new
        files next to a ``normal_case.json`` that looks complete.
        """
        names = list(order) if order is not None else []
        names += [n for n in self._pending if n not in names]
        names.sort(key=lambda n: n == NORMAL_CASE_JSON)
        for name in names:
            if self.final_path(name).is_dir():
                raise ExportError("bad_output", f"{self.final_path(name)}: is a directory; remove it or choose "
                                                f"another output directory")
        moved_aside: list[str] = []
        renamed: list[str] = []
        current = self.directory
        try:
            for name in names:
                current = final = self.final_path(name)
                if final.exists() or final.is_symlink():
                    os.replace(final, self.backup_path(name))
                    moved_aside.append(name)
            for name in names:
                current = self.final_path(name)
                os.replace(self._pending[name], current)
                renamed.append(name)
        except OSError as exc:
            for name in renamed:
                _unlink_quietly(self.final_path(name))
                self._pending.pop(name, None)
            for name in moved_aside:
                try:
                    os.replace(self.backup_path(name), self.final_path(name))
                except OSError:
                    pass
            raise ExportError("write_failed", f"{current}: cannot be written ({exc.strerror or exc}); "
                                              "the directory is as it was") from None
        for name in moved_aside:
            _unlink_quietly(self.backup_path(name))
        for name in names:
            del self._pending[name]
            self.committed.append(self.final_path(name))
        return list(self.committed)

    def abort(self) -> None:
        """Remove every temporary file not yet committed."""
        for tmp in self._pending.values():
            _unlink_quietly(tmp)
        self._pending.clear()


def _unlink_quietly(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def _encode_tiff(path: Path, image: np.ndarray) -> None:
    """Deflate-compressed TIFF (level 1), RGB or grey, 8/16 bit."""
    import tifffile

    colour = image.ndim == 3 and image.shape[2] == 3
    try:
        tifffile.imwrite(path, np.ascontiguousarray(image), photometric="rgb" if colour else "minisblack",
                         compression="zlib", compressionargs={"level": 1})
    except (OSError, ValueError) as exc:
        raise ExportError("write_failed", f"{path}: cannot be written ({exc})") from None


def _encode_to_file(path: Path, image: np.ndarray, params: list[int]) -> None:
    """``cv2.imwrite`` with a checked result (a separate function so tests can inject a failure)."""
    try:
        ok = cv2.imwrite(str(path), image, params)
    except cv2.error as exc:
        raise ExportError("write_failed", f"{path}: cannot be encoded ({exc})") from None
    if not ok:
        raise ExportError("write_failed", f"{path}: cannot be written")


def export_normal_case_pair(
    pair: NormalCasePair,
    out_dir: str | os.PathLike,
    load_left: Callable[[], np.ndarray] | None = None,
    load_right: Callable[[], np.ndarray] | None = None,
    *,
    fmt: str = "png",
    interpolation: str = "linear",
    with_side_by_side: bool = False,
    homographies_only: bool = False,
    progress: Callable[[float, str], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
    extra_json: dict[str, Any] | None = None,
) -> list[Path]:
    """Warp both images into the normal case and write all products into ``out_dir`` atomically.

    Parameters
    ----------
    pair : NormalCasePair
        A verified pair (``bool(pair)`` must be True).
    out_dir : path-like
        Created if missing; an existing directory is written into.
    load_left, load_right : callable() -> ndarray, optional
        Load the input images (RGB or grey, uint8/uint16) when needed; not called with ``homographies_only``.
        The left image is released before the right one is loaded.
    fmt : {"png", "tif"}
        Format of the normal-case images (the anaglyph is always PNG).
    interpolation : {"linear", "cubic", "lanczos"}
    with_side_by_side : bool
        Also write ``side_by_side.<fmt>``.
    homographies_only : bool
        Write only ``normal_case.json``.
    progress : callable(fraction, message), optional
    cancelled : callable() -> bool, optional
        Checked between strips; cancellation raises :class:`apdesk.export.resample.ExportCancelled` and leaves
        no new file behind.
    extra_json : dict, optional
        Merged into ``normal_case.json``.

    Returns
    -------
    list of Path
        The files written, in commit order.
    """
    if not pair:
        raise ExportError(pair.error_code or "bad_pair", pair.error_message or "the normal case failed its checks")
    if fmt not in IMAGE_FORMATS:
        raise ExportError("bad_format", f"format must be one of {', '.join(IMAGE_FORMATS)}, got {fmt!r}")
    report = progress or (lambda fraction, message: None)
    doc = pair.to_json_dict()
    if extra_json:
        doc.update(extra_json)
    names = output_names(fmt, with_side_by_side, homographies_only)
    with OutputSet(out_dir) as outputs:
        if not homographies_only:
            if load_left is None or load_right is None:
                raise ExportError("bad_input", "the images are needed unless only the homographies are exported")
            greys, kept, colour = [], [], False
            for k, (side, load, H) in enumerate((("left", load_left, pair.H_left), ("right", load_right, pair.H_right))):
                report(0.45 * k, f"reading the {side} image")
                image = load()
                base = 0.45 * k + 0.05
                out = warp_to_normal_case(image, H, pair.output_size, interpolation,
                                          progress=lambda f, b=base, s=side: report(b + 0.25 * f, f"warping the {s} image"),
                                          cancelled=cancelled)
                del image
                if cancelled is not None and cancelled():
                    raise ExportCancelled("export cancelled")
                report(base + 0.27, f"writing the {side} image")
                is_colour = out.ndim == 3 and out.shape[2] == 3
                if is_colour:  # to OpenCV's order in place: no second full-size copy for writing
                    cv2.cvtColor(out, cv2.COLOR_RGB2BGR, dst=out)
                colour = colour or is_colour
                outputs.write_image(names[k], out, bgr=is_colour)
                greys.append(cv2.cvtColor(out, cv2.COLOR_BGR2GRAY) if is_colour else out)
                if with_side_by_side:
                    kept.append(out)
                del out
            report(0.9, "writing the anaglyph")
            outputs.write_image("anaglyph.png", anaglyph(greys[0], greys[1], order="BGR"), bgr=True)
            del greys
            if with_side_by_side:
                report(0.95, "writing the side-by-side image")
                outputs.write_image(names[3], side_by_side(kept[0], kept[1]), bgr=colour)
                del kept
            if cancelled is not None and cancelled():
                raise ExportCancelled("export cancelled")
        outputs.write_json(NORMAL_CASE_JSON, doc)
        written = outputs.commit(names)
    report(1.0, "done")
    return written
