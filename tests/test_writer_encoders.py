"""``OutputSet(encoders=N)``: images encoded by the set's threads while the caller goes on — the same bytes, the
errors at the commit, nothing left behind by an abort (the batch's tasks write with two encoders)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from apdesk.export import writer
from apdesk.export.writer import ExportError, OutputSet

NAMES = ("left_normal.png", "right_normal.png", "anaglyph.png")


def _images() -> list[np.ndarray]:
    rng = np.random.default_rng(14)
    smooth = cv2.GaussianBlur(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), (0, 0), 3)
    return [smooth, np.ascontiguousarray(smooth[:, ::-1]), rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)]


def _write(directory: Path, encoders: int) -> list[Path]:
    with OutputSet(directory, encoders=encoders) as outputs:
        for name, image in zip(NAMES, _images()):
            outputs.write_image(name, image, bgr=True)
        outputs.write_json("normal_case.json", {"ok": True})
        return outputs.commit(list(NAMES))


def _hidden(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def test_images_encoded_by_the_sets_threads_are_byte_for_byte_those_written_in_line(tmp_path):
    inline = _write(tmp_path / "inline", 0)
    threaded = _write(tmp_path / "threaded", 2)
    assert [p.name for p in threaded] == [p.name for p in inline] == [*NAMES, "normal_case.json"]
    for a, b in zip(inline, threaded):
        assert a.read_bytes() == b.read_bytes()
    assert _hidden(tmp_path / "threaded") == []


def test_write_image_returns_before_the_image_is_encoded_and_commit_waits_for_it(tmp_path, monkeypatch):
    release = threading.Event()
    encoded: list[str] = []
    real = writer._encode_to_file

    def held_encode(path, image, params):
        assert release.wait(10)
        real(path, image, params)
        encoded.append(threading.current_thread().name)

    monkeypatch.setattr(writer, "_encode_to_file", held_encode)
    with OutputSet(tmp_path, encoders=2) as outputs:
        start = time.perf_counter()
        outputs.write_image("left_normal.png", _images()[0], bgr=True)
        assert time.perf_counter() - start < 1.0 and encoded == []  # not encoded yet: the caller goes on
        outputs.write_json("normal_case.json", {"ok": True})
        threading.Timer(0.2, release.set).start()
        committed = outputs.commit()
    assert [p.name for p in committed] == ["left_normal.png", "normal_case.json"]
    assert len(encoded) == 1 and encoded[0].startswith("apdesk-encode")
    assert cv2.imread(str(tmp_path / "left_normal.png")).shape == (240, 320, 3)
    assert _hidden(tmp_path) == []


def test_an_encoding_error_is_raised_by_the_commit_and_the_old_files_stay(tmp_path, monkeypatch):
    old = _write(tmp_path, 0)
    before = {p.name: p.read_bytes() for p in old}
    real = writer._encode_to_file

    def failing_encode(path, image, params):
        if "right_normal" in path.name:
            raise ExportError("write_failed", f"{path}: cannot be encoded")
        real(path, image, params)

    monkeypatch.setattr(writer, "_encode_to_file", failing_encode)
    images = [image[::-1].copy() for image in _images()]  # other content than the old set
    with pytest.raises(ExportError, match="right_normal"):
        with OutputSet(tmp_path, encoders=2) as outputs:
            for name, image in zip(NAMES, images):
                outputs.write_image(name, image, bgr=True)  # the error is not raised here
            outputs.write_json("normal_case.json", {"ok": False})
            outputs.commit(list(NAMES))
    assert {p.name: p.read_bytes() for p in old} == before  # the old set, whole
    assert _hidden(tmp_path) == []


def test_an_abort_waits_for_the_encoders_so_no_temporary_file_appears_after_it(tmp_path, monkeypatch):
    real = writer._encode_to_file

    def slow_encode(path, image, params):
        time.sleep(0.3)  # still encoding when the caller fails
        real(path, image, params)

    monkeypatch.setattr(writer, "_encode_to_file", slow_encode)
    with pytest.raises(RuntimeError):
        with OutputSet(tmp_path, encoders=2) as outputs:
            for name, image in zip(NAMES, _images()):
                outputs.write_image(name, image, bgr=True)
            raise RuntimeError("the caller failed (cancelled, a refused plan)")
    assert _hidden(tmp_path) == [] and list(tmp_path.iterdir()) == []
    time.sleep(0.5)  # no encoder was left running to write its file later
    assert list(tmp_path.iterdir()) == []
