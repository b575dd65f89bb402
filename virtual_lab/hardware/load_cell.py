"""Hollow aluminium tube load cell with a four-gauge (two axial, two Poisson) full bridge.

Model
-----
The cell is a thin-walled tube of seamless aluminium tubing on the ram piston (report 99-1,
Ch. IV, Measuring system, Fig. 4.8). A force F (compression > 0, the loading direction of the
rig) gives the uniform axial and hoop strains of a prismatic bar (Timoshenko & Goodier, simple
compression; St Venant: gauges far from the ends)

    A       = pi (D_o^2 - D_i^2) / 4                                              (1)
    eps_ax  = -F / (E A)            (two axial gauges)                            (2)
    eps_hp  = +nu F / (E A)         (two Poisson / hoop gauges)                   (3)

Wiring: hoop gauges in bridge arms 1 and 3, axial gauges in arms 2 and 4 (numbering of
``virtual_lab.hardware.bridge``), so that compression gives a positive output. With
``k = GF F / (E A)`` the exact output (bridge Eq. 2, no leads, no temperature) is

    e_out / V = [k (1 + nu)/2] / [1 - k (1 - nu)/2]                               (4)

(bridge Eq. 6 with eps = -F/(EA) and the sign of the wiring), i.e. slightly *more* than the
linear value ``k (1 + nu)/2`` in compression. With lead resistance R_L on each excitation
conductor and gauge resistance R it becomes ``k (1+nu) / (2 + 4 R_L/R - k (1-nu))``, whose
derivative gives the exact sensitivity

    dV/dF = V GF (1 + nu) (2 + 4 R_L/R) / (E A (2 + 4 R_L/R - k (1 - nu))^2)       (5)

(the code evaluates it through the general bridge derivative). The ideal cell is exactly
linear: ``e_out = V GF (1 + nu) F / (2 E A)``.

Defaults (assumed; the report gives no dimensions of the cell): a ~2000 lbf (8.9 kN) cell of
1.25 in OD x 0.065 in wall 6061-T6 tubing, a stock size of seamless tube in 1966. Its area is
1.561e-4 m^2 (0.242 in^2); 2000 lbf gives 57 MPa (8.3 ksi, a sixth of the 276 MPa yield) and
827 microstrain, about the 1000 microstrain full scale of a usual gauged element, and an output
of 1.10 mV/V. The deviator loads of 6 in specimens at up to ~ 70 psi stay within that range.

Simplifications: uniform strain (no end effects, no bending from eccentric load), gauges ideally
aligned, gauge factor independent of temperature, no creep or hysteresis of the tube.

References
----------
- Report 99-1, Chapter IV, "Testing Equipment - Measuring system" and Fig. 4.8 (hollow cylinders
  of seamless aluminium tubing with four temperature-compensated gauges in a full bridge).
- S. P. Timoshenko & J. N. Goodier, *Theory of Elasticity*, 3rd ed., 1970, simple tension.
- K. Hoffmann, *An Introduction to Measurements using Strain Gages*, HBM, 1989 (column load cell,
  full bridge with Poisson gauges and its non-linearity).
- Aluminum Association / ASM: 6061-T6, E = 68.9 GPa, nu = 0.33, yield 276 MPa.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.hardware.bridge import MAX_GAUGE_STRAIN, BridgeTransducer, GaugedParams, IdealBridge
from virtual_lab.hardware.validation import check_bool, check_choice, check_finite, check_ranges, scalar_or_array

__all__ = ["LoadCellParams", "LoadCell", "LinearLoadCell", "IdealLoadCell", "make_load_cell", "tube_area"]

INCH = 0.0254  # [m]


def tube_area(outer_diameter, inner_diameter):
    """Cross-section of a tube, Eq. (1): pi (D_o^2 - D_i^2)/4 [m^2]."""
    do = check_finite("outer_diameter", outer_diameter, positive=True)
    di = check_finite("inner_diameter", inner_diameter)
    if np.any(di < 0.0) or np.any(di >= do):
        raise InputError("inner_diameter", inner_diameter, "0 <= inner_diameter < outer_diameter")
    return scalar_or_array(np.pi * (do**2 - di**2) / 4.0)


@dataclass(frozen=True)
class LoadCellParams(GaugedParams):
    """Parameters of the tube load cell.

    Fields
    ------
    outer_diameter : tube outer diameter D_o [m]. Default 1.25 in, assumed (see module docstring).
    inner_diameter : tube inner diameter D_i [m]. Default 1.25 in - 2 x 0.065 in wall, assumed.
    youngs_modulus : Young's modulus E of the tube [Pa]. Default 68.9 GPa (6061-T6), assumed alloy.
    poisson_ratio : Poisson's ratio nu of the tube [-]. Default 0.33 (6061-T6), assumed alloy.
    gauge_factor : gauge factor GF [-]. Default 2.0, assumed (constantan foil).
    gauge_resistance : resistance of each of the four gauges [ohm]. Default 350 ohm, assumed.
    excitation : bridge excitation at the unit, used when none is passed [V]. Default 5 V, assumed
        (18 mW per 350 ohm gauge, a safe dissipation on an aluminium tube; same default as the
        bridge balance unit).
    lead_resistance : resistance of each excitation conductor [ohm] (2-wire excitation, see
        ``bridge``). Default 0, assumed.
    temperature_compensated : temperature-compensated gauges [bool]. Default True, from the
        report (Ch. IV, Measuring system).
    """

    outer_diameter: float = 1.25 * INCH
    inner_diameter: float = (1.25 - 2 * 0.065) * INCH
    youngs_modulus: float = 68.9e9
    poisson_ratio: float = 0.33
    gauge_factor: float = 2.0
    gauge_resistance: float = 350.0
    excitation: float = 5.0
    lead_resistance: float = 0.0
    temperature_compensated: bool = True

    UNITS = {
        "outer_diameter": "m",
        "inner_diameter": "m",
        "youngs_modulus": "Pa",
        "poisson_ratio": "",
        "gauge_factor": "",
        "gauge_resistance": "ohm",
        "excitation": "V",
        "lead_resistance": "ohm",
        "temperature_compensated": "",
    }
    RANGES = {
        "outer_diameter": (1.0e-3, 1.0),
        "inner_diameter": (0.0, 1.0),
        "youngs_modulus": (1.0e9, 1.0e12),
        "poisson_ratio": (0.0, 0.5),
        "gauge_factor": (0.5, 5.0),
        "gauge_resistance": (1.0, 1.0e6),
        "excitation": (1.0e-3, 50.0),
        "lead_resistance": (0.0, 1.0e3),
    }

    def __post_init__(self):
        check_ranges(self)
        check_bool("temperature_compensated", self.temperature_compensated)
        if self.inner_diameter >= self.outer_diameter:
            raise InputError("inner_diameter", self.inner_diameter,
                             f"< outer_diameter = {self.outer_diameter} m")


class LoadCell(BridgeTransducer):
    """Exact tube load cell: force [N] (compression > 0) -> bridge output [V]."""

    PARAMS = LoadCellParams
    MEASURAND = "force"

    @property
    def area(self) -> float:
        """Tube cross-section A [m^2], Eq. (1)."""
        p = self.params
        return self._per_params("area", lambda: float(tube_area(p.outer_diameter, p.inner_diameter)))

    @property
    def axial_stiffness(self) -> float:
        """E A [N] (force per unit axial strain)."""
        return self.params.youngs_modulus * self.area

    def axial_strain(self, force):
        """Axial strain -F/(E A), Eq. (2) [-]; force [N], compression > 0."""
        f = check_finite("force", force)
        return scalar_or_array(-f / self.axial_stiffness)

    def hoop_strain(self, force):
        """Hoop (Poisson) strain +nu F/(E A), Eq. (3) [-]."""
        f = check_finite("force", force)
        return scalar_or_array(self.params.poisson_ratio * f / self.axial_stiffness)

    def arm_strains(self, force) -> np.ndarray:
        """Strains of bridge arms 1..4 (hoop, axial, hoop, axial), shape (..., 4) [-]."""
        f = check_finite("force", force)
        unit = np.array([self.params.poisson_ratio, -1.0, self.params.poisson_ratio, -1.0])
        eps = f[..., None] * unit / self.axial_stiffness
        if np.any(np.abs(eps) > MAX_GAUGE_STRAIN):
            raise InputError("force", force, f"|F| <= {MAX_GAUGE_STRAIN * self.axial_stiffness:.6g} N "
                             f"(axial strain within +-{MAX_GAUGE_STRAIN}, the gauges' limit)")
        return eps

    def _unit_arm_strains(self) -> np.ndarray:
        return np.array([self.params.poisson_ratio, -1.0, self.params.poisson_ratio, -1.0]) / self.axial_stiffness

    def _linear_arm_strains(self, force):
        """arm_strains(force) = force × (nu, −1, nu, −1) / (E A), the product first."""
        if type(self).arm_strains is not LoadCell.arm_strains:
            return None
        f = check_finite("force", force)
        return f, np.array([self.params.poisson_ratio, -1.0, self.params.poisson_ratio, -1.0]), self.axial_stiffness


class IdealLoadCell(LoadCell):
    """Ideal (null) load cell: exactly linear, e_out = V GF (1 + nu) F / (2 E A); no leads,
    no temperature drift. Same interface as ``LoadCell``."""

    fidelity = "ideal"
    _bridge_class = IdealBridge


class LinearLoadCell(LoadCell):
    """The load cell with its bridge's non-linearity switched off: the exact cell's small-signal
    ratio sensitivity at zero force (leads included), applied to every force,
    e_out/V = (d(e_out/V)/dF at 0) F.  What the exact bridge adds on top of it is the
    non-linearity k(1 − ν)/(2 + 4R_L/R) of Eq. (5); same interface as ``LoadCell``."""

    fidelity = "linear"

    def __init__(self, params=None):
        super().__init__(params)
        self._sensitivity = float(LoadCell.ratio_sensitivity(self))

    def ratio(self, x, temperature_change=0.0):
        f = check_finite("force", x)
        self.arm_strains(f)  # the gauges' strain limit, as the exact cell
        out = self._sensitivity * f
        dT = check_finite("temperature_change", temperature_change)
        if np.any(dT != 0.0):  # the zero shift of an uncompensated bridge
            out = out + self.bridge.ratio(np.zeros(4), dT)
        return scalar_or_array(out)

    def ratio_sensitivity(self, x=0.0):
        return scalar_or_array(np.full(np.shape(check_finite("force", x)), self._sensitivity))


VERSIONS = {"full": LoadCell, "linear": LinearLoadCell, "ideal": IdealLoadCell}
"""The versions (virtual_lab.hardware.registry): ``"full"`` (every modelled effect), ``"linear"``
(the exact cell's zero-force sensitivity, no bridge non-linearity) or ``"ideal"``."""


def make_load_cell(params: LoadCellParams | None = None, fidelity: str = "full") -> LoadCell:
    """Load cell of the named fidelity, ``"full"``, ``"linear"`` or ``"ideal"``."""
    check_choice("fidelity", fidelity, VERSIONS)
    return VERSIONS[fidelity](params)
