"""Package rules of virtual_lab.reduction: it reads records only (never rig, hardware, specimen)."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import virtual_lab.reduction as reduction

PACKAGE = Path(reduction.__file__).parent
DOCS = Path(__file__).resolve().parents[3] / "docs" / "reduction.md"
ALLOWED_TOP = {"numpy", "scipy", "pandas"}
ALLOWED_VL = ("virtual_lab.records", "virtual_lab.errors", "virtual_lab.events", "virtual_lab.fileio")
FORBIDDEN = ("virtual_lab.rig", "virtual_lab.hardware", "virtual_lab.specimen")


def _imports(path: Path):
    """(module, line, inside a function) for every import of a module, relative ones resolved."""
    tree = ast.parse(path.read_text())
    funcs = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    inner = {id(x) for f in funcs for x in ast.walk(f) if isinstance(x, (ast.Import, ast.ImportFrom))}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno, id(node) in inner
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = "virtual_lab.reduction"
                yield (f"{base}.{node.module}" if node.module else base), node.lineno, id(node) in inner
            else:
                yield node.module, node.lineno, id(node) in inner


def test_every_module_imports_only_records_numpy_scipy_pandas():
    modules = sorted(PACKAGE.glob("*.py"))
    assert len(modules) >= 10
    for path in modules:
        for name, line, in_function in _imports(path):
            top = name.split(".")[0]
            where = f"{path.name}:{line} imports {name}"
            assert not name.startswith(FORBIDDEN), where
            if name == "__future__" or top in sys.stdlib_module_names or top in ALLOWED_TOP:
                continue
            if name.startswith("virtual_lab.reduction") or name.startswith(ALLOWED_VL):
                continue
            if top == "matplotlib":
                assert in_function, f"{where} at module level (matplotlib only inside plotting functions)"
                continue
            raise AssertionError(where)


def test_the_package_imports_and_runs_with_rig_hardware_and_specimen_blocked():
    code = r"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[:2] in (['virtual_lab', 'rig'], ['virtual_lab', 'hardware'], ['virtual_lab', 'specimen']):
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
for name in ('virtual_lab.rig', 'virtual_lab.hardware', 'virtual_lab.specimen'):
    sys.modules[name] = None
import virtual_lab.reduction as reduction
import virtual_lab.cli.reduction, virtual_lab.reduction.plotting
sys.path.insert(0, sys.argv[1])
from reduction_builders import make_record
red = reduction.reduce_record(make_record(2))
assert red.cycles['reduced'].all()
bad = [m for m in sys.modules if m.startswith(('virtual_lab.rig', 'virtual_lab.hardware', 'virtual_lab.specimen'))
       and sys.modules[m] is not None]
assert not bad, bad
print('ok')
"""
    done = subprocess.run([sys.executable, "-W", "error", "-c", code, str(Path(__file__).parent)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_public_api_is_documented():
    text = DOCS.read_text()
    for name in reduction.__all__:
        obj = getattr(reduction, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__doc__ and obj.__doc__.strip(), name
        assert name in text, f"docs/reduction.md does not mention {name}"


def test_docs_name_every_flag_kind_and_cycle_column():
    from virtual_lab.reduction import CURVE_COLUMNS, CYCLE_COLUMNS, FATAL_KINDS

    text = DOCS.read_text()
    for kind in FATAL_KINDS + ("no_shunt_step", "shunt_mismatch", "bad_shunt", "no_resilient_strain"):
        assert f"`{kind}`" in text, kind
    for col in CYCLE_COLUMNS + CURVE_COLUMNS:
        if col not in ("cycle", "repetition", "label", "reduced", "flags", "samples", "point"):
            assert col.split(" [")[0] in text, col
