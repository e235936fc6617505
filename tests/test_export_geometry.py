"""Normal-case export geometry: synthetic scenes with known cameras, the paper's example, Merton, aerial pairs."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import render_scene as rs  # noqa: E402

from apdesk.core.correlation import correlation_from_eight_points  # noqa: E402
from apdesk.demo import paper_example as pe  # noqa: E402
from apdesk.core.conventions import one_first, one_last  # noqa: E402
from apdesk.core.rectification import apply_homography  # noqa: E402
from apdesk.export.normal_case_pair import (  # noqa: E402
    normal_case_pair, normal_case_pair_from_correlation, normal_case_pair_from_solution, solve_points)
from apdesk.export.resample import warp_to_normal_case  # noqa: E402
from apdesk.project.model import Point  # noqa: E402

RESOURCES = Path(__file__).resolve().parents[1] / "resources"


# ------------------------------------------------------------------------------------------------ helpers

def _choose_basic(X: np.ndarray) -> list[int]:
    """Indices of G0, G1, G2 (spread over the ground) and G3 (farthest from their plane)."""
    xy = X[:, :2]
    g0 = int(np.argmin(xy[:, 0] + xy[:, 1]))
    g1 = int(np.argmax(xy[:, 0] - xy[:, 1]))
    g2 = int(np.argmax(-xy[:, 0] + xy[:, 1]))
    n = np.cross(X[g1] - X[g0], X[g2] - X[g0])
    dist = np.abs((X - X[g0]) @ n) / np.linalg.norm(n)
    dist[[g0, g1, g2]] = -1
    return [g0, g1, g2, int(np.argmax(dist))]


def _scene_points(kind: str, n_used: int = 24, seed: int = 0):
    terrain = rs.make_terrain(seed)
    cam_l, cam_r = rs.stereo_cameras(kind)
    X = rs.ground_grid(cam_l, cam_r, terrain, n=12, seed=seed + 1)
    xl, xr = cam_l.project(X), cam_r.project(X)
    basic = _choose_basic(X)
    rng = np.random.default_rng(seed)
    others = [i for i in rng.permutation(len(X)) if i not in basic]
    used = basic + others[: n_used - 4]
    unused = others[n_used - 4:]
    points = []
    for role, i in zip(("G0", "G1", "G2", "G3"), basic):
        points.append(Point(f"P{i}", role, tuple(np.round(xl[i], 4)), tuple(np.round(xr[i], 4))))
    for i in used[4:]:
        points.append(Point(f"P{i}", None, tuple(np.round(xl[i], 4)), tuple(np.round(xr[i], 4))))
    return terrain, (cam_l, cam_r), points, xl[unused], xr[unused]


def _pair_for(kind: str, **options):
    terrain, cams, points, ul, ur = _scene_points(kind)
    solution = solve_points(points)
    assert solution, getattr(solution, "error_message", "")
    pair = normal_case_pair_from_solution(solution, points, cams[0].size, cams[1].size, **options)
    return terrain, cams, points, ul, ur, pair


# ------------------------------------------------------------------------------------------------ conventions

def test_one_first_and_one_last_are_inverse_reorderings():
    rng = np.random.default_rng(0)
    H = rng.normal(size=(3, 3))
    assert np.allclose(one_last(one_first(H)), H)
    x, y = 3.0, 7.0
    # a map of pixel vectors (x, y, 1) expressed on (1, x, y): the same point, reordered
    q = H @ np.array([x, y, 1.0])
    assert np.allclose(one_first(H) @ np.array([1.0, x, y]), [q[2], q[0], q[1]])


# ------------------------------------------------------------------------------------------------ synthetic scenes

@pytest.mark.parametrize("kind", ["oblique", "vertical", "exact_vertical"])
def test_true_positions_of_unused_points_share_their_row(kind):
    _, cams, points, ul, ur, pair = _pair_for(kind)
    assert pair, pair.error_message
    assert len(ul) >= 20
    rows_l = apply_homography(pair.H_left, ul)[:, 1]
    rows_r = apply_homography(pair.H_right, ur)[:, 1]
    assert np.max(np.abs(rows_l - rows_r)) < 0.05
    assert pair.vertical_parallax_px["max"] < 0.05
    # a good frame: near-orthogonal, aspect near 1, not mirrored, output pixel ≈ input pixel at the centre
    for side, H, size in (("left", pair.H_left, cams[0].size), ("right", pair.H_right, cams[1].size)):
        d = pair.distortion[side]
        assert abs(d["orthogonality_deg"] - 90) < 1.0 and abs(d["aspect_ratio"] - 1) < 0.02
        J = _jacobian(H, np.array([(size[0] - 1) / 2, (size[1] - 1) / 2]))
        assert np.linalg.det(J) > 0, "mirrored output"
        sv = np.linalg.svd(J, compute_uv=False)
        assert 0.6 < sv[1] <= sv[0] < 1.6
    # zero median parallax of the measured points, canvas holds both images without much waste
    assert abs(pair.horizontal_parallax_px["median"]) < 1e-6
    w, h = pair.output_size
    assert w < 2.0 * cams[0].size[0] and h < 2.0 * cams[0].size[1]
    for H, size in ((pair.H_left, cams[0].size), (pair.H_right, cams[1].size)):
        c = apply_homography(H, np.array([[-0.5, -0.5], [size[0] - 0.5, -0.5], [size[0] - 0.5, size[1] - 0.5],
                                          [-0.5, size[1] - 0.5]]))
        assert c.min() >= -0.5 - 1e-6 and c[:, 0].max() <= w - 0.5 + 1e-6 and c[:, 1].max() <= h - 0.5 + 1e-6


def _jacobian(H: np.ndarray, xy: np.ndarray, eps: float = 1e-3) -> np.ndarray:
    f = lambda p: apply_homography(H, p[None])[0]  # noqa: E731
    return np.column_stack([(f(xy + [eps, 0]) - f(xy - [eps, 0])) / (2 * eps),
                            (f(xy + [0, eps]) - f(xy - [0, eps])) / (2 * eps)])


def _subpixel_peak(values: np.ndarray, k: int) -> float:
    if 0 < k < len(values) - 1:
        a, b, c = values[k - 1], values[k], values[k + 1]
        den = a - 2 * b + c
        if den < 0:
            return k + 0.5 * (a - c) / den
    return float(k)


@pytest.mark.parametrize("kind", ["oblique", "vertical"])
def test_template_matching_between_exported_images_stays_in_the_row(kind):
    terrain, cams, points, ul, ur, pair = _pair_for(kind)
    assert pair, pair.error_message
    left = warp_to_normal_case(rs.render(terrain, cams[0]), pair.H_left, pair.output_size, "cubic")
    right = warp_to_normal_case(rs.render(terrain, cams[1]), pair.H_right, pair.output_size, "cubic")
    pl, pr = apply_homography(pair.H_left, ul), apply_homography(pair.H_right, ur)
    half, search_x, search_y = 10, 12, 5
    errors = []
    for (xl, yl), (xr, _) in zip(pl, pr):
        cx, cy, rx = int(round(xl)), int(round(yl)), int(round(xr))
        tpl = left[cy - half:cy + half + 1, cx - half:cx + half + 1]
        y0, x0 = cy - half - search_y, rx - half - search_x
        win = right[y0:cy + half + search_y + 1, x0:rx + half + search_x + 1]
        if tpl.shape != (2 * half + 1,) * 2 or win.shape != (2 * (half + search_y) + 1, 2 * (half + search_x) + 1):
            continue
        if (tpl == 0).mean() > 0.01 or (win == 0).mean() > 0.01:
            continue  # at the border of a warped image
        score = cv2.matchTemplate(win.astype(np.float32), tpl.astype(np.float32), cv2.TM_CCOEFF_NORMED)
        ky, kx = np.unravel_index(int(np.argmax(score)), score.shape)
        if score[ky, kx] < 0.8:
            continue
        # rows are aligned, so the match must be centred on the template's own row cy
        errors.append(y0 + half + _subpixel_peak(score[:, kx], ky) - cy)
    assert len(errors) >= 10
    assert np.max(np.abs(errors)) <= 0.5, errors


def test_a_near_singular_or_folding_normal_case_is_an_error_not_an_export():
    # T whose vanishing line runs through the left image: with the correction off this must fail
    T_left = np.array([[1.0, 0.0, -2.0], [0, 1, 0], [0, 0, -1.0]])  # τ2 = -1: vanishing line u2 = 0.5
    T_right = np.array([[1.0, 0.0, -2.0], [0, 1, 0], [0, 0, -1.0]])
    A_v = np.array([[1.0, 0, 0], [0, 300, 0], [0, 0, 200]])
    rng = np.random.default_rng(1)
    u = rng.uniform(0.1, 0.4, (12, 2))
    xy = (np.column_stack([np.ones(12), u]) @ A_v.T)[:, 1:]
    pair = normal_case_pair(T_left, T_right, 0.0, A_v, A_v, (320, 220), (320, 220), [str(i) for i in range(12)],
                            xy, xy, projective_correction=False)
    assert not pair and pair.error_code in ("folded", "too_distorted")
    assert "image" in pair.error_message
    assert "image" in normal_case_pair(T_left, T_right, 20.0, A_v, A_v, (320, 220), (320, 220),
                                       [str(i) for i in range(12)], xy, xy, projective_correction=False).error_message
    # with z_N = 20 the epipole is at u = (10, 0.5), far right of the image, and the paper's vanishing line
    # u2 = 0.5 through it crosses the image; the common projective correction turns the normal-case plane about
    # the base (the line about the epipole) and repairs it. (With z_N = 0 the epipole is inside: no cure.)
    fixed = normal_case_pair(T_left, T_right, 20.0, A_v, A_v, (320, 220), (320, 220), [str(i) for i in range(12)],
                             xy, xy)
    assert fixed, fixed.error_message
    assert fixed.projective_correction != 0.0 and fixed.distortion["left"]["weight_ratio"] < 2.0
    assert fixed.vertical_parallax_px["max"] < 1e-9
    hopeless = normal_case_pair(T_left, T_right, 0.0, A_v, A_v, (320, 220), (320, 220), [str(i) for i in range(12)],
                                xy, xy)
    assert not hopeless and hopeless.error_code in ("folded", "too_distorted")


def test_vertical_parallax_check_rejects_points_that_do_not_fit():
    terrain, cams, points, ul, ur = _scene_points("oblique")
    solution = solve_points(points)
    bad = list(points) + [Point("blunder", None, (200.0, 150.0), (210.0, 190.0), check=True)]
    pair = normal_case_pair_from_solution(solution, bad, cams[0].size, cams[1].size, max_vertical_parallax=1.0)
    assert not pair and pair.error_code == "vertical_parallax"
    assert "px" in pair.error_message and pair.vertical_parallax_px["max"] > 5


def test_overlap_frame_is_inside_the_full_frame():
    *_, full = _pair_for("oblique")
    *_, overlap = _pair_for("oblique", frame="overlap")
    assert full and overlap
    assert overlap.output_size[0] <= full.output_size[0] and overlap.output_size[1] <= full.output_size[1]


def test_method_3_2_from_the_relative_orientation():
    terrain, cams, points, ul, ur = _scene_points("oblique")
    solution = solve_points(points)
    pair = normal_case_pair_from_solution(solution, points, cams[0].size, cams[1].size, method="3.2")
    assert pair, pair.error_message
    assert pair.method == "3.2"
    rows = apply_homography(pair.H_left, ul)[:, 1] - apply_homography(pair.H_right, ur)[:, 1]
    assert np.max(np.abs(rows)) < 0.05
    missing = normal_case_pair_from_correlation(solution.Z, np.zeros((3, 2)) + [[0, 0], [1, 0], [0, 1]],
                                                np.zeros((3, 2)) + [[0, 0], [1, 0], [0, 1]], cams[0].size,
                                                cams[1].size, ["a"], [[0, 0]], [[0, 0]], method="3.2")
    assert not missing and "3.2" in missing.error_message


# ------------------------------------------------------------------------------------------------ paper, section 4

#: Item i (ERRATA E42 applied): T', T'', A', A'', z_N and the normal-case coordinates u'_N, u''_N.
PAPER_T_LEFT = np.array([[1, 0, 0.07959116], [0, 1, 0], [0, 0, 1.07959116]])
PAPER_T_RIGHT = np.array([[1, -0.02659926, 0.07973035], [0, 0.97340074, 0], [0, 0, 1.07973035]])
PAPER_A_LEFT = np.array([[1, 0, 0], [0, 1, 0.121456], [0, 0, 1]])
PAPER_A_RIGHT = np.array([[1, 0, 0], [0, 1, 0.121456], [0, -0.333615, 1]])
PAPER_TABLE_I = {
    "1": (0, 0, 0, 0), "2": (0.270614, 0.062048, 0.309509, -0.258189),
    "3": (0.628652, 0.146551, 0.632642, 0.113702), "4": (1, 0, 1, 0), "5": (0, 1, 0, 1),
    "6": (0.352673, 0.664249, 0.336593, 0.796647), "7": (0.628805, 0.874174, 0.611379, 1.017648),
    "8": (0.936511, 0.845262, 0.953187, 0.707965), "11": (0.007332, 0.003577, 0.008039, -0.002250),
    "12": (0.352864, 0.114171, 0.365911, 0.006750), "13": (0.119742, 0.618707, 0.135436, 0.489487),
    "14": (0.445151, 0.703229, 0.438360, 0.759137), "15": (0.550889, 1.008325, 0.552883, 0.991908),
    "16": (0.863630, 0.791564, 0.864893, 0.781163),
}
#: The display table of item i, 512 x 512 field (X'1, X'2, X''2, d), E44: d(1) = -45.7, E46: row labels.
PAPER_DISPLAY = {"1": (100.0, 100.0, 145.7, -45.7), "2": (171.2, 115.9, 53.2, 62.7), "3": (265.5, 137.5, 120.8, 16.7),
                 "4": (356.0, 100.0, 60.3, 39.7), "5": (131.1, 356.0, 401.7, -45.7), "6": (210.9, 270.0, 320.9, -50.8),
                 "7": (288.2, 323.8, 354.0, -30.2), "8": (366.0, 316.4, 245.5, 70.9),
                 "11": (102.0, 100.9, 144.4, -43.5), "12": (193.9, 129.2, 116.2, 13.1),
                 "13": (149.9, 258.4, 259.4, -1.1), "14": (235.8, 280.0, 302.6, -22.6),
                 "15": (272.4, 358.1, 352.4, 5.7), "16": (345.7, 302.6, 271.8, 30.8)}


def test_paper_section_4_item_i_is_reproduced_through_the_export_pipeline():
    ul, ur = pe.image_affine()
    ids = [k for k in pe.OBJECT_XYZ]
    # arbitrary pixel frames of the two "photographs": pixel = A_v (1, u1, u2)
    A_v_l = np.array([[1, 0, 0], [80.0, 900.0, 60.0], [950.0, -40.0, -850.0]])
    A_v_r = np.array([[1, 0, 0], [60.0, 880.0, -30.0], [980.0, 20.0, -870.0]])
    to_px = lambda A, u: (np.column_stack([np.ones(len(u)), u]) @ A.T)[:, 1:]  # noqa: E731
    xl = to_px(A_v_l, np.array([ul[i] for i in ids]))
    xr = to_px(A_v_r, np.array([ur[i] for i in ids]))
    corr = list(pe.CORRELATION_POINTS)
    Z = correlation_from_eight_points(np.array([ul[i] for i in corr]), np.array([ur[i] for i in corr]))
    basic = [ids.index(pe.BASIC_POINTS[r]) for r in ("G0", "G1", "G2", "G3")]
    pair = normal_case_pair_from_correlation(Z, xl[basic], xr[basic], (1100, 1100), (1100, 1100), ids, xl, xr,
                                             axis_point=pe.AXIS_POINT)
    assert pair, pair.error_message
    assert np.abs(pair.T_left - PAPER_T_LEFT).max() < 1.5e-8  # 8 printed decimals
    assert np.abs(pair.T_right - PAPER_T_RIGHT).max() < 1.5e-8
    assert np.allclose(pair.A_left, PAPER_A_LEFT, rtol=0, atol=1.5e-6)
    assert np.allclose(pair.A_right, PAPER_A_RIGHT, rtol=0, atol=1.5e-6)
    assert abs(pair.z_N - 0.12145642) < 1.5e-8
    assert np.allclose(pair.A_v_left, A_v_l) and np.allclose(pair.A_v_right, A_v_r)
    # the normal-case coordinates recovered from the exported homographies: M⁻¹ H = T A_v⁻¹ on 1-first pixels
    for side, M, H, x, col in (("left", pair.M_left, pair.H_left, xl, 0), ("right", pair.M_right, pair.H_right, xr, 2)):
        q = np.column_stack([np.ones(len(x)), x]) @ (np.linalg.inv(M) @ one_first(H)).T
        uN = q[:, 1:] / q[:, :1]
        expected = np.array([PAPER_TABLE_I[i][col:col + 2] for i in ids])
        assert np.allclose(uN, expected, rtol=0, atol=1.5e-6), side
    # exact data: all 14 points in the same row, and the display table of item i is in the JSON
    assert pair.vertical_parallax_px["max"] < 1e-6
    table = {row["id"]: row for row in pair.to_json_dict()["paper_display_table"]["rows"]}
    assert set(PAPER_DISPLAY) <= set(table)
    for pid, (X1, X2l, X2r, d) in PAPER_DISPLAY.items():
        row = table[pid]
        assert abs(row["X_left"][0] - X1) < 0.06 and abs(row["X_right"][0] - X1) < 0.06
        assert abs(row["X_left"][1] - X2l) < 0.06 and abs(row["X_right"][1] - X2r) < 0.06
        assert abs(row["parallax"] - d) < 0.06


# ------------------------------------------------------------------------------------------------ Merton

def test_merton_pair_exports_with_subpixel_vertical_parallax():
    from apdesk.io.images import image_size
    from apdesk.io.project_file import load_project

    project = load_project(RESOURCES / "merton" / "merton.apdesk.json")
    solution = solve_points(project.points)
    assert solution
    sizes = image_size(project.images["left"]), image_size(project.images["right"])
    pair = normal_case_pair_from_solution(solution, project.points, *sizes)
    assert pair, pair.error_message
    assert len(pair.points) >= 40
    assert pair.vertical_parallax_px["rms"] < 1.0 and pair.vertical_parallax_px["max"] < 1.0
    d = pair.to_json_dict()
    assert d["ok"] and d["output_size"] == list(pair.output_size)


@pytest.mark.parametrize("method", ["3.3", "3.2"])
@pytest.mark.parametrize("kind", ["oblique", "vertical", "exact_vertical"])
def test_noisy_measurements_give_vertical_parallax_at_the_noise_level(kind, method):
    """With 0.2 px noise the export's vertical parallax matches the solve's epipolar residual (no amplification
    by the 3.3 decomposition), and the true positions of unused points stay well below a pixel apart in row."""
    from dataclasses import replace

    terrain, cams, points, ul, ur = _scene_points(kind, n_used=40)
    rng = np.random.default_rng(5)
    noisy = [replace(p, left=tuple(np.add(p.left, rng.normal(0, 0.2, 2))),
                     right=tuple(np.add(p.right, rng.normal(0, 0.2, 2)))) for p in points]
    solution = solve_points(noisy)
    pair = normal_case_pair_from_solution(solution, noisy, cams[0].size, cams[1].size, method=method)
    assert pair, pair.error_message
    assert pair.method == method
    assert pair.vertical_parallax_px["rms"] < 1.2 * solution.rms_epipolar_px
    assert 0 < pair.extra["basic_points_adjusted_px"] < 1.0
    rows = apply_homography(pair.H_left, ul)[:, 1] - apply_homography(pair.H_right, ur)[:, 1]
    assert np.sqrt(np.mean(rows**2)) < 0.25


def test_paper_normal_case_model_items_h_and_i():
    ul, ur = pe.image_affine()
    ids = list(pe.OBJECT_XYZ)
    corr = list(pe.CORRELATION_POINTS)
    Z = correlation_from_eight_points(np.array([ul[i] for i in corr]), np.array([ur[i] for i in corr]))
    xl, xr = (np.array([u[i] for i in ids]) * 500 + 300 for u in (ul, ur))
    basic = [ids.index(pe.BASIC_POINTS[r]) for r in ("G0", "G1", "G2", "G3")]
    pair = normal_case_pair_from_correlation(Z, xl[basic], xr[basic], (1100, 1100), (1100, 1100), ids, xl, xr,
                                             axis_point=pe.AXIS_POINT)
    assert pair, pair.error_message
    # item i: the normal-case bundles (3.3.8)-(3.3.9) for y_A = (-1, 0.5, 3.5), ERRATA E43 on the last digits
    model = pair.to_json_dict()["normal_case_model"]
    for mu in (model["mu_left"], model["mu_right"]):  # 7, 7 and 8 printed decimals
        assert np.all(np.abs(np.subtract(mu, [0.6952050, 0.6952050, 0.67074357])) < [1.5e-7, 1.5e-7, 1.5e-8])
    c_l, c_r = np.array(model["centre_left_h"]), np.array(model["centre_right_h"])
    assert np.allclose(c_l[1:] / c_l[0], [-1.1281689, -0.2586740, 4.3209568], rtol=0, atol=1.5e-7)
    assert np.allclose(c_r[1:] / c_r[0], [-0.9505164, 0.7929098, 3.1830440], rtol=0, atol=1.5e-7)
    # the relative model from the normal case (2.3.4): exact rays meet, basic points at their unit positions
    # (item h's equality with table e holds for the 3.2 normal case of item f, not for this one: ERRATA guide 8)
    y = {p["id"]: np.array(p["y_bar"]) for p in model["points"]}
    assert max(p["residual"] for p in model["points"]) < 1e-9
    for pid, unit in (("1", [0, 0, 0]), ("4", [1, 0, 0]), ("5", [0, 1, 0]), ("2", [0, 0, 1])):
        assert np.allclose(y[pid], unit, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", ["vertical", "exact_vertical"])
def test_large_near_vertical_aerial_scan_homographies(kind):
    """A 23000 x 23000 px near-vertical scan (epipoles at or within 1e-5 rad of infinity): only sizes needed."""
    terrain = rs.make_terrain(0, texels=8)
    cam_l, cam_r = rs.stereo_cameras(kind, size=(23000, 23000))
    X = rs.ground_grid(cam_l, cam_r, terrain, n=10, margin=200)
    xl, xr = cam_l.project(X), cam_r.project(X)
    basic = _choose_basic(X)
    points = [Point(f"P{i}", (f"G{basic.index(i)}" if i in basic else None), tuple(np.round(xl[i], 3)),
                    tuple(np.round(xr[i], 3))) for i in range(len(X))]
    solution = solve_points(points)
    assert solution, solution.error_message
    pair = normal_case_pair_from_solution(solution, points, cam_l.size, cam_r.size)
    assert pair, pair.error_message
    assert pair.vertical_parallax_px["max"] < 0.01
    w, h = pair.output_size
    assert abs(h - 23000) <= 2 and w < 1.45 * 23000  # union of the two images, offset by the base parallax
    for side in ("left", "right"):
        assert pair.distortion[side]["weight_ratio"] < 1.01  # essentially affine, as such a pair should be
