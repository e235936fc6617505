"""The bundled demo data: its projects and point lists by name.

Where the data is (an installed package's ``apdesk/resources``, a checkout's ``resources/``, or
``APDESK_RESOURCES``) is decided by :mod:`apdesk.bundled_data`, which every layer may import (the export
guard protects the same folder); its names are re-exported here.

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

from pathlib import Path

from apdesk.bundled_data import (PACKAGE_DATA_DIR, RESOURCES_ENV, ResourcesNotFound, installed_resources,
                                 resources_dir)

__all__ = ["PACKAGE_DATA_DIR", "RESOURCES_ENV", "ResourcesNotFound", "installed_resources", "resources_dir",
           "demo_project_path", "merton_project_path", "merton_points_csv_path", "paper_project_path",
           "paper_points_csv_path"]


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
