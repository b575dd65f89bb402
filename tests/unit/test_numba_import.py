"""``virtual_lab._numba``: numba without scipy.linalg at the first dispatch (issue 11, item 1).

numba's ``numba.np.arraymath`` checks for BLAS at import (``ensure_blas()``, which imports
``scipy.linalg.cython_blas`` and all of scipy.linalg); ``virtual_lab._numba`` has it imported
(by numba, when numba needs it) with that check reduced to "is scipy installed", and restores
the real ``ensure_blas``.  Each check
runs in a fresh interpreter and reads ``sys.modules`` (behaviour, not time).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest


def run(code: str, tmp_path) -> str:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    return done.stdout.strip().splitlines()[-1]


def test_the_first_dispatch_of_a_kernel_does_not_import_scipy_linalg(tmp_path):
    code = ("import sys\nimport numpy as np\nfrom virtual_lab.hardware.recurrence import lfilter\n"
            "y = lfilter(np.array([0.5, 0.5]), np.array([1.0, -0.25]), np.arange(6.0))\n"
            "import numba.np.arraymath\n"  # the registries were refreshed: arraymath is loaded
            "print(sorted(m for m in sys.modules if m.startswith('scipy.linalg')), y[-1])\n")
    out = run(code, tmp_path)
    assert out.startswith("[] "), out
    assert float(out.split()[-1]) != 0.0  # the kernel ran


def test_np_dot_in_a_kernel_still_uses_blas_and_the_real_check(tmp_path):
    a = np.linspace(-1.0, 2.0, 7)
    b = np.cos(np.arange(7.0))
    m = np.arange(12.0).reshape(3, 4) / 7.0
    code = ("import sys, numpy as np\nfrom virtual_lab import _numba\nfrom virtual_lab._numba import nb\n"
            "import numba.np.arraymath as am, numba.np.linalg as la\n"
            "assert _numba.DEFERRED_BLAS_CHECK and am._HAVE_BLAS\n"
            "assert am.ensure_blas is la.ensure_blas and la.ensure_blas.__module__ == 'numba.np.linalg'\n"
            "assert 'scipy.linalg' not in sys.modules\n"
            "@nb.njit(cache=False)\ndef f(a, b, m):\n    return np.dot(a, b), np.dot(m, m.T)\n"
            f"a = np.array({a.tolist()!r}); b = np.array({b.tolist()!r}); m = np.array({m.tolist()!r})\n"
            "d, mm = f(a, b, m)\n"
            "print(repr(d), repr(mm.tolist()), 'scipy.linalg' in sys.modules)\n")
    out = run(code, tmp_path)
    d, rest = out.split(" ", 1)
    mm, blas = rest.rsplit(" ", 1)
    assert float(d) == pytest.approx(float(np.dot(a, b)), rel=1e-15, abs=1e-15)
    assert np.allclose(np.array(eval(mm)), m @ m.T, rtol=1e-15, atol=0.0)
    assert blas == "True"  # the real ensure_blas ran when np.dot was typed


def test_importing_kernels_without_calling_one_loads_no_numba(tmp_path):
    code = ("import sys\nimport virtual_lab.specimen.specimen, virtual_lab.hardware.recurrence\n"
            "from virtual_lab import _numba\n"
            "print(_numba.DEFERRED_BLAS_CHECK, 'numba' in sys.modules, 'numba.np.arraymath' in sys.modules)\n")
    assert run(code, tmp_path) == "True False False"


def test_an_already_imported_arraymath_is_left_alone(tmp_path):
    code = ("import sys, numba.np.arraymath as am\nfrom virtual_lab import _numba\n"
            "print(_numba.DEFERRED_BLAS_CHECK, am._HAVE_BLAS, 'scipy.linalg' in sys.modules)\n")
    assert run(code, tmp_path) == "False True True"
