"""Rig description files (TOML): every value with its unit and its source; the typed
:class:`RigSpec` they load into (:meth:`RigSpec.replace` a value, :meth:`RigSpec.to_text` writes
the spec back as a rig file).

A rig file has one table per component; each parameter is an inline table
``name = { value = 500, unit = "psi", source = "assumed: ..." }`` (``unit = ""`` for a
dimensionless number; booleans and names take no unit).  Loading validates everything:
unknown tables or keys, a parameter without ``value`` or ``source``, a unit of the wrong
dimension, an out-of-range value — each is an :class:`~virtual_lab.errors.InputError`
naming the key path (``hydraulics.regulator_pressure``), the value and what is allowed.
Values are converted to SI with pint; the parameter dataclasses of ``virtual_lab.hardware``
(their ``UNITS`` and ``RANGES``) are the schema, and the versions of
``virtual_lab.hardware.registry`` the names the ``[fidelity]`` table accepts.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..constants import INCH
from ..errors import InputError, VirtualLabError, decode_text
from ..hardware import registry
from ..hardware.bridge_balance import BridgeBalanceParams
from ..hardware.burette import BuretteParams
from ..hardware.deflection import DeflectionParams
from ..hardware.galvanometer import GalvanometerParams
from ..hardware.hydraulics import SOLVERS, HydraulicParams
from ..hardware.load_cell import LoadCellParams
from ..hardware.reader import ReaderParams
from ..hardware.timer import TimerParams, ValveParams
from ..hardware.triaxial_cell import TriaxialCellParams
from ..hardware.validation import check_choice, check_ranges
from ..hardware.visicorder import VisicorderParams
from ..units import convert as convert_unit


@dataclass(frozen=True)
class TraceParams:
    """Position of one trace on the paper.

    zero_position : trace zero from the paper's reference edge [m]
    trace_width   : width of the light-spot trace [m]
    """

    zero_position: float = INCH
    trace_width: float = 0.000254
    UNITS = {"zero_position": "m", "trace_width": "m"}
    RANGES = {"zero_position": (0.0, 0.5), "trace_width": (1e-6, 0.005)}

    def __post_init__(self):
        check_ranges(self)


@dataclass(frozen=True)
class RigParams:
    """Whole-rig settings.

    internal_rate : sampling rate of the internal simulation of a recorded cycle [Hz]
    specimen_points : specimen solves per load pulse (loading + unloading branch) [-]
    hydraulic_solver : "trapezoid" (compiled, fixed step at the internal rate) or "radau"
                    (scipy's stiff solver at ``hydraulic_rtol``, the reference)
    hydraulic_rtol : relative tolerance of the Radau solver [-] (used only with
                    ``hydraulic_solver = "radau"``; its atol stays 1e-12 m on the displacement)
    """

    internal_rate: float = 2_000.0
    specimen_points: int = 96
    hydraulic_solver: str = "trapezoid"
    hydraulic_rtol: float = 1e-6
    UNITS = {"internal_rate": "Hz", "specimen_points": "", "hydraulic_solver": "", "hydraulic_rtol": ""}
    RANGES = {"internal_rate": (100.0, 1e6), "specimen_points": (4, 100_000), "hydraulic_rtol": (1e-13, 1e-2)}

    def __post_init__(self):
        check_choice("hydraulic_solver", self.hydraulic_solver, SOLVERS)
        check_ranges(self)


#: table name -> parameter dataclass (a dotted name is a nested table)
SCHEMA: dict[str, type] = {
    "rig": RigParams,
    "timer": TimerParams,
    "valve": ValveParams,
    "hydraulics": HydraulicParams,
    "cell": TriaxialCellParams,
    "load_cell": LoadCellParams,
    "deflection": DeflectionParams,
    "balance.load": BridgeBalanceParams,
    "balance.deflection": BridgeBalanceParams,
    "galvanometer.load": GalvanometerParams,
    "galvanometer.deflection": GalvanometerParams,
    "trace.load": TraceParams,
    "trace.deflection": TraceParams,
    "visicorder": VisicorderParams,
    "reader": ReaderParams,
    "burette": BuretteParams,
}

META_KEYS = {"name", "description"}


@dataclass(frozen=True)
class RigSpec:
    """A validated rig file: the parameters of each table (``params``: table -> parameter
    dataclass, SI), the version of each component (``fidelity``), name, description, the source
    of every value, and the text it was read from.

    Immutable: :meth:`replace` and :meth:`with_fidelity` return a changed copy, validated as the
    file is; :attr:`text` is the file's own text, or for a changed copy its :meth:`to_text`.
    Specs are equal when their contents are (whatever their texts and paths).
    """

    name: str
    description: str
    params: dict[str, Any]
    fidelity: dict[str, str]
    sources: dict[str, str] = field(default_factory=dict)
    file_text: str | None = field(default=None, compare=False, repr=False)
    path: str = field(default="", compare=False)

    @functools.cached_property
    def text(self) -> str:
        """The rig file text: as read, or :meth:`to_text` for a changed spec."""
        return self.file_text if self.file_text is not None else self.to_text()

    def with_fidelity(self, **changes: str) -> "RigSpec":
        """A copy with components at other versions, e.g. ``with_fidelity(galvanometer="static")``."""
        fid = dict(self.fidelity)
        for k, v in changes.items():
            registry.check_version(k, v)
            fid[k] = v
        return dataclasses.replace(self, fidelity=fid, file_text=None)

    def replace(self, key: str, value, source: str | None = None) -> "RigSpec":
        """A copy with one value changed.  ``key``: ``table.field`` (``"rig.internal_rate"``,
        ``"balance.load.drift_rms"``) or ``fidelity.<component>``; ``value`` in SI (the unit of
        the parameter's ``UNITS``), validated as the rig file is (InputError naming ``key``);
        ``source``: where the value comes from (default: that it was replaced, and the old value)."""
        return self.replace_values({key: value}, source)

    def replace_values(self, changes: dict, source: str | None = None) -> "RigSpec":
        """A copy with several values changed at once (``{key: value}`` as :meth:`replace`
        takes them; each table is validated once, with all its changes)."""
        params, sources, fidelity = dict(self.params), dict(self.sources), {}
        tables: dict[str, dict] = {}
        for key, value in changes.items():
            if not isinstance(key, str) or "." not in key:
                raise InputError("key", key, "a dotted name table.field, e.g. rig.internal_rate")
            table, name = key.rsplit(".", 1)
            if table == "fidelity":
                fidelity[name] = value
                continue
            if table not in SCHEMA:
                raise InputError(key, value, "a key of one of the tables " + ", ".join(SCHEMA) + " or fidelity")
            fields_ = {f.name: f for f in dataclasses.fields(SCHEMA[table])}
            if name not in fields_:
                raise InputError(key, value, "one of " + ", ".join(f"{table}.{f}" for f in fields_))
            unit = SCHEMA[table].UNITS.get(name, "")
            if isinstance(value, (tuple, list)):
                value = [v.item() if hasattr(v, "item") else v for v in value]
            elif hasattr(value, "item") and not isinstance(value, (bool, str)):
                value = value.item()  # a numpy scalar
            entry = {"value": value,
                     "source": source or f"replaced by RigSpec.replace (was {getattr(self.params[table], name)!r})"}
            if not isinstance(value, (bool, str)):
                entry["unit"] = unit
            f = fields_[name]
            default = f.default if f.default is not dataclasses.MISSING else None
            tables.setdefault(table, {})[name] = (_convert(key, entry, unit, default), entry)
            sources[key] = entry["source"]
        for table, new in tables.items():
            old = params[table]
            kwargs = {f.name: getattr(old, f.name) for f in dataclasses.fields(old)}
            kwargs.update({name: v for name, (v, _) in new.items()})
            params[table] = _construct(table, SCHEMA[table], kwargs, {name: e for name, (_, e) in new.items()})
        out = dataclasses.replace(self, params=params, sources=sources, file_text=None)
        return out.with_fidelity(**fidelity) if fidelity else out

    def to_text(self) -> str:
        """The spec as a rig file (values in SI with their units and sources) that
        :func:`parse_rig_text` reads back to an equal spec."""
        lines = ["# rig file written by virtual_lab.rig.rigfile.RigSpec.to_text (values in SI)",
                 f"name = {_toml_string(self.name)}", f"description = {_toml_string(self.description)}"]
        for table, cls in SCHEMA.items():
            lines += ["", f"[{table}]"]
            for f in dataclasses.fields(cls):
                value = getattr(self.params[table], f.name)
                if value is None:
                    continue  # an optional parameter not given
                source = _toml_string(self.sources.get(f"{table}.{f.name}", "unknown"))
                if isinstance(value, bool):
                    lines.append(f"{f.name} = {{ value = {'true' if value else 'false'}, source = {source} }}")
                elif isinstance(value, str):
                    lines.append(f"{f.name} = {{ value = {_toml_string(value)}, source = {source} }}")
                else:
                    shown = ("[" + ", ".join(map(_toml_number, value)) + "]" if isinstance(value, tuple)
                             else _toml_number(value))
                    unit = _toml_string(cls.UNITS.get(f.name, ""))
                    lines.append(f"{f.name} = {{ value = {shown}, unit = {unit}, source = {source} }}")
        lines += ["", "[fidelity]"] + [f"{k} = {_toml_string(v)}" for k, v in self.fidelity.items()]
        return "\n".join(lines) + "\n"


def _toml_string(text) -> str:
    return json.dumps(str(text), ensure_ascii=False)  # JSON's string escapes are TOML's basic-string escapes


def _toml_number(value) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))  # repr: the shortest exact form


def _convert(path: str, entry: Any, si_unit: str, default: Any):
    if not isinstance(entry, dict):
        raise InputError(path, entry, "an inline table { value = ..., unit = \"...\", source = \"...\" }")
    unknown = set(entry) - {"value", "unit", "source"}
    if unknown:
        raise InputError(f"{path}.{sorted(unknown)[0]}", entry[sorted(unknown)[0]], "only the keys value, unit, source")
    if "value" not in entry:
        raise InputError(path, entry, "a value (missing)")
    if not isinstance(entry.get("source"), str) or not entry["source"].strip():
        raise InputError(f"{path}.source", entry.get("source"), "a non-empty source: report page/figure, a reference, or 'assumed: <reason>'")
    value = entry["value"]
    unit = entry.get("unit", None)
    numeric = not isinstance(default, (bool, str)) and default is not None or si_unit not in ("", None)
    if isinstance(default, bool) or isinstance(default, str):
        numeric = False
    if isinstance(value, bool) or isinstance(value, str):
        if numeric:
            raise InputError(f"{path}.value", value, f"a number with a unit convertible to '{si_unit or 'dimensionless'}'")
        if unit not in (None, ""):
            raise InputError(f"{path}.unit", unit, "no unit for a boolean or a name")
        if isinstance(default, bool) and not isinstance(value, bool):
            raise InputError(f"{path}.value", value, "true or false")
        return value
    values = value if isinstance(value, list) else [value]
    if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise InputError(f"{path}.value", value, "a number (or a list of numbers)")
    if unit is None:
        raise InputError(f"{path}.unit", None, f"a unit convertible to '{si_unit or 'dimensionless'}' (use \"\" for a pure number)")
    out = []
    for v in values:
        if not math.isfinite(float(v)):
            raise InputError(f"{path}.value", v, "a finite number")
        if si_unit in ("", "1") and unit == "":
            out.append(v)
            continue
        if unit == si_unit:  # already SI (pint's identity conversion is exact: skip it)
            out.append(float(v))
            continue
        try:  # pint's own factors for the usual units (no pint import), pint for the others
            out.append(float(convert_unit(float(v), unit or "dimensionless", si_unit or "dimensionless")))
        except Exception as exc:  # pint raises several error types
            raise InputError(f"{path}.unit", unit, f"a unit convertible to '{si_unit or 'dimensionless'}' ({type(exc).__name__})") from None
    if isinstance(default, int) and not isinstance(default, bool):
        if not all(float(o).is_integer() for o in out):
            raise InputError(f"{path}.value", value, "an integer")
        out = [int(o) for o in out]
    if isinstance(value, list):
        return tuple(out)
    return out[0]


def _build(table_path: str, cls: type, table: Any):
    if not isinstance(table, dict):
        raise InputError(table_path, table, "a table")
    fields_ = {f.name: f for f in dataclasses.fields(cls)}
    units = getattr(cls, "UNITS", {})
    kwargs = {}
    for key, entry in table.items():
        if key not in fields_:
            raise InputError(f"{table_path}.{key}", entry if not isinstance(entry, dict) else entry.get("value"),
                             "one of " + ", ".join(fields_))
        f = fields_[key]
        default = f.default if f.default is not dataclasses.MISSING else None
        kwargs[key] = _convert(f"{table_path}.{key}", entry, units.get(key, ""), default)
    for name, f in fields_.items():
        if name not in kwargs and not (f.default is None):
            raise InputError(f"{table_path}.{name}", None, "a value (every parameter of the rig is given, with its source)")
    return _construct(table_path, cls, kwargs, table)


def _construct(table_path: str, cls: type, kwargs: dict, table: dict):
    """``cls(**kwargs)``, its InputError named by the key path, with the value as ``table`` (the
    file's entries) gives it and the allowed range in SI."""
    units = getattr(cls, "UNITS", {})
    try:
        return cls(**kwargs)
    except InputError as exc:
        key = exc.field.split(".")[-1]
        shown = table.get(key, {}).get("value") if isinstance(table.get(key), dict) else exc.value
        unit = table.get(key, {}).get("unit", "") if isinstance(table.get(key), dict) else ""
        raise InputError(f"{table_path}.{exc.field}", f"{shown} {unit}".strip(),
                         f"{exc.allowed} (in SI: {units.get(key, '') or 'dimensionless'})") from None
    except (TypeError, ValueError) as exc:
        raise InputError(table_path, kwargs, str(exc)) from None


def _tables(doc: dict, prefix: str = ""):
    """Flatten nested tables to dotted names, stopping at parameter tables."""
    for key, val in doc.items():
        name = f"{prefix}{key}"
        if name in SCHEMA or name == "fidelity" or key in META_KEYS and not prefix:
            yield name, val
        elif isinstance(val, dict) and any(s.startswith(name + ".") for s in SCHEMA):
            yield from _tables(val, name + ".")
        else:
            yield name, val


def parse_rig_text(text: str, path: str = "<string>") -> RigSpec:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, "TOML", f"valid TOML ({exc})") from None
    params: dict[str, Any] = {}
    sources: dict[str, str] = {}
    fidelity = {k: "full" for k in registry.COMPONENTS}
    meta = {"name": Path(path).stem, "description": ""}
    for name, val in _tables(doc):
        if name in META_KEYS:
            if not isinstance(val, str):
                raise InputError(name, val, "a string")
            meta[name] = val
        elif name == "fidelity":
            if not isinstance(val, dict):
                raise InputError("fidelity", val, "a table component = \"full\" | \"static\" | \"ideal\"")
            for comp, fv in val.items():
                registry.check_version(comp, fv)
                fidelity[comp] = fv
        elif name in SCHEMA:
            params[name] = _build(name, SCHEMA[name], val)
            for key, entry in val.items():
                sources[f"{name}.{key}"] = entry["source"]
        else:
            raise InputError(name, "(table)", "one of the tables " + ", ".join(list(SCHEMA) + ["fidelity", "name", "description"]))
    missing = [s for s in SCHEMA if s not in params]
    if missing:
        raise InputError(missing[0], None, "a table (every component of the rig is described)")
    return RigSpec(meta["name"], meta["description"], params, fidelity, sources, text, str(path))


def build_components(spec: RigSpec, tables=None) -> dict[str, Any]:
    """The hardware of a rig spec, built in one loop from ``virtual_lab.hardware.registry``: table
    -> component at the spec's version of it, for every table of ``tables`` (default: all of
    :data:`SCHEMA`) that is a component (``balance.load`` is a ``balance``; ``rig`` and the
    ``trace`` tables are settings, not components)."""
    out = {}
    for table in SCHEMA if tables is None else tables:
        component = table.split(".")[0]
        if component in registry.COMPONENTS:
            out[table] = registry.build(component, spec.fidelity[component], spec.params[table])
    return out


def load_rig(path: str | Path) -> RigSpec:
    """Read and validate a rig file."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError("--rig", str(path), f"a readable rig file ({exc.strerror})") from None
    return parse_rig_text(decode_text(data, p), str(p))


class RigFileError(VirtualLabError):
    """Raised for rig files that cannot be used at all."""
