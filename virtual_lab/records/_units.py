"""The few unit conversions the digitised-record files need.

``virtual_lab.records`` may import only numpy, h5py and pandas, so it cannot use pint (or
``virtual_lab.units``). Digitised oscillograph records, their calibration sheets, the operator's
data sheet and the reduction's config files come in a handful of units; this table holds them,
each as the exact factor to the SI unit (from ``virtual_lab.constants``): the one unit table for
parsing files (read through :mod:`.keyed`).

References
----------
NIST Special Publication 811 (2008), Appendix B: 1 in = 0.0254 m exactly,
1 lbf = 4.448 221 615 260 5 N exactly, 1 lb = 0.453 592 37 kg exactly.
"""

from __future__ import annotations

import math

import numpy as np

from virtual_lab.errors import InputError

from ..constants import FOOT, POUND_MASS
from ..constants import INCH as _IN
from ..constants import POUND_FORCE as _LBF

#: dimension -> {unit spelling: factor to the SI unit}. The first spelling of each dimension is SI.
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": _IN, "ft": FOOT},
    "force": {"N": 1.0, "kN": 1e3, "lb": _LBF, "lbf": _LBF, "kip": 1e3 * _LBF},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "psi": _LBF / _IN**2, "ksi": 1e3 * _LBF / _IN**2},
    "mass": {"kg": 1.0, "g": 1e-3, "lb": POUND_MASS},
    "volume": {"m3": 1.0, "m^3": 1.0, "cm3": 1e-6, "cm^3": 1e-6, "cc": 1e-6, "ml": 1e-6,
               "in3": _IN**3, "in^3": _IN**3},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "frequency": {"Hz": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "dimensionless": {"-": 1.0, "": 1.0, "1": 1.0},
}

#: SI spelling of each dimension as written into record files.
SI: dict[str, str] = {
    "length": "m", "force": "N", "pressure": "Pa", "mass": "kg", "volume": "m^3", "voltage": "V",
    "frequency": "Hz", "time": "s", "dimensionless": "",
}


def factor(unit: str, dimension: str, field: str) -> float:
    """Factor from ``unit`` to the SI unit of ``dimension``; InputError naming ``field`` otherwise."""
    table = UNITS[dimension]
    if unit not in table:
        raise InputError(field, unit, f"a {dimension} unit, one of {sorted(k for k in table if k)}")
    return table[unit]


def ratio_factor(unit: str, numerator: str, denominator: str, field: str) -> float:
    """Factor from a ratio unit such as ``"in/lb"`` to SI (``numerator`` per ``denominator``)."""
    parts = unit.split("/")
    examples = f"{numerator} per {denominator}, e.g. 'in/{_example(denominator)}'"
    if len(parts) != 2:
        raise InputError(field, unit, examples)
    num, den = (p.strip() for p in parts)
    if num not in UNITS[numerator] or den not in UNITS[denominator]:
        raise InputError(field, unit, f"{examples}; numerator one of {sorted(UNITS[numerator])}, "
                                      f"denominator one of {sorted(UNITS[denominator])}")
    return UNITS[numerator][num] / UNITS[denominator][den]


def _example(dimension: str) -> str:
    return {"force": "lb", "length": "in", "pressure": "psi"}.get(dimension, SI[dimension])


def _decimal_divisor(unit_factor: float) -> float | None:
    """``10**k`` when ``unit_factor`` is the float nearest ``10**-k`` (mm, cm^3, ms, mV, ...)."""
    if 0.0 < unit_factor < 1.0:
        k = round(-math.log10(unit_factor))
        if 0 < k <= 22 and unit_factor == float(f"1e-{k}"):
            return 10.0**k  # exact for k <= 22
    return None


def to_si(values, unit_factor: float):
    """Values in a unit -> SI. A decimal submultiple is applied as a division by the exact power of
    ten, so that exact decimal readings stay correctly rounded (12.5 cm^3 -> 1.25e-05 m^3, not
    1.2499999999999999e-05 as ``12.5 * 1e-6`` gives)."""
    divisor = _decimal_divisor(unit_factor)
    return values / divisor if divisor is not None else values * unit_factor


def format_inverse(value_si: float, unit_factor: float) -> str:
    """Shortest decimal text ``s`` with ``to_si(float(s), unit_factor) == value_si`` exactly.

    The importers compute ``to_si(float(text), unit_factor)``; writing this text back makes an
    import -> export -> import round trip bit-identical, and an export of a file that was imported
    gives back the digits that were read. When no float ``x`` satisfies
    ``to_si(x, unit_factor) == value_si`` (an SI value that never came from this unit), the nearest
    one is written, an error of at most one unit in the last place. Non-finite values give ``""``
    (a blank cell: not read).
    """
    value_si = float(value_si)
    if not math.isfinite(value_si):
        return ""
    if unit_factor == 1.0:
        return repr(value_si)
    divisor = _decimal_divisor(unit_factor)
    x = value_si * divisor if divisor is not None else value_si / unit_factor
    for digits in range(1, 18):
        text = f"{x:.{digits}g}"
        if to_si(float(text), unit_factor) == value_si:
            return repr(float(text))  # same float, written as Python would: "40.0", not "4e+01"
    for neighbour in (float(np.nextafter(x, -math.inf)), float(np.nextafter(x, math.inf))):
        if to_si(neighbour, unit_factor) == value_si:
            return repr(neighbour)
    return repr(x)
