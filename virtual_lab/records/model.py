"""The record data model: one shape for synthetic and digitised real oscillograph records.

A record follows a document stream (Bluesky): a start block (configuration, versions, specimen),
channel descriptors (galvanometer and calibration sheet of each trace), one entry per recorded
cycle (paper traces against time, timing lines, flags), readings at scheduled repetitions,
physical events, a stop block (exit status) and, for synthetic records only, the ground truth.

All values are SI: paper positions [m], time [s], force [N], stress [Pa], volume [m^3], mass [kg].
Conversion from inches and pounds happens at the edges (``virtual_lab.records.digitised``).

Validation follows docs/conventions.md: invalid input raises
``virtual_lab.errors.InputError(field, value, allowed)``; no value is NaN or inf unless a flag
says why (a digitiser could not read part of a trace, a file held bad data).

References
----------
TTI Research Report 99-1 (1966), the oscillograph records of the repetitive triaxial test;
Bluesky event model (start / descriptor / event / stop documents).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.events import Event

if TYPE_CHECKING:
    import pandas as pd

#: Where a record comes from. ``truth`` is allowed only for ``"synthetic"``.
SOURCES = ("synthetic", "digitised")
#: Exit status of a finished run (the stop block). A record without a stop block did not finish.
EXIT_STATUSES = ("success", "failed", "aborted")
#: Measured quantity of a channel -> SI unit of that quantity.
QUANTITIES = {"force": "N", "displacement": "m", "pressure": "Pa"}
#: Flag kinds the readers add; other kinds (e.g. ``"trace_off_paper"``) may be set by a rig.
FLAG_MISSING_CHANNEL = "missing_channel"
FLAG_BAD_DATA = "bad_data"

_CHANNEL_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_RESERVED_NAMES = {"time", "cycle", "repetition", "label", "timing_line", "truth"}
_FLAG = re.compile(r"^(?P<kind>[A-Za-z0-9_]+):(?P<channel>[A-Za-z0-9_.]+): (?P<detail>.*)$", re.S)


# --------------------------------------------------------------------------- validation helpers

def _number(field_: str, value: Any, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, optional: bool = False) -> float | None:
    """A finite float within [lo, hi] (or (lo, hi] with ``lo_open``); None passes if optional."""
    if value is None and optional:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(field_, value, "a real number" + (" or None" if optional else ""))
    x = float(value)
    low = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
    high = "" if hi is None else f"<= {hi:g}"
    allowed = "a finite number" + (" " + " and ".join(s for s in (low, high) if s) if low or high else "")
    if not math.isfinite(x) or (lo is not None and (x <= lo if lo_open else x < lo)) or (
            hi is not None and x > hi):
        raise InputError(field_, value, allowed)
    return x


def _integer(field_: str, value: Any, *, lo: int | None = 0, optional: bool = False) -> int | None:
    if value is None and optional:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(field_, value, "an integer" + (f" >= {lo}" if lo is not None else ""))
    if lo is not None and value < lo:
        raise InputError(field_, value, f"an integer >= {lo}")
    return int(value)


def _text(field_: str, value: Any) -> str:
    if not isinstance(value, str):
        raise InputError(field_, value, "a string")
    return value


def _string_dict(field_: str, value: Any) -> dict[str, str]:
    if not isinstance(value, Mapping) or not all(
            isinstance(k, str) and k and isinstance(v, str) for k, v in value.items()):
        raise InputError(field_, value, "a dict of non-empty str keys to str values")
    return dict(value)


def _json_dict(field_: str, value: Any) -> dict[str, Any]:
    """A dict that survives JSON (the HDF5 form of free metadata and event values)."""
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise InputError(field_, value, "a dict with str keys")
    try:
        json.dumps(value, allow_nan=False, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise InputError(field_, value, f"JSON-serialisable values without NaN or inf ({exc})") from None
    return dict(value)


def _json_default(obj: Any) -> Any:
    """numpy scalars and arrays in metadata or event values become plain JSON numbers and lists."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def to_json(value: Any) -> str:
    """JSON text of metadata or event values as stored in record files."""
    return json.dumps(value, allow_nan=False, default=_json_default)


def _array(field_: str, value: Any) -> np.ndarray:
    """A read-only 1-D float64 copy of ``value``."""
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise InputError(field_, type(value).__name__, "a 1-D array of real numbers") from None
    if arr.ndim != 1:
        raise InputError(field_, f"array of shape {arr.shape}", "a 1-D array")
    arr.flags.writeable = False
    return arr


def arrays_identical(a: np.ndarray, b: np.ndarray) -> bool:
    """True when two arrays have the same dtype, shape and bytes (NaN payloads and -0.0 included)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _check_fields(obj: Any, prefix: str) -> None:
    """Validate numeric fields of a parameter-like dataclass from its ``RANGES``."""
    for name, (lo, hi) in obj.RANGES.items():
        value = _number(f"{prefix}{name}", getattr(obj, name), lo=lo, hi=hi,
                        lo_open=name in obj.OPEN_LOW, optional=name in obj.OPTIONAL)
        object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------- flags

def make_flag(kind: str, channel: str, detail: str) -> str:
    """A cycle flag ``"<kind>:<channel>: <detail>"``, e.g. ``"missing_channel:deflection: ..."``.

    ``channel`` is a channel name, ``"time"``, ``"timing_lines"`` or ``"truth.<field>"``.
    """
    return f"{kind}:{channel}: {detail}"


def parse_flag(flag: str) -> tuple[str, str, str] | None:
    """``(kind, channel, detail)`` of a flag made by :func:`make_flag`; None for free-text flags."""
    m = _FLAG.match(flag)
    return (m["kind"], m["channel"], m["detail"]) if m else None


# --------------------------------------------------------------------------- start block

@dataclass(frozen=True)
class Specimen:
    """Initial state of the specimen.

    height      : initial height [m]
    diameter    : initial diameter [m]
    dry_mass    : dry mass of the solids [kg]
    description : free text (material, grading, compaction)
    """

    height: float
    diameter: float
    dry_mass: float | None = None
    description: str = ""

    UNITS = {"height": "m", "diameter": "m", "dry_mass": "kg"}
    RANGES = {"height": (0.0, 10.0), "diameter": (0.0, 10.0), "dry_mass": (0.0, 1e4)}
    OPEN_LOW = {"height", "diameter", "dry_mass"}
    OPTIONAL = {"dry_mass"}

    def __post_init__(self):
        _check_fields(self, "specimen.")
        _text("specimen.description", self.description)


@dataclass(frozen=True)
class Start:
    """Start block: everything needed to know how the record was made.

    source            : ``"synthetic"`` (made by the virtual rig) or ``"digitised"`` (a real
                        oscillograph record read off paper)
    rig_text          : text of the rig description file (TOML) used, "" for real records
    protocol_text     : text of the protocol script used, "" if none
    software_versions : package -> version, e.g. ``{"virtual_lab": "0.1.0", "numpy": "2.0.0"}``
    seed              : integer seed of the run's random generator, None if no randomness
    fidelity          : component -> fidelity chosen for it, e.g. ``{"galvanometer": "static_gain"}``
    metadata          : free JSON-serialisable metadata; keys should carry SI units in brackets,
                        e.g. ``{"confining pressure [Pa]": 206842.7}``
    specimen          : initial specimen dimensions, None if unknown
    """

    source: str = "synthetic"
    rig_text: str = ""
    protocol_text: str = ""
    software_versions: dict[str, str] = field(default_factory=dict)
    seed: int | None = None
    fidelity: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    specimen: Specimen | None = None

    def __post_init__(self):
        if self.source not in SOURCES:
            raise InputError("start.source", self.source, f"one of {SOURCES}")
        _text("start.rig_text", self.rig_text)
        _text("start.protocol_text", self.protocol_text)
        object.__setattr__(self, "software_versions",
                           _string_dict("start.software_versions", self.software_versions))
        seed = _integer("start.seed", self.seed, lo=0, optional=True)
        if seed is not None and seed >= 2**63:
            raise InputError("start.seed", seed, "an integer in [0, 2**63 - 1]")
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "fidelity", _string_dict("start.fidelity", self.fidelity))
        object.__setattr__(self, "metadata", _json_dict("start.metadata", self.metadata))
        if self.specimen is not None and not isinstance(self.specimen, Specimen):
            raise InputError("start.specimen", self.specimen, "a Specimen or None")


# --------------------------------------------------------------------------- channel descriptors

@dataclass(frozen=True)
class Galvanometer:
    """The oscillograph galvanometer that wrote a trace (a second-order system).

    model             : maker and type, e.g. ``"CEC 7-315"``, "" if unknown
    natural_frequency : undamped natural frequency [Hz], None if unknown
    damping           : damping ratio, fraction of critical [-], None if unknown
    """

    model: str = ""
    natural_frequency: float | None = None
    damping: float | None = None

    UNITS = {"natural_frequency": "Hz", "damping": ""}
    RANGES = {"natural_frequency": (0.0, 1e6), "damping": (0.0, 100.0)}
    OPEN_LOW = {"natural_frequency"}
    OPTIONAL = {"natural_frequency", "damping"}

    def __post_init__(self):
        _text("galvanometer.model", self.model)
        _check_fields(self, "galvanometer.")


@dataclass(frozen=True)
class Calibration:
    """Calibration sheet of one channel: paper trace position <-> measured quantity.

    sensitivity : trace movement per unit of the measured quantity [m/N] for a load channel,
                  [m/m] for a deflection channel, [m/Pa] for a pressure channel; > 0
    zero_offset : trace position at zero quantity [m]
    shunt_value : quantity the shunt-calibration resistor simulates [N, m or Pa], None if no shunt cal
    shunt_step  : trace step height the shunt cal produced [m], None if no shunt cal
    excitation  : bridge excitation [V], None if unknown
    note        : free text (who calibrated, when, how)
    reading_resolution : the step the trace was read to off the paper [m of paper] (0.01 in for a
                  hand reading of 1966), 0.0 for readings taken as exact, None if not declared
                  (the reduction then finds it from the readings)

    ``quantity = (trace - zero_offset) / sensitivity``.
    """

    sensitivity: float
    zero_offset: float = 0.0
    shunt_value: float | None = None
    shunt_step: float | None = None
    excitation: float | None = None
    note: str = ""
    reading_resolution: float | None = None

    RANGES = {"sensitivity": (0.0, None), "zero_offset": (None, None), "shunt_value": (0.0, None),
              "shunt_step": (0.0, None), "excitation": (0.0, None), "reading_resolution": (0.0, 0.1)}
    OPEN_LOW = {"sensitivity", "shunt_value", "shunt_step", "excitation"}
    OPTIONAL = {"shunt_value", "shunt_step", "excitation", "reading_resolution"}

    def __post_init__(self):
        _check_fields(self, "calibration.")
        if (self.shunt_value is None) != (self.shunt_step is None):
            raise InputError("calibration.shunt_step" if self.shunt_step is None else "calibration.shunt_value",
                             None, "given together with its partner (shunt_value and shunt_step) or both None")
        _text("calibration.note", self.note)

    @property
    def shunt_sensitivity(self) -> float | None:
        """Sensitivity implied by the shunt cal, ``shunt_step / shunt_value`` [m per quantity unit]."""
        if self.shunt_value is None:
            return None
        return self.shunt_step / self.shunt_value

    def to_quantity(self, trace: np.ndarray) -> np.ndarray:
        """Measured quantity [N, m or Pa] from paper trace positions [m]."""
        return (np.asarray(trace, dtype=np.float64) - self.zero_offset) / self.sensitivity

    def to_trace(self, quantity: np.ndarray) -> np.ndarray:
        """Paper trace positions [m] of a measured quantity [N, m or Pa]."""
        return np.asarray(quantity, dtype=np.float64) * self.sensitivity + self.zero_offset


@dataclass(frozen=True)
class Channel:
    """Descriptor of one oscillograph channel.

    name         : channel name, lower case, e.g. ``"load"``, ``"deflection"``
    quantity     : measured quantity, one of ``QUANTITIES`` (``"force"``, ``"displacement"``,
                   ``"pressure"``)
    calibration  : the channel's calibration sheet
    galvanometer : the galvanometer that wrote the trace
    units        : units of the trace, always ``"m"`` (paper position)
    description  : free text (transducer, bridge, where it measures)
    """

    name: str
    quantity: str
    calibration: Calibration
    galvanometer: Galvanometer = field(default_factory=Galvanometer)
    units: str = "m"
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not _CHANNEL_NAME.match(self.name) or self.name in _RESERVED_NAMES:
            raise InputError("channel.name", self.name,
                             f"lower-case letters, digits and '_', starting with a letter, not one of "
                             f"{sorted(_RESERVED_NAMES)}")
        where = f"channels.{self.name}"
        if self.quantity not in QUANTITIES:
            raise InputError(f"{where}.quantity", self.quantity, f"one of {sorted(QUANTITIES)}")
        if not isinstance(self.calibration, Calibration):
            raise InputError(f"{where}.calibration", self.calibration, "a Calibration")
        if not isinstance(self.galvanometer, Galvanometer):
            raise InputError(f"{where}.galvanometer", self.galvanometer, "a Galvanometer")
        if self.units != "m":
            raise InputError(f"{where}.units", self.units, "'m' (paper position in SI; convert at import)")
        _text(f"{where}.description", self.description)

    @property
    def quantity_units(self) -> str:
        """SI unit of the measured quantity: ``"N"``, ``"m"`` or ``"Pa"``."""
        return QUANTITIES[self.quantity]

    @property
    def sensitivity_units(self) -> str:
        """Unit of ``calibration.sensitivity``: ``"m/N"``, ``"m/m"`` or ``"m/Pa"``."""
        return f"m/{self.quantity_units}"


# --------------------------------------------------------------------------- cycles

@dataclass(frozen=True, eq=False)
class CycleRecord:
    """One recorded load cycle: the paper traces against time.

    repetition   : repetition number of the load application recorded (1 = first)
    time         : sample times [s], strictly increasing
    traces       : channel name -> paper position [m], one value per sample time
    timing_lines : times of the timing lines on the paper [s]
    flags        : what is wrong or special with this cycle, ``"<kind>:<channel>: <detail>"``
                   (see :func:`make_flag`); a trace may hold NaN only if a flag names its channel,
                   a channel may be absent only if a flag names it
    label        : free text, e.g. the protocol step (``"sequence 3"``), "" if none

    Equality compares every array bit for bit.
    """

    repetition: int
    time: np.ndarray
    traces: dict[str, np.ndarray]
    timing_lines: np.ndarray = field(default_factory=lambda: np.zeros(0))
    flags: list[str] = field(default_factory=list)
    label: str = ""

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "repetition", _integer("cycle.repetition", self.repetition, lo=0))
        if isinstance(self.flags, str) or not all(isinstance(f, str) for f in self.flags):
            raise InputError("cycle.flags", self.flags, "a list of str")
        set_(self, "flags", list(self.flags))
        _text("cycle.label", self.label)
        flagged = self.flagged_channels
        time = _array("cycle.time", self.time)
        if "time" not in flagged and (not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0)):
            raise InputError("cycle.time", "non-finite or non-increasing times",
                             "finite, strictly increasing times [s] (or a flag naming 'time')")
        set_(self, "time", time)
        lines = _array("cycle.timing_lines", self.timing_lines)
        if "timing_lines" not in flagged and not np.all(np.isfinite(lines)):
            raise InputError("cycle.timing_lines", "non-finite times", "finite times [s]")
        set_(self, "timing_lines", lines)
        if not isinstance(self.traces, Mapping):
            raise InputError("cycle.traces", self.traces, "a dict channel name -> array [m]")
        traces = {}
        for name, values in self.traces.items():
            arr = _array(f"cycle.traces.{name}", values)
            if arr.shape != time.shape:
                raise InputError(f"cycle.traces.{name}", f"{arr.size} samples",
                                 f"{time.size} samples, one per sample time")
            if name not in flagged and not np.all(np.isfinite(arr)):
                raise InputError(f"cycle.traces.{name}", f"{int(np.sum(~np.isfinite(arr)))} non-finite samples",
                                 f"finite paper positions [m] (or a flag naming {name!r})")
            traces[name] = arr
        set_(self, "traces", traces)

    @property
    def flagged_channels(self) -> set[str]:
        """Channels (or ``"time"``, ``"timing_lines"``, ``"truth.<field>"``) named by a flag."""
        return {p[1] for p in map(parse_flag, self.flags) if p is not None}

    def flags_for(self, channel: str) -> list[str]:
        """The flags naming ``channel``."""
        return [f for f in self.flags if (p := parse_flag(f)) is not None and p[1] == channel]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CycleRecord):
            return NotImplemented
        return (self.repetition == other.repetition and self.label == other.label
                and self.flags == other.flags and arrays_identical(self.time, other.time)
                and arrays_identical(self.timing_lines, other.timing_lines)
                and self.traces.keys() == other.traces.keys()
                and all(arrays_identical(v, other.traces[k]) for k, v in self.traces.items()))

    __hash__ = None

    def to_pandas(self) -> pd.DataFrame:
        """Samples as a DataFrame: ``"time [s]"``, ``"<channel> trace [m]"``."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        data = {"time [s]": self.time}
        data.update({f"{name} trace [m]": arr for name, arr in self.traces.items()})
        return pd.DataFrame(data)


@dataclass(frozen=True, eq=False)
class TruthCycle:
    """Ground truth of one synthetic cycle, on the cycle's time base (never read by the reduction).

    force         : true axial force on the specimen [N]
    sigma1        : true axial stress [Pa]
    sigma3        : true confining stress [Pa]
    eps1          : true axial strain from the hydrostatic state, compression positive [-]
    eps3          : true lateral strain, compression positive [-]
    head_movement : true movement of the loading head [m]
    """

    force: np.ndarray
    sigma1: np.ndarray
    sigma3: np.ndarray
    eps1: np.ndarray
    eps3: np.ndarray
    head_movement: np.ndarray

    UNITS = {"force": "N", "sigma1": "Pa", "sigma3": "Pa", "eps1": "", "eps3": "", "head_movement": "m"}

    def __post_init__(self):
        n = None
        for name in self.UNITS:
            arr = _array(f"truth.{name}", getattr(self, name))
            if not np.all(np.isfinite(arr)):
                raise InputError(f"truth.{name}", "non-finite values", f"finite values [{self.UNITS[name]}]")
            if n is not None and arr.size != n:
                raise InputError(f"truth.{name}", f"{arr.size} samples", f"{n} samples like truth.force")
            n = arr.size
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return self.force.size

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TruthCycle):
            return NotImplemented
        return all(arrays_identical(getattr(self, k), getattr(other, k)) for k in self.UNITS)

    __hash__ = None

    def to_pandas(self, time: np.ndarray | None = None) -> pd.DataFrame:
        """Truth as a DataFrame: ``"force [N]"``, ``"sigma1 [Pa]"``, ... (``"time [s]"`` first if given)."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        data = {} if time is None else {"time [s]": np.asarray(time)}
        data.update({f"{k} [{u or '-'}]": getattr(self, k) for k, u in self.UNITS.items()})
        return pd.DataFrame(data)


@dataclass
class Truth:
    """Ground truth of a synthetic record.

    cycles   : cycle index (position in ``Record.cycles``) -> its truth
    metadata : free JSON-serialisable truth (true parameters, e.g. ``{"cell compliance [m/N]": 1e-9}``)
    """

    cycles: dict[int, TruthCycle] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.cycles, Mapping) or not all(
                isinstance(k, (int, np.integer)) and not isinstance(k, bool) and isinstance(v, TruthCycle)
                for k, v in self.cycles.items()):
            raise InputError("truth.cycles", self.cycles, "a dict cycle index -> TruthCycle")
        self.cycles = {int(k): v for k, v in sorted(self.cycles.items())}
        self.metadata = _json_dict("truth.metadata", self.metadata)


# --------------------------------------------------------------------------- readings, stop

@dataclass(frozen=True)
class Reading:
    """Readings taken at a scheduled repetition (None: not read).

    repetition    : repetition number at which they were read
    burette_water : volume on the water burette [m^3]
    burette_air   : volume on the air burette [m^3]
    dial_height   : specimen height from the dial gauge [m]
    label         : free text, e.g. the protocol step, "" if none
    """

    repetition: int
    burette_water: float | None = None
    burette_air: float | None = None
    dial_height: float | None = None
    label: str = ""

    UNITS = {"repetition": "", "burette_water": "m^3", "burette_air": "m^3", "dial_height": "m"}
    RANGES = {"burette_water": (None, None), "burette_air": (None, None), "dial_height": (None, None)}
    OPEN_LOW = frozenset()
    OPTIONAL = {"burette_water", "burette_air", "dial_height"}

    def __post_init__(self):
        object.__setattr__(self, "repetition", _integer("reading.repetition", self.repetition, lo=0))
        _check_fields(self, "reading.")
        _text("reading.label", self.label)


@dataclass(frozen=True)
class Stop:
    """Stop block: how the run ended.

    exit_status : ``"success"``, ``"failed"`` or ``"aborted"``
    reason      : free text, e.g. ``"5 % strain reached"``, the exception of a failed run
    """

    exit_status: str = "success"
    reason: str = ""

    def __post_init__(self):
        if self.exit_status not in EXIT_STATUSES:
            raise InputError("stop.exit_status", self.exit_status, f"one of {EXIT_STATUSES}")
        _text("stop.reason", self.reason)


# --------------------------------------------------------------------------- the record

def _check_event(where: str, event: Any) -> None:
    if not isinstance(event, Event):
        raise InputError(where, event, "a virtual_lab.events.Event")
    _text(f"{where}.kind", event.kind)
    _number(f"{where}.time", event.time, optional=True)
    step = _integer(f"{where}.step", event.step, lo=-(2**63) + 1, optional=True)
    if step is not None and step >= 2**63:
        raise InputError(f"{where}.step", step, "an int64 > -2**63 (that value means 'no step' on file)")
    _json_dict(f"{where}.values", event.values)
    _text(f"{where}.detail", event.detail)


def check_cycle(cycle: Any, channels: Mapping[str, Channel], where: str = "cycle") -> None:
    """Check a cycle against the channel descriptors: no unknown trace, every absent channel flagged."""
    if not isinstance(cycle, CycleRecord):
        raise InputError(where, cycle, "a CycleRecord")
    unknown = [name for name in cycle.traces if name not in channels]
    if unknown:
        raise InputError(f"{where}.traces", unknown, f"traces of the declared channels {list(channels)}")
    flagged = cycle.flagged_channels
    for name in channels:
        if name not in cycle.traces and name not in flagged:
            raise InputError(f"{where}.traces.{name}", "absent",
                             f"a trace, or a flag naming {name!r} (make_flag('{FLAG_MISSING_CHANNEL}', "
                             f"{name!r}, ...))")


def check_truth_cycle(truth: Any, cycle: CycleRecord, where: str) -> None:
    if not isinstance(truth, TruthCycle):
        raise InputError(where, truth, "a TruthCycle")
    if len(truth) != cycle.time.size:
        raise InputError(where, f"{len(truth)} samples", f"{cycle.time.size} samples, the cycle's time base")


def normalise_channels(channels: Mapping[str, Channel] | Iterable[Channel]) -> dict[str, Channel]:
    """A dict name -> Channel from a dict or a list of channels."""
    items = list(channels.values()) if isinstance(channels, Mapping) else list(channels)
    out: dict[str, Channel] = {}
    for ch in items:
        if not isinstance(ch, Channel):
            raise InputError("channels", ch, "Channel objects")
        if ch.name in out:
            raise InputError("channels", ch.name, "unique channel names")
        out[ch.name] = ch
    if isinstance(channels, Mapping):
        for key, ch in channels.items():
            if key != ch.name:
                raise InputError(f"channels.{key}", ch.name, f"the channel named {key!r}")
    return out


@dataclass(eq=True)
class Record:
    """A repetitive triaxial test record, synthetic or digitised.

    start    : start block
    channels : name -> channel descriptor (a list of channels is accepted)
    cycles   : recorded cycles in recording order
    readings : readings at the scheduled repetitions
    events   : physical and run events (``virtual_lab.events.Event``)
    stop     : stop block; None when the run did not finish (still running, or killed)
    truth    : ground truth, synthetic records only; the reduction never reads it

    Equality compares every field; arrays bit for bit.
    """

    start: Start
    channels: dict[str, Channel]
    cycles: list[CycleRecord] = field(default_factory=list)
    readings: list[Reading] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    stop: Stop | None = None
    truth: Truth | None = None

    def __post_init__(self):
        self.channels = normalise_channels(self.channels)
        self.cycles = list(self.cycles)
        self.readings = list(self.readings)
        self.events = list(self.events)
        self.validate()

    def validate(self) -> None:
        """Check the whole record (called on construction and before every write)."""
        if not isinstance(self.start, Start):
            raise InputError("start", self.start, "a Start")
        self.channels = normalise_channels(self.channels)
        for i, cycle in enumerate(self.cycles):
            check_cycle(cycle, self.channels, f"cycles[{i}]")
        for i, reading in enumerate(self.readings):
            if not isinstance(reading, Reading):
                raise InputError(f"readings[{i}]", reading, "a Reading")
        for i, event in enumerate(self.events):
            _check_event(f"events[{i}]", event)
        if self.stop is not None and not isinstance(self.stop, Stop):
            raise InputError("stop", self.stop, "a Stop or None")
        if self.truth is not None:
            if not isinstance(self.truth, Truth):
                raise InputError("truth", self.truth, "a Truth or None")
            if self.start.source != "synthetic":
                raise InputError("truth", "given", f"None for a {self.start.source!r} record (synthetic only)")
            for index, tc in self.truth.cycles.items():
                if not 0 <= index < len(self.cycles):
                    raise InputError("truth.cycles", index, f"a cycle index in [0, {len(self.cycles) - 1}]")
                check_truth_cycle(tc, self.cycles[index], f"truth.cycles[{index}]")

    # ----------------------------------------------------------------- convenience

    @property
    def is_complete(self) -> bool:
        """True when the run finished (a stop block exists), whatever its exit status."""
        return self.stop is not None

    @property
    def is_synthetic(self) -> bool:
        return self.start.source == "synthetic"

    def to_pandas(self) -> pd.DataFrame:
        """All cycles in one long DataFrame: ``"cycle"``, ``"repetition"``, ``"time [s]"``,
        ``"<channel> trace [m]"`` (NaN where a channel is absent from a cycle; its flags say why)."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        columns = ["cycle", "repetition", "time [s]"] + [f"{n} trace [m]" for n in self.channels]
        frames = []
        for i, cycle in enumerate(self.cycles):
            n = cycle.time.size
            data: dict[str, Any] = {"cycle": np.full(n, i, dtype=np.int64),
                                    "repetition": np.full(n, cycle.repetition, dtype=np.int64),
                                    "time [s]": cycle.time}
            for name in self.channels:
                data[f"{name} trace [m]"] = cycle.traces.get(name, np.full(n, np.nan))
            frames.append(pd.DataFrame(data, columns=columns))
        if not frames:
            return pd.DataFrame({c: pd.Series(dtype=np.int64 if c in ("cycle", "repetition") else np.float64)
                                 for c in columns})
        return pd.concat(frames, ignore_index=True)

    def cycles_frame(self) -> pd.DataFrame:
        """One row per cycle: ``"cycle"``, ``"repetition"``, ``"label"``, ``"samples"``,
        ``"duration [s]"``, ``"timing lines"``, ``"flags"`` (joined by "; ")."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        return pd.DataFrame({
            "cycle": np.arange(len(self.cycles), dtype=np.int64),
            "repetition": np.array([c.repetition for c in self.cycles], dtype=np.int64),
            "label": [c.label for c in self.cycles],
            "samples": np.array([c.time.size for c in self.cycles], dtype=np.int64),
            "duration [s]": np.array([c.time[-1] - c.time[0] if c.time.size else 0.0 for c in self.cycles]),
            "timing lines": np.array([c.timing_lines.size for c in self.cycles], dtype=np.int64),
            "flags": ["; ".join(c.flags) for c in self.cycles],
        })

    def readings_frame(self) -> pd.DataFrame:
        """Readings: ``"repetition"``, ``"label"``, ``"burette water [m^3]"``, ``"burette air [m^3]"``,
        ``"dial height [m]"`` (NaN: not read)."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        def col(name):
            return np.array([np.nan if getattr(r, name) is None else getattr(r, name) for r in self.readings],
                            dtype=np.float64)
        return pd.DataFrame({
            "repetition": np.array([r.repetition for r in self.readings], dtype=np.int64),
            "label": [r.label for r in self.readings],
            "burette water [m^3]": col("burette_water"),
            "burette air [m^3]": col("burette_air"),
            "dial height [m]": col("dial_height"),
        })

    def events_frame(self) -> pd.DataFrame:
        """Events: ``"kind"``, ``"time [s]"`` (NaN: none), ``"step"`` (<NA>: none), ``"detail"``,
        ``"values"`` (dicts, SI)."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        return pd.DataFrame({
            "kind": [e.kind for e in self.events],
            "time [s]": np.array([np.nan if e.time is None else e.time for e in self.events], dtype=np.float64),
            "step": pd.array([e.step for e in self.events], dtype="Int64"),
            "detail": [e.detail for e in self.events],
            "values": [dict(e.values) for e in self.events],
        })

    def channels_frame(self) -> pd.DataFrame:
        """Channel descriptors and calibrations, one row per channel, units in column names;
        sensitivities are in paper metres per SI unit of each channel's quantity (see "quantity units")."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        rows = []
        for ch in self.channels.values():
            cal, galv = ch.calibration, ch.galvanometer
            rows.append({
                "channel": ch.name, "quantity": ch.quantity, "quantity units": ch.quantity_units,
                "sensitivity [m per quantity unit]": cal.sensitivity, "zero offset [m]": cal.zero_offset,
                "shunt value [quantity unit]": np.nan if cal.shunt_value is None else cal.shunt_value,
                "shunt step [m]": np.nan if cal.shunt_step is None else cal.shunt_step,
                "excitation [V]": np.nan if cal.excitation is None else cal.excitation,
                "galvanometer": galv.model,
                "galvanometer natural frequency [Hz]":
                    np.nan if galv.natural_frequency is None else galv.natural_frequency,
                "galvanometer damping [-]": np.nan if galv.damping is None else galv.damping,
            })
        return pd.DataFrame(rows)

    def truth_frame(self) -> pd.DataFrame:
        """Truth of all cycles in one long DataFrame: ``"cycle"``, ``"time [s]"``, ``"force [N]"``, ...

        Empty for a record without truth."""
        import pandas as pd  # only for the tables (start-up: issue 11)

        frames = []
        for index, tc in (self.truth.cycles.items() if self.truth else ()):
            df = tc.to_pandas(self.cycles[index].time)
            df.insert(0, "cycle", np.full(len(tc), index, dtype=np.int64))
            frames.append(df)
        if not frames:
            cols = ["cycle", "time [s]"] + [f"{k} [{u or '-'}]" for k, u in TruthCycle.UNITS.items()]
            return pd.DataFrame({c: pd.Series(dtype=np.int64 if c == "cycle" else np.float64) for c in cols})
        return pd.concat(frames, ignore_index=True)
