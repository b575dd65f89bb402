"""The dispatcher: executes a protocol's command stream (:mod:`.program`) on a rig.

One ``match`` over the command types (:meth:`Dispatcher.execute`).  The scene decisions are
made here, at the fidelity of :class:`~.scene.SceneFidelity`: an ``Advance`` is run cycle by
cycle, through the specimen only or through the hydraulic pulse, and jumped in closed form once
the specimen has shaken down; a ``Record`` runs the whole chain.  A specimen with a surrogate
(the DEM specimen, ``specimen.dem.hybrid``) runs itself on recorded cycles and its surrogate on
the unrecorded ones moved through the specimen only (``Rig.use_surrogate``).

Stop conditions (``StartLoading.stops``) are checked after every cycle or jump, once the
readings of that cycle are taken; the time limit before each.  A stop skips the cycles and
readings left in its run of cycles (up to the next command of another kind) and the protocol
goes on; a specimen failure ends the run.
"""

from __future__ import annotations

from enum import Enum

from ..events import Event
from .commands import (
    CYCLE_COMMANDS, Advance, Emit, FactorialSweep, Read, Record, SetConfining, SetContact, SetPermanentLaw,
    SetPorePressures, StartLoading, Stops, Wait,
)
from .scene import SceneFidelity, Shakedown, servo_events, servo_log
from .steps import PSI
from .summary import summarise


class Outcome(Enum):
    DONE = "done"
    STOPPED = "stopped"  # a stop condition: the run of cycles ends, the protocol goes on
    FAILED = "failed"  # the specimen failed: the run ends


class Dispatcher:
    """Runs ``program`` on ``rig`` (None for a protocol without rig commands), writing through
    ``sink`` (cycles and readings; see the engine)."""

    def __init__(self, program, rig, sink, scene: SceneFidelity, quiet=True, progress=None):
        self.program, self.rig, self.sink, self.scene = program, rig, sink, scene
        self.shakedown = Shakedown(scene)
        self.time = 0.0  # [s] simulated
        self.repetitions = 0
        self.rows, self.factorial_rows, self.all_events, self._pending = [], [], [], []
        self.status, self.reason = "success", ""
        self.stops, self.started = Stops(), 0.0
        self._check_due = False  # stop conditions to check once the last cycle's readings are taken
        self._reading_next = False  # the command after the current one is a Read
        self.progress = progress
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=summarise(program).repetitions, unit="rep", dynamic_ncols=True, leave=True)

    # --------------------------------------------------------------- bookkeeping
    def event(self, ev):
        self.all_events.append(ev)
        self._pending.append(ev)

    def pending_events(self):
        out, self._pending = self._pending, []
        return out

    def specimen_events(self):
        """The specimen's own events since the last call (a DEM servo point that did not converge,
        the DEM surrogate's extrapolations and refusals: ``Rig.specimen_events``)."""
        for ev in self.rig.specimen_events():
            self.event(ev)

    def tick(self, n, period):
        self.repetitions += n
        self.time += n * period
        if self.bar is not None:
            self.bar.update(n)
            self.bar.set_postfix_str(f"simulated {self.time / 86400:.2f} d")
        if self.progress is not None:
            self.progress(self.repetitions, self.time)

    def close_progress(self):
        if self.bar is not None:
            self.bar.close()

    # --------------------------------------------------------------- the stream
    def run(self):
        for block in self.program.steps:
            skipping = False
            commands = block.commands
            for i, command in enumerate(commands):
                # a recorded cycle and the reading right after it make one snapshot of the run file
                self._reading_next = i + 1 < len(commands) and isinstance(commands[i + 1], Read)
                if self._check_due and not isinstance(command, Read):
                    skipping = self._stopped_on_strain() or skipping
                if skipping and isinstance(command, CYCLE_COMMANDS):
                    continue
                outcome = self.execute(command)
                if outcome is Outcome.FAILED:
                    return
                skipping = outcome is Outcome.STOPPED
            if self._check_due:
                self._stopped_on_strain()

    def execute(self, command) -> Outcome:
        rig = self.rig
        match command:
            case SetConfining(sigma3=sigma3):
                return Outcome.DONE if rig.set_confining(sigma3) else self._failed()
            case SetContact(contact=contact):
                if contact == rig.contact or rig.set_contact(contact):
                    return Outcome.DONE
                return self._failed()
            case SetPermanentLaw(a=a, b=b):
                rig.set_permanent_law(a, b)
            case SetPorePressures(u_a=u_a, u_w=u_w, chi=chi):
                rig.set_pore_pressures(u_a, u_w, chi)
            case Emit(event=ev):
                self.event(ev)
            case Wait(seconds=seconds):
                self.time += seconds
            case StartLoading(stops=stops):
                self.stops, self.started = stops, self.time
                self.shakedown.reset()
            case Advance():
                return self.advance(command)
            case Record():
                return self.record(command)
            case Read(label=label):
                self.sink.reading(rig.take_reading(label), self.pending_events())
            case FactorialSweep():
                self.factorial(command)
            case _:
                raise TypeError(f"not a protocol command: {command!r}")
        return Outcome.DONE

    # --------------------------------------------------------------- load cycles
    def _fits(self, n, period) -> int:
        return self.stops.cycles_within(n, self.time - self.started, period)

    def _cycle(self, pulse) -> bool:
        """One unrecorded cycle at the scene's fidelity; False if the specimen failed.  A specimen
        with a surrogate (the DEM) runs it where unrecorded cycles move the specimen only."""
        try:
            if not self.rig.use_surrogate(self.scene.specimen_only_unrecorded):
                return False
            if self.scene.specimen_only_unrecorded:
                return self.rig.advance(pulse.deviator, 1) == 1
            return not self.rig.record_cycle(pulse.deviator, record=False, on_time=pulse.on, off_time=pulse.off,
                                             shape=pulse.shape).failed
        finally:
            self.specimen_events()

    def advance(self, command: Advance) -> Outcome:
        pulse, done = command.pulse, 0
        while done < command.cycles:
            if self._check_due and self._stopped_on_strain():
                return Outcome.STOPPED
            if command.jumpable and self.scene.jump and self.shakedown.shaken_down:
                n = self._fits(command.cycles - done, pulse.period)
                if n <= 0:
                    return self._stop_time()
                self.rig.jump(n)
                self.tick(n, pulse.period)
                done += n
                self._check_due = True
                continue
            if self._fits(1, pulse.period) <= 0:
                return self._stop_time()
            ok = self._cycle(pulse)
            self.tick(1, pulse.period)
            if not ok:
                return self._failed()
            done += 1
            if command.jumpable:
                self.shakedown.observe(self.rig.state_key())
            self._check_due = True
        return Outcome.DONE

    def record(self, command: Record) -> Outcome:
        rig, pulse = self.rig, command.pulse
        if self._fits(1, pulse.period) <= 0:
            return self._stop_time()
        specimen = getattr(rig, "specimen", None)  # (a stand-in rig may have none)
        log = servo_log(specimen)
        mark = len(log) if log is not None else 0
        if not rig.use_surrogate(False):  # a recorded cycle runs the specimen itself
            self.specimen_events()
            self._pending += servo_events(specimen, mark, rig.repetition + 1, command.label)
            return self._failed()
        res = rig.record_cycle(pulse.deviator, on_time=pulse.on, off_time=pulse.off, shape=pulse.shape, label=command.label)
        for ev in res.events:
            self.event(ev)
        self.specimen_events()
        # the DEM servo's report of every point of the cycle, written with it (not in the summary's events)
        self._pending += servo_events(specimen, mark, rig.repetition, command.label)
        if res.failed:
            self.tick(1, pulse.period)
            return self._failed()
        if self.sink.cycle(res.cycle, res.truth, self.pending_events(), reading_follows=self._reading_next):
            self.rows.append({"repetition": res.repetition, "label": command.label,
                              "sigma3 [psi]": rig.sigma3 / PSI, "deviator peak [psi]": res.peak_deviator / PSI,
                              "eps1 after [%]": 100 * res.strain[0], "flags": ";".join(res.cycle.flags)})
        self.shakedown.reset()
        self.tick(1, pulse.period)
        self._check_due = True
        return Outcome.DONE

    # --------------------------------------------------------------- endings
    def _failed(self) -> Outcome:
        self.status = "failed"
        ev = self.rig.events[-1] if self.rig.events else None
        if ev is not None and ev not in self.all_events:
            self.event(ev)
        self.reason = "specimen failure" + (f" at sigma1 = {ev.values.get('sigma1', 0) / PSI:.3f} psi" if ev else "")
        return Outcome.FAILED

    def _stop_time(self) -> Outcome:
        """The maximum duration of a run of cycles: regular testing ends, the protocol goes on
        (the step-down follows 'the conclusion of regular testing', report Ch. IV)."""
        self.reason = f"maximum duration of a load step reached ({self.stops.duration / 86400:g} days)"
        self.event(Event("max_time", time=self.time, step=self.rig.repetition, values={"repetition": self.rig.repetition}))
        return Outcome.STOPPED

    def _stopped_on_strain(self) -> bool:
        self._check_due = False
        if self.stops.strain is None:
            return False
        e1 = self.rig.strain()[0]
        if e1 < self.stops.strain:
            return False
        self.reason = f"arbitrary failure: {100 * self.stops.strain:g} % strain reached"
        self.event(Event("arbitrary_failure", time=self.time, step=self.rig.repetition,
                         values={"repetition": self.rig.repetition, "eps1": e1}))
        self.sink.reading(self.rig.take_reading("arbitrary failure"), self.pending_events())
        return True

    # --------------------------------------------------------------- specimen only
    def factorial(self, sweep: FactorialSweep):
        (friction, poisson, modulus, sigma3), c = sweep.run()
        for p in range(c.P):
            for row in c.rows(p):
                self.factorial_rows.append({
                    "factorial": sweep.name, "friction": float(friction[p]), "poisson": float(poisson[p]),
                    "modulus [psi]": float(modulus[p] / PSI), "sigma3_0 [psi]": float(sigma3[p] / PSI),
                    "dsigma1 [psi]": row["dsigma1"] / PSI, "sigma1 [psi]": row["sigma1"] / PSI,
                    "sigma3 [psi]": row["sigma3"] / PSI, "eps1 [-]": row["eps1"], "eps3 [-]": row["eps3"],
                    "state": row["state"]})
            for ev in c.events[p]:
                self.event(Event(ev.kind, values={**ev.values, "set": p}, detail=f"factorial {sweep.label or sweep.array}"))
