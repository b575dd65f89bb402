"""The seam of the rig: the loading chain's LoadHistory and the measurement chain that reads it
(virtual_lab.rig.history, .loading, .measurement), and the rig's own readings.

Realistic-rig cycles run rigs/tti-1966.toml at a lowered internal rate (rig_testing.py)."""

import dataclasses

import numpy as np
import pytest
from rig_testing import DEVIATOR, IDEAL, PSI, SIGMA3, make_rig, specimen

from virtual_lab.errors import InputError
from virtual_lab.hardware.timer import CamTimer
from virtual_lab.rig.history import STREAMS, LoadHistory, stream
from virtual_lab.rig.loading import PULSE_START
from virtual_lab.rig.measurement import MeasurementChain, shunt_window
from virtual_lab.rig.rig import Rig
from virtual_lab.rig.rigfile import load_rig
from virtual_lab.specimen.deformation_hypothesis import DeformationHypothesis


def _same(a, b):
    """Two cycle results equal bit for bit (records compare arrays bit for bit)."""
    assert a.cycle == b.cycle and a.reading == b.reading and a.truth == b.truth
    assert [(e.kind, e.time, e.values) for e in a.events] == [(e.kind, e.time, e.values) for e in b.events]
    assert a.strain == b.strain and a.peak_deviator == b.peak_deviator


# ----------------------------------------------------------------------------- the chain composes
@pytest.mark.parametrize("which", ["fast", "ideal"])
def test_measurement_of_a_captured_history_is_record_cycle_bit_for_bit(which, fast_spec, ideal_spec):
    """Rig.record_cycle is the loading chain then the measurement chain: a history captured with
    Rig.load_cycle and measured afterwards (with the rig's seed) gives the cycle, truth and reading
    of a fresh rig's record_cycle, bit for bit, also after unrecorded and jumped cycles."""
    spec = fast_spec if which == "fast" else ideal_spec
    a, b = make_rig(spec, seed=5), make_rig(spec, seed=5)
    for rig in (a, b):
        rig.advance(DEVIATOR, 2)
        rig.jump(3)
    history = a.load_cycle(DEVIATOR)
    measured = a.measurement.measure(history, a.seed)
    recorded = b.record_cycle(DEVIATOR)
    assert history.repetition == recorded.repetition == 6
    assert measured.cycle == recorded.cycle and measured.truth == recorded.truth
    assert measured.reading == recorded.reading
    assert history.peak_deviator == recorded.peak_deviator and history.strain_after == recorded.strain
    # a chain built from the spec alone measures the same history the same way
    again = MeasurementChain.from_spec(spec).measure(history, a.seed)
    assert again.cycle == measured.cycle and again.reading == measured.reading


def test_ideal_measurement_chain_returns_the_truth(ideal_spec):
    """Any history (here a made-up haversine, not the loading chain's) through the ideal chain:
    every internal sample is read, the truth is the history at every sample bit for bit, and the
    calibration sheet turns the traces back into the ram force and the head movement.  Why 1e-12
    of full scale: every ideal stage is exactly linear (bridge, balance at the nominal excitation
    with an exact null, galvanometer gain, unbounded paper, exact reader); what is left is the
    rounding of a few products, ~1e-16 of full scale.  The shunt window carries the step."""
    rate, period = 2000.0, 2.0
    t = np.arange(int(period * rate)) / rate
    pulse = np.where((t >= 0.1) & (t <= 0.3), np.sin(np.pi * (t - 0.1) / 0.2) ** 2, 0.0)
    F, head = 5000.0 * pulse, 2e-4 * pulse
    zeros = np.zeros_like(t)
    h = LoadHistory(9, rate, t, F, zeros, zeros, F, zeros, head, head / 0.3048, -0.3 * head / 0.3048,
                    30 * PSI + F / 0.0182, np.full(t.size, 30 * PSI), 0.1, 0.3, period, 5000.0 / 0.0182,
                    (0.0, 0.0), 0.0182)
    chain = MeasurementChain.from_spec(ideal_spec)
    out = chain.measure(h, seed=1)
    assert np.array_equal(out.cycle.time, t)
    for name, expected in (("force", F), ("head_movement", head), ("eps1", h.eps1), ("sigma1", h.sigma1)):
        assert getattr(out.truth, name).tobytes() == np.asarray(expected, float).tobytes(), name
    w0, w1 = shunt_window(h.pulse_off, period)
    rest = (t < w0) | (t >= w1)
    for name, quantity in (("load", F), ("deflection", head)):
        cal = chain.channels[name].calibration
        back = cal.to_quantity(out.cycle.traces[name])
        np.testing.assert_allclose(back[rest], quantity[rest], rtol=0, atol=1e-12 * quantity.max())
        np.testing.assert_allclose(back[~rest] - quantity[~rest], cal.shunt_value, rtol=1e-9)
    assert out.reading.burette_water == 0.0 and out.reading.dial_height == chain.height0
    assert out.cycle.flags == [] and out.events == ()


def test_a_failed_history_is_not_measured(ideal_spec):
    failed = LoadHistory.failure(3, 2000.0, 1e5, [], (0.0, 0.0), 0.0182)
    assert failed.failed and failed.t.size == 0
    with pytest.raises(InputError) as info:
        MeasurementChain.from_spec(ideal_spec).measure(failed, 0)
    assert info.value.field == "history"


def test_load_history_is_checked_and_read_only(ideal_cycle, ideal_spec):
    rig = make_rig(ideal_spec, seed=7)
    h = rig.load_cycle(DEVIATOR)
    with pytest.raises(ValueError):
        h.eps1[0] = 1.0  # the arrays are read-only
    with pytest.raises(InputError) as info:
        h.with_arrays(eps1=h.eps1[:-1])
    assert info.value.field == "history.eps1"
    with pytest.raises(InputError) as info:
        h.with_arrays(head_movement=np.where(h.t > 1.0, np.nan, h.head_movement))
    assert info.value.field == "history.head_movement"
    half = h.decimated(2)
    assert half.rate == h.rate / 2 and np.array_equal(half.t, h.t[::2]) and np.array_equal(half.eps1, h.eps1[::2])
    assert h.decimated(1) is h


# ----------------------------------------------------------------------------- the loading chain
def test_timer_draws_the_switch_jitter_of_each_recorded_pulse(fast_spec, ideal_spec):
    """The cam closes at PULSE_START plus one uniform draw in ±switch_jitter from the cycle's
    "timer" stream, drawn by the timer (CamTimer.pulse); the ideal timer has none."""
    rig = make_rig(fast_spec, seed=11)
    jitter = fast_spec.params["timer"].switch_jitter
    assert jitter > 0
    h = rig.load_cycle(DEVIATOR)
    on, off = CamTimer(fast_spec.params["timer"]).pulse(PULSE_START, rig.on_time, stream(11, 1, "timer"))
    assert (h.pulse_on, h.pulse_off) == (on, off)
    assert on != PULSE_START and abs(on - PULSE_START) <= jitter
    h_ideal = make_rig(fast_spec.with_fidelity(timer="ideal"), seed=11).load_cycle(DEVIATOR)
    assert h_ideal.pulse_on == PULSE_START


def test_specimen_is_reached_through_its_interface_only(ideal_spec):
    """The rig asks the specimen whether it can unload (SpecimenModel.can_unload), not what it is
    called; and solves every model through solve_stress_path (the deformation hypothesis too)."""

    class FirstLoadingOnly(DeformationHypothesis):
        formulation = "consistent"  # a name the rig must not trust
        can_unload = False

    with pytest.raises(InputError) as info:
        Rig(ideal_spec, FirstLoadingOnly(0.2, 50e6, 100.0), SIGMA3)
    assert info.value.field == "formulation" and "unloads" in str(info.value)
    hyp = DeformationHypothesis(0.2, 50e6, 100.0)
    calls = []
    real = hyp.solve_stress_path
    hyp.solve_stress_path = lambda s1, s3: calls.append(len(s1)) or real(s1, s3)
    res = Rig(ideal_spec, hyp, SIGMA3).record_cycle(DEVIATOR)
    assert not res.failed and len(calls) == 2  # the loading and the unloading branch


# ----------------------------------------------------------------------------- the rig's readings
def test_take_reading_is_the_burette_and_dial_from_the_readings_stream(fast_spec):
    """Rig.take_reading: the burette (water from the volume change, no air) and the dial (height
    from ε1) at the current repetition, the reader's errors from the stream "readings" (7)."""
    assert STREAMS["readings"] == 7
    rig = make_rig(fast_spec, seed=3)
    rig.advance(DEVIATOR, 4)
    reading = rig.take_reading("after the warm-up")
    rng = np.random.default_rng([3, 4, 7])
    e1, e3 = rig.strain()
    water = float(rig.burette.reading(rig.volume0 * (e1 + 2 * e3), rng=rng))
    air = float(rig.burette.reading(0.0, rng=rng, phase="air"))
    assert (reading.repetition, reading.burette_water, reading.burette_air, reading.dial_height, reading.label) == (
        4, water, air, rig.height0 * (1 - e1), "after the warm-up")
    assert fast_spec.params["burette"].reader_error > 0  # the stream matters on this rig
    assert rig.take_reading() == dataclasses.replace(reading, label="")  # the same draws again


def test_from_file_is_the_rig_of_the_loaded_file():
    a = Rig.from_file(IDEAL, specimen(), SIGMA3, seed=4)
    b = Rig(load_rig(IDEAL), specimen(), SIGMA3, seed=4)
    assert a.spec == b.spec and a.seed == 4 and a.sigma3 == SIGMA3
    _same(a.record_cycle(DEVIATOR), b.record_cycle(DEVIATOR))
    with pytest.raises(InputError) as info:
        Rig.from_file(IDEAL.with_name("no-such-rig.toml"), specimen())
    assert info.value.field == "--rig"


def test_components_are_the_versions_the_spec_names(fast_spec):
    """The rig builds every component from the registry at the spec's [fidelity]."""
    from virtual_lab.hardware.load_cell import LinearLoadCell
    from virtual_lab.hardware.reader import IdealReader

    rig = make_rig(fast_spec.with_fidelity(load_cell="linear", reader="ideal"))
    assert type(rig.load_cell) is LinearLoadCell and type(rig.measurement.reader) is IdealReader
    assert rig.measurement.galvanometers["load"].fidelity == "full"
    assert rig.loading.hydraulics.solver == fast_spec.params["rig"].hydraulic_solver


def test_every_version_of_every_component_records_a_cycle(fast_spec):
    """One component at a time at each of its versions on the realistic rig: the rig builds it from
    the registry and records a cycle with it (no type checks: every version has the interface)."""
    from virtual_lab.hardware.registry import COMPONENTS

    for component, versions in COMPONENTS.items():
        for version in versions:
            res = make_rig(fast_spec.with_fidelity(**{component: version}), seed=2).record_cycle(DEVIATOR)
            assert not res.failed and res.cycle.time.size > 10, (component, version)
            assert np.isfinite(res.cycle.traces["deflection"]).all()
