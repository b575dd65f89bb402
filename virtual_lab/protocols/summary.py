"""``virtual-lab protocol show``: a dry interpretation of the command stream ``run`` executes.

:func:`summarise` walks the same :class:`~.program.Program` the dispatcher runs and adds up
what its commands take — simulated time, load repetitions, dynamic records, readings — with the
dispatcher's own rule for a run of cycles cut short by its duration
(:meth:`~.commands.Stops.cycles_within`).  What it cannot know without running: a stop on
strain and a specimen failure (both end cycles early), so its figures are those of a run that
meets neither; shakedown jumps change no count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .commands import Advance, Read, Record, StartLoading, Stops, Wait
from .program import Program, compile_protocol
from .steps import Protocol


@dataclass(frozen=True)
class StepSummary:
    line: int
    step: str
    detail: str
    duration: float = 0.0  # [s] simulated
    repetitions: int = 0  # load cycles
    recordings: int = 0
    readings: int = 0

    def row(self) -> dict[str, Any]:
        return {"line": self.line, "step": self.step, "duration [s]": self.duration, "repetitions": self.repetitions,
                "readings": self.readings, "recordings": self.recordings, "detail": self.detail}


@dataclass(frozen=True)
class Summary:
    steps: tuple[StepSummary, ...]

    @property
    def duration(self) -> float:  # [s]
        return sum(s.duration for s in self.steps)

    @property
    def repetitions(self) -> int:
        return sum(s.repetitions for s in self.steps)

    @property
    def recordings(self) -> int:
        return sum(s.recordings for s in self.steps)

    @property
    def readings(self) -> int:
        return sum(s.readings for s in self.steps)


class _Dry:
    """Counters of the dry run; a run of cycles stops taking cycles once its duration is spent."""

    def __init__(self):
        self.time = 0.0
        self.repetitions = self.recordings = self.readings = 0
        self.stops, self.started, self.spent = Stops(), 0.0, False

    def cycles(self, n, period):
        if self.spent:
            return 0
        k = max(self.stops.cycles_within(n, self.time - self.started, period), 0)
        self.spent = k < n
        self.time += k * period
        self.repetitions += k
        return k

    def execute(self, command):
        match command:
            case Wait(seconds=seconds):
                self.time += seconds
                self.spent = False
            case StartLoading(stops=stops):
                self.stops, self.started, self.spent = stops, self.time, False
            case Advance(cycles=n, pulse=pulse):
                self.cycles(n, pulse.period)
            case Record(pulse=pulse):
                self.recordings += self.cycles(1, pulse.period)
            case Read():
                self.readings += 0 if self.spent else 1
            case _:  # settings and sweeps take no simulated time; they end a spent run of cycles
                self.spent = False


def summarise(program: Program) -> Summary:
    """Duration, repetitions, records and readings of each step of ``program`` (module docstring)."""
    dry = _Dry()
    out = []
    for block in program.steps:
        before = (dry.time, dry.repetitions, dry.recordings, dry.readings)
        for command in block.commands:
            dry.execute(command)
        out.append(StepSummary(block.step.line, block.step.kind, block.step.describe(), dry.time - before[0],
                               dry.repetitions - before[1], dry.recordings - before[2], dry.readings - before[3]))
    return Summary(tuple(out))


def describe(protocol: Protocol) -> list[dict[str, Any]]:
    """One row per step: line, step, simulated duration [s], repetitions, readings, recordings,
    detail — the dry interpretation of the commands ``run`` executes, without running anything."""
    return [s.row() for s in summarise(compile_protocol(protocol)).steps]
