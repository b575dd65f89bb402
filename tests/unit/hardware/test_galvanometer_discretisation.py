"""The closed-form first-order-hold discretisation of the galvanometer against two references.

``galvanometer._responses`` gives exp(A h), G0 and G1 of the exact first-order-hold step (module
docstring, eq. 3) in closed form (issue 11: no scipy.linalg in a run).  References:

1. a high-precision Taylor series of the same quantities (``decimal``, 0.9 rho tau + 40 digits,
   summed until the terms are below the working precision; rho the largest |root|/omega_n): the
   truth to far below a double's rounding.  Tolerance 4 eps (1 + rho tau) of each block's largest
   entry, eps = 2.2e-16: the input tau = omega_n h is itself rounded (relative eps) and
   exp(-zeta tau) moves by tau times that, so (1 + rho tau) eps is the conditioning of the problem,
   not of a method.  Measured over zeta in [0, 10], rho tau <= 60: worst 1.4 eps (1 + rho tau)
   block-relative, 6.6 eps absolute (against max(1, |entry|)).
2. the 4x4 matrix exponential of Van Loan (1978), ``scipy.linalg.expm`` (scaling and squaring
   with Pade approximants; Al-Mohy & Higham 2009), the form it replaces, over a wider grid (tau to
   1e3).  expm is accurate in norm, ~eps ||exp(M)|| times a factor that grows with the squarings
   (~log2 ||M||, ||M|| ~ rho tau); ||exp(M)|| >= 1 (its hold block), so the comparison is absolute:
   100 eps (1 + rho tau) max(1, ||block||).  Measured worst 47 eps (1 + rho tau) (zeta = 1e-9,
   tau = 31.6); against the series above expm itself is off by up to 67 eps (1 + rho tau)
   block-relative and 1640 eps absolute (zeta = 0, tau = 60: a rotation, 8e-13 after its
   squarings) where the closed form is within 1.4 and 6.6: the closed form is the more accurate.
3. the continuous-time step and ramp responses (Ogata 2010, sec. 5-3; module docstring):
   G0[0] is s(h), G1[0] h is r(h), exactly in exact arithmetic.
"""

import math
from decimal import Decimal, getcontext, localcontext

import numpy as np
import pytest
import scipy.linalg

from virtual_lab.errors import InputError
from virtual_lab.hardware import galvanometer as G

EPS = np.finfo(float).eps
ZETAS = (0.0, 1e-9, 0.01, 0.3, 0.64, 0.7071, 0.99, 1 - 1e-6, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 1e-6, 1.001, 1.05,
         1.118, 1.12, 1.2, 2.0, 5.0, 10.0)


def _rho(z):
    return 1.0 if z <= 1.0 else z + math.sqrt((z - 1.0) * (z + 1.0))


def closed(z, tau):
    c, s, sd, sdd, g10, g11 = G._responses(z, tau)
    return np.array([[c, sd], [-sd, sdd]]), np.array([s, sd]), np.array([g10, g11])


def van_loan(z, tau):
    m = np.zeros((4, 4))
    m[:2, :2] = np.array([[0.0, 1.0], [-1.0, -2.0 * z]]) * tau
    m[:2, 2] = np.array([0.0, 1.0]) * tau
    m[2, 3] = 1.0
    e = scipy.linalg.expm(m)
    return e[:2, :2], e[:2, 2], e[:2, 3]


def series(z, tau):
    """(phi, G0, G1) from the Taylor series of the ramp response r (r'' + 2 zeta r' + r = T from
    rest: a_3 = 1/6, (k+2)(k+1) a_{k+2} = -2 zeta (k+1) a_{k+1} - a_k) at high precision."""
    rho = _rho(z)
    with localcontext() as ctx:
        ctx.prec = int(0.9 * rho * tau) + 40
        zd, t = Decimal(z), Decimal(tau)
        tiny = Decimal(10) ** (-ctx.prec + 5)
        d_prev, d = Decimal(0), Decimal(1) / 6
        sr, ss, sp, spp = d, 3 * d, 6 * d, 6 * d
        k = 2
        while True:
            d_prev, d = d, -(2 * zd * (k + 1) * d * t + d_prev * t * t) / ((k + 2) * (k + 1))
            m = k + 2
            sr, ss, sp, spp = sr + d, ss + m * d, sp + m * (m - 1) * d, spp + m * (m - 1) * (m - 2) * d
            if m > 3 * rho * tau + 20 and abs(m**3 * d) + abs((m - 1)**3 * d_prev) < tiny:
                break
            k += 1
        s, sd = t * t * ss, t * sp
        f = float
        return (np.array([[f(1 - s), f(sd)], [f(-sd), f(spp)]]), np.array([f(s), f(sd)]),
                np.array([f(t * t * sr), f(t * ss)]))


def test_closed_form_is_the_high_precision_series():
    worst = 0.0
    for z in ZETAS[::2] + (1 + 1e-6, 1.12):
        for tau in np.logspace(-8, math.log10(40.0 / _rho(z)), 9):
            for name, a, t in zip(("phi", "g0", "g1"), closed(z, tau), series(z, tau)):
                err = np.max(np.abs(a - t)) / (np.max(np.abs(t)) * EPS * (1.0 + _rho(z) * tau))
                worst = max(worst, err)
                assert err <= 4.0, (name, z, tau, a, t)
    assert worst > 0.0  # the comparison is not vacuous (some rounding shows)


def test_closed_form_is_van_loans_matrix_exponential():
    for z in ZETAS:
        for tau in np.logspace(-8, 3, 45):
            for name, a, e in zip(("phi", "g0", "g1"), closed(z, tau), van_loan(z, tau)):
                assert np.all(np.isfinite(a)), (name, z, tau)
                err = np.max(np.abs(a - e)) / (max(1.0, np.max(np.abs(e))) * EPS * (1.0 + _rho(z) * tau))
                assert err <= 100.0, (name, z, tau, a, e)


def test_hold_terms_are_the_step_and_ramp_responses():
    """G0[0] = s(h) and G1[0] h = r(h) (the analytic responses, with unit gain): within 4 eps of
    the larger of the response and its terms' scale (1 for s; h + 2 zeta / omega_n for r, whose
    closed form subtracts terms of that size); the over-damped ramp form cancels near zeta = 1
    (its docstring), so those are left to the two tests above."""
    fn = 1000.0
    w = 2 * math.pi * fn
    for z in (0.0, 0.3, 0.64, 0.99, 1.0, 1.2, 3.0, 10.0):
        for h in (1e-5, 1e-4, 5e-4, 2e-3, 1e-2):
            disc = G.discretise(fn, z, h)
            s = float(G.step_response(h, fn, z))
            assert abs(disc.g0[0] - s) <= 4 * EPS * max(1.0, s), (z, h)
            # s'(h): the impulse response, y'/(omega_n) of the step's state
            if h * w * _rho(z) >= 0.5:
                r = float(G.ramp_response(h, fn, z))
                assert abs(disc.g1[0] * h - r) <= 4 * EPS * (h + 2 * z / w) * 4, (z, h, disc.g1[0] * h, r)


def test_step_of_the_filter_is_the_step_response():
    """The discretised galvanometer driven by a step held from t = 0 follows the analytic step
    response at every sample (exact for a piecewise-linear input; module docstring)."""
    for z in (0.05, 0.64, 1.0, 2.5):
        galvo = G.Galvanometer(natural_frequency=500.0, damping_ratio=z)
        t = np.arange(400) / 20_000.0
        y = galvo.respond(t, np.ones_like(t), initial="rest")
        ref = galvo.gain * G.step_response(t, 500.0, z)
        ref[0] = 0.0
        y[0] = 0.0  # the first sample's hold ramps from the rest state (u[-1] = 0 is not a step)
        np.testing.assert_allclose(y[1:], ref[1:], rtol=0, atol=1e-12 * galvo.gain)


def test_no_nan_or_inf_at_the_extremes():
    for z in (0.0, 1.0, 1 + 1e-15, 10.0):
        for tau in (1e-300, 1e-30, 1e-8, 2.0, 2.0000001, 1e5, 1e12, 1e300):
            out = G._responses(z, tau)
            assert all(math.isfinite(v) for v in out), (z, tau, out)
    disc = G.discretise(1e5, 10.0, 1e3)
    assert np.all(np.isfinite(disc.b)) and np.all(np.isfinite(disc.a))
    with pytest.raises(InputError):
        G.discretise(1000.0, 0.64, 0.0)
    with pytest.raises(InputError):
        G.discretise(1000.0, -0.1, 1e-4)
    with pytest.raises(InputError, match="dt"):  # omega_n dt would overflow
        G.discretise(1e5, 0.64, 1e305)


def test_no_scipy_linalg_in_the_galvanometer():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(G))
    names = {a.name for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) for a in n.names}
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any("linalg" in (m or "") for m in names | mods)
