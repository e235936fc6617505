# PyInstaller spec for the frozen apdesk (onedir).  Build with packaging/build_frozen.sh, or:
#     pyinstaller --noconfirm --distpath DIST --workpath WORK packaging/pyinstaller/apdesk.spec
# with apdesk (a regular, non-editable install: pip install . or the wheel) and its dependencies
# installed in the building interpreter.  Output: DIST/apdesk/apdesk plus DIST/apdesk/_internal/.
#
# What it does beyond the defaults
# - bundles the installed package's data as the wheel holds it (collect_data_files: the demo data
#   apdesk/resources/ with the photographs' licence files, the icons apdesk/qt/icons/), so the
#   frozen app finds them through importlib.resources like every install (apdesk/bundled_data.py);
# - leaves out what apdesk never loads: scipy (only the demo-rebuild tool apdesk.demo.build_demo
#   uses it), pyqtgraph's OpenGL/console/flowchart/examples parts, the Qt modules beyond
#   QtCore/QtGui/QtWidgets/QtSvg, Qt translations and the Qt plugins of those modules;
# - a console executable: the headless subcommands (solve, export, resect, rectify) print to it.
# ruff: noqa  (a PyInstaller spec is executed by PyInstaller with Analysis & co. predefined)

import os
import re

from PyInstaller.utils.hooks import collect_data_files, collect_submodules

ROOT = os.path.abspath(os.path.join(SPECPATH, "..", ".."))  # noqa: F821 (SPECPATH is set by PyInstaller)
HERE = os.path.join(ROOT, "packaging", "pyinstaller")

# Python modules apdesk does not need at run time (imported only optionally by pyqtgraph or not at all).
EXCLUDED_MODULES = [
    "scipy",
    "tkinter", "_tkinter",
    "matplotlib", "IPython", "jupyter_rfb", "numba", "cupy", "h5py", "pandas", "PIL",
    "PyQt5", "PyQt6", "PySide2",
    "pytest", "hypothesis", "pytestqt", "setuptools", "pip", "distutils",
    "pyqtgraph.opengl", "pyqtgraph.examples", "pyqtgraph.jupyter", "pyqtgraph.flowchart",
    "pyqtgraph.console", "pyqtgraph.canvas",
    "apdesk.demo.build_demo",  # rebuilds resources/ from a checkout; needs scipy
    # Qt modules apdesk and pyqtgraph never use.  Kept: QtCore, QtGui, QtWidgets, QtSvg (SVG icons) and
    # QtOpenGL + QtOpenGLWidgets (pyqtgraph.Qt.OpenGLHelpers imports them unconditionally).
    "PySide6.QtNetwork", "PySide6.QtTest",
    "PySide6.QtQml", "PySide6.QtQuick", "PySide6.QtQuickWidgets", "PySide6.QtQuickControls2",
    "PySide6.QtSql", "PySide6.QtPrintSupport", "PySide6.QtDesigner", "PySide6.QtUiTools",
    "PySide6.QtHelp", "PySide6.QtConcurrent", "PySide6.QtXml", "PySide6.QtDBus",
    "PySide6.QtSvgWidgets", "PySide6.QtStateMachine",
]

# Collected files (destination paths inside the bundle) to drop after analysis.
_DROP = [
    r"^PySide6/Qt/translations/",
    r"^PySide6/Qt/plugins/(designer|qmltooling|sqldrivers|printsupport|networkinformation|tls|"
    r"vectorimageformats|wayland-graphics-integration-server)/",
    r"^PySide6/Qt/plugins/platformthemes/libqgtk3",  # would drag in the system GTK
    # kiosk/embedded back ends: a desktop needs xcb or wayland (offscreen/minimal for headless runs)
    r"^PySide6/Qt/plugins/(egldeviceintegrations|generic)/",
    r"^PySide6/Qt/plugins/platforms/libq(eglfs|linuxfb|minimalegl|vnc|vkkhrdisplay)\.so",
    r"^PySide6/Qt/lib/libQt6EglFs",
    r"^PySide6/Qt/lib/libQt6(Qml|Quick|Labs|Lottie|Designer|Help|Sql|Test|Network|Pdf|WaylandCompositor)",
    r"^PySide6/(Qt(Qml|Quick|Network|Sql|Test|Designer|UiTools|Help)[A-Za-z]*)\.",
    # system libraries that only the dropped GTK3 theme plugin and Qt Network/EglFS pulled in (checked: no
    # kept binary lists them as NEEDED; see packaging/README.md)
    r"^lib(atk-1\.0|cairo|cairo-gobject|pango-1\.0|pangocairo-1\.0|pangoft2-1\.0|gdk_pixbuf-2\.0|pixman-1|"
    r"fribidi|thai|datrie|graphite2|harfbuzz|gio-2\.0|gobject-2\.0|gmodule-2\.0|mount|blkid|selinux|"
    r"gssapi_krb5|krb5|krb5support|k5crypto|com_err|keyutils|gbm|jpeg|Xrender|Xext)\.so",
    r"^PySide6/Qt/lib/libQt6EglFSDeviceIntegration",
    r"^pyqtgraph/examples/",
    r"^pyqtgraph/opengl/",
]
_DROP_RE = re.compile("|".join(_DROP))


def _keep(toc):
    """The entries of a PyInstaller TOC whose destination is not matched by _DROP."""
    return [entry for entry in toc if not _DROP_RE.search(entry[0].replace(os.sep, "/"))]


a = Analysis(  # noqa: F821
    [os.path.join(HERE, "apdesk_launcher.py")],
    binaries=[],
    # the installed package's data (not the checkout's resources/): what a wheel install finds, at the same place
    datas=collect_data_files("apdesk"),
    # apdesk.cli imports its subcommands by name (importlib), invisible to the analysis: take all of apdesk
    hiddenimports=collect_submodules("apdesk", filter=lambda name: name not in EXCLUDED_MODULES),
    hookspath=[],
    runtime_hooks=[],
    excludes=EXCLUDED_MODULES,
    noarchive=False,
    optimize=0,  # keep asserts and docstrings: argparse help and numpydoc text stay intact
)
a.binaries = _keep(a.binaries)
a.datas = _keep(a.datas)

pyz = PYZ(a.pure)  # noqa: F821

exe = EXE(  # noqa: F821
    pyz,
    a.scripts,
    [],
    exclude_binaries=True,
    name="apdesk",
    debug=False,
    strip=False,
    upx=False,
    console=True,
)

coll = COLLECT(  # noqa: F821
    exe,
    a.binaries,
    a.datas,
    strip=False,
    upx=False,
    name="apdesk",
)
