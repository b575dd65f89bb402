"""Unit tests of virtual_lab.hardware.galvanometer.

Closed forms: K. Ogata, Modern Control Engineering, 5th ed. (2010), sec. 5-3 (unit-step and
unit-ramp responses of the standard second-order system, under-, critically and
over-damped); E. O. Doebelin, Measurement Systems, 4th ed. (1990), sec. 3.3 (sinusoidal
steady state of a second-order instrument).

Tolerances. The discretisation is exact for piecewise-linear inputs, so the simulated step,
ramp and trapezoid responses must equal the closed forms up to rounding: 1e-9 of the final
value is asserted (the observed error is ~1e-14 at these sampling rates; rounding in the
direct-form recurrence grows like 1/(omega_n h)^2, still < 1e-10 at f_s/f_n = 1000). For a
sine the input is sampled and joined linearly: the fundamental of that piecewise-linear
interpolant has the amplitude sinc^2(omega h / 2) = 1 - (omega h)^2/12 + ... and no phase
shift (the triangle kernel of linear interpolation is symmetric), so the expected amplitude
is M(r) sinc^2(omega h/2) (7e-6 below M at 1.5 kHz and 1 MHz); what is left is the
aliased images of the interpolant, ~3e-11 here, hence rtol 1e-8 and 1e-9 rad.
"""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.galvanometer import (
    Galvanometer,
    GalvanometerParams,
    IdealGalvanometer,
    discretise,
    ramp_response,
    sine_amplitude_ratio,
    sine_phase,
    step_response,
)

EXACT_RTOL = 1e-9


@pytest.mark.parametrize("zeta", [0.0, 0.2, 0.64, 1.0, 2.0])
@pytest.mark.parametrize("fs", [1e4, 1e5])
def test_step_response_matches_closed_form(zeta, fs):
    g = Galvanometer(natural_frequency=1000.0, damping_ratio=zeta)
    t = np.arange(int(0.02 * fs)) / fs
    y = g.respond(t, np.full(t.shape, 2.5), initial="rest")
    expected = 2.5 * g.gain * step_response(t, 1000.0, zeta)
    assert np.max(np.abs(y - expected)) <= EXACT_RTOL * 2.5 * g.gain


@pytest.mark.parametrize("zeta", [0.3, 1.0, 3.0])
def test_ramp_response_matches_closed_form(zeta):
    """A ramp is piecewise linear: the first-order-hold discretisation must be exact."""
    g = Galvanometer(natural_frequency=400.0, damping_ratio=zeta)
    fs = 2e3  # only five samples per natural period: exactness does not need fine steps
    t = np.arange(200) / fs
    slope = 3.0  # [V/s]
    y = g.respond(t, slope * t, initial="rest")
    expected = g.gain * slope * ramp_response(t, 400.0, zeta)
    assert np.max(np.abs(y - expected)) <= EXACT_RTOL * g.gain * slope * t[-1]


@pytest.mark.parametrize("zeta", [0.64, 1.5])
def test_trapezoid_is_exact_at_any_step(zeta):
    """Trapezoid (corners on the grid) = superposed shifted ramps; exact at two steps."""
    fn = 1000.0
    g = Galvanometer(natural_frequency=fn, damping_ratio=zeta)
    corners = [(0.001, 1.0 / 0.004), (0.005, -1.0 / 0.004), (0.010, -1.0 / 0.004), (0.014, 1.0 / 0.004)]

    def u_exact(t):
        return sum(s * np.maximum(t - tc, 0.0) for tc, s in corners)

    def y_exact(t):
        return g.gain * sum(s * ramp_response(t - tc, fn, zeta) for tc, s in corners)

    for fs in (1e4, 4e4):
        t = np.arange(int(0.03 * fs) + 1) / fs
        y = g.respond(t, u_exact(t), initial="rest")
        assert np.max(np.abs(y - y_exact(t))) <= EXACT_RTOL * g.gain


def test_initial_states():
    g = Galvanometer()
    t = np.arange(500) * 1e-5
    # steady: at rest at K u0, constant input -> constant output
    y = g.respond(t, np.full(t.shape, 0.7))
    assert np.max(np.abs(y - 0.7 * g.gain)) <= EXACT_RTOL * 0.7 * g.gain
    # free response from (y0, 0) with no input = y0 (1 - s(t))
    y0 = 1e-3
    y = g.respond(t, np.zeros(t.shape), initial=(y0, 0.0))
    expected = y0 * (1.0 - step_response(t, 1000.0, 0.64))
    assert np.max(np.abs(y - expected)) <= EXACT_RTOL * y0
    # single sample
    assert g.respond([0.0], [2.0])[0] == pytest.approx(2.0 * g.gain)


@pytest.mark.parametrize("zeta", [0.3, 0.64])
@pytest.mark.parametrize("r", [0.3, 0.9, 1.0, 1.5])
def test_sine_steady_state_amplitude_and_phase(zeta, r):
    fn = 1000.0
    f = r * fn
    g = Galvanometer(natural_frequency=fn, damping_ratio=zeta)
    fs = 1e6
    settle = 0.02  # exp(-zeta omega_n settle) < 1e-16: transients are gone
    periods = max(3, math.ceil(0.005 * f))
    t_fit = periods / f
    n = int(round((settle + t_fit) * fs)) + 1
    t = np.arange(n) / fs
    w = 2.0 * math.pi * f
    y = g.respond(t, np.sin(w * t), initial="rest") / g.gain
    sel = t >= t[-1] - t_fit
    basis = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel])])
    (a, b), *_ = np.linalg.lstsq(basis, y[sel], rcond=None)
    amplitude = math.hypot(a, b)
    phase = math.atan2(-b, a)  # y = M sin(w t - phi)
    m_expected = 1.0 / math.sqrt((1.0 - r * r) ** 2 + (2.0 * zeta * r) ** 2)
    phi_expected = math.atan2(2.0 * zeta * r, 1.0 - r * r)
    hold = np.sinc(w / fs / (2.0 * math.pi)) ** 2  # np.sinc(x) = sin(pi x)/(pi x)
    assert amplitude == pytest.approx(m_expected * hold, rel=1e-8)
    assert amplitude == pytest.approx(m_expected, rel=1e-5)
    assert phase == pytest.approx(phi_expected, abs=1e-9)
    assert g.sine_amplitude_ratio(f) == pytest.approx(m_expected, rel=1e-14)
    assert g.sine_phase(f) == pytest.approx(phi_expected, rel=1e-14)


def test_analytic_helpers_special_points():
    assert sine_amplitude_ratio(0.0, 1000.0, 0.64) == 1.0
    assert sine_amplitude_ratio(1000.0, 1000.0, 0.64) == pytest.approx(1.0 / 1.28)
    assert sine_phase(1000.0, 1000.0, 0.64) == pytest.approx(math.pi / 2)
    assert sine_phase(0.0, 1000.0, 0.64) == 0.0
    t = np.array([-1.0, 0.0, 1.0])
    s = step_response(t, 1000.0, 0.64)
    assert s[0] == 0.0 and s[1] == 0.0 and s[2] == pytest.approx(1.0, abs=1e-15)
    # over-damped form neither overflows nor cancels at large t and zeta
    s = step_response(np.array([2.0]), 1e5, 10.0)
    assert np.isfinite(s).all() and s[0] == pytest.approx(1.0)
    # continuity across critical damping
    tt = np.linspace(0.0, 0.005, 51)
    for z in (1.0 - 1e-9, 1.0 + 1e-9):
        assert np.allclose(step_response(tt, 1000.0, z), step_response(tt, 1000.0, 1.0), rtol=0, atol=1e-8)


def test_discretisation_dc_gain_is_one():
    for fs in (1e3, 1e4, 1e6):
        d = discretise(1000.0, 0.64, 1.0 / fs)
        assert d.b.sum() / d.a.sum() == pytest.approx(1.0, abs=1e-11)
        assert d.a[2] == pytest.approx(np.linalg.det(d.phi), rel=1e-12)


def test_static_and_ideal_modes_equal_dc_gain():
    p = GalvanometerParams(current_sensitivity=4.0, coil_resistance=40.0, damping_resistance=160.0)
    g = Galvanometer(p)
    assert g.gain == pytest.approx(4.0 / 200.0)
    t = np.arange(1000) * 1e-4
    u = 0.01 * np.sin(2 * math.pi * 5 * t) + 0.002
    assert np.array_equal(g.respond(t, u, fidelity="static"), g.gain * u)
    assert np.array_equal(g.respond(t, u, fidelity="ideal"), g.gain * u)
    assert np.array_equal(Galvanometer(p, fidelity="static").respond(t, u), g.gain * u)
    ideal = IdealGalvanometer.like(g)
    assert np.array_equal(ideal.respond(t, u), g.gain * u)
    assert ideal.sine_amplitude_ratio(123.0) == 1.0 and ideal.sine_phase(123.0) == 0.0
    # the full response to a step settles to the DC gain
    y = g.respond(t, np.ones(t.shape), initial="rest")
    assert y[-1] == pytest.approx(g.gain, rel=1e-12)


def test_fluid_damping_independent_of_resistance():
    a = Galvanometer(damping_resistance=0.0)
    b = Galvanometer(damping_resistance=1000.0)
    t = np.arange(300) * 1e-5
    ya = a.respond(t, np.ones(t.shape), initial="rest") / a.gain
    yb = b.respond(t, np.ones(t.shape), initial="rest") / b.gain
    assert np.allclose(ya, yb, rtol=0, atol=1e-14)
    assert b.gain < a.gain


def test_bad_inputs_name_the_field():
    g = Galvanometer()
    t = np.arange(10) * 1e-4
    cases = [
        (lambda: g.respond(t, np.ones(9)), "u"),
        (lambda: g.respond(t, np.full(10, np.nan)), "u"),
        (lambda: g.respond(np.r_[t[:5], t[5:] + 1e-5], np.ones(10)), "t"),
        (lambda: g.respond(t[::-1], np.ones(10)), "t"),
        (lambda: g.respond(t, np.ones(10), fidelity="fast"), "fidelity"),
        (lambda: g.respond(t, np.ones(10), initial="moving"), "initial"),
        (lambda: Galvanometer(damping=0.5), "damping"),
        (lambda: IdealGalvanometer(-1.0), "gain"),
        (lambda: step_response(t, 0.0, 0.5), "natural_frequency"),
    ]
    for call, field in cases:
        with pytest.raises(InputError) as info:
            call()
        assert info.value.field == field
