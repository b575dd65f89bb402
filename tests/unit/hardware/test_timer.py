"""Cam timer and solenoid valve (virtual_lab.hardware.timer).

Report 99-1, Ch. IV: "The load was applied to the specimen for 0.2 second and released for
1.8 seconds"; the cam "can be adjusted so that the microswitch remains on from two to 98
percent of the total cycle time".
"""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.timer import (
    CamTimer,
    IdealCamTimer,
    IdealSolenoidValve,
    SolenoidValve,
    TimerParams,
    ValveParams,
    ValveSchedule,
    synchronous_speed,
    timer_params_for,
)


def test_default_cycle_is_the_reports_0p2_on_1p8_off():
    p = TimerParams()
    assert p.period == pytest.approx(2.0, rel=1e-15)
    assert p.on_time == pytest.approx(0.2, rel=1e-15)
    assert p.off_time == pytest.approx(1.8, rel=1e-15)
    assert p.dwell_fraction == 0.1


def test_period_from_motor_speed_and_gearing():
    # a 2-pole motor on 60 Hz turns at 3600 rev/min; a 7200:1 reduction gives a 120 s cycle
    w = synchronous_speed(60.0, 2)
    assert w == pytest.approx(2 * math.pi * 60.0)
    assert TimerParams(motor_speed=w, gear_ratio=7200.0).period == pytest.approx(120.0)
    assert TimerParams(gear_ratio=4.0).period == pytest.approx(4.0)
    p = timer_params_for(0.2, 1.8)
    assert p.gear_ratio == pytest.approx(2.0) and p.dwell_fraction == pytest.approx(0.1)


def test_switch_on_and_off_times_over_several_cycles():
    timer = CamTimer()
    t = np.array([0.0, 0.1, 0.199999, 0.2, 1.0, 1.999999, 2.0, 2.1, 2.2, 5.9, 6.0, 6.19])
    expected = [1, 1, 1, 0, 0, 0, 1, 1, 0, 0, 1, 1]
    np.testing.assert_array_equal(timer.command(t), expected)
    on, off = timer.edges(6.5)
    np.testing.assert_allclose(on, [0.0, 2.0, 4.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(off - on, 0.2, atol=1e-12)
    np.testing.assert_allclose(on[1:] - off[:-1], 1.8, atol=1e-12)
    # the fraction of a fine grid that is on equals the dwell
    tt = np.arange(0.0, 20.0, 1e-4)
    assert timer.switch(tt).mean() == pytest.approx(0.1, abs=1e-4)


def test_switch_is_off_before_start_and_follows_the_cam_phase():
    timer = CamTimer(TimerParams(cam_phase=0.5))
    np.testing.assert_array_equal(timer.switch([-0.5, 0.0, 0.99, 1.0, 1.19, 1.2]), [0, 0, 0, 1, 1, 0])


@pytest.mark.parametrize("dwell", [0.02, 0.5, 0.98])
def test_dwell_limits_accepted(dwell):
    p = TimerParams(dwell_fraction=dwell)
    assert p.on_time == pytest.approx(dwell * 2.0)


def test_timer_params_for_a_split_the_cam_cannot_do():
    with pytest.raises(InputError) as info:
        timer_params_for(0.01, 1.99)
    assert info.value.field == "dwell_fraction"
    with pytest.raises(InputError) as info:
        timer_params_for(-0.2, 1.8)
    assert info.value.field == "on_time"


def test_bad_timer_inputs_name_the_field():
    with pytest.raises(InputError) as info:
        CamTimer(fidelity="perfect")
    assert info.value.field == "fidelity"


def test_valve_dead_time_and_ramps():
    vp = ValveParams(dead_time=0.010, opening_time=0.020, closing_time=0.030)
    s = SolenoidValve(vp).schedule(*CamTimer().edges(2.5), 2.5)
    t = np.array([0.0, 0.0099, 0.010, 0.020, 0.030, 0.1, 0.21, 0.225, 0.240, 0.3, 2.0, 2.01, 2.02])
    np.testing.assert_allclose(s(t), [0, 0, 0, 0.5, 1, 1, 1, 0.5, 0, 0, 0, 0, 0.5], atol=1e-12)
    # nothing moves during the dead time after each edge
    assert np.all(s(np.linspace(2.0, 2.01, 11)) == 0.0)
    assert np.all(s(np.linspace(0.2, 0.21, 11)) == 1.0)


def test_valve_ramp_interrupted_by_the_next_edge_reverses():
    s = SolenoidValve(ValveParams(dead_time=0.0, opening_time=0.4, closing_time=0.4)).schedule([0.0], [0.2], 1.0)
    assert s(0.2) == pytest.approx(0.5)
    assert s(0.3) == pytest.approx(0.25)
    assert s(0.4) == pytest.approx(0.0)


def test_ideal_valve_is_instant_and_equals_the_switch():
    timer = CamTimer()
    s = IdealSolenoidValve().schedule(*timer.edges(6.5), 6.5)
    t = np.linspace(0.0, 6.5, 6501)
    np.testing.assert_array_equal(s(t), timer.command(t))
    # at a jump the schedule is right-continuous; its left limit is the old value
    assert s(0.2) == 0.0 and s.limit(np.array([0.2]), side="left")[0] == 1.0


def test_bad_valve_inputs_name_the_field():
    with pytest.raises(InputError) as info:
        ValveParams(dead_time=-0.001)
    assert info.value.field == "dead_time"
    with pytest.raises(InputError) as info:
        ValveSchedule(np.array([0.0, 1.0]), np.array([0.0, 1.5]))
    assert info.value.field == "values"
    with pytest.raises(InputError) as info:
        SolenoidValve().schedule([0.0, 1.0], [0.5], 2.0)
    assert info.value.field == "off_times"


def test_jitter_is_seeded_and_deterministic():
    timer = CamTimer(TimerParams(switch_jitter=2e-3))
    with pytest.raises(InputError) as info:
        timer.edges(10.0)
    assert info.value.field == "rng"
    a = timer.edges(10.0, rng=42)
    b = timer.edges(10.0, rng=np.random.default_rng(42))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = timer.edges(10.0, rng=43)
    assert not np.array_equal(a[0], c[0])
    # extending the run leaves the earlier cycles as they were
    longer = timer.edges(20.0, rng=42)
    np.testing.assert_array_equal(longer[0][: a[0].size], a[0])
    # jitter moves the edges, but never by more than the clip bound (1/4 of the shorter phase)
    nominal = IdealCamTimer(timer.params).edges(10.0)
    assert 0 < np.max(np.abs(a[1] - nominal[1])) <= 0.25 * 0.2 + 1e-15
    # the ideal timer ignores the jitter and needs no generator
    np.testing.assert_allclose(nominal[0], [0, 2, 4, 6, 8, 10], atol=1e-12)


def test_pulse_of_a_recorded_cycle_draws_its_own_jitter():
    """CamTimer.pulse: the cam closes at the window's start plus one uniform draw on
    [-jitter, jitter] from the generator given (the rig's "timer" stream), and opens on_time
    later; without jitter, or at the ideal version, exactly at the start."""
    params = TimerParams(switch_jitter=5e-4)
    on, off = CamTimer(params).pulse(0.1, 0.2, np.random.default_rng([7, 3, 0]))
    expected = 0.1 + np.random.default_rng([7, 3, 0]).uniform(-5e-4, 5e-4)
    assert (on, off) == (expected, expected + 0.2)
    assert IdealCamTimer(params).pulse(0.1, 0.2) == (0.1, 0.1 + 0.2)
    assert CamTimer().pulse(0.1, 0.2) == (0.1, 0.1 + 0.2)  # no jitter: no generator needed
    with pytest.raises(InputError) as info:
        CamTimer(params).pulse(0.1, 0.2)  # jitter on: a generator is needed
    assert info.value.field == "rng"
    with pytest.raises(InputError) as info:
        CamTimer().pulse(0.1, -0.2)
    assert info.value.field == "on_time"
