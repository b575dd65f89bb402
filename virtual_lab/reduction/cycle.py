"""One recorded cycle: traces → pulse → load and deflection → stresses, strains, moduli.

Per-cycle quantities (q = σ1 − σ3, ε from the rest level before the pulse, compression
positive; "rest before" = quiet samples up to the foot of the pulse, "rest after" = quiet
samples from the end of the pulse plus the settling time, outside the shunt steps):

    q_rest      median of q at rest before the pulse (the contact deviator)            [Pa]
    q_peak      max of q over the pulse                                                [Pa]
    q_cyclic    q_peak − q_rest                                                        [Pa]
    ε_peak      max of ε over the pulse (and the settling time after it)               [-]
    ε_after     median of ε at rest after the pulse = permanent strain of this cycle   [-]
    ε_r         ε_peak − ε_after, the resilient (recoverable) strain                   [-]
    M_r         q_cyclic / ε_r, the resilient modulus                                  [Pa]
    M_s         q_cyclic / ε_peak, the secant modulus of the loading branch            [Pa]
    M_z         σ1_peak / ε_peak, the modulus in the σ1/ε form of Table V.2            [Pa]
    θ, τ_oct    σ1_peak + 2σ3, (√2/3) q_peak at the peak                               [Pa]

The loading branch is the pairs (ε, q) at every sample from the foot to the peak of q.

Flags (``"<kind>:<channel>: cycle i (repetition r): detail"``); a cycle with a fatal one is
not reduced (its values are NaN, the other cycles go on):

fatal      ``not_reduced`` (the record flags the channel missing, off the paper, or bad time),
           ``missing_channel``, ``bad_data`` (a trace missing, or unreadable inside the pulse),
           ``trace_off_paper`` (flagged by the record, or samples outside the paper),
           ``bad_units`` (paper positions beyond 1 m, a cycle longer than 600 s),
           ``no_pulse``, ``no_rest``, ``no_confining_pressure``
warning    ``ambiguous_pulse`` (every excursion looks like the shunt step), ``no_shunt_step``,
           ``shunt_mismatch`` (|r − 1| > tolerance), ``bad_shunt`` (a negative
           step), ``no_resilient_strain`` (ε_r <= 0: moduli not computed), ``low_resolution``
           (the reading resolution alone can move M_r by more than ``resolution_tolerance``:
           the pulse spans too few reading steps; :func:`resolution_bound`)

References
----------
Report 99-1, Ch. IV ("Measurements from the load-deformation recordings were used to calculate
dynamic stress-strain curves"), Ch. V (Figure 5.17, Table V.2: M_z); AASHTO T 307-99 (resilient
modulus as cyclic stress over recoverable strain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from virtual_lab.records import CellCalibration, CellCompliance, make_flag, parse_flag

from . import calibration as K
from . import signals as S
from . import stresses as ST
from .config import ReductionConfig

FATAL_KINDS = ("not_reduced", "missing_channel", "bad_data", "trace_off_paper", "bad_units", "no_pulse", "no_rest",
               "no_confining_pressure")
MAX_PAPER = 1.0  # [m] no oscillograph paper is a metre wide: larger positions are in the wrong unit
MAX_DURATION = 600.0  # [s] a recorded cycle lasts seconds


@dataclass(frozen=True)
class ChannelCal:
    """What the reduction uses of a channel: name, sensitivity [m per unit], zero offset [m],
    shunt step [m] (or None), galvanometer delay [s], reading step [m] (None: found from the
    cycle's trace; the pipeline finds it from all the channel's traces of the record)."""

    name: str
    sensitivity: float
    zero: float
    shunt_step: float | None
    delay: float = 0.0
    resolution: float | None = None


@dataclass
class CycleOutcome:
    """Result of one cycle: ``values`` (column -> number), the loading ``curve`` (column ->
    array, None if not reduced), ``flags`` added by the reduction, ``reduced``."""

    values: dict = field(default_factory=dict)
    curve: dict | None = None
    flags: list = field(default_factory=list)
    reduced: bool = False


@dataclass(frozen=True)
class Windows:
    """Where the pulse is (sample indices) and which samples count as rest."""

    foot: int
    end: int
    settle: int
    rest_before: np.ndarray
    rest_after: np.ndarray


def pulse_windows(n: int, pulse: S.Pulse, settle: int, exclude=()) -> Windows:
    """Rest masks around a detected pulse, the other excursions and ``exclude`` ranges left out."""
    quiet = S.quiet_mask(n, list(pulse.others) + list(exclude), settle)
    quiet[pulse.foot + 1:min(pulse.end + settle, n)] = False
    idx = np.arange(n)
    before = quiet & (idx <= pulse.foot)
    after = quiet & (idx >= pulse.end)
    return Windows(pulse.foot, pulse.end, settle, before, after)


def branch_quantities(q: np.ndarray, eps: np.ndarray, sigma3: float, wq: Windows, we: Windows | None = None) -> dict:
    """The per-cycle quantities of the module docstring from q [Pa] and ε [-] (ε from any zero:
    it is referred to its median at rest before the pulse here).  ``wq`` gives the rest samples
    of q, ``we`` those of ε (default ``wq``); both share the pulse (foot, end, settle)."""
    we = wq if we is None else we
    n = q.size
    e0 = S.rest_level(eps[we.rest_before])
    e = eps - e0
    i_pk = wq.foot + int(np.argmax(q[wq.foot:wq.end + 1]))
    q_peak = float(q[i_pk])
    q_rest = S.rest_level(q[wq.rest_before])
    e_peak = float(np.max(e[we.foot:min(we.end + we.settle, n)]))
    e_after = S.rest_level(e[we.rest_after])
    e_r = e_peak - e_after
    q_cyc = q_peak - q_rest
    s1 = sigma3 + q_peak
    theta, tau = ST.invariants(s1, sigma3)
    return {
        "sigma3 [Pa]": sigma3,
        "deviator peak [Pa]": q_peak,
        "deviator rest [Pa]": q_rest,
        "deviator cyclic [Pa]": q_cyc,
        "sigma1 peak [Pa]": s1,
        "strain peak [-]": e_peak,
        "resilient strain [-]": e_r,
        "permanent strain increment [-]": e_after,
        "resilient modulus [Pa]": q_cyc / e_r if e_r > 0 else math.nan,
        "secant modulus [Pa]": q_cyc / e_peak if e_peak > 0 else math.nan,
        "M_z [Pa]": s1 / e_peak if e_peak > 0 else math.nan,
        "bulk stress [Pa]": theta,
        "octahedral shear stress [Pa]": tau,
        "_peak": i_pk,
        "_e": e,
    }


def configured_resolution(cfg: ReductionConfig, channel: str) -> float | None:
    """The reading step the config declares for a channel [m of paper], or None."""
    rr = cfg.reading_resolution
    if isinstance(rr, dict):
        return rr.get(channel)
    return rr


def _resolution(cfg: ReductionConfig, ch: ChannelCal, trace) -> float:
    """The reading step of a channel's trace [m of paper]: configured, the channel's, or found
    from this trace alone."""
    r = configured_resolution(cfg, ch.name)
    if r is None:
        r = ch.resolution
    return S.reading_step(trace) if r is None else r


@dataclass(frozen=True)
class ResolutionBound:
    """Worst-case effect of the reading resolution on one cycle (relative, first order in the
    steps; see :func:`resolution_bound`)."""

    load_step: float
    deflection_step: float
    force: float
    stress: float
    strain: float
    modulus: float

    def values(self, load_excursion: float, deflection_excursion: float) -> dict:
        """Cycle columns; the pulse heights [m of paper] give the pulse in reading steps."""
        steps = (lambda h, q: h / q if q > 0 else math.inf)
        return {"load reading step [m]": self.load_step, "deflection reading step [m]": self.deflection_step,
                "load pulse steps [-]": steps(load_excursion, self.load_step),
                "deflection pulse steps [-]": steps(deflection_excursion, self.deflection_step),
                "deviator cyclic resolution [-]": self.stress, "resilient strain resolution [-]": self.strain,
                "resilient modulus resolution [-]": self.modulus}


def resolution_bound(*, load_step: float, deflection_step: float, load_sensitivity: float,
                     deflection_sensitivity: float, force_peak: float, force_rest: float, compliance: CellCompliance,
                     strain_height: float, resilient_strain: float, friction: float = 0.0,
                     friction_band: float = 1.0, dt: float = 0.0) -> ResolutionBound:
    """How far the reading resolution alone can move a cycle's cyclic deviator, resilient strain
    and resilient modulus (relative, worst case).

    A reading is within ±q/2 of the trace (q the step; uniform quantisation, Doebelin 1990 ch. 3);
    a difference of two readings (peak minus rest) within ±q.  With s_L, s_D the sensitivities
    [m of paper per N, per m]:

        δF   = q_L/s_L + F_c min(1, δv/v_b)        force difference; the second term is the
                                                  velocity friction model (Eq S1) fed a head
                                                  velocity read to δv = q_D/(s_D Δt)
        δq/q = δF / (F_peak − F_rest)
        δε/ε = [q_D/s_D + (δ_c'(F_peak) + δ_c'(F_rest)) δF/2] / (H ε_r)    (Eq C1 through δ_c')
        δM/M = (δq/q + δε/ε) / (1 − δε/ε)        (M = q/ε, exact worst case of the two; inf
                                                  when δε/ε >= 1)

    The compliance slope δ_c' amplifies the force reading into the strain: where the cell takes
    most of the head movement (low stresses on a seating cell) a one-step load error becomes a
    large strain error.  Zero steps (continuous traces) give zero bounds.
    """
    dF_read = load_step / load_sensitivity if load_step > 0 else 0.0
    dF_fric = 0.0
    if friction and deflection_step > 0 and dt > 0:
        dv = deflection_step / deflection_sensitivity / dt
        dF_fric = abs(friction) * min(1.0, dv / friction_band)
    dF = dF_read + dF_fric
    dq = force_peak - force_rest
    stress = dF / dq if dq > 0 else math.inf
    slope = float(compliance.slope_at(np.asarray(force_peak)) + compliance.slope_at(np.asarray(force_rest)))
    d_head = deflection_step / deflection_sensitivity if deflection_step > 0 else 0.0
    d_eps = (d_head + slope * dF / 2.0) / strain_height
    strain = d_eps / resilient_strain if resilient_strain > 0 else (0.0 if d_eps == 0 else math.inf)
    if not math.isfinite(stress) or not math.isfinite(strain) or strain >= 1.0:
        modulus = math.inf if (stress or strain) else 0.0
    else:
        modulus = (stress + strain) / (1.0 - strain)
    return ResolutionBound(float(load_step), float(deflection_step), float(dF), float(stress), float(strain),
                           float(modulus))


def _flag(out: CycleOutcome, kind: str, channel: str, where: str, detail: str) -> None:
    out.flags.append(make_flag(kind, channel, f"{where}: {detail}"))


def reduce_cycle(time, load_trace, deflection_trace, *, load: ChannelCal, deflection: ChannelCal,
                 sigma3: float, cell: CellCalibration, compliance: CellCompliance, area: float,
                 strain_height: float, config: ReductionConfig, where: str = "cycle",
                 record_flags=()) -> CycleOutcome:
    """Reduce one cycle (the steps of docs/reduction.md).

    time [s]; load_trace, deflection_trace [m of paper] (None: missing); sigma3 [Pa]; area [m^2]
    (V/H at the cycle); strain_height [m] (H_ref of Eq S3); ``where`` names the cycle in flags.
    Never raises for bad data in the cycle: the flags say what is wrong.
    """
    out = CycleOutcome()
    cfg = config
    # ------------------------------------------------------------ what the record already says
    for f in record_flags:
        p = parse_flag(f)
        if (p and p[0] in ("missing_channel", "trace_off_paper", "bad_data")
                and p[1] in (load.name, deflection.name, "time")):
            if p[0] != "bad_data" or p[1] == "time":
                _flag(out, "not_reduced", p[1], where, f"the record flags {p[0]} on {p[1]}")
                return out
    if load_trace is None or deflection_trace is None:
        ch = load.name if load_trace is None else deflection.name
        _flag(out, "missing_channel", ch, where, "no trace; cycle not reduced")
        return out
    if sigma3 is None or not math.isfinite(sigma3):
        _flag(out, "no_confining_pressure", "sigma3", where, "σ3 unknown for this cycle; cycle not reduced")
        return out
    t = np.asarray(time, dtype=float)
    xL = np.asarray(load_trace, dtype=float)
    xD = np.asarray(deflection_trace, dtype=float)
    n = t.size
    if n < 8:
        _flag(out, "bad_data", "time", where, f"only {n} samples; cycle not reduced")
        return out
    if t[-1] - t[0] > MAX_DURATION:
        _flag(out, "bad_units", "time", where, f"the cycle lasts {t[-1] - t[0]:.4g} s (> {MAX_DURATION:g} s: "
                                               f"milliseconds read as seconds?); cycle not reduced")
        return out
    for ch, x in ((load, xL), (deflection, xD)):
        finite = x[np.isfinite(x)]
        if finite.size and np.max(np.abs(finite)) > MAX_PAPER:
            _flag(out, "bad_units", ch.name, where, f"paper positions up to {np.max(np.abs(finite)):.4g} m "
                                                    f"(> {MAX_PAPER:g} m: inches read as metres?); cycle not reduced")
            return out
        beyond = cfg.paper_width is not None and finite.size and np.max(finite) >= cfg.paper_width
        if finite.size and (np.min(finite) < 0 or beyond):
            _flag(out, "trace_off_paper", ch.name, where, "samples on or beyond a paper edge; cycle not reduced")
            return out
    dt = S.median(np.diff(t))
    settle = int(math.ceil(cfg.settle / dt)) if dt > 0 else 0
    # ------------------------------------------------------------ galvanometer delay
    if cfg.galvanometer_delay == "correct":
        xL = K.advance(t, xL, load.delay)
        xD = K.advance(t, xD, deflection.delay)
    # ------------------------------------------------------------ pulse
    search = None
    if cfg.pulse_window is not None:
        search = (t >= cfg.pulse_window[0]) & (t <= cfg.pulse_window[1])
    try:
        pulse = S.detect_pulse(xL, expected_step=load.shunt_step, search=search,
                               min_fraction=cfg.min_pulse_fraction, noise_factor=cfg.noise_factor)
    except S.PulseNotFound as exc:
        _flag(out, "no_pulse", load.name, where, f"{exc}; cycle not reduced")
        return out
    if pulse.ambiguous:
        _flag(out, "ambiguous_pulse", load.name, where, "every excursion looks like the shunt step; the largest "
                                                        "was taken for the pulse (set pulse_window)")
    in_pulse = np.zeros(n, bool)
    in_pulse[pulse.foot + 1:min(pulse.end + settle, n)] = True
    for ch, x in ((load, xL), (deflection, xD)):
        if not np.all(np.isfinite(x[pulse.foot:min(pulse.end + settle, n)])):
            _flag(out, "bad_data", ch.name, where, "unreadable samples inside the pulse; cycle not reduced")
            return out
    # ------------------------------------------------------------ shunt steps
    ratios = {}
    steps = {}
    shunt_allowed = ~in_pulse
    if cfg.shunt_window is not None:
        shunt_allowed &= (t >= cfg.shunt_window[0]) & (t <= cfg.shunt_window[1])
    for ch, x in ((load, xL), (deflection, xD)):
        ratios[ch.name] = math.nan
        if ch.shunt_step is None or cfg.shunt == "ignore":
            continue
        st = S.detect_step(x, ch.shunt_step, shunt_allowed, settle=settle)
        if st is None:
            _flag(out, "no_shunt_step", ch.name, where, f"no step near the calibrated {ch.shunt_step:.6g} m found")
            continue
        steps[ch.name] = st
        if st.step <= 0:
            _flag(out, "bad_shunt", ch.name, where, f"the shunt step is negative ({st.step:.6g} m): reversed polarity?")
            continue
        ratios[ch.name] = st.ratio
        if abs(st.ratio - 1.0) > cfg.shunt_tolerance:
            _flag(out, "shunt_mismatch", ch.name, where,
                  f"measured/calibrated shunt step = {st.ratio:.5f} (tolerance {cfg.shunt_tolerance:g})")
    win = pulse_windows(n, pulse, settle)
    extra = [(steps[deflection.name].start, steps[deflection.name].stop)] if deflection.name in steps else []
    win_d = pulse_windows(n, pulse, settle, extra)
    both = np.isfinite(xL) & np.isfinite(xD)  # ε needs both traces (the compliance uses the force)
    for label, w in (("load", win), ("deflection", win_d)):
        for part in ("rest_before", "rest_after"):
            mask = getattr(w, part)
            ch = load if label == "load" else deflection
            readable = np.isfinite(xL) if label == "load" else both
            if not np.any(mask & readable):
                _flag(out, "no_rest", ch.name, where, f"no readable rest samples {part.split('_')[1]} the pulse; "
                                                      f"cycle not reduced")
                return out
    rb_L = win.rest_before & np.isfinite(xL)
    rb_D = win_d.rest_before & both
    # ------------------------------------------------------------ trace -> ram force, head movement
    sL = load.sensitivity
    sD = deflection.sensitivity
    if cfg.shunt == "rescale":
        if math.isfinite(ratios[load.name]):
            sL *= ratios[load.name]
        if math.isfinite(ratios[deflection.name]):
            sD *= ratios[deflection.name]
    rest_L = S.rest_level(xL[rb_L])
    rest_D = S.rest_level(xD[rb_D])
    if cfg.load_zero == "calibration":
        F_ram = K.trace_to_quantity(xL, sL, load.zero)
    else:
        F_ram = K.trace_to_quantity(xL, sL, rest_L, cfg.rest_ram_force)
    head = K.trace_to_quantity(xD, sD, rest_D if cfg.deflection_zero == "rest" else deflection.zero)
    # ------------------------------------------------------------ deviator force, stresses
    if cfg.friction_model == "velocity":
        hv = np.where(np.isfinite(head), head, 0.0)
        friction = ST.friction_force(cell, sigma3, head_velocity=np.gradient(hv, t))
    else:
        code = np.zeros(n)
        code[pulse.foot + 1:pulse.peak + 1] = 1.0
        code[pulse.peak + 1:pulse.end] = -1.0
        friction = ST.friction_force(cell, sigma3, branch=code)
    F_dev = ST.deviator_force(F_ram, sigma3, cell, friction)
    F_rest = S.rest_level(F_dev[rb_L])
    u_c = compliance.correction(F_dev, F_rest)
    eps = ST.axial_strain(head, u_c, strain_height)
    q = ST.deviator_stress(F_dev, area)
    wq = Windows(pulse.foot, pulse.end, settle, rb_L, win.rest_after & np.isfinite(xL))
    we = Windows(pulse.foot, pulse.end, settle, rb_D, win_d.rest_after & both)
    vals = branch_quantities(np.where(np.isfinite(q), q, -np.inf), eps, sigma3, wq, we)
    e = vals.pop("_e")
    e_r = vals["resilient strain [-]"]
    if not e_r > 0:
        _flag(out, "no_resilient_strain", deflection.name, where,
              f"resilient strain {e_r:.4g} <= 0: moduli not computed")
    i_pk = vals.pop("_peak")
    bound = resolution_bound(
        load_step=_resolution(cfg, load, load_trace), deflection_step=_resolution(cfg, deflection, deflection_trace),
        load_sensitivity=sL, deflection_sensitivity=sD, force_peak=float(F_dev[i_pk]), force_rest=F_rest,
        compliance=compliance, strain_height=strain_height, resilient_strain=e_r,
        friction=(cell.friction + cell.friction_per_pressure * max(sigma3, 0.0)) if cfg.friction_model == "velocity"
        else 0.0,
        friction_band=cell.friction_velocity_band, dt=dt)
    vals.update(bound.values(xL[i_pk] - rest_L, float(np.max(xD[pulse.foot:min(pulse.end + settle, n)])) - rest_D))
    if bound.modulus > cfg.resolution_tolerance:
        worst = load.name if bound.stress >= bound.strain else deflection.name
        _flag(out, "low_resolution", worst, where,
              f"read to {bound.load_step * 1e3:.3g} mm (load) and {bound.deflection_step * 1e3:.3g} mm "
              f"(deflection), the pulse spans {vals['load pulse steps [-]']:.3g} and "
              f"{vals['deflection pulse steps [-]']:.3g} reading steps; the reading resolution alone can move "
              f"the resilient modulus by ±{100 * bound.modulus:.3g} % (tolerance {100 * cfg.resolution_tolerance:g} %)")
    head0 = head - S.rest_level(head[rb_D])
    vals.update({
        "deviator force peak [N]": float(F_dev[i_pk]),
        "deviator force rest [N]": F_rest,
        "ram force rest [N]": S.rest_level(F_ram[rb_L]),
        "head movement peak [m]": float(np.max(head0[pulse.foot:min(pulse.end + settle, n)])),
        "load shunt ratio [-]": ratios[load.name],
        "deflection shunt ratio [-]": ratios[deflection.name],
        "pulse start [s]": float(t[pulse.foot]),
        "peak time [s]": float(t[i_pk]),
        "pulse end [s]": float(t[pulse.end]),
        "samples": n,
    })
    sl = slice(pulse.foot, i_pk + 1)
    out.curve = {
        "time [s]": t[sl].copy(),
        "deviator [Pa]": q[sl].copy(),
        "sigma1 [Pa]": sigma3 + q[sl],
        "axial strain [-]": e[sl].copy(),
        "deviator force [N]": F_dev[sl].copy(),
        "head movement [m]": head0[sl].copy(),
    }
    out.values = vals
    out.reduced = True
    return out
