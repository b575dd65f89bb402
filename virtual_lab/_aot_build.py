"""Build the ahead-of-time module of the rig's kernels (see :mod:`virtual_lab._aot`).

    python -m virtual_lab._aot_build [PATH] [--verbose]     # default PATH: virtual_lab._aot.module_path()

Imports numba (and compiles through it); run in a child process by ``virtual_lab._aot.prepare``.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import os
import tempfile
from pathlib import Path

from . import _numba
from ._aot import MODULE_NAME, _ensure, decode_type, export_name, module_path, signatures


def build(out: Path | None = None, *, kernels=None, verbose: bool = False) -> Path:
    """Compile the entry kernels (or those of ``kernels``, keys ``"module:name"``) into the
    extension module at ``out`` (default :func:`virtual_lab._aot.module_path`), atomically: built in
    a temporary folder beside it, then renamed into place."""
    target = Path(out) if out is not None else module_path()
    _numba.materialise()
    from numba.pycc import CC

    with tempfile.TemporaryDirectory(prefix=".build-", dir=_ensure(target.parent.parent)) as tmp:
        cc = CC(MODULE_NAME)
        cc.output_dir = tmp
        cc.verbose = verbose
        chosen = signatures() if kernels is None else {k: signatures()[k] for k in kernels}
        for k, sigs in chosen.items():
            module_name, name = k.split(":")
            dispatcher = getattr(importlib.import_module(module_name), name)  # rebound by materialise()
            for i, sig in enumerate(sigs):
                argtypes = tuple(decode_type(c) for c in sig["args"])
                cc.export(export_name(k, i), decode_type(sig["result"])(*argtypes))(_forwarder(dispatcher, len(argtypes)))
        cc.compile()
        built = Path(tmp) / (MODULE_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])
        if not built.exists():
            raise RuntimeError(f"pycc wrote no {built.name}")
        os.replace(built, _ensure(target.parent) / target.name)
    _prune(target.parent)
    return target


#: built modules kept beside the newest (other source versions: a checkout switched back and
#: forth between branches keeps its modules; older ones are removed, 1.5 MB each)
KEEP = 3


def _prune(current: Path) -> None:
    import shutil

    others = [d for d in current.parent.iterdir() if d.is_dir() and d != current and not d.name.startswith(".")]
    others.sort(key=lambda d: d.stat().st_mtime, reverse=True)
    for old in others[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)


def _forwarder(dispatcher, n: int):
    """``f(a0, ..., a(n-1)) -> dispatcher(a0, ...)``: what is exported.  The kernel itself is
    compiled as the wrapper's callee, by its own dispatcher with its own options
    (``error_model``, ``inline`` of its callees) and from numba's cache when it is there —
    exactly the machine code of the JIT; the wrapper only passes the arguments on."""
    args = ", ".join(f"a{i}" for i in range(n))
    namespace = {"_kernel": dispatcher}
    exec(compile(f"def forward({args}):\n    return _kernel({args})\n", f"<aot {dispatcher.__qualname__}>", "exec"),
         namespace)
    return namespace["forward"]


def _main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m virtual_lab._aot_build", description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", help="the module file to write (default: its cache place)")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    print(build(Path(args.path) if args.path else None, verbose=args.verbose))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
