"""Units at the edges: parse user quantities into SI, display SI values in a unit system.

Two unit systems (``SYSTEMS``):

* ``"us"`` — US customary, the report's units: stress [psi], length [in], force [lb]
  (pound-force), energy [in·lb];
* ``"si"`` — stress [Pa], length [m], force [N], energy [J].

Everything inside ``virtual_lab`` is SI; this module converts at the command line and in
display, and :func:`to_si` converts the values of the Python API (bare numbers are SI there).  A bare number is in the chosen system's unit; a text with a unit (``"30 psi"``,
``"206.8 kPa"``, ``"0.5 in"``, ``"5e6 psi"``) is parsed with pint.  A mass unit where a force
is expected (``"10 lb"``, ``"2 lb/in^2"``, ``"3 in*lb"``) means its weight under standard
gravity, as in the report (lb = lbf).  Bare numbers never touch pint, whose registry takes a
quarter of a second to build; it is created on first use (:func:`registry`).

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


@functools.cache
def registry():
    """The module's pint ``UnitRegistry``, built on first use (import and build cost ~0.3 s)."""
    import pint

    return pint.UnitRegistry()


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
