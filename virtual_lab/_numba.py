"""numba, imported once for every compiled kernel of virtual_lab, without scipy.linalg.

numba's CPU target imports ``numba.np.arraymath`` when it first refreshes its registries (at the
first dispatch of any ``@njit`` function).  That module runs ``_HAVE_BLAS = _check_blas()`` at
import, and ``_check_blas`` calls ``numba.np.linalg.ensure_blas()``, which imports
``scipy.linalg.cython_blas`` and with it all of scipy.linalg (about 0.2 s of CPU: issue 11, item 1;
docs/performance.md "Start-up").  ``_HAVE_BLAS`` only chooses how ``np.dot``, ``np.vdot`` and
friends are lowered *when a kernel uses them* (BLAS, or numba's own inner-product loop); no kernel
of virtual_lab does.  So ``numba.np.arraymath`` is imported here with ``ensure_blas`` replaced, for
that one import, by a check that scipy is installed (``importlib.util.find_spec``: scipy is a base
dependency of virtual_lab, so the answer is the one numba would have found), and then restored, in
``numba.np.linalg`` and in arraymath's own binding.  A kernel that does use BLAS still calls the
real ``ensure_blas`` when it is typed, which imports scipy.linalg then, and checks the LAPACK
integer width as before.

Guarded: a numba without these attributes (another version) gets a plain ``import numba``, and
nothing else changes.  Every module with compiled kernels does ``from .._numba import nb``.
"""

from __future__ import annotations

import importlib.util
import sys

import numba

nb = numba


def _scipy_installed() -> None:
    """``ensure_blas`` for the one import of arraymath: ImportError (numba's "no BLAS") if scipy
    cannot be found, without importing it."""
    if importlib.util.find_spec("scipy") is None:
        raise ImportError("scipy 0.16+ is required for linear algebra")


def _import_arraymath_without_scipy() -> bool:
    """Import ``numba.np.arraymath`` with its BLAS check deferred; True if that was done, False if
    this numba is not shaped as expected (or arraymath was already imported) and nothing was
    changed."""
    if "numba.np.arraymath" in sys.modules:
        return False
    try:
        import numba.np.linalg as linalg
    except ImportError:
        return False
    real = getattr(linalg, "ensure_blas", None)
    if not callable(real):
        return False
    linalg.ensure_blas = _scipy_installed
    try:
        import numba.np.arraymath as arraymath
    finally:
        linalg.ensure_blas = real
    if getattr(arraymath, "ensure_blas", None) is _scipy_installed:
        arraymath.ensure_blas = real
    return True


DEFERRED_BLAS_CHECK = _import_arraymath_without_scipy()

__all__ = ["nb", "numba", "DEFERRED_BLAS_CHECK"]
