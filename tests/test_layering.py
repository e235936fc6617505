"""Dependencies point one way: ``qt → commands → export, io, matching → project → core``.

Every module of apdesk is parsed (every ``import`` and ``from ... import``, at module level and inside
functions alike) and each import of another apdesk package is checked against the rules below; a subprocess
then imports every module of the Qt-free layers and asserts that no Qt binding got loaded.

``apdesk/errors.py`` (the error base class), ``apdesk/logs.py`` (the internal-error log) and
``apdesk/__init__.py`` (the version) sit below everything: every layer may import them, and they import
nothing else of apdesk.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "apdesk"

#: The apdesk packages each layer may import (besides itself and the base modules).
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "project": {"core"},
    "io": {"project", "core"},
    "export": {"project", "core"},
    "matching": {"project", "core"},
    "demo": {"io", "project", "core"},
    "commands": {"project", "io", "export"},
    "qt": {"commands", "export", "io", "matching", "project", "core", "demo", "batch", "report"},
    "cli": {"export", "io", "matching", "project", "core", "demo", "batch", "report"},
    "batch": {"export", "io", "project"},
    "report": {"export", "io", "project", "core"},
    "__main__": {"cli"},
}
#: Modules every layer may import: the error base class, the internal-error log, where the shipped data is, and
#: the package itself (its version).
BASE = {"errors", "logs", "bundled_data", ""}
#: The single import of Qt by the command line: the GUI entry point, lazily, in ``main``.
GUI_ENTRY = ("cli/__init__.py", "apdesk.qt.app")
#: The one Qt module outside ``qt``: the report's PDF writer (QTextDocument + QPdfWriter), imported lazily.
REPORT_PDF = ("report/pdf.py", "PySide6")
#: Qt bindings, allowed in ``qt``; ``commands`` may import ``QUndoCommand`` / ``QUndoStack`` from PySide6.QtGui.
QT = ("PySide6", "shiboken6", "pyqtgraph", "PyQt5", "PyQt6")
QT_ALLOWED = {"qt"}
QT_FOR_COMMANDS = "PySide6.QtGui"
#: The layers that must run without Qt.
QT_FREE = ["core", "project", "io", "export", "matching", "demo", "batch", "errors", "logs", "report", "bundled_data"]


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in the file, function-level ones included."""
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    return _imports_in(path.read_text(encoding="utf-8"), package)


def _imports_in(source: str, package: str) -> list[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in ``source``, a module of ``package``."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.append((node.lineno, module))
            # ``from apdesk import errors`` / ``from apdesk.cli import export``: the names may be modules
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names
                      if _is_module(f"{module}.{alias.name}")]
    return found


def _is_module(name: str) -> bool:
    if not name.startswith("apdesk."):
        return False
    rel = Path(*name.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def _sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def layering_violations() -> list[str]:
    """Every import that breaks the direction of the layers, as ``file:line: importer → imported``."""
    problems = []
    for path in _sources():
        rel = path.relative_to(PACKAGE).as_posix()
        layer = _layer(_module_name(path))
        if layer in BASE:
            allowed_apdesk: set[str] | None = set()
        else:
            allowed_apdesk = ALLOWED.get(layer)
        assert allowed_apdesk is not None, f"{rel}: a package the layering test does not know; add its rule"
        for line, module in _imports(path):
            top = module.split(".")[0]
            if top == "apdesk":
                target = _layer(module)
                if target in BASE or target == layer or target in allowed_apdesk:
                    continue
                if (rel, module) == GUI_ENTRY:
                    continue
                problems.append(f"apdesk/{rel}:{line}: {layer or 'apdesk'} imports {module}")
            elif top in QT and layer not in QT_ALLOWED and not (layer == "commands" and module == QT_FOR_COMMANDS) \
                    and not (rel == REPORT_PDF[0] and top == REPORT_PDF[1]):
                problems.append(f"apdesk/{rel}:{line}: {layer or 'apdesk'} imports {module}")
    return problems


def string_loaded_imports() -> list[str]:
    """Every ``importlib.import_module(...)`` / ``__import__(...)`` call: an import no reader (and no rule) sees."""
    found = []
    for path in _sources():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                func = node.func
                name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                if name in ("import_module", "__import__"):
                    found.append(f"apdesk/{path.relative_to(PACKAGE).as_posix()}:{node.lineno}: {name}(...)")
    return found


def test_no_module_is_loaded_by_name():
    found = string_loaded_imports()
    assert not found, "modules loaded by name (import them plainly):\n" + "\n".join(found)


def test_the_rules_cover_every_package():
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert packages <= set(ALLOWED), f"no layering rule for {sorted(packages - set(ALLOWED))}"
    assert {"core", "project", "io", "export", "matching", "demo", "commands", "qt", "cli"} <= packages


def test_the_import_parser_sees_every_kind_of_import():
    """Module-level, function-level, relative and ``from package import module`` imports are all found."""
    source = (
        "import numpy as np\n"
        "from apdesk.core import stereo\n"
        "from ..project.model import Project\n"
        "from . import points\n"
        "def later():\n"
        "    import apdesk.qt.app as app\n"
        "    if True:\n"
        "        from PySide6.QtGui import QUndoCommand\n"
    )
    found = _imports_in(source, "apdesk.commands")
    assert found == [(1, "numpy"), (2, "apdesk.core"), (2, "apdesk.core.stereo"), (3, "apdesk.project.model"),
                     (4, "apdesk.commands"), (4, "apdesk.commands.points"), (6, "apdesk.qt.app"),
                     (8, "PySide6.QtGui")]


def test_dependencies_point_one_way():
    problems = layering_violations()
    assert not problems, "imports against the direction of the layers:\n" + "\n".join(problems)


def test_command_line_imports_qt_only_for_the_gui():
    gui_imports = [(line, m) for line, m in _imports(PACKAGE / GUI_ENTRY[0]) if m.split(".")[:2] == ["apdesk", "qt"]]
    assert [m for _, m in gui_imports] == [GUI_ENTRY[1]]
    tree = ast.parse((PACKAGE / GUI_ENTRY[0]).read_text(encoding="utf-8"))
    top_level = {m for node in tree.body if isinstance(node, ast.ImportFrom) for m in [node.module]}
    assert GUI_ENTRY[1] not in top_level  # lazily: the headless commands never load Qt


def test_the_report_loads_its_pdf_writer_only_lazily():
    """``report/pdf.py`` is imported by ``report/writing.py`` alone, inside a function (only for a .pdf)."""
    pdf_module = "apdesk." + REPORT_PDF[0][:-3].replace("/", ".")
    importers = [p.relative_to(PACKAGE).as_posix() for p in _sources() if any(m == pdf_module for _, m in _imports(p))]
    assert importers == ["report/writing.py"]
    tree = ast.parse((PACKAGE / "report/writing.py").read_text(encoding="utf-8"))
    assert pdf_module not in {node.module for node in tree.body if isinstance(node, ast.ImportFrom)}


@pytest.mark.parametrize("what", ["pure layers", "command line"])
def test_qt_free_layers_load_no_qt(what):
    if what == "pure layers":
        modules = sorted(_module_name(p) for p in _sources() if _layer(_module_name(p)) in QT_FREE
                         and p.relative_to(PACKAGE).as_posix() != REPORT_PDF[0])
        assert len(modules) >= 30
        run = f"for m in {modules!r}: importlib.import_module(m)\n"
    else:  # parsing the command line and running a headless subcommand's setup
        run = ("from apdesk.cli import _subcommand_parser\n"
               "_subcommand_parser().parse_args(['solve', '--points', 'x.csv'])\n")
    code = (
        "import sys, importlib\n" + run +
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {QT!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=PACKAGE.parent)
    assert out.stdout.strip() == "", f"Qt loaded by {what}: {out.stdout.strip()}"


def test_things_decided_once_have_one_home():
    """``MIN_POINTS`` and the 1-first / 1-last reordering are defined in the core once; everything else reads them."""
    homes = {"MIN_POINTS": {"core/correlation.py"}, "one_first": {"core/conventions.py"},
             "one_last": {"core/conventions.py"}}
    found: dict[str, set[str]] = {name: set() for name in homes}
    for path in _sources():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names = [node.name]
            elif isinstance(node, ast.Assign):  # a literal, not an alias of the home's value
                if not isinstance(node.value, (ast.Name, ast.Attribute)):
                    names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            for name in names:
                if name in found:
                    found[name].add(path.relative_to(PACKAGE).as_posix())
    assert found == homes
