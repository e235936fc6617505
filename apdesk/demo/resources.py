"""Where the bundled demo data lives.

The demo data (``resources/`` at the top of the repository) is not inside the Python
package: it holds photographs, and the package stays code only. It is found

1. in the directory named by the environment variable ``APDESK_RESOURCES`` (for
   packaged installs, which copy ``resources/`` next to the executable or into
   ``share/apdesk``), else
2. as ``resources/`` next to the ``apdesk`` package — a git checkout or an editable
   install (``pip install -e .``), else
3. as ``share/apdesk/resources`` under the data path of every install scheme this
   Python knows (``sysconfig``: the venv or prefix, ``--user`` = ``site.USER_BASE``, a
   distribution's ``/usr/local``), else
4. as ``share/apdesk/resources`` under the install base the ``apdesk`` package itself
   sits in (``<base>/lib/pythonX.Y/site-packages/apdesk`` → ``<base>``): an install with
   ``--prefix`` or ``--target``-like layouts on ``PYTHONPATH``.

A wheel carries the data as setuptools data-files, which pip writes into the data path
of the scheme it installs with (``<scheme data>/share/apdesk/resources``); rules 3 and 4
find it whichever scheme that was.

Contents (see ``resources/README.md``)
--------------------------------------
``demo.apdesk.json``
    The project ``apdesk --demo`` opens: the Merton College I pair (real photographs).
``merton/``
    The Merton College I pair 001.jpg / 002.jpg (Oxford VGG, CC BY 3.0), its project
    and point CSV.
``paper/``
    The numerical example of section 4 of Brandstätter (1996) as a project with
    synthetic renderings of its two images.
"""

from __future__ import annotations

import os
import site
import sys
import sysconfig
from pathlib import Path

from apdesk.errors import ApdeskError

#: Name of the environment variable that overrides the resources directory.
RESOURCES_ENV = "APDESK_RESOURCES"


class ResourcesNotFound(ApdeskError, FileNotFoundError):
    """The demo data is not installed where apdesk looks for it (code ``"demo_not_found"``)."""

    def __init__(self, message: str):
        super().__init__("demo_not_found", message)


#: Where the data-files of a wheel land, relative to an install scheme's data path.
INSTALLED_SUBDIR = Path("share") / "apdesk" / "resources"
#: How many folders above the ``apdesk`` package rule 4 looks for ``share/apdesk/resources``
#: (``<base>/lib/python3.11/site-packages/apdesk``: 3 above the package's parent; Windows has 2).
_PACKAGE_BASE_DEPTH = 4


def scheme_data_paths() -> list[Path]:
    """The data path (``sysconfig`` key ``"data"``) of every install scheme, the user scheme included.

    ``pip install`` writes data-files under the data path of the scheme it installs with:
    ``sys.prefix`` for a venv, ``site.USER_BASE`` for ``--user``, ``/usr/local`` for a
    distribution's system pip (Debian's ``posix_local``).  Schemes of another platform are
    asked too (they resolve to paths that do not exist here, which costs one ``stat``).
    """
    paths: list[Path] = []
    user_base = site.getuserbase()
    for scheme in sysconfig.get_scheme_names():
        config_vars = {"base": sys.prefix, "platbase": sys.exec_prefix, "userbase": user_base}
        try:
            data = sysconfig.get_paths(scheme, vars=config_vars, expand=True)["data"]
        except KeyError:  # a scheme without a data path
            continue
        paths.append(Path(data))
    paths.append(Path(user_base))
    unique: list[Path] = []
    for path in paths:
        if path not in unique:
            unique.append(path)
    return unique


def _package_bases(package_dir: Path) -> list[Path]:
    """The folders above ``package_dir`` an install prefix can be (rule 4)."""
    return list(package_dir.parents)[:_PACKAGE_BASE_DEPTH]


def _candidates(package_dir: Path | None = None) -> list[Path]:
    """Every folder that may hold the demo data, in search order (module docstring)."""
    package_dir = package_dir or Path(__file__).resolve().parents[1]
    found = []
    env = os.environ.get(RESOURCES_ENV)
    if env:
        found.append(Path(env))
    found.append(package_dir.parent / "resources")
    found.extend(data / INSTALLED_SUBDIR for data in scheme_data_paths())
    found.extend(base / INSTALLED_SUBDIR for base in _package_bases(package_dir))
    unique: list[Path] = []
    for path in found:
        if path not in unique:
            unique.append(path)
    return unique


def resources_dir(package_dir: Path | None = None) -> Path:
    """The directory of the demo data (see the module docstring for the search order).

    ``package_dir`` stands for the installed ``apdesk`` package folder (default: this
    module's package); tests give a fake install layout.

    Raises
    ------
    ResourcesNotFound
        With the places searched, when none holds ``demo.apdesk.json``.
    """
    candidates = _candidates(package_dir)
    for directory in candidates:
        if (directory / "demo.apdesk.json").is_file():
            return directory
    raise ResourcesNotFound(
        "the apdesk demo data was not found (looked in: " + ", ".join(str(c) for c in candidates)
        + f"); set {RESOURCES_ENV} to the 'resources' directory of an apdesk checkout"
    )


def installed_resources() -> tuple[Path, ...]:
    """``(resources_dir(),)`` when the demo data is installed, else ``()``: folders no export may write into."""
    try:
        return (resources_dir(),)
    except ResourcesNotFound:  # not installed: nothing of it to protect
        return ()


def demo_project_path() -> Path:
    """The project ``apdesk --demo`` opens (the Merton College I pair)."""
    return resources_dir() / "demo.apdesk.json"


def merton_project_path() -> Path:
    """The Merton College I project (same pair as the demo, in its own folder)."""
    return resources_dir() / "merton" / "merton.apdesk.json"


def merton_points_csv_path() -> Path:
    """The measured point set of the Merton pair as a point CSV."""
    return resources_dir() / "merton" / "merton_points.csv"


def paper_project_path() -> Path:
    """The section-4 example of Brandstätter (1996) as a project with synthetic images."""
    return resources_dir() / "paper" / "paper.apdesk.json"


def paper_points_csv_path() -> Path:
    """The section-4 example's points in pixels of the synthetic images."""
    return resources_dir() / "paper" / "paper_points.csv"
