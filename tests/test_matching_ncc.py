"""Sub-pixel NCC fine-tune and the large-residual rule, on seeded synthetic textures."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from types import SimpleNamespace

import numpy as np
import pytest

from apdesk.core.misclick import flag_large_residuals, large_residual_mask, robust_sigma
from apdesk.matching import refine_by_correlation


def texture(h, w, warp=None, seed=1, waves=40):
    """A band-limited random texture T evaluated at warp(x, y) (exact sub-pixel shifts).

    ``warp(xs, ys) -> (xs', ys')`` maps image pixels to texture coordinates, so the
    image shows T(warp(x)); with a pure shift s, warp(x) = x - s.
    """
    rng = np.random.default_rng(seed)
    ys, xs = np.mgrid[0:h, 0:w].astype(float)
    if warp is not None:
        xs, ys = warp(xs, ys)
    img = np.zeros((h, w))
    for _ in range(waves):
        f = rng.uniform(0.02, 0.18)
        th, ph = rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi)
        img += np.cos(2 * np.pi * f * (np.cos(th) * xs + np.sin(th) * ys) + ph)
    return (img - img.min()) / (img.max() - img.min())


def as_uint8(img):
    return np.round(15 + 220 * img).astype(np.uint8)


def test_subpixel_shift_recovered_within_tenth_pixel():
    rng = np.random.default_rng(7)
    left = as_uint8(texture(220, 240))
    errors = []
    for _ in range(12):
        s = rng.uniform(-3.0, 3.0, 2)
        right = as_uint8(texture(220, 240, warp=lambda x, y: (x - s[0], y - s[1])))
        p = rng.uniform(70, 150, 2)
        res = refine_by_correlation(left, p, right, p + s + rng.uniform(-5, 5, 2))
        assert res.ok, res.message
        assert res.score > 0.9 and res.message.startswith("correlation")
        errors.append(np.hypot(*(np.asarray(res.xy) - (p + s))))
    assert max(errors) < 0.1, errors


def test_rotated_noisy_uint16_colour():
    rng = np.random.default_rng(3)
    p = np.array([118.3, 96.7])                  # left point
    q = np.array([121.9, 93.2])                  # its true partner on the right
    ang = np.deg2rad(4.0)
    c, s = np.cos(ang), np.sin(ang)

    def warp(x, y):  # right pixel → left/texture coordinates: rotate about q, move to p
        dx, dy = x - q[0], y - q[1]
        return p[0] + c * dx - s * dy, p[1] + s * dx + c * dy

    left = texture(220, 240)
    right = texture(220, 240, warp=warp)
    noise = rng.normal(0, 0.02, right.shape)
    left16 = np.round(60000 * left).astype(np.uint16)
    right_rgb = np.repeat(as_uint8(np.clip(right + noise, 0, 1))[:, :, None], 3, axis=2)
    res = refine_by_correlation(left16, p, right_rgb, q + (3.0, -4.0))
    assert res.ok, res.message
    assert np.hypot(*(np.asarray(res.xy) - q)) < 0.3
    assert 0.7 < res.score < 1.0


def test_epipolar_constraint_puts_result_on_line():
    left = as_uint8(texture(200, 200))
    shift = np.array([2.4, -1.3])
    right = as_uint8(texture(200, 200, warp=lambda x, y: (x - shift[0], y - shift[1])))
    p = np.array([100.0, 95.0])
    q = p + shift
    # A line through the true partner, 30° to the x axis, normalised a² + b² = 1.
    a, b = -np.sin(np.pi / 6), np.cos(np.pi / 6)
    cst = -(a * q[0] + b * q[1])
    guess = q + 6.0 * np.array([a, b]) + 3.0 * np.array([b, -a])  # 6 px off the line
    res = refine_by_correlation(left, p, right, guess, epipolar_line=(2 * a, 2 * b, 2 * cst))
    assert res.ok, res.message
    x, y = res.xy
    assert abs(a * x + b * y + cst) < 1e-9
    assert np.hypot(x - q[0], y - q[1]) < 0.15
    # Far from the window: a clear refusal.
    far = refine_by_correlation(left, p, right, guess, epipolar_line=(0.0, 1.0, -500.0))
    assert not far and "epipolar line" in far.message


def test_flat_patch_rejected_with_message():
    flat = np.full((100, 100), 128, np.uint8)
    right = as_uint8(texture(100, 100))
    res = refine_by_correlation(flat, (50, 50), right, (50, 50))
    assert not res.ok and res.score is None
    assert "no texture" in res.message
    assert res.xy == (50.0, 50.0)


def test_unrelated_texture_below_threshold():
    left = as_uint8(texture(150, 150, seed=1))
    right = as_uint8(texture(150, 150, seed=99))
    res = refine_by_correlation(left, (75, 75), right, (75, 75), threshold=0.95)
    assert not res.ok
    assert "below the threshold" in res.message and np.isfinite(res.score)


def test_near_border_points_do_not_crash():
    left = as_uint8(texture(120, 130))
    right = as_uint8(texture(120, 130, warp=lambda x, y: (x - 0.5, y)))
    for lp, rp in [((0, 0), (0, 0)), ((2, 60), (2.5, 60)), ((5, 5), (5.5, 5)), ((129, 119), (129, 119)),
                   ((-3, 50), (5, 50)), ((60, 60), (400, 60)), ((8, 60), (8.5, 60)), ((60, 117), (60.5, 117))]:
        res = refine_by_correlation(left, lp, right, rp)
        assert isinstance(res.message, str) and res.message
        assert all(np.isfinite(res.xy))
        assert res.score is None or np.isfinite(res.score)
        if res.ok:  # a shrunken patch near the border still finds the true shift
            assert np.hypot(res.xy[0] - lp[0] - 0.5, res.xy[1] - lp[1]) < 0.3
    # A shrunken but valid template at 8 px from the left border.
    assert refine_by_correlation(left, (8, 60), right, (9.5, 61)).ok


def test_bad_input_is_refused():
    img = as_uint8(texture(50, 50))
    assert not refine_by_correlation(img, (float("nan"), 1), img, (1, 1))
    assert not refine_by_correlation(None, (10, 10), img, (10, 10))
    assert not refine_by_correlation(img, (25, 25), img, (25, 25), epipolar_line=(0, 0, 1))


# ---- large-residual rule ----------------------------------------------------------

def test_robust_sigma_of_normal_residuals():
    r = np.random.default_rng(0).normal(0, 0.8, 4000)
    assert robust_sigma(r) == pytest.approx(0.8, rel=0.05)
    assert robust_sigma([np.nan, np.inf]) is None


def test_gross_error_flagged_and_bulk_not():
    rng = np.random.default_rng(5)
    r = np.abs(rng.normal(0, 0.7, 30))
    r[[4, 17]] = [9.0, 4.5]
    r[20] = np.nan  # not solved for this point
    mask, thr = large_residual_mask(r)
    assert set(np.flatnonzero(mask)) == {4, 17}
    assert 1.0 <= thr < 4.5 and not mask[20]


def test_floor_protects_tiny_residuals_and_scale_pool():
    tiny = np.array([1e-9, 2e-9, 3e-9, 0.4])  # exactly determined: σ̂ ~ 0
    mask, thr = large_residual_mask(tiny)
    assert not mask.any() and thr == 1.0
    # A check point with a large residual does not inflate the scale of the solve points.
    r = np.array([0.2, 0.3, 0.25, 6.0, 7.0, 8.0, 9.0])
    solve = np.array([True] * 3 + [False] * 4)
    mask, thr = large_residual_mask(r, scale_from=solve)
    assert mask.tolist() == [False] * 3 + [True] * 4
    assert thr == pytest.approx(3.5 * 1.4826 * 0.25)
    mask_all, _ = large_residual_mask(r)  # a majority of bad points hides them all
    assert not mask_all.any()
    empty, none_thr = large_residual_mask([])
    assert empty.size == 0 and none_thr is None


def synthetic_pair(n=40, noise=0.2, seed=11):
    """Pixel correspondences of a seeded 3-D scene seen by two converging cameras."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-30, 30, n), rng.uniform(80, 140, n)])
    K = np.array([[1000.0, 0, 640], [0, 1000.0, 480], [0, 0, 1]])

    def project(R, t):
        x = (X @ R.T + t) @ K.T
        return x[:, :2] / x[:, 2:] + rng.normal(0, noise, (n, 2))

    c, s = np.cos(0.12), np.sin(0.12)
    R2 = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    return project(np.eye(3), np.zeros(3)), project(R2, np.array([-25.0, 1.0, 3.0]))


def test_backward_elimination_finds_the_misclick_only():
    from apdesk.core.correlation import fundamental_from_pixels
    from apdesk.core.epipoles import epipolar_line_pixels

    xl, xr = synthetic_pair()
    assert not flag_large_residuals(xl, xr).mask.any()
    F = fundamental_from_pixels(xl, xr)
    for k in (3, 17, 33):
        bad = xr.copy()
        a, b, _ = epipolar_line_pixels(F, xl[k], "left")
        bad[k] += 5.0 * np.array([a, b])  # across the epipolar line
        flags = flag_large_residuals(xl, bad)
        assert np.flatnonzero(flags.mask).tolist() == [k]
        assert flags.residual[k] == pytest.approx(5.0, abs=1.0)
        # The threshold comes from the points without the mis-click: near the noise level.
        assert flags.threshold < 2.0
    # Two mis-clicks, one of them a check point (not used in the fit).
    used = np.ones(len(xl), bool)
    used[8] = False
    bad = xr.copy()
    bad[[5, 8]] += [[0.0, 6.0], [0.0, -6.0]]
    flags = flag_large_residuals(xl, bad, used)
    assert set(np.flatnonzero(flags.mask)) == {5, 8}
    # Too few points or degenerate input: nothing flagged, no exception.
    assert not flag_large_residuals(xl[:7], xr[:7]).mask.any()
    assert flag_large_residuals(np.zeros((10, 2)), np.zeros((10, 2))).threshold is None


# ---- the GUI side of the fine-tune --------------------------------------------------

def test_refine_against_anchor_uses_other_image_and_epipolar_line():
    from apdesk.qt.refine_ui import RefineSettings, refine_against_anchor

    shift = np.array([1.7, 0.0])  # a normal-case pair: epipolar lines are rows
    left = as_uint8(texture(160, 200))
    right = as_uint8(texture(160, 200, warp=lambda x, y: (x - shift[0], y - shift[1])))
    images = {"left": left, "right": right}
    # F of a pure x-shift: [xl, yl, 1] F [xr, yr, 1]ᵀ = yr - yl.
    F = np.array([[0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    res = refine_against_anchor(images, "left", (90.0, 70.0), "right", (93.0, 74.0), F=F)
    assert res.ok, res.message
    assert res.xy[1] == pytest.approx(70.0, abs=1e-9)        # on the row of the left point
    assert res.xy[0] == pytest.approx(91.7, abs=0.1)
    # The other direction: first click in the right image, second in the left.
    back = refine_against_anchor(images, "right", (121.7, 50.0), "left", (118.0, 52.0),
                                 settings=RefineSettings(patch=15, search=8))
    assert back.ok and np.hypot(back.xy[0] - 120.0, back.xy[1] - 50.0) < 0.1
    assert not refine_against_anchor(images, "left", (1, 1), "left", (1, 1))
    missing = refine_against_anchor({"left": left}, "left", (90, 70), "right", (93, 74))
    assert not missing and missing.xy == (93.0, 74.0) and "loaded" in missing.message


def test_refine_partner_hook_and_settings_panel(qtbot):
    from apdesk.project.model import Project
    from apdesk.qt.refine_ui import ENABLED_KEY, PARAMETERS_KEY, RefinePanel, RefineSettings, refine_partner

    project = Project()
    project.set_setting(PARAMETERS_KEY, {"patch": 31, "search": "x"})
    assert RefineSettings.of_project(project) == RefineSettings()  # bad field: defaults
    # An older version's project key for "every new click" is kept in the file and not read:
    # the operator's setting (every_click) decides.
    project.set_setting(ENABLED_KEY, True)
    project.set_setting(PARAMETERS_KEY, {"patch": 31, "threshold": 0.8})
    ignored = RefinePanel(project)
    qtbot.addWidget(ignored)
    assert ignored.settings() == RefineSettings(False, 31, 15, 0.8)
    panel = RefinePanel(project, every_click=True)
    qtbot.addWidget(panel)
    assert panel.settings() == RefineSettings(True, 31, 15, 0.8)
    seen = []
    panel.settings_changed.connect(seen.append)
    panel.search_box.setValue(25)
    assert project.settings[PARAMETERS_KEY]["search"] == 25 and seen[-1]["search"] == 25
    panel.enabled_box.setChecked(False)
    assert not panel.settings().enabled and project.settings[ENABLED_KEY] is True  # the project untouched

    # The window hook, with a stand-in window (panes with pyramids, F, status bar).
    left = as_uint8(texture(120, 120))
    right = as_uint8(texture(120, 120, warp=lambda x, y: (x - 0.6, y + 0.3)))
    messages = []
    window = SimpleNamespace(
        project=project, fundamental=None, show_message=messages.append, refine_panel=panel,
        panes={"left": SimpleNamespace(pyramid=SimpleNamespace(base=left)),
               "right": SimpleNamespace(pyramid=SimpleNamespace(base=right))})
    res = refine_partner(window, "left", (60.0, 60.0), "right", (62.0, 58.0))
    assert res.ok and np.hypot(res.xy[0] - 60.6, res.xy[1] - 59.7) < 0.1
    assert messages[-1].startswith("Fine-tuned: correlation")
    assert panel.result_label.text().startswith("accepted: correlation")
    window.panes["right"] = SimpleNamespace(pyramid=None)
    res = refine_partner(window, "left", (60.0, 60.0), "right", (62.0, 58.0))
    assert not res and res.xy == (62.0, 58.0) and messages[-1].startswith("Fine-tune refused")
