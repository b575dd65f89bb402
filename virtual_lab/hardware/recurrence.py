"""Linear recursive filters, compiled: ``scipy.signal.lfilter``'s arithmetic for float64, operation
for operation, so that the rig's recorded cycles need not import ``scipy.signal``.

Importing ``scipy.signal`` imports ``scipy.stats``, ``scipy.interpolate`` and ``scipy.spatial``
with it: about a second of CPU, the largest single cost of starting ``virtual-lab run`` (issue 11,
item 1), for three first- and second-order recurrences (the galvanometer's exact discretisation,
the bridge balance unit's drift, the cell's bedding creep).  :func:`lfilter` is the transposed
direct form II of scipy's ``_linear_filter`` (scipy/signal/_lfilter.c, ``DOUBLE_filt``): the
coefficients divided by ``a[0]``, then per sample ``y = z[0] + b[0] x``,
``z[i] = (z[i+1] + x b[i+1]) - y a[i+1]``, ``z[-1] = x b[-1] - y a[-1]`` — the same roundings in
the same order (no fused multiply-add: numba compiles without fast-math), so the output is the
same doubles (``tests/unit/hardware/test_recurrence.py`` compares it with scipy bit for bit).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..errors import InputError


@nb.njit(cache=True)
def _filter(b, a, x, z):
    """Transposed direct form II over ``x``; ``b``, ``a`` of one length n >= 2; ``z`` (n-1,) the
    delays, updated in place (the final conditions)."""
    n = b.size
    a0 = a[0]
    bn = np.empty(n)
    an = np.empty(n)
    for i in range(n):
        bn[i] = b[i] / a0
        an[i] = a[i] / a0
    y = np.empty(x.size)
    for k in range(x.size):
        xn = x[k]
        yn = z[0] + bn[0] * xn
        for i in range(n - 2):
            z[i] = z[i + 1] + xn * bn[i + 1] - yn * an[i + 1]
        z[n - 2] = xn * bn[n - 1] - yn * an[n - 1]
        y[k] = yn
    return y


def lfilter(b, a, x, zi=None):
    """``scipy.signal.lfilter(b, a, x, zi=zi)`` for a 1-D float signal and a recursive filter
    (``len(a) >= 2``, ``a[0] != 0``): ``y``, or ``(y, zf)`` when ``zi`` is given."""
    b = np.atleast_1d(np.asarray(b, dtype=float))
    a = np.atleast_1d(np.asarray(a, dtype=float))
    x = np.ascontiguousarray(x, dtype=float)
    if b.ndim != 1 or a.ndim != 1 or x.ndim != 1 or a.size < 2 or b.size < 1 or a[0] == 0.0:
        raise InputError("lfilter", f"b {b.shape}, a {a.shape}, x {x.shape}",
                         "1-D coefficients and signal, len(a) >= 2, a[0] != 0")
    n = max(a.size, b.size)
    b = np.concatenate([b, np.zeros(n - b.size)])
    a = np.concatenate([a, np.zeros(n - a.size)])
    z = np.zeros(n - 1) if zi is None else np.array(zi, dtype=float).reshape(-1).copy()
    if z.size != n - 1:
        raise InputError("zi", z.size, f"{n - 1} initial conditions")
    y = _filter(b, a, x, z)
    return y if zi is None else (y, z)
