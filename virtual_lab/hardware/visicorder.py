"""Light-beam recording oscillograph (Honeywell Model 1508 Visicorder): galvanometers to paper.

Model
-----
Each channel ``c`` has a galvanometer (:mod:`virtual_lab.hardware.galvanometer`), a trace zero
position ``z_c`` [m] measured across the paper from its reference edge, and a trace width
[m]. The light spot of channel c lies at::

    p_c(t) = z_c + y_c(t)            [m], y_c = galvanometer deflection for the input u_c [V]

The paper moves past the spots at the paper speed ``v`` [m/s], so a time t is written at the
distance ``x = v (t - t[0])`` [m] along the paper from the start of the record. Timing lines
are flashed across the paper every ``dT`` = 0.01 s or 0.1 s (selectable) at the times
``t_k = phase + k dT`` (k integer; every tenth line is a heavy line); the timing-line
generator runs free, so ``phase`` [s] sets where the lines fall relative to t = 0.

Deflection limits: the spot can only be written between the paper edges 0 and W (the paper
width). Where ``p_c`` leaves ``[0, W]`` the written trace is clipped to the edge (never NaN)
and one ``Event(kind="trace_off_paper")`` is reported per excursion, with the time at which
the spot crossed the edge (linear interpolation between samples), the index of the first
sample off the paper, and ``values = {"channel", "position" (the edge [m]), "edge"
("lower"/"upper"), "peak_position" (furthest unclipped position in the excursion [m]),
"end_time" (last sample off the paper [s])}``.

Fidelities (``fidelity=``): ``"full"`` (galvanometer dynamics, clipping), ``"static"``
(galvanometers at their static gain, clipping), ``"ideal"`` (null version: ideal
galvanometers and an unbounded paper: no clipping, no events). An
:class:`~virtual_lab.hardware.galvanometer.IdealGalvanometer` channel is ideal at every
fidelity. ``galvanometer_fidelity=`` (``"full"``, ``"static"`` or ``"ideal"``) sets the
galvanometers' response on its own: the record's fidelity then governs the paper only
(``"ideal"``: unbounded, otherwise clipped at the edges), so an ideal paper can carry the
galvanometers' full dynamics; ``galvanometer_fidelity="own"``: each galvanometer responds at
its own fidelity.  The rig builds its paper from :data:`VERSIONS` (``"full"`` bounded, ``"ideal"``
unbounded, galvanometers at their own fidelity) and adds its channels with
:meth:`Visicorder.with_channels`.

Not modelled: paper-speed error and jitter (the paper speed is exact), paper shrinkage in
developing, timing-line width, trace-to-trace optical crosstalk, the trace width's effect
on reading (the reader reads the trace centre; the width is carried in the record).

Values (Model 1508)
-------------------
Channels: up to 24 (report 99-1, p. 44). More is an ``InputError``.
Paper width 8 in (0.2032 m): assumed; the Model 1508 is quoted as an 8-inch-record machine,
not confirmed here from a Honeywell manual.
Paper speeds: the steps in :data:`PAPER_SPEEDS` (0.1 to 100 in/s in a 1-2.5-5 sequence):
assumed, typical of Visicorders of the period; the 1508's exact steps are not confirmed.
Default paper speed 10 in/s (0.254 m/s): assumed, so that the 0.2-s load pulse spans 2 in of
paper and the 0.01-s timing lines are 0.1 in apart.
Timing lines every 0.01 s or 0.1 s (the two intervals the project's issue asks for; the
1508 may offer more).
Trace width 0.010 in (0.254 mm): assumed.

References
----------
- TTI Research Report 99-1 (1966), ch. IV "Measuring system", p. 44, Figure 4.9 (Honeywell
  Visicorder and related instrumentation) and Figure 4.10 (a typical load-deflection
  oscillograph).
- Honeywell Inc., Test Instruments Division: Model 1508 Visicorder oscillograph, operating
  manual (paper width, speeds, timing lines).
- E. O. Doebelin, *Measurement Systems: Application and Design*, 4th ed., McGraw-Hill,
  1990, sec. 10.2 (light-beam oscillographs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.events import Event
from virtual_lab.hardware.galvanometer import MODES, Galvanometer, IdealGalvanometer, check_uniform_time
from virtual_lab.hardware.validation import all_finite, check_ranges, parameters_of

__all__ = [
    "MAX_CHANNELS",
    "INCH",
    "PAPER_SPEEDS",
    "TIMING_LINE_INTERVALS",
    "Channel",
    "VisicorderParams",
    "PaperRecord",
    "Visicorder",
]

INCH = 0.0254  # [m]
MAX_CHANNELS = 24
#: selectable paper speeds [m/s] (assumed steps, see the module docstring)
PAPER_SPEEDS = tuple(v * INCH for v in (0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 25.0, 50.0, 100.0))
#: selectable timing-line intervals [s]
TIMING_LINE_INTERVALS = (0.01, 0.1)
#: every HEAVY_LINE_EVERY-th timing line is heavy
HEAVY_LINE_EVERY = 10

_STEP_RTOL = 1e-9
#: ``galvanometer_fidelity`` that leaves each galvanometer at its own fidelity
OWN = "own"


def _in_steps(value: float, steps: tuple[float, ...]) -> bool:
    return any(abs(value - s) <= _STEP_RTOL * s for s in steps)


@dataclass(frozen=True)
class VisicorderParams:
    """Oscillograph settings (SI units).

    paper_width          : recording width of the paper, reference edge to far edge [m]
    paper_speed          : paper speed [m/s], one of :data:`PAPER_SPEEDS`
    timing_line_interval : time between timing lines [s], one of :data:`TIMING_LINE_INTERVALS`
    timing_line_phase    : time of the timing line at or after t = 0 [s], in
                           [0, timing_line_interval)
    """

    paper_width: float = 8.0 * INCH
    paper_speed: float = 10.0 * INCH
    timing_line_interval: float = 0.01
    timing_line_phase: float = 0.0

    UNITS: ClassVar[dict[str, str]] = {
        "paper_width": "m",
        "paper_speed": "m/s",
        "timing_line_interval": "s",
        "timing_line_phase": "s",
    }
    RANGES: ClassVar[dict[str, tuple[float | None, float | None]]] = {
        "paper_width": (0.01, 0.5),
        "paper_speed": (min(PAPER_SPEEDS), max(PAPER_SPEEDS)),
        "timing_line_interval": (min(TIMING_LINE_INTERVALS), max(TIMING_LINE_INTERVALS)),
        "timing_line_phase": (0.0, max(TIMING_LINE_INTERVALS)),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if not _in_steps(self.paper_speed, PAPER_SPEEDS):
            raise InputError("paper_speed", self.paper_speed,
                             "one of the selectable speeds " + ", ".join(f"{s:.6g}" for s in PAPER_SPEEDS) + " m/s")
        if not _in_steps(self.timing_line_interval, TIMING_LINE_INTERVALS):
            raise InputError("timing_line_interval", self.timing_line_interval,
                             f"one of {TIMING_LINE_INTERVALS} s")
        if self.timing_line_phase >= self.timing_line_interval:
            raise InputError("timing_line_phase", self.timing_line_phase,
                             f"[0, {self.timing_line_interval}) s (less than timing_line_interval)")


@dataclass(frozen=True)
class Channel:
    """One recorder channel.

    galvanometer  : a :class:`Galvanometer` or :class:`IdealGalvanometer`
    zero_position : trace position at zero deflection, from the paper's reference edge [m]
    trace_width   : width of the written trace [m]
    name          : label, e.g. ``"load"`` or ``"deflection"``
    """

    galvanometer: Galvanometer | IdealGalvanometer = field(default_factory=Galvanometer)
    zero_position: float = 4.0 * INCH
    trace_width: float = 0.010 * INCH
    name: str = ""

    UNITS: ClassVar[dict[str, str]] = {"zero_position": "m", "trace_width": "m"}
    RANGES: ClassVar[dict[str, tuple[float | None, float | None]]] = {
        "zero_position": (0.0, VisicorderParams.RANGES["paper_width"][1]),
        "trace_width": (1.0e-5, 5.0e-3),
    }

    def __post_init__(self) -> None:
        if not isinstance(self.galvanometer, (Galvanometer, IdealGalvanometer)):
            raise InputError("galvanometer", self.galvanometer, "a Galvanometer or IdealGalvanometer")
        check_ranges(self)
        if not isinstance(self.name, str):
            raise InputError("name", self.name, "a string")


@dataclass(frozen=True)
class PaperRecord:
    """What the oscillograph wrote on the paper during one recording.

    time                 : sample times [s], shape (n,)
    along                : distance along the paper from the start of the record [m], (n,)
    traces               : channel -> trace position from the reference edge [m], (n,),
                           clipped to [0, paper_width] (except at fidelity "ideal")
    off_paper            : channel -> True where the spot was off the paper, (n,)
    zero_positions       : channel -> trace zero position [m]
    trace_widths         : channel -> trace width [m]
    channel_names        : channel -> name
    timing_lines         : times of the timing lines within [time[0], time[-1]] [s]
    timing_line_heavy    : True for the heavy (every tenth) timing lines
    paper_speed          : [m/s]
    paper_width          : [m]
    timing_line_interval : [s]
    events               : ``trace_off_paper`` events, in time order
    fidelity             : fidelity the record was made at
    """

    time: np.ndarray
    along: np.ndarray
    traces: dict[int, np.ndarray]
    off_paper: dict[int, np.ndarray]
    zero_positions: dict[int, float]
    trace_widths: dict[int, float]
    channel_names: dict[int, str]
    timing_lines: np.ndarray
    timing_line_heavy: np.ndarray
    paper_speed: float
    paper_width: float
    timing_line_interval: float
    events: list[Event]
    fidelity: str

    @property
    def channels(self) -> tuple[int, ...]:
        """Recorded channel numbers, ascending."""
        return tuple(sorted(self.traces))

    @property
    def paper_length(self) -> float:
        """Paper used by the record [m]."""
        return float(self.along[-1])

    @property
    def timing_line_positions(self) -> np.ndarray:
        """Distance of each timing line along the paper from the record start [m]."""
        return self.paper_speed * (self.timing_lines - self.time[0])

    def deflection(self, channel: int) -> np.ndarray:
        """Trace deflection from its zero line [m]."""
        self._check_channel(channel)
        return self.traces[channel] - self.zero_positions[channel]

    def position_at(self, channel: int, times: Any) -> np.ndarray:
        """Trace position [m] at ``times`` [s] (linear between samples; within the record)."""
        self._check_channel(channel)
        times = np.asarray(times, dtype=float)
        if np.any(~np.isfinite(times)) or np.any(times < self.time[0]) or np.any(times > self.time[-1]):
            raise InputError("times", "times outside the record",
                             f"finite times in [{self.time[0]}, {self.time[-1]}] s")
        return np.interp(times, self.time, self.traces[channel])

    def _check_channel(self, channel: int) -> None:
        if channel not in self.traces:
            raise InputError("channel", channel, f"one of the recorded channels {self.channels}")


def _timing_lines(t0: float, t1: float, interval: float, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Timing-line times phase + k interval in [t0, t1] and their heavy flags."""
    eps = 1e-9
    k_lo = math.ceil((t0 - phase) / interval - eps)
    k_hi = math.floor((t1 - phase) / interval + eps)
    k = np.arange(k_lo, k_hi + 1, dtype=np.int64)
    times = phase + k * interval
    keep = (times >= t0 - eps * interval) & (times <= t1 + eps * interval)
    k, times = k[keep], times[keep]
    return np.clip(times, t0, t1), (k % HEAVY_LINE_EVERY) == 0


def _off_paper_events(channel: int, t: np.ndarray, pos: np.ndarray, width: float) -> tuple[np.ndarray, list[Event]]:
    """Off-paper mask and one event per excursion of ``pos`` outside [0, width]."""
    low = pos < 0.0
    high = pos > width
    off = low | high
    if not off.any():
        return off, []
    events: list[Event] = []
    for mask, edge_name, edge in ((low, "lower", 0.0), (high, "upper", width)):
        if not mask.any():
            continue
        d = np.diff(mask.astype(np.int8), prepend=np.int8(0), append=np.int8(0))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1) - 1
        for s, e in zip(starts, ends):
            if s == 0:
                crossing = float(t[0])
            else:
                p0, p1 = pos[s - 1], pos[s]
                frac = (edge - p0) / (p1 - p0)  # p0 inside, p1 outside: p1 != p0
                crossing = float(t[s - 1] + frac * (t[s] - t[s - 1]))
            seg = pos[s:e + 1]
            peak = float(seg.min() if edge_name == "lower" else seg.max())
            events.append(Event(
                kind="trace_off_paper", time=crossing, step=int(s),
                values={"channel": channel, "position": float(edge), "edge": edge_name,
                        "peak_position": peak, "end_time": float(t[e])},
                detail=f"channel {channel} spot beyond the {edge_name} paper edge; trace clipped to {edge:.6g} m",
            ))
    return off, events


class Visicorder:
    """A light-beam oscillograph with up to 24 channels.

    channels : mapping channel number (1..24) -> :class:`Channel`
    params   : :class:`VisicorderParams` (paper width and speed, timing lines)
    fidelity : default fidelity of :meth:`record`: ``"full"``, ``"static"`` or ``"ideal"``
    galvanometer_fidelity : fidelity of the galvanometers' response, independent of the paper's
               (``None``: the record's fidelity, for galvanometers and paper alike)
    """

    def __init__(self, channels: Mapping[int, Channel], params: VisicorderParams | None = None,
                 *, fidelity: str = "full", galvanometer_fidelity: str | None = None):
        self.params = parameters_of(VisicorderParams, params)
        if not isinstance(channels, Mapping):
            raise InputError("channels", channels, "a mapping channel number -> Channel")
        if len(channels) > MAX_CHANNELS:
            raise InputError("channels", f"{len(channels)} channels", f"at most {MAX_CHANNELS} channels")
        checked: dict[int, Channel] = {}
        for number, ch in channels.items():
            key = f"channels[{number!r}]"
            if isinstance(number, bool) or not isinstance(number, (int, np.integer)) \
                    or not 1 <= number <= MAX_CHANNELS:
                raise InputError(key, number, f"a channel number 1..{MAX_CHANNELS}")
            if not isinstance(ch, Channel):
                raise InputError(key, ch, "a Channel")
            if ch.zero_position > self.params.paper_width:
                raise InputError(f"{key}.zero_position", ch.zero_position,
                                 f"[0, {self.params.paper_width}] m (on the paper)")
            checked[int(number)] = ch
        self.channels: dict[int, Channel] = dict(sorted(checked.items()))
        if fidelity not in MODES:
            raise InputError("fidelity", fidelity, f"one of {MODES}")
        self.fidelity = fidelity
        if galvanometer_fidelity is not None and galvanometer_fidelity not in MODES + (OWN,):
            raise InputError("galvanometer_fidelity", galvanometer_fidelity, f"None, {OWN!r} or one of {MODES}")
        self.galvanometer_fidelity = galvanometer_fidelity

    def with_channels(self, channels: Mapping[int, Channel]) -> "Visicorder":
        """The same recorder (settings and fidelities) with these channels."""
        return Visicorder(channels, self.params, fidelity=self.fidelity, galvanometer_fidelity=self.galvanometer_fidelity)

    def __repr__(self) -> str:
        galvo = "" if self.galvanometer_fidelity is None else f", galvanometer_fidelity={self.galvanometer_fidelity!r}"
        return f"Visicorder({len(self.channels)} channels, {self.params!r}, fidelity={self.fidelity!r}{galvo})"

    def record(self, t: Any, inputs: Mapping[int, Any], *, fidelity: str | None = None,
               initial: Any = "steady") -> PaperRecord:
        """Record the source voltages ``inputs`` (channel -> volts at the times t [s]).

        ``t`` is uniformly sampled; each input has its shape. Channels without an input are
        not recorded. ``initial`` is passed to the galvanometers (``"steady"``: each at rest
        at its initial deflection). ``fidelity`` is the paper's, and the galvanometers' too
        unless the recorder has its own ``galvanometer_fidelity``. Returns a :class:`PaperRecord`.
        """
        fidelity = self.fidelity if fidelity is None else fidelity
        if fidelity not in MODES:
            raise InputError("fidelity", fidelity, f"one of {MODES}")
        galvo_fidelity = fidelity if self.galvanometer_fidelity is None else self.galvanometer_fidelity
        if galvo_fidelity == OWN:
            galvo_fidelity = None  # each galvanometer's own
        t, _ = check_uniform_time(t)
        if not isinstance(inputs, Mapping):
            raise InputError("inputs", inputs, "a mapping channel number -> volts array")
        volts: dict[int, np.ndarray] = {}
        for number, u in inputs.items():
            key = f"inputs[{number!r}]"
            if number not in self.channels:
                raise InputError(key, number, f"one of the configured channels {tuple(self.channels)}")
            u = np.asarray(u, dtype=float)
            if u.shape != t.shape:
                raise InputError(key, f"array of shape {u.shape}", f"an array of the shape of t {t.shape} [V]")
            if not all_finite(u):
                raise InputError(key, "array with NaN or inf", "finite voltages [V]")
            volts[int(number)] = u

        p = self.params
        traces: dict[int, np.ndarray] = {}
        off_paper: dict[int, np.ndarray] = {}
        events: list[Event] = []
        for number in sorted(volts):
            ch = self.channels[number]
            pos = ch.zero_position + ch.galvanometer.respond(t, volts[number], fidelity=galvo_fidelity, initial=initial)
            if fidelity == "ideal":
                off_paper[number] = np.zeros(t.shape, dtype=bool)
            else:
                off, ev = _off_paper_events(number, t, pos, p.paper_width)
                if ev:
                    pos = np.clip(pos, 0.0, p.paper_width)
                    events.extend(ev)
                off_paper[number] = off
            traces[number] = pos
        events.sort(key=lambda e: (e.time, e.values["channel"]))
        lines, heavy = _timing_lines(float(t[0]), float(t[-1]), p.timing_line_interval, p.timing_line_phase)
        return PaperRecord(
            time=t,
            along=p.paper_speed * (t - t[0]),
            traces=traces,
            off_paper=off_paper,
            zero_positions={n: self.channels[n].zero_position for n in traces},
            trace_widths={n: self.channels[n].trace_width for n in traces},
            channel_names={n: self.channels[n].name for n in traces},
            timing_lines=lines,
            timing_line_heavy=heavy,
            paper_speed=p.paper_speed,
            paper_width=p.paper_width,
            timing_line_interval=p.timing_line_interval,
            events=events,
            fidelity=fidelity,
        )


def _version(paper: str):
    def build(params: VisicorderParams | None = None) -> Visicorder:
        return Visicorder({}, params, fidelity=paper, galvanometer_fidelity=OWN)

    build.__name__ = build.__qualname__ = f"{paper}_visicorder"
    build.__doc__ = (f"A :class:`Visicorder` without channels, paper at fidelity {paper!r}, galvanometers at "
                     "their own fidelity (add the channels with ``with_channels``).")
    return build


#: the recorder's versions (virtual_lab.hardware.registry): a bounded paper or the null, unbounded one
VERSIONS = {"full": _version("full"), "ideal": _version("ideal")}
