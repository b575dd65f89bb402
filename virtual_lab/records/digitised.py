"""Digitised real oscillograph records: CSV traces and a TOML calibration sheet <-> :class:`Record`.

A real 1966 record is a strip of oscillograph paper. Once digitised it becomes:

- a traces CSV (one long file with a ``cycle`` column, or one file per cycle with the same columns):
  ``cycle,repetition,time_s,load_in,deflection_in`` -- units in the headers, paper positions in
  inches (``_mm``, ``_cm``, ``_m`` also accepted), blank cell = not readable on the paper;
  optionally a ``label`` and a ``confining_pressure_psi`` column (constant within a cycle);
  cycles are taken in the order of their ids (a cycle given out of order is flagged
  ``import_order``); a UTF-8 byte-order mark is ignored in every file;
- a calibration sheet (TOML) with each channel's sensitivity, zero offset, shunt-cal value and step,
  bridge excitation and galvanometer, every number keyed with its units: ``"sensitivity [in/lb]"``;
- optionally a timing-lines CSV (``cycle,timing_line_s``) and a readings CSV
  (``repetition,label,burette_water_cm3,burette_air_cm3,dial_height_in``).

Import converts to SI; export writes the same formats back. A value read from a file is written
back with the same digits, and import -> export -> import gives bit-identical arrays (see
:func:`virtual_lab.records._units.format_inverse`). docs/records.md specifies the formats.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from virtual_lab.errors import InputError, decode_text

from . import _units
from .model import (
    FLAG_BAD_DATA, FLAG_MISSING_CHANNEL, Calibration, Channel, CycleRecord, Galvanometer, Reading, Record,
    Specimen, Start, Stop, make_flag, normalise_channels,
)

SHEET_FORMAT = "virtual_lab.calibration_sheet"
SHEET_VERSION = 1
#: Units written by :func:`export_digitised` unless told otherwise (what a 1966 lab sheet used).
US_CUSTOMARY = {"length": "in", "force": "lb", "pressure": "psi", "volume": "cm3", "mass": "lb",
                "time": "s", "voltage": "V", "frequency": "Hz"}
#: Channel quantity -> unit dimension of that quantity.
_QUANTITY_DIMENSION = {"force": "force", "displacement": "length", "pressure": "pressure"}
_KEY = re.compile(r"^\s*(?P<name>[A-Za-z][A-Za-z0-9_ ]*?)\s*\[(?P<unit>[^\]]*)\]\s*$")


def _normal(name: str) -> str:
    return "_".join(name.strip().lower().replace("_", " ").split())


def _display(name: str) -> str:
    return name.replace("_", " ")


# =========================================================================== calibration sheet

@dataclass(frozen=True)
class CalibrationSheet:
    """Contents of a calibration sheet: channels, and optionally the specimen and record metadata."""

    channels: dict[str, Channel]
    specimen: Specimen | None = None
    metadata: dict[str, Any] = field(default_factory=dict)


def _channel_fields(quantity: str) -> dict[str, tuple[str, ...]]:
    """Numeric fields of a channel table -> unit dimension (a 2-tuple for a ratio unit)."""
    qdim = _QUANTITY_DIMENSION[quantity]
    return {"sensitivity": ("length", qdim), "zero_offset": ("length",), "shunt_value": (qdim,),
            "shunt_step": ("length",), "excitation": ("voltage",), "reading_resolution": ("length",),
            "galvanometer_natural_frequency": ("frequency",), "galvanometer_damping": ("dimensionless",)}


_CHANNEL_TEXT = ("quantity", "description", "note", "galvanometer")
_SPECIMEN_FIELDS = {"height": ("length",), "diameter": ("length",), "dry_mass": ("mass",)}


def _unit_factor(unit: str, dims: tuple[str, ...], where: str) -> float:
    if len(dims) == 2:
        return _units.ratio_factor(unit, dims[0], dims[1], where)
    return _units.factor(unit, dims[0], where)


def _parse_table(table: Mapping[str, Any], numeric: Mapping[str, tuple[str, ...]], text: Iterable[str],
                 where: str) -> tuple[dict[str, float], dict[str, str], dict[str, str]]:
    """Split a sheet table into SI numbers, texts and the units each number was given in."""
    numbers, texts, given_units = {}, {}, {}
    text = tuple(text)
    allowed = [f"{_display(n)} [<unit>]" for n in numeric] + list(text)
    for key, value in table.items():
        m = _KEY.match(key)
        name = _normal(m["name"] if m else key)
        if name in numbers or name in texts:
            raise InputError(f"{where}.{name}", key, "each field once")
        if name in numeric:
            if m is None:
                raise InputError(f"{where}.{name}", key,
                                 f"the key with its units in brackets, e.g. \"{_display(name)} [...]\"")
            unit = m["unit"].strip()
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{where}.{name}", value, "a finite number")
            numbers[name] = _units.to_si(float(value), _unit_factor(unit, numeric[name], f"{where}.{name} units"))
            given_units[name] = unit
        elif name in text and m is None:
            if not isinstance(value, str):
                raise InputError(f"{where}.{name}", value, "a string")
            texts[name] = value
        else:
            raise InputError(f"{where}.{name}", key, f"one of {allowed}")
    return numbers, texts, given_units


def _reraise(exc: InputError, where: str, mapping: Mapping[str, str], given: Mapping[str, Any]) -> InputError:
    """An InputError from a model class, renamed to the sheet's field and shown in the sheet's units."""
    name = mapping.get(exc.field, exc.field.rsplit(".", 1)[-1])
    value = given.get(name, exc.value)
    return InputError(f"{where}.{name}", value, exc.allowed)


def read_calibration_sheet(path: str | os.PathLike) -> CalibrationSheet:
    """Read a TOML calibration sheet (docs/records.md) into SI channel descriptors.

    Raises InputError naming the file, the channel and the field for a zero or negative sensitivity,
    a unit of the wrong kind (``"sensitivity [in/in]"`` on a force channel), an unknown key, ...
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            # a stray byte: "<file>:<line>", no traceback; a byte-order mark is dropped
            doc = tomllib.loads(decode_text(fh.read(), path))
    except OSError as exc:
        raise InputError(f"{path}", "unreadable", f"a readable file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}", "not TOML", f"a TOML calibration sheet ({exc})") from None
    sheet = path.name
    unknown = set(doc) - {"format", "format_version", "record", "specimen", "channels"}
    if unknown:
        raise InputError(f"{sheet}: {sorted(unknown)[0]}", sorted(unknown)[0],
                         "top-level keys format, format_version and tables [record], [specimen], [channels.<name>]")
    if doc.get("format", SHEET_FORMAT) != SHEET_FORMAT:
        raise InputError(f"{sheet}: format", doc["format"], repr(SHEET_FORMAT))
    if doc.get("format_version", SHEET_VERSION) != SHEET_VERSION:
        raise InputError(f"{sheet}: format_version", doc["format_version"], str(SHEET_VERSION))
    channels_doc = doc.get("channels")
    if not isinstance(channels_doc, dict) or not channels_doc:
        raise InputError(f"{sheet}: channels", channels_doc, "one table [channels.<name>] per channel")
    channels = {}
    for name, table in channels_doc.items():
        where = f"{sheet}: channels.{name}"
        if not isinstance(table, dict):
            raise InputError(where, table, "a table of calibration fields")
        quantity = table.get("quantity")
        if quantity not in _QUANTITY_DIMENSION:
            raise InputError(f"{where}.quantity", quantity, f"one of {sorted(_QUANTITY_DIMENSION)}")
        numbers, texts, given_units = _parse_table(table, _channel_fields(quantity), _CHANNEL_TEXT, where)
        given = {k: f"{_raw_value(table, k)} {given_units[k]}".strip() for k in numbers}
        if "sensitivity" not in numbers:
            raise InputError(f"{where}.sensitivity", None, "a sensitivity, e.g. \"sensitivity [in/lb]\" = 0.0125")
        mapping = {"galvanometer.natural_frequency": "galvanometer_natural_frequency",
                   "galvanometer.damping": "galvanometer_damping", "galvanometer.model": "galvanometer"}
        try:
            calibration = Calibration(sensitivity=numbers["sensitivity"], zero_offset=numbers.get("zero_offset", 0.0),
                                      shunt_value=numbers.get("shunt_value"), shunt_step=numbers.get("shunt_step"),
                                      excitation=numbers.get("excitation"), note=texts.get("note", ""),
                                      reading_resolution=numbers.get("reading_resolution"))
            galvanometer = Galvanometer(model=texts.get("galvanometer", ""),
                                        natural_frequency=numbers.get("galvanometer_natural_frequency"),
                                        damping=numbers.get("galvanometer_damping"))
            channels[name] = Channel(name=name, quantity=quantity, calibration=calibration,
                                     galvanometer=galvanometer, description=texts.get("description", ""))
        except InputError as exc:
            if exc.field == "channel.name":
                raise InputError(where, name, exc.allowed) from None
            raise _reraise(exc, where, mapping, given) from None
    specimen = None
    if "specimen" in doc:
        table = doc["specimen"]
        if not isinstance(table, dict):
            raise InputError(f"{sheet}: specimen", table, "a table")
        numbers, texts, _ = _parse_table(table, _SPECIMEN_FIELDS, ("description",), f"{sheet}: specimen")
        for required in ("height", "diameter"):
            if required not in numbers:
                raise InputError(f"{sheet}: specimen.{required}", None, f"\"{required} [in]\" = ...")
        try:
            specimen = Specimen(height=numbers["height"], diameter=numbers["diameter"],
                                dry_mass=numbers.get("dry_mass"), description=texts.get("description", ""))
        except InputError as exc:
            raise _reraise(exc, f"{sheet}: specimen", {}, {}) from None
    metadata = doc.get("record", {})
    if not isinstance(metadata, dict) or not all(
            isinstance(v, (str, int, float, bool)) for v in metadata.values()):
        raise InputError(f"{sheet}: record", metadata, "a table of text, number or boolean values")
    return CalibrationSheet(channels=channels, specimen=specimen, metadata=dict(metadata))


def _raw_value(table: Mapping[str, Any], name: str) -> Any:
    for key, value in table.items():
        m = _KEY.match(key)
        if m and _normal(m["name"]) == name:
            return value
    return None


def _toml_string(text: str) -> str:
    # JSON string escapes (\" \\ \n \uXXXX) are valid TOML basic-string escapes.
    return json.dumps(text, ensure_ascii=False)


def _toml_value(value: Any) -> str | None:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float) and math.isfinite(value):
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    return None


def _check_units(units: Mapping[str, str] | None) -> dict[str, str]:
    out = dict(US_CUSTOMARY)
    for dim, unit in (units or {}).items():
        if dim not in out:
            raise InputError(f"units.{dim}", unit, f"a dimension among {sorted(out)}")
        _units.factor(unit, dim, f"units.{dim}")
        out[dim] = unit
    return out


def calibration_sheet_text(sheet: CalibrationSheet, *, units: Mapping[str, str] | None = None) -> str:
    """TOML text of a calibration sheet, numbers in ``units`` (dimension -> unit; default US customary).

    Metadata values that are not text, numbers or booleans are not written (a sheet is flat).
    """
    u = _check_units(units)
    lines = ["# Calibration sheet of a digitised oscillograph record (virtual_lab, docs/records.md).",
             "# Every number is keyed with its units in brackets.",
             f"format = {_toml_string(SHEET_FORMAT)}", f"format_version = {SHEET_VERSION}", ""]

    def number(label: str, value: float | None, unit: str, factor: float) -> None:
        if value is not None:
            lines.append(f"{_toml_string(f'{label} [{unit}]')} = {_units.format_inverse(value, factor)}")

    entries = [(k, _toml_value(v)) for k, v in sheet.metadata.items()]
    if any(text is not None for _, text in entries):
        lines.append("[record]")
        lines += [f"{_toml_string(k)} = {text}" for k, text in entries if text is not None]
        lines.append("")
    if sheet.specimen is not None:
        sp = sheet.specimen
        lines.append("[specimen]")
        number("height", sp.height, u["length"], _units.factor(u["length"], "length", "units.length"))
        number("diameter", sp.diameter, u["length"], _units.factor(u["length"], "length", "units.length"))
        number("dry mass", sp.dry_mass, u["mass"], _units.factor(u["mass"], "mass", "units.mass"))
        lines += [f"description = {_toml_string(sp.description)}", ""]
    for ch in sheet.channels.values():
        cal, galv = ch.calibration, ch.galvanometer
        qdim = _QUANTITY_DIMENSION[ch.quantity]
        lu, qu = u["length"], u[qdim]
        lf, qf = _units.factor(lu, "length", "units.length"), _units.factor(qu, qdim, f"units.{qdim}")
        lines += [f"[channels.{ch.name}]", f"quantity = {_toml_string(ch.quantity)}",
                  f"description = {_toml_string(ch.description)}"]
        number("sensitivity", cal.sensitivity, f"{lu}/{qu}", _units.ratio_factor(f"{lu}/{qu}", "length", qdim, "units"))
        number("zero offset", cal.zero_offset, lu, lf)
        number("shunt value", cal.shunt_value, qu, qf)
        number("shunt step", cal.shunt_step, lu, lf)
        number("excitation", cal.excitation, u["voltage"], _units.factor(u["voltage"], "voltage", "units.voltage"))
        number("reading resolution", cal.reading_resolution, lu, lf)
        lines.append(f"note = {_toml_string(cal.note)}")
        lines.append(f"galvanometer = {_toml_string(galv.model)}")
        number("galvanometer natural frequency", galv.natural_frequency, u["frequency"],
               _units.factor(u["frequency"], "frequency", "units.frequency"))
        number("galvanometer damping", galv.damping, "-", 1.0)
        lines.append("")
    return "\n".join(lines)


def write_calibration_sheet(sheet: CalibrationSheet, path: str | os.PathLike, *,
                            units: Mapping[str, str] | None = None) -> Path:
    """Write a calibration sheet as TOML (see :func:`calibration_sheet_text`)."""
    path = Path(path)
    path.write_text(calibration_sheet_text(sheet, units=units), encoding="utf-8")
    return path


# =========================================================================== CSV helpers

def _read_csv(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and ``(line number, cells)`` of every non-empty row."""
    try:
        # utf-8-sig: Excel's "CSV UTF-8" starts the file with a byte-order mark, not a character
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [(i + 1, row) for i, row in enumerate(csv.reader(fh))]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}", "unreadable", f"a readable UTF-8 CSV file ({exc})") from None
    rows = [(n, [c.strip() for c in row]) for n, row in rows if any(c.strip() for c in row)]
    if not rows:
        raise InputError(f"{path}", "empty", "a header row and data rows")
    (_, header), data = rows[0], rows[1:]
    if len(set(header)) != len(header):
        raise InputError(f"{path.name}: header", header, "distinct column names")
    for n, row in data:
        if len(row) != len(header):
            raise InputError(f"{path.name}: line {n}", f"{len(row)} cells", f"{len(header)} cells like the header")
    return header, data


def _split_unit(column: str, dimension: str) -> tuple[str, str] | None:
    """``("load", "in")`` for ``"load_in"`` when ``in`` is a ``dimension`` unit."""
    if "_" not in column:
        return None
    name, unit = column.rsplit("_", 1)
    return (name, unit) if unit in _units.UNITS[dimension] and unit else None


def _floats(cells: Sequence[str], where: str, *, blank_ok: bool) -> np.ndarray:
    out = np.empty(len(cells))
    for i, text in enumerate(cells):
        if text == "":
            if not blank_ok:
                raise InputError(f"{where}, data row {i + 1}", text, "a number (no blank)")
            out[i] = np.nan
            continue
        try:
            x = float(text)
        except ValueError:
            raise InputError(f"{where}, data row {i + 1}", text, "a number") from None
        if not math.isfinite(x):
            raise InputError(f"{where}, data row {i + 1}", text, "a finite number (blank = not read)")
        out[i] = x
    return out


def _ints(cells: Sequence[str], where: str) -> list[int]:
    out = []
    for i, text in enumerate(cells):
        try:
            value = int(text)
        except ValueError:
            raise InputError(f"{where}, data row {i + 1}", text, "an integer") from None
        if value < 0:
            raise InputError(f"{where}, data row {i + 1}", text, "an integer >= 0")
        out.append(value)
    return out


def _write_csv(path: Path, header: list[str], rows: Iterable[list[str]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)


# =========================================================================== traces

@dataclass
class _Block:
    """The rows of one cycle in a traces file, before it becomes a CycleRecord."""

    cid: int
    repetition: int
    time: np.ndarray
    traces: dict[str, np.ndarray | None]
    label: str
    sigma3: float | None
    where: str  # "<file> line <n>"


_SIGMA3_NAMES = ("confining_pressure", "sigma3")


def _constant(cells: Sequence[str], f: str, cid: int, col: str) -> str:
    """The one value of a per-cycle column within a cycle's rows (InputError if it changes)."""
    values = sorted(set(cells))
    if len(values) != 1:
        raise InputError(f"{f}: cycle {cid}, column {col!r}", values, "one value per cycle (the same on every row)")
    return values[0]


def _read_blocks(path: Path, channels: Mapping[str, Channel]) -> list[_Block]:
    header, rows = _read_csv(path)
    f = path.name
    time_cols = [c for c in header if (s := _split_unit(c, "time")) and s[0] == "time"]
    if len(time_cols) != 1 or "cycle" not in header:
        raise InputError(f"{f}: header", header, "a 'cycle' column and one time column 'time_s' (or 'time_ms')")
    sigma3_cols = [c for c in header if (s := _split_unit(c, "pressure")) and s[0] in _SIGMA3_NAMES]
    if len(sigma3_cols) > 1:
        raise InputError(f"{f}: header", sigma3_cols, "at most one confining-pressure column")
    trace_cols: dict[str, str] = {}
    for col in header:
        if col in ("cycle", "repetition", "label") or col in time_cols or col in sigma3_cols:
            continue
        split = _split_unit(col, "length")
        if split is None or split[0] not in channels:
            raise InputError(f"{f}: column {col!r}", col,
                             f"cycle, repetition, label, time_s, confining_pressure_<psi|kPa|...>, or "
                             f"'<channel>_in' for a channel of the sheet {list(channels)} (units in, mm, cm, m, ft)")
        if split[0] in trace_cols:
            raise InputError(f"{f}: column {col!r}", col, f"one column for channel {split[0]!r}")
        trace_cols[split[0]] = col
    if not rows:
        raise InputError(f"{f}", "a header and no samples", "at least one row of samples under the header")
    index = {c: i for i, c in enumerate(header)}
    columns = {c: [row[index[c]] for _, row in rows] for c in header}
    ids = _ints(columns["cycle"], f"{f}: column 'cycle'")
    reps = _ints(columns["repetition"], f"{f}: column 'repetition'") if "repetition" in columns else ids
    tcol = time_cols[0]
    time_all = _units.to_si(_floats(columns[tcol], f"{f}: column {tcol!r}", blank_ok=False),
                            _units.factor(tcol.rsplit("_", 1)[1], "time", f"{f}: column {tcol!r}"))
    traces_all = {ch: _units.to_si(_floats(columns[col], f"{f}: column {col!r}", blank_ok=True),
                                   _units.factor(col.rsplit("_", 1)[1], "length", f"{f}: column {col!r}"))
                  for ch, col in trace_cols.items()}
    blocks = []
    # contiguous runs of one cycle id
    bounds = [0] + [i for i in range(1, len(ids)) if ids[i] != ids[i - 1]] + [len(ids)]
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        cid = ids[lo]
        if len(set(reps[lo:hi])) != 1:
            raise InputError(f"{f}: cycle {cid}, column 'repetition'", sorted(set(reps[lo:hi])),
                             "one repetition number per cycle")
        time = time_all[lo:hi]
        if np.any(np.diff(time) <= 0):
            raise InputError(f"{f}: cycle {cid}, column {tcol!r}", "not strictly increasing",
                             "strictly increasing times within a cycle")
        label = _constant(columns["label"][lo:hi], f, cid, "label") if "label" in columns else ""
        sigma3 = None
        if sigma3_cols:
            col = sigma3_cols[0]
            text = _constant(columns[col][lo:hi], f, cid, col)
            value = _floats([text], f"{f}: cycle {cid}, column {col!r}", blank_ok=True)[0]
            if value < 0:
                raise InputError(f"{f}: cycle {cid}, column {col!r}", text, "a confining pressure >= 0")
            if math.isfinite(value):
                sigma3 = _units.to_si(value, _units.factor(col.rsplit("_", 1)[1], "pressure", f"{f}: column {col!r}"))
        blocks.append(_Block(cid, reps[lo], time, {ch: (traces_all[ch][lo:hi] if ch in traces_all else None)
                                                   for ch in channels}, label, sigma3, f"{f} line {rows[lo][0]}"))
    return blocks


def _cycle_record(index: int, b: _Block, extra: Sequence[str] = ()) -> CycleRecord:
    """The cycle of a block, with the flags of its blank cells (named by the record's cycle index,
    as the reduction names it, and by the file's cycle id)."""
    prefix = f"cycle {index} (cycle id {b.cid} in the traces file, repetition {b.repetition})"
    flags, traces = [], {}
    for ch, values in b.traces.items():
        if values is None:
            flags.append(make_flag(FLAG_MISSING_CHANNEL, ch, f"{prefix}: no {ch} column in the digitised traces"))
        elif np.all(np.isnan(values)):
            flags.append(make_flag(FLAG_MISSING_CHANNEL, ch, f"{prefix}: every {ch} cell blank in the digitised traces"))
        else:
            blank = int(np.sum(np.isnan(values)))
            if blank:
                flags.append(make_flag(FLAG_BAD_DATA, ch, f"{prefix}: {blank} blank {ch} cells (not readable on the "
                                                          f"paper), kept as NaN"))
            traces[ch] = values
    return CycleRecord(repetition=b.repetition, time=b.time, traces=traces, flags=flags + list(extra), label=b.label)


def _read_traces(paths: Sequence[Path], channels: Mapping[str, Channel]) -> tuple[list[CycleRecord], list[int],
                                                                                 list[float | None]]:
    """The cycles of the traces file(s) in the order of their ``cycle`` ids, the id and the
    confining pressure (None: not given) of each.

    Cycles are ordered by id, whatever the order of the files or of the blocks in a file (a
    folder listed by name gives cycle_10.csv before cycle_8.csv); a cycle that moved gets an
    ``import_order:cycle`` flag saying so."""
    blocks: list[_Block] = []
    seen: dict[int, str] = {}
    for path in paths:
        for b in _read_blocks(path, channels):
            if b.cid in seen:
                raise InputError(f"{b.where.replace(' line ', ': line ')}", b.cid,
                                 f"the rows of one cycle together (cycle {b.cid} also in {seen[b.cid]})")
            seen[b.cid] = b.where
            blocks.append(b)
    order = sorted(range(len(blocks)), key=lambda i: blocks[i].cid)
    cycles = []
    for index, i in enumerate(order):
        b, moved = blocks[i], []
        if i != index:
            moved = [make_flag("import_order", "cycle",
                               f"cycle {index} (cycle id {b.cid} in the traces file, repetition {b.repetition}): "
                               f"given as cycle {i} ({b.where}); the cycles are taken in the order of their ids")]
        cycles.append(_cycle_record(index, b, moved))
    return cycles, [blocks[i].cid for i in order], [blocks[i].sigma3 for i in order]


def _read_timing_lines(path: Path, ids: list[int]) -> dict[int, np.ndarray]:
    header, rows = _read_csv(path)
    f = path.name
    cols = [c for c in header if (s := _split_unit(c, "time")) and s[0] == "timing_line"]
    if set(header) != {"cycle", *cols} or len(cols) != 1:
        raise InputError(f"{f}: header", header, "columns 'cycle' and 'timing_line_s' (or 'timing_line_ms')")
    index = {c: i for i, c in enumerate(header)}
    cids = _ints([r[index["cycle"]] for _, r in rows], f"{f}: column 'cycle'")
    times = _units.to_si(_floats([r[index[cols[0]]] for _, r in rows], f"{f}: column {cols[0]!r}", blank_ok=False),
                         _units.factor(cols[0].rsplit("_", 1)[1], "time", f"{f}: column {cols[0]!r}"))
    out: dict[int, list[float]] = {}
    for (line, _), cid, t in zip(rows, cids, times):
        if cid not in ids:
            raise InputError(f"{f}: line {line}", cid, f"a cycle of the traces file(s) {sorted(ids)}")
        out.setdefault(cid, []).append(t)
    return {cid: np.array(v) for cid, v in out.items()}


_READING_FIELDS = {"burette_water": "volume", "burette_air": "volume", "dial_height": "length"}


def _read_readings(path: Path) -> list[Reading]:
    header, rows = _read_csv(path)
    f = path.name
    if "repetition" not in header:
        raise InputError(f"{f}: header", header, "a 'repetition' column")
    index = {c: i for i, c in enumerate(header)}
    values: dict[str, np.ndarray] = {}
    for col in header:
        if col in ("repetition", "label"):
            continue
        hit = None
        for name, dim in _READING_FIELDS.items():
            if col.startswith(name + "_") and (s := _split_unit(col, dim)) and s[0] == name:
                hit = (name, dim, s[1])
        if hit is None or hit[0] in values:
            raise InputError(f"{f}: column {col!r}", col,
                             "repetition, label, burette_water_<cm3|cc|ml|in3|m3>, burette_air_<...>, "
                             "dial_height_<in|mm|cm|m>, each once")
        name, dim, unit = hit
        values[name] = _units.to_si(_floats([r[index[col]] for _, r in rows], f"{f}: column {col!r}", blank_ok=True),
                                    _units.factor(unit, dim, f"{f}: column {col!r}"))
    reps = _ints([r[index["repetition"]] for _, r in rows], f"{f}: column 'repetition'")
    labels = [r[index["label"]] for _, r in rows] if "label" in index else [""] * len(rows)
    out = []
    for i, rep in enumerate(reps):
        kw = {k: (None if np.isnan(v[i]) else float(v[i])) for k, v in values.items()}
        out.append(Reading(repetition=rep, label=labels[i], **kw))
    return out


# =========================================================================== public import / export

def _paths(value: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    if isinstance(value, (str, os.PathLike)):
        return [Path(value)]
    paths = [Path(p) for p in value]
    if not paths:
        raise InputError("traces", value, "a CSV path or a non-empty list of CSV paths")
    return paths


def import_digitised(traces: str | os.PathLike | Sequence[str | os.PathLike], sheet: str | os.PathLike, *,
                     timing_lines: str | os.PathLike | None = None, readings: str | os.PathLike | None = None,
                     specimen: Specimen | None = None, metadata: Mapping[str, Any] | None = None) -> Record:
    """Import a digitised oscillograph record into a :class:`Record` (``source="digitised"``, SI).

    traces       : the long traces CSV, or a list of per-cycle CSVs (same columns), in any order:
                   the cycles are taken in the order of their ``cycle`` ids
    sheet        : the TOML calibration sheet (channels; optionally [specimen] and [record])
    timing_lines : optional CSV ``cycle,timing_line_s``
    readings     : optional CSV ``repetition,label,burette_water_cm3,burette_air_cm3,dial_height_in``
    specimen     : overrides the sheet's [specimen]
    metadata     : merged over the sheet's [record] table into ``start.metadata``

    A sheet channel without a column, or whose cells of a cycle are all blank, gives that cycle a
    ``missing_channel`` flag; blank cells among readable ones stay NaN under a ``bad_data`` flag
    (flags name the cycle by its index in the record and by its id in the file).  A
    ``confining_pressure_<unit>`` column becomes the metadata list ``"confining pressure [Pa]"``.
    Anything else wrong raises InputError naming the file, the line or column and the problem.
    """
    cal = read_calibration_sheet(sheet)
    cycles, ids, sigma3 = _read_traces(_paths(traces), cal.channels)
    if timing_lines is not None:
        lines = _read_timing_lines(Path(timing_lines), ids)
        cycles = [CycleRecord(repetition=c.repetition, time=c.time, traces=c.traces,
                              timing_lines=lines.get(cid, np.zeros(0)), flags=c.flags, label=c.label)
                  for c, cid in zip(cycles, ids)]
    merged = {**cal.metadata, **(metadata or {})}
    if any(v is not None for v in sigma3):
        merged = _with_sigma3(merged, sigma3, ids)
    start = Start(source="digitised", specimen=specimen if specimen is not None else cal.specimen,
                  metadata=merged)
    return Record(start=start, channels=cal.channels, cycles=cycles,
                  readings=_read_readings(Path(readings)) if readings is not None else [], stop=Stop("success"))


#: the metadata key of a per-cycle σ3 read from the traces' confining-pressure column (SI)
SIGMA3_KEY = "confining pressure [Pa]"


def _with_sigma3(metadata: dict[str, Any], sigma3: list[float | None], ids: list[int]) -> dict[str, Any]:
    """The metadata with the traces' per-cycle σ3 as a list (one per cycle, in record order)."""
    missing = [cid for cid, v in zip(ids, sigma3) if v is None]
    if missing:
        raise InputError(f"traces: cycle {missing[0]}, confining-pressure column", "blank",
                         "a confining pressure on every cycle (or no confining-pressure column)")
    for key in metadata:
        name = key.split("[")[0].strip().lower().replace("_", " ")
        if name in ("confining pressure", "sigma3"):
            raise InputError(f"sheet [record].{key}", metadata[key],
                             "no confining pressure in the sheet when the traces give one per cycle (one source)")
    return {**metadata, SIGMA3_KEY: [float(v) for v in sigma3]}


@dataclass(frozen=True)
class DigitisedFiles:
    """The files of a digitised record, as written by :func:`export_digitised`."""

    traces: list[Path]
    sheet: Path
    timing_lines: Path | None = None
    readings: Path | None = None

    def load(self, **kwargs: Any) -> Record:
        """:func:`import_digitised` of these files."""
        return import_digitised(self.traces, self.sheet, timing_lines=self.timing_lines, readings=self.readings,
                                **kwargs)


def export_digitised(record: Record, directory: str | os.PathLike, *, stem: str = "record",
                     per_cycle: bool = False, units: Mapping[str, str] | None = None) -> DigitisedFiles:
    """Write a record in the digitised CSV + calibration-sheet format into ``directory``.

    Files: ``<stem>_traces.csv`` (or ``<stem>_traces/cycle_<000001>.csv`` with ``per_cycle``),
    ``<stem>_calibration.toml``, and ``<stem>_timing_lines.csv`` / ``<stem>_readings.csv`` when
    the record has timing lines / readings. Cycles are numbered 1, 2, ... in the ``cycle`` column;
    a ``label`` column is written when a cycle has a label, a ``confining_pressure_<unit>`` column
    when the metadata holds one σ3 per cycle (``"confining pressure [Pa]"`` as a list).
    Numbers are in ``units`` (dimension -> unit, default :data:`US_CUSTOMARY`), written with the
    fewest digits that read back to the same SI float. The format does not carry events, truth,
    flags (other than blank cells), or the start block beyond specimen and flat metadata: use
    HDF5 for those.
    """
    u = _check_units(units)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    channels = normalise_channels(record.channels)
    lu, tu = u["length"], u["time"]
    lf, tf = _units.factor(lu, "length", "units.length"), _units.factor(tu, "time", "units.time")
    fmt = _units.format_inverse
    labels = any(c.label for c in record.cycles)
    sigma3 = record.start.metadata.get(SIGMA3_KEY)
    per_cycle_sigma3 = isinstance(sigma3, list) and len(sigma3) == len(record.cycles) and bool(sigma3)
    pu = u["pressure"]
    pf = _units.factor(pu, "pressure", "units.pressure")
    header = (["cycle", "repetition"] + (["label"] if labels else [])
              + ([f"confining_pressure_{pu}"] if per_cycle_sigma3 else [])
              + [f"time_{tu}"] + [f"{name}_{lu}" for name in channels])

    def rows(i: int, cycle: CycleRecord) -> list[list[str]]:
        cols = [[fmt(x, lf) for x in cycle.traces[name]] if name in cycle.traces else [""] * cycle.time.size
                for name in channels]
        head = [str(i + 1), str(cycle.repetition)] + ([cycle.label] if labels else []) + (
            [fmt(float(sigma3[i]), pf)] if per_cycle_sigma3 else [])
        return [[*head, fmt(t, tf), *(c[j] for c in cols)] for j, t in enumerate(cycle.time.tolist())]

    if per_cycle:
        folder = directory / f"{stem}_traces"
        folder.mkdir(exist_ok=True)
        traces = []
        for i, cycle in enumerate(record.cycles):
            traces.append(folder / f"cycle_{i + 1:06d}.csv")
            _write_csv(traces[-1], header, rows(i, cycle))
    else:
        traces = [directory / f"{stem}_traces.csv"]
        _write_csv(traces[0], header, (r for i, c in enumerate(record.cycles) for r in rows(i, c)))
    metadata = {k: v for k, v in record.start.metadata.items() if _toml_value(v) is not None}
    sheet = write_calibration_sheet(CalibrationSheet(channels, record.start.specimen, metadata),
                                    directory / f"{stem}_calibration.toml", units=u)
    timing = None
    if any(c.timing_lines.size for c in record.cycles):
        timing = directory / f"{stem}_timing_lines.csv"
        _write_csv(timing, ["cycle", f"timing_line_{tu}"],
                   ([str(i + 1), fmt(t, tf)] for i, c in enumerate(record.cycles) for t in c.timing_lines.tolist()))
    readings = None
    if record.readings:
        vu = u["volume"]
        vf = _units.factor(vu, "volume", "units.volume")
        readings = directory / f"{stem}_readings.csv"

        def cell(value: float | None, factor: float) -> str:
            return "" if value is None else fmt(value, factor)

        _write_csv(readings, ["repetition", "label", f"burette_water_{vu}", f"burette_air_{vu}", f"dial_height_{lu}"],
                   ([str(r.repetition), r.label, cell(r.burette_water, vf), cell(r.burette_air, vf),
                     cell(r.dial_height, lf)] for r in record.readings))
    return DigitisedFiles(traces=traces, sheet=sheet, timing_lines=timing, readings=readings)
