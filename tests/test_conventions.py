"""Pixel <-> film conversions of apdesk.core.conventions (single photographs)."""

from __future__ import annotations

import numpy as np
import pytest

from apdesk.core.conventions import (film_from_pixels, pixel_line_from_film_line, pixel_offsets_from_film,
                                     pixels_from_film)

S = 0.0125          # mm / px
PP = (1000.5, 750.25)  # px


def test_known_value_and_principal_point_at_origin():
    film = film_from_pixels([[1080.5, 710.25], PP], S, PP)
    # 80 px right of the PP -> +1 mm; 40 px ABOVE the PP (smaller y) -> +0.5 mm (film y up)
    np.testing.assert_allclose(film, [[1.0, 0.5], [0.0, 0.0]], rtol=0, atol=1e-12)


def test_y_flips_and_x_does_not():
    down = film_from_pixels([[PP[0], PP[1] + 10.0]], S, PP)[0]
    right = film_from_pixels([[PP[0] + 10.0, PP[1]]], S, PP)[0]
    assert down[1] < 0 and down[0] == 0
    assert right[0] > 0 and right[1] == 0


def test_round_trips():
    rng = np.random.default_rng(7)
    xy = rng.uniform(-50, 4000, (200, 2))
    np.testing.assert_allclose(pixels_from_film(film_from_pixels(xy, S, PP), S, PP), xy, rtol=0, atol=1e-9)
    film = rng.uniform(-30, 30, (200, 2))
    np.testing.assert_allclose(film_from_pixels(pixels_from_film(film, S, PP), S, PP), film, rtol=0, atol=1e-12)


def test_offsets_are_differences_of_points():
    rng = np.random.default_rng(8)
    a, b = rng.uniform(-20, 20, (2, 50, 2))
    expected = pixels_from_film(b, S, PP) - pixels_from_film(a, S, PP)
    np.testing.assert_allclose(pixel_offsets_from_film(b - a, S), expected, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(pixel_offsets_from_film([[S, S]], S), [[1.0, -1.0]])


@pytest.mark.parametrize("line", [(0.3, 1.0, -2.0), (-4.0, 0.0, 1.0), (2.5, -0.7, 0.0)])
def test_line_contains_the_converted_points(line):
    l0, l1, l2 = line
    # points on the film line l0 + l1 x + l2 y = 0, along its direction (-l2, l1)
    foot = -l0 * np.array([l1, l2]) / (l1 * l1 + l2 * l2)
    film = foot + np.linspace(-20, 20, 9)[:, None] * np.array([-l2, l1])
    k = pixel_line_from_film_line(line, S, PP)
    px = pixels_from_film(film, S, PP)
    np.testing.assert_allclose(k[0] + px @ k[1:], 0.0, rtol=0, atol=1e-9)
    # a point off the line stays off it, on the same side
    off = film_from_pixels(pixels_from_film([foot + np.array([l1, l2])], S, PP), S, PP)[0]
    assert np.sign(l0 + off @ np.array([l1, l2])) == np.sign(k[0] + pixels_from_film([off], S, PP)[0] @ k[1:])


def test_one_first_and_one_last_carry_a_map_between_the_paper_and_pixel_orders():
    from apdesk.core.conventions import ONE_LAST_FROM_ONE_FIRST as S
    from apdesk.core.conventions import one_first, one_last

    rng = np.random.default_rng(7)
    M = rng.normal(size=(3, 3))  # a map of (1, x, y) vectors
    H = one_last(M)  # the same map of (x, y, 1) vectors
    v = np.array([1.0, 12.5, -3.25])
    assert np.allclose(S @ (M @ v), H @ (S @ v))
    assert np.allclose(H, S @ M @ S.T) and np.allclose(S.T, np.linalg.inv(S))
    assert np.allclose(one_first(H), M) and np.allclose(one_last(one_first(H)), H)
    M4 = rng.normal(size=(4, 4))  # the reordering holds for any size (1, x, y, z)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    assert np.allclose(one_last(M4) @ np.roll(w, -1), np.roll(M4 @ w, -1))
    assert np.allclose(one_first(one_last(M4)), M4)
