"""The one unit system of a report: every number a person reads on the page, in its figures,
in the human CSV tables and in the terminal summary of ``run``.

Two systems (``UNIT_SYSTEMS``):

* ``"us"`` (the default, the report's own units): stress [psi], modulus [ksi], length [in],
  force [lb], volume [in³], unit weight [pcf], strain [in/in], permanent strain and saturation [%];
* ``"si"``: stress [kPa], modulus [MPa], length [mm], force [N], volume [cm³], unit weight
  [kN/m³], strain [m/m], permanent strain and saturation [%].

The machine tables beside the page (``reduction/``) stay SI and say so.

References
----------
NIST Special Publication 811 (2008), Appendix B (the factors of :mod:`virtual_lab.constants`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..constants import FOOT, INCH, KSI, POUND_FORCE, PSI
from ..errors import InputError

KINDS = ("stress", "modulus", "length", "force", "volume", "unit weight", "strain", "percent", "time")

#: system -> kind -> (label, SI value of one display unit)
_SYSTEMS: dict[str, dict[str, tuple[str, float]]] = {
    "us": {"stress": ("psi", PSI), "modulus": ("ksi", KSI), "length": ("in", INCH), "force": ("lb", POUND_FORCE),
           "volume": ("in³", INCH**3), "unit weight": ("pcf", POUND_FORCE / FOOT**3), "strain": ("in/in", 1.0),
           "percent": ("%", 0.01), "time": ("s", 1.0)},
    "si": {"stress": ("kPa", 1e3), "modulus": ("MPa", 1e6), "length": ("mm", 1e-3), "force": ("N", 1.0),
           "volume": ("cm³", 1e-6), "unit weight": ("kN/m³", 1e3), "strain": ("m/m", 1.0),
           "percent": ("%", 0.01), "time": ("s", 1.0)},
}
UNIT_SYSTEMS = tuple(_SYSTEMS)


@dataclass(frozen=True)
class DisplayUnits:
    """Labels and factors of one unit system: ``units.show(x_si, "stress")`` is the display value,
    ``units.label("stress")`` its unit, ``units.head("σ3", "stress")`` a column head ``"σ3 [psi]"``."""

    system: str

    def __post_init__(self):
        if self.system not in _SYSTEMS:
            raise InputError("--units", self.system, "one of " + ", ".join(UNIT_SYSTEMS))

    def label(self, kind: str) -> str:
        return _SYSTEMS[self.system][kind][0]

    def factor(self, kind: str) -> float:
        """SI value of one display unit of ``kind``."""
        return _SYSTEMS[self.system][kind][1]

    def show(self, value, kind: str):
        """SI value (number or numpy array) -> display value; None stays None."""
        if value is None:
            return None
        return value / self.factor(kind)

    def head(self, name: str, kind: str) -> str:
        return f"{name} [{self.label(kind)}]"

    def text(self, value, kind: str, digits: int = 4) -> str:
        """``"30.02 psi"``; ``"–"`` for a missing or non-finite value."""
        if value is None or not math.isfinite(float(value)):
            return "–"
        return f"{number(self.show(float(value), kind), digits)} {self.label(kind)}"


def display_units(system: str | DisplayUnits) -> DisplayUnits:
    return system if isinstance(system, DisplayUnits) else DisplayUnits(system)


def number(value, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, plain where it reads better than an exponent
    (``1095``, ``0.01506``, ``1.9e-05``); ``"–"`` for None or a non-finite value."""
    if value is None:
        return "–"
    v = float(value)
    if not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    if 1e-4 <= abs(v) < 10 ** (digits + 2):
        decimals = max(0, digits - 1 - math.floor(math.log10(abs(v))))
        return f"{v:.{decimals}f}"
    return f"{v:.{digits - 1}e}"
