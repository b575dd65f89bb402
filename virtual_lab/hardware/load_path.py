"""The load path of the hydraulics: force [N] of specimen + cell + load cell against the ram
displacement [m], a natural cubic spline (``virtual_lab.hardware.hydraulics`` integrates the ram
along it; the rig's loading chain makes one per cycle from the specimen's loading branch).

The spline is scipy's ``CubicSpline(x, F, bc_type="natural")`` and its evaluation scipy's
``PPoly``'s, computed compiled in their order of operations (:func:`_natural_spline`,
:func:`_evaluate_pieces`): the same doubles without scipy's per-call layers, which cost a
recorded cycle more than the solve (``tests/unit/hardware/test_compiled_paths.py`` compares them
bit for bit).
"""

from __future__ import annotations

import functools

from .._numba import nb
import numpy as np

from ..errors import InputError
from .validation import check_finite

__all__ = ["LoadPath"]


class LoadPath:
    """Force [N] of the load path (specimen + cell + load cell) against ram displacement [m]:
    a C² natural cubic spline through the points (x, F) (x increasing from 0), linear beyond its
    ends, with its analytic tangent stiffness — the stiff ODE needs a smooth right-hand side.

    The spline is scipy's ``CubicSpline(x, F, bc_type="natural")`` computed by
    :func:`_natural_spline` (its tridiagonal system solved as LAPACK's dgtsv solves it) and
    evaluated by :func:`_evaluate_pieces` (as scipy's PPoly evaluates): the same doubles without
    scipy's per-call layers (``tests/unit/hardware/test_load_path.py`` compares them bit for bit);
    :attr:`spline` and :attr:`dspline` are the scipy objects, made when asked for.
    """

    def __init__(self, x, F):
        x = check_finite("load_path.x", x)
        F = check_finite("load_path.F", F)
        if x.ndim != 1 or x.size < 2 or F.shape != x.shape or not np.all(np.diff(x) > 0):
            raise InputError("load_path", f"{x.size} points", "at least two points (x increasing, F at each) [m, N]")
        self.x_end = float(x[-1])
        self._points = (x, F)
        self.knots = np.ascontiguousarray(x, dtype=float)
        coefficients, solved = _natural_spline(self.knots, np.ascontiguousarray(F, dtype=float))
        self.coefficients = coefficients if solved else self.spline.c  # (singular: scipy says so)
        # the derivative's pieces as PPoly.derivative makes them: c[:-1] × (3, 2, 1)
        self.tangent_coefficients = self.coefficients[:-1] * np.array([3.0, 2.0, 1.0])[:, None]
        self.F_end = float(F[-1])
        self.k_end = float(_evaluate_pieces(self.tangent_coefficients, self.knots, np.array([self.x_end]))[0])
        self.k_0 = float(_evaluate_pieces(self.tangent_coefficients, self.knots, np.zeros(1))[0])

    @functools.cached_property
    def spline(self):
        """The spline as scipy's ``CubicSpline`` (the same pieces; scipy imported on demand)."""
        from scipy.interpolate import CubicSpline

        return CubicSpline(*self._points, bc_type="natural")

    @functools.cached_property
    def dspline(self):
        """Its derivative as a scipy ``PPoly``."""
        return self.spline.derivative()

    def _pieces(self, coefficients, x):
        x = np.asarray(x, float)
        inside = _evaluate_pieces(coefficients, self.knots,
                                  np.ascontiguousarray(np.clip(x, 0.0, self.x_end)).reshape(-1))
        return x, inside.reshape(x.shape)

    def __call__(self, x):
        x, inside = self._pieces(self.coefficients, x)
        return np.where(x > self.x_end, self.F_end + self.k_end * (x - self.x_end),
                        np.where(x < 0, self.k_0 * x, inside))

    def tangent(self, x):
        x, inside = self._pieces(self.tangent_coefficients, x)
        return np.maximum(np.where(x > self.x_end, self.k_end, np.where(x < 0, self.k_0, inside)), 0.0)


@nb.njit(cache=True)
def _natural_spline(x, y):
    """Pieces c (4, n−1) of scipy's natural ``CubicSpline(x, y)``, operation for operation: its
    tridiagonal system for the knot slopes as ``CubicSpline.__init__`` fills it, solved as
    LAPACK's dgtsv solves it (Gaussian elimination with row interchanges where a sub-diagonal
    entry is the larger), the pieces as ``CubicHermiteSpline`` forms them; (c, False) if singular."""
    n = x.size
    dx = np.diff(x)
    slope = np.diff(y) / dx
    d = np.empty(n)
    du = np.empty(n - 1)
    dl = np.empty(n - 1)
    b = np.empty(n)
    for i in range(1, n - 1):
        d[i] = 2 * (dx[i - 1] + dx[i])
        b[i] = 3 * (dx[i] * slope[i - 1] + dx[i - 1] * slope[i])
        du[i] = dx[i - 1]
    for i in range(n - 2):
        dl[i] = dx[i + 1]
    # natural ends (second derivative 0): bc (2, 0.0) of CubicSpline
    d[0] = 2 * dx[0]
    du[0] = dx[0]
    b[0] = -0.5 * 0.0 * (dx[0] * dx[0]) + 3 * (y[1] - y[0])
    d[n - 1] = 2 * dx[n - 2]
    dl[n - 2] = dx[n - 2]
    b[n - 1] = 0.5 * 0.0 * (dx[n - 2] * dx[n - 2]) + 3 * (y[n - 1] - y[n - 2])
    # dgtsv, one right-hand side
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):
            if d[i] == 0.0:
                return np.empty((4, 0)), False
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
            if i < n - 2:
                dl[i] = 0.0
        else:
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - fact * b[i + 1]
    if d[n - 1] == 0.0:
        return np.empty((4, 0)), False
    s = b
    s[n - 1] = s[n - 1] / d[n - 1]
    if n > 1:
        s[n - 2] = (s[n - 2] - du[n - 2] * s[n - 1]) / d[n - 2]
    for i in range(n - 3, -1, -1):
        s[i] = (s[i] - du[i] * s[i + 1] - dl[i] * s[i + 2]) / d[i]
    c = np.empty((4, n - 1))
    for i in range(n - 1):
        t = (s[i] + s[i + 1] - 2 * slope[i]) / dx[i]
        c[0, i] = t / dx[i]
        c[1, i] = (slope[i] - s[i]) / dx[i] - t
        c[2, i] = s[i]
        c[3, i] = y[i]
    return c, True


@nb.njit(cache=True)
def _evaluate_pieces(c, xb, x):
    """The piecewise polynomial (c, xb) at x as scipy's PPoly evaluates it (extrapolating): the
    piece with xb[i] <= x < xb[i+1] (the last one at its right end), the powers of x − xb[i]
    summed from the constant term up."""
    nx = xb.size
    k = c.shape[0]
    out = np.empty(x.size)
    for m in range(x.size):
        xv = x[m]
        if not (xb[0] <= xv <= xb[nx - 1]):
            i = 0 if xv < xb[0] else nx - 2
        elif xv == xb[nx - 1]:
            i = nx - 2
        else:
            i = np.searchsorted(xb, xv, side="right") - 1
        s = xv - xb[i]
        res = 0.0
        z = 1.0
        for kp in range(k):
            res = res + c[k - kp - 1, i] * z
            if kp < k - 1:
                z *= s
        out[m] = res
    return out
