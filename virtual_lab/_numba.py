"""numba, imported once for every compiled kernel of virtual_lab, without scipy.linalg.

numba's CPU target imports ``numba.np.arraymath`` when it first refreshes its registries (at the
first dispatch of any ``@njit`` function).  That module runs ``_HAVE_BLAS = _check_blas()`` at
import, and ``_check_blas`` calls ``numba.np.linalg.ensure_blas()``, which imports
``scipy.linalg.cython_blas`` and with it all of scipy.linalg (about 0.2 s of CPU: issue 11, item 1;
docs/performance.md "Start-up").  ``_HAVE_BLAS`` only chooses how ``np.dot``, ``np.vdot`` and
friends are lowered *when a kernel uses them* (BLAS, or numba's own inner-product loop); no kernel
of virtual_lab does.  So when ``numba.np.arraymath`` is imported (by numba, whenever that is: a
command that imports kernels without calling one never pays for it), ``ensure_blas`` is replaced,
for that one import, by a check that scipy is installed (``importlib.util.find_spec``: scipy is a
base dependency of virtual_lab, so the answer is the one numba would have found), and then
restored, in ``numba.np.linalg`` and in arraymath's own binding.  A kernel that does use BLAS
still calls the real ``ensure_blas`` when it is typed, which imports scipy.linalg then, and checks
the LAPACK integer width as before.

The hook is an import finder for that one module, removed when it has been used.  Guarded: an
arraymath already imported, a numba without ``numba.np.linalg.ensure_blas`` or a loader without
``exec_module`` gets numba's own import, and nothing else changes.  Every module with compiled
kernels does ``from .._numba import nb``.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys

import numba

from . import _kernel_cache

nb = numba
DEPENDENCY_STAMPS = _kernel_cache.install(numba)  # caches stale when a file a kernel imports from changes
ARRAYMATH = "numba.np.arraymath"


def _scipy_installed() -> None:
    """``ensure_blas`` for the one import of arraymath: ImportError (numba's "no BLAS") if scipy
    cannot be found, without importing it."""
    if importlib.util.find_spec("scipy") is None:
        raise ImportError("scipy 0.16+ is required for linear algebra")


def _exec_deferring_blas_check(exec_module):
    """``exec_module`` of arraymath's loader, run with ``numba.np.linalg.ensure_blas`` replaced."""

    def run(module):
        import numba.np.linalg as linalg

        real = getattr(linalg, "ensure_blas", None)
        if not callable(real):
            return exec_module(module)
        linalg.ensure_blas = _scipy_installed
        try:
            return exec_module(module)
        finally:
            linalg.ensure_blas = real
            if getattr(module, "ensure_blas", None) is _scipy_installed:
                module.ensure_blas = real

    return run


class _DeferBlasCheck(importlib.abc.MetaPathFinder):
    """Finds ``numba.np.arraymath`` as the path finder does, with its BLAS check deferred."""

    def find_spec(self, name, path=None, target=None):
        if name != ARRAYMATH:
            return None
        _remove_hook()
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        loader = getattr(spec, "loader", None)
        if loader is not None and callable(getattr(loader, "exec_module", None)):
            loader.exec_module = _exec_deferring_blas_check(loader.exec_module)
        return spec


_HOOK = _DeferBlasCheck()


def _remove_hook() -> None:
    try:
        sys.meta_path.remove(_HOOK)
    except ValueError:
        pass


def _install_hook() -> bool:
    """True if arraymath's next import will defer the BLAS check; False (nothing changed) if it is
    already imported or this numba is not shaped as expected."""
    if ARRAYMATH in sys.modules:
        return False
    try:
        import numba.np.linalg as linalg
    except ImportError:
        return False
    if not callable(getattr(linalg, "ensure_blas", None)):
        return False
    if _HOOK not in sys.meta_path:
        sys.meta_path.insert(0, _HOOK)
    return True


DEFERRED_BLAS_CHECK = _install_hook()

__all__ = ["nb", "numba", "DEFERRED_BLAS_CHECK", "DEPENDENCY_STAMPS"]
