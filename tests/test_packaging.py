"""Packaging: the demo data and the icon are found wherever pip put them; one version; the metadata.

The full install matrix (a fresh venv, ``--user``, a system Python with ``--prefix``) is
``packaging/check_dist.sh``; here the lookup runs against fake install layouts built in tmp_path.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from xml.etree import ElementTree

import cv2
import pytest

import apdesk
from apdesk.demo import resources

ROOT = Path(__file__).resolve().parents[1]
PACKAGING = ROOT / "packaging"
ICONS = ROOT / "apdesk" / "qt" / "icons"
ICON_SIZES = (16, 22, 24, 32, 48, 64, 128, 256)


def _pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _fake_installed_data(data_path: Path) -> Path:
    """``data_path/share/apdesk/resources`` holding the demo project, as pip writes a wheel's data-files."""
    target = data_path / "share" / "apdesk" / "resources"
    target.mkdir(parents=True)
    shutil.copy(ROOT / "resources" / "demo.apdesk.json", target / "demo.apdesk.json")
    return target


def _fake_package(base: Path) -> Path:
    """An ``apdesk`` package folder under ``base``'s site-packages with no ``resources/`` beside it."""
    site_packages = base / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    package = site_packages / "apdesk"
    package.mkdir(parents=True)
    return package


def test_data_installed_with_prefix_is_found_from_the_package_location(tmp_path, monkeypatch):
    # pip install --prefix P (or a distribution's pip into /usr/local while sys.prefix is /usr):
    # the data lands in P/share/apdesk/resources, the package in P/lib/pythonX.Y/site-packages.
    monkeypatch.delenv(resources.RESOURCES_ENV, raising=False)
    base = tmp_path / "usr-local"
    installed = _fake_installed_data(base)
    package = _fake_package(base)
    assert Path(sys.prefix) != base
    assert resources.resources_dir(package) == installed


def test_data_installed_with_user_scheme_is_found(tmp_path):
    # pip install --user: the data lands under site.USER_BASE (PYTHONUSERBASE), the package in the user
    # site-packages; neither is under sys.prefix.  A fresh interpreter, so site reads the variable.
    user_base = tmp_path / "userbase"
    installed = _fake_installed_data(user_base)
    elsewhere = tmp_path / "not-a-prefix" / "apdesk"
    elsewhere.mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if k != resources.RESOURCES_ENV}
    env.update(PYTHONUSERBASE=str(user_base), PYTHONPATH=str(ROOT))
    code = ("import sys; from pathlib import Path; from apdesk.demo.resources import resources_dir; "
            "print(resources_dir(Path(sys.argv[1])))")
    out = subprocess.run([sys.executable, "-c", code, str(elsewhere)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == installed


def test_every_install_scheme_data_path_is_searched(tmp_path, monkeypatch):
    monkeypatch.delenv(resources.RESOURCES_ENV, raising=False)
    searched = resources._candidates(tmp_path / "apdesk")
    user_data = Path(sysconfig.get_paths(f"{os.name}_user")["data"])
    for path in (Path(sysconfig.get_paths()["data"]), user_data):
        assert path / "share" / "apdesk" / "resources" in searched
    assert searched[0] == tmp_path / "resources", "a checkout's own resources/ comes first"
    assert len(searched) == len(set(searched))


def test_missing_data_names_every_place_searched(tmp_path, monkeypatch):
    monkeypatch.delenv(resources.RESOURCES_ENV, raising=False)
    monkeypatch.setattr(resources, "scheme_data_paths", lambda: [tmp_path / "nothing"])
    with pytest.raises(resources.ResourcesNotFound) as caught:
        resources.resources_dir(_fake_package(tmp_path / "empty"))
    assert caught.value.code == "demo_not_found"
    assert str(tmp_path / "nothing" / "share" / "apdesk" / "resources") in caught.value.message
    assert resources.RESOURCES_ENV in caught.value.message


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
    globs = _pyproject()["tool"]["setuptools"]["package-data"]["apdesk.qt"]
    shipped = {p.name for g in globs for p in ICONS.glob(g.removeprefix("icons/"))}
    for size in ICON_SIZES:
        path = ICONS / f"apdesk-{size}.png"
        assert path.name in shipped
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        assert image is not None and image.shape == (size, size, 4), (path, None if image is None else image.shape)
        alpha = image[..., 3]
        assert alpha[0, 0] == 0 and alpha[size // 2, size // 2] == 255  # transparent corner, opaque middle
    assert "apdesk.svg" in shipped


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
