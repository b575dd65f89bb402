"""Triaxial compression cell: loading piston, friction, uplift, weight, membrane, cell compliance.

Sign convention: forces, displacements and velocities positive downward (compression of the
specimen). Pressures gauge [Pa].

Model
-----
*Force on the specimen.* The ram pushes the 1-in piston down through two linear ball bushings
and the cell-pressure seal; the piston carries the specimen head (top cap). The deviator force,
i.e. the axial force on the specimen beyond σ3·A_specimen, is::

    F_dev = F_ram + W − p_cell A_p + F_f(v) [− F_m(ε1)]

with W the piston + head weight [N], A_p = π d_p²/4 the piston area [m²] (the cell pressure
pushes the piston out with p_cell A_p, the *uplift*), F_f the friction on the piston and F_m the
axial force carried by the membrane (optional, when an axial strain is given).

*Friction* of the bushings and the seal is Coulomb, opposing the piston velocity v [m/s]::

    F_f = −F_c sign(v),     F_c = F_0 + c_p p_cell

``friction_model="sign"`` uses the exact sign (quasi-static use; F_f = 0 at v = 0, where static
friction is indeterminate in [−F_c, F_c]); ``"regularised"`` replaces sign(v) by
clip(v / v_band, −1, 1) with a tiny velocity band v_band, a Lipschitz law an ODE solver can
integrate (Karnopp-type band; the friction is exact outside |v| < v_band).

*Membrane* (optional). Compression-shell theory of Henkel & Gilbert (1952), as adopted by
ASTM D4767 and discussed by La Rochelle et al. (1988): the membrane shares the axial load as a
thin cylinder, Δσ1 = 4 E_m t_m ε1 / D, i.e. F_m = π D t_m E_m ε1 [N]. For 1/32-in butyl at
1.4 MPa on a 6-in specimen this is ≈ 29 Pa per 0.1 % strain: negligible for granular
specimens, kept so a study can show it.

*Cell compliance* — the extra deflection of frame, head and seating between the deflection
transducer and the specimen, added to the specimen's own deformation::

    static:   δ_s(F) = C_f F + δ_seat F⁺ / (F⁺ + F_seat)         F⁺ = max(F, 0)
    dynamic:  δ_d(dF/dt) = −C_b τ_b dF/dt                        (zero at zero rate)

The static part is what the report's calibration measured: a concrete cylinder in place of the
specimen, loaded statically (report 99-1, Ch. V "Elastic Strain in the Triaxial Cell"). It is a
linear frame/head compliance C_f plus a seating term that closes hyperbolically (bedding of the
caps, stones and the cylinder: stiff once closed, δ_seat at most, half-closed at F_seat).
The dynamic part is what a static calibration misses. A part C_b of the linear compliance is
viscoelastic (rubber seals, sealant, bedding), modelled as a Kelvin–Voigt element of compliance
C_b and retardation time τ_b: τ_b dδ_b/dt + δ_b = C_b F. A static calibration, read after the
reading has settled, sees the relaxed C_b F; under a 0.2 s pulse δ_b lags. Expanding for loads
that vary slowly against τ_b, δ_b = C_b (F − τ_b dF/dt) + O(τ_b² d²F/dt²): the dynamic part is
−C_b τ_b dF/dt — less deflection while loading, more while unloading (a small loop the static
correction cannot remove; the report warns that "this static deformation may not be the same as
that induced by dynamic loads"). `compliance_history` integrates the element exactly for a
sampled force history (exact for force linear between samples), and `compliance_deflection`
uses the expansion. Inertia of head and piston (~2.5 kg on ~1e8 N/m, about 1 kHz) lies far
above the pulse band and is not modelled.

Null version (``fidelity="ideal"`` or `IdealTriaxialCell`): no friction, no uplift, no weight,
no membrane, no compliance: F_dev = F_ram and δ = 0.

Defaults
--------
From the report (99-1, Ch. IV "Triaxial compression cells", "Protective membranes"): piston
diameter 1 in; specimen 6 in × 12 in; membrane 1/32-in butyl rubber. Assumed (no figure given):
weight of piston and head 25 N (1-in steel piston ~1.2 kg, aluminium cap ~1.3 kg); friction
2 N (ball bushings are near frictionless — "minimize friction and insure full loading on the
specimen" — so the seal dominates); no pressure dependence of friction; velocity band 1e-5 m/s
(pulse velocities are ~1e-2 m/s); membrane modulus 1.4 MPa (ASTM D4767's value for latex; butyl
is similar); C_f = 1e-8 m/N (0.07 mm at 7 kN); seating 0.001 in closing half-way at 200 N;
C_b = 2e-9 m/N with τ_b = 20 ms.

References
----------
Armstrong, J. C. & Dunlap, W. A. (1966) Research Report 99-1, Texas Transportation Institute:
Ch. IV (pp. 35–53) "Triaxial compression cells" (1-in hardened stainless piston in two linear ball bushings,
6 × 12-in specimens), "Protective membranes" (1/32-in butyl), Figures 4.7 and 4.8; Ch. V
(pp. 54–97), "Elastic Strain in the Triaxial Cell" (static calibration with a concrete cylinder).
Dunlap, W. A. (1965) Research Report 27-3, Texas Transportation Institute (the apparatus).
Henkel, D. J. & Gilbert, G. D. (1952) The effect of the rubber membrane on the measured triaxial
compression strength of clay samples. Géotechnique 3(1), 20–29.
La Rochelle, P., Leroueil, S., Trak, B., Blais-Leroux, L. & Tavenas, F. (1988) Observational
approach to membrane and area corrections in triaxial tests. ASTM STP 977, 715–731.
Karnopp, D. (1985) Computer simulation of stick-slip friction in mechanical dynamic systems.
J. Dyn. Sys., Meas., Control 107, 100–103.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError
from .recurrence import lfilter
from .validation import check_choice, check_finite, check_ranges, memo_on_array

FRICTION_MODELS = ("regularised", "sign")
_IN = 0.0254  # [m]


@dataclass(frozen=True)
class TriaxialCellParams:
    """Triaxial cell with its loading piston.

    piston_diameter        : loading piston diameter d_p [m]; default 1 in (report 99-1, Ch. IV).
    piston_head_weight     : weight of piston + specimen head W [N]; default 25, assumed.
    friction_force         : Coulomb friction of bushings and seal at zero cell pressure F_0 [N];
                             default 2, assumed.
    friction_per_pressure  : increase of the friction with cell pressure c_p [N/Pa]; default 0, assumed.
    friction_velocity_band : half-width of the regularisation band v_band [m/s]; default 1e-5.
    specimen_diameter      : D [m]; default 6 in = 0.1524 (report 99-1, Ch. IV).
    specimen_height        : H [m]; default 12 in = 0.3048 (report 99-1, Ch. IV).
    membrane_thickness     : t_m [m]; default 1/32 in (report 99-1, "Protective membranes").
    membrane_modulus       : E_m of butyl rubber [Pa]; default 1.4e6, assumed (ASTM D4767 value).
    frame_compliance       : linear static compliance of frame, head and bedding C_f [m/N];
                             default 1e-8, assumed.
    seating_deflection     : closure of the seating at full closure δ_seat [m]; default 2.54e-5, assumed.
    seating_force          : force at half closure of the seating F_seat [N]; default 200, assumed.
    bedding_compliance     : viscoelastic part of C_f, C_b [m/N], <= frame_compliance; default 2e-9, assumed.
    bedding_time           : retardation time of the bedding τ_b [s]; default 0.02, assumed.
    """

    piston_diameter: float = 1.0 * _IN
    piston_head_weight: float = 25.0
    friction_force: float = 2.0
    friction_per_pressure: float = 0.0
    friction_velocity_band: float = 1.0e-5
    specimen_diameter: float = 6.0 * _IN
    specimen_height: float = 12.0 * _IN
    membrane_thickness: float = _IN / 32.0
    membrane_modulus: float = 1.4e6
    frame_compliance: float = 1.0e-8
    seating_deflection: float = 2.54e-5
    seating_force: float = 200.0
    bedding_compliance: float = 2.0e-9
    bedding_time: float = 0.02

    UNITS: ClassVar[dict] = {
        "piston_diameter": "m",
        "piston_head_weight": "N",
        "friction_force": "N",
        "friction_per_pressure": "N/Pa",
        "friction_velocity_band": "m/s",
        "specimen_diameter": "m",
        "specimen_height": "m",
        "membrane_thickness": "m",
        "membrane_modulus": "Pa",
        "frame_compliance": "m/N",
        "seating_deflection": "m",
        "seating_force": "N",
        "bedding_compliance": "m/N",
        "bedding_time": "s",
    }
    RANGES: ClassVar[dict] = {
        "piston_diameter": (1.0e-3, 0.1),
        "piston_head_weight": (0.0, 1.0e4),
        "friction_force": (0.0, 1.0e4),
        "friction_per_pressure": (0.0, 1.0e-3),
        "friction_velocity_band": (1.0e-9, 1.0e-2),
        "specimen_diameter": (0.01, 1.0),
        "specimen_height": (0.01, 2.0),
        "membrane_thickness": (0.0, 0.01),
        "membrane_modulus": (0.0, 1.0e9),
        "frame_compliance": (0.0, 1.0e-5),
        "seating_deflection": (0.0, 0.01),
        "seating_force": (1.0e-3, 1.0e6),
        "bedding_compliance": (0.0, 1.0e-5),
        "bedding_time": (1.0e-6, 100.0),
    }

    def __post_init__(self):
        check_ranges(self)
        if self.bedding_compliance > self.frame_compliance:
            raise InputError("bedding_compliance", self.bedding_compliance,
                             f"[0, frame_compliance = {self.frame_compliance}] m/N (it is part of it)")
        if self.piston_diameter >= self.specimen_diameter:
            raise InputError("piston_diameter", self.piston_diameter,
                             f"less than specimen_diameter = {self.specimen_diameter} m")


class TriaxialCell:
    """Cell and piston between the ram load transducer and the specimen.

    fidelity       : "full" or "ideal" (see module docstring).
    friction_model : "regularised" (ODE use) or "sign" (quasi-static).
    """

    def __init__(self, params: TriaxialCellParams | None = None, fidelity: str = "full",
                 friction_model: str = "regularised"):
        self.params = params if params is not None else TriaxialCellParams()
        check_choice("fidelity", fidelity, VERSIONS)
        check_choice("friction_model", friction_model, FRICTION_MODELS)
        self.fidelity = fidelity
        self.friction_model = friction_model

    @property
    def ideal(self) -> bool:
        return self.fidelity == "ideal"

    @property
    def piston_area(self) -> float:
        """A_p = π d_p² / 4 [m²]."""
        return math.pi / 4.0 * self.params.piston_diameter**2

    @property
    def specimen_area(self) -> float:
        """A_s = π D² / 4 [m²] (initial)."""
        return math.pi / 4.0 * self.params.specimen_diameter**2

    # ------------------------------------------------------------------ forces

    def uplift(self, cell_pressure) -> np.ndarray:
        """Upward force of the cell pressure on the piston, p_cell A_p [N]; p_cell [Pa]."""
        p = check_finite("cell_pressure", cell_pressure)
        if self.ideal:
            return np.zeros_like(p)
        return p * self.piston_area

    def friction(self, piston_velocity, cell_pressure=0.0) -> np.ndarray:
        """Friction force on the piston [N] (downward positive), opposing the velocity [m/s]."""
        v = check_finite("piston_velocity", piston_velocity)
        p = check_finite("cell_pressure", cell_pressure)
        if self.ideal:
            return np.zeros(np.broadcast(v, p).shape)
        P = self.params
        fc = P.friction_force + P.friction_per_pressure * np.maximum(p, 0.0)
        if self.friction_model == "sign":
            s = np.sign(v)
        else:
            s = np.clip(v / P.friction_velocity_band, -1.0, 1.0)
        return -fc * s

    def membrane_force(self, axial_strain) -> np.ndarray:
        """Axial force carried by the membrane, π D t_m E_m ε1 [N] (Henkel & Gilbert 1952);
        axial strain ε1 [-], compression positive."""
        e = check_finite("axial_strain", axial_strain)
        if self.ideal:
            return np.zeros_like(e)
        P = self.params
        return math.pi * P.specimen_diameter * P.membrane_thickness * P.membrane_modulus * e

    def force_on_specimen(self, ram_force, cell_pressure, piston_velocity, axial_strain=None) -> np.ndarray:
        """Deviator force on the specimen [N]: F_ram + W − p_cell A_p + F_f(v) [− F_m(ε1)].

        ram_force [N] (downward positive, as the ram transducer reads it), cell_pressure [Pa],
        piston_velocity [m/s] (downward positive), axial_strain [-] (optional: subtracts the
        membrane's share). Arrays broadcast. A negative result means the piston would lift off
        the head unless a seating load holds it. Ideal cell: returns ram_force.
        """
        F = check_finite("ram_force", ram_force)
        p = check_finite("cell_pressure", cell_pressure)
        v = check_finite("piston_velocity", piston_velocity)
        if self.ideal:
            return np.broadcast_to(F, np.broadcast(F, p, v).shape).astype(float)
        out = F + self.params.piston_head_weight - self.uplift(p) + self.friction(v, p)
        if axial_strain is not None:
            out = out - self.membrane_force(axial_strain)
        return out

    def deviator_stress(self, deviator_force) -> np.ndarray:
        """σ1 − σ3 = F_dev / A_s [Pa] on the initial area."""
        return check_finite("deviator_force", deviator_force) / self.specimen_area

    # ------------------------------------------------------------------ compliance

    def static_deflection(self, force) -> np.ndarray:
        """Static cell deflection δ_s = C_f F + δ_seat F⁺/(F⁺ + F_seat) [m]; force [N]."""
        F = check_finite("force", force)
        if self.ideal:
            return np.zeros_like(F)
        P = self.params
        Fp = np.maximum(F, 0.0)
        return P.frame_compliance * F + P.seating_deflection * Fp / (Fp + P.seating_force)

    def dynamic_deflection(self, force_rate) -> np.ndarray:
        """Rate-dependent part a static calibration misses, δ_d = −C_b τ_b dF/dt [m]; rate [N/s]."""
        r = check_finite("force_rate", force_rate)
        if self.ideal:
            return np.zeros_like(r)
        return -self.params.bedding_compliance * self.params.bedding_time * r

    def compliance_deflection(self, force, force_rate) -> np.ndarray:
        """Cell deflection δ_s(F) + δ_d(dF/dt) [m] (quasi-static expansion of the bedding
        element, valid while F varies slowly against τ_b); force [N], force_rate [N/s]."""
        return self.static_deflection(force) + self.dynamic_deflection(force_rate)

    def bedding_steps(self, t):
        """(the steps h [s] of the times t, exp(−h/τ_b), whether they are uniform): what
        :meth:`compliance_history` derives from t, remembered per read-only time grid."""
        tau = self.params.bedding_time
        return memo_on_array(t, ("bedding", tau), lambda tt: _bedding_steps(tt, tau))

    def compliance_history(self, t, force) -> np.ndarray:
        """Cell deflection [m] for a sampled force history, bedding integrated exactly.

        t [s] strictly increasing, force [N] at t (taken linear between samples). The bedding
        starts relaxed (δ_b = C_b F(t0)). Over a step h with force rate r = ΔF/h:
        δ_b(t+h) = C_b (F(t+h) − r τ_b) + (δ_b(t) − C_b (F(t) − r τ_b)) exp(−h/τ_b).
        """
        t = check_finite("t", t)
        F = check_finite("force", force)
        if t.ndim != 1 or F.shape != t.shape or t.size < 1:
            raise InputError("force", F.shape, f"a 1-D array of the shape of t {t.shape}")
        P = self.params
        Cb, tau = P.bedding_compliance, P.bedding_time
        h, decay, uniform = self.bedding_steps(t)
        if self.ideal:
            return np.zeros_like(F)
        db = np.empty_like(F)
        db[0] = Cb * F[0]
        r = np.diff(F) / h
        # db[j+1] = decay_j db[j] + u_j with u_j = C_b(F[j+1] − r_j τ) − decay_j C_b(F[j] − r_j τ)
        u = Cb * (F[1:] - r * tau) - decay * Cb * (F[:-1] - r * tau)
        if uniform:
            # uniform sampling: a first-order recursive filter (same recurrence, vectorised)
            y, _ = lfilter([1.0], [1.0, -decay[0]], u, [decay[0] * db[0]])
            db[1:] = y
        else:
            for j in range(h.size):
                db[j + 1] = decay[j] * db[j] + u[j]
        return self.static_deflection(F) - Cb * F + db


def _bedding_steps(t: np.ndarray, tau: float):
    """The steps h of the times t (strictly increasing, else InputError), exp(−h/τ) and whether
    the steps are uniform (to 1e-9): what :meth:`TriaxialCell.compliance_history` derives from t."""
    h = np.diff(t)
    if np.any(h <= 0):
        raise InputError("t", "unsorted", "strictly increasing times [s]")
    return h, np.exp(-h / tau), bool(h.size and np.allclose(h, h[0], rtol=1e-9, atol=0.0))


class IdealTriaxialCell(TriaxialCell):
    """Null cell: no friction, uplift, weight, membrane or compliance."""

    def __init__(self, params: TriaxialCellParams | None = None):
        super().__init__(params, fidelity="ideal")


#: the cell's versions (virtual_lab.hardware.registry)
VERSIONS = {"full": TriaxialCell, "ideal": IdealTriaxialCell}
