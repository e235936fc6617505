"""Robust control input for the resection: the plane of the 8-parameter step is chosen from the control.

Seeded synthetic frame photographs (apdesk.core.resection.simulate_photograph); every result is compared
with the scene's truth. Before the control plane was chosen from the control, the plane was "the points
whose Z equals the first row's Z to 1e-9": jittered flat ground and an off-plane first row failed.
"""

import json
import math

import numpy as np
import pytest

from apdesk.cli import main
from apdesk.core.control_plane import control_plane_of_points
from apdesk.core.eight_parameter import NOTE_QUANTITY_TABLE, coefficients_from_matrix, note_quantities, translation
from apdesk.core.resection import orient_photograph, project_collinearity, simulate_photograph
from apdesk.core.rotations import rotation_x

F = 152.0
NOISE_MM = 0.005


def _scene(seed: int, n_points: int = 12):
    """An exactly planar scene (Z = 250) with 5 µm image noise, and the same noise draw for variants."""
    rng = np.random.default_rng(seed)
    sim = simulate_photograph(rng, math.radians(rng.uniform(3, 25)), rng.uniform(-math.pi, math.pi),
                              rng.uniform(-math.pi, math.pi), n_points=n_points)
    noise = rng.normal(0.0, NOISE_MM, sim["image"].shape)
    return sim, noise, rng


def _observed(sim, obj, noise):
    return project_collinearity(obj, sim["truth"], F) + noise


def _errors_in_sigma(sol, truth):
    p, s = sol.resection.parameters, sol.resection.sigma
    d = p - truth
    d[:3] = (d[:3] + math.pi) % (2 * math.pi) - math.pi
    return np.abs(d) / s


@pytest.mark.parametrize("seed", range(8))
def test_flat_control_jittered_by_2cm_is_as_accurate_as_exactly_planar_control(seed):
    sim, noise, rng = _scene(seed)
    exact = sim["object"]
    jittered = exact.copy()
    jittered[:, 2] += rng.uniform(-0.02, 0.02, len(exact))  # surveyed flat ground: +-2 cm
    sol_exact = orient_photograph(_observed(sim, exact, noise), exact, F)
    sol_jit = orient_photograph(_observed(sim, jittered, noise), jittered, F)
    assert sol_exact and sol_jit, sol_jit.error_message
    assert sol_jit.plane.all()  # every point is within the robust tolerance of the best-fit plane
    plane = sol_jit.control_plane
    assert plane.rule == "robust" and 0.02 <= plane.tolerance < 1.0 and not plane.horizontal
    # the same accuracy: both within 5 sigma (t with 18 dof) of the truth, with the same sigma (the same geometry)
    assert _errors_in_sigma(sol_exact, sim["truth"]).max() < 5.0
    assert _errors_in_sigma(sol_jit, sim["truth"]).max() < 5.0
    assert np.allclose(sol_jit.resection.sigma, sol_exact.resection.sigma, rtol=0.02)
    # and the two estimates differ by far less than sigma: 2 cm at 1500 m is 0.2 µm in the image
    diff = np.abs(sol_jit.resection.parameters - sol_exact.resection.parameters)
    assert (diff / sol_exact.resection.sigma).max() < 0.2


@pytest.mark.parametrize("seed", range(8))
def test_an_off_plane_first_row_is_left_out_of_the_approximation_only(seed):
    sim, noise, rng = _scene(100 + seed)
    exact = sim["object"]
    roof = exact.copy()
    roof[0, 2] += 25.0  # the first row is a roof corner, 25 m above the ground
    sol_exact = orient_photograph(_observed(sim, exact, noise), exact, F)
    sol = orient_photograph(_observed(sim, roof, noise), roof, F)
    assert sol, sol.error_message
    assert not sol.plane[0] and sol.plane[1:].all()
    assert sol.control_plane.horizontal and sol.control_plane.point[2] == 250.0  # the ground, exactly
    assert len(sol.resection.residuals) == len(roof)  # the resection uses all points, the roof corner too
    assert _errors_in_sigma(sol, sim["truth"]).max() < 5.0
    assert np.allclose(sol.resection.sigma, sol_exact.resection.sigma, rtol=0.1)
    text = sol.control_plane.explanation([f"p{k}" for k in range(len(roof))])
    assert f"{len(roof) - 1} of {len(roof)} points" in text and "p0 (+25)" in text and "Z = 250" in text


def test_a_sloping_field_is_taken_in_its_own_plane_frame():
    """Control on a plane sloping 6 degrees: the approximation in the plane frame, mapped back, is exact."""
    rng = np.random.default_rng(9)
    sim = simulate_photograph(rng, math.radians(14), 0.7, -1.9, n_points=10)
    centre = sim["object"].mean(axis=0)
    slope = rotation_x(math.radians(6.0))
    obj = centre + (sim["object"] - centre) @ slope.T
    img = project_collinearity(obj, sim["truth"], F)
    sol = orient_photograph(img, obj, F)
    assert sol and sol.plane.all()
    assert math.isclose(math.degrees(sol.control_plane.tilt), 6.0, abs_tol=1e-9)
    # noise-free: the approximation itself is the truth (the note's inversion is exact in the plane frame)
    ap = sol.approximation.parameters
    assert np.abs(ap[:3] - sim["truth"][:3]).max() < 1e-8 and np.abs(ap[3:] - sim["truth"][3:]).max() < 1e-4
    assert np.abs(sol.resection.parameters - sim["truth"]).max() < 1e-6


def test_marked_points_and_a_given_tolerance_choose_the_plane():
    sim, noise, rng = _scene(77)
    obj = sim["object"].copy()
    obj[:4, 2] += np.array([3.0, -2.5, 8.0, 12.0])  # four points on mounds
    img = _observed(sim, obj, noise)
    marked = np.zeros(len(obj), bool)
    marked[4:9] = True
    sol = orient_photograph(img, obj, F, plane_marked=marked)
    assert sol and np.array_equal(sol.plane, marked) and sol.control_plane.rule == "marked"
    sol = orient_photograph(img, obj, F, plane_tolerance=3.5)  # takes the two points within 3.5 m as well
    assert sol and sol.plane.sum() == len(obj) - 2 and not sol.plane[2] and not sol.plane[3]
    assert sol.control_plane.rule == "tolerance"
    assert _errors_in_sigma(sol, sim["truth"]).max() < 5.0


def test_exactly_planar_control_keeps_the_exact_plane_and_no_frame_change():
    sim, _, _ = _scene(5)
    plane = control_plane_of_points(sim["object"])
    assert plane and plane.mask.all() and plane.horizontal and plane.rms_distance == 0.0
    assert np.array_equal(plane.in_plane_frame(sim["object"]), sim["object"])
    assert "exactly on one plane" in plane.explanation()


def test_note_quantities_reproduce_the_coefficients_and_the_true_tilt_and_height():
    """α', d, e, h', α, d', e', f' put into the corrected forward formulas [17]-[23] give the fitted map;
    t and h are the camera's true tilt and height above the plane (noise-free)."""
    rng = np.random.default_rng(31)
    for _ in range(10):
        tilt = rng.uniform(0.05, 0.9)
        sim = simulate_photograph(rng, tilt, rng.uniform(-3, 3), rng.uniform(-3, 3), n_points=8)
        sol = orient_photograph(sim["image"], sim["object"], F)
        q = {x.key: x.value for x in sol.note_quantities}
        assert list(q) == list(NOTE_QUANTITY_TABLE)  # all ten, in the note's order
        a, ap_, d, e, dp, ep, hp = q["alpha"], q["alpha_p"], q["d"], q["e"], q["d_p"], q["e_p"], q["h_p"]
        g = q["f_p"] - dp
        forward = np.array([d + hp * (dp * math.cos(a) + ep * math.sin(a)) / g,
                            (hp * math.cos(ap_ + a) - d * math.cos(ap_)) / g,
                            (hp * math.sin(ap_ + a) - d * math.sin(ap_)) / g,
                            e + hp * (-dp * math.sin(a) + ep * math.cos(a)) / g,
                            (-hp * math.sin(ap_ + a) - e * math.cos(ap_)) / g,
                            (hp * math.cos(ap_ + a) - e * math.sin(ap_)) / g,
                            -math.cos(ap_) / g, -math.sin(ap_) / g])
        fit = sol.fit
        centred = translation(-fit.plane_centroid) @ fit.M_star @ translation(fit.image_centroid)
        assert np.allclose(forward, coefficients_from_matrix(centred), rtol=1e-9, atol=1e-9)
        assert math.isclose(q["t"], tilt, abs_tol=1e-9)
        assert math.isclose(q["h"], sim["truth"][5] - 250.0, rel_tol=1e-9)
        assert math.isclose(q["f_p"], F / math.sin(tilt), rel_tol=1e-9)


def test_vertical_photograph_has_only_t_and_h():
    rng = np.random.default_rng(3)
    sim = simulate_photograph(rng, 0.0, 0.4, 0.0, n_points=8)
    sol = orient_photograph(sim["image"], sim["object"], F)
    assert [q.key for q in sol.note_quantities] == ["t", "h"]
    assert note_quantities(type(sol.approximation).failed("x", "y")) == ()


def _write_csv(path, ids, xy, xyz):
    rows = ["id,x,y,X,Y,Z"] + [f"{i},{a!r},{b!r},{X!r},{Y!r},{Z!r}" for i, (a, b), (X, Y, Z) in zip(ids, xy.tolist(), xyz.tolist())]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def test_cli_resects_jittered_ground_with_an_off_plane_first_row_and_says_which_points_it_took(tmp_path, capsys):
    sim, noise, rng = _scene(42)
    obj = sim["object"].copy()
    obj[:, 2] += rng.uniform(-0.02, 0.02, len(obj))
    obj[0, 2] += 12.0  # and the first row is not on the ground at all
    ids = [f"g{k}" for k in range(len(obj))]
    path = _write_csv(tmp_path / "ctl.csv", ids, _observed(sim, obj, noise), obj)
    assert main(["resect", "--points", path, "--focal", "152", "--film", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    plane = data["plane"]
    assert plane["ids"] == ids[1:] and [p["id"] for p in plane["not_on_plane"]] == ["g0"]
    assert 11.9 < plane["not_on_plane"][0]["distance"] < 12.1 and plane["rule"] == "robust"
    assert "g0 (+12" in plane["message"] and f"{len(ids) - 1} of {len(ids)}" in plane["message"]
    assert len(data["residuals"]) == len(ids)
    ref, truth = data["refined"], sim["truth"]
    for k, name in enumerate(("XL", "YL", "ZL")):
        assert abs(ref[name] - truth[3 + k]) < 4 * ref["sigma"][name]
    nq = data["note_quantities"]
    assert list(nq) == list(NOTE_QUANTITY_TABLE)
    assert nq["alpha_p"]["symbol"] == "α'" and nq["t"]["unit"] == "deg"
    assert math.isclose(math.radians(nq["t"]["value"]), nq["t"]["value_rad"])
    # the readable report says the same
    assert main(["resect", "--points", path, "--focal", "152", "--film"]) == 0
    text = capsys.readouterr().out
    assert plane["message"] in text and "f'=" in text and "h'=" in text and "α'=" in text


def test_cli_plane_points_and_tolerance(tmp_path, capsys):
    sim, noise, _ = _scene(43)
    ids = [f"g{k}" for k in range(len(sim["object"]))]
    path = _write_csv(tmp_path / "ctl.csv", ids, _observed(sim, sim["object"], noise), sim["object"])
    assert main(["resect", "--points", path, "--focal", "152", "--film", "--json", "--plane-points", "g1,g2,g3,g5"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["plane"]["ids"] == ["g1", "g2", "g3", "g5"] and data["plane"]["rule"] == "marked"
    assert main(["resect", "--points", path, "--focal", "152", "--film", "--json", "--plane-points", "g1,zz"]) == 2
    err = json.loads(capsys.readouterr().out)["error"]
    assert err["code"] == "unknown_point" and "zz" in err["message"]
    assert main(["resect", "--points", path, "--focal", "152", "--film", "--json", "--plane-tolerance", "-1"]) == 2
    assert json.loads(capsys.readouterr().out)["error"]["code"] == "bad_arguments"


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_facade_photographed_from_either_side_is_resected(side):
    """Control on a vertical plane (a facade, terrestrial photograph 26 m away): the plane is taken in its
    own frame, from the side the camera is on (the normal's sign of a vertical plane says nothing)."""
    from apdesk.core.rotations import opk_from_rotation, rotation_from_opk

    M_facade = rotation_from_opk(math.radians(-8.0), math.radians(38.0), 0.0)  # looking at Z = 0 from +Z
    L_facade = np.array([12.0, 7.5, 0.0]) - 26.0 * (M_facade.T @ np.array([0.0, 0.0, -1.0]))
    W = np.array([[side, 0.0, 0.0], [0.0, 0.0, -side], [0.0, 1.0, 0.0]])  # facade (X, Y, 0) -> world, Z up
    rng = np.random.default_rng(12)
    facade = np.column_stack([rng.uniform(0, 24, 12), rng.uniform(0, 15, 12), np.zeros(12)])
    world = facade @ W.T
    M = M_facade @ W.T
    truth = np.array([*opk_from_rotation(M), *(W @ L_facade)])
    sol = orient_photograph(project_collinearity(world, truth, 50.0), world, 50.0)
    assert sol, sol.error_message
    assert math.isclose(math.degrees(sol.control_plane.tilt), 90.0, abs_tol=1e-9) and sol.plane.all()
    d = sol.resection.parameters - truth
    d[:3] = (d[:3] + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(d).max() < 1e-8
