"""Malformed command lines: exit 2, one clear line (or one JSON object with --json), never a traceback."""

import json
import subprocess
import sys

import pytest


def run(*argv):
    return subprocess.run([sys.executable, "-m", "apdesk", *argv], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("argv", [["solve", "--bogus", "--json"], ["export", "--json"], ["resect", "--json"]])
def test_argument_errors_are_one_json_object(argv):
    out = run(*argv)
    assert out.returncode == 2
    obj = json.loads(out.stdout)  # exactly one object, nothing else on stdout
    assert obj["ok"] is False and obj["error"]["code"] == "bad_arguments"
    assert obj["error"]["message"]
    assert "Traceback" not in out.stderr


def test_argument_errors_without_json_name_the_problem():
    out = run("export")
    assert out.returncode == 2
    assert out.stdout == ""
    assert "apdesk: error: export: the following arguments are required: --out" in out.stderr
    assert "Traceback" not in out.stderr


def test_unknown_gui_option():
    out = run("--no-such-option")
    assert out.returncode == 2
    assert "unrecognized arguments: --no-such-option" in out.stderr


def test_ascii_console_gets_escapes_not_a_traceback(tmp_path):
    import os

    env = dict(os.environ, PYTHONIOENCODING="ascii")
    out = subprocess.run([sys.executable, "-m", "apdesk", "solve", str(tmp_path / "nö such.csv")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and "\\xf6" in out.stderr


def test_rectify_refuses_to_overwrite_its_input(tmp_path):
    image = tmp_path / "photo.png"
    image.write_bytes(b"not read: refused before loading")
    points = tmp_path / "plane.csv"
    points.write_text("id,x,y,X,Y\n1,0,0,0,0\n2,10,0,1,0\n3,10,10,1,1\n4,0,10,0,1\n")
    out = run("rectify", "--image", str(image), "--points", str(points), "--gsd", "0.1", "--out", str(image), "--json")
    assert out.returncode == 2
    assert json.loads(out.stdout)["error"]["code"] == "would_overwrite_input"
    assert image.read_bytes() == b"not read: refused before loading"


def test_model_refuses_overflowing_coordinates():
    from apdesk.project import Point, Project, ProjectError

    with pytest.raises(ProjectError) as info:
        Project().add_point(Point("a", None, (10**400, 1)))
    assert info.value.code == "bad_coordinate"


@pytest.mark.parametrize("typed, meant", [("sovle", "solve"), ("exprot", "export"), ("Resect", "resect")])
def test_a_mistyped_subcommand_gets_did_you_mean(typed, meant, tmp_path):
    out = subprocess.run([sys.executable, "-m", "apdesk", typed, "--json"], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert out.returncode == 2
    error = json.loads(out.stdout)["error"]
    assert error["code"] == "unknown_command" and f"did you mean 'apdesk {meant}'?" in error["message"]
    plain = subprocess.run([sys.executable, "-m", "apdesk", typed], capture_output=True, text=True, timeout=120,
                           cwd=tmp_path)
    assert plain.returncode == 2 and f"did you mean 'apdesk {meant}'?" in plain.stderr
    assert "Traceback" not in plain.stderr


def test_a_file_named_like_a_subcommand_is_never_second_guessed(tmp_path):
    from apdesk.cli import mistyped_subcommand

    (tmp_path / "sovle").write_text("not a project\n")
    assert mistyped_subcommand(str(tmp_path / "sovle")) is None  # a path
    assert mistyped_subcommand("pair.apdesk.json") is None  # a project name, even when missing
    assert mistyped_subcommand("photogrammetry") is None  # nothing close
    assert mistyped_subcommand("sovle") == "solve"
