"""Linear recursive filters of the hardware models, compiled: scipy's ``lfilter`` loop, operation
for operation.

The galvanometer (second order), the bridge balance unit's excitation drift and the cell's
bedding (first order) run linear recurrences over a recorded cycle.  ``scipy.signal.lfilter``
runs them in compiled code, but a call pays for its Python layers and importing ``scipy.signal``
costs about a second of start-up.  :func:`lfilter` here repeats the transposed direct form II of
scipy's ``_linear_filter`` (``scipy/signal/_lfilter.c``) in the same order of operations, so the
outputs are the same doubles::

    y[k]   = z[0] + b[0] x[k]
    z[i]   = z[i+1] + x[k] b[i+1] − y[k] a[i+1]      (i = 0 … m−2)
    z[m−1] = x[k] b[m] − y[k] a[m]

with a[0] = 1 (the coefficients divided by a[0] first, as scipy does) and b, a padded with zeros
to one length m + 1.  ``tests/unit/hardware/test_recurrence.py`` compares it with scipy bit for
bit.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from virtual_lab.errors import InputError

__all__ = ["lfilter"]


@nb.njit(cache=True)
def _filter(b, a, x, z):
    m = z.size
    y = np.empty(x.size)
    for k in range(x.size):
        xk = x[k]
        yk = z[0] + b[0] * xk
        for i in range(m - 1):
            z[i] = z[i + 1] + xk * b[i + 1] - yk * a[i + 1]
        z[m - 1] = xk * b[m] - yk * a[m]
        y[k] = yk
    return y


def lfilter(b, a, x, zi) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.lfilter(b, a, x, zi=zi)`` for 1-D float arrays: (y, final conditions)."""
    b = np.asarray(b, dtype=float)
    a = np.asarray(a, dtype=float)
    if b.shape == a.shape and a.ndim == 1 and a.size >= 2 and a[0] == 1.0:  # already of one length, a[0] = 1
        z = np.array(zi, dtype=float).reshape(-1)
        if z.size == a.size - 1:
            return _filter(b, a, np.ascontiguousarray(x, dtype=float), z), z
    if b.ndim != 1 or a.ndim != 1 or not b.size or not a.size or a[0] == 0.0:
        raise InputError("a", a, "1-D coefficient arrays with a[0] != 0")
    n = max(a.size, b.size)
    if n < 2:
        raise InputError("a", a, "a recursive filter of order >= 1")
    bb, aa = np.zeros(n), np.zeros(n)
    bb[:b.size], aa[:a.size] = b, a
    if aa[0] != 1.0:
        bb, aa = bb / aa[0], aa / aa[0]
    z = np.array(zi, dtype=float).reshape(-1)
    if z.size != n - 1:
        raise InputError("zi", z.shape, f"{n - 1} initial conditions")
    y = _filter(bb, aa, np.ascontiguousarray(x, dtype=float), z)
    return y, z
