"""Adversarial input for the file layer (``apdesk.io``): readers raise ``FormatError`` and nothing else, writers
are atomic (a failure leaves the old file byte for byte and no temporary file), images fail with ``ImageError``.

Fuzzing with hypothesis: any text given to the point-CSV reader is either a list of points or a ``FormatError``;
any JSON-shaped document given to the project reader is a project or a ``FormatError``; any damage to a small
PNG / JPEG / BMP / TIFF gives pixels of a supported type or an ``ImageError``.
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apdesk.io import FormatError, ImageError, image_size, load_image, load_project, read_points_csv, save_project
from apdesk.io import atomic
from apdesk.io.points_csv import write_points_csv
from apdesk.project.model import Point, Project

HEADER = "id,role,left_x,left_y,right_x,right_y"
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _csv(tmp_path: Path, text: str | bytes, name: str = "p.csv") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8", newline="")
    return path


def _error(fn, *args) -> FormatError:
    with pytest.raises(FormatError) as info:
        fn(*args)
    err = info.value
    assert err.code and err.message and "\n" not in err.message
    return err


def _points() -> list[Point]:
    return [Point("1", "G0", (10.5, 20.25), (11.0, 19.0)), Point("a,b", None, (1e-7, 3.0), None),
            Point("ü 3", "G1", None, (4.0, 5.0), object_xyz=(1.0, 2.0, 3.0), check=True)]


def _no_temp_files(directory: Path) -> bool:
    return not [p for p in directory.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")]


# -----------------------------------------------------------------------------------------
# point CSV: reader
# -----------------------------------------------------------------------------------------


_CELLS = st.sampled_from(["", " ", "G0", "g1", "G2", "G3", "G4", "x", "7", "-2.5", "+.5e-3", "1e5", "1e400", "nan",
                          "inf", "-Infinity", "0x1f", "1_0", "١٢", '"', '"a,b"', '""', "#", "\ufeff", "\x00", "\r",
                          "id", "role", "left_x", "X", "check", "1", "yes", "é"])
_ROWS = st.lists(_CELLS, max_size=11).map(",".join)
_TEXTS = st.one_of(
    st.text(max_size=200),
    st.lists(_ROWS, max_size=8).map(lambda rows: "\n".join(rows)),
    st.lists(_ROWS, max_size=8).map(lambda rows: HEADER + ",X,Y,Z,check\n" + "\n".join(rows)),
    st.lists(_ROWS, max_size=8).map(lambda rows: HEADER + "\r\n" + "\r\n".join(rows)),
)


@FUZZ
@given(text=_TEXTS)
def test_fuzz_any_text_is_points_or_a_format_error(tmp_path, text):
    path = _csv(tmp_path, text.encode("utf-8", "surrogatepass"))
    try:
        points = read_points_csv(path)
    except FormatError as err:
        assert err.code and err.message and "\n" not in err.message
        return
    assert isinstance(points, list)
    for p in points:
        for xy in (p.left, p.right):
            assert xy is None or all(math.isfinite(v) for v in xy)
    assert len({p.id for p in points}) == len(points)


@FUZZ
@given(data=st.binary(max_size=300))
def test_fuzz_any_bytes_is_points_or_a_format_error(tmp_path, data):
    try:
        points = read_points_csv(_csv(tmp_path, data))
    except FormatError as err:
        assert err.code and err.message and "\n" not in err.message
        return
    for p in points:
        for xy in (p.left, p.right):
            assert xy is None or all(math.isfinite(v) for v in xy)
    assert len({p.id for p in points}) == len(points)


@pytest.mark.parametrize("text, code, parts", [
    ("", "empty_file", ("empty",)),
    ("\n\n# only comments\n   \n", "empty_file", ("empty",)),
    (HEADER + "\n1,G0,1,2,3,4\n2,,5,x6,7,8\n", "bad_number", ("line 3", "left_y", "x6")),
    (HEADER + "\n# a comment\n\n1,,nan,2,3,4\n", "bad_number", ("line 4", "left_x", "nan")),
    (HEADER + "\n1,,1,2,inf,4\n", "bad_number", ("line 2", "right_x")),
    (HEADER + "\n1,,1,2,3,1e309\n", "bad_number", ("line 2", "right_y", "finite")),
    (HEADER + "\n1,,١,2,3,4\n", "bad_number", ("line 2", "left_x")),  # not an ASCII decimal
    (HEADER + "\n1,,１,2,3,4\n", "bad_number", ("line 2", "left_x")),  # full-width digit
    (HEADER + "\n1,,1,2,3,4\n1,,5,6,7,8\n", "duplicate_id", ("line 3", "line 2")),
    (HEADER + "\n1,G0,1,2,3,4\n2,g0,5,6,7,8\n", "duplicate_role", ("line 3", "G0")),
    (HEADER + "\n1,,1,,3,4\n", "half_coordinate", ("line 2", "left_y")),
    (HEADER + "\n,,1,2,3,4\n", "missing_id", ("line 2",)),
    (HEADER + "\n1,,1,2,3,4,5\n", "bad_row", ("line 2",)),
    (HEADER + '\n"1,,1,2,3,4\n', "bad_row", ("line 2",)),
    (HEADER + "\n1,,1,2,3," + "9" * 200_000 + "\n", "bad_row", ("line 2",)),
    ("id,role,left_x,left_y,right_x\n", "missing_column", ("right_y",)),
    (HEADER + ",X,Y\n", "missing_column", ("Z",)),
    (HEADER + ",weight\n", "unknown_column", ("weight",)),
    (HEADER.replace(",", ";") + "\n1;G0;1;2;3;4\n", "bad_header", ("semicolons", "comma-separated")),
    (HEADER.replace(",", "\t") + "\n", "bad_header", ("tabs",)),
    (HEADER + ",X,Y,Z\n1,,1,2,3,4,5,,7\n", "incomplete_object", ("line 2", "Y")),
    (HEADER + ",check\n1,,1,2,3,4,maybe\n", "bad_flag", ("line 2",)),
])
def test_point_csv_errors_name_the_line(tmp_path, text, code, parts):
    err = _error(read_points_csv, _csv(tmp_path, text))
    assert err.code == code, err.message
    for part in parts:
        assert part in err.message, (part, err.message)


def test_the_wrong_kind_of_file_is_named(tmp_path):
    project_text = json.dumps({"format": "apdesk-project", "version": 1, "points": []})
    err = _error(read_points_csv, _csv(tmp_path, project_text, "p.apdesk.json"))
    assert err.code == "not_a_point_csv" and "JSON" in err.message
    csv_path = _csv(tmp_path, HEADER + "\n1,G0,1,2,3,4\n", "points.txt")
    err = _error(load_project, csv_path)
    assert err.code == "bad_json" and "point CSV" in err.message and "--points" in err.message


def test_endless_and_oversized_text_files_are_refused(tmp_path, monkeypatch):
    from apdesk.io import reading

    monkeypatch.setattr(reading, "MAX_TEXT_FILE_BYTES", 4096)
    big = _csv(tmp_path, HEADER + "\n" + "".join(f"{i},,1,2,3,4\n" for i in range(1000)))
    assert _error(read_points_csv, big).code == "file_too_large"
    assert _error(load_project, _write_project(tmp_path, _project_doc(settings={"pad": "x" * 5000}))).code == \
        "file_too_large"
    if Path("/dev/zero").exists():  # an endless device: refused before it is opened (not a regular file)
        for read in (read_points_csv, load_project):
            err = _error(read, Path("/dev/zero"))
            assert err.code == "unreadable_file" and "character device" in err.message


def test_point_csv_header_only_is_no_points_and_encodings(tmp_path):
    assert read_points_csv(_csv(tmp_path, HEADER + "\n")) == []
    body = HEADER + "\r\n 1 , G0 , 1 , 2 , 3 , 4 \r\n"
    assert read_points_csv(_csv(tmp_path, ("\ufeff" + body).encode("utf-8")))[0].left == (1.0, 2.0)
    err = _error(read_points_csv, _csv(tmp_path, body.encode("utf-16")))
    assert err.code == "bad_encoding"
    err = _error(read_points_csv, _csv(tmp_path, b"id,role\n\xff\xfe\x00garbage"))
    assert err.code == "bad_encoding" and "line 2" in err.message


def test_point_csv_unreadable_paths(tmp_path):
    assert _error(read_points_csv, tmp_path / "absent.csv").code == "file_not_found"
    (tmp_path / "d.csv").mkdir()
    assert _error(read_points_csv, tmp_path / "d.csv").code == "unreadable_file"
    locked = _csv(tmp_path, HEADER + "\n", "locked.csv")
    locked.chmod(0)
    try:
        if os.access(locked, os.R_OK):
            pytest.skip("running as root: chmod 000 does not make a file unreadable")
        assert _error(read_points_csv, locked).code == "unreadable_file"
    finally:
        locked.chmod(0o644)


# -----------------------------------------------------------------------------------------
# point CSV: writer
# -----------------------------------------------------------------------------------------


def test_point_csv_round_trip_with_non_ascii_path(tmp_path):
    path = tmp_path / "Mérton dir ü" / "punkte 1.csv"
    path.parent.mkdir()
    write_points_csv(path, _points())
    assert read_points_csv(path) == _points()
    assert _no_temp_files(path.parent)


_FINITE = st.floats(allow_nan=False, allow_infinity=False)
_XY = st.one_of(st.none(), st.tuples(_FINITE, _FINITE))
_ANY_POINT = st.builds(
    lambda pid, left, right, xyz, check: Point(pid, None, left, right, object_xyz=xyz, check=check),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=6), _XY, _XY,
    st.one_of(st.none(), st.tuples(_FINITE, _FINITE, _FINITE)), st.booleans())


@FUZZ
@given(points=st.lists(_ANY_POINT, max_size=6, unique_by=lambda p: p.id))
def test_fuzz_what_the_writer_writes_the_reader_reads_back(tmp_path, points):
    """Every file the writer accepts to write reads back to the same points (else it refuses, writing nothing)."""
    path = tmp_path / "p.csv"
    path.unlink(missing_ok=True)
    try:
        write_points_csv(path, points)
    except FormatError as err:
        assert err.code == "unwritable_id" and not path.exists()
        return
    assert read_points_csv(path) == points


def test_point_csv_writer_refuses_ids_the_reader_would_change(tmp_path):
    for pid in ("0 ", " a", "\tb", "a\u2028"):
        err = _error(write_points_csv, tmp_path / "p.csv", [Point(pid, None, (1.0, 2.0), None)])
        assert err.code == "unwritable_id"
    assert not (tmp_path / "p.csv").exists()
    write_points_csv(tmp_path / "p.csv", [Point("a b", None, (1.0, 2.0), None), Point("#1", None, None, None)])
    assert [p.id for p in read_points_csv(tmp_path / "p.csv")] == ["a b", "#1"]


def test_point_csv_write_failure_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "p.csv"
    write_points_csv(path, _points()[:1])
    before = path.read_bytes()

    def no_space(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", no_space)
    err = _error(write_points_csv, path, _points())
    assert err.code == "unwritable_file" and "No space left" in err.message
    assert path.read_bytes() == before and _no_temp_files(tmp_path)


def test_point_csv_writer_refuses_unwritable_ids_and_directories(tmp_path):
    assert _error(write_points_csv, tmp_path / "p.csv", [Point("a\nb", None, (1, 2), None)]).code == "unwritable_id"
    assert not (tmp_path / "p.csv").exists()
    (tmp_path / "taken.csv").mkdir()
    assert _error(write_points_csv, tmp_path / "taken.csv", _points()).code == "unwritable_file"
    assert _error(write_points_csv, tmp_path / "absent" / "p.csv", _points()).code == "unwritable_file"
    assert _no_temp_files(tmp_path)


# -----------------------------------------------------------------------------------------
# project file
# -----------------------------------------------------------------------------------------


def _project_doc(**changes) -> dict:
    doc = {"format": "apdesk-project", "version": 1, "images": {"left": "l.png", "right": None},
           "points": [{"id": "1", "role": "G0", "left": [1.5, 2.5], "right": [3, 4]},
                      {"id": "2", "left": [5, 6], "object": [1, 2, 3]}],
           "settings": {}}
    doc.update(changes)
    return doc


def _write_project(tmp_path: Path, content: str | dict) -> Path:
    path = tmp_path / "p.apdesk.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content), encoding="utf-8")
    return path


@pytest.mark.parametrize("content, code", [
    ("", "empty_file"),
    ("   \n", "empty_file"),
    ('{"format": "apdesk-project",', "bad_json"),
    ("\x00\x01", "bad_json"),
    ("[]", "not_a_project"),
    ('"a string"', "not_a_project"),
    (_project_doc(format="other"), "not_a_project"),
    ({"version": 1}, "not_a_project"),
    (_project_doc(version=3), "newer_version"),  # version 2 is a block project (tests/test_block_model.py)
    (_project_doc(version=0), "bad_version"),
    (_project_doc(version=True), "bad_version"),
    (_project_doc(version=1.5), "bad_version"),
    (_project_doc(points="none"), "bad_points"),
    (_project_doc(points=[7]), "bad_point"),
    (_project_doc(points=[{"id": None}]), "bad_id"),
    (_project_doc(points=[{"id": " "}]), "bad_id"),
    (_project_doc(points=[{"id": "1", "left": [1]}]), "bad_coordinate"),
    (_project_doc(points=[{"id": "1", "left": ["1", 2]}]), "bad_coordinate"),
    (_project_doc(points=[{"id": "1", "left": [True, 2]}]), "bad_coordinate"),
    (_project_doc(points=[{"id": "1", "left": [10 ** 400, 2]}]), "bad_coordinate"),
    (_project_doc(points=[{"id": "1", "object": [1, 2, -10 ** 400]}]), "bad_coordinate"),
    (json.dumps(_project_doc()).replace("1.5", "1e400"), "bad_coordinate"),
    (json.dumps(_project_doc()).replace("1.5", "NaN"), "bad_json"),
    (json.dumps(_project_doc()).replace("1.5", "-Infinity"), "bad_json"),
    (_project_doc(points=[{"id": "1", "role": "G5"}]), "bad_role"),
    (_project_doc(points=[{"id": "1", "role": 0}]), "bad_role"),
    (_project_doc(points=[{"id": "1", "role": "G0"}, {"id": "2", "role": "G0"}]), "duplicate_role"),
    (_project_doc(points=[{"id": "1"}, {"id": "1"}]), "duplicate_id"),
    (_project_doc(points=[{"id": "1", "check": "yes"}]), "bad_flag"),
    (_project_doc(images=["l.png"]), "bad_images"),
    (_project_doc(images={"left": 3}), "bad_image_path"),
    (_project_doc(settings=[1]), "bad_settings"),
    ('{"format": "apdesk-project", "version": 1, "x": ' + "[" * 100_000 + "]" * 100_000 + "}", "bad_json"),
])
def test_project_file_errors(tmp_path, content, code):
    err = _error(load_project, _write_project(tmp_path, content))
    assert err.code == code, err.message
    assert "p.apdesk.json" in err.message


def test_project_file_unreadable_paths(tmp_path):
    assert _error(load_project, tmp_path / "absent.apdesk.json").code == "file_not_found"
    assert _error(load_project, tmp_path).code == "unreadable_file"
    path = _write_project(tmp_path, _project_doc())
    path.write_bytes(b"\xff\xfe" + json.dumps(_project_doc()).encode("utf-16-le"))
    assert _error(load_project, path).code == "bad_encoding"


_JSON = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30), st.floats(allow_nan=False, allow_infinity=False),
              st.sampled_from(["G0", "G1", "G2", "G3", "", "x", "../a.png", "1"])),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(["id", "role", "left", "right", "object", "check", "k"]),
                                            inner, max_size=5)),
    max_leaves=10)
_POINT = st.fixed_dictionaries({
    "id": st.one_of(st.text(max_size=3), st.integers(), _JSON),
    "role": st.one_of(st.sampled_from([None, "G0", "G1", "g2", "G3", "G9"]), _JSON),
    "left": st.one_of(st.none(), st.lists(st.one_of(st.floats(-1e4, 1e4), st.integers(-10 ** 400, 10 ** 400)),
                                          min_size=2, max_size=2), _JSON),
    "right": st.one_of(st.none(), st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=2), _JSON)})
_PROJECT = st.fixed_dictionaries({
    "format": st.one_of(st.just("apdesk-project"), _JSON), "version": st.one_of(st.just(1), _JSON),
    "images": st.one_of(st.fixed_dictionaries({"left": st.one_of(st.none(), st.text(max_size=5), _JSON)}), _JSON),
    "points": st.one_of(st.lists(_POINT, max_size=8), _JSON),
    "settings": st.one_of(st.fixed_dictionaries({"axis_point": _JSON}), _JSON)})


@FUZZ
@given(doc=_PROJECT)
def test_fuzz_project_documents_load_or_fail_with_a_format_error_and_solve_without_raising(tmp_path, doc):
    from apdesk.project.solve import solve_project

    path = _write_project(tmp_path, doc)
    try:
        project = load_project(path)
    except FormatError as err:
        assert err.code and "\n" not in err.message
        return
    solution = solve_project(project)  # never raises; tests false with a reason
    assert bool(solution) or (solution.error_code and solution.error_message)


def test_project_save_is_atomic_and_refuses_nan(tmp_path, monkeypatch):
    path = tmp_path / "ü proj" / "p.apdesk.json"
    path.parent.mkdir()
    project = Project()
    for p in _points():
        project.add_point(p)
    save_project(project, path)
    before = path.read_bytes()
    assert load_project(path).points == project.points

    project.settings["scale"] = float("nan")
    err = _error(save_project, project, path)
    assert err.code == "unserialisable" and "scale" in err.message
    project.settings["scale"] = object()
    assert _error(save_project, project, path).code == "unserialisable"
    del project.settings["scale"]

    def no_space(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", no_space)
    assert _error(save_project, project, path).code == "unwritable_file"
    assert path.read_bytes() == before and _no_temp_files(path.parent)


def test_atomic_write_failure_while_writing_removes_the_temp_file(tmp_path, monkeypatch):
    path = tmp_path / "t.txt"
    path.write_text("old")

    def broken_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic.os, "fsync", broken_fsync)
    with pytest.raises(OSError):
        atomic.write_text_atomic(path, "new")
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.txt"]


# -----------------------------------------------------------------------------------------
# images
# -----------------------------------------------------------------------------------------


_RGB = (np.random.default_rng(3).random((9, 11, 3)) * 255).astype(np.uint8)


def _encoded(kind: str) -> bytes:
    if kind in ("tif", "tif_zlib"):
        buffer = io.BytesIO()
        tifffile.imwrite(buffer, _RGB, compression="zlib" if kind == "tif_zlib" else None)
        return buffer.getvalue()
    data = _RGB.astype(np.uint16) * 257 if kind == "png16" else _RGB
    extension = {"png16": ".png", "tif_lzw": ".tif"}.get(kind, f".{kind}")  # OpenCV writes LZW TIFFs
    ok, encoded = cv2.imencode(extension, data)
    assert ok
    return encoded.tobytes()


_KINDS = ("png", "png16", "jpg", "bmp", "tif", "tif_zlib", "tif_lzw")
_SEEDS = {kind: _encoded(kind) for kind in _KINDS}


def _image_file(tmp_path: Path, kind: str, data: bytes) -> Path:
    path = tmp_path / f"im.{kind.split('_')[0].replace('16', '')}"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("kind", _KINDS)
def test_truncated_images_fail_clearly_but_their_size_is_known(tmp_path, kind):
    data = _SEEDS[kind]
    assert load_image(_image_file(tmp_path, kind, data)).shape[:2] == (9, 11)
    half = _image_file(tmp_path, kind, data[: len(data) // 2])
    if kind not in ("tif_zlib", "tif_lzw"):  # a half TIFF holds its header only when the IFD comes first
        assert image_size(half) == (11, 9)
    err = _error(load_image, half)
    assert isinstance(err, ImageError) and err.code in ("truncated_image", "unsupported_image")


def test_header_only_images_give_their_size_without_pixels(tmp_path):
    png = _SEEDS["png"]
    assert image_size(_image_file(tmp_path, "png", png[:33])) == (11, 9)
    jpg = _SEEDS["jpg"]
    assert image_size(_image_file(tmp_path, "jpg", jpg[: jpg.index(b"\xff\xda")])) == (11, 9)
    assert _error(load_image, _image_file(tmp_path, "png", png[:33])).code == "truncated_image"


@pytest.mark.parametrize("make, code", [
    (lambda d: d / "absent.png", "file_not_found"),
    (lambda d: (d / "dir.png").mkdir() or d / "dir.png", "unreadable_file"),
    (lambda d: _image_file(d, "png", b""), "unsupported_image"),
    (lambda d: _image_file(d, "png", b"\x89PNG\r\n\x1a\n"), "truncated_image"),
    (lambda d: _image_file(d, "png", b"not an image at all" * 50), "unsupported_image"),
    (lambda d: _image_file(d, "tif", b"II*\x00"), "truncated_image"),
    (lambda d: _image_file(d, "bmp", b"BM\x00"), "truncated_image"),
    (lambda d: _image_file(d, "jpg", b"\xff\xd8\xff\xd9"), "truncated_image"),
])
def test_broken_images_both_readers(tmp_path, make, code):
    path = make(tmp_path)
    assert _error(load_image, path).code == code
    assert _error(image_size, path).code == code


def test_lzw_tiff_as_opencv_and_scanners_write_it_loads_exactly(tmp_path):
    """tifffile needs the optional imagecodecs for LZW; the loader must not call such a file damaged."""
    colour = tmp_path / "scan.tif"
    assert cv2.imwrite(str(colour), _RGB[:, :, ::-1])  # OpenCV writes LZW TIFFs
    assert colour.read_bytes()[:4] == b"II*\x00"
    assert np.array_equal(load_image(colour), _RGB) and image_size(colour) == (11, 9)
    grey16 = tmp_path / "scan16.tif"
    data = (np.arange(99, dtype=np.uint16).reshape(9, 11) * 601)
    assert cv2.imwrite(str(grey16), data)
    image = load_image(grey16)
    assert image.dtype == np.uint16 and np.array_equal(image, data)


def test_devices_and_pipes_are_not_images(tmp_path):
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)  # opening it for reading would block until a writer comes
    for path in (fifo, *([Path("/dev/zero")] if Path("/dev/zero").exists() else [])):
        assert _error(load_image, path).code == "unreadable_file"
        assert _error(image_size, path).code == "unreadable_file"


def test_image_size_limits_and_empty_headers(tmp_path):
    png = bytearray(_SEEDS["png"])
    png[16:24] = (100_000).to_bytes(4, "big") * 2  # 10 gigapixels in the header
    assert _error(load_image, _image_file(tmp_path, "png", bytes(png))).code == "image_too_large"
    png[16:24] = bytes(8)
    assert _error(load_image, _image_file(tmp_path, "png", bytes(png))).code == "unsupported_image"
    path = tmp_path / "float.tif"
    tifffile.imwrite(path, np.zeros((4, 5), np.float32))
    assert _error(load_image, path).code == "unsupported_dtype"


@FUZZ
@given(kind=st.sampled_from(_KINDS), flips=st.lists(st.tuples(st.integers(0, 10 ** 6), st.integers(0, 255)),
                                                      max_size=4),
       cut=st.one_of(st.none(), st.integers(0, 10 ** 6)))
def test_fuzz_damaged_images_load_or_fail_with_an_image_error(tmp_path, kind, flips, cut):
    data = bytearray(_SEEDS[kind])
    for position, value in flips:
        data[position % len(data)] = value
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    path = _image_file(tmp_path, kind, bytes(data))
    try:
        width, height = image_size(path)
        assert isinstance(width, int) and isinstance(height, int)
    except ImageError:
        pass
    try:
        image = load_image(path)
    except ImageError:
        return
    assert image.dtype in (np.uint8, np.uint16) and image.ndim in (2, 3)
    assert image.ndim == 2 or image.shape[2] == 3
