"""One recorded cycle of the virtual rig (virtual_lab.rig.rig.Rig.record_cycle).

Realistic-rig cycles run rigs/tti-1966.toml at a lowered internal rate (rig_testing.py);
ideal-rig cycles run rigs/ideal.toml as shipped.
"""

import numpy as np
import pytest
from rig_testing import DEVIATOR, IN, fast_tti_text, make_rig

from virtual_lab.rig.rig import PULSE_START, shunt_window

# the default cycle: 0.2 s pulse from PULSE_START in a 2-s window
SHUNT_WINDOW = shunt_window(PULSE_START + 0.2, 2.0)

TRUTH_FIELDS = ("force", "sigma1", "sigma3", "eps1", "eps3", "head_movement")


def _bits(result):
    """Every array and number of a cycle result, as bytes / plain values."""
    c, tr, rd = result.cycle, result.truth, result.reading
    out = {"time": c.time.tobytes(), "timing_lines": c.timing_lines.tobytes(), "flags": tuple(c.flags),
           "reading": (rd.burette_water, rd.burette_air, rd.dial_height),
           "events": [(e.kind, e.time, e.step, sorted(e.values.items())) for e in result.events],
           "strain": result.strain, "peak": result.peak_deviator}
    out.update({f"trace.{k}": v.tobytes() for k, v in c.traces.items()})
    out.update({f"truth.{k}": getattr(tr, k).tobytes() for k in TRUTH_FIELDS})
    return out


def _in_shunt_window(t):
    return (t >= SHUNT_WINDOW[0]) & (t < SHUNT_WINDOW[1])


# ----------------------------------------------------------------------------- reproducibility
def test_same_seed_bit_identical(fast_spec, fast_cycle):
    """Two fresh rigs, same seed: traces, truth, readings and events identical bit for bit
    (docs/conventions.md "Randomness")."""
    _, first = fast_cycle
    second = make_rig(fast_spec, seed=7).record_cycle(DEVIATOR)
    assert not first.failed and not second.failed
    assert _bits(first) == _bits(second)


def test_different_seeds_differ_on_the_realistic_rig(fast_spec, fast_cycle):
    """Reader scatter, excitation drift and switch jitter are drawn from the seed."""
    _, first = fast_cycle
    other = make_rig(fast_spec, seed=8).record_cycle(DEVIATOR)
    for name in ("load", "deflection"):
        assert first.cycle.traces[name].tobytes() != other.cycle.traces[name].tobytes()


# ----------------------------------------------------------------------------- ideal rig
def test_ideal_calibration_inverts_the_traces_to_the_truth(ideal_cycle):
    """On rigs/ideal.toml the calibration sheet turns the traces back into the truth.

    Load trace -> ram force by Calibration.to_quantity equals the true force on the specimen
    (the ideal cell has no piston weight, uplift or friction: force on specimen = ram force);
    deflection trace -> head movement equals the true head movement (the ideal cell has no
    compliance).  Why to 1e-9: every ideal component is exactly linear (bridge ratio, balance
    unit at the nominal excitation with an exact null, galvanometer gain, unbounded paper), so
    the chain trace = zero + sensitivity * quantity is the calibration sheet's own formula, and
    the ideal reader reads every sample exactly (no resolution, no scatter): what is left is
    floating-point rounding of a few operations, ~1e-15 of full scale.  The shunt-calibration
    window is left out: there the trace carries the calibration step (checked below)."""
    rig, res = ideal_cycle
    assert not res.failed and res.cycle.flags == []
    t, truth = res.cycle.time, res.truth
    assert t.size == round(rig.period * rig.rig.internal_rate)  # every internal sample read
    rest = ~_in_shunt_window(t)
    force = rig.channels["load"].calibration.to_quantity(res.cycle.traces["load"])
    head = rig.channels["deflection"].calibration.to_quantity(res.cycle.traces["deflection"])
    f_scale = np.max(np.abs(truth.force))
    h_scale = np.max(np.abs(truth.head_movement))
    assert f_scale > 0 and h_scale > 0
    np.testing.assert_allclose(force[rest], truth.force[rest], rtol=1e-9, atol=1e-9 * f_scale)
    np.testing.assert_allclose(head[rest], truth.head_movement[rest], rtol=1e-9, atol=1e-9 * h_scale)
    # inside the window: exactly the sheet's shunt step on top of the truth
    win = _in_shunt_window(t)
    for name, quantity in (("load", truth.force), ("deflection", truth.head_movement)):
        cal = rig.channels[name].calibration
        step = res.cycle.traces[name][win] - cal.to_trace(quantity[win])
        np.testing.assert_allclose(step, cal.shunt_step, rtol=1e-9)


def test_ideal_load_pulse_lasts_0_2_s_at_half_height(ideal_cycle):
    """Timer dwell 0.1 of a 2.0-s cycle: the load is applied for 0.2 second (report 99-1,
    Ch IV "Repetitive Testing Procedures": "applied to the specimen for 0.2 second and
    released for 1.8 seconds").  Duration at half height, from the load trace before the
    shunt-calibration window, within 2 samples of the internal rate."""
    rig, res = ideal_cycle
    assert rig.on_time == pytest.approx(0.2, rel=1e-12)
    assert rig.period == pytest.approx(2.0, rel=1e-12)
    t = res.cycle.time
    force = rig.channels["load"].calibration.to_quantity(res.cycle.traces["load"])
    pulse = force[t < SHUNT_WINDOW[0]]
    above = np.flatnonzero(pulse >= 0.5 * pulse.max())
    assert np.all(np.diff(above) == 1)  # one pulse
    dt = 1.0 / rig.rig.internal_rate
    assert abs(above.size * dt - 0.2) <= 2 * dt


# ----------------------------------------------------------------------------- realistic rig
def _rise_time(t, force):
    """10-90 % rise time [s] of the first pulse, crossings interpolated linearly."""
    peak = force.max()

    def crossing(level):
        i = int(np.flatnonzero(force >= level)[0])
        return t[i - 1] + (level - force[i - 1]) / (force[i] - force[i - 1]) * (t[i] - t[i - 1])

    return crossing(0.9 * peak) - crossing(0.1 * peak)


def test_rise_is_slower_on_a_softer_specimen(fast_spec):
    """The hydraulics are coupled to the load path: a softer specimen (E = 5e6 psi against
    20e6 psi, both within the report's range, Ch IV "The Parametric Study") needs more oil in
    the ram for the same force, so the force rises more slowly through the same restrictor.
    The reader is made ideal here only to see every internal sample of the truth force."""
    spec = fast_spec.with_fidelity(reader="ideal")
    rises, heads = {}, {}
    for E in (5e6, 20e6):
        res = make_rig(spec, seed=3, E_psi=E).record_cycle(DEVIATOR)
        assert not res.failed
        t, truth = res.cycle.time, res.truth
        pulse = t < SHUNT_WINDOW[0]
        rises[E] = _rise_time(t[pulse], truth.force[pulse])
        heads[E] = truth.head_movement.max()
    assert heads[5e6] > heads[20e6]  # the softer specimen shortens more
    assert rises[5e6] > 1.02 * rises[20e6]
    assert 0.005 < rises[20e6] < 0.1  # a rise of some ms, well inside the 0.2-s pulse


def test_shunt_step_in_both_traces_during_rest(fast_cycle):
    """The shunt-calibration step appears in both traces during the rest period with the
    height of the calibration sheet (Calibration.shunt_step), to within the reading
    resolution (0.01 in).  The step is the mean reading in the window (after 30 ms for the
    galvanometers to settle) minus the mean rest reading around it; both means average ~8
    readings of 0.01-in resolution and 0.003-in scatter; the excitation regulation error
    (0.2 %) makes the step ~0.005 in off the nominal sheet value for the load channel."""
    rig, res = fast_cycle
    t = res.cycle.time
    resolution = rig.spec.params["reader"].resolution
    assert resolution == pytest.approx(0.01 * IN, rel=1e-12)
    w0, w1 = SHUNT_WINDOW
    inside = (t >= w0 + 0.03) & (t < w1)
    around = ((t >= w0 - 0.15) & (t < w0)) | ((t >= w1 + 0.05) & (t < w1 + 0.2))
    # during rest: the true force is at its rest level while the step is on
    assert np.ptp(res.truth.force[inside | around]) < 0.01 * res.truth.force.max()
    for name in ("load", "deflection"):
        trace = res.cycle.traces[name]
        step = trace[inside].mean() - trace[around].mean()
        assert step == pytest.approx(rig.channels[name].calibration.shunt_step, abs=resolution)


# ----------------------------------------------------------------------------- fixed bugs (regression tests)
def test_static_galvanometers_change_the_traces(fast_spec):
    spec = fast_spec.with_fidelity(reader="ideal")
    full = make_rig(spec, seed=3).record_cycle(DEVIATOR)
    static = make_rig(spec.with_fidelity(galvanometer="static"), seed=3).record_cycle(DEVIATOR)
    assert full.cycle.traces["load"].tobytes() != static.cycle.traces["load"].tobytes()


def test_galvanometers_full_on_the_ideal_rig_change_the_traces(ideal_spec, ideal_cycle):
    """``[fidelity] galvanometer`` is honoured when the visicorder is ideal (it used to be
    overridden by the ideal paper): on rigs/ideal.toml with only the galvanometers at "full", the
    truth is the ideal rig's bit for bit, the paper still unbounded (no flag), and each trace is
    the full galvanometer's response to the voltage the ideal rig wrote at its static gain:
    trace = zero + G.respond(t, (ideal trace - zero) / K), to rounding (1e-9 of the excursion).
    The dynamics are no rounding effect: the traces differ from the ideal ones by more than 1 %
    of their excursion (the ideal rig's force rises in one sample; the 40-Hz galvanometer needs
    ~5 ms to reach half a step)."""
    from virtual_lab.hardware.galvanometer import Galvanometer

    rig0, ideal = ideal_cycle
    assert rig0.spec.fidelity["galvanometer"] == "ideal" == rig0.spec.fidelity["visicorder"]
    rig = make_rig(ideal_spec.with_fidelity(galvanometer="full"), seed=7)
    assert rig.measurement.paper.fidelity == "ideal"  # the paper unbounded, the galvanometers full
    dyn = rig.record_cycle(DEVIATOR)
    for k in TRUTH_FIELDS:
        assert getattr(dyn.truth, k).tobytes() == getattr(ideal.truth, k).tobytes()
    assert dyn.cycle.flags == []
    t = dyn.cycle.time
    for name in ("load", "deflection"):
        a, b = dyn.cycle.traces[name], ideal.cycle.traces[name]
        zero = rig.spec.params[f"trace.{name}"].zero_position
        galvo = Galvanometer(rig.spec.params[f"galvanometer.{name}"], fidelity="full")
        excursion = np.ptp(b)
        assert np.abs(a - b).max() > 1e-2 * excursion
        expected = zero + galvo.respond(t, (b - zero) / galvo.gain)
        np.testing.assert_allclose(a, expected, rtol=0, atol=1e-9 * excursion)


def test_excitation_drift_does_not_depend_on_the_internal_rate(fast_spec):
    """The balance units' excitation drift is drawn on a fixed time grid from each unit's own
    stream (``Rig.excitation``): the same seed and repetition give the same excitation at the
    times common to two internal rates (2 and 5 kHz: every 1 ms) — to rounding, 1e-15 relative,
    since it is one piecewise-linear function of time — the load unit's does not change when the
    deflection unit's drift is switched off (separate streams), and the two units drift
    differently. The drift of the rig file (sigma = 5e-4) is well above rounding."""
    from virtual_lab.rig.rigfile import parse_rig_text

    spec5 = parse_rig_text(fast_tti_text(5000), "tti-1966-5k.toml")
    rig2, rig5 = make_rig(fast_spec, seed=7), make_rig(spec5, seed=7)
    assert (rig2.rig.internal_rate, rig5.rig.internal_rate) == (2000, 5000)
    t2, t5 = np.arange(4000) / 2000.0, np.arange(10_000) / 5000.0
    v_nom = {c: rig2.balance[c].params.regulated_excitation for c in ("load", "deflection")}
    for c in ("load", "deflection"):
        for rep in (1, 2, 37):
            a, b = rig2.excitation(c, rep, t2), rig5.excitation(c, rep, t5)
            np.testing.assert_allclose(a[::2], b[::5], rtol=1e-15)
            assert np.abs(a / v_nom[c] - 1).max() > 1e-6  # a drift is there
    load, defl = rig2.excitation("load", 1, t2), rig2.excitation("deflection", 1, t2)
    assert np.abs(load / v_nom["load"] - defl / v_nom["deflection"]).max() > 1e-6
    text = fast_tti_text()
    head, tail = text.split("[balance.deflection]\n")
    tail = tail.replace('drift_rms = { value = 0.0005,', 'drift_rms = { value = 0.0,', 1)
    no_defl_drift = parse_rig_text(head + "[balance.deflection]\n" + tail, "no-deflection-drift.toml")
    assert no_defl_drift.params["balance.deflection"].drift_rms == 0.0 < no_defl_drift.params["balance.load"].drift_rms
    rig_nd = make_rig(no_defl_drift, seed=7)
    assert rig_nd.excitation("load", 1, t2).tobytes() == load.tobytes()
    assert np.all(rig_nd.excitation("deflection", 1, t2) == v_nom["deflection"])


def test_contact_load_shows_on_the_load_trace_at_rest(ideal_spec):
    """The bridges are balanced with the transducer unloaded (not on the cycle's first sample), so
    a seating/contact deviator held through the ram (AASHTO T 307: 10 % of the maximum axial
    stress) shows on the load trace at rest: on the ideal rig the calibrated load trace equals the
    true force at every sample outside the shunt window, rest included (to 1e-9 of the peak, the
    ideal chain's rounding; the test before the fix would read zero at rest, a relative error 1)."""
    rig = make_rig(ideal_spec, seed=7)
    contact = 0.1 * DEVIATOR
    assert rig.set_contact(contact)
    res = rig.record_cycle(DEVIATOR)
    t = res.cycle.time
    force = rig.channels["load"].calibration.to_quantity(res.cycle.traces["load"])
    rest = (t < PULSE_START) & ~_in_shunt_window(t)
    assert np.all(res.truth.force[rest] == pytest.approx(contact * rig.area0, rel=1e-9))
    np.testing.assert_allclose(force[~_in_shunt_window(t)], res.truth.force[~_in_shunt_window(t)], rtol=0,
                               atol=1e-9 * res.truth.force.max())
