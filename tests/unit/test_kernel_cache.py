"""``virtual_lab._kernel_cache``: a kernel's on-disk cache goes stale when a file it imports
from changes, not only its own.

numba keys ``cache=True`` on the content of the kernel's own file, so a caller compiled with a
callee of another file keeps the old callee after an edit of that file alone.  These tests build
a two-file package in a temporary folder (added to ``_kernel_cache.ROOTS``, as virtual_lab's own
folder is), edit the callee's file between fresh interpreters and read what the caller returns.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from virtual_lab import _kernel_cache


def write(path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))


def test_dependency_files_follow_relative_absolute_and_submodule_imports(tmp_path, monkeypatch):
    root = tmp_path / "pkg"
    write(root / "__init__.py", "from .a import x\n")
    write(root / "a.py", "from .sub.b import (\n    y,\n    z,\n)\nimport numpy as np\nx = 1\n")
    write(root / "sub" / "__init__.py", "")
    write(root / "sub" / "b.py", "from .. import c  # a module of the package\nfrom pkg.d import w\ny = z = 2\n")
    write(root / "c.py", "from . import a  # a cycle\n")
    write(root / "d.py", "import os, pkg.e\nw = 3\n")
    write(root / "e.py", "")
    write(root / "lonely.py", "from .missing import nothing\nimport json\n")
    monkeypatch.setattr(_kernel_cache, "ROOTS", [str(root)])
    rel = lambda files: sorted(os.path.relpath(f, root) for f in files)  # noqa: E731
    assert rel(_kernel_cache.dependency_files(root / "a.py")) == ["a.py", "c.py", "d.py", "e.py",
                                                                  os.path.join("sub", "b.py")]
    # ``from .. import c`` names a module: the package's __init__ is not a dependency through it
    assert rel(_kernel_cache.dependency_files(root / "sub" / "b.py")) == rel(
        _kernel_cache.dependency_files(root / "a.py"))
    assert rel(_kernel_cache.dependency_files(root / "lonely.py")) == ["lonely.py"]
    outside = tmp_path / "elsewhere.py"
    write(outside, "from pkg import a\n")
    assert _kernel_cache.dependency_files(outside) == (str(outside),)


def test_the_kernels_of_virtual_lab_depend_on_the_kernel_files_they_call():
    import virtual_lab.rig._chain_kernels as chain
    import virtual_lab.specimen._published_kernels as published

    def names(module):
        return {os.path.relpath(f, _kernel_cache.ROOTS[0]) for f in _kernel_cache.dependency_files(module.__file__)}

    assert os.path.join("hardware", "recurrence.py") in names(chain)  # _filter is compiled into it
    assert {os.path.join("specimen", "_kernels.py"), os.path.join("specimen", "_path_kernels.py")} <= names(published)


CALLER = """
    from virtual_lab._numba import nb
    from .callee import f, SCALE

    @nb.njit(cache=True)
    def g(x):
        return SCALE * f(x)
"""

RUN = """
    import sys
    from virtual_lab import _kernel_cache
    _kernel_cache.ROOTS.append(sys.argv[1])
    sys.path.insert(0, sys.argv[2])
    from stalepkg.caller import g
    print(g(3.0), sum(g.stats.cache_hits.values()), sum(g.stats.cache_misses.values()))
"""


def test_an_edit_of_the_callee_file_alone_recompiles_the_caller(tmp_path):
    pkg = tmp_path / "stalepkg"
    write(pkg / "__init__.py", "")
    write(pkg / "caller.py", CALLER)
    callee = pkg / "callee.py"
    write(callee, "from virtual_lab._numba import nb\nSCALE = 1.0\n\n@nb.njit(cache=True)\ndef f(x):\n    return x + 1.0\n")
    script = tmp_path / "run.py"
    write(script, RUN)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the __pycache__ beside the files

    def run() -> tuple[float, int, int]:
        done = subprocess.run([sys.executable, str(script), str(pkg), str(tmp_path)], capture_output=True,
                              text=True, env=env, check=True)
        value, hits, misses = done.stdout.split()
        return float(value), int(hits), int(misses)

    assert run() == (4.0, 0, 1)  # compiled and cached
    assert run() == (4.0, 1, 0)  # loaded from the cache
    assert list((pkg / "__pycache__").glob("caller.g-*.nbi"))
    # the callee's file alone changes (the caller's file, numba's own stamp, does not)
    write(callee, "from virtual_lab._numba import nb\nSCALE = 10.0\n\n@nb.njit(cache=True)\ndef f(x):\n    return x + 2.0\n")
    assert run() == (50.0, 0, 1)  # recompiled: the new callee and the new constant
