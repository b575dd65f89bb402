"""What the reading resolution of a hand-read trace can do to a cycle (step 11 of docs/reduction.md).

A digitiser reads each trace to a step q (0.01 in of paper on the 1966 records); :func:`resolution_bound`
bounds the relative error this alone can put on the cyclic deviator, the resilient strain and the
resilient modulus of one cycle, first order in the steps.

References
----------
Doebelin (1990), Measurement Systems, ch. 3 (uniform quantisation: a reading within ±q/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from virtual_lab.records import CellCompliance

from . import signals
from .config import ReductionConfig


def configured_resolution(cfg: ReductionConfig, channel: str) -> float | None:
    """The reading step the config declares for a channel [m of paper], or None."""
    rr = cfg.reading_resolution
    if isinstance(rr, Mapping):
        return rr.get(channel)
    return rr


def channel_resolution(cfg: ReductionConfig, channel, trace) -> float:
    """The reading step of one cycle's trace of ``channel`` (a ``ChannelCal``) [m of paper]:
    the config's, else the one the calibration sheet declares, else found from this trace —
    first on the channel's grid found over the record's healthy cycles (``channel.grid``: a
    pulse that skips levels still reads on it), else on its own (:func:`.signals.reading_grid`).
    The step found is refined over this trace's own readings, so a damaged cycle elsewhere
    (left out of the pool) cannot move it."""
    r = configured_resolution(cfg, channel.name)
    if r is None:
        r = channel.resolution
    if r is not None:
        return r
    if channel.grid:
        on_pool = signals.reading_grid(trace, pitch=channel.grid)
        if on_pool.step > 0:
            return on_pool.step
    return signals.reading_grid(trace).step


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
