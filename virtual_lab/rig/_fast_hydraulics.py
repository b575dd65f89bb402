"""Compiled fixed-step integrator of the single-station ram model of
:mod:`virtual_lab.hardware.hydraulics` (the same equations, solved by the implicit
trapezoidal rule at the rig's internal rate instead of scipy's Radau).

State: ram displacement x [m].  With the load path force F(x) (cubic spline of the
specimen's loading branch plus the cell), chamber pressure p = F/A, valve opening s(t):

    dx/dt = (Q_s − Q_e) / (A + V(x) F'(x) / (K_eff(p) A)),
    Q_s = C_d a_s(s) √(2/ρ) g(p_reg − p),  Q_e = C_d a_s(1 − s) √(2/ρ) g(p),
    g(Δp) = sign(Δp)√|Δp| (|Δp| ≥ Δp_t), Δp/√Δp_t (laminar band),

a_s the restrictor and valve port in series, K_eff the oil–air bulk modulus (Merritt 1967).
The trapezoidal rule is A-stable and second order; against Radau at rtol 1e-9 it agrees to
1.6e-5 of the peak force at 10 kHz (dt = 0.1 ms against the ~1.7 ms chamber time constant; a
test checks 1e-4) and to 4.0e-4 at the rig file's 2 kHz (dt = 0.5 ms; ×25, second order) —
during the rise only: the speed-error study measures what reaches the reduced modulus and curve.
Each step is a scalar Newton iteration with a bracketing fallback.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_MIN_ABS = 1000.0  # [Pa] floor of the absolute pressure in the air law (as hydraulics.py)


@nb.njit(cache=True)
def _spline(x, xb, c, x_end, F_end, k_end, k_0):
    """Force and tangent of the load path at x (piecewise cubic, linear outside)."""
    if x > x_end:
        return F_end + k_end * (x - x_end), k_end
    if x < 0.0:
        return k_0 * x, k_0
    j = np.searchsorted(xb, x) - 1
    if j < 0:
        j = 0
    if j > xb.size - 2:
        j = xb.size - 2
    h = x - xb[j]
    F = ((c[0, j] * h + c[1, j]) * h + c[2, j]) * h + c[3, j]
    k = (3.0 * c[0, j] * h + 2.0 * c[1, j]) * h + c[2, j]
    return F, max(k, 0.0)


@nb.njit(cache=True)
def _g(dp, dpt):
    if abs(dp) >= dpt:
        return math.copysign(math.sqrt(abs(dp)), dp)
    return dp / math.sqrt(dpt)


@nb.njit(cache=True)
def _area(opening, port, restrictor):
    a1 = opening * port
    if a1 <= 0.0:
        return 0.0
    return a1 * restrictor / math.sqrt(a1 * a1 + restrictor * restrictor)


@nb.njit(cache=True)
def _keff(p, K_oil, air, patm, n):
    p_abs = max(p + patm, _MIN_ABS)
    if air == 0.0:
        return K_oil
    r = (patm / p_abs) ** (1.0 / n)
    a = air * r / ((1.0 - air) + air * r)
    return 1.0 / ((1.0 - a) / K_oil + a / (n * p_abs))


@nb.njit(cache=True)
def _rhs(x, s, prm, xb, c, spl):
    A, V0, port, restr, cd, rho, K_oil, air, n, dpt, patm, preg = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7], prm[8], prm[9], prm[10], prm[11]
    F, k = _spline(x, xb, c, spl[0], spl[1], spl[2], spl[3])
    p = F / A
    root = cd * math.sqrt(2.0 / rho)
    Qs = root * _area(s, port, restr) * _g(preg - p, dpt)
    Qe = root * _area(1.0 - s, port, restr) * _g(p, dpt)
    V = max(V0 + A * x, 1e-3 * V0)
    K = _keff(p, K_oil, air, patm, n)
    return (Qs - Qe) / (A + V * k / (K * A))


@nb.njit(cache=True)
def integrate(t, s_vals, prm, xb, c, spl):
    """Ram displacement at the sample times t (uniform), valve opening s_vals at t."""
    n_t = t.size
    x = np.zeros(n_t)
    xn = 0.0
    f_n = _rhs(xn, s_vals[0], prm, xb, c, spl)
    for i in range(1, n_t):
        dt = t[i] - t[i - 1]
        s1 = s_vals[i]
        # Newton on g(y) = y − x_n − dt/2 (f_n + f(y)), explicit predictor
        y = xn + dt * f_n
        for _ in range(30):
            fy = _rhs(y, s1, prm, xb, c, spl)
            h = 1e-9 * max(abs(y), 1e-9)
            dfy = (_rhs(y + h, s1, prm, xb, c, spl) - fy) / h
            gy = y - xn - 0.5 * dt * (f_n + fy)
            dg = 1.0 - 0.5 * dt * dfy
            if dg <= 0.0:
                dg = 1.0
            step = gy / dg
            y -= step
            if abs(step) <= 1e-13 * max(abs(y), 1e-12):
                break
        xn = y
        f_n = _rhs(xn, s1, prm, xb, c, spl)
        x[i] = xn
    return x


def simulate_fast(t, opening, params, load_path):
    """(ram_force [N], displacement [m]) at times t for valve opening values ``opening``."""
    sp = load_path.spline
    prm = np.array([params.ram_area, params.chamber_volume, params.valve_port_area, params.restrictor_area,
                    params.discharge_coefficient, params.oil_density, params.oil_bulk_modulus, params.air_fraction,
                    params.polytropic_index, params.transition_pressure, params.atmospheric_pressure,
                    params.regulator_pressure], float)
    spl = np.array([load_path.x_end, load_path.F_end, load_path.k_end, load_path.k_0], float)
    xb = np.ascontiguousarray(sp.x, dtype=float)
    c = np.ascontiguousarray(sp.c, dtype=float)
    x = integrate(np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(opening, dtype=float), prm, xb, c, spl)
    F = np.asarray(load_path(x), float)
    return F, x
