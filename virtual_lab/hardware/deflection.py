"""Deflection transducer: two beryllium-copper cantilever blades gauged as a full bridge.

Model
-----
Each blade is a cantilever of length L, thickness t, width b and modulus E, clamped at its root
and pushed at its tip by the moving loading head (report 99-1, Ch. IV, Measuring system,
Fig. 4.8). A tip deflection w needs the end load (Timoshenko, *Strength of Materials* I, end-loaded
cantilever; Roark, *Formulas for Stress and Strain*, Table "Beams; cantilever, end load")

    I = b t^3 / 12,      P = 3 E I w / L^3                                       (1)

and the surface bending strain at distance x from the root is

    eps(x) = M(x) (t/2) / (E I) = 3 t w (L - x) / (2 L^3),                        (2)

i.e. ``eps = 3 t w / (2 L^2)`` at the root (x = 0, the default gauge position).

Kinematics: the head movement d (downward = specimen shortening, > 0) deflects each blade tip by
``w = w_0 + f d`` with ``f = tip_fraction`` (1 when both blades bear on the head side by side,
1/2 for a clip-gauge pair whose tips are spread apart by d) and ``w_0`` a preload deflection.

Wiring: blade 1 top gauge -> arm 1, blade 1 bottom -> arm 2, blade 2 top -> arm 3, blade 2
bottom -> arm 4 (numbering of ``virtual_lab.hardware.bridge``); positive deflection puts the top
surfaces in tension, so the arm strains are (+eps, -eps, +eps, -eps) and the output is positive.
For this arrangement the exact bridge (bridge Eq. 5) gives

    e_out / V = GF eps / (1 + 2 R_L / R)                                          (3)

exactly linear in eps: the +-eps arms keep each half-bridge's resistance constant. The only
non-linearity of the real device, the large-deflection (elastica) correction of Eq. (2), is of
order (w/L)^2 and neglected. Sensitivity ``dV/dd = V GF f 3 t (L - x) / (2 L^3 (1 + 2 R_L/R))``.

Stiffness added to the rig: the blades store ``2 x P w / 2`` of energy, so a head movement d meets
the force ``k d`` with ``k = 2 f^2 (3 E I / L^3)``; the preload adds a constant ``2 f P(w_0)``.

Defaults (assumed; the report gives no dimensions): blades 2 in long, 0.032 in thick, 0.5 in wide
of hardened Be-Cu (C17200, E = 128 GPa), gauges at the root, tips moving with the head (f = 1),
no preload. Then 0.1 in (2.5 mm) of movement strains the root surface 1200 microstrain (150 MPa,
about a seventh of the ~1 GPa yield of hardened Be-Cu), the output is 24 mV/V per inch (4.7 mV/mm at 5 V) and the
two blades add 3.3 kN/m (8 N at 2.5 mm, small against loads of kN).

References
----------
- Report 99-1, Chapter IV, "Testing Equipment - Measuring system", Fig. 4.8 (two cantilever
  beryllium copper blades with gauges forming a full bridge).
- S. P. Timoshenko, *Strength of Materials*, Part I, 3rd ed., 1955, cantilever with end load.
- W. C. Young & R. G. Budynas, *Roark's Formulas for Stress and Strain*, 7th ed., 2002, Table 8.1
  case 1a (cantilever, end load: y = P L^3 / (3 E I), M_max = P L).
- Copper Development Association, C17200 (TH04): E ~ 128 GPa, yield ~ 1.0-1.2 GPa.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import MAX_GAUGE_STRAIN, BridgeTransducer, GaugedParams, IdealBridge
from virtual_lab.hardware.validation import check_bool, check_choice, check_finite, check_ranges, scalar_or_array

__all__ = [
    "DeflectionParams",
    "DeflectionTransducer",
    "IdealDeflectionTransducer",
    "make_deflection_transducer",
    "cantilever_surface_strain",
    "cantilever_tip_force",
]

INCH = 0.0254  # [m]


def cantilever_surface_strain(tip_deflection, length, thickness, position=0.0):
    """Surface bending strain of an end-loaded cantilever, Eq. (2) [-].

    eps = 3 t w (L - x) / (2 L^3); at the root (x = 0) eps = 3 t w / (2 L^2).
    tip_deflection w [m], length L [m], thickness t [m], position x from the root [m], 0 <= x <= L.
    """
    w = check_finite("tip_deflection", tip_deflection)
    length = float(check_finite("length", length, positive=True))
    t = float(check_finite("thickness", thickness, positive=True))
    x = check_finite("position", position)
    if np.any(x < 0.0) or np.any(x > length):
        raise InputError("position", position, f"[0, {length}] m (between root and tip)")
    return scalar_or_array(3.0 * t * w * (length - x) / (2.0 * length**3))


def cantilever_tip_force(tip_deflection, length, thickness, width, youngs_modulus):
    """End load for a tip deflection, Eq. (1): P = 3 E I w / L^3, I = b t^3/12 [N]."""
    w = check_finite("tip_deflection", tip_deflection)
    length = float(check_finite("length", length, positive=True))
    t = float(check_finite("thickness", thickness, positive=True))
    b = float(check_finite("width", width, positive=True))
    e = float(check_finite("youngs_modulus", youngs_modulus, positive=True))
    return scalar_or_array(3.0 * e * (b * t**3 / 12.0) * w / length**3)


@dataclass(frozen=True)
class DeflectionParams(GaugedParams):
    """Parameters of the two-blade deflection transducer.

    Fields
    ------
    blade_length : free length L of each blade, root to loading point [m]. Default 2 in, assumed.
    blade_thickness : blade thickness t [m]. Default 0.032 in, assumed (a stock Be-Cu strip gauge).
    blade_width : blade width b [m]. Default 0.5 in, assumed (room for a gauge and its tabs).
    youngs_modulus : Young's modulus of the blades [Pa]. Default 128 GPa (hardened Be-Cu C17200),
        material from the report (Ch. IV, Measuring system), value from CDA data.
    gauge_factor : gauge factor GF [-]. Default 2.0, assumed (constantan foil).
    gauge_resistance : resistance of each of the four gauges [ohm]. Default 350 ohm, assumed.
    excitation : bridge excitation at the unit, used when none is passed [V]. Default 5 V, assumed
        (same default as the bridge balance unit).
    lead_resistance : resistance of each excitation conductor [ohm]. Default 0, assumed.
    gauge_position : distance of the gauge centres from the blade root [m]. Default 0, assumed
        (root strain formula eps = 3 t w / (2 L^2)).
    tip_fraction : blade tip deflection per unit head movement f [-]. Default 1, assumed (both
        blades bear on the head and move with it).
    preload_deflection : tip deflection at zero head movement w_0 [m] (keeps the blades in contact;
        removed by the bridge balance). Default 0, assumed.
    temperature_compensated : temperature-compensated gauges [bool]. Default True, assumed to be
        like the load cell's (the report says so only for the load cell).
    """

    blade_length: float = 2.0 * INCH
    blade_thickness: float = 0.032 * INCH
    blade_width: float = 0.5 * INCH
    youngs_modulus: float = 128.0e9
    gauge_factor: float = 2.0
    gauge_resistance: float = 350.0
    excitation: float = 5.0
    lead_resistance: float = 0.0
    gauge_position: float = 0.0
    tip_fraction: float = 1.0
    preload_deflection: float = 0.0
    temperature_compensated: bool = True

    UNITS = {
        "blade_length": "m",
        "blade_thickness": "m",
        "blade_width": "m",
        "youngs_modulus": "Pa",
        "gauge_factor": "",
        "gauge_resistance": "ohm",
        "excitation": "V",
        "lead_resistance": "ohm",
        "gauge_position": "m",
        "tip_fraction": "",
        "preload_deflection": "m",
        "temperature_compensated": "",
    }
    RANGES = {
        "blade_length": (1.0e-3, 1.0),
        "blade_thickness": (1.0e-5, 1.0e-2),
        "blade_width": (1.0e-4, 0.1),
        "youngs_modulus": (1.0e9, 1.0e12),
        "gauge_factor": (0.5, 5.0),
        "gauge_resistance": (1.0, 1.0e6),
        "excitation": (1.0e-3, 50.0),
        "lead_resistance": (0.0, 1.0e3),
        "gauge_position": (0.0, 1.0),
        "tip_fraction": (1.0e-3, 1.0),
        "preload_deflection": (-0.1, 0.1),
    }

    def __post_init__(self):
        check_ranges(self)
        check_bool("temperature_compensated", self.temperature_compensated)
        if self.blade_thickness >= self.blade_length:
            raise InputError("blade_thickness", self.blade_thickness,
                             f"< blade_length = {self.blade_length} m (a slender blade)")
        if self.gauge_position >= self.blade_length:
            raise InputError("gauge_position", self.gauge_position,
                             f"< blade_length = {self.blade_length} m")


class DeflectionTransducer(BridgeTransducer):
    """Exact two-blade deflection transducer: head movement [m] (> 0 down) -> output [V]."""

    PARAMS = DeflectionParams
    MEASURAND = "head_movement"

    # -- mechanics
    def tip_deflection(self, head_movement):
        """Blade tip deflection w = w_0 + f d [m] for head movement d [m]."""
        d = check_finite("head_movement", head_movement)
        p = self.params
        return scalar_or_array(p.preload_deflection + p.tip_fraction * d)

    def _strain_per_tip_deflection(self) -> float:
        p = self.params
        return self._per_params("strain per tip deflection", lambda: float(
            cantilever_surface_strain(1.0, p.blade_length, p.blade_thickness, p.gauge_position)))

    def surface_strain(self, head_movement):
        """Bending strain at the gauges, Eq. (2) [-]."""
        return scalar_or_array(np.asarray(self.tip_deflection(head_movement)) * self._strain_per_tip_deflection())

    def arm_strains(self, head_movement) -> np.ndarray:
        """Strains of arms 1..4 (+eps, -eps, +eps, -eps), shape (..., 4) [-]."""
        eps = np.asarray(self.surface_strain(head_movement))
        if np.any(np.abs(eps) > MAX_GAUGE_STRAIN):
            raise InputError("head_movement", head_movement,
                             f"movements for which the blade surface strain stays within +-{MAX_GAUGE_STRAIN}")
        return eps[..., None] * np.array([1.0, -1.0, 1.0, -1.0])

    def _linear_arm_strains(self, head_movement):
        """arm_strains(d) = surface strain × (1, −1, 1, −1) (÷ 1, exact)."""
        if type(self).arm_strains is not DeflectionTransducer.arm_strains:
            return None
        return np.asarray(self.surface_strain(head_movement)), np.array([1.0, -1.0, 1.0, -1.0]), 1.0

    @property
    def blade_tip_stiffness(self) -> float:
        """3 E I / L^3 of one blade [N/m], Eq. (1)."""
        p = self.params
        return float(cantilever_tip_force(1.0, p.blade_length, p.blade_thickness, p.blade_width, p.youngs_modulus))

    @property
    def stiffness(self) -> float:
        """Stiffness the two blades add against head movement, k = 2 f^2 3EI/L^3 [N/m]."""
        return 2.0 * self.params.tip_fraction**2 * self.blade_tip_stiffness

    def force_on_head(self, head_movement):
        """Force the blades exert against the head movement, 2 f P(w) [N] (preload included)."""
        w = np.asarray(self.tip_deflection(head_movement))
        return scalar_or_array(2.0 * self.params.tip_fraction * self.blade_tip_stiffness * w)

    # -- electrical (ratio, output, sensitivities: BridgeTransducer)
    def _unit_arm_strains(self) -> np.ndarray:
        return self.params.tip_fraction * self._strain_per_tip_deflection() * np.array([1.0, -1.0, 1.0, -1.0])


class IdealDeflectionTransducer(DeflectionTransducer):
    """Ideal (null) transducer: linear bridge, no leads, no temperature drift (same interface).

    The blade stiffness is kept: it is mechanics the rig may need, not a measurement error.
    """

    fidelity = "ideal"
    _bridge_class = IdealBridge


VERSIONS = {"full": DeflectionTransducer, "ideal": IdealDeflectionTransducer}
"""The versions (virtual_lab.hardware.registry): ``"full"`` (every modelled effect) or ``"ideal"``."""


def make_deflection_transducer(params: DeflectionParams | None = None, fidelity: str = "full") -> DeflectionTransducer:
    """Deflection transducer of the named fidelity, ``"full"`` or ``"ideal"``."""
    check_choice("fidelity", fidelity, VERSIONS)
    return VERSIONS[fidelity](params)
