"""The package's layers (DESIGN.md "Packages and their boundaries"), enforced on the source.

Every ``import`` statement of every module counts, at module level or inside a function, as an
edge of the import graph (``from X import name`` is an edge to the module ``X.name`` when that is
a module, else to ``X``).  The tests assert:

* no cycle in that graph (Tarjan's strongly connected components): a function-level import that
  closes a cycle only hides it until the day someone moves it to the top;
* the shared modules (errors, events, constants, units, version) import no other package of the
  project; ``specimen``, ``hardware`` and ``records`` import only the shared modules (and
  themselves); the reduction imports only records and the shared modules;
* nothing imports the command line (``virtual_lab.cli``) or the studies, except the command line
  and the studies themselves; the rig never imports the command line.

These are structural facts of the source tree: each assertion fails on the first edge that
breaks the rule, and names it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "virtual_lab"
PKG = "virtual_lab"
SHARED = {"errors", "events", "constants", "units", "version", "fileio", "_numba", "_kernel_cache", "_aot"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _resolve(module: str, path: Path, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    base = module.split(".") if _is_package(path) else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = _resolve(mod, path, node.level, node.module)
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    targets.append(sub if sub in mods else src)
            for t in targets:
                if t == PKG or t.startswith(PKG + "."):
                    # a module that is not in the tree (e.g. a typo) still points at its package
                    while t not in mods and "." in t:
                        t = t.rsplit(".", 1)[0]
                    if t != mod:
                        graph[mod].add(t)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm (iterative); components of more than one module, or a self-loop."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            for nxt in it:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _package(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


GRAPH = import_graph()


def test_the_graph_sees_function_level_imports():
    # virtual_lab.cli builds its parser from its command modules inside a function
    assert "virtual_lab.cli.common" in GRAPH["virtual_lab.cli"]
    assert len(GRAPH) > 50


def test_no_import_cycle_anywhere():
    cycles = strongly_connected(GRAPH)
    assert not cycles, "import cycles (each a strongly connected set of modules):\n" + "\n".join(
        " <-> ".join(c) for c in cycles)


ALLOWED = {
    # package: project packages it may import besides itself and the shared modules
    "specimen": set(),
    "hardware": set(),
    "records": set(),
    "reduction": {"records"},
    "rig": {"specimen", "hardware", "records"},
    "protocols": {"rig", "specimen", "records", "reduction"},
    "report": {"protocols", "rig", "specimen", "records", "reduction"},
    "api": {"protocols", "rig", "specimen", "records", "reduction", "report"},
}


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_its_layers(package):
    bad = []
    for mod, deps in GRAPH.items():
        if _package(mod) != package:
            continue
        for d in deps:
            p = _package(d)
            if p and p != package and p not in SHARED and p not in ALLOWED[package]:
                bad.append(f"{mod} -> {d}")
            if d == PKG:
                bad.append(f"{mod} -> {d} (the package root imports the API; use virtual_lab.version)")
    assert not bad, "\n".join(sorted(bad))


def test_shared_modules_import_no_package():
    bad = [f"{m} -> {d}" for m, deps in GRAPH.items() if _package(m) in SHARED
           for d in deps if _package(d) not in SHARED]
    assert not bad, "\n".join(sorted(bad))


@pytest.mark.parametrize("top", ["cli", "studies", "api"])
def test_nothing_imports_the_command_line_the_studies_or_the_api(top):
    # the package root loads the API by name on first use (PEP 562), not by an import statement
    users = {"cli": {"cli", "__main__"}, "studies": {"cli", "studies"}, "api": {"cli", "api"}}[top]
    bad = [f"{m} -> {d}" for m, deps in GRAPH.items() for d in deps
           if _package(d) == top and _package(m) not in users]
    assert not bad, "\n".join(sorted(bad))


def test_strongly_connected_finds_a_planted_cycle():
    # the checker itself: a three-module loop and a clean chain
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert strongly_connected(g) == [["a", "b", "c"]]
