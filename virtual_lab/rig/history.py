"""The seam between the loading chain and the measurement chain: :class:`LoadHistory`, what
happened to the specimen and the loading head during one cycle (SI), and the random streams of
a cycle (:data:`STREAMS`).

The loading chain (:mod:`.loading`) makes a history; the measurement chain (:mod:`.measurement`)
turns one into the cycle record, the truth and the reading.  A study can enter the chain at the
seam: capture histories once and measure them with other instruments
(``virtual_lab.studies.instrument_error``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..events import Event
from ..hardware.validation import all_finite

#: random stream of each noise source: numpy.random.default_rng([seed, repetition, stream]), so a
#: cycle's noise does not depend on which other cycles were simulated; "hydraulics" is reserved
#: (the ram model draws nothing), "readings" are the burette and dial readings between records
STREAMS = {"timer": 0, "hydraulics": 1, "reader": 2, "burette": 3, "excitation.load": 4, "excitation.deflection": 5,
           "readings": 7}


def stream(seed: int, repetition: int, name: str) -> np.random.Generator:
    """The generator of the noise source ``name`` (:data:`STREAMS`) in cycle ``repetition``."""
    return np.random.default_rng([int(seed), int(repetition), STREAMS[name]])


#: the arrays of a history, each of the shape of ``t``
ARRAYS = ("t", "ram_force", "ram_displacement", "head_velocity", "deviator_force", "cell_deflection",
          "head_movement", "eps1", "eps3", "sigma1", "sigma3")


@dataclass(frozen=True, eq=False)
class LoadHistory:
    """One loading cycle at the internal rate (every array of the shape of ``t``; read-only).

    repetition       : the cycle's repetition number
    rate             : internal sampling rate [Hz]; t = arange(n) / rate
    t                : sample times from the start of the recorded window [s]
    ram_force        : ram force as the load cell on the piston sees it (seating load included) [N]
    ram_displacement : ram (and piston) displacement, downward positive [m]
    head_velocity    : its rate (the piston velocity the cell's friction sees) [m/s]
    deviator_force   : axial force on the specimen beyond σ3·A [N]
    cell_deflection  : cell compliance in the head movement (static + dynamic, from its first sample) [m]
    head_movement    : specimen shortening + cell deflection, from the first sample [m]
    eps1, eps3       : specimen strains from the hydrostatic state, compression positive [-]
    sigma1, sigma3   : axial and confining stress [Pa] (σ1 on the section after the cycle)
    pulse_on, pulse_off : when the valve was commanded open and closed [s]
    period           : length of the window [s] (pulse and rest)
    peak_deviator    : peak of the cyclic deviator stress [Pa]
    strain_after     : (ε1, ε3) after the cycle [-]
    area             : the specimen's section used for σ1 [m²]
    events           : physical events of the cycle (hydraulics, specimen failure)
    failed           : the specimen failed during the cycle: the arrays are empty
    """

    repetition: int
    rate: float
    t: np.ndarray
    ram_force: np.ndarray
    ram_displacement: np.ndarray
    head_velocity: np.ndarray
    deviator_force: np.ndarray
    cell_deflection: np.ndarray
    head_movement: np.ndarray
    eps1: np.ndarray
    eps3: np.ndarray
    sigma1: np.ndarray
    sigma3: np.ndarray
    pulse_on: float
    pulse_off: float
    period: float
    peak_deviator: float
    strain_after: tuple[float, float]
    area: float
    events: tuple[Event, ...] = ()
    failed: bool = False

    def __post_init__(self):
        n = np.shape(self.t)
        for name in ARRAYS:
            a = np.asarray(getattr(self, name), float)
            if a.shape != n:
                raise InputError(f"history.{name}", a.shape, f"an array of the shape of t {n}")
            if not all_finite(a):
                raise InputError(f"history.{name}", "non-finite values", "finite values")
            if a.flags.writeable:
                a = a.view()
                a.flags.writeable = False
            object.__setattr__(self, name, a)
        if not self.failed and (len(n) != 1 or n[0] < 2):
            raise InputError("history.t", n, "at least two samples (a cycle that did not fail)")
        object.__setattr__(self, "events", tuple(self.events))

    @classmethod
    def failure(cls, repetition: int, rate: float, peak_deviator: float, events, strain_after, area,
                pulse_on: float = 0.0, pulse_off: float = 0.0, period: float = 0.0) -> "LoadHistory":
        """The history of a cycle the specimen could not carry: no arrays, the failure events."""
        empty = np.zeros(0)
        return cls(repetition, rate, *(empty for _ in ARRAYS), pulse_on, pulse_off, period, peak_deviator,
                   tuple(strain_after), area, tuple(events), failed=True)

    def decimated(self, k: int) -> "LoadHistory":
        """Every k-th sample (the history at rate / k; k = 1: this history)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InputError("decimate", k, "an integer >= 1")
        if k == 1:
            return self
        return dataclasses.replace(self, rate=self.rate / k,
                                   **{a: np.ascontiguousarray(getattr(self, a)[::k]) for a in ARRAYS})

    def with_arrays(self, **arrays) -> "LoadHistory":
        """A copy with some arrays (and scalars) replaced, validated again."""
        return dataclasses.replace(self, **arrays)
