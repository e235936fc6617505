"""Where the files apdesk ships beside its code are: the demo data and the window icon.

Both are package data of the installed ``apdesk`` package and are found through ``importlib.resources``.
The demo data (``demo.apdesk.json``, the Merton pair with its licence files, the paper example, the
exercises, the strip) is kept at the top of a checkout as ``resources/``; ``setup.py`` maps that folder to
``apdesk/resources/`` when a wheel is built, and the frozen app's spec bundles it at the same place. It is
found

1. in the directory named by the environment variable ``APDESK_RESOURCES`` (a data folder of one's own),
   else
2. as the package data ``apdesk/resources`` (``importlib.resources.files("apdesk")``): an installed wheel,
   whatever scheme pip installed it with (a venv, ``--user``, a distribution's system Python,
   ``--prefix``/``--root``), and the frozen app, else
3. as ``resources/`` next to the ``apdesk`` package: a git checkout or an editable install
   (``pip install -e .``).

The photographs are opened by path, so only a package on the file system can serve them: apdesk imported
from a zip archive does not find its data (and says where it looked).

Qt-free, standard library only, so every layer may import it: the export guard
(:func:`apdesk.export.pipeline.protected_directories`) protects exactly the folder the demo finder uses.
"""

from __future__ import annotations

import importlib.resources
import logging
import os
from pathlib import Path

import apdesk
from apdesk.errors import ApdeskError

logger = logging.getLogger(__name__)

#: Name of the environment variable that overrides the demo data directory.
RESOURCES_ENV = "APDESK_RESOURCES"
#: The folder of the demo data inside the installed package (``setup.py``'s data package ``apdesk.resources``).
PACKAGE_DATA_DIR = "resources"
#: The checkout's demo data folder, beside the ``apdesk`` package.
CHECKOUT_DATA_DIR = "resources"
#: The file that marks a folder as the demo data.
DEMO_PROJECT_NAME = "demo.apdesk.json"


class ResourcesNotFound(ApdeskError, FileNotFoundError):
    """The demo data is not installed where apdesk looks for it (code ``"demo_not_found"``)."""

    def __init__(self, message: str):
        super().__init__("demo_not_found", message)


def package_path(*parts: str) -> Path:
    """``apdesk/<parts…>`` of the installed package, as ``importlib.resources`` finds it.

    A file-system path for a package on the file system (an install, a checkout, the frozen app); for a zip
    import the path names the place inside the archive, which does not exist as a file.
    """
    target = importlib.resources.files(apdesk)
    for part in parts:
        target = target / part
    return Path(str(target))


def _candidates(package_dir: Path | None = None) -> list[Path]:
    """Every folder that may hold the demo data, in search order (module docstring).

    ``package_dir`` stands for the ``apdesk`` package folder (tests give a fake install layout); by default
    the package data is asked of ``importlib.resources``.
    """
    found = []
    env = os.environ.get(RESOURCES_ENV)
    if env:
        found.append(Path(env))
    if package_dir is None:
        found.append(package_path(PACKAGE_DATA_DIR))
        package_dir = Path(apdesk.__file__).resolve().parent
    else:
        found.append(package_dir / PACKAGE_DATA_DIR)
    found.append(package_dir.parent / CHECKOUT_DATA_DIR)
    unique: list[Path] = []
    for path in found:
        if path not in unique:
            unique.append(path)
    return unique


def resources_dir(package_dir: Path | None = None) -> Path:
    """The directory of the demo data (see the module docstring for the search order).

    ``package_dir`` stands for the ``apdesk`` package folder (default: the imported package); tests give a
    fake install layout.

    Raises
    ------
    ResourcesNotFound
        With the places searched, when none holds ``demo.apdesk.json``.
    """
    candidates = _candidates(package_dir)
    for directory in candidates:
        if (directory / DEMO_PROJECT_NAME).is_file():
            logger.debug("demo data in %s", directory)
            return directory
    logger.debug("no demo data in %s", ", ".join(str(c) for c in candidates))
    raise ResourcesNotFound(
        "the apdesk demo data was not found (looked in: " + ", ".join(str(c) for c in candidates)
        + f"); set {RESOURCES_ENV} to the 'resources' directory of an apdesk checkout"
    )


def installed_resources() -> tuple[Path, ...]:
    """``(resources_dir(),)`` when the demo data is there, else ``()``: folders no export may write into."""
    try:
        return (resources_dir(),)
    except ResourcesNotFound:  # no demo data: nothing of it to protect
        return ()
