"""Import rules of the reduction and of the records it reads: no import cycle, not even through an
import inside a function; no short module aliases; the operator's sheet read in one way only."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

import virtual_lab.records as records
import virtual_lab.reduction as reduction

PACKAGES = {"virtual_lab.reduction": Path(reduction.__file__).parent,
            "virtual_lab.records": Path(records.__file__).parent}
#: external modules with a conventional short alias
CONVENTIONAL = {("numpy", "np"), ("pandas", "pd")}


def _modules(package: str) -> dict[str, Path]:
    folder = PACKAGES[package]
    return {(package if p.stem == "__init__" else f"{package}.{p.stem}"): p for p in sorted(folder.glob("*.py"))}


def _imports(name: str, path: Path):
    """(node, imported module, names) of every import in the file, at any depth (function
    bodies included), relative imports resolved against ``name``."""
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            yield node, module, [a.name for a in node.names]


def import_graph(package: str) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (``from . import x`` counts as module x when x is
    a module, else as the module it is taken from)."""
    modules = _modules(package)
    graph = {m: set() for m in modules}
    for name, path in modules.items():
        for _, module, names in _imports(name, path):
            targets = [f"{module}.{n}" for n in names if f"{module}.{n}" in modules]
            if len(targets) < len(names) or not names:
                targets.append(module)
            graph[name].update(t for t in targets if t in modules)
    return graph


def _layers_test():
    """tests/unit/test_layers.py, whose cycle finder this test shares (the module pytest imported
    when the whole suite runs, else loaded from its file)."""
    if "test_layers" in sys.modules:
        return sys.modules["test_layers"]
    spec = importlib.util.spec_from_file_location("test_layers", Path(__file__).parents[1] / "test_layers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, shared with
    test_layers.py), then every module importing itself."""
    return _layers_test().strongly_connected(graph) + [[m] for m in sorted(graph) if m in graph[m]]


def test_the_cycle_finder_finds_a_function_level_cycle(tmp_path):
    """The scan sees an import inside a function, and a two-module cycle through it."""
    folder = tmp_path / "pkg"
    folder.mkdir()
    (folder / "__init__.py").write_text("")
    (folder / "a.py").write_text("from .b import g\n")
    (folder / "b.py").write_text("def g():\n    from . import a\n    return a\n")
    (folder / "c.py").write_text("from . import b\n")
    PACKAGES["pkg"] = folder
    try:
        graph = import_graph("pkg")
    finally:
        del PACKAGES["pkg"]
    assert graph == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}, "pkg.c": {"pkg.b"}}
    assert cycles(graph) == [["pkg.a", "pkg.b"]]


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_import_cycle_not_even_inside_functions(package):
    graph = import_graph(package)
    assert len(graph) >= 6
    assert cycles(graph) == []
    # no module of the package imports the package itself (its __init__ imports them all)
    importers = [m for m, targets in graph.items() if package in targets and m != package]
    assert importers == []


def test_calibration_data_and_fits_sit_below_the_pipeline_and_the_workflow_above():
    graph = import_graph("virtual_lab.reduction")

    def below(module):
        seen, todo = set(), [module]
        while todo:
            for w in graph[todo.pop()] - seen:
                seen.add(w)
                todo.append(w)
        return seen

    pipeline = "virtual_lab.reduction.pipeline"
    workflow = "virtual_lab.reduction.calibration_record"
    assert "virtual_lab.reduction.compliance" in below(pipeline)
    assert pipeline in below(workflow)
    assert workflow not in below(pipeline)
    # the fits import nothing of the reduction
    assert below("virtual_lab.reduction.compliance") == set()


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # an attribute of a module, not a module
        return False


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_short_module_aliases(package):
    """``from . import signals as S`` is out: a module keeps a name that says what it is."""
    for name, path in _modules(package).items():
        for node, module, _ in _imports(name, path):
            for alias in node.names:
                if alias.asname is None or len(alias.asname.lstrip("_")) > 2:
                    continue
                target = alias.name if isinstance(node, ast.Import) else f"{module}.{alias.name}"
                if _is_module(target):
                    assert (target, alias.asname) in CONVENTIONAL, f"{path.name}:{node.lineno} {target} as {alias.asname}"


def test_the_reduction_reads_the_operators_sheet_only_through_operator_sheet():
    """No module of the reduction looks into ``Start.metadata``: the sheet (cell, compliance, σ3,
    soil constants) comes from ``virtual_lab.records.operator_sheet(record)``."""
    users = []
    for name, path in _modules("virtual_lab.reduction").items():
        tree = ast.parse(path.read_text())
        if any(isinstance(n, ast.Attribute) and n.attr == "metadata" for n in ast.walk(tree)):
            users.append(path.name)
        if any(isinstance(n, ast.Name) and n.id == "operator_sheet" for n in ast.walk(tree)):
            assert any(module == "virtual_lab.records" and "operator_sheet" in names
                       for _, module, names in _imports(name, path)), path.name
    assert users == []
