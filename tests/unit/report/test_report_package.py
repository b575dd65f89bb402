"""Package rules of virtual_lab.report: what it may import, who may import it, and no matplotlib.

The report sits above the protocols (it parses their text), the reduction and the records, like
the studies; nothing but the command line imports it (``protocols`` no longer holds the report,
so there is no cycle).  Its figures are SVG text: writing a report must not import matplotlib
(issue 11: the report in under a second of CPU; importing matplotlib alone costs half of that).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import virtual_lab
import virtual_lab.report as report

PACKAGE = Path(report.__file__).parent
ROOT = Path(virtual_lab.__file__).parent
ALLOWED_TOP = {"numpy", "pandas"}
ALLOWED_VL = ("virtual_lab.report", "virtual_lab.records", "virtual_lab.reduction", "virtual_lab.protocols.parser",
              "virtual_lab.specimen", "virtual_lab.rig.plot", "virtual_lab.constants", "virtual_lab.errors",
              "virtual_lab.events", "virtual_lab.units")


def imports(path: Path, package: str):
    """(module, line) of every import in ``path``, relative ones resolved against ``package``."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
                if not node.module:  # ``from . import figures``: the names are modules
                    for a in node.names:
                        yield f"{module}.{a.name}", node.lineno
                    continue
                yield module, node.lineno
            else:
                yield node.module, node.lineno


def test_the_report_imports_only_what_it_reads():
    modules = sorted(PACKAGE.glob("*.py"))
    assert len(modules) >= 7
    for path in modules:
        for name, line in imports(path, "virtual_lab.report"):
            top = name.split(".")[0]
            where = f"{path.name}:{line} imports {name}"
            if name == "__future__" or top in sys.stdlib_module_names or top in ALLOWED_TOP:
                continue
            assert name in ("virtual_lab.version", "virtual_lab.constants", "virtual_lab.errors") or name.startswith(ALLOWED_VL), where


def test_only_the_command_line_and_the_api_import_the_report():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent)
        package = ".".join(rel.with_suffix("").parts[:-1]) if path.name != "__init__.py" else ".".join(
            rel.parent.parts)
        if rel.parts[1] in ("report", "cli", "api"):  # the layers above it (tests/unit/test_layers.py)
            continue
        for name, line in imports(path, package):
            assert not (name or "").startswith("virtual_lab.report"), f"{rel}:{line} imports {name}"


def test_writing_a_report_imports_no_matplotlib(runs, tmp_path):
    code = ("import sys\nfrom virtual_lab.report import write_report\n"
            f"write_report({str(runs['repetitive'])!r}, {str(tmp_path / 'r')!r})\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip().splitlines()[-1] == "[]"
