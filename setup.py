"""What pyproject.toml cannot say: the demo data of the checkout's ``resources/`` becomes package data.

A checkout keeps the demo data at the top level as ``resources/`` (the README, the tests and the docs name
it there). An installed apdesk carries the same files inside the package, as ``apdesk/resources/``, so
``importlib.resources.files("apdesk") / "resources"`` finds them whatever scheme pip installed with (a venv,
``--user``, a distribution's system Python, ``--prefix``) and in the frozen app
(``apdesk/bundled_data.py``). The mapping is setuptools' ``package_dir``: the data package
``apdesk.resources`` (and one sub-package per sub-folder, e.g. ``apdesk.resources.merton``) is read from
``resources/``. ``[tool.setuptools.packages.find]`` cannot map a found package to another folder, hence
this file; every other setting is in pyproject.toml.

The window icons (``apdesk/qt/icons/``: a folder without ``__init__.py``) are a data package of their own,
``apdesk.qt.icons``, like the sub-folders of the demo data: as files of ``apdesk.qt`` (``icons/*.png``) setuptools
warns "Package 'apdesk.qt.icons' is absent from the packages configuration" and takes them only by a
deprecated fallback (``tests/test_packaging.py`` checks that every folder of ``apdesk/`` is a listed package).

Sub-folders of ``resources/`` and new ``apdesk`` packages are found by themselves; nothing to list here.
The licence and attribution files of the Merton photographs (``resources/merton/PCV_data_LICENSE.txt``,
``ATTRIBUTION.md``) travel with the photographs, and pyproject.toml's ``license-files`` puts them into the
wheel's ``.dist-info/licenses/`` as well.
"""

from setuptools import find_namespace_packages, find_packages, setup

#: The installed name of the checkout's ``resources/`` folder (``apdesk.bundled_data.PACKAGE_DATA_DIR``).
DATA_PACKAGE = "apdesk.resources"
DATA_SOURCE = "resources"

data_packages = [DATA_PACKAGE] + [f"{DATA_PACKAGE}.{name}" for name in find_namespace_packages(where=DATA_SOURCE)]
#: The window icon and its PNG renderings (``apdesk.qt.app.ICON_PATH``): a folder of data inside the package.
ICON_PACKAGE = "apdesk.qt.icons"

setup(
    packages=find_packages(include=["apdesk", "apdesk.*"]) + [ICON_PACKAGE] + data_packages,
    package_dir={DATA_PACKAGE: DATA_SOURCE},
    package_data={
        ICON_PACKAGE: ["*.svg", "*.png"],
        **{name: ["*"] for name in data_packages},
    },
)
