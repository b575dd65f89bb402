"""The compiled paths of a recorded cycle give the same doubles as the code they replace.

Each compiled kernel of the rig's hot loop (issue 11 item 3) repeats the operations of a numpy or
scipy routine in their order; these tests compare them bit for bit (``tobytes``) on random
inputs and on the cases where the order matters (pivoting in the spline's tridiagonal solve,
points on the knots, zeros, the edges of a valve schedule).  Equality is exact by construction,
so no tolerance: one differing bit fails.
"""

import numpy as np
import pytest
import scipy.signal
from scipy.interpolate import CubicSpline

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import Bridge, BridgeParams
from virtual_lab.hardware.burette import Burette, BuretteParams
from virtual_lab.hardware.deflection import DeflectionTransducer
from virtual_lab.hardware.hydraulics import HydraulicParams, _trapezoid, _trapezoid_on_schedule, _trapezoid_reference
from virtual_lab.hardware.hydraulics import RamHydraulics, ram_constants
from virtual_lab.hardware.load_path import LoadPath
from virtual_lab.hardware.load_cell import LoadCell
from virtual_lab.hardware.recurrence import lfilter
from virtual_lab.hardware.timer import ValveSchedule
from virtual_lab.hardware.validation import check_finite, memo_on_array


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_lfilter_is_scipys_loop():
    rng = np.random.default_rng(0)
    for trial in range(200):
        n = int(rng.integers(2, 4))
        b = rng.normal(size=int(rng.integers(1, n + 1)))
        a = np.r_[1.0, rng.normal(size=n - 1) * 0.3] * (1.7 if trial % 3 == 0 else 1.0)
        x = rng.normal(size=500) * 10 ** rng.uniform(-8, 3)
        zi = rng.normal(size=n - 1)
        y0, z0 = scipy.signal.lfilter(b, a, x, zi=zi)
        y1, z1 = lfilter(b, a, x, zi)
        assert same(y0, y1) and same(z0, z1)
    with pytest.raises(InputError):
        lfilter([1.0], [0.0, 1.0], np.ones(3), [0.0])


def _spline_points(rng, n):
    x = np.r_[0.0, np.cumsum(rng.uniform(0.01, 1, n - 1))] * 10 ** rng.uniform(-6, 0)
    F = np.r_[0.0, np.cumsum(rng.uniform(-0.3, 1, n - 1))] * 10 ** rng.uniform(0, 4)
    return x, F


def test_load_path_is_scipys_natural_spline():
    """Coefficients as CubicSpline's (dgtsv with and without row interchanges: random spacings
    need both), values and tangents as PPoly's, outside, inside and on the knots."""
    rng = np.random.default_rng(2)
    for _ in range(300):
        x, F = _spline_points(rng, int(rng.integers(2, 40)))
        path, ref = LoadPath(x, F), CubicSpline(x, F, bc_type="natural")
        assert same(path.coefficients, ref.c)
        xq = np.r_[rng.uniform(-0.1, 1.1, 200) * x[-1], x, 0.0]
        inside = np.clip(xq, 0.0, x[-1])
        assert same(path(inside), ref(inside))
        assert same(np.maximum(path.tangent(inside), 0.0), np.maximum(ref.derivative()(inside), 0.0))
        assert path.k_end == float(ref.derivative()(x[-1])) and path.k_0 == float(ref.derivative()(0.0))
        assert same(path.spline.c, ref.c)


def test_trapezoid_hoisted_is_the_reference():
    """The right-hand side inlined with the factors fixed over the run or a step hoisted (√Δp_t,
    K_eff(p_atm) A at rest, the shut path's signed zero, the spline piece kept from the last
    call): the same ram displacement, bit for bit, over a pulse with rests on either side, with
    isothermal and adiabatic air, no air, and the laminar-everywhere orifice flag."""
    rng = np.random.default_rng(4)
    t = np.arange(4000) / 2000.0
    s = np.clip((t - 0.11) / 0.01, 0.0, 1.0) * (t < 0.31) + np.clip(1 - (t - 0.31) / 0.015, 0.0, 1.0) * (t >= 0.31)
    cases = [({"polytropic_index": 1.0}, "turbulent"), ({"polytropic_index": 1.4}, "turbulent"),
             ({"air_fraction": 0.0}, "turbulent"), ({"transition_pressure": 1e6}, "linear")]
    for kw, orifice in cases:
        for n_points in (24, 2, 5):
            x, F = _spline_points(rng, n_points)
            x, F = x * 1e-4 / x[-1], np.abs(F) * 2000.0 / np.abs(F).max() + np.linspace(0, 1, n_points)
            path = LoadPath(x, np.maximum.accumulate(F - F[0]))
            prm = ram_constants(HydraulicParams(**kw), orifice=orifice)
            spl = np.array([path.x_end, path.F_end, path.k_end, path.k_0])
            args = (t, s, prm, path.knots, np.ascontiguousarray(path.coefficients), spl)
            assert same(_trapezoid(*args), _trapezoid_reference(*args))


def test_bridge_ratio_compiled_is_the_array_path():
    rng = np.random.default_rng(5)
    for params in (BridgeParams(), BridgeParams(arm_resistance=(350.0, 351.0, 349.5, 350.2), lead_resistance=0.5)):
        bridge = Bridge(params)
        eps = rng.normal(size=(300, 4)) * 1e-3
        eps[0] = 0.0
        for dT in (0.0, 3.0):
            assert same(bridge.ratio(eps, dT), bridge._ratio_y(bridge._y(eps, dT)))
        with pytest.raises(InputError):
            bridge.ratio(np.full((2, 4), 0.2))


@pytest.mark.parametrize("make, scale", [(LoadCell, 5000.0), (DeflectionTransducer, 5e-3)])
def test_transducer_ratio_in_one_pass(make, scale):
    tr = make()
    x = np.random.default_rng(6).normal(size=500) * scale
    x[:2] = 0.0
    assert same(tr.ratio(x), tr.bridge._ratio_y(tr.bridge._y(tr.arm_strains(x), 0.0)))
    with pytest.raises(InputError):
        tr.ratio(np.array([0.0, scale * 1e6]))


def test_valve_limit_compiled_is_the_array_path():
    sched = ValveSchedule(np.array([0.0, 0.11, 0.12, 0.31, 0.31, 0.325, 2.0]),
                          np.array([0.0, 0.0, 1.0, 1.0, 0.6, 0.0, 0.0]))
    t = np.r_[np.arange(4000) / 2000.0, sched.times, -1.0, 3.0]
    for side in ("right", "left"):
        fast = sched.limit(t, side)
        slow = sched.limit(t.reshape(1, -1), side)[0]  # 2-D: the array path
        assert same(fast, slow)


def test_burette_scalar_reading_is_the_array_reading():
    for params in (BuretteParams(), BuretteParams(reader_error=5e-8, resolution=1e-7)):
        burette = Burette(params)
        for phase in ("water", "air"):
            for v, dT in ((3.3e-6, 0.0), (-1.25e-6, 2.0), (0.0, -1.5)):
                one = burette.reading(v, dT, np.random.default_rng(1), phase=phase)
                arr = burette.reading(np.array([v]), np.array([dT]), np.random.default_rng(1), phase=phase)
                assert same(np.asarray(one).reshape(1), arr)


def test_check_finite_by_its_extremes():
    """Finite largest and smallest elements mean no NaN or inf (no sum that could overflow)."""
    assert same(check_finite("x", [1e308, 1e308, -1e308]), np.array([1e308, 1e308, -1e308]))
    for bad in ([1.0, np.nan], [np.inf, -np.inf], [np.inf], np.nan):
        with pytest.raises(InputError):
            check_finite("x", bad)
    with pytest.raises(InputError):
        check_finite("x", [1.0, 0.0], positive=True)
    assert check_finite("x", np.zeros(0), positive=True).size == 0


def test_memo_only_for_read_only_arrays():
    calls = []

    def compute(t):
        calls.append(1)
        return t.sum()

    frozen = np.arange(5.0)
    frozen.flags.writeable = False
    assert memo_on_array(frozen, "k", compute) == memo_on_array(frozen, "k", compute) == 10.0
    assert len(calls) == 1
    live = np.arange(5.0)
    memo_on_array(live, "k", compute)
    live[0] = 100.0
    assert memo_on_array(live, "k", compute) == 110.0 and len(calls) == 3
    view = np.arange(5.0)[1:]
    view.flags.writeable = False
    memo_on_array(view, "k", compute), memo_on_array(view, "k", compute)
    assert len(calls) == 5  # a read-only view of a writeable base is never remembered


def test_galvanometer_response_in_one_pass():
    """``Galvanometer.respond`` (full) against the array expressions it replaces: the offset c
    from max |u|, lfilter on u + c, then (y − c) × K — on pulses, noise, zeros of either sign,
    and each initial state."""
    from virtual_lab.hardware.galvanometer import Galvanometer, GalvanometerParams, discretise

    rng = np.random.default_rng(7)
    t = np.arange(4000) / 2000.0
    for params in (GalvanometerParams(), GalvanometerParams(natural_frequency=40.0, damping_ratio=0.3)):
        g = Galvanometer(params)
        disc = discretise(params.natural_frequency, params.damping_ratio, float(t[1] - t[0]))
        for trial in range(8):
            u = rng.normal(size=t.size) * 10 ** rng.uniform(-6, 0) + 0.01 * (t > 0.3) * (t < 0.5)
            if trial == 1:
                u[:] = 0.0
                u[::3] = -0.0
            for initial in ("steady", "rest", (2e-4, -1e-3)):
                if initial == "steady":
                    x0 = np.array([u[0], 0.0])
                elif initial == "rest":
                    x0 = np.zeros(2)
                else:
                    x0 = np.array([initial[0] / g.gain, initial[1] / (params.omega_n * g.gain)])
                scale = max(float(np.max(np.abs(u))), float(np.max(np.abs(x0))))
                c = 2.0 * scale if scale > 0.0 else 1.0
                zi = disc.initial_conditions(x0 + np.array([c, 0.0]), u[0] + c)
                y, _ = lfilter(disc.b, disc.a, u + c, zi)
                y -= c
                assert same(g.respond(t, u, initial=initial), g.gain * y)


def test_trapezoid_on_schedule_is_the_schedule_then_the_trapezoid():
    """The cycle's one call (_trapezoid_on_schedule: the valve schedule sampled by timer._limit,
    then the trapezoid) against ValveSchedule.__call__ then _trapezoid, bit for bit; and drive()
    takes it for a ValveSchedule, the two calls for an array of openings."""
    from virtual_lab.hardware.timer import SolenoidValve

    t = np.arange(4000) / 2000.0
    t.flags.writeable = False
    x = np.linspace(0.0, 6e-4, 25)
    path = LoadPath(x, 4e7 * x + 2e10 * x**2)
    prm = ram_constants(HydraulicParams())
    spl = np.array([path.x_end, path.F_end, path.k_end, path.k_0])
    for on, off in ((0.1, 0.3), (0.0, 1.0), (0.5, 0.5004)):
        s = SolenoidValve().schedule([on], [off], 2.0)
        a = _trapezoid_on_schedule(t, s.times, s.values, prm, path.knots, path.coefficients, spl)
        b = _trapezoid(t, np.ascontiguousarray(s(t)), prm, path.knots, path.coefficients, spl)
        assert same(a, b)
        ram = RamHydraulics(HydraulicParams()).with_solver("trapezoid")
        assert same(ram.drive(t, s, path).displacement, a)
        assert same(ram.drive(t, s(t), path).displacement, a)
