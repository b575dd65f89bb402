"""Protocol steps: immutable data, one class per kind of line of a protocol file.

Each step says what it is (``step.describe()``, the detail column of ``virtual-lab protocol
show``) and what it does, as the commands of :mod:`.commands` it yields
(``step.commands(context)``).  It never touches a rig: the dispatcher (:mod:`.dispatcher`) runs
the commands, the dry interpretation (:mod:`.summary`) counts them, so what ``protocol show``
says is what ``run`` does.

A new step: a frozen dataclass here (SI fields, ``describe``, ``commands``), its parse function
in :mod:`.parser` (``_PARSERS``), a row in docs/protocols.md.  If it needs the rig to do
something new, a command in :mod:`.commands` and its case in the dispatcher and the summary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, ClassVar, Iterator

from ..events import Event
from ..specimen.factory import DEFAULT_RADIUS
from .commands import (
    Advance, Emit, FactorialSweep, Pulse, Read, Record, SetConfining, SetContact, SetPermanentLaw, SetPorePressures,
    StartLoading, Stops, Wait,
)

#: 1 psi [Pa] for display (the truncated literal every run file has been written with)
from ..constants import PSI


@dataclass(frozen=True)
class StepContext:
    """What a step may know of the steps before it, without running anything.

    sigma3 : confining pressure in force when the step starts [Pa] (None before any is set)
    label  : ``label(raw, sigma3)`` → the cycle label of a load step (a label used at two
             confining pressures is made unique by its σ3; see :mod:`.program`)
    """

    sigma3: float | None = None
    label: Callable[[str, float | None], str] = lambda raw, sigma3: raw

    def at(self, sigma3: float) -> StepContext:
        return replace(self, sigma3=sigma3)


@dataclass(frozen=True)
class Step:
    line: int = 0
    #: whether the step loads anything (a protocol needs at least one such step)
    LOADING: ClassVar[bool] = False

    @property
    def kind(self) -> str:
        return type(self).__name__.lower()

    def describe(self) -> str:
        """One line saying what the step does (stresses in psi)."""
        return ""

    def commands(self, context: StepContext) -> Iterator:
        """The commands the step yields, in order."""
        return iter(())


@dataclass(frozen=True)
class SpecimenStep(Step):
    """The specimen model; it yields no command: the engine builds the specimen (through
    :func:`virtual_lab.specimen.factory.make_specimen`) before the rig."""

    model: str = "particulate"
    array: str = "loose-3d"
    formulation: str = "consistent"
    tangential: str = "mindlin-deresiewicz"
    modulus: float = 10e6 * PSI  # [Pa]
    poisson: float = 0.2
    friction: float = 0.3
    radius: float = DEFAULT_RADIUS  # [m]
    K1: float = 0.0
    K2: float = 0.0  # [Pa]
    K3: float = 0.0

    @property
    def kind(self):
        return "specimen"

    def factory_options(self) -> dict:
        """The keyword arguments of ``make_specimen`` for this line."""
        if self.model == "hypothesis":
            return {"model": "hypothesis", "K1": self.K1, "K2": self.K2, "K3": self.K3}
        return {"model": self.model, "array": self.array, "formulation": self.formulation, "tangential": self.tangential,
                "modulus": self.modulus, "poisson": self.poisson, "friction": self.friction, "radius": self.radius}

    def describe(self):
        if self.model == "particulate":
            return (f"{self.array}, {self.formulation}, E = {self.modulus / PSI:g} psi, nu = {self.poisson:g}, "
                    f"f = {self.friction:g}")
        return f"deformation hypothesis K1={self.K1:g} K2={self.K2:g} Pa K3={self.K3:g}"


@dataclass(frozen=True)
class DemSpecimenStep(SpecimenStep):
    """``specimen model=dem``: the DEM specimen on LAMMPS where the scene records, its calibrated
    surrogate elsewhere (:mod:`virtual_lab.specimen.dem.hybrid`).  The packing is a file
    (``packing``) or its parameters (``lattice``, ``cells``, ``radius``, or ``particles``, ``psd``,
    ``seed`` compressed to ``packing_sigma3``); ``modulus``, ``poisson``, ``friction`` (None: the
    packing file's); the servo's ``stress_tol`` and ``force_tol`` (None: its defaults); the
    surrogate's calibration: DEM curves at the σ3 of ``calibrate`` (empty: every σ3 the protocol
    cycles at) and ``held_out`` (σ3 held out whole), ``levels`` fitted deviators each (as many
    held out between them) up to the protocol's largest deviator; ``surrogate`` which one
    (``auto`` | ``table`` | ``hypothesis``, :data:`virtual_lab.specimen.dem.hybrid.CHOICES`;
    ``auto`` chooses on selection points — the curves at ``select``, or every other held-out
    point — and measures the chosen one's error on the others) and ``outside`` the table's
    extrapolation policy (``extend`` | ``refuse``)."""

    model: str = "dem"
    packing: str | None = None
    lattice: str | None = None
    cells: int = 2
    particles: int | None = None
    psd: str | None = None
    seed: int | None = None
    packing_sigma3: float = 30 * PSI  # [Pa]
    modulus: float | None = None  # [Pa]
    poisson: float | None = None
    friction: float | None = None
    stress_tol: float | None = None
    force_tol: float | None = None
    levels: int = 3
    calibrate: tuple = ()  # [Pa]
    held_out: tuple = ()  # [Pa]
    surrogate: str = "auto"
    select: tuple = ()  # [Pa]
    outside: str = "extend"

    def packing_options(self):
        """The ``packing`` argument of ``make_specimen``: the file, or the parameters."""
        if self.packing is not None:
            return self.packing
        if self.lattice is not None:
            return {"lattice": self.lattice, "cells": self.cells, "radius": self.radius, "sigma3": self.packing_sigma3}
        return {"particles": self.particles, "psd": self.psd, "seed": self.seed, "sigma3": self.packing_sigma3}

    def servo_settings(self):
        """The servo's settings (``ServoSettings``) when a tolerance is given, else None (the
        defaults of the packing's kind, ``specimen.dem.model.default_settings``)."""
        if self.stress_tol is None and self.force_tol is None:
            return None
        from ..specimen.dem.servo import ServoSettings

        # one tolerance given: the same for both criteria
        return ServoSettings(stress_tol=self.stress_tol or self.force_tol, force_tol=self.force_tol or self.stress_tol)

    def factory_options(self) -> dict:
        """The keyword arguments of ``make_specimen`` (the surrogate's calibration stresses are
        the engine's to add: they come from the whole protocol)."""
        return {"model": "dem", "packing": self.packing_options(), "modulus": self.modulus, "poisson": self.poisson,
                "friction": self.friction, "servo": self.servo_settings()}

    def describe(self):
        what = (f"packing {self.packing}" if self.packing is not None else
                f"{self.lattice} lattice, {self.cells}^3 cells" if self.lattice is not None else
                f"{self.particles} spheres, {self.psd}, seed {self.seed}")
        mat = "" if self.modulus is None else f", E = {self.modulus / PSI:g} psi, nu = {self.poisson:g}, f = {self.friction:g}"
        sur = {"table": "interpolation table", "hypothesis": "Eq 1.1",
               "auto": "interpolation table or Eq 1.1, the smaller error on selection points"}[self.surrogate]
        return f"DEM (LAMMPS) on recorded cycles, {what}{mat}; surrogate ({sur}) elsewhere"


@dataclass(frozen=True)
class Seat(Step):
    sigma3: float = 3 * PSI  # [Pa]
    air_release: bool = True

    def describe(self):
        return f"sigma3 = {self.sigma3 / PSI:g} psi" + (", air release" if self.air_release else "")

    def commands(self, context):
        yield SetConfining(self.sigma3)
        yield Emit(Event("seated", values={"sigma3": self.sigma3, "air_release": self.air_release}))


@dataclass(frozen=True)
class Confine(Step):
    sigma3: float = 0.0  # [Pa]

    def describe(self):
        return f"sigma3 = {self.sigma3 / PSI:g} psi"

    def commands(self, context):
        yield SetConfining(self.sigma3)


@dataclass(frozen=True)
class Warmup(Step):
    cycles: int = 0
    deviator: float = 0.0  # [Pa]
    on: float = 0.2  # [s]
    off: float = 1.8  # [s]

    def describe(self):
        return f"{self.cycles} cycles on the dummy cell"

    def commands(self, context):
        yield Wait(self.cycles * (self.on + self.off))  # the dummy cell: the specimen is not loaded


@dataclass(frozen=True)
class Schedule:
    """Repetitions (1-based within the step) at which readings / recordings are made."""

    explicit: tuple[int, ...] = ()
    doubling: bool = False
    record_from: int | None = None  # record at every read >= this
    last: int = 0  # the last n cycles of the step

    def reads(self, n_cycles: int) -> list[int]:
        out = [r for r in self.explicit if r <= n_cycles]
        if self.doubling and self.explicit:
            r = self.explicit[-1] * 2
            while r <= n_cycles:
                out.append(r)
                r *= 2
        return sorted(set(out))


@dataclass(frozen=True)
class Load(Step):
    deviator: float = 0.0  # [Pa]
    cycles: int = 1
    on: float = 0.2  # [s]
    off: float = 1.8  # [s]
    shape: str = "square"
    contact: float = 0.0  # [Pa] seating deviator during rest (haversine / AASHTO)
    read: Schedule = field(default_factory=Schedule)
    record: Schedule = field(default_factory=Schedule)
    stop_strain: float | None = None  # [-]
    max_time: float | None = None  # [s]
    label: str = ""
    LOADING: ClassVar[bool] = True

    def read_set(self) -> list[int]:
        return self.read.reads(self.cycles)

    def record_set(self) -> list[int]:
        rec = set()
        if self.record.record_from is not None:
            rec |= {r for r in self.read_set() if r >= self.record.record_from}
        rec |= set(self.record.reads(self.cycles))
        if self.record.last:
            rec |= set(range(max(1, self.cycles - self.record.last + 1), self.cycles + 1))
        return sorted(rec)

    @property
    def period(self):
        return self.on + self.off

    @property
    def raw_label(self) -> str:
        """The step's own label (``load line N`` without one)."""
        return self.label or f"load line {self.line}"

    def describe(self):
        return (f"deviator {self.deviator / PSI:g} psi x {self.cycles} cycles ({self.shape} {self.on:g} s / {self.off:g} s)"
                + (f", stop at {100 * self.stop_strain:g} % strain" if self.stop_strain else "")
                + (f" or {self.max_time / 86400:g} days" if self.max_time is not None else "")
                + (f" [{self.label}]" if self.label else ""))

    def commands(self, context):
        """Cycles with nothing to observe are one ``Advance``; each read or recorded repetition
        (and the step's last) is a cycle of its own, followed by its reading."""
        label = context.label(self.raw_label, context.sigma3)
        pulse = Pulse(self.deviator, self.on, self.off, self.shape)
        reads, recs = set(self.read_set()), set(self.record_set())
        yield SetContact(self.contact)
        yield StartLoading(label, Stops(self.stop_strain, self.max_time))
        done = 0
        for m in sorted(reads | recs | {self.cycles}):
            if m - 1 > done:
                yield Advance(m - 1 - done, pulse)
            yield Record(pulse, label) if m in recs else Advance(1, pulse, jumpable=False)
            if m in reads or m in recs:
                yield Read(label)
            done = m


@dataclass(frozen=True)
class StepDown(Step):
    start: float = 0.0  # [Pa]
    stop: float = 0.0  # [Pa]
    by: float = 0.0  # [Pa]
    deviator: float = 0.0  # [Pa]
    cycles: int = 50
    on: float = 0.2
    off: float = 1.8
    LOADING: ClassVar[bool] = True

    def levels(self):
        n = int(math.floor((self.start - self.stop) / self.by + 1e-9))
        return [self.start - k * self.by for k in range(n + 1)]

    def describe(self):
        return "sigma3 " + ", ".join(f"{x / PSI:g}" for x in self.levels()) + f" psi, {self.cycles} cycles each"

    def commands(self, context):
        """At each level: the confining pressure, then a load step of ``cycles`` square pulses
        (no contact stress) whose last cycle is recorded and read."""
        for level in self.levels():
            yield SetConfining(level)
            load = Load(self.line, deviator=self.deviator, cycles=self.cycles, on=self.on, off=self.off,
                        record=Schedule(last=1), read=Schedule(explicit=(self.cycles,)),
                        label=f"stepdown {level / PSI:g} psi")
            yield from load.commands(context.at(level))


@dataclass(frozen=True)
class Permanent(Step):
    model: str = "power"
    a: float = 0.0
    b: float = 0.0

    def describe(self):
        return f"eps_p = {self.a:g} N^{self.b:g}"

    def commands(self, context):
        yield SetPermanentLaw(self.a, self.b)


@dataclass(frozen=True)
class Pore(Step):
    u_a: float = 0.0  # [Pa]
    u_w: float = 0.0  # [Pa]
    chi: float = 1.0

    def describe(self):
        return f"u_a = {self.u_a:g} Pa, u_w = {self.u_w:g} Pa, chi = {self.chi:g}"

    def commands(self, context):
        yield SetPorePressures(self.u_a, self.u_w, self.chi)


@dataclass(frozen=True)
class Factorial(Step):
    """Specimen-only parametric curves (Figures 4.11–4.13): the sweep is the command itself."""

    sweep: FactorialSweep | None = None
    LOADING: ClassVar[bool] = True

    def describe(self):
        s = self.sweep
        return f"{s.n_curves} curves ({s.array}, {s.formulation}, {s.test}) to {s.to / PSI:g} psi in {s.steps} steps"

    def commands(self, context):
        yield self.sweep


@dataclass(frozen=True)
class Protocol:
    """A parsed protocol: its steps, text and path."""

    steps: tuple[Step, ...]
    text: str
    path: str
    name: str

    def specimen(self) -> SpecimenStep:
        return next((s for s in self.steps if isinstance(s, SpecimenStep)), SpecimenStep())
