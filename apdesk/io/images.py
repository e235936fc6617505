"""Image loading for measurement: exact pixels, no surprises.

* :func:`load_image` returns ``uint8`` or ``uint16`` pixels, grey ``(H, W)`` or colour
  ``(H, W, 3)`` in **RGB** order; an alpha channel is dropped. Files are read with
  ``np.fromfile`` + ``cv2.imdecode`` (so non-ASCII paths work on every platform),
  TIFF with :mod:`tifffile` (first page). EXIF orientation is *not* applied: the
  measured pixel grid is the stored one (pixel convention:
  :mod:`apdesk.core.conventions`).
* :func:`image_size` reads only the header (PNG IHDR, JPEG SOF, BMP header, TIFF
  page shape), so e.g. ``apdesk export --homographies-only`` never decodes pixels.
* Every problem is an :class:`apdesk.io.ImageError` with a code: ``file_not_found``,
  ``unreadable_file``, ``unsupported_image``, ``truncated_image``, ``image_too_large``,
  ``unsupported_dtype``.
"""

from __future__ import annotations

import logging
import os
import struct
from pathlib import Path

import numpy as np

from apdesk.io.errors import ImageError

logger = logging.getLogger(__name__)

#: Largest image accepted, in pixels (checked from the header before decoding).
#: 600 MP covers a 24k x 24k scan; beyond, decoding would take gigabytes of memory.
MAX_IMAGE_PIXELS = 600_000_000

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
_TIFF_MAGIC = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


def _kind(head: bytes) -> str | None:
    if head.startswith(_PNG_SIGNATURE):
        return "png"
    if head.startswith(b"\xff\xd8"):
        return "jpeg"
    if head[:4] in _TIFF_MAGIC:
        return "tiff"
    if head.startswith(b"BM"):
        return "bmp"
    return None


def _open_check(path: Path) -> None:
    if not path.exists():
        raise ImageError("file_not_found", f"{path}: no such image file")
    if path.is_dir():
        raise ImageError("unreadable_file", f"{path}: is a directory, not an image")
    if not path.is_file():  # a FIFO would block, /dev/zero never end
        raise ImageError("unreadable_file", f"{path}: is not a regular file (a device or pipe?), not an image")


def _read_head(path: Path, n: int = 64) -> bytes:
    _open_check(path)
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError as exc:
        raise ImageError("unreadable_file", f"{path}: cannot be read ({exc.strerror or exc})") from None


def _png_size(path: Path, head: bytes) -> tuple[int, int]:
    if len(head) < 24 or head[12:16] != b"IHDR":
        raise ImageError("truncated_image", f"{path}: PNG header is incomplete or damaged")
    width, height = struct.unpack(">II", head[16:24])
    return width, height


def _jpeg_size(path: Path) -> tuple[int, int]:
    """Walk the JPEG marker segments up to the first SOFn (frame header)."""
    with open(path, "rb") as fh:
        fh.seek(2)
        while True:
            byte = fh.read(1)
            while byte and byte != b"\xff":  # tolerate garbage between segments
                byte = fh.read(1)
            while byte == b"\xff":  # fill bytes
                byte = fh.read(1)
            if not byte:
                break
            marker = byte[0]
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # no length field
                continue
            if marker == 0xD9:
                break
            length_bytes = fh.read(2)
            if len(length_bytes) < 2:
                break
            (length,) = struct.unpack(">H", length_bytes)
            if marker in _JPEG_SOF:
                frame = fh.read(5)
                if len(frame) < 5:
                    break
                _precision, height, width = struct.unpack(">BHH", frame)
                return width, height
            fh.seek(length - 2, os.SEEK_CUR)
    raise ImageError("truncated_image", f"{path}: JPEG has no frame header (truncated or damaged)")


def _tiff_size(path: Path) -> tuple[int, int]:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            return int(page.imagewidth), int(page.imagelength)
    except Exception as exc:  # tifffile raises several kinds for damaged files
        raise ImageError("truncated_image", f"{path}: TIFF header cannot be read ({exc})") from None


def _bmp_size(path: Path, head: bytes) -> tuple[int, int]:
    if len(head) < 26:
        raise ImageError("truncated_image", f"{path}: BMP header is incomplete")
    (header_size,) = struct.unpack("<I", head[14:18])
    if header_size == 12:  # OS/2 BITMAPCOREHEADER
        width, height = struct.unpack("<HH", head[18:22])
    else:
        width, height = struct.unpack("<ii", head[18:26])
    return abs(width), abs(height)


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """Width and height of an image in pixels, from its header where possible.

    Parameters
    ----------
    path : path-like
        PNG, JPEG, TIFF and BMP are read from the header only; any other format
        OpenCV can read is decoded (slow path).

    Returns
    -------
    (width, height) : tuple of int

    Raises
    ------
    ImageError
        Missing, unreadable, or a damaged header.
    """
    path = Path(path)
    head = _read_head(path)
    kind = _kind(head)
    try:
        if kind == "png":
            return _png_size(path, head)
        if kind == "jpeg":
            return _jpeg_size(path)
        if kind == "tiff":
            return _tiff_size(path)
        if kind == "bmp":
            return _bmp_size(path, head)
    except OSError as exc:
        raise ImageError("unreadable_file", f"{path}: cannot be read ({exc.strerror or exc})") from None
    image = load_image(path)
    return int(image.shape[1]), int(image.shape[0])


def _check_complete(path: Path, data: np.ndarray, kind: str | None) -> None:
    """Refuse truncated files that decoders would silently fill with grey."""
    tail = data[-4096:].tobytes()
    if kind == "jpeg" and b"\xff\xd9" not in tail:
        raise ImageError("truncated_image", f"{path}: the JPEG file is truncated (no end-of-image marker)")
    if kind == "png" and b"IEND" not in tail[-64:]:
        raise ImageError("truncated_image", f"{path}: the PNG file is truncated (no IEND chunk)")


def _to_rgb(image: np.ndarray, bgr: bool) -> np.ndarray:
    """Grey ``(H, W)`` or RGB ``(H, W, 3)``, contiguous; alpha and extra channels dropped.

    Colour goes through ``cv2.cvtColor`` (one pass, 8- and 16-bit) instead of a reversed
    view plus a copy (about 0.5 s less for a 30 MP photograph).
    """
    if image.ndim == 3:
        channels = image.shape[2]
        if channels in (1, 2):  # grey (+ alpha)
            image = image[:, :, 0]
        elif channels in (3, 4) and image.dtype in (np.uint8, np.uint16):
            import cv2

            if channels == 3:
                code = cv2.COLOR_BGR2RGB if bgr else None
            else:
                code = cv2.COLOR_BGRA2RGB if bgr else cv2.COLOR_RGBA2RGB
            if code is not None:
                return cv2.cvtColor(np.ascontiguousarray(image), code)
        elif channels >= 3:
            image = image[:, :, :3]
            if bgr:
                image = image[:, :, ::-1]
    elif image.ndim != 2:
        raise ImageError("unsupported_image", f"image has {image.ndim} dimensions; expected a single 2-D image")
    return np.ascontiguousarray(image)


def _to_supported_dtype(path: Path, image: np.ndarray) -> np.ndarray:
    if image.dtype in (np.uint8, np.uint16):
        return image
    if image.dtype == np.bool_:
        return image.astype(np.uint8) * np.uint8(255)
    raise ImageError("unsupported_dtype", f"{path}: pixels of type {image.dtype} are not supported "
                                          f"(apdesk measures 8- or 16-bit images)")


def load_image(path: str | os.PathLike, max_pixels: int = MAX_IMAGE_PIXELS) -> np.ndarray:
    """Load an image for measuring.

    Parameters
    ----------
    path : path-like
        Any format OpenCV decodes (PNG, JPEG, BMP, ...) or TIFF (via tifffile, first page).
    max_pixels : int
        Refuse images with more pixels than this (checked from the header first).

    Returns
    -------
    ndarray
        ``uint8`` or ``uint16``; ``(H, W)`` grey or ``(H, W, 3)`` RGB. Alpha is dropped.

    Raises
    ------
    ImageError
        ``file_not_found``, ``unreadable_file``, ``unsupported_image`` (not an image),
        ``truncated_image``, ``image_too_large``, ``unsupported_dtype``.
    """
    import cv2

    path = Path(path)
    head = _read_head(path)
    if not head:
        raise ImageError("unsupported_image", f"{path}: the file is empty")
    kind = _kind(head)
    if kind is not None:
        width, height = image_size(path)
        if width <= 0 or height <= 0:
            raise ImageError("unsupported_image", f"{path}: the header gives an empty image ({width} x {height})")
        if width * height > max_pixels:
            raise ImageError("image_too_large", f"{path}: {width} x {height} pixels exceeds the limit of "
                                                f"{max_pixels / 1e6:.0f} megapixels")
    if kind == "tiff":
        return _loaded(path, _load_tiff(path), "tifffile")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except (OSError, ValueError) as exc:
        raise ImageError("unreadable_file", f"{path}: cannot be read ({exc})") from None
    _check_complete(path, data, kind)
    try:
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise ImageError("unsupported_image", f"{path}: cannot be decoded ({str(exc).strip().splitlines()[-1]})") \
            from None
    if image is None:
        if kind is None:
            raise ImageError("unsupported_image", f"{path}: not an image file OpenCV can read")
        raise ImageError("truncated_image", f"{path}: the {kind.upper()} data is damaged and cannot be decoded")
    if kind is None and image.shape[0] * image.shape[1] > max_pixels:
        raise ImageError("image_too_large", f"{path}: {image.shape[1]} x {image.shape[0]} pixels exceeds the limit")
    return _loaded(path, _to_rgb(_to_supported_dtype(path, image), bgr=True), "OpenCV")


def _loaded(path: Path, image: np.ndarray, decoder: str) -> np.ndarray:
    """``image`` as loaded from ``path``, logged (size, type, decoder)."""
    logger.info("loaded %s: %d x %d %s %s (%s)", path, image.shape[1], image.shape[0],
                "RGB" if image.ndim == 3 else "grey", image.dtype, decoder)
    return image


def _load_tiff(path: Path) -> np.ndarray:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            image = page.asarray()
            photometric = getattr(page.photometric, "name", str(page.photometric))
    except ImageError:
        raise
    except Exception as exc:
        if _missing_codec(exc):
            # LZW / JPEG / PackBits TIFFs (OpenCV's and most scanners' default) need the optional imagecodecs
            # package in tifffile; OpenCV's libtiff decodes them
            logger.debug("%s: tifffile cannot decode it (%s); trying OpenCV", path, exc)
            image = _decode_tiff_with_opencv(path)
            if image is not None:
                return image
            if "imagecodecs" in str(exc):
                raise ImageError("unsupported_image", f"{path}: the TIFF compression is not supported ({exc})") \
                    from None
        raise ImageError("truncated_image", f"{path}: the TIFF cannot be decoded ({exc})") from None
    image = _to_supported_dtype(path, np.asarray(image))
    if photometric == "MINISWHITE" and image.ndim == 2:
        image = np.iinfo(image.dtype).max - image
    if image.ndim == 3 and image.shape[0] in (3, 4) and image.shape[2] not in (3, 4):  # planar RGB
        image = np.moveaxis(image, 0, -1)
    return _to_rgb(image, bgr=False)


def _missing_codec(exc: Exception) -> bool:
    """tifffile failed for want of a codec (not because the file is damaged)."""
    text = str(exc)
    return isinstance(exc, (KeyError, ImportError, NotImplementedError)) or "imagecodecs" in text


def _decode_tiff_with_opencv(path: Path) -> np.ndarray | None:
    """The first page decoded by OpenCV's libtiff (RGB / grey, 8 / 16 bit), ``None`` when it cannot."""
    import cv2

    try:
        image = cv2.imdecode(np.fromfile(path, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except (cv2.error, OSError, ValueError):
        return None
    if image is None:
        return None
    return _to_rgb(_to_supported_dtype(path, image), bgr=True)
