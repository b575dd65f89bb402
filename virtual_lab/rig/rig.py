"""The virtual rig: a specimen in the cell, the loading chain and the measurement chain.

One recorded cycle (DESIGN.md "Data flow of one recorded cycle") is two chains and a seam::

    loading chain (rig/loading.py): timer → valve → hydraulics → cell → specimen
        └─► LoadHistory (rig/history.py): t, ram force and motion, deviator force, head movement,
            ε1, ε3, σ1, σ3, pulse times, peak, events
    measurement chain (rig/measurement.py): bridges → balance units → galvanometers → paper →
        reader, burette and dial └─► CycleRecord, TruthCycle, Reading

The :class:`Rig` holds the state (the specimen in the cell, :mod:`.cell_specimen`; repetition
counter; failure; seating load), the controls a protocol uses (:meth:`Rig.set_confining`,
:meth:`Rig.set_contact`, :meth:`Rig.set_permanent_law`, :meth:`Rig.set_pore_pressures`,
:meth:`Rig.advance`, :meth:`Rig.jump`, :meth:`Rig.take_reading`) and composes the two chains in
:meth:`Rig.record_cycle`.  Its components are built in one loop from the registry of versions
(``virtual_lab.hardware.registry``) at the rig file's ``[fidelity]``.  A cycle that records
nothing only advances the specimen (:meth:`Rig.advance`).  Each noise source draws from its own
stream ``numpy.random.default_rng([seed, repetition, stream])`` (:data:`STREAMS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..events import Event
from ..records import CALICHE_GRAVEL, CellCalibration, CellCompliance, CycleRecord, OperatorSheet, Reading, Specimen
from ..records import TruthCycle
from ..specimen.base import SpecimenModel
from .cell_specimen import CellSpecimen, specimen_failure
from .history import STREAMS, LoadHistory, stream
from .loading import PULSE_START, LoadingChain
from .measurement import CHANNELS, TABLES, MeasurementChain, shunt_window
from .rigfile import RigSpec, build_components, load_rig

__all__ = ["Rig", "CycleResult", "STREAMS", "PULSE_START", "CHANNELS", "shunt_window", "LoadHistory"]


@dataclass
class CycleResult:
    """What one cycle produced."""

    repetition: int
    cycle: CycleRecord | None
    truth: TruthCycle | None
    reading: Reading | None
    events: list[Event] = field(default_factory=list)
    failed: bool = False
    peak_deviator: float = 0.0  # [Pa]
    strain: tuple[float, float] = (0.0, 0.0)  # ε1, ε3 after the cycle (from the hydrostatic state)


class Rig:
    """A modelled rig around a specimen model (one parameter set).

    spec      : validated rig file (:func:`~virtual_lab.rig.rigfile.load_rig`; or :meth:`from_file`)
    specimen  : a specimen model (``virtual_lab.specimen.base.SpecimenModel``) that can unload
    sigma3    : confining pressure [Pa]
    seed      : integer seed of every noise source
    """

    def __init__(self, spec: RigSpec, specimen: SpecimenModel, sigma3: float, seed: int = 0):
        P = spec.params
        self.stage = CellSpecimen(specimen, P["cell"].specimen_diameter, P["cell"].specimen_height)
        if not (np.isfinite(sigma3) and sigma3 >= 0):
            raise InputError("sigma3", sigma3, "a confining pressure >= 0 [Pa]")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError("seed", seed, "an integer >= 0")
        self.spec = spec
        self.specimen = specimen
        self.seed = int(seed)
        self.fidelity = dict(spec.fidelity)
        self.rig = P["rig"]
        self.components = build_components(spec)
        parts = self.components
        self.cell, self.load_cell, self.burette = parts["cell"], parts["load_cell"], parts["burette"]
        self.loading = LoadingChain(parts["timer"], parts["valve"], parts["hydraulics"], parts["cell"],
                                    parts["load_cell"].axial_stiffness, self.rig)
        self.measurement = MeasurementChain({t: parts[t] for t in TABLES}, {c: P[f"trace.{c}"] for c in CHANNELS},
                                            self.stage.height0, self.stage.volume0)
        self.balance = self.measurement.balance
        self.timer_params = P["timer"]
        self.period = float(self.timer_params.period)
        self.on_time = float(self.timer_params.on_time)
        if self.period < PULSE_START + self.on_time + 0.2:
            raise InputError("timer", self.period, f"a cycle period >= {PULSE_START + self.on_time + 0.2:.3f} s (pulse + recovery)")
        self.area0, self.height0, self.volume0 = self.stage.area0, self.stage.height0, self.stage.volume0
        self.repetition = 0
        self.failed = False
        self.events: list[Event] = []
        self.contact = 0.0
        self.stage.confine(float(sigma3))
        self.deviator_rest = self.loading.rest_deviator(self.sigma3)
        self.stage.solve_deviator(self.deviator_rest)
        self.channels = self.measurement.channels  # the calibration sheet (its wiring checked here)

    @classmethod
    def from_file(cls, path: str | Path, specimen: SpecimenModel, sigma3: float = 0.0, seed: int = 0) -> "Rig":
        """The rig of a rig file (loaded and validated, :func:`~virtual_lab.rig.rigfile.load_rig`)
        around ``specimen`` at the confining pressure ``sigma3`` [Pa]."""
        return cls(load_rig(path), specimen, sigma3, seed)

    # ------------------------------------------------------------------ state
    @property
    def sigma3(self) -> float:
        """Confining pressure [Pa]."""
        return self.stage.sigma3

    def strain(self) -> tuple[float, float]:
        """ε1, ε3 of the specimen from the initial hydrostatic state, compression positive;
        ε1 includes the empirical permanent strain of :meth:`set_permanent_law` if any."""
        return self.stage.strain()

    def area(self) -> float:
        """Current cross-section V/H [m²] (compression positive strains)."""
        return self.stage.area()

    def state_key(self):
        """Specimen state summary used to detect shakedown (its strains)."""
        return self.specimen.eps[0].copy()

    def _fail(self, force: float, time) -> Event:
        self.failed = True
        ev = specimen_failure(force, time, self.repetition, self.sigma3, self.area0)
        self.events.append(ev)
        return ev

    # ------------------------------------------------------------------ protocol controls
    def set_permanent_law(self, a, b):
        """Empirical permanent axial strain ε_p = a N^b over the load cycles N counted from
        now (Monismith, Ogawa & Freeme 1975, TRR 537; the particulate arrays shake down to
        zero permanent strain after a few cycles, so real soils' accumulation is added)."""
        self.stage.set_permanent_law(a, b)

    def set_pore_pressures(self, u_a, u_w, chi):
        """Bishop's effective stress (Eq 5.1): the specimen carries σ' = σ − u_a + χ(u_a − u_w)."""
        if not (0 <= chi <= 1):
            raise InputError("chi", chi, "0 <= chi <= 1")
        self.stage.pore_shift = -float(u_a) + float(chi) * (float(u_a) - float(u_w))
        self.stage.solve_deviator(self.deviator_rest)

    def set_confining(self, sigma3) -> bool:
        """Change the confining pressure (hydrostatic increment, rest deviator kept); False if
        the specimen fails."""
        if not (np.isfinite(sigma3) and sigma3 >= 0):
            raise InputError("sigma3", sigma3, "a confining pressure >= 0 [Pa]")
        self.stage.sigma3 = float(sigma3)
        self.deviator_rest = self.loading.rest_deviator(self.sigma3, self.contact * self.area0)
        if not self.stage.solve_deviator(self.deviator_rest):
            self._fail(self.deviator_rest, None)
            return False
        return True

    def set_contact(self, contact) -> bool:
        """Seating (contact) deviator held during rest [Pa] (AASHTO T 307: 10 % of the
        maximum axial stress)."""
        self.contact = float(contact)
        return self.set_confining(self.sigma3)

    def regulator_for(self, deviator: float) -> float:
        """Regulator pressure [Pa] that adds a cyclic deviator stress [Pa] to the rest deviator."""
        return self.loading.regulator_for(deviator, self.sigma3, self.area0)

    def check_deviator(self, deviator: float) -> float:
        """``deviator`` [Pa] if the loading station can apply it as a cyclic deviator stress at
        the present confining pressure; an InputError naming ``deviator`` and the range
        otherwise (checked before anything is run or written: a regulator setting out of its
        range would otherwise stop the first cycle)."""
        top = self.loading.max_deviator(self.sigma3, self.area0)
        if not (np.isfinite(deviator) and 0.0 < deviator <= top):
            raise InputError("deviator", deviator, f"a cyclic deviator stress 0 < D <= {top:.6g} Pa (the most this "
                                                   "rig's regulator and ram can apply at this confining pressure)")
        return float(deviator)

    def advance(self, deviator, n=1) -> int:
        """Unrecorded cycles: only the specimen moves (peak deviator then rest), no instruments.
        Returns the number of cycles carried (fewer than n if the specimen failed)."""
        done = 0
        for _ in range(int(n)):
            if self.failed:
                break
            self.repetition += 1
            if not self.stage.solve_deviator(self.deviator_rest + deviator * self.area0):
                self._fail(self.deviator_rest + deviator * self.area0, None)
                break
            self.stage.solve_deviator(self.deviator_rest)
            self.stage.count_cycles(1)
            done += 1
        return done

    def use_surrogate(self, on: bool) -> bool:
        """A specimen with a surrogate (``specimen.dem.hybrid.DemWithSurrogate``) runs its surrogate
        (``on``) or itself on the next cycles; any other specimen is always itself.  False (and
        the rig failed) if the specimen could not be brought to the present stresses."""
        switch = getattr(self.specimen, "use_surrogate", None)
        if switch is None or self.failed or switch(bool(on)):
            return not self.failed
        self._fail(self.deviator_rest, None)
        return False

    def specimen_events(self) -> list:
        """The specimen's own events since the last call (``drain_events`` of a DEM specimen with a
        surrogate), with the present repetition as their step (a step of the specimen's own — the
        DEM servo's point index — kept as ``values["point"]``); [] for other specimens."""
        drain = getattr(self.specimen, "drain_events", None)
        if drain is None:
            return []
        return [replace(ev, step=self.repetition, values=ev.values if ev.step is None else {**ev.values, "point": ev.step})
                for ev in drain()]

    def jump(self, n):
        """Skip n cycles of a shaken-down specimen in closed form: the contact state repeats
        each cycle, so only the counters and the empirical permanent strain move."""
        n = int(n)
        self.repetition += n
        self.stage.count_cycles(n)

    def take_reading(self, label: str = "") -> Reading:
        """Burette water and air and the dial height now (between records), from the rig's
        stream ``"readings"`` of the current repetition."""
        return self.measurement.reading(self.strain(), self.repetition, stream(self.seed, self.repetition, "readings"),
                                        label)

    def excitation(self, channel: str, repetition: int, t) -> np.ndarray:
        """Bridge excitation [V] of a balance unit (``"load"`` or ``"deflection"``) at the times t
        [s] of a recorded cycle (the drift on a fixed grid from the unit's own stream)."""
        return self.measurement.excitation(channel, self.seed, repetition, t)

    #: the soil of the virtual specimen: the caliche gravel of report 99-1 Ch. IV (records.CALICHE_GRAVEL)
    SOIL = CALICHE_GRAVEL

    def specimen_block(self) -> Specimen:
        """The specimen block of a record: dimensions and the dry mass of the soil (SOIL)."""
        soil = self.SOIL
        return Specimen(height=self.height0, diameter=self.spec.params["cell"].specimen_diameter,
                        dry_mass=soil.dry_density * self.volume0,
                        description=f"virtual particulate specimen ({type(self.specimen).__name__}); soil data of "
                                    "report 99-1 Ch. IV: 135.4 pcf dry at w = 6.8 %, Gs = 2.653")

    def operator_sheet(self, confining=None) -> OperatorSheet:
        """The operator's data sheet of this rig (``virtual_lab.records.OperatorSheet``): the cell's
        piston corrections and its static compliance as the rig file gives them (an ideal cell:
        none), the confining pressure ``confining`` [Pa] (a number, one per recorded cycle or
        {cycle label: σ3}; None: the rig's present σ3), the soil constants and the dry mass."""
        cell = self.spec.params["cell"]
        if self.spec.fidelity["cell"] == "ideal":
            cell_md = {"piston area [m^2]": 0.0, "source": "ideal cell: no piston corrections"}
            comp_md = {"model": "none", "source": "ideal cell"}
        else:  # the nominal values; the concrete-cylinder calibration of Ch V measures the static part only
            cell_md = {"piston diameter [m]": cell.piston_diameter, "piston head weight [N]": cell.piston_head_weight,
                       "friction force [N]": cell.friction_force,
                       "friction per pressure [N/Pa]": cell.friction_per_pressure, "source": "rig file, nominal values"}
            comp_md = {"model": "seating", "compliance [m/N]": cell.frame_compliance,
                       "seating [m]": cell.seating_deflection, "seating force [N]": cell.seating_force,
                       "source": "static calibration (concrete cylinder)"}
        return OperatorSheet(cell=CellCalibration.from_mapping(cell_md), compliance=CellCompliance.from_mapping(comp_md),
                             confining=self.sigma3 if confining is None else confining,
                             specific_gravity=self.SOIL.specific_gravity, water_content=self.SOIL.water_content,
                             dry_mass=self.specimen_block().dry_mass, source=f"virtual rig {self.spec.name}")

    # ------------------------------------------------------------------ one cycle
    def load_cycle(self, deviator, on_time=None, off_time=None, shape="square") -> LoadHistory:
        """The loading chain of the next cycle: its :class:`LoadHistory` (the specimen moves on; a
        failure marks the rig failed).  :meth:`record_cycle` adds the measurement chain."""
        if self.failed:
            raise InputError("specimen", "failed", "a specimen that has not failed")
        if not (np.isfinite(deviator) and deviator >= 0):
            raise InputError("deviator", deviator, "a cyclic deviator stress >= 0 [Pa]")
        on_t = self.on_time if on_time is None else float(on_time)
        period = self.period if off_time is None else on_t + float(off_time)
        if period < PULSE_START + on_t + 0.2 or on_t <= 0:
            raise InputError("timing", (on_t, period - on_t), f"on > 0 and on + off >= on + {PULSE_START + 0.2:g} s")
        self.repetition += 1
        history = self.loading.run(self.stage, self.repetition, deviator, rest=self.deviator_rest,
                                   contact_force=self.contact * self.area0, on_time=on_t, period=period, shape=shape,
                                   rng=stream(self.seed, self.repetition, "timer"))
        if history.failed:
            self.failed = True
            self.events.append(history.events[-1])  # the failure first, then the cycle's other events
            self.events.extend(e for e in history.events if e not in self.events)
        return history

    def record_cycle(self, deviator, record=True, on_time=None, off_time=None, shape="square", label=None) -> CycleResult:
        """Run one cycle with cyclic deviator ``deviator`` [Pa] (above the rest/contact
        deviator) through the whole chain.  ``shape="haversine"`` drives the ram with a
        servo-controlled haversine force (AASHTO T 307) instead of the cam and valve;
        ``record=False`` runs the loading chain only."""
        history = self.load_cycle(deviator, on_time, off_time, shape)
        rep, events = history.repetition, list(history.events)
        if history.failed:
            return CycleResult(rep, None, None, None, events, failed=True, peak_deviator=history.peak_deviator)
        if not record:
            return CycleResult(rep, None, None, None, events, peak_deviator=history.peak_deviator,
                               strain=history.strain_after)
        measured = self.measurement.measure(history, self.seed, label)
        events.extend(measured.events)
        self.events.extend(events)
        return CycleResult(rep, measured.cycle, measured.truth, measured.reading, events,
                           peak_deviator=history.peak_deviator, strain=history.strain_after)
