"""Station hydraulics (virtual_lab.hardware.hydraulics).

The linear-limit test compares the ODE model with the closed form p(t) = p_s (1 − exp(−t/τ)),
τ = R_hyd (V/K_eff + A²/k), derived in the module docstring (continuity of a compressible
chamber feeding a ram on a linear spring through a linear resistance; Merritt 1967, §2.6, §3.2).
"""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.hydraulics import (
    HydraulicParams,
    IdealRamHydraulics,
    LoadPath,
    RamHydraulics,
    effective_bulk_modulus,
    hydraulic_resistance,
    laminar_resistance,
    linear_step_response,
    orifice_flow,
    ram_area,
    rise_time_constant,
    simulate,
    total_capacitance,
)
from virtual_lab.hardware.timer import CamTimer, IdealSolenoidValve, SolenoidValve

K_SPECIMEN = 8.4e6  # [N/m] 6 x 12-in granular specimen at ~20 ksi resilient modulus
K_DUMMY = 1.0e9  # [N/m] steel-pipe dummy cell


def test_orifice_law_square_root_outside_band_linear_inside_continuous_odd():
    cd, rho, dpt, a = 0.61, 870.0, 1e4, 1e-6
    q = lambda dp: float(orifice_flow(dp, a, cd, rho, dpt))
    assert q(4e6) == pytest.approx(cd * a * math.sqrt(2 * 4e6 / rho), rel=1e-14)
    assert q(4e6) / q(1e6) == pytest.approx(2.0, rel=1e-14)
    assert q(-2e5) == -q(2e5)
    assert q(dpt * (1 - 1e-12)) == pytest.approx(q(dpt), rel=1e-10)  # continuous at the band edge
    assert q(0.25 * dpt) == pytest.approx(0.5 * q(0.5 * dpt), rel=1e-14)  # linear inside
    assert q(0.5 * dpt) == pytest.approx(0.5 * dpt / laminar_resistance(a, cd, rho, dpt), rel=1e-14)


def test_effective_bulk_modulus_with_entrained_air():
    pure = HydraulicParams(air_fraction=0.0)
    assert float(effective_bulk_modulus(1e6, pure)) == pytest.approx(pure.oil_bulk_modulus, rel=1e-14)
    p = HydraulicParams(air_fraction=0.01)
    k = effective_bulk_modulus(np.array([0.0, 1e5, 1e6, 1e7]), p)
    assert np.all(np.diff(k) > 0) and np.all(k < p.oil_bulk_modulus)
    # by hand at atmospheric pressure (p = 0 gauge): 1/K = 0.99/K_oil + 0.01/p_atm
    assert k[0] == pytest.approx(1.0 / (0.99 / p.oil_bulk_modulus + 0.01 / p.atmospheric_pressure), rel=1e-12)


def test_time_constant_is_resistance_times_oil_plus_load_capacitance():
    p = HydraulicParams(air_fraction=0.0)
    c = p.chamber_volume / p.oil_bulk_modulus + p.ram_area**2 / K_SPECIMEN
    assert total_capacitance(p, K_SPECIMEN) == pytest.approx(c, rel=1e-14)
    assert rise_time_constant(p, K_SPECIMEN) == pytest.approx(hydraulic_resistance(p) * c, rel=1e-14)
    assert rise_time_constant(p, 0.5 * K_SPECIMEN) > rise_time_constant(p, K_SPECIMEN)
    assert ram_area(2 * 0.0254) == pytest.approx(p.ram_area)


@pytest.mark.parametrize("mode", ["linear orifice", "turbulent orifice inside its laminar band"])
def test_rise_in_the_linear_limit_is_one_minus_exp(mode):
    # Linear limit: no air (K_eff = K_oil), linear load, chamber volume held at V_0, instant valve.
    # "turbulent" with a laminar band wider than the supply pressure is the same linear law.
    rtol = 1e-8
    if mode == "linear orifice":
        p, orifice = HydraulicParams(air_fraction=0.0), "linear"
    else:
        p, orifice = HydraulicParams(air_fraction=0.0, transition_pressure=1e7), "turbulent"
    tau = rise_time_constant(p, K_SPECIMEN)
    t = np.linspace(0.0, 8 * tau, 161)
    r = simulate(t, 1.0, K_SPECIMEN, p, orifice=orifice, stroke_volume=False, rtol=rtol, atol=1e-15)
    # Tolerance: Radau keeps each step's local error below ~rtol |y|; for this stable linear ODE the
    # error does not grow from step to step, so the global error stays of order rtol (observed
    # ~0.1 rtol). 10 rtol leaves room for the dense-output interpolation at the output times.
    f_final = p.regulator_pressure * p.ram_area
    np.testing.assert_allclose(r.ram_force / f_final, -np.expm1(-t / tau), rtol=0, atol=10 * rtol)
    np.testing.assert_allclose(r.pressure, linear_step_response(t, p, K_SPECIMEN), rtol=0,
                               atol=10 * rtol * p.regulator_pressure)
    # flow into the chamber = C_total dp/dt = (p_s/R) exp(-t/tau)
    q0 = p.regulator_pressure / hydraulic_resistance(p)
    np.testing.assert_allclose(r.flow / q0, np.exp(-t / tau), rtol=0, atol=1e-6)


def test_exhaust_in_the_linear_limit_decays_as_exp():
    p = HydraulicParams(air_fraction=0.0)
    tau = rise_time_constant(p, K_SPECIMEN)
    x_full = p.regulator_pressure * p.ram_area / K_SPECIMEN
    t = np.linspace(0.0, 8 * tau, 81)
    r = simulate(t, 0.0, K_SPECIMEN, p, orifice="linear", x0=x_full, stroke_volume=False, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(r.pressure / p.regulator_pressure, np.exp(-t / tau), rtol=0, atol=1e-7)
    assert np.all(r.exhaust_flow >= 0) and np.all(r.supply_flow <= 1e-12)


def test_nonlinear_rise_is_slower_for_a_softer_load():
    p = HydraulicParams()
    t = np.linspace(0.0, 0.6, 601)
    f_full = p.regulator_pressure * p.ram_area
    t90 = {}
    for k in (0.25 * K_SPECIMEN, K_SPECIMEN, K_DUMMY):
        r = simulate(t, 1.0, k, p)
        assert r.ram_force[-1] == pytest.approx(f_full, rel=1e-4)
        assert np.all(np.diff(r.ram_force) >= -1e-6 * f_full)
        t90[k] = t[np.argmax(r.ram_force >= 0.9 * f_full)]
    assert t90[0.25 * K_SPECIMEN] > t90[K_SPECIMEN] > t90[K_DUMMY]
    # ... and more oil goes in: the displaced volume A x = A F/k
    assert simulate(t, 1.0, 0.25 * K_SPECIMEN, p).displacement[-1] == pytest.approx(4 * f_full / K_SPECIMEN, rel=1e-4)


def test_timed_pulse_through_the_valve_returns_to_zero_between_pulses():
    p = HydraulicParams()
    s = SolenoidValve().schedule(*CamTimer().edges(4.0), 4.0)
    t = np.linspace(0.0, 4.0, 801)
    r = simulate(t, s, K_SPECIMEN, p)
    f_full = p.regulator_pressure * p.ram_area
    assert r.ram_force[t <= 0.010].max() == 0.0  # the valve dead time: nothing before 10 ms
    assert 0.95 * f_full < r.ram_force[(t > 0.1) & (t < 0.3)].max() <= f_full * (1 + 1e-9)
    assert abs(r.ram_force[np.searchsorted(t, 1.99)]) < 1e-6 * f_full
    np.testing.assert_allclose(r.ram_force[t < 2.0], r.ram_force[t >= 2.0][: np.sum(t < 2.0)],
                               rtol=0, atol=1e-5 * f_full)  # cycle 2 repeats cycle 1
    assert r.events == ()


def test_nonlinear_callable_load_and_ideal_version():
    def seating(x):  # stiffening load path [N]
        return K_SPECIMEN * x + 2e10 * x * abs(x)

    p = HydraulicParams()
    s = IdealSolenoidValve().schedule(*CamTimer().edges(0.5), 0.5)
    t = np.linspace(0.0, 0.5, 101)
    r = simulate(t, s, seating, p)
    f_full = p.regulator_pressure * p.ram_area
    assert r.ram_force.max() == pytest.approx(f_full, rel=1e-3)
    ideal = IdealRamHydraulics(p).simulate(t, s, seating)
    np.testing.assert_allclose(ideal.ram_force, s(t) * f_full, rtol=0, atol=1e-9)
    on = s(t) == 1.0
    np.testing.assert_allclose([seating(x) for x in ideal.displacement[on]], f_full, rtol=1e-9)


def test_same_inputs_give_bit_identical_outputs():
    s = SolenoidValve().schedule(*CamTimer().edges(2.0), 2.0)
    t = np.linspace(0.0, 2.0, 201)
    a, b = simulate(t, s, K_SPECIMEN), simulate(t, s, K_SPECIMEN)
    np.testing.assert_array_equal(a.ram_force, b.ram_force)
    np.testing.assert_array_equal(a.flow, b.flow)


def test_bad_input_raises_naming_the_field():
    t = np.linspace(0.0, 0.1, 11)
    cases = [
        (lambda: HydraulicParams(air_fraction=0.6), "air_fraction"),
        (lambda: HydraulicParams(ram_area=-1.0), "ram_area"),
        (lambda: HydraulicParams(regulator_pressure=float("nan")), "regulator_pressure"),
        (lambda: simulate(t, 1.5, K_SPECIMEN), "command"),
        (lambda: simulate(t, np.ones(5), K_SPECIMEN), "command"),
        (lambda: simulate(t, 1.0, -K_SPECIMEN), "load_stiffness"),
        (lambda: simulate(t[::-1], 1.0, K_SPECIMEN), "t"),
        (lambda: simulate(t, 1.0, K_SPECIMEN, orifice="laminar"), "orifice"),
        (lambda: simulate(t, 1.0, K_SPECIMEN, method="RK45"), "method"),
        (lambda: RamHydraulics(fidelity="exact"), "fidelity"),
        (lambda: total_capacitance(HydraulicParams(), 0.0), "stiffness"),
    ]
    for make, name in cases:
        with pytest.raises(InputError) as info:
            make()
        assert info.value.field == name, name
        assert name in str(info.value)


# ----------------------------------------------------------------------------- the rig's entry: drive()
def _stiffening_path():
    """A load path as the rig builds it: a spline of a stiffening specimen branch [m, N]."""
    x = np.linspace(0.0, 6e-4, 25)
    return LoadPath(x, K_SPECIMEN * x + 2e10 * x**2)


def test_drive_trapezoid_and_radau_solve_the_same_ram():
    """The two solvers of one class integrate the same right-hand side (ram_velocity): the compiled
    trapezoid at 10 kHz agrees with Radau at rtol 1e-9 to 1e-4 of the peak force (second order in
    dt = 0.1 ms against the ~2 ms chamber time constant; the module docstring measures 1.6e-5)."""
    t = np.arange(5000) / 10_000.0
    s = SolenoidValve().schedule([0.1], [0.3], 0.5)
    path = _stiffening_path()
    ram = RamHydraulics(HydraulicParams())
    a = ram.with_solver("trapezoid").drive(t, s, path)
    b = ram.with_solver("radau", 1e-9).drive(t, s, path)
    peak = b.ram_force.max()
    assert peak > 0.9 * HydraulicParams().regulator_pressure * HydraulicParams().ram_area
    assert np.abs(a.ram_force - b.ram_force).max() <= 1e-4 * peak
    np.testing.assert_array_equal(a.ram_force, path(a.displacement))  # the force is the path's at the ram's place
    assert a.events == () and b.events == ()
    # and the Radau drive is simulate() on the same load path
    r = ram.simulate(t, s, path, rtol=1e-9)
    np.testing.assert_array_equal(b.ram_force, r.ram_force)
    # another regulator setting is another ram force, the parameters unchanged
    half = ram.with_solver("trapezoid").drive(t, s, path, regulator_pressure=0.5 * ram.params.regulator_pressure)
    assert half.ram_force.max() == pytest.approx(0.5 * a.ram_force.max(), rel=0.02)


def test_drive_of_the_ideal_servo_follows_the_command():
    t = np.linspace(0.0, 0.5, 101)
    demand = 0.5 * (1 - np.cos(2 * np.pi * t / 0.5))
    p = HydraulicParams()
    servo = IdealRamHydraulics(p)
    assert servo.with_solver("trapezoid") is servo  # no solver to choose
    d = servo.drive(t, demand, None)
    np.testing.assert_array_equal(d.ram_force, demand * p.regulator_pressure * p.ram_area)
    assert not d.displacement.any()


def test_load_path_and_solver_inputs_are_checked():
    with pytest.raises(InputError) as info:
        LoadPath([0.0, 0.0], [0.0, 1.0])
    assert info.value.field == "load_path"
    with pytest.raises(InputError) as info:
        RamHydraulics(solver="euler")
    assert info.value.field == "solver"
    with pytest.raises(InputError) as info:
        RamHydraulics(orifice="linear", solver="trapezoid")
    assert info.value.field == "solver"
    t = np.linspace(0.0, 0.1, 11)
    with pytest.raises(InputError) as info:
        RamHydraulics().drive(t, 1.0, 8.4e6)  # the full model needs a LoadPath
    assert info.value.field == "load_path"
    path = _stiffening_path()
    np.testing.assert_allclose(path.tangent(np.array([-1e-3, 1e-2])), [path.k_0, path.k_end])
