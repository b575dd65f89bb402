"""Burette volume-change device (report 99-1, Fig. 4.5): quantised water and air readings.

Model
-----
The device connected to the head and pedestal drainage ports is read by eye for water and for
air (report 99-1, Ch. IV, preparation of specimens and Fig. 4.5; readings at 1, 5, 10, ... 10,000
repetitions). A reading is the volume shown against the graduations relative to the zero reading
taken before loading. Sign convention: positive = volume that has entered the burette (water
expelled from the specimen); the caller passes the true change in that sense [m^3].

Water reading. The perceived level is the true change plus the thermal expansion of the water in
the line (and, if the user includes it in ``line_volume``, the specimen's pore water) plus the
reader's error, rounded to the nearest graduation q:

    level   = dV_true + beta V_line dT + e_r                                      (1)
    reading = q round(level / q)          (round half to even)                    (2)

Air reading. The collected air column (true volume V_a) expands at constant pressure by Charles's
law, ``level = V_a (1 + dT / T_ref) + e_r``, then Eq. (2).                         (3)

Reader error e_r (optional): ``"uniform"`` on [-s, s] or ``"normal"`` with standard deviation s,
drawn from a seeded ``numpy.random.Generator``. Without reader error and thermal terms the reading
is within q/2 of the truth and always an integer multiple of q.

Simplifications: the expansion of the glass and of the tubing (~1e-5 /K, twenty times smaller
than water's) is neglected; beta is constant over the small temperature changes of a test; the
burette's capacity and refilling are not modelled; the air column's pressure is constant.

Defaults (assumed; the report gives no data on the device): graduations of 0.1 cm^3 (a 50 or
100 cm^3 burette), no reader error, 20 cm^3 of water in the line (about 3 m of 3 mm bore tube),
beta = 2.1e-4 /K (water at 20 C; Kell 1975 gives 2.07e-4 /K), T_ref = 293.15 K.

References
----------
- Report 99-1, Chapter IV, "Preparation for Repetitive Loading Specimens", "Repetitive Testing
  Procedures" and Fig. 4.5 (photograph and schematic diagram of volume change device).
- G. S. Kell, "Density, thermal expansivity and compressibility of liquid water from 0 to 150 C",
  J. Chem. Eng. Data 20, 97 (1975).
- A. W. Bishop & D. J. Henkel, *The Measurement of Soil Properties in the Triaxial Test*, 2nd ed.,
  Arnold, 1962 (volume-change burettes, temperature effects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from virtual_lab.errors import InputError
from .validation import as_generator, check_choice, check_finite, check_ranges, finite_result, parameters_of
from .validation import scalar_or_array

__all__ = ["BuretteParams", "Burette", "IdealBurette", "make_burette", "quantise"]

DISTRIBUTIONS = ("uniform", "normal")
PHASES = ("water", "air")


def quantise(value, resolution):
    """Nearest integer multiple of ``resolution`` (round half to even), Eq. (2)."""
    v = check_finite("value", value)
    q = float(check_finite("resolution", resolution, positive=True))
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught just below
        out = q * np.round(v / q)
    return scalar_or_array(finite_result("value", value, out))


@dataclass(frozen=True)
class BuretteParams:
    """Parameters of the burette volume-change device (defaults assumed, see module docstring).

    Fields
    ------
    resolution : graduation interval q the readings are rounded to [m^3]. Default 1e-7 (0.1 cm^3).
    reader_error : scale s of the reader's error [m^3]: half-width ("uniform") or standard
        deviation ("normal"). Default 0 (no reader error).
    reader_error_distribution : "uniform" or "normal" [-]. Default "uniform".
    line_volume : volume of water whose expansion shows in the burette, V_line [m^3]. Default 2e-5.
    water_expansion : volumetric thermal expansion coefficient of water beta [1/K]. Default 2.1e-4.
    reference_temperature : absolute temperature of the air column at the zero reading T_ref [K].
        Default 293.15 K.
    """

    resolution: float = 1.0e-7
    reader_error: float = 0.0
    reader_error_distribution: str = "uniform"
    line_volume: float = 2.0e-5
    water_expansion: float = 2.1e-4
    reference_temperature: float = 293.15

    UNITS = {
        "resolution": "m**3",
        "reader_error": "m**3",
        "reader_error_distribution": "",
        "line_volume": "m**3",
        "water_expansion": "1/K",
        "reference_temperature": "K",
    }
    RANGES = {
        "resolution": (1.0e-10, 1.0e-4),
        "reader_error": (0.0, 1.0e-4),
        "line_volume": (0.0, 1.0e-2),
        "water_expansion": (0.0, 1.0e-3),
        "reference_temperature": (250.0, 350.0),
    }

    def __post_init__(self):
        check_ranges(self)
        check_choice("reader_error_distribution", self.reader_error_distribution, DISTRIBUTIONS)


class Burette:
    """Burette with quantised readings, optional reader error and thermal drift."""

    fidelity = "full"

    def __init__(self, params: BuretteParams | None = None):
        self.params = parameters_of(BuretteParams, params)

    def thermal_volume(self, temperature_change, true_volume_change=0.0, phase="water"):
        """Apparent volume from a temperature change dT [K] since the zero reading [m^3]:
        beta V_line dT (water, Eq. 1) or V_a dT / T_ref (air, Eq. 3)."""
        check_choice("phase", phase, PHASES)
        dT = check_finite("temperature_change", temperature_change)
        p = self.params
        if phase == "water":
            return scalar_or_array(p.water_expansion * p.line_volume * dT)
        v = check_finite("true_volume_change", true_volume_change)
        if np.any(p.reference_temperature + dT <= 0.0):
            raise InputError("temperature_change", temperature_change, f"> -{p.reference_temperature} K")
        return scalar_or_array(v * dT / p.reference_temperature)

    def reader_errors(self, shape, rng) -> np.ndarray:
        """Reader errors e_r [m^3] of the given shape (zeros when reader_error = 0)."""
        p = self.params
        if p.reader_error == 0.0:
            return np.zeros(shape)
        gen = as_generator(rng, needed_for="reader_error > 0")
        if p.reader_error_distribution == "uniform":
            return gen.uniform(-p.reader_error, p.reader_error, size=shape)
        return gen.normal(0.0, p.reader_error, size=shape)

    def reading(self, true_volume_change, temperature_change=0.0, rng=None, *, phase="water"):
        """Reading [m^3] for the true volume change [m^3] and temperature change [K] since the
        zero reading; ``rng`` (Generator or seed) needed only when reader_error > 0.
        ``phase`` = "water" (Eqs. 1-2) or "air" (Eqs. 3, 2)."""
        check_choice("phase", phase, PHASES)
        v = check_finite("true_volume_change", true_volume_change)
        dT = check_finite("temperature_change", temperature_change)
        if v.ndim == 0 and dT.ndim == 0:
            return self._scalar_reading(v[()], dT[()], rng, phase, true_volume_change, temperature_change)
        try:
            v, dT = np.broadcast_arrays(v, dT)
        except ValueError:
            raise InputError("temperature_change", dT.shape,
                             f"broadcastable to true_volume_change {v.shape}") from None
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught just below
            level = v + np.asarray(self.thermal_volume(dT, v, phase))
            level = level + self.reader_errors(level.shape, rng)
            k = np.round(level / self.params.resolution)
        finite_result("true_volume_change", true_volume_change, k)
        return quantise(level, self.params.resolution)

    def _scalar_reading(self, v, dT, rng, phase, given, given_dT):
        """:meth:`reading` of one volume at one temperature change (float64 scalars v, dT): the
        same operations on scalars, :func:`quantise`'s division shared with the range check."""
        p = self.params
        if phase == "water":
            thermal = p.water_expansion * p.line_volume * dT
        else:
            if p.reference_temperature + dT <= 0.0:
                raise InputError("temperature_change", given_dT, f"> -{p.reference_temperature} K")
            thermal = v * dT / p.reference_temperature
        q = float(p.resolution)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught just below
            level = v + thermal
            level = level + self.reader_errors((), rng)
            k = np.round(level / q)
            finite_result("true_volume_change", given, k)
            out = q * k
        return scalar_or_array(np.asarray(finite_result("value", level, out), dtype=float))

    def readings(self, water, air, temperature_change=0.0, rng=None):
        """(water reading, air reading) [m^3]; the water errors are drawn before the air ones."""
        if self.params.reader_error > 0.0:
            rng = as_generator(rng, needed_for="reader_error > 0")  # one stream for both, also when a seed is given
        return (self.reading(water, temperature_change, rng, phase="water"),
                self.reading(air, temperature_change, rng, phase="air"))


class IdealBurette(Burette):
    """Ideal (null) burette: the reading is the true volume change (no quantisation, no reader
    error, no thermal drift). Same interface as ``Burette``."""

    fidelity = "ideal"

    def reading(self, true_volume_change, temperature_change=0.0, rng=None, *, phase="water"):
        check_choice("phase", phase, PHASES)
        check_finite("temperature_change", temperature_change)
        v = check_finite("true_volume_change", true_volume_change)
        return scalar_or_array(v.copy())


VERSIONS = {"full": Burette, "ideal": IdealBurette}
"""The versions (virtual_lab.hardware.registry): ``"full"`` (every modelled effect) or ``"ideal"``."""


def make_burette(params: BuretteParams | None = None, fidelity: str = "full") -> Burette:
    """Burette of the named fidelity, ``"full"`` or ``"ideal"``."""
    check_choice("fidelity", fidelity, VERSIONS)
    return VERSIONS[fidelity](params)
