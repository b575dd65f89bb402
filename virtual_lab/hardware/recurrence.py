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

from .._numba import nb
import numpy as np

from virtual_lab.errors import InputError

__all__ = ["lfilter", "abs_max", "offset_filter"]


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


def lfilter(b, a, x, zi=None):
    """``scipy.signal.lfilter(b, a, x, zi=zi)`` for a 1-D float signal and a recursive filter
    (``len(a) >= 2``, ``a[0] != 0``): ``y``, or ``(y, zf)`` when ``zi`` is given.  ``x`` and ``zi``
    are not modified."""
    # b, a copied and x writeable (a read-only x copied): the arrays :func:`_filter` is compiled for
    # whoever calls (history_tail's bedding recurrence calls it so too), one specialisation
    b = np.array(b, dtype=float, ndmin=1)
    a = np.array(a, dtype=float, ndmin=1)
    x = np.ascontiguousarray(x, dtype=float)
    if not x.flags.writeable:
        x = x.copy()
    if b.shape == a.shape and a.ndim == 1 and a.size >= 2 and a[0] == 1.0 and zi is not None:
        z = np.array(zi, dtype=float).reshape(-1)  # a copy: the rig's hot path, already of one length
        if z.size == a.size - 1 and x.ndim == 1:
            return _filter(b, a, x, z), z
    if b.ndim != 1 or a.ndim != 1 or x.ndim != 1 or a.size < 2 or b.size < 1 or a[0] == 0.0:
        raise InputError("lfilter", f"b {b.shape}, a {a.shape}, x {x.shape}",
                         "1-D coefficients and signal, len(a) >= 2, a[0] != 0")
    n = max(a.size, b.size)
    bb, aa = np.zeros(n), np.zeros(n)
    bb[:b.size], aa[:a.size] = b, a
    if aa[0] != 1.0:
        bb, aa = bb / aa[0], aa / aa[0]
    z = np.zeros(n - 1) if zi is None else np.array(zi, dtype=float).reshape(-1)
    if z.size != n - 1:
        raise InputError("zi", z.size, f"{n - 1} initial conditions")
    y = _filter(bb, aa, x, z)
    return y if zi is None else (y, z)


@nb.njit(cache=True)
def abs_max(x):
    """``float(np.max(np.abs(x)))`` for a non-empty 1-D float array without NaN."""
    m = abs(x[0])
    for i in range(1, x.size):
        a = abs(x[i])
        if a > m:
            m = a
    return m


@nb.njit(cache=True)
def offset_filter(b, a, x, z, c, gain):
    """``gain * (lfilter(b, a, x + c, z)[0] - c)`` (b, a of one length, a[0] = 1, z of their
    length − 1, overwritten with the final state) in one pass: the galvanometer's filter run on
    its input offset by c, the offset taken off and the gain applied, each operation as the
    array expressions make it."""
    m = z.size
    y = np.empty(x.size)
    for k in range(x.size):
        xk = x[k] + c
        yk = z[0] + b[0] * xk
        for i in range(m - 1):
            z[i] = z[i + 1] + xk * b[i + 1] - yk * a[i + 1]
        z[m - 1] = xk * b[m] - yk * a[m]
        y[k] = gain * (yk - c)
    return y
