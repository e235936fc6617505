"""The pure layers (core, project, io, export, demo, cli helpers) must never load Qt."""

import subprocess
import sys

PURE = ["apdesk.core", "apdesk.project", "apdesk.io", "apdesk.export", "apdesk.demo"]


def test_pure_layers_import_no_qt():
    import pkgutil
    import apdesk

    modules = []
    for info in pkgutil.walk_packages(apdesk.__path__, "apdesk."):
        if any(info.name == p or info.name.startswith(p + ".") for p in PURE):
            modules.append(info.name)
    code = (
        "import sys, importlib\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('PySide6', 'pyqtgraph', 'PyQt5', 'PyQt6', 'shiboken6'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"Qt loaded by a pure layer: {out.stdout.strip()}"
    assert len(modules) >= 5
