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
