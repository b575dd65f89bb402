"""The person (or digitiser) who reads the oscillograph paper.

Model
-----
The reader measures each trace's distance from its zero line at chosen places along the
paper and writes it down to a reading resolution ``q`` [m] (0.01 in by default)::

    reading places : the timing lines (times t_k of the record), or every ``pitch`` [m]
                     along the paper from the record start: x_j = j pitch, t_j = t[0] + x_j / v
    true position  : p(t_j), linear between the recorded samples        [m from the ref. edge]
    read position  : p_r = clip(p(t_j) + e_j, 0, W),  e_j ~ Normal(0, sigma^2)  [m]
    counts         : n_j = rint((p_r - z) / q)                           (integer)
    reading        : z + n_j q                                           [m from the ref. edge]
    deflection     : n_j q                                               [m from the zero line]

with z the trace's zero position, v the paper speed and W the paper width. With no reader
error (sigma = 0) every reading is a whole number of resolution steps from the zero line and
within q/2 of the true position (round-half-to-even at exact halves). The reader's error
``e_j`` is drawn from a seeded ``numpy.random.Generator``, channel by channel in ascending
channel order, then in reading order: the same seed gives bit-identical readings.

A reading is flagged ``off_paper`` where the trace lies on a paper edge (it was clipped, or
the spot just touched the edge): the true value is unknown there. (A record made at the
"ideal" fidelity has an unbounded paper: nothing is clipped or flagged.)

The reader reads the trace centre; the trace width is not modelled as a source of error
(it is of the order of the resolution). Time is read without error: the timing lines are
counted, and a pitch along the paper is laid off exactly.

:class:`IdealReader` is the null version: it reads every recorded sample exactly (no
resolution, no error).

Default values
--------------
``resolution = 0.01 in = 0.254 mm``: the reading resolution the project's issue for this
model specifies (a scale read to hundredths of an inch). ``error_sigma = 0`` (reader error switched off unless asked for).
``pitch = None``: read at the timing lines.

References
----------
- TTI Research Report 99-1 (1966), ch. IV "Measuring system" and Figure 4.10: the
  load-deflection oscillographs were read and the readings reduced on an IBM 7094.
- E. O. Doebelin, *Measurement Systems: Application and Design*, 4th ed., McGraw-Hill,
  1990, ch. 3 (resolution, readability, quantisation as a uniform error of +-q/2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.hardware.validation import as_generator, check_ranges
from virtual_lab.hardware.visicorder import INCH, PaperRecord

__all__ = ["ReaderParams", "ReadTrace", "Reader", "IdealReader"]


@dataclass(frozen=True)
class ReaderParams:
    """How the paper is read (SI units).

    resolution  : reading resolution q, the step readings are rounded to [m]
    error_sigma : standard deviation of the reader's (normal) error per reading [m]
    pitch       : distance between readings along the paper [m]; None reads at the
                  timing lines
    """

    resolution: float = 0.01 * INCH
    error_sigma: float = 0.0
    pitch: float | None = None

    UNITS: ClassVar[dict[str, str]] = {"resolution": "m", "error_sigma": "m", "pitch": "m"}
    RANGES: ClassVar[dict[str, tuple[float | None, float | None]]] = {
        "resolution": (1.0e-7, 1.0e-2),
        "error_sigma": (0.0, 1.0e-2),
        "pitch": (1.0e-5, 1.0),
    }

    def __post_init__(self) -> None:
        check_ranges(self)


@dataclass(frozen=True)
class ReadTrace:
    """The readings of one channel.

    channel    : channel number
    time       : times of the readings [s]
    along      : places of the readings along the paper from the record start [m]
    position   : readings, from the paper's reference edge [m]
    deflection : readings from the trace's zero line [m]
    counts     : readings in resolution steps from the zero line (int64), or None for an
                 ideal reading
    off_paper  : True where the trace lay on a paper edge (value unknown)
    resolution : reading resolution [m] (0.0 for an ideal reading)
    """

    channel: int
    time: np.ndarray
    along: np.ndarray
    position: np.ndarray
    deflection: np.ndarray
    counts: np.ndarray | None
    off_paper: np.ndarray
    resolution: float


def _check_record(record: Any) -> None:
    if not isinstance(record, PaperRecord):
        raise InputError("record", type(record).__name__, "a PaperRecord")


def _select_channels(record: PaperRecord, channels: Any) -> tuple[int, ...]:
    if channels is None:
        return record.channels
    out = []
    for c in channels:
        if c not in record.traces:
            raise InputError("channels", c, f"recorded channels {record.channels}")
        out.append(int(c))
    return tuple(sorted(set(out)))


class Reader:
    """Reads a :class:`PaperRecord` at the timing lines or at a pitch along the paper.

    params : :class:`ReaderParams` (default: 0.01-in resolution, no error, at timing lines);
             or give the fields as keyword arguments.
    """

    def __init__(self, params: ReaderParams | None = None, **fields_: Any):
        if params is not None and fields_:
            raise InputError("params", params, "either a ReaderParams or field keywords, not both")
        if params is None:
            unknown = set(fields_) - {"resolution", "error_sigma", "pitch"}
            if unknown:
                name = sorted(unknown)[0]
                raise InputError(name, fields_[name], "a ReaderParams field")
            params = ReaderParams(**fields_)
        if not isinstance(params, ReaderParams):
            raise InputError("params", params, "a ReaderParams")
        self.params = params

    def __repr__(self) -> str:
        return f"Reader({self.params!r})"

    def reading_times(self, record: PaperRecord) -> np.ndarray:
        """Times [s] at which the paper is read: timing lines, or every pitch along the paper."""
        _check_record(record)
        if self.params.pitch is None:
            return np.asarray(record.timing_lines, dtype=float)
        n = int(np.floor(record.paper_length / self.params.pitch * (1.0 + 1e-12)))
        along = np.arange(n + 1) * self.params.pitch
        return np.minimum(record.time[0] + along / record.paper_speed, record.time[-1])

    def read(self, record: PaperRecord, *, rng: Any = None, channels: Any = None) -> dict[int, ReadTrace]:
        """Read the traces; returns channel -> :class:`ReadTrace`.

        ``rng`` : numpy Generator or integer seed, needed when ``error_sigma > 0``.
        ``channels`` : channel numbers to read (default: all recorded channels).
        """
        _check_record(record)
        p = self.params
        numbers = _select_channels(record, channels)
        gen = as_generator(rng, needed_for="the reader error, error_sigma > 0") if p.error_sigma > 0.0 else None
        times = self.reading_times(record)
        along = record.paper_speed * (times - record.time[0])
        width = record.paper_width
        bounded = record.fidelity != "ideal"  # an ideal record has an unbounded paper
        out: dict[int, ReadTrace] = {}
        for number in numbers:
            true = np.interp(times, record.time, record.traces[number])
            seen = true if gen is None else true + gen.normal(0.0, p.error_sigma, size=true.shape)
            if bounded:
                on_edge = (true <= 0.0) | (true >= width)
                seen = np.clip(seen, 0.0, width)  # nobody reads beyond the paper edge
            else:
                on_edge = np.zeros(true.shape, dtype=bool)
            zero = record.zero_positions[number]
            counts = np.rint((seen - zero) / p.resolution).astype(np.int64)
            deflection = counts * p.resolution
            out[number] = ReadTrace(
                channel=number, time=times.copy(), along=along.copy(), position=zero + deflection,
                deflection=deflection, counts=counts, off_paper=on_edge, resolution=p.resolution,
            )
        return out


class IdealReader:
    """Null reader: every recorded sample, exactly (no resolution, no reader error).

    params : accepted (the interface of :class:`Reader`) and kept; an ideal reader uses none.
    """

    def __init__(self, params: ReaderParams | None = None):
        if params is not None and not isinstance(params, ReaderParams):
            raise InputError("params", params, "a ReaderParams or None")
        self.params = params

    def __repr__(self) -> str:
        return "IdealReader()"

    def reading_times(self, record: PaperRecord) -> np.ndarray:
        """The record's sample times [s]."""
        _check_record(record)
        return record.time.copy()

    def read(self, record: PaperRecord, *, rng: Any = None, channels: Any = None) -> dict[int, ReadTrace]:
        """Read every sample exactly; ``rng`` is accepted and ignored."""
        _check_record(record)
        numbers = _select_channels(record, channels)
        out: dict[int, ReadTrace] = {}
        for number in numbers:
            pos = record.traces[number].copy()
            out[number] = ReadTrace(
                channel=number, time=record.time.copy(), along=record.along.copy(), position=pos,
                deflection=pos - record.zero_positions[number], counts=None,
                off_paper=(pos <= 0.0) | (pos >= record.paper_width) if record.fidelity != "ideal"
                else np.zeros(pos.shape, dtype=bool),
                resolution=0.0,
            )
        return out


#: the reader's versions (virtual_lab.hardware.registry)
VERSIONS = {"full": Reader, "ideal": IdealReader}
