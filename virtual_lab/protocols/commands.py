"""The commands protocol steps yield: small immutable instructions, the only thing the
dispatcher (:mod:`.dispatcher`) executes and the dry interpretation (:mod:`.summary`, behind
``virtual-lab protocol show``) reads.

A step (:mod:`.steps`) never touches a rig: ``step.commands(context)`` yields these, in order.
What a command does to the rig, and how the scene runs it (specimen only, jumped, the whole
chain) is the dispatcher's decision, recorded in the run file (:mod:`.scene`).

=====================  ==========================================================================
command                meaning
=====================  ==========================================================================
``SetConfining``       set the confining pressure σ3 (hydrostatic increment, rest deviator kept)
``SetContact``         set the seating (contact) deviator held during the rest
``SetPermanentLaw``    empirical permanent strain ε_p = a N^b from here on
``SetPorePressures``   Bishop's effective stress (Eq 5.1)
``Emit``               put an event into the run file (``seated``)
``Wait``               let simulated time pass without loading the specimen (the dummy cell)
``StartLoading``       a run of load cycles starts: its cycle label and stop conditions
``Advance``            n load cycles with nothing recorded (the scene may jump them)
``Record``             one load cycle through the whole instrument chain, recorded
``Read``               burette and dial readings after the cycle just run
``FactorialSweep``     specimen-only parametric curves (no rig)
=====================  ==========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..events import Event
from ..specimen.factory import DEFAULT_RADIUS


@dataclass(frozen=True)
class Pulse:
    """One load pulse: the cyclic deviator above the rest level [Pa], its timing [s] and shape."""

    deviator: float
    on: float = 0.2
    off: float = 1.8
    shape: str = "square"

    @property
    def period(self) -> float:
        return self.on + self.off


@dataclass(frozen=True)
class Stops:
    """Stop conditions of a run of load cycles: ε1 (from the hydrostatic state, with the
    permanent strain) reaching ``strain`` [-], or ``duration`` [s] of simulated time passing
    since the cycles started.  Either ends the run of cycles; the protocol goes on."""

    strain: float | None = None
    duration: float | None = None

    def cycles_within(self, n: int, elapsed: float, period: float) -> int:
        """How many of the next ``n`` cycles of ``period`` [s] fit in what is left of the
        duration after ``elapsed`` [s] (``n`` without a duration; <= 0 when none fits)."""
        if self.duration is None:
            return n
        left = self.duration - elapsed
        return min(n, int(math.floor(left / period + 1e-9)))


@dataclass(frozen=True)
class SetConfining:
    sigma3: float  # [Pa]


@dataclass(frozen=True)
class SetContact:
    contact: float  # [Pa] deviator held during the rest, on the initial section


@dataclass(frozen=True)
class SetPermanentLaw:
    a: float
    b: float

    def description(self) -> str:
        return f"power law eps_p = {self.a:g} N^{self.b:g} (Monismith et al. 1975)"


@dataclass(frozen=True)
class SetPorePressures:
    u_a: float  # [Pa]
    u_w: float  # [Pa]
    chi: float

    def description(self) -> str:
        return f"Bishop (Eq 5.1): u_a = {self.u_a:g} Pa, u_w = {self.u_w:g} Pa, chi = {self.chi:g}"


@dataclass(frozen=True)
class Emit:
    event: Event


@dataclass(frozen=True)
class Wait:
    seconds: float  # [s]


@dataclass(frozen=True)
class StartLoading:
    """Load cycles labelled ``label`` follow (the reduction groups cycles and finds σ3 by it)
    until the next ``StartLoading`` or the end of the step; ``stops`` ends them early."""

    label: str
    stops: Stops = Stops()


@dataclass(frozen=True)
class Advance:
    """``cycles`` load cycles of ``pulse`` with nothing recorded.  ``jumpable=False`` marks the
    cycle just before a reading (or the last of a step): it is always simulated and does not
    take part in the shakedown detection."""

    cycles: int
    pulse: Pulse
    jumpable: bool = True


@dataclass(frozen=True)
class Record:
    """One load cycle of ``pulse`` through the whole instrument chain, recorded as ``label``."""

    pulse: Pulse
    label: str


@dataclass(frozen=True)
class Read:
    """Burette (water, air) and dial readings after the cycle just run, labelled ``label``."""

    label: str


@dataclass(frozen=True)
class FactorialSweep:
    """Every combination of modulus [Pa] x poisson x friction x sigma3 [Pa] of the array, loaded
    by ``test`` from the hydrostatic state to Δσ1 = ``to`` [Pa] in ``steps`` increments; spheres
    of ``radius`` [m] (the arrays' strains do not depend on it)."""

    array: str
    formulation: str
    test: str
    modulus: tuple[float, ...]
    poisson: tuple[float, ...]
    friction: tuple[float, ...]
    sigma3: tuple[float, ...]
    to: float
    steps: int = 50
    label: str = ""
    ratio: float | None = None  # Δσ3/Δσ1 for test=proportional
    radius: float = DEFAULT_RADIUS

    @property
    def name(self) -> str:
        return self.label or f"{self.array} {self.test}"

    def grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The parameter sets (friction, poisson, modulus [Pa], sigma3 [Pa]), flattened, friction
        varying slowest."""
        g = np.meshgrid(np.array(self.friction), np.array(self.poisson), np.array(self.modulus), np.array(self.sigma3),
                        indexing="ij")
        return tuple(x.ravel() for x in g)

    @property
    def n_curves(self) -> int:
        return len(self.modulus) * len(self.poisson) * len(self.friction) * len(self.sigma3)

    def run(self):
        """The sweep's curves: ``(grid, curve)`` with ``grid`` as :meth:`grid` gives it and
        ``curve`` the drivers' :class:`~virtual_lab.specimen.drivers.Curve` of every set (the
        one computation behind the run's factorial rows and the report's curve fans)."""
        from ..specimen.drivers import run_test
        from ..specimen.factory import make_specimen

        friction, poisson, modulus, sigma3 = grid = self.grid()
        model = make_specimen("particulate", array=self.array, formulation=self.formulation, modulus=modulus,
                              poisson=poisson, friction=friction, radius=self.radius)
        increments = np.linspace(self.to / self.steps, self.to, self.steps)
        return grid, run_test(model, self.test, sigma3, increments, self.ratio)


#: the commands of a run of cycles: a stop condition skips those left
CYCLE_COMMANDS = (Advance, Record, Read)
#: commands that act on the rig (a protocol without any runs no rig)
RIG_COMMANDS = (SetConfining, SetContact, SetPermanentLaw, SetPorePressures, StartLoading, Advance, Record, Read)
