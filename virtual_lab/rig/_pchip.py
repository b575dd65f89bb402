"""Monotone piecewise-cubic Hermite interpolation (PCHIP), compiled.

The same interpolant as ``scipy.interpolate.PchipInterpolator`` (Fritsch & Carlson 1980; the
weighted harmonic mean of the neighbouring secants at interior points, the one-sided
three-point formula with shape preservation at the ends — Moler, *Numerical Computing with
MATLAB*, 2004, §3.4), without its per-call Python overhead: a recorded cycle builds four of
them (ε1 and ε3 on the loading and the unloading branch) and evaluates each at every internal
sample.  ``tests/unit/rig/test_pchip.py`` checks it against scipy to round-off.
"""

from __future__ import annotations

from .._numba import nb
import numpy as np


@nb.njit(cache=True)
def _edge(h0, h1, m0, m1):
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > abs(3.0 * m0):
        return 3.0 * m0
    return d


@nb.njit(cache=True)
def slopes(x, y):
    """Derivatives of the PCHIP interpolant at the knots x (strictly increasing), y."""
    n = x.size
    d = np.empty(n)
    if n == 2:
        s = (y[1] - y[0]) / (x[1] - x[0])
        d[0] = s
        d[1] = s
        return d
    h = np.diff(x)
    m = np.diff(y) / h
    for k in range(1, n - 1):
        m0 = m[k - 1]
        m1 = m[k]
        if m0 == 0.0 or m1 == 0.0 or np.sign(m0) != np.sign(m1):
            d[k] = 0.0
        else:
            w1 = 2.0 * h[k] + h[k - 1]
            w2 = h[k] + 2.0 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / m0 + w2 / m1)
    d[0] = _edge(h[0], h[1], m[0], m[1])
    d[n - 1] = _edge(h[n - 2], h[n - 3], m[n - 2], m[n - 3])
    return d


@nb.njit(cache=True)
def evaluate(x, y, d, xq):
    """The Hermite cubic through (x, y) with slopes d at the points xq (extrapolated by the end
    cubics outside [x0, x_{n-1}], as scipy does)."""
    n = x.size
    out = np.empty(xq.size)
    for i in range(xq.size):
        t = xq[i]
        k = np.searchsorted(x, t, side="right") - 1
        if k < 0:
            k = 0
        elif k > n - 2:
            k = n - 2
        h = x[k + 1] - x[k]
        s = (t - x[k]) / h
        s2 = s * s
        s3 = s2 * s
        out[i] = ((2.0 * s3 - 3.0 * s2 + 1.0) * y[k] + (s3 - 2.0 * s2 + s) * h * d[k]
                  + (-2.0 * s3 + 3.0 * s2) * y[k + 1] + (s3 - s2) * h * d[k + 1])
    return out


def pchip(x, y, xq) -> np.ndarray:
    """PCHIP interpolation of (x, y) at xq (x strictly increasing, at least two knots)."""
    x = np.ascontiguousarray(x, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    return evaluate(x, y, slopes(x, y), np.ascontiguousarray(xq, dtype=float))
