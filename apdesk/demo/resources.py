"""Where the bundled demo data lives.

The demo data (``resources/`` at the top of the repository) is not inside the Python
package: it holds photographs, and the package stays code only. It is found

1. in the directory named by the environment variable ``APDESK_RESOURCES`` (for
   packaged installs, which copy ``resources/`` next to the executable or into
   ``share/apdesk``), else
2. as ``resources/`` next to the ``apdesk`` package — a git checkout or an editable
   install (``pip install -e .``), else
3. as ``<sys.prefix>/share/apdesk/resources``.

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
import sys
from pathlib import Path

from apdesk.errors import ApdeskError

#: Name of the environment variable that overrides the resources directory.
RESOURCES_ENV = "APDESK_RESOURCES"


class ResourcesNotFound(ApdeskError, FileNotFoundError):
    """The demo data is not installed where apdesk looks for it (code ``"demo_not_found"``)."""

    def __init__(self, message: str):
        super().__init__("demo_not_found", message)


def _candidates() -> list[Path]:
    found = []
    env = os.environ.get(RESOURCES_ENV)
    if env:
        found.append(Path(env))
    found.append(Path(__file__).resolve().parents[2] / "resources")
    found.append(Path(sys.prefix) / "share" / "apdesk" / "resources")
    return found


def resources_dir() -> Path:
    """The directory of the demo data (see the module docstring for the search order).

    Raises
    ------
    ResourcesNotFound
        With the places searched, when none holds ``demo.apdesk.json``.
    """
    candidates = _candidates()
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
