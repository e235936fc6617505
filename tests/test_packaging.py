"""Packaging: the demo data and the icon are package data found through importlib.resources; one version; metadata.

The full install matrix (a fresh venv, ``--user``, a system Python, the frozen app) is
``packaging/check_dist.sh``; here the lookup runs in fresh interpreters against install layouts built in
tmp_path (the package copied to a site-packages folder with its data inside, as the wheel installs it).
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import runpy
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import cv2
import pytest

import apdesk
from apdesk import bundled_data
from apdesk.demo import resources
from apdesk.export.pipeline import is_protected, protected_directories

ROOT = Path(__file__).resolve().parents[1]
PACKAGING = ROOT / "packaging"
ICONS = ROOT / "apdesk" / "qt" / "icons"
ICON_SIZES = (16, 22, 24, 32, 48, 64, 128, 256)
#: Where an install puts a file of the checkout's resources/ (the wheel's layout, setup.py).
INSTALLED_DATA = Path("apdesk") / "resources"


def _pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _setup_arguments(monkeypatch) -> dict:
    """The keyword arguments setup.py hands to ``setuptools.setup`` (run from the checkout, nothing built)."""
    setuptools = pytest.importorskip("setuptools")  # not in every venv (Python >= 3.12, uv)
    captured: dict = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: captured.update(kwargs))
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    return captured


def _tracked(folder: str) -> list[str]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", folder], capture_output=True, text=True, check=True)
    return out.stdout.split()


def _install_copy(site_packages: Path, with_data: bool = True) -> Path:
    """``site_packages/apdesk``: the package as an install holds it (its demo data inside, no checkout beside)."""
    package = site_packages / "apdesk"
    shutil.copytree(ROOT / "apdesk", package, ignore=shutil.ignore_patterns("__pycache__"))
    if with_data:
        shutil.copytree(ROOT / "resources", site_packages / INSTALLED_DATA)
    return package


def _clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in (bundled_data.RESOURCES_ENV, "PYTHONPATH", "PYTHONUSERBASE")}
    env.update(extra)
    return env


def _run_python(python: str, code: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([python, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


FIND_DATA = ("import apdesk, apdesk.bundled_data as b; print(apdesk.__file__); print(b.resources_dir()); "
             "print(b.package_path('qt', 'icons', 'apdesk.svg'))")


def test_installed_package_finds_its_demo_data_and_icon_as_package_data(tmp_path):
    # pip install (any scheme): the package and its data in one site-packages folder, no resources/ beside it;
    # a fresh interpreter from a neutral folder, APDESK_RESOURCES unset
    site_packages = tmp_path / "lib" / "site-packages"
    _install_copy(site_packages)
    (tmp_path / "cwd").mkdir()
    out = _run_python(sys.executable, FIND_DATA, tmp_path / "cwd", _clean_env(PYTHONPATH=str(site_packages)))
    assert out.returncode == 0, out.stderr
    package_file, data, icon = (Path(line) for line in out.stdout.split("\n")[:3])
    assert package_file == site_packages / "apdesk" / "__init__.py"
    assert data == site_packages / INSTALLED_DATA
    assert icon == site_packages / "apdesk" / "qt" / "icons" / "apdesk.svg" and icon.is_file()


def test_user_install_finds_its_demo_data(tmp_path):
    # pip install --user: the package in the user site-packages of PYTHONUSERBASE (the base interpreter: a venv
    # has no user site), nothing on PYTHONPATH, sys.prefix knows nothing of it
    base_python = getattr(sys, "_base_executable", sys.executable)
    probe = _run_python(base_python, "import site, sys; print(site.ENABLE_USER_SITE); "
                        "print(site.getusersitepackages())", tmp_path, _clean_env(PYTHONUSERBASE=str(tmp_path / "ub")))
    enabled, user_site = probe.stdout.split()
    if enabled != "True":
        pytest.skip(f"{base_python} has no user site")
    _install_copy(Path(user_site))
    out = _run_python(base_python, FIND_DATA, tmp_path, _clean_env(PYTHONUSERBASE=str(tmp_path / "ub")))
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.split("\n")[1]) == Path(user_site) / INSTALLED_DATA


def test_checkout_and_environment_variable(tmp_path, monkeypatch):
    monkeypatch.delenv(bundled_data.RESOURCES_ENV, raising=False)
    assert resources.resources_dir() == ROOT / "resources"  # a checkout: beside the package
    own = tmp_path / "mine"
    own.mkdir()
    shutil.copy(ROOT / "resources" / "demo.apdesk.json", own)
    monkeypatch.setenv(bundled_data.RESOURCES_ENV, str(own))
    assert resources.resources_dir() == own


def test_missing_data_names_every_place_searched(tmp_path, monkeypatch):
    monkeypatch.delenv(bundled_data.RESOURCES_ENV, raising=False)
    package = _install_copy(tmp_path / "site-packages", with_data=False)
    with pytest.raises(resources.ResourcesNotFound) as caught:
        resources.resources_dir(package)
    assert caught.value.code == "demo_not_found"
    assert str(package / "resources") in caught.value.message
    assert str(tmp_path / "site-packages" / "resources") in caught.value.message
    assert bundled_data.RESOURCES_ENV in caught.value.message


def test_zip_import_says_it_cannot_serve_the_data(tmp_path):
    # the photographs are opened by path: a zipped package has no usable data, and says where it looked
    archive = tmp_path / "apdesk.zip"
    with zipfile.ZipFile(archive, "w") as zipped:
        for path in sorted((ROOT / "apdesk").rglob("*.py")):
            zipped.write(path, path.relative_to(ROOT).as_posix())
        zipped.write(ROOT / "resources" / "demo.apdesk.json", (INSTALLED_DATA / "demo.apdesk.json").as_posix())
    code = ("import apdesk.bundled_data as b\n"
            "try:\n    b.resources_dir()\nexcept b.ResourcesNotFound as e:\n    print(e.code, e.message)")
    out = _run_python(sys.executable, code, tmp_path, _clean_env(PYTHONPATH=str(archive)))
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("demo_not_found ") and str(archive / "apdesk" / "resources") in out.stdout


def test_every_tracked_demo_file_is_package_data_of_the_wheel(monkeypatch):
    # setup.py maps resources/ to the data package apdesk.resources: every tracked file there must be matched by
    # the package data of the package its folder becomes, and every apdesk package with code must be listed
    arguments = _setup_arguments(monkeypatch)
    package_dir, package_data = arguments["package_dir"], arguments["package_data"]
    (data_package, source), = package_dir.items()
    assert (data_package, source) == ("apdesk.resources", "resources")
    packages = set(arguments["packages"])
    for tracked in _tracked("resources"):
        relative = Path(tracked).relative_to(source)
        package = ".".join([data_package, *relative.parent.parts])
        assert package in packages, tracked
        assert any(fnmatch.fnmatch(relative.name, glob) for glob in package_data[package]), tracked
    assert "resources/merton/PCV_data_LICENSE.txt" in _tracked("resources")  # the licence goes with the photos
    code_packages = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "apdesk").rglob("__init__.py")}
    assert code_packages <= packages
    icons = {p.name for glob in package_data["apdesk.qt.icons"] for p in ICONS.glob(glob)}
    assert icons == {p.name for p in ICONS.iterdir()}


def test_every_folder_of_the_package_with_tracked_files_is_a_listed_package(monkeypatch):
    # setuptools warns "Package 'apdesk.qt.icons' is absent from the `packages` configuration" (pip install -e .,
    # python -m build) for a folder inside the package that Python can import (a namespace package) whose files
    # are package data of its parent: such data goes into the wheel only by a deprecated fallback. Every folder of
    # apdesk/ that holds tracked files is a package of its own, with its files as its package data.
    arguments = _setup_arguments(monkeypatch)
    packages, package_data = set(arguments["packages"]), arguments["package_data"]
    folders = {Path(tracked).parent for tracked in _tracked("apdesk")}
    for folder in sorted(folders):
        name = ".".join(folder.parts)
        assert name in packages, f"{folder}: not in setup.py's packages"
        if not (ROOT / folder / "__init__.py").is_file():  # a data package: every tracked file is its data
            for tracked in _tracked(str(folder)):
                if Path(tracked).parent == folder:
                    assert any(fnmatch.fnmatch(Path(tracked).name, glob) for glob in package_data[name]), tracked
    assert all("/" not in glob for globs in package_data.values() for glob in globs)  # no data of a sub-folder


def test_export_guard_protects_the_folder_the_demo_finder_uses(tmp_path, monkeypatch):
    # the guard asks the demo finder itself: a checkout's resources/, APDESK_RESOURCES, an install's package data
    monkeypatch.delenv(bundled_data.RESOURCES_ENV, raising=False)
    assert is_protected(ROOT / "resources" / "out")
    own = tmp_path / "mine"
    own.mkdir()
    shutil.copy(ROOT / "resources" / "demo.apdesk.json", own)
    monkeypatch.setenv(bundled_data.RESOURCES_ENV, str(own))
    assert own.resolve() in protected_directories()
    assert is_protected(own / "exports") and not is_protected(tmp_path / "exports")


def test_installed_demo_data_is_refused_as_export_folder(tmp_path):
    # a real `apdesk export` of an installed copy (PYTHONPATH-installed, as --user/--prefix are) into its own demo
    # data: refused, nothing written; the same export into a folder of one's own works
    site_packages = tmp_path / "site-packages"
    _install_copy(site_packages)
    demo = site_packages / INSTALLED_DATA / "demo.apdesk.json"
    env = _clean_env(PYTHONPATH=str(site_packages), APDESK_LOG_DIR=str(tmp_path / "logs"))
    inside = site_packages / INSTALLED_DATA / "merton" / "exported"
    refused = subprocess.run([sys.executable, "-m", "apdesk", "export", str(demo), "--out", str(inside), "--json"],
                             cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert json.loads(refused.stdout)["error"]["code"] == "protected_output"
    assert not inside.exists()


def test_one_version_source():
    project = _pyproject()["project"]
    assert "version" not in project and "version" in project["dynamic"]
    attr = _pyproject()["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "apdesk.__version__"
    assert re.fullmatch(r"\d+\.\d+\.\d+", apdesk.__version__)


def test_metadata_licence_covers_code_and_photographs_and_both_entry_points():
    project = _pyproject()["project"]
    assert set(re.split(r"\s+AND\s+", project["license"])) == {"MIT", "CC-BY-3.0"}
    for name in project["license-files"]:
        assert (ROOT / name).is_file(), name
    assert "resources/merton/PCV_data_LICENSE.txt" in project["license-files"]
    assert "CC BY 3.0" in (ROOT / "resources" / "merton" / "PCV_data_LICENSE.txt").read_text(encoding="utf-8")
    assert project["authors"] == [{"name": "apdesk developers"}] == project["maintainers"]
    assert any(c.startswith("Programming Language :: Python :: 3") for c in project["classifiers"])
    assert project["urls"]
    assert project["scripts"]["apdesk"] == project["gui-scripts"]["apdesk-gui"] == "apdesk.cli:main"


def test_icons_are_package_data_in_every_size():
    from apdesk.qt.app import ICON_PATH

    assert ICON_PATH.is_file() and ICON_PATH.is_relative_to(Path(apdesk.__file__).resolve().parent)
    for size in ICON_SIZES:
        path = ICONS / f"apdesk-{size}.png"
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        assert image is not None and image.shape == (size, size, 4), (path, None if image is None else image.shape)
        alpha = image[..., 3]
        assert alpha[0, 0] == 0 and alpha[size // 2, size // 2] == 255  # transparent corner, opaque middle


def test_appstream_metainfo_names_the_desktop_entry_and_validates():
    path = PACKAGING / "linux" / "apdesk.metainfo.xml"
    component = ElementTree.parse(path).getroot()
    assert component.get("type") == "desktop-application"
    assert component.findtext("launchable") == "apdesk.desktop"
    assert (PACKAGING / "linux" / "apdesk.desktop").is_file()
    assert component.findtext("project_license") == _pyproject()["project"]["license"]
    assert component.find("releases/release").get("version") == apdesk.__version__
    appstreamcli = shutil.which("appstreamcli")
    if appstreamcli is None:
        pytest.skip("appstreamcli is not installed")
    out = subprocess.run([appstreamcli, "validate", "--no-net", "--pedantic", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
