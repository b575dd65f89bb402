"""Values keyed with their units in brackets: ``"piston diameter [in]" = 1.0``.

The operator's data sheet (:mod:`.sheet`), the reduction's config files and the metadata of a
record carry numbers this way.  The units are read from the one unit table for parsing files
(:mod:`._units`, exact factors, no pint), plus areas (a length unit squared), compliances
(length per force), velocities and force per pressure.

References
----------
NIST Special Publication 811 (2008), Appendix B (exact factors of in, lbf, lb, psi).
"""

from __future__ import annotations

import math
import re
from typing import Any, Mapping

from virtual_lab.errors import InputError

from . import _units

_KEY = re.compile(r"^\s*(?P<name>[^\[\]]*?)\s*(\[(?P<unit>[^\[\]]*)\])?\s*$")

#: dimension -> SI spelling used in messages
SI_SPELLING = {"length": "m", "force": "N", "pressure": "Pa", "mass": "kg", "volume": "m^3",
               "dimensionless": "-", "area": "m^2", "compliance": "m/N", "velocity": "m/s",
               "force_per_pressure": "N/Pa", "time": "s"}


def normalise(name: str) -> str:
    """Key name without units, lower case, single spaces (``"Piston_Diameter"`` -> ``"piston diameter"``)."""
    return " ".join(name.replace("_", " ").lower().split())


def split_key(key: str) -> tuple[str, str | None]:
    """``"piston diameter [in]"`` -> ``("piston diameter", "in")``; no brackets -> unit None."""
    m = _KEY.match(key)
    if not m:
        return normalise(key), None
    return normalise(m["name"]), (m["unit"].strip() if m["unit"] is not None else None)


def unit_factor(unit: str, dimension: str, field: str) -> float:
    """Exact factor from ``unit`` to SI for ``dimension``; InputError naming ``field`` otherwise."""
    if dimension == "area":
        for suffix in ("^2", "2", "**2"):
            if unit.endswith(suffix) and unit[: -len(suffix)] in _units.UNITS["length"]:
                return _units.UNITS["length"][unit[: -len(suffix)]] ** 2
        raise InputError(field, unit, "an area unit: m^2, mm^2, cm^2, in^2, ft^2")
    if dimension == "compliance":
        return _units.ratio_factor(unit, "length", "force", field)
    if dimension == "force_per_pressure":
        return _units.ratio_factor(unit, "force", "pressure", field)
    if dimension == "velocity":
        parts = unit.split("/")
        if len(parts) == 2 and parts[0].strip() in _units.UNITS["length"] and parts[1].strip() in _units.UNITS["time"]:
            return _units.UNITS["length"][parts[0].strip()] / _units.UNITS["time"][parts[1].strip()]
        raise InputError(field, unit, "a velocity unit such as m/s, mm/s, in/s")
    return _units.factor(unit, dimension, field)


def number(value: Any, field: str) -> float:
    """A finite real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(field, value, "a number")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(field, value, "a finite number")
    return x


class KeyedMapping:
    """Look values up by unit-free name in a mapping whose keys carry units in brackets.

    ``where`` prefixes error fields (``"metadata.cell"``, ``"config.toml: cell"``).  Every key
    must be used (``check_all_used``) so that a misspelt key is an error, not a silent default.
    """

    def __init__(self, mapping: Mapping[str, Any], where: str):
        if not isinstance(mapping, Mapping):
            raise InputError(where, mapping, "a table of values keyed with units, e.g. {'piston diameter [m]': 0.0254}")
        self.where = where
        self.items: dict[str, tuple[str, str | None, Any]] = {}
        for key, value in mapping.items():
            if not isinstance(key, str):
                raise InputError(where, key, "text keys")
            name, unit = split_key(key)
            if name in self.items:
                raise InputError(f"{where}.{key}", value, f"one value for {name!r} (given twice)")
            self.items[name] = (key, unit, value)
        self.used: set[str] = set()

    def has(self, name: str) -> bool:
        return normalise(name) in self.items

    def raw(self, name: str, default: Any = None) -> Any:
        name = normalise(name)
        if name not in self.items:
            return default
        self.used.add(name)
        return self.items[name][2]

    def quantity(self, name: str, dimension: str, default: float | None = None, *,
                 lo: float | None = None, lo_open: bool = False) -> float | None:
        """The value of ``name`` in SI (its bracketed unit converted), or ``default`` if absent."""
        name = normalise(name)
        if name not in self.items:
            return default
        self.used.add(name)
        key, unit, value = self.items[name]
        field = f"{self.where}.{key}"
        if unit is None:
            raise InputError(field, value, f"a key with its unit in brackets, e.g. '{name} [{SI_SPELLING[dimension]}]'")
        x = number(value, field) * unit_factor(unit, dimension, field)
        if lo is not None and (x <= lo if lo_open else x < lo):
            raise InputError(field, value, f"a number {'>' if lo_open else '>='} {lo:g} {SI_SPELLING[dimension]}")
        return x

    def quantities(self, name: str, dimension: str) -> list[float] | None:
        """A list of numbers with one unit (``"force [lbf]" = [0, 100, 200]``), in SI."""
        name = normalise(name)
        if name not in self.items:
            return None
        self.used.add(name)
        key, unit, value = self.items[name]
        field = f"{self.where}.{key}"
        if unit is None:
            raise InputError(field, value, f"a key with its unit in brackets, e.g. '{name} [{SI_SPELLING[dimension]}]'")
        if not isinstance(value, (list, tuple)):
            raise InputError(field, value, "a list of numbers")
        f = unit_factor(unit, dimension, field)
        return [number(v, f"{field}[{i}]") * f for i, v in enumerate(value)]

    def text(self, name: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str | None:
        value = self.raw(name, None)
        if value is None:
            return default
        field = f"{self.where}.{normalise(name)}"
        if not isinstance(value, str):
            raise InputError(field, value, "text")
        if choices is not None and value not in choices:
            raise InputError(field, value, "one of " + ", ".join(choices))
        return value

    def check_all_used(self) -> None:
        unused = [self.items[n][0] for n in self.items if n not in self.used]
        if unused:
            raise InputError(f"{self.where}.{unused[0]}", self.items[normalise(split_key(unused[0])[0])][2],
                             "a known key (misspelt?)")


def non_negative(field: str, value: Any, *, positive: bool = False) -> float:
    """A finite number >= 0 (> 0 with ``positive``); InputError naming ``field`` otherwise."""
    x = number(value, field)
    if x < 0 or (positive and x == 0):
        raise InputError(field, value, f"a finite number {'>' if positive else '>='} 0")
    return x
