"""The time grid of a recorded cycle and the derivative on it.

Every cycle of a rig at one internal rate and period samples the same times t = arange(n) / rate:
:func:`time_grid` makes that array once, read-only, so the components can remember what they
derive from it (``virtual_lab.hardware.validation.memo_on_array``).  :func:`gradient` is
``numpy.gradient(f, t)`` (second-order central differences inside, first-order at the ends, on
the exact steps of t) with the coefficients computed once per grid, the same doubles.
"""

from __future__ import annotations

import functools

from .._numba import nb
import numpy as np

from ..hardware.validation import memo_on_array


@functools.lru_cache(maxsize=16)
def time_grid(n: int, rate: float) -> np.ndarray:
    """The sample times arange(n) / rate [s], read-only (one array per (n, rate))."""
    t = np.arange(int(n)) / float(rate)
    t.flags.writeable = False
    return t


def _coefficients(t: np.ndarray):
    """numpy.gradient's spacing of t: (uniform step or None, a, b, c, first step, last step),
    computed as numpy computes them."""
    dx = np.diff(t)
    if (np.diff(dx) == dx[0]).all() if dx.size > 1 else True:
        return dx[0], None, None, None
    dx1, dx2 = dx[0:-1], dx[1:]
    a = -(dx2) / (dx1 * (dx1 + dx2))
    b = (dx2 - dx1) / (dx1 * dx2)
    c = dx1 / (dx2 * (dx1 + dx2))
    return dx, a, b, c


@nb.njit(cache=True)
def _nonuniform(f, dx, a, b, c):
    n = f.size
    out = np.empty(n)
    for i in range(1, n - 1):
        out[i] = a[i - 1] * f[i - 1] + b[i - 1] * f[i] + c[i - 1] * f[i + 1]
    out[0] = (f[1] - f[0]) / dx[0]
    out[n - 1] = (f[n - 1] - f[n - 2]) / dx[n - 2]
    return out


def gradient(f: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``numpy.gradient(f, t)`` for 1-D float arrays of one length >= 3 (same doubles)."""
    f = np.asarray(f, dtype=float)
    t = np.asarray(t, dtype=float)
    if f.ndim != 1 or f.shape != t.shape or f.size < 3:
        return np.gradient(f, t)
    dx, a, b, c = memo_on_array(t, "gradient", _coefficients)
    if a is None:
        return np.gradient(f, dx)
    return _nonuniform(np.ascontiguousarray(f), dx, a, b, c)
