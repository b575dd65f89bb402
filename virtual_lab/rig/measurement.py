"""The measurement chain: a :class:`~virtual_lab.rig.history.LoadHistory` → the record of the cycle.

::

    ram force (load cell on the piston) ─► load-cell bridge ─► balance unit ─┐
    head movement (specimen + cell compliance) ─► deflection bridge ─► balance unit ─┤ excitation, balance,
                                                                                     │ shunt-calibration step
    galvanometers ─► paper (timing lines, edges) ─► reader ─► CycleRecord (+ TruthCycle at the readings)
    burette (volume change) and dial (height) after the cycle ─► Reading

Each bridge is balanced with its transducer unloaded (no ram force, the head at its seated
position), so a seating load shows on the trace; the shunt-calibration step sits in the middle
fifth of the rest period (:func:`shunt_window`).  The noise of a cycle comes from the streams of
``virtual_lab.rig.history.STREAMS``: the reader, the burette, and one stream per balance unit for
its excitation drift, drawn on the fixed grid ``hardware.bridge_balance.DRIFT_GRID_STEP`` (the
same drift whatever the internal rate, neither unit's draws shifting the other's).

:meth:`MeasurementChain.channels` is the operator's calibration sheet: the nominal static
sensitivities of the chain.  Build a chain with :meth:`MeasurementChain.from_spec` (components at
the spec's versions, ``virtual_lab.hardware.registry``), or give it components.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..events import Event
from ..hardware.bridge_balance import DRIFT_GRID_STEP, BridgeBalanceUnit
from ..hardware.bridge_balance import _times as checked_times
from ..hardware.visicorder import Channel as PaperChannel
from ..records import Calibration, Channel, CycleRecord, Reading, TruthCycle
from ..records import Galvanometer as GalvoInfo
from ..records import make_flag
from . import _chain_kernels as CK
from .history import LoadHistory, stream
from .rigfile import build_components

CHANNELS = ("load", "deflection")
#: components of the measurement chain, in its order (the rig-file tables they are built from)
TABLES = ("load_cell", "deflection", "balance.load", "balance.deflection", "galvanometer.load",
          "galvanometer.deflection", "visicorder", "reader", "burette")
DESCRIPTIONS = {"load": "load cell on the ram piston (measures the ram force)",
                "deflection": "cantilever deflection transducer on the loading head"}


def shunt_window(pulse_end: float, period: float) -> tuple[float, float]:
    """Times [s] of the shunt-calibration step: the middle fifth of the rest period."""
    rest = period - pulse_end
    return pulse_end + 0.4 * rest, pulse_end + 0.6 * rest


@dataclass(frozen=True, eq=False)
class Measurement:
    """What the measurement chain made of one history: the cycle record, its truth at the
    readings, the burette and dial reading after the cycle, and the instruments' events."""

    cycle: CycleRecord
    truth: TruthCycle
    reading: Reading
    events: tuple[Event, ...] = field(default_factory=tuple)


class MeasurementChain:
    """Transducers, balance units, galvanometers, paper, reader, burette and dial.

    parts  : table -> component for every table of :data:`TABLES` (the visicorder without channels)
    traces : ``"load"``/``"deflection"`` -> TraceParams (zero position and width on the paper)
    """

    def __init__(self, parts: dict, traces: dict, height0: float, volume0: float):
        missing = [t for t in TABLES if t not in parts]
        if missing:
            raise InputError("parts", missing[0], "a component for every table of " + ", ".join(TABLES))
        self.transducers = {"load": parts["load_cell"], "deflection": parts["deflection"]}
        self.balance = {c: parts[f"balance.{c}"] for c in CHANNELS}
        self.galvanometers = {c: parts[f"galvanometer.{c}"] for c in CHANNELS}
        self.traces = dict(traces)
        self.paper = parts["visicorder"].with_channels(
            {i + 1: PaperChannel(self.galvanometers[c], traces[c].zero_position, traces[c].trace_width, c)
             for i, c in enumerate(CHANNELS)})
        self.reader = parts["reader"]
        self.burette = parts["burette"]
        self.height0 = float(height0)
        self.volume0 = float(volume0)

    @classmethod
    def from_spec(cls, spec) -> "MeasurementChain":
        """The chain of a rig spec (``virtual_lab.rig.rigfile.RigSpec``), each component at the
        spec's version."""
        parts = build_components(spec, TABLES)
        cell = spec.params["cell"]
        area0 = np.pi * cell.specimen_diameter**2 / 4.0
        return cls(parts, {c: spec.params[f"trace.{c}"] for c in CHANNELS}, cell.specimen_height,
                   area0 * cell.specimen_height)

    # ------------------------------------------------------------------ the calibration sheet
    @functools.cached_property
    def channels(self) -> dict[str, Channel]:
        """The calibration sheet an operator holds: nominal static sensitivities of each channel."""
        out = {}
        for c, qty in (("load", "force"), ("deflection", "displacement")):
            tr, bal, galvo = self.transducers[c], self.balance[c], self.galvanometers[c]
            exc = bal.params.nominal_excitation
            sens = float(tr.ratio_sensitivity()) * exc / bal.params.attenuation * float(galvo.gain)
            step = float(bal.calibration_step_voltage(tr.bridge, exc)) * float(galvo.gain)
            equiv = float(bal.equivalent_measurand(tr))
            gp = galvo.params
            cal = Calibration(sensitivity=abs(sens), zero_offset=self.traces[c].zero_position,
                              shunt_value=abs(equiv), shunt_step=abs(step), excitation=exc,
                              note="nominal static calibration of the virtual rig")
            if sens < 0:
                raise InputError(f"{c}.sensitivity", sens, "a positive trace sensitivity (check the bridge wiring)")
            out[c] = Channel(c, qty, cal, GalvoInfo(f"virtual {gp.natural_frequency:g} Hz", gp.natural_frequency,
                                                    gp.damping_ratio), description=DESCRIPTIONS[c])
        return out

    @functools.cached_property
    def _unloaded_ratio(self) -> dict[str, float]:
        """Each transducer's output ratio unloaded [V/V], what its unit is balanced against."""
        return {c: float(np.asarray(tr.ratio(np.zeros(1)), float)[0]) for c, tr in self.transducers.items()}

    # ------------------------------------------------------------------ the chain
    def _balance(self, channel: str):
        """The balance unit's setting against its transducer's unloaded ratio, and its events:
        the same every cycle, so remembered when there are no events (a unit out of range
        reports afresh each cycle)."""
        memo = self.__dict__.setdefault("_balance_memo", {})
        bal = self.balance[channel]
        hit = memo.get(channel)
        if hit is not None and hit[0] is bal.params:
            return hit[1], []
        setting, evs = bal.balance(self._unloaded_ratio[channel])
        if not evs:
            memo[channel] = (bal.params, setting)
        return setting, evs

    def _signal(self, channel: str, ratio, exc, setting, t, sh0: float, sh1: float) -> np.ndarray:
        """The galvanometer's input [V]: the unit's output with the shunt-calibration step in
        [sh0, sh1) (``BridgeBalanceUnit.output`` then ``add_calibration_step``), in one compiled
        pass (:func:`_chain_kernels.channel_signal`) for the full unit on arrays of the cycle."""
        bal, tr = self.balance[channel], self.transducers[channel]
        if (type(bal) is BridgeBalanceUnit and isinstance(exc, np.ndarray) and ratio.shape == t.shape == exc.shape
                and ratio.ndim == 1 and math.isfinite(sh0) and math.isfinite(sh1) and sh1 > sh0):
            out = CK.channel_signal(np.ascontiguousarray(ratio), np.ascontiguousarray(exc, dtype=float),
                                    float(setting), float(bal.params.attenuation),
                                    float(bal.calibration_ratio(tr.bridge)), checked_times(t), float(sh0), float(sh1))
            if out.size == t.size:
                return out
        u = np.asarray(bal.output(ratio, exc, setting), float)
        return bal.add_calibration_step(t, u, sh0, sh1, tr.bridge, exc)

    def excitation(self, channel: str, seed: int, repetition: int, t) -> np.ndarray:
        """Bridge excitation [V] of a balance unit at the times t [s] of a cycle: regulation error
        and the drift on the fixed grid of DRIFT_GRID_STEP from the unit's own stream."""
        rng = stream(seed, repetition, f"excitation.{channel}")
        return self.balance[channel].excitation(t, rng=rng, grid_step=DRIFT_GRID_STEP)

    def measure(self, history: LoadHistory, seed: int, label: str | None = None) -> Measurement:
        """The record of one cycle: traces as read, timing lines, flags, the truth at the
        readings, the reading after the cycle; the noise from ``seed`` (history.STREAMS)."""
        if history.failed:
            raise InputError("history", "failed", "the history of a cycle the specimen carried")
        rep, t = history.repetition, history.t
        events: list[Event] = []
        sh0, sh1 = shunt_window(history.pulse_off, history.period)
        volts = {}
        for c, measurand in (("load", history.ram_force), ("deflection", history.head_movement)):
            tr, bal = self.transducers[c], self.balance[c]
            exc = self.excitation(c, seed, rep, t)
            setting, evs = self._balance(c)
            events.extend(evs)
            volts[c] = self._signal(c, np.asarray(tr.ratio(measurand), float), exc, setting, t, sh0, sh1)
        paper = self.paper.record(t, {1: volts["load"], 2: volts["deflection"]})
        events.extend(paper.events)
        read = self.reader.read(paper, rng=stream(seed, rep, "reader"))
        rt = np.asarray(read[1].time, float)
        traces = {"load": np.asarray(read[1].position, float), "deflection": np.asarray(read[2].position, float)}
        flags = [make_flag("trace_off_paper", c, "the light spot left the paper during this cycle")
                 for i, c in enumerate(CHANNELS) if np.any(read[i + 1].off_paper)]
        cycle = CycleRecord(rep, rt, traces, np.asarray(paper.timing_lines, float), flags,
                            label=label if label is not None else f"repetition {rep}")
        idx = self.sample_index(history, rt)
        truth = TruthCycle(history.deviator_force[idx], history.sigma1[idx], history.sigma3[idx], history.eps1[idx],
                           history.eps3[idx], history.head_movement[idx])
        reading = self.reading(history.strain_after, rep, stream(seed, rep, "burette"), "after the cycle")
        return Measurement(cycle, truth, reading, tuple(events))

    @staticmethod
    def sample_index(history: LoadHistory, times) -> np.ndarray:
        """Index of the internal sample at each of the times [s] (the truth at the readings)."""
        return np.clip(np.round(np.asarray(times, float) * history.rate).astype(int), 0, history.t.size - 1)

    def reading(self, strain, repetition: int, rng, label: str = "") -> Reading:
        """Burette water and air and the dial height at the strain (ε1, ε3) [-]: the water the
        volume change ε_v V0 expelled, no air collected, the height H0 (1 − ε1)."""
        e1, e3 = strain
        water = float(self.burette.reading(self.volume0 * (e1 + 2 * e3), rng=rng))
        air = float(self.burette.reading(0.0, rng=rng, phase="air"))
        return Reading(repetition, burette_water=water, burette_air=air, dial_height=self.height0 * (1 - e1),
                       label=label)
