"""The per-cycle quantities, defined once for the reduction and for the truth it is compared with.

From the deviator q = σ1 − σ3 [Pa] and the axial strain ε [-] of one cycle (ε referred to its
rest level before the pulse, compression positive; "rest before" = quiet samples up to the foot
of the pulse, "rest after" = quiet samples from the end of the pulse plus the settling time,
outside the shunt steps):

    q_rest      rest level of q before the pulse (the contact deviator)                [Pa]
    q_peak      max of q over the pulse                                                [Pa]
    q_cyclic    q_peak − q_rest                                                        [Pa]
    ε_peak      max of ε over the pulse (and the settling time after it)               [-]
    ε_after     rest level of ε after the pulse = permanent strain of this cycle       [-]
    ε_r         ε_peak − ε_after, the resilient (recoverable) strain                   [-]
    M_r         q_cyclic / ε_r, the resilient modulus                                  [Pa]
    M_s         q_cyclic / ε_peak, the secant modulus of the loading branch            [Pa]
    M_z         σ1_peak / ε_peak, the modulus in the σ1/ε form of Table V.2            [Pa]
    θ, τ_oct    σ1_peak + 2σ3, (√2/3) q_peak at the peak                               [Pa]

Rest levels are midmeans (:func:`.signals.rest_level`), over time when the cycle is not sampled
uniformly (``Windows.weights``).

References
----------
Report 99-1, Ch. IV ("Measurements from the load-deformation recordings were used to calculate
dynamic stress-strain curves"), Ch. V (Figure 5.17, Table V.2: M_z); AASHTO T 307-99 (resilient
modulus as cyclic stress over recoverable strain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import signals, stresses


@dataclass(frozen=True)
class Windows:
    """Where the pulse is (sample indices) and which samples count as rest."""

    foot: int
    end: int
    settle: int
    rest_before: np.ndarray
    rest_after: np.ndarray
    weights: np.ndarray | None = None  # time each sample stands for [s]; None: uniform sampling

    def rest(self, x: np.ndarray, part: str = "rest_before") -> float:
        """The rest level of ``x`` over the samples of ``part`` (over time if weighted)."""
        mask = getattr(self, part)
        return signals.rest_level(x[mask], weights=None if self.weights is None else self.weights[mask])


def pulse_windows(n: int, pulse: signals.Pulse, settle: int, exclude=(), weights=None) -> Windows:
    """Rest masks around a detected pulse, the other excursions and ``exclude`` ranges left out;
    ``weights`` (:func:`.signals.sample_weights`) kept for the rest levels."""
    quiet = signals.quiet_mask(n, list(pulse.others) + list(exclude), settle)
    quiet[pulse.foot + 1:min(pulse.end + settle, n)] = False
    idx = np.arange(n)
    before = quiet & (idx <= pulse.foot)
    after = quiet & (idx >= pulse.end)
    return Windows(pulse.foot, pulse.end, settle, before, after, weights)


@dataclass(frozen=True)
class BranchQuantities:
    """The quantities of one cycle: ``values`` (cycle column -> number, the module docstring),
    ``peak`` (sample index of q_peak) and ``strain`` (ε referred to its rest level before the
    pulse, every sample) [-]."""

    values: dict
    peak: int
    strain: np.ndarray

    @property
    def resilient_strain(self) -> float:
        return self.values["resilient strain [-]"]


def branch_quantities(q: np.ndarray, eps: np.ndarray, sigma3: float, wq: Windows,
                      we: Windows | None = None) -> BranchQuantities:
    """The per-cycle quantities of the module docstring from q [Pa] and ε [-] (ε from any zero:
    it is referred to its rest level before the pulse here).  ``wq`` gives the rest samples of q,
    ``we`` those of ε (default ``wq``); both share the pulse (foot, end, settle)."""
    we = wq if we is None else we
    n = q.size
    e = eps - we.rest(eps)
    i_pk = wq.foot + int(np.argmax(q[wq.foot:wq.end + 1]))
    q_peak = float(q[i_pk])
    q_rest = wq.rest(q)
    e_peak = float(np.max(e[we.foot:min(we.end + we.settle, n)]))
    e_after = we.rest(e, "rest_after")
    e_r = e_peak - e_after
    q_cyc = q_peak - q_rest
    s1 = sigma3 + q_peak
    theta, tau = stresses.invariants(s1, sigma3)
    values = {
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
    }
    return BranchQuantities(values, i_pk, e)
