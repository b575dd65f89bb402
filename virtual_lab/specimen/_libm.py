"""Elementwise powers, cube roots, expm1 and log1p computed as the compiled kernels compute them.

numpy dispatches some float64 ufuncs to SIMD implementations chosen at run time from the CPU:
on a CPU with AVX-512 (numpy's ``X86_V4`` / ``AVX512_SKX`` targets) ``np.power``, ``np.exp``,
``np.log``, ``np.cbrt``, ``np.expm1``, ``np.log1p`` and the inverse trigonometric functions are
vectorised approximations that differ from the C library in the last bit for a few per cent of
arguments, where a CPU without AVX-512 uses the C library.  The compiled kernels (numba, no
fastmath) call the C library's ``pow`` for every ``**``.  Where a Python-level path computes a
value that a compiled path computes too (an initial guess of the same Newton solve, say), it
uses the functions below, so the two paths give the same doubles on every CPU, and the answers do
not depend on which SIMD target numpy picked (measured on an AMD EPYC with AVX-512: ``a ** (2/3)``
on 10⁵ random doubles differed from ``math.pow`` in 4.9 % of them).
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import called, nb

_JIT = dict(cache=True, nogil=True)


@nb.njit(**_JIT)
def _power(a, p, out):
    for i in range(a.size):
        out[i] = math.pow(a[i], p)


@nb.njit(**_JIT)
def _cbrt(a, out):
    for i in range(a.size):
        out[i] = np.cbrt(a[i])


@nb.njit(**_JIT)
def _expm1(a, out):
    for i in range(a.size):
        out[i] = np.expm1(a[i])


@nb.njit(**_JIT)
def _log1p(a, out):
    for i in range(a.size):
        out[i] = np.log1p(a[i])


def _apply(kernel, a, *args):
    arr = np.asarray(a, dtype=float)
    flat = np.ascontiguousarray(arr).ravel()
    out = np.empty_like(flat)
    called(kernel)(flat, *args, out)
    if arr.ndim == 0:
        return out.reshape(())[()]
    return out.reshape(arr.shape)


def cbrt(a):
    """``np.cbrt`` as a compiled kernel evaluates it (the C library's ``cbrt``)."""
    return _apply(_cbrt, a)


def expm1(a):
    """``np.expm1`` as a compiled kernel evaluates it (the C library's ``expm1``)."""
    return _apply(_expm1, a)


def log1p(a):
    """``np.log1p`` as a compiled kernel evaluates it (the C library's ``log1p``)."""
    return _apply(_log1p, a)


def power(a, p: float):
    """``a ** p`` elementwise (``a`` an array or a number, ``p`` a float) by the C library's
    ``pow``, as a compiled kernel evaluates ``x ** p``.  Each function returns an array of the
    input's shape (a numpy float for a number), as the numpy ufunc does."""
    return _apply(_power, a, float(p))
