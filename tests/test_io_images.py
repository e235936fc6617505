"""Image loading: exact pixels in RGB order for 8/16-bit grey/colour, header-only sizes, clear errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import tifffile

from apdesk.io import ImageError
from apdesk.io import images as images_module
from apdesk.io.images import image_size, load_image


def _rgb(shape, dtype, seed=0):
    return np.random.default_rng(seed).integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)


def _write_cv(path, rgb_or_grey):
    img = rgb_or_grey if rgb_or_grey.ndim == 2 else rgb_or_grey[..., ::-1]  # OpenCV writes BGR(A)
    if rgb_or_grey.ndim == 3 and rgb_or_grey.shape[2] == 4:
        img = rgb_or_grey[..., [2, 1, 0, 3]]
    ok, buf = cv2.imencode(path.suffix, img)
    assert ok
    buf.tofile(path)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [None, 3, 4])
@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_lossless_round_trip_rgb_order(tmp_path, dtype, channels, suffix):
    shape = (13, 21) if channels is None else (13, 21, channels)
    pixels = _rgb(shape, dtype)
    path = tmp_path / f"bild_ü_{channels}{suffix}"  # non-ASCII path
    if suffix == ".png":
        _write_cv(path, pixels)
    else:
        tifffile.imwrite(path, pixels, photometric="minisblack" if channels is None else "rgb")
    out = load_image(path)
    assert out.dtype == dtype
    expected = pixels if channels is None else pixels[..., :3]  # alpha dropped
    np.testing.assert_array_equal(out, expected)
    assert image_size(path) == (21, 13)


def test_colour_order_is_rgb_for_a_pure_red_jpeg(tmp_path):
    red = np.zeros((16, 16, 3), np.uint8)
    red[..., 0] = 255
    path = tmp_path / "red.jpg"
    _write_cv(path, red)
    out = load_image(path)
    assert out.shape == (16, 16, 3) and out[..., 0].min() > 240 and out[..., 2].max() < 15
    assert image_size(path) == (16, 16)


@pytest.mark.parametrize("suffix", [".jpg", ".png", ".tif"])
def test_truncated_file_is_an_image_error(tmp_path, suffix):
    path = tmp_path / f"full{suffix}"
    pixels = _rgb((64, 64, 3), np.uint8)
    if suffix == ".tif":
        tifffile.imwrite(path, pixels, photometric="rgb")
    else:
        _write_cv(path, pixels)
    data = path.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ImageError) as info:
        load_image(cut)
    assert info.value.code == "truncated_image"


def test_missing_empty_and_not_an_image(tmp_path):
    with pytest.raises(ImageError) as info:
        load_image(tmp_path / "missing.png")
    assert info.value.code == "file_not_found"
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ImageError) as info:
        load_image(tmp_path / "empty.png")
    assert info.value.code == "unsupported_image"
    (tmp_path / "notes.png").write_text("not an image at all")
    with pytest.raises(ImageError) as info:
        load_image(tmp_path / "notes.png")
    assert info.value.code == "unsupported_image"


def test_too_large_is_refused_from_the_header_without_decoding(tmp_path, monkeypatch):
    path = tmp_path / "big.png"
    _write_cv(path, _rgb((40, 50), np.uint8))

    def no_decode(*args, **kwargs):
        raise AssertionError("decoded although the header says too large")

    monkeypatch.setattr(cv2, "imdecode", no_decode)
    with pytest.raises(ImageError) as info:
        load_image(path, max_pixels=1999)
    assert info.value.code == "image_too_large" and "50 x 40" in info.value.message


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".tif", ".bmp"])
def test_image_size_reads_only_the_header(tmp_path, monkeypatch, suffix):
    path = tmp_path / f"x{suffix}"
    pixels = _rgb((37, 53, 3), np.uint8)
    if suffix == ".tif":
        tifffile.imwrite(path, pixels, photometric="rgb")
    else:
        _write_cv(path, pixels)

    def no_decode(*args, **kwargs):
        raise AssertionError("pixels decoded")

    monkeypatch.setattr(cv2, "imdecode", no_decode)
    monkeypatch.setattr(images_module, "load_image", no_decode)
    monkeypatch.setattr(tifffile.TiffPage, "asarray", no_decode)
    assert image_size(path) == (53, 37)


def test_jpeg_size_of_the_bundled_merton_photograph():
    from apdesk.demo.resources import resources_dir

    path = resources_dir() / "merton" / "001.jpg"
    assert image_size(path) == (1024, 768)
    assert load_image(path).shape == (768, 1024, 3)
