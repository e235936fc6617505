"""Fiducial interior orientation: scanner pixels -> calibrated film coordinates, and the resection from it.

Seeded synthetic scanned photographs: the 8 fiducials of a 230 mm aerial camera (apdesk.core.fiducials
STANDARD_FIDUCIALS_MM), a known affine scan distortion (pixel 12.10 x 11.95 µm, the film turned 0.7 deg on the
platen, scanner axes 0.05 deg off perpendicular), the fiducials measured with 5 µm noise.
"""

import json
import math

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core.fiducials import STANDARD_FIDUCIALS_MM, apply_one_last, fit_fiducials, scan_affinity
from apdesk.core.resection import orient_photograph, simulate_photograph
from apdesk.io.errors import FormatError
from apdesk.io.fiducial_csv import CALIBRATION_COLUMNS, FIDUCIAL_COLUMNS, read_fiducial_csv, write_fiducial_csv

F = 152.0
PIXEL = (0.01210, 0.01195)
SCAN = (19200, 19400)
NOISE_UM = 5.0  # the fiducials' measuring precision: rms length of the 2-D measuring error
IDS = list(STANDARD_FIDUCIALS_MM)
FILM = np.array(list(STANDARD_FIDUCIALS_MM.values()))


def _scanner(rotation_deg=0.7, shear_deg=0.05):
    return scan_affinity(PIXEL, math.radians(rotation_deg), math.radians(shear_deg), SCAN)


def _measured_fiducials(rng, to_px):
    """Fiducials on the scan, measured with NOISE_UM (2-D rms), in pixels."""
    sigma_mm = NOISE_UM / 1000.0 / math.sqrt(2.0)
    return apply_one_last(to_px, FILM + rng.normal(0.0, sigma_mm, FILM.shape))


def test_film_coordinates_come_back_within_2um_rms():
    """Over 200 seeded scans: the film coordinates of points all over the format, from their scanner pixels
    through the fitted affine map, against the truth."""
    rng = np.random.default_rng(2024)
    to_px = _scanner()
    errors = []
    for _ in range(200):
        fit = fit_fiducials(_measured_fiducials(rng, to_px), FILM, "affine")
        assert fit and fit.dof == 10
        film = rng.uniform(-110.0, 110.0, (30, 2))
        back = fit.film_from_scanner(apply_one_last(to_px, film))
        errors.append(1000.0 * (back - film))
    errors = np.concatenate(errors)
    rms_per_coordinate = float(np.sqrt(np.mean(errors**2)))
    rms_length = float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
    assert rms_per_coordinate < 2.0, rms_per_coordinate
    # and it is what least squares predicts: sigma (1/8 + x^2/sum x^2 + y^2/sum y^2) averaged over the format
    sigma = NOISE_UM / math.sqrt(2.0)
    sxx = float(np.sum(FILM[:, 0] ** 2 - FILM[:, 0].mean() ** 2))
    predicted = sigma * math.sqrt(1 / 8 + (110.0**2 / 3) / sxx * 2)
    assert 0.85 * predicted < rms_per_coordinate < 1.15 * predicted
    assert rms_length < math.sqrt(2) * 2.0


def test_the_fit_recovers_the_scanner_and_its_residuals_match_the_noise():
    rng = np.random.default_rng(7)
    to_px = _scanner(rotation_deg=-1.3, shear_deg=0.08)
    sigma0 = []
    for _ in range(100):
        fit = fit_fiducials(_measured_fiducials(rng, to_px), FILM)
        sigma0.append(fit.sigma0_um)
    assert np.allclose(fit.pixel_size_um, [1000 * PIXEL[0], 1000 * PIXEL[1]], rtol=1e-3)
    assert abs(fit.rotation_deg + 1.3) < 0.01 and abs(fit.shear_deg - 0.08) < 0.01 and not fit.mirrored
    # sigma0 estimates the per-coordinate noise
    assert math.isclose(float(np.sqrt(np.mean(np.square(sigma0)))), NOISE_UM / math.sqrt(2), rel_tol=0.1)
    assert np.allclose(fit.residuals_um, 1000 * (FILM - fit.film_from_scanner(fit.scanner_px)))
    assert math.isclose(fit.rms_um, float(np.sqrt(np.mean(np.sum(fit.residuals_um**2, axis=1)))))


def test_a_mirrored_scan_is_absorbed_by_the_fiducials():
    to_px = np.diag([-1.0, 1.0, 1.0]) @ _scanner()  # scanned emulsion up
    fit = fit_fiducials(apply_one_last(to_px, FILM), FILM)
    assert fit and fit.mirrored and fit.rms_um < 1e-6
    film = np.array([[10.0, -20.0], [-80.0, 95.0]])
    assert np.allclose(fit.film_from_scanner(apply_one_last(to_px, film)), film, atol=1e-9)


def test_projective_fits_a_tilted_film_the_affine_cannot():
    to_px = _scanner().copy()
    to_px[2, :2] = [1e-6, -8e-7]  # the film not flat on the platen: a slight projectivity
    px = apply_one_last(to_px, FILM)
    affine = fit_fiducials(px, FILM, "affine")
    projective = fit_fiducials(px, FILM, "projective")
    assert projective and projective.dof == 8 and projective.rms_um < 1e-6
    assert affine.rms_um > 5.0
    film = np.array([[33.0, 44.0], [-100.0, -7.0]])
    assert np.allclose(projective.film_from_scanner(apply_one_last(to_px, film)), film, atol=1e-8)
    assert np.allclose(projective.scanner_from_film(film), apply_one_last(to_px, film), atol=1e-6)


@pytest.mark.parametrize("case, code", [("two", "too_few_fiducials"), ("line", "collinear_fiducials"),
                                        ("model", "bad_model"), ("nan", "bad_input"), ("three_proj", "too_few_fiducials")])
def test_bad_fiducials_say_why(case, code):
    px = apply_one_last(_scanner(), FILM)
    film, model = FILM.copy(), "affine"
    if case == "two":
        px, film = px[:2], film[:2]
    if case == "line":
        film = np.column_stack([film[:, 0], 2 * film[:, 0]])
    if case == "model":
        model = "spline"
    if case == "nan":
        px[3, 0] = np.nan
    if case == "three_proj":
        px, film, model = px[:3], film[:3], "projective"
    fit = fit_fiducials(px, film, model)
    assert not fit and fit.error_code == code and fit.error_message


def test_resection_from_scanner_pixels_equals_the_one_from_true_film_coordinates_within_its_sigma():
    for seed in range(6):
        rng = np.random.default_rng(300 + seed)
        sim = simulate_photograph(rng, math.radians(rng.uniform(3, 20)), rng.uniform(-3, 3), rng.uniform(-3, 3),
                                  n_points=12, noise_mm=0.005)
        to_px = _scanner(rotation_deg=rng.uniform(-2, 2), shear_deg=rng.uniform(-0.1, 0.1))
        fit = fit_fiducials(_measured_fiducials(rng, to_px), FILM)
        scanner = apply_one_last(to_px, sim["image"])  # the control measured on the scan
        from_scan = orient_photograph(fit.film_from_scanner(scanner), sim["object"], F)
        from_film = orient_photograph(sim["image"], sim["object"], F)
        assert from_scan and from_film
        diff = from_scan.resection.parameters - from_film.resection.parameters
        assert np.all(np.abs(diff) < from_film.resection.sigma), (seed, diff / from_film.resection.sigma)


def test_fiducial_csv_round_trip_and_errors(tmp_path):
    px = apply_one_last(_scanner(), FILM)
    path = tmp_path / "fid.csv"
    write_fiducial_csv(path, IDS, np.column_stack([px, FILM]))
    table = read_fiducial_csv(path)
    assert table.columns == FIDUCIAL_COLUMNS and table.ids == IDS
    assert np.array_equal(table.column("x", "y"), px) and np.array_equal(table.column("film_x", "film_y"), FILM)
    cal = tmp_path / "cal.csv"
    write_fiducial_csv(cal, IDS, FILM, CALIBRATION_COLUMNS)
    assert read_fiducial_csv(cal).columns == CALIBRATION_COLUMNS
    bad = tmp_path / "bad.csv"
    bad.write_text("id,x,y,film_x,film_y\nF1,1,2,abc,4\n")
    with pytest.raises(FormatError) as err:
        read_fiducial_csv(bad)
    assert err.value.code == "bad_number" and "line 2" in err.value.message and "film_x" in err.value.message
    empty = tmp_path / "empty.csv"
    empty.write_text("id,x,y,film_x,film_y\n")
    with pytest.raises(FormatError) as err:
        read_fiducial_csv(empty)
    assert "no fiducials" in err.value.message


def test_cli_resect_with_fiducials_matches_the_true_film_resection(tmp_path, capsys):
    rng = np.random.default_rng(99)
    sim = simulate_photograph(rng, math.radians(9.0), 2.1, -0.4, n_points=12, noise_mm=0.005)
    to_px = _scanner()
    fid_px = _measured_fiducials(rng, to_px)
    fid = tmp_path / "fid.csv"
    write_fiducial_csv(fid, IDS, np.column_stack([fid_px, FILM]))
    ids = [f"c{k}" for k in range(12)]
    scanner = apply_one_last(to_px, sim["image"] + [0.010, -0.020])  # the PP 10, -20 µm off the fiducial centre
    ctl = tmp_path / "ctl.csv"
    ctl.write_text("id,x,y,X,Y,Z\n" + "".join(f"{i},{a!r},{b!r},{X!r},{Y!r},{Z!r}\n" for i, (a, b), (X, Y, Z)
                                              in zip(ids, scanner.tolist(), sim["object"].tolist())))
    argv = ["resect", "--points", str(ctl), "--focal", "152", "--fiducials", str(fid),
            "--principal-point-film", "0.010,-0.020", "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    io = data["interior_orientation"]
    assert io["model"] == "affine" and [f["id"] for f in io["fiducials"]] == IDS and io["dof"] == 10
    assert 1.0 < io["rms_um"] < 10.0 and np.allclose(io["pixel_size_um"], [12.10, 11.95], rtol=1e-3)
    truth = orient_photograph(sim["image"], sim["object"], F).resection
    ref = data["refined"]
    for k, name in enumerate(("XL", "YL", "ZL")):
        assert abs(ref[name] - truth.parameters[3 + k]) < truth.sigma[3 + k]
    for r in data["residuals"]:  # film residual -> scanner pixels through the fit's Jacobian (~ the scanner's own)
        expected = to_px[:2, :2] @ np.array(r["image_mm"])
        assert np.allclose(r["image_px"], expected, rtol=0, atol=2e-3 * np.abs(expected).max())
    assert main(argv[:-1] + ["--fiducial-model", "projective"]) == 0
    text = capsys.readouterr().out
    assert "interior orientation: projective from 8 fiducials" in text and "F8" in text
    # bad input: a fiducial file with too few rows, or --principal-point with --fiducials
    few = tmp_path / "few.csv"
    write_fiducial_csv(few, IDS[:2], np.column_stack([fid_px[:2], FILM[:2]]))
    assert main(["resect", "--points", str(ctl), "--focal", "152", "--fiducials", str(few), "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["error"]["code"] == "too_few_fiducials"
    assert main(["resect", "--points", str(ctl), "--focal", "152", "--fiducials", str(fid), "--principal-point",
                 "1,2", "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["error"]["code"] == "bad_arguments"
