"""Plane rectification (1.6) with world files: pixel probes on a synthetic photograph of a textured plane."""

import os

import numpy as np
import pytest

from apdesk.core.projectivity import apply_projectivity, weights
from apdesk.core.rectification import plane_projectivity_from_control
from apdesk.export.rectify import (
    rectify_plane,
    world_file_path,
    world_file_text,
    write_rectification,
)

import cv2  # noqa: E402  (a dependency in pyproject.toml: a broken install must fail, not skip)

#: object plane (X east, Y north, metres) -> photograph pixels, 1-first: a moderately oblique view
OBJ_TO_PIX = np.array([[1.0, 0.002, -0.001], [60.0, 5.0, 1.0], [520.0, -0.6, -5.5]])
SPOT = np.array([41.0, 23.0])  # a bright spot on the plane


def _texture(X, Y):
    value = 128 + 90 * np.sin(X / 6.0) * np.cos(Y / 4.0)
    value = np.where((X - SPOT[0]) ** 2 + (Y - SPOT[1]) ** 2 < 1.5**2, 255.0, value)
    return value


def _photograph(width=640, height=560):
    """Render the plane through OBJ_TO_PIX exactly (each pixel evaluated at its object point)."""
    xs, ys = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    obj = apply_projectivity(np.linalg.inv(OBJ_TO_PIX), np.column_stack([xs.ravel(), ys.ravel()]))
    return np.clip(_texture(obj[:, 0], obj[:, 1]), 0, 255).reshape(height, width).astype(np.uint8)


CONTROL_OBJ = np.array([[0.0, 0.0], [90.0, 0.0], [90.0, 70.0], [0.0, 70.0], [45.0, 35.0], [20.0, 55.0]])


def _control(n=6, noise=0.0, seed=0):
    pix = apply_projectivity(OBJ_TO_PIX, CONTROL_OBJ[:n])
    pix = pix + np.random.default_rng(seed).normal(0, noise, pix.shape) if noise else pix
    return pix, CONTROL_OBJ[:n]


@pytest.mark.parametrize("n", [4, 6])
def test_rectified_pixels_match_the_plane_and_the_world_file_places_them(n):
    photo = _photograph()
    pix, obj = _control(n)
    gsd = 0.25
    rect = rectify_plane(photo, pix, obj, gsd, extent=(5.0, 5.0, 85.0, 65.0))
    assert rect, rect.error_message
    assert rect.rms_object < 1e-9 and rect.rms_pixels < 1e-9
    A, D, B, E, C, F = rect.world_file
    assert (A, D, B, E) == (gsd, 0.0, 0.0, -gsd)
    assert (C, F) == (5.0 + gsd / 2, 65.0 - gsd / 2)  # centre of the upper-left pixel
    rows, cols = rect.image.shape
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    X, Y = C + A * c, F + E * r
    expected = _texture(X, Y)
    away_from_spot = (X - SPOT[0]) ** 2 + (Y - SPOT[1]) ** 2 > 3.0**2
    diff = np.abs(rect.image.astype(float) - expected)[away_from_spot]
    assert np.median(diff) < 2.0 and np.percentile(diff, 99) < 12.0
    # the bright spot: its centroid in the rectified image, through the world file, is at SPOT
    spot = rect.image > 250
    assert spot.sum() > 50
    Xs, Ys = C + A * c[spot].mean(), F + E * r[spot].mean()
    assert np.hypot(Xs - SPOT[0], Ys - SPOT[1]) < gsd


def test_noisy_control_gives_residuals_in_both_spaces():
    pix, obj = _control(6, noise=0.5, seed=3)
    rect = rectify_plane(np.zeros((560, 640), np.uint8), pix, obj, 0.5)
    assert rect and rect.residuals_object.shape == (6, 2) and rect.residuals_pixels.shape == (6, 2)
    assert 0.05 < rect.rms_pixels < 1.0  # half-pixel noise
    fit = plane_projectivity_from_control(pix, obj)
    assert np.allclose(rect.residuals_object, obj - apply_projectivity(fit.M_star, pix))


def test_default_extent_covers_the_photograph_and_colour_is_kept():
    photo = np.dstack([_photograph(), np.zeros((560, 640), np.uint8), np.full((560, 640), 200, np.uint8)])
    pix, obj = _control(6)
    rect = rectify_plane(photo, pix, obj, 0.5)
    assert rect and rect.image.ndim == 3 and rect.image.shape[2] == 3 and rect.image.dtype == np.uint8
    inside = rect.image[..., 2] == 200
    outside = rect.image[..., 2] == 0
    assert inside.mean() > 0.3  # the photograph's footprint fills a good part of its bounding box
    assert inside.mean() + outside.mean() > 0.98  # only the bilinear seam in between
    assert np.all(rect.image[outside][:, 0] == 0)


def test_vanishing_line_in_view_for_a_view_towards_the_horizon():
    # plane -> pixels with weight 1 + 0.02 Y: the plane's horizon (Y -> infinity) is the image row y = 200
    oblique = np.array([[1.0, 0.0, 0.02], [320.0, 4.0, 0.0], [100.0, 0.0, 4.0]])
    obj = np.array([[0, 0], [60, 0], [60, 40], [0, 40], [30, 10.0]])
    pix = apply_projectivity(oblique, obj)
    rect = rectify_plane(np.zeros((300, 700), np.uint8), pix, obj, 0.5)
    assert rect, rect.error_message
    seg = rect.vanishing_segment
    assert seg is not None and np.allclose(seg[:, 1], 200.0, rtol=0, atol=1e-6)
    assert np.allclose(sorted(seg[:, 0]), [-0.5, 699.5])
    assert np.abs(weights(rect.M_star, seg)).max() < 1e-9
    # the output is limited to the control area (enlarged), not the endless plane up to the horizon
    assert rect.image.shape[0] * rect.gsd <= 3 * 40 + 1 and rect.image.shape[1] * rect.gsd <= 3 * 60 + 1
    # a photograph that ends below the horizon has no vanishing line in view
    rect = rectify_plane(np.zeros((190, 700), np.uint8), pix, obj, 0.5)
    assert rect and rect.vanishing_segment is None


def test_world_file_names_and_atomic_writing(tmp_path):
    assert world_file_path("a/b.png").name == "b.pgw"
    assert world_file_path("b.tif").name == "b.tfw"
    assert world_file_path("b.TIFF").name == "b.tfw"
    assert world_file_path("b.jpg").name == "b.jgw"
    pix, obj = _control(6)
    rect = rectify_plane(_photograph(), pix, obj, 0.5, extent=(0, 0, 50, 40))
    out = tmp_path / "ortho.png"
    image_path, world = write_rectification(out, rect)
    assert sorted(os.listdir(tmp_path)) == ["ortho.pgw", "ortho.png"]  # no temp files left
    back = cv2.imread(str(image_path), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(back, rect.image)
    lines = world.read_text().splitlines()
    assert [float(v) for v in lines] == list(rect.world_file)
    assert world_file_text(rect).count("\n") == 6
    tif_path, tfw = write_rectification(tmp_path / "ortho.tif", rect)
    assert tfw.name == "ortho.tfw" and tif_path.exists()
    with pytest.raises(ValueError):
        write_rectification(tmp_path / "ortho.nope", rect)
    assert not any(name.endswith(".tmp") for name in os.listdir(tmp_path))


@pytest.mark.parametrize(
    "kwargs, code",
    [
        (dict(n=3), "too_few_points"),
        (dict(gsd=0.0), "bad_gsd"),
        (dict(gsd=float("nan")), "bad_gsd"),
        (dict(gsd=1e-5), "output_too_large"),
        (dict(collinear=True), "collinear_points"),
    ],
)
def test_rectification_failures_say_why(kwargs, code):
    pix, obj = _control(kwargs.get("n", 6))
    if kwargs.get("collinear"):
        obj = np.column_stack([np.arange(6.0), 2 * np.arange(6.0)])
    rect = rectify_plane(np.zeros((100, 100), np.uint8), pix, obj, kwargs.get("gsd", 0.5))
    assert not rect and rect.error_code == code and rect.error_message


def test_sixteen_bit_photographs_stay_sixteen_bit(tmp_path):
    pix, obj = _control(6)
    photo = (_photograph().astype(np.uint16) * 257)
    rect = rectify_plane(photo, pix, obj, 0.5, extent=(10, 10, 60, 50))
    assert rect and rect.image.dtype == np.uint16 and rect.image.max() > 255
    png, _ = write_rectification(tmp_path / "r.png", rect)
    assert np.array_equal(cv2.imread(str(png), cv2.IMREAD_UNCHANGED), rect.image)
    jpg, _ = write_rectification(tmp_path / "r.jpg", rect)
    back = cv2.imread(str(jpg), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint8 and abs(float(back.mean()) - float(rect.image.mean()) / 256) < 3
