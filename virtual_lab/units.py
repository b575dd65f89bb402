"""Units at the edges: parse user quantities into SI, display SI values in a unit system.

Two unit systems (``SYSTEMS``):

* ``"us"`` — US customary, the report's units: stress [psi], length [in], force [lb]
  (pound-force), energy [in·lb];
* ``"si"`` — stress [Pa], length [m], force [N], energy [J].

Everything inside ``virtual_lab`` is SI; this module converts at the command line and in
display, and :func:`to_si` converts the values of the Python API (bare numbers are SI there).  A bare number is in the chosen system's unit; a text with a unit (``"30 psi"``,
``"206.8 kPa"``, ``"0.5 in"``, ``"5e6 psi"``) is parsed with pint.  A mass unit where a force
is expected (``"10 lb"``, ``"2 lb/in^2"``, ``"3 in*lb"``) means its weight under standard
gravity, as in the report (lb = lbf).  Bare numbers never touch pint, and neither do the
units of :data:`PINT_FACTORS` (those of the shipped rig files, protocols and examples): their
factors are pint's own, frozen, so a value converted by the table is bit for bit what pint gives.
Importing pint (which imports dask when it is installed) and building its registry take about a
second; that happens only for a unit outside the table, on first use (:func:`registry`, with
pint's registry cache).

References
----------
NIST Special Publication 811 (2008), Appendix B: 1 in = 0.0254 m exactly,
1 lbf = 4.448 221 615 260 5 N exactly, hence 1 psi = 6894.757 293 168 361 Pa.
"""

from __future__ import annotations

import functools
import math
import re
from numbers import Real

import numpy as np

from .errors import InputError

from .constants import INCH as _IN
from .constants import POUND_FORCE as _LBF

KINDS = ("stress", "modulus", "length", "force", "energy", "time", "strain", "dimensionless")

#: system -> kind -> (label, factor to SI: value_si = value * factor)
SYSTEMS: dict[str, dict[str, tuple[str, float]]] = {
    "us": {
        "stress": ("psi", _LBF / _IN**2),
        "length": ("in", _IN),
        "force": ("lb", _LBF),
        "energy": ("in*lb", _IN * _LBF),
        "time": ("s", 1.0),
        "strain": ("in/in", 1.0),
        "dimensionless": ("", 1.0),
    },
    "si": {
        "stress": ("Pa", 1.0),
        "length": ("m", 1.0),
        "force": ("N", 1.0),
        "energy": ("J", 1.0),
        "time": ("s", 1.0),
        "strain": ("m/m", 1.0),
        "dimensionless": ("", 1.0),
    },
}
UNIT_SYSTEMS = tuple(SYSTEMS)

#: SI unit of each kind as pint spells it (the target of a parsed quantity).
_SI_UNIT = {"stress": "Pa", "length": "m", "force": "N", "energy": "J", "time": "s", "strain": "",
            "dimensionless": ""}
_EXAMPLES = {
    "stress": "'30 psi', '206.8 kPa'",
    "length": "'0.1 in', '2.54 mm'",
    "force": "'10 lb', '44.5 N'",
    "energy": "'0.001 in*lb', '1e-4 J'",
    "time": "'0.05 s', '50 ms'",
    "strain": "'0.001', '0.1 %'",
    "dimensionless": "'0.2'",
}


#: pint's conversion factors (pint 0.25, default registry) for the units the shipped files and
#: the examples use: (unit as written, target unit as the code spells it) -> factor, such that
#: pint's ``Quantity(v, unit).to(target).magnitude`` is ``v * factor`` for every float v (pint
#: converts multiplicative units by one multiplication with this factor).  A mass unit where a
#: force is meant has the factor of its weight under standard gravity, as :func:`parse_quantity`
#: converts it with pint (``"10 lb"`` -> ``10 * 4.4482216152605005`` N).  Frozen so that the
#: rig files and protocols are read without importing pint; ``tests/unit/test_units_table.py``
#: checks every entry against pint, value by value.
PINT_FACTORS: dict[tuple[str, str], float] = {
    # rig files (virtual_lab.rig.rigfile: the SI unit of each parameter)
    ("1/K", "1/K"): 1.0, ("Hz", "Hz"): 1.0, ("MPa", "Pa"): 1000000.0, ("N/Pa", "N/Pa"): 1.0,
    ("Pa", "Pa"): 1.0, ("V", "V"): 1.0, ("cm**3", "m**3"): 1.0000000000000002e-06, ("in", "m"): 0.0254,
    ("in**2", "m^2"): 0.00064516, ("in**3", "m^3"): 1.6387063999999996e-05, ("in/s", "m/s"): 0.0254,
    ("kg/m**3", "kg/m^3"): 1.0, ("lbf", "N"): 4.4482216152605005, ("m/A", "m/A"): 1.0, ("m/N", "m/N"): 1.0,
    ("m/s", "m/s"): 1.0, ("ohm", "ohm"): 1.0, ("psi", "Pa"): 6894.7572931683635,
    ("rpm", "rad/s"): 0.10471975511965977, ("s", "s"): 1.0, ("m", "m"): 1.0,
    # quantities typed by people (parse_quantity's kinds; protocols' times and strains)
    ("ksi", "Pa"): 6894757.293168363, ("kPa", "Pa"): 1000.0, ("GPa", "Pa"): 1000000000.0,
    ("lbf/in^2", "Pa"): 6894.7572931683635, ("lb/in^2", "Pa"): 6894.7572931683635,
    ("lbf/in**2", "Pa"): 6894.7572931683635, ("lb/in**2", "Pa"): 6894.7572931683635,
    ("mm", "m"): 0.001, ("cm", "m"): 0.01, ("ft", "m"): 0.30479999999999996, ("um", "m"): 1e-06,
    ("N", "N"): 1.0, ("kN", "N"): 1000.0, ("lb", "N"): 4.4482216152605005,
    ("in*lb", "J"): 0.11298482902761671, ("in*lbf", "J"): 0.1129848290276167, ("J", "J"): 1.0,
    ("ms", "s"): 0.001, ("min", "s"): 60.0, ("h", "s"): 3600.0, ("hour", "s"): 3600.0, ("day", "s"): 86400.0,
    ("%", "dimensionless"): 0.01, ("%", ""): 0.01,
}
#: offset units: (unit, target) -> (scale, offset, factor): pint converts them as
#: ``(v * scale + offset) * factor``.
PINT_OFFSETS: dict[tuple[str, str], tuple[float, float, float]] = {
    ("degC", "K"): (1.0, 273.15, 1.0),
}
#: a quantity as people write it: a number, then the unit ("30 psi", "0.2 s", "5 %")
_NUMBER_UNIT = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)\s*")


@functools.cache
def registry():
    """The module's pint ``UnitRegistry``, built on first use, from pint's registry cache
    (``cache_folder=":auto:"``: about 0.1 s instead of 1 s once the cache exists; a registry
    built from the definitions when the cache cannot be used)."""
    import pint

    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except Exception:  # noqa: BLE001 — an unwritable cache folder, an old pint: build it afresh
        return pint.UnitRegistry()


def convert(value: float, unit: str, target: str) -> float:
    """``value`` [unit] in ``target`` (pint's spelling of both): by :data:`PINT_FACTORS` when the
    pair is there (no pint), by pint otherwise, the same doubles either way.  Raises what pint
    raises for an unknown unit or a wrong dimension."""
    key = (unit, target)
    factor_ = PINT_FACTORS.get(key)
    if factor_ is not None:
        return value * factor_
    if key in PINT_OFFSETS:
        scale, offset, factor_ = PINT_OFFSETS[key]
        return (value * scale + offset) * factor_
    return pint_convert(value, unit, target)


def pint_convert(value: float, unit: str, target: str) -> float:
    """``value`` [unit] in ``target`` by pint (what :func:`convert` does without its table)."""
    return float(registry().Quantity(value, unit).to(target).magnitude)


def table_quantity(text: str, target: str) -> float | None:
    """A text "<number> <unit>" in ``target`` when its unit is in the table (no pint), else None
    (pint reads it: ``Quantity(text).to(target)``, the same double for the table's units)."""
    match = _NUMBER_UNIT.fullmatch(text)
    if match is None:
        return None
    number, unit = match.groups()
    key = (unit, target)
    if key in PINT_FACTORS:  # (pint refuses offset units in a text: "20 degC" is left to it)
        # pint reads an integer token as an int ("-0" is 0, not -0.0), any other as a float
        value = int(number) if number.lstrip("+-").isdigit() else float(number)
        return float(convert(value, unit, target))
    return None


def _kind(kind: str) -> str:
    """Canonical kind: ``modulus`` is a stress."""
    if kind == "modulus":
        return "stress"
    if kind not in _SI_UNIT:
        raise InputError("kind", kind, "one of " + ", ".join(KINDS))
    return kind


def _system(system: str) -> dict[str, tuple[str, float]]:
    try:
        return SYSTEMS[system]
    except KeyError:
        raise InputError("units", system, "one of " + ", ".join(UNIT_SYSTEMS)) from None


def unit_label(kind: str, system: str) -> str:
    """Display label of ``kind`` in ``system``, e.g. ``unit_label("stress", "us") == "psi"``."""
    return _system(system)[_kind(kind)][0]


def factor(kind: str, system: str) -> float:
    """Factor from the display unit of ``kind`` in ``system`` to SI (value_si = value * factor)."""
    return _system(system)[_kind(kind)][1]


def allowed_text(kind: str, system: str) -> str:
    """What a value of ``kind`` may be written as, for error messages."""
    kind = _kind(kind)
    label = unit_label(kind, system)
    if not label:
        return f"a finite number, e.g. {_EXAMPLES[kind]}"
    return f"a finite number in {label} or a {kind} with its unit, e.g. {_EXAMPLES[kind]}"


def parse_quantity(value, kind: str, system: str, field: str) -> float:
    """A user value as an SI float.

    value  : a number (in ``system``'s unit of ``kind``) or a text: a bare number, likewise,
             or a quantity with a unit, parsed by pint and converted to SI.
    kind   : ``stress``/``modulus`` [Pa], ``length`` [m], ``force`` [N], ``energy`` [J],
             ``strain``/``dimensionless`` [-].
    system : ``"us"`` or ``"si"``.
    field  : the name to blame in an error (a CLI option such as ``"--sigma3"``).

    Raises InputError(field, value, allowed) for an unparsable text, a wrong dimension
    (``"30 in"`` for a stress) or a non-finite value.
    """
    kind = _kind(kind)
    fac = factor(kind, system)
    if isinstance(value, Real) and not isinstance(value, bool):
        number = float(value)
        if not math.isfinite(number):
            raise InputError(field, value, allowed_text(kind, system))
        return number * fac
    if not isinstance(value, str) or not value.strip():
        raise InputError(field, value, allowed_text(kind, system))
    text = value.strip()
    try:
        number = float(text)
    except ValueError:
        if not has_number(text) or "," in text:
            # pint alone would read "psi" as 1 psi and "ksi" as 1000 psi (a unit is not a value),
            # and "1,2" as a tuple
            raise InputError(field, value, allowed_text(kind, system)) from None
        return _parse_with_unit(value, text, kind, system, field)
    if not math.isfinite(number):
        raise InputError(field, value, allowed_text(kind, system))
    return number * fac


def _parse_with_unit(value: str, text: str, kind: str, system: str, field: str) -> float:
    number = table_quantity(text, _SI_UNIT[kind])
    if number is None:
        return _parse_with_pint(value, text, kind, system, field)
    if not math.isfinite(number):
        raise InputError(field, value, allowed_text(kind, system))
    return number


def _parse_with_pint(value: str, text: str, kind: str, system: str, field: str) -> float:
    ureg = registry()
    try:
        q = ureg.Quantity(text)
    except Exception:  # noqa: BLE001 — pint's parser raises many types (AssertionError, TokenError, ...) on bad text
        raise InputError(field, value, allowed_text(kind, system)) from None
    target = ureg.Quantity(1.0, _SI_UNIT[kind])
    if not q.check(target.dimensionality):
        # a mass unit where a force is meant: its weight under standard gravity (lb = lbf)
        weight = q * ureg.Quantity(1.0, "standard_gravity")
        if q.dimensionality.get("[mass]", 0) == 1 and weight.check(target.dimensionality):
            q = weight
        else:
            raise InputError(field, value, allowed_text(kind, system)) from None
    try:
        number = float(q.to(target.units).magnitude)
    except (TypeError, ValueError):  # array or complex magnitudes
        raise InputError(field, value, allowed_text(kind, system)) from None
    if not math.isfinite(number):
        raise InputError(field, value, allowed_text(kind, system))
    return number


#: a text quantity must start with its number ("30 psi"); pint alone would read "psi" as 1 psi
_LEADING_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def has_number(text: str) -> bool:
    """Whether a text quantity starts with its number (``"30 psi"``, ``"-2.5e3 Pa"``), as every
    value must: pint alone reads a bare unit (``"psi"``) as one of it."""
    return _LEADING_NUMBER.match(text) is not None


def to_display(value_si, kind: str, system: str):
    """SI value(s) in ``system``'s unit of ``kind``; ``None`` stays ``None``; arrays stay arrays."""
    if value_si is None:
        return None
    fac = factor(kind, system)
    if isinstance(value_si, np.ndarray):
        return value_si / fac
    return float(value_si) / fac


# --------------------------------------------------------------------------- the Python API


def _is_quantity(value) -> bool:
    """A pint Quantity of any registry, recognised without importing pint."""
    return hasattr(value, "magnitude") and hasattr(value, "units") and not isinstance(value, (str, bytes))


def to_si(value, kind: str, field: str):
    """A value of the Python API (``virtual_lab.Specimen``, ``virtual_lab.reduce``, ...) in SI.

    value : a number or an array of numbers, already SI for ``kind`` ([Pa], [m], [N], [J],
            [s], [-]) — bare numbers never touch pint; a text with a number and its unit
            (``"30 psi"``, ``"206.8 kPa"``, ``"0.1 in"``; a text with a number only is SI;
            ``"psi"`` without a number is refused); a pint Quantity, scalar or array, of any
            unit registry; or a list/tuple of any of these (converted item by item).
    kind  : as :func:`parse_quantity` (``stress``/``modulus``, ``length``, ``force``,
            ``energy``, ``time``, ``strain``/``dimensionless``).
    field : the name to blame in an error (the API's parameter name, e.g. ``"modulus"``).

    Returns a float for a scalar, a float ndarray otherwise.  Raises InputError(field, value,
    allowed) for a value that is not a finite number of the right dimension.
    """
    kind = _kind(kind)
    allowed = f"a finite number [{_SI_UNIT[kind] or '-'}] or a text or pint quantity with its unit, e.g. {_EXAMPLES[kind]}"
    if isinstance(value, str):
        if not has_number(value):
            raise InputError(field, value, allowed)
        try:
            return parse_quantity(value, kind, "si", field)
        except InputError:
            raise InputError(field, value, allowed) from None
    if _is_quantity(value):
        try:
            magnitude = np.asarray(value.magnitude, dtype=float)
            factor = parse_quantity(f"1 {value.units}", kind, "si", field)
        except (InputError, TypeError, ValueError):
            raise InputError(field, value, allowed) from None
        return _finite_si(magnitude * factor, value, field, allowed)
    if isinstance(value, (list, tuple)) and any(isinstance(v, (str, list, tuple)) or _is_quantity(v) for v in value):
        items = [to_si(v, kind, field) for v in value]
        try:
            return np.array(items, dtype=float)
        except ValueError:  # ragged nesting
            raise InputError(field, value, allowed + " (a rectangular array)") from None
    if isinstance(value, bool) or value is None:
        raise InputError(field, value, allowed)
    try:
        number = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, value, allowed) from None
    return _finite_si(number, value, field, allowed)


def _finite_si(number: np.ndarray, value, field: str, allowed: str):
    if not np.all(np.isfinite(number)):
        raise InputError(field, value, allowed)
    return float(number) if number.ndim == 0 else number
