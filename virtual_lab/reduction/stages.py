"""The stages of one cycle's reduction (steps 1–12 of docs/reduction.md), in order.

Each stage is ``stage(cycle, setup)``: it reads what the earlier stages put on the
:class:`~.cycle_state.CycleState`, adds its own results, may add warnings
(``cycle.warn``), and raises :class:`~.cycle_state.CycleNotReduced` when the cycle cannot be
reduced.  :func:`.cycle.run_stages` runs them and catches that in one place.

Warnings (the cycle is reduced): ``ambiguous_pulse``, ``no_shunt_step``, ``shunt_mismatch``,
``bad_shunt``, ``no_resilient_strain``, ``low_resolution``.
"""

from __future__ import annotations

import math

import numpy as np

from virtual_lab.records import parse_flag

from . import calibration, signals, stresses
from .cycle_state import CycleNotReduced, CycleSetup, CycleState
from .quantities import Windows, branch_quantities, pulse_windows
from .resolution import channel_resolution, resolution_bound

MAX_PAPER = 1.0  # [m] no oscillograph paper is a metre wide: larger positions are in the wrong unit
MAX_DURATION = 600.0  # [s] a recorded cycle lasts seconds
MIN_SAMPLES = 8


def check_record_flags(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 1a: what the record already says — a channel flagged missing or off the paper, or bad
    time, stops the cycle (bad data on a trace only matters inside the pulse: :func:`find_pulse`)."""
    for f in cycle.record_flags:
        p = parse_flag(f)
        if (p and p[0] in ("missing_channel", "trace_off_paper", "bad_data")
                and p[1] in (setup.load.name, setup.deflection.name, "time")):
            if p[0] != "bad_data" or p[1] == "time":
                raise CycleNotReduced("not_reduced", p[1], f"the record flags {p[0]} on {p[1]}")


def check_traces(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 1b: both traces present, σ3 known, enough samples, plausible units, on the paper."""
    if cycle.load_trace is None or cycle.deflection_trace is None:
        ch = setup.load.name if cycle.load_trace is None else setup.deflection.name
        raise CycleNotReduced("missing_channel", ch, "no trace; cycle not reduced")
    if cycle.sigma3 is None or not math.isfinite(cycle.sigma3):
        raise CycleNotReduced("no_confining_pressure", "sigma3", "σ3 unknown for this cycle; cycle not reduced")
    t = np.asarray(cycle.time, dtype=float)
    x_load = np.asarray(cycle.load_trace, dtype=float)
    x_deflection = np.asarray(cycle.deflection_trace, dtype=float)
    n = t.size
    if n < MIN_SAMPLES:
        raise CycleNotReduced("bad_data", "time", f"only {n} samples; cycle not reduced")
    if t[-1] - t[0] > MAX_DURATION:
        raise CycleNotReduced("bad_units", "time", f"the cycle lasts {t[-1] - t[0]:.4g} s (> {MAX_DURATION:g} s: "
                                                   f"milliseconds read as seconds?); cycle not reduced")
    paper_width = setup.config.paper_width
    for ch, x in ((setup.load, x_load), (setup.deflection, x_deflection)):
        finite = x[np.isfinite(x)]
        if finite.size and np.max(np.abs(finite)) > MAX_PAPER:
            raise CycleNotReduced("bad_units", ch.name, f"paper positions up to {np.max(np.abs(finite)):.4g} m "
                                                        f"(> {MAX_PAPER:g} m: inches read as metres?); cycle not "
                                                        f"reduced")
        beyond = paper_width is not None and finite.size and np.max(finite) >= paper_width
        if finite.size and (np.min(finite) < 0 or beyond):
            raise CycleNotReduced("trace_off_paper", ch.name, "samples on or beyond a paper edge; cycle not reduced")
    cycle.t, cycle.x_load, cycle.x_deflection, cycle.n = t, x_load, x_deflection, n


def sampling(cycle: CycleState, setup: CycleSetup) -> None:
    """The sample interval, the settling time in samples, and — for a trace not sampled
    uniformly (a digitiser reading densely on the pulse) — the time each sample stands for."""
    cycle.dt = signals.median(np.diff(cycle.t))
    cycle.settle = int(math.ceil(setup.config.settle / cycle.dt)) if cycle.dt > 0 else 0
    cycle.weights = signals.sample_weights(cycle.t)


def correct_delay(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 2: each trace read at t + 2ζ/ω_n of its galvanometer (option ``"correct"``)."""
    if setup.config.galvanometer_delay == "correct":
        cycle.x_load = calibration.advance(cycle.t, cycle.x_load, setup.load.delay)
        cycle.x_deflection = calibration.advance(cycle.t, cycle.x_deflection, setup.deflection.delay)


def _pulse_span(cycle: CycleState) -> slice:
    """From the foot of the pulse to its end plus the settling time."""
    return slice(cycle.pulse.foot, min(cycle.pulse.end + cycle.settle, cycle.n))


def find_pulse(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 3: the load pulse, from the load trace itself; readable traces inside it."""
    cfg, load = setup.config, setup.load
    search = None
    if cfg.pulse_window is not None:
        search = (cycle.t >= cfg.pulse_window[0]) & (cycle.t <= cfg.pulse_window[1])
    try:
        pulse = signals.detect_pulse(cycle.x_load, expected_step=load.shunt_step, search=search,
                                     min_fraction=cfg.min_pulse_fraction, noise_factor=cfg.noise_factor,
                                     weights=cycle.weights)
    except signals.PulseNotFound as exc:
        raise CycleNotReduced("no_pulse", load.name, f"{exc}; cycle not reduced") from None
    cycle.pulse = pulse
    if cycle.weights is not None:
        # the settling time counted in the samples that follow this pulse, not in the median interval
        cycle.settle = int(np.searchsorted(cycle.t, cycle.t[pulse.end] + cfg.settle, side="left")) - pulse.end
    if pulse.ambiguous:
        cycle.warn("ambiguous_pulse", load.name, "every excursion looks like the shunt step; the largest "
                                                 "was taken for the pulse (set pulse_window)")
    span = _pulse_span(cycle)
    for ch, x in ((load, cycle.x_load), (setup.deflection, cycle.x_deflection)):
        if not np.all(np.isfinite(x[span])):
            raise CycleNotReduced("bad_data", ch.name, "unreadable samples inside the pulse; cycle not reduced")


def measure_shunt(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 4: the shunt-calibration step of each channel, outside the pulse, against the sheet's."""
    cfg = setup.config
    in_pulse = np.zeros(cycle.n, bool)
    in_pulse[cycle.pulse.foot + 1:min(cycle.pulse.end + cycle.settle, cycle.n)] = True
    allowed = ~in_pulse
    if cfg.shunt_window is not None:
        allowed &= (cycle.t >= cfg.shunt_window[0]) & (cycle.t <= cfg.shunt_window[1])
    for ch, x in ((setup.load, cycle.x_load), (setup.deflection, cycle.x_deflection)):
        cycle.shunt_ratios[ch.name] = math.nan
        if ch.shunt_step is None or cfg.shunt == "ignore":
            continue
        st = signals.detect_step(x, ch.shunt_step, allowed, settle=cycle.settle)
        if st is None:
            cycle.warn("no_shunt_step", ch.name, f"no step near the calibrated {ch.shunt_step:.6g} m found")
            continue
        cycle.shunt_steps[ch.name] = st
        if st.step <= 0:
            cycle.warn("bad_shunt", ch.name, f"the shunt step is negative ({st.step:.6g} m): reversed polarity?")
            continue
        cycle.shunt_ratios[ch.name] = st.ratio
        if abs(st.ratio - 1.0) > cfg.shunt_tolerance:
            cycle.warn("shunt_mismatch", ch.name,
                       f"measured/calibrated shunt step = {st.ratio:.5f} (tolerance {cfg.shunt_tolerance:g})")


def find_rest(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 3 (rest): readable rest samples before and after the pulse on both channels (the
    deflection's shunt step left out of its rest)."""
    n, pulse, settle = cycle.n, cycle.pulse, cycle.settle
    deflection = setup.deflection.name
    win = pulse_windows(n, pulse, settle, weights=cycle.weights)
    extra = [(cycle.shunt_steps[deflection].start, cycle.shunt_steps[deflection].stop)] \
        if deflection in cycle.shunt_steps else []
    win_d = pulse_windows(n, pulse, settle, extra, weights=cycle.weights)
    load_readable = np.isfinite(cycle.x_load)
    both = load_readable & np.isfinite(cycle.x_deflection)  # ε needs both traces (the compliance uses the force)
    for ch, w, readable in ((setup.load, win, load_readable), (setup.deflection, win_d, both)):
        for part in ("rest_before", "rest_after"):
            if not np.any(getattr(w, part) & readable):
                raise CycleNotReduced("no_rest", ch.name, f"no readable rest samples {part.split('_')[1]} the pulse; "
                                                          f"cycle not reduced")
    cycle.load_windows = Windows(pulse.foot, pulse.end, settle, win.rest_before & load_readable,
                                 win.rest_after & load_readable, cycle.weights)
    cycle.deflection_windows = Windows(pulse.foot, pulse.end, settle, win_d.rest_before & both,
                                       win_d.rest_after & both, cycle.weights)


def scale_traces(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 5 (K1): traces → ram force [N] and head movement from rest [m], with the shunt's
    rescaled sensitivities when asked."""
    cfg, load, deflection = setup.config, setup.load, setup.deflection
    s_load, s_deflection = load.sensitivity, deflection.sensitivity
    if cfg.shunt == "rescale":
        if math.isfinite(cycle.shunt_ratios[load.name]):
            s_load *= cycle.shunt_ratios[load.name]
        if math.isfinite(cycle.shunt_ratios[deflection.name]):
            s_deflection *= cycle.shunt_ratios[deflection.name]
    rest_load = cycle.load_windows.rest(cycle.x_load)
    rest_deflection = cycle.deflection_windows.rest(cycle.x_deflection)
    if cfg.load_zero == "calibration":
        cycle.ram_force = calibration.trace_to_quantity(cycle.x_load, s_load, load.zero)
    else:
        cycle.ram_force = calibration.trace_to_quantity(cycle.x_load, s_load, rest_load, cfg.rest_ram_force)
    zero = rest_deflection if cfg.deflection_zero == "rest" else deflection.zero
    cycle.head_movement = calibration.trace_to_quantity(cycle.x_deflection, s_deflection, zero)
    cycle.load_sensitivity, cycle.deflection_sensitivity = s_load, s_deflection
    cycle.load_rest, cycle.deflection_rest = rest_load, rest_deflection


def correct_piston(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 6 (S1): the deviator force on the specimen from the ram force — weight, uplift,
    friction (velocity or branch model)."""
    cell, sigma3 = setup.cell, cycle.sigma3
    if setup.config.friction_model == "velocity":
        hv = np.where(np.isfinite(cycle.head_movement), cycle.head_movement, 0.0)
        friction = stresses.friction_force(cell, sigma3, head_velocity=np.gradient(hv, cycle.t))
    else:
        code = np.zeros(cycle.n)
        code[cycle.pulse.foot + 1:cycle.pulse.peak + 1] = 1.0
        code[cycle.pulse.peak + 1:cycle.pulse.end] = -1.0
        friction = stresses.friction_force(cell, sigma3, branch=code)
    cycle.deviator_force = stresses.deviator_force(cycle.ram_force, sigma3, cell, friction)
    cycle.deviator_force_rest = cycle.load_windows.rest(cycle.deviator_force)


def correct_compliance(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 7 (C1): the cell's share of the head movement, δ_c(F) − δ_c(F_rest)."""
    cycle.cell_deflection = setup.compliance.correction(cycle.deviator_force, cycle.deviator_force_rest)


def axial_strain(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 9 (S3): ε = (Δh − cell deflection) / H_ref."""
    cycle.strain = stresses.axial_strain(cycle.head_movement, cycle.cell_deflection, cycle.strain_height)


def deviator_stress(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 8 (S2): q = F_dev / A on the section V/H of the readings."""
    cycle.deviator = stresses.deviator_stress(cycle.deviator_force, cycle.area)


def moduli(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 10: the per-cycle quantities (:func:`.quantities.branch_quantities`)."""
    q = np.where(np.isfinite(cycle.deviator), cycle.deviator, -np.inf)
    cycle.branch = branch_quantities(q, cycle.strain, cycle.sigma3, cycle.load_windows, cycle.deflection_windows)
    e_r = cycle.branch.resilient_strain
    if not e_r > 0:
        cycle.warn("no_resilient_strain", setup.deflection.name, f"resilient strain {e_r:.4g} <= 0: moduli not computed")


def resolution(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 11: how far the reading resolution alone can move the cycle's modulus."""
    cfg, cell, load, deflection = setup.config, setup.cell, setup.load, setup.deflection
    i_pk = cycle.branch.peak
    velocity_friction = cfg.friction_model == "velocity"
    bound = resolution_bound(
        load_step=channel_resolution(cfg, load, cycle.load_trace),
        deflection_step=channel_resolution(cfg, deflection, cycle.deflection_trace),
        load_sensitivity=cycle.load_sensitivity, deflection_sensitivity=cycle.deflection_sensitivity,
        force_peak=float(cycle.deviator_force[i_pk]), force_rest=cycle.deviator_force_rest,
        compliance=setup.compliance, strain_height=cycle.strain_height, resilient_strain=cycle.branch.resilient_strain,
        friction=(cell.friction + cell.friction_per_pressure * max(cycle.sigma3, 0.0)) if velocity_friction else 0.0,
        friction_band=cell.friction_velocity_band, dt=cycle.dt)
    values = bound.values(cycle.x_load[i_pk] - cycle.load_rest,
                          float(np.max(cycle.x_deflection[_pulse_span(cycle)])) - cycle.deflection_rest)
    if bound.modulus > cfg.resolution_tolerance:
        worst = load.name if bound.stress >= bound.strain else deflection.name
        cycle.warn("low_resolution", worst,
                   f"read to {bound.load_step * 1e3:.3g} mm (load) and {bound.deflection_step * 1e3:.3g} mm "
                   f"(deflection), the pulse spans {values['load pulse steps [-]']:.3g} and "
                   f"{values['deflection pulse steps [-]']:.3g} reading steps; the reading resolution alone can move "
                   f"the resilient modulus by ±{100 * bound.modulus:.3g} % (tolerance {100 * cfg.resolution_tolerance:g} %)")
    cycle.bound, cycle.bound_values = bound, values


def collect(cycle: CycleState, setup: CycleSetup) -> None:
    """Step 12: the cycle's columns and its loading branch (foot to peak of q)."""
    t, pulse, i_pk = cycle.t, cycle.pulse, cycle.branch.peak
    head0 = cycle.head_movement - cycle.deflection_windows.rest(cycle.head_movement)
    values = dict(cycle.branch.values)
    values.update(cycle.bound_values)
    values.update({
        "deviator force peak [N]": float(cycle.deviator_force[i_pk]),
        "deviator force rest [N]": cycle.deviator_force_rest,
        "ram force rest [N]": cycle.load_windows.rest(cycle.ram_force),
        "head movement peak [m]": float(np.max(head0[_pulse_span(cycle)])),
        "load shunt ratio [-]": cycle.shunt_ratios[setup.load.name],
        "deflection shunt ratio [-]": cycle.shunt_ratios[setup.deflection.name],
        "pulse start [s]": float(t[pulse.foot]),
        "peak time [s]": float(t[i_pk]),
        "pulse end [s]": float(t[pulse.end]),
        "samples": cycle.n,
    })
    branch = slice(pulse.foot, i_pk + 1)
    cycle.values = values
    cycle.curve = {
        "time [s]": t[branch].copy(),
        "deviator [Pa]": cycle.deviator[branch].copy(),
        "sigma1 [Pa]": cycle.sigma3 + cycle.deviator[branch],
        "axial strain [-]": cycle.branch.strain[branch].copy(),
        "deviator force [N]": cycle.deviator_force[branch].copy(),
        "head movement [m]": head0[branch].copy(),
    }


#: the stages in the order they run
STAGES = (check_record_flags, check_traces, sampling, correct_delay, find_pulse, measure_shunt, find_rest,
          scale_traces, correct_piston, correct_compliance, axial_strain, deviator_stress, moduli, resolution,
          collect)
