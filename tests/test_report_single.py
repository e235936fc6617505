"""``apdesk report`` of a single photograph: the 8 parameters with residuals, the note's quantities, approximation,
refinement ± σ and the residual vectors, compared with the seeded truth of a synthetic photograph."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core.resection import simulate_photograph
from apdesk.project.single_photo import SinglePhotoState, orient
from test_report import _numbers, _Tables

PIXEL, PP, TILT, HEIGHT = 0.02, (5749.5, 5749.5), math.radians(18.0), 1500.0


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A seeded, noise-free photograph of a plane (Z = 250), as a project with only a single_photo section."""
    sim = simulate_photograph(np.random.default_rng(11), TILT, math.radians(35.0), math.radians(-120.0), n_points=9,
                              height=HEIGHT)
    film = sim["image"]
    pixels = np.column_stack([film[:, 0] / PIXEL + PP[0], -film[:, 1] / PIXEL + PP[1]])
    section = {"side": "left", "focal_mm": 152.0, "pixel_size_mm": PIXEL, "principal_point_px": list(PP),
               "points": [{"id": f"P{k}", "xy": [float(v) for v in xy], "xyz": [float(v) for v in X]}
                          for k, (xy, X) in enumerate(zip(pixels, sim["object"]))]}
    folder = tmp_path_factory.mktemp("single")
    path = folder / "single.apdesk.json"
    path.write_text(json.dumps({"format": "apdesk-project", "version": 1, "images": {"left": None, "right": None},
                                "settings": {}, "points": [], "single_photo": section}), encoding="utf-8")
    out = folder / "r.html"
    assert main(["report", str(path), "--out", str(out)]) == 0
    parser = _Tables()
    parser.feed(out.read_text(encoding="utf-8"))
    return {"tables": parser.tables, "truth": sim["truth"], "state": SinglePhotoState.from_section(section),
            "html": out.read_text(encoding="utf-8")}


def _rows(scene, table):
    return {r[0]: r[1:] for r in scene["tables"][table][1:]}


def test_the_refinement_is_the_seeded_orientation_with_its_sigma(scene):
    rows = _rows(scene, "single-resection")
    got = np.array([float(rows[k][0]) for k in ("\u03c9 [\u00b0]", "\u03c6 [\u00b0]", "\u03ba [\u00b0]")])
    truth = np.degrees(scene["truth"][:3])
    assert np.abs((got - truth + 180) % 360 - 180).max() < 1e-5
    np.testing.assert_allclose([float(rows[k][0]) for k in ("XL", "YL", "ZL")], scene["truth"][3:], rtol=0, atol=1e-4)
    assert all(float(r[1]) >= 0 for r in rows.values())  # ± σ, never NaN
    residuals = np.array([[float(v) for v in r] for r in _rows(scene, "single-residuals").values()])
    assert residuals.shape == (9, 2) and np.abs(residuals).max() < 1e-3  # µm: exact data


def test_the_note_s_quantities_are_printed_and_t_h_are_the_seeded_tilt_and_height(scene):
    rows = _rows(scene, "single-note")
    expected = orient(scene["state"]).note_quantities
    assert list(rows) == [q.symbol for q in expected]
    for q in expected:
        assert float(rows[q.symbol][0]) == pytest.approx(q.display_value, abs=1e-8)
    assert float(rows["t"][0]) == pytest.approx(math.degrees(TILT), abs=1e-6)
    assert float(rows["h"][0]) == pytest.approx(HEIGHT, abs=1e-3)


def test_the_eight_parameters_and_the_approximation_are_the_solution_s(scene):
    sol = orient(scene["state"])
    c = sol.fit.as_dict()
    rows = _rows(scene, "single-eight")
    printed = [float(v) for v in (*rows["a"], *rows["b"], *rows["c"][1:])]
    np.testing.assert_allclose(printed, [c[k] for k in ("a0", "a1", "a2", "b0", "b1", "b2", "c1", "c2")],
                               rtol=1e-9, atol=1e-9)
    assert len(scene["tables"]["single-eight-residuals"]) == 1 + int(sol.plane.sum())
    approx = _numbers(scene["tables"]["single-approximation"][1])
    assert approx[3] == pytest.approx(math.degrees(TILT), abs=1e-4)  # tilt of the approximation
    assert "Stereo pair: not reported" in scene["html"]
    assert "data:image/png;base64," in scene["html"]  # the residual-vector figure


def test_a_scanned_photograph_with_fiducials_reports_its_interior_orientation(tmp_path):
    """8 fiducials, a known affine scan (rotated, sheared, 21 x 19 µm pixels): the report's fiducial residuals
    vanish and the control points' film coordinates, hence the resection, are those of the true film."""
    from apdesk.core.fiducials import apply_one_last, scan_affinity

    sim = simulate_photograph(np.random.default_rng(5), TILT, math.radians(35.0), math.radians(-120.0), n_points=9,
                              height=HEIGHT)
    H = scan_affinity((0.021, 0.019), math.radians(0.7), math.radians(0.2), (11000, 12000))  # film mm -> px
    marks = np.array([[-110, -110], [110, -110], [110, 110], [-110, 110], [0, -112], [112, 0], [0, 112], [-112, 0]],
                     float)
    section = {"side": "left", "focal_mm": 152.0, "pixel_size_mm": 0.02, "principal_point_px": [0.0, 0.0],
               "points": [{"id": f"P{k}", "xy": [float(v) for v in xy], "xyz": [float(v) for v in X]}
                          for k, (xy, X) in enumerate(zip(apply_one_last(H, sim["image"]), sim["object"]))],
               "fiducials": [{"id": f"F{k + 1}", "xy": [float(v) for v in xy], "film_mm": [float(v) for v in m]}
                             for k, (xy, m) in enumerate(zip(apply_one_last(H, marks), marks))],
               "interior": "affine"}
    path = tmp_path / "scan.apdesk.json"
    path.write_text(json.dumps({"format": "apdesk-project", "version": 1, "images": {"left": None, "right": None},
                                "settings": {}, "points": [], "single_photo": section}), encoding="utf-8")
    out = tmp_path / "r.html"
    assert main(["report", str(path), "--out", str(out), "--no-figures"]) == 0
    parser = _Tables()
    parser.feed(out.read_text(encoding="utf-8"))
    fiducials = parser.tables["single-fiducials"][1:]
    assert [r[0] for r in fiducials] == [f"F{k}" for k in range(1, 9)]
    assert np.abs(np.array([[float(v) for v in r[5:7]] for r in fiducials])).max() < 1e-3  # µm
    control = {r[0]: r for r in parser.tables["single-control"][1:]}
    film = np.array([[float(control[f"P{k}"][3]), float(control[f"P{k}"][4])] for k in range(9)])
    np.testing.assert_allclose(film, sim["image"], rtol=0, atol=1e-6)
    rows = {r[0]: r[1:] for r in parser.tables["single-resection"][1:]}
    np.testing.assert_allclose([float(rows[k][0]) for k in ("XL", "YL", "ZL")], sim["truth"][3:], rtol=0, atol=1e-4)
