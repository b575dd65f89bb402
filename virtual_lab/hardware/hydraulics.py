"""Hydraulics of one loading station: regulator, solenoid valve ports, restrictor, ram, load path.

Circuit (one station; report 99-1, Ch. IV "Repetitive loading unit", Figure 4.6)::

    supply p_s ──[solenoid supply port s·A_v]──[restrictor A_r]── ram chamber (V, K_eff) ── ram A
    tank 0     ──[solenoid exhaust port (1−s)·A_v]──[restrictor A_r]──┘                     │
                                                                         load path F(x) ◄──┘

s(t) ∈ [0, 1] is the solenoid valve opening (`virtual_lab.hardware.timer`). The report says
that each station has "a restrictor valve and an adjustable pressure regulator"; the order of
the parts is not given. Here the restrictor sits between the valve and the ram, so it throttles
both the loading and the unloading flow (assumed). The valve is a zero-lap three-way valve:
its supply and exhaust port areas are s·A_v and (1 − s)·A_v; during the few milliseconds of a
valve stroke the two paths are treated as independent series paths (the pressure of the node
between valve and restrictor is not solved), exact for s ∈ {0, 1}.

Equations
---------
*Orifice* (sharp-edged orifice, turbulent: Merritt 1967, ch. 3), with a laminar band::

    Q = C_d A √(2/ρ) g(Δp),   g(Δp) = sign(Δp) √|Δp|     for |Δp| >= Δp_t
                              g(Δp) = Δp / √Δp_t           for |Δp| <  Δp_t

g is continuous at ±Δp_t and its slope is bounded by 1/√Δp_t, so the right-hand side of the
ODE is Lipschitz (√|Δp| alone has an infinite slope at Δp = 0, where the flow reverses at
every pulse; a solver then takes tiny steps or fails). The band stands for the laminar regime
of an orifice at low Reynolds number, where Q ∝ Δp (Merritt 1967, ch. 3). Inside the
band the orifice is exactly a linear resistance::

    R_hyd = √(ρ Δp_t / 2) / (C_d A)          [Pa s m^-3]

Two turbulent orifices in series with the same C_d act as one of area
A_eff = (A_1^-2 + A_2^-2)^-1/2.

*Entrained air* (Wood's equation for a bubbly mixture; the series formula of Merritt 1967,
ch. 2, 1/β_e = 1/β_l + (V_g/V_t)/β_g, container compliance lumped into K_oil)::

    α(p)       = α_0 r / ((1 − α_0) + α_0 r),  r = (p_atm / p_abs)^(1/n)   gas volume fraction
    1/K_eff(p) = (1 − α)/K_oil + α / (n p_abs)

with α_0 the air fraction at atmospheric pressure, n the polytropic index (1 isothermal,
1.4 adiabatic) and p_abs = p + p_atm (floored at 1 kPa: cavitation is not modelled).

*Ram and load path* (quasi-static: the ram and piston inertia, ~300 Hz and up on a specimen,
are far above the 0.2 s pulse band). The ram displacement x [m] is the state; the chamber
pressure follows from force balance p = F(x)/A, so dp/dt = k_t(x)/A · dx/dt with
k_t = dF/dx the tangent stiffness of the load path. Oil continuity,
Q = A dx/dt + (V/K_eff) dp/dt, gives::

    dx/dt = Q / (A + V k_t / (K_eff A)),     V = V_0 + A (x − x_0)

A negative tangent stiffness (a softening load path) is clipped to zero and reported as an
event ``load_path_softening``. Integration: `scipy.integrate.solve_ivp`, method "Radau"
(stiff: the laminar band and a stiff dummy cell give eigenvalues ~ 10^3–10^4 s^-1), one call
per segment between the command's breakpoints so no step crosses a jump or kink of s(t).

*Linear limit* (laminar orifice, K_eff and V constant, linear stiffness k). With
C_total = V/K_eff + A²/k [m³/Pa] the continuity equation becomes C_total dp/dt = (p_s − p)/R_hyd,
so a step of the valve gives p(t) = p_s (1 − exp(−t/τ)) with::

    τ = R_hyd · C_total = R_hyd (V/K_eff + A²/k)       [s]

(`rise_time_constant`). R_hyd is the slope of the laminar band, far below the resistance the
turbulent orifice shows at working pressure differences (τ ≈ 1.7 ms against a 63 % rise of
≈ 35 ms with the defaults). With Δp_t set to a working difference Δp_op, R_hyd equals the secant
resistance Δp_op/Q of the turbulent orifice there, so ``orifice="linear"`` with
Δp_t = p_s is a one-parameter approximation of the turbulent rise. The oil term V/K_eff and the load term A²/k add because the oil that
enters is either compressed or displaces the ram: a softer specimen takes more oil per pascal,
so the pulse rises more slowly (in the turbulent regime too).

*Solvers* (``RamHydraulics(..., solver=)``, :meth:`RamHydraulics.drive`, the rig's
``[rig] hydraulic_solver``): ``"trapezoid"`` integrates the ODE above by the implicit trapezoidal
rule at the sample times, compiled (numba; a scalar Newton iteration per step, A-stable and second
order: against Radau at rtol 1e-9 it agrees to 1.6e-5 of the peak force at 10 kHz, dt = 0.1 ms
against the ~1.7 ms chamber time constant, and to 4.0e-4 at 2 kHz during the rise; the
speed-error study measures what reaches the reduced modulus); ``"radau"`` is scipy's stiff
solver at ``rtol`` (the reference).  Both evaluate the same compiled right-hand side
(:func:`ram_velocity`); the trapezoid needs the load path as a :class:`LoadPath` (a C² cubic
spline of the specimen's loading branch with its analytic tangent).  The null version is the
ideal servo below.

Null version (``fidelity="ideal"`` or `IdealRamHydraulics`, an ideal servo): the ram force follows
the command instantly, F = s(t) p_set A; pressure s p_set; displacement from F(x) = F; flow
A dx/dt (:meth:`RamHydraulics.drive` leaves the ram's motion out: displacement 0).

Defaults (all assumed unless cited; the report gives no hydraulic figures, and RR 27-3 is not
at hand)
--------
regulator 500 psi (3.447 MPa): with a 2-in bore ram gives 1570 lb, about 55 psi of deviator on a
6-in specimen; ram bore 2 in; chamber + hose volume 100 cm³; restrictor 1.2 mm equivalent orifice
(63 % of the force in about 35 ms on a granular specimen of 8e6 N/m, 11 ms on a steel dummy
cell, so the 0.2 s pulse is nearly square); valve port 3 mm;
C_d = 0.61 (Merritt 1967, sharp-edged orifice); mineral oil ρ = 870 kg/m³, K_oil = 1.5 GPa
(Merritt 1967, ch. 2); 0.5 % entrained air, isothermal (n = 1: small bubbles exchange heat
within milliseconds); laminar band Δp_t = 10 kPa (1.5 psi, under 0.3 % of the working pressure).

References
----------
Armstrong, J. C. & Dunlap, W. A. (1966) Research Report 99-1, Texas Transportation Institute,
Ch. IV (pp. 35–53), "Testing Equipment" — "Repetitive loading unit" (four stations,
interchangeable rams, restrictor valve and regulator per station), Figure 4.6.
Dunlap, W. A. (1965) Research Report 27-3, Texas Transportation Institute (the apparatus).
Merritt, H. E. (1967) Hydraulic Control Systems, Wiley: ch. 2 (effective bulk modulus, entrained
air, series formula), ch. 3 (orifice flow, laminar and turbulent regimes).
Wood, A. B. (1930) A Textbook of Sound, Bell, London (sound speed / compressibility of mixtures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, ClassVar

from .._numba import nb
import numpy as np

from ..errors import InputError, VirtualLabError
from ..events import Event
from .load_path import LoadPath
from .timer import ValveSchedule, _limit
from .validation import check_choice, check_finite, check_range, check_ranges, memo_on_array, read_only

ORIFICE_MODELS = ("turbulent", "linear")
SOLVERS = ("trapezoid", "radau")
_MIN_ABS_PRESSURE = 1.0e3  # [Pa] floor of the absolute pressure in K_eff (no cavitation model)


def ram_area(bore_diameter: float, rod_diameter: float = 0.0) -> float:
    """Piston area of an interchangeable ram, π/4 (D² − d²) [m²]; D, d [m]."""
    if not (math.isfinite(bore_diameter) and bore_diameter > 0):
        raise InputError("bore_diameter", bore_diameter, "(0, inf) m")
    if not (math.isfinite(rod_diameter) and 0 <= rod_diameter < bore_diameter):
        raise InputError("rod_diameter", rod_diameter, f"[0, {bore_diameter}) m")
    return math.pi / 4.0 * (bore_diameter**2 - rod_diameter**2)


@dataclass(frozen=True)
class HydraulicParams:
    """One loading station (gauge pressures).

    regulator_pressure    : regulator setting p_s [Pa]; default 3.447e6 (500 psi), assumed.
    ram_area              : ram piston area A [m²]; default 2-in bore (2.027e-3), assumed.
    chamber_volume        : oil volume between restrictor and ram V_0 [m³]; default 1e-4, assumed.
    restrictor_area       : restrictor (needle valve) orifice area A_r [m²]; default 1.2 mm dia., assumed.
    valve_port_area       : solenoid valve port area A_v [m²]; default 3 mm dia., assumed.
    discharge_coefficient : C_d [-]; default 0.61 (Merritt 1967, sharp-edged orifice).
    oil_density           : ρ [kg/m³]; default 870 (mineral oil), assumed.
    oil_bulk_modulus      : K_oil, oil with hose walls [Pa]; default 1.5e9 (Merritt 1967, ch. 2).
    air_fraction          : entrained air volume fraction at atmospheric pressure α_0 [-];
                            default 0.005, assumed.
    polytropic_index      : n of the air [-], 1 (isothermal) to 1.4 (adiabatic); default 1.
    transition_pressure   : half-width of the laminar band of the orifice law Δp_t [Pa];
                            default 1e4, assumed.
    atmospheric_pressure  : p_atm [Pa]; default 101325.
    """

    regulator_pressure: float = 3.447e6
    ram_area: float = math.pi / 4.0 * (2.0 * 0.0254) ** 2
    chamber_volume: float = 1.0e-4
    restrictor_area: float = math.pi / 4.0 * (1.2e-3) ** 2
    valve_port_area: float = math.pi / 4.0 * (3.0e-3) ** 2
    discharge_coefficient: float = 0.61
    oil_density: float = 870.0
    oil_bulk_modulus: float = 1.5e9
    air_fraction: float = 0.005
    polytropic_index: float = 1.0
    transition_pressure: float = 1.0e4
    atmospheric_pressure: float = 101325.0

    UNITS: ClassVar[dict] = {
        "regulator_pressure": "Pa",
        "ram_area": "m^2",
        "chamber_volume": "m^3",
        "restrictor_area": "m^2",
        "valve_port_area": "m^2",
        "discharge_coefficient": "",
        "oil_density": "kg/m^3",
        "oil_bulk_modulus": "Pa",
        "air_fraction": "",
        "polytropic_index": "",
        "transition_pressure": "Pa",
        "atmospheric_pressure": "Pa",
    }
    RANGES: ClassVar[dict] = {
        "regulator_pressure": (0.0, 1.0e8),
        "ram_area": (1.0e-6, 1.0),
        "chamber_volume": (1.0e-9, 1.0),
        "restrictor_area": (1.0e-12, 1.0e-2),
        "valve_port_area": (1.0e-12, 1.0e-2),
        "discharge_coefficient": (0.01, 1.0),
        "oil_density": (100.0, 3000.0),
        "oil_bulk_modulus": (1.0e6, 1.0e12),
        "air_fraction": (0.0, 0.5),
        "polytropic_index": (1.0, 1.4),
        "transition_pressure": (1.0, 1.0e9),
        "atmospheric_pressure": (1.0e3, 1.0e6),
    }

    def __post_init__(self):
        check_ranges(self)


# ----------------------------------------------------------------------------- physics functions

@nb.njit(cache=True)
def _g(dp, dpt, linear):
    """g(Δp) of the orifice law (module docstring): square root outside the laminar band,
    linear inside (``linear``: linear everywhere)."""
    if linear or abs(dp) < dpt:
        return dp / math.sqrt(dpt)
    return math.copysign(math.sqrt(abs(dp)), dp)


@nb.njit(cache=True)
def _series_area(opening, port, restrictor):
    """Effective area of the valve port (opening · A_v) and the restrictor in series [m²]."""
    a1 = opening * port
    if a1 <= 0.0:
        return 0.0
    return a1 * restrictor / math.sqrt(a1 * a1 + restrictor * restrictor)


@nb.njit(cache=True)
def _k_eff(p, K_oil, air, patm, n):
    """Effective bulk modulus [Pa] at gauge pressure p (Wood / series formula)."""
    p_abs = max(p + patm, _MIN_ABS_PRESSURE)
    if air == 0.0:
        return K_oil
    r = (patm / p_abs) ** (1.0 / n)
    a = air * r / ((1.0 - air) + air * r)
    return 1.0 / ((1.0 - a) / K_oil + a / (n * p_abs))


#: layout of the parameter vector of :func:`ram_velocity` (:func:`ram_constants`)
_PRM = ("ram_area", "chamber_volume", "valve_port_area", "restrictor_area", "discharge_coefficient", "oil_density",
        "oil_bulk_modulus", "air_fraction", "polytropic_index", "transition_pressure", "atmospheric_pressure",
        "regulator_pressure")


def ram_constants(params: "HydraulicParams", x0: float = 0.0, stroke_volume: bool = True,
                  orifice: str = "turbulent") -> np.ndarray:
    """The parameter vector of :func:`ram_velocity`: the station's parameters, the reference
    displacement x0 [m] of the chamber volume, whether the stroke changes it, the orifice law."""
    return np.array([getattr(params, k) for k in _PRM] + [float(x0), 1.0 if stroke_volume else 0.0,
                                                          1.0 if orifice == "linear" else 0.0], float)


@nb.njit(cache=True)
def ram_velocity(x, s, F, k, prm):
    """dx/dt [m/s] of the ram (module docstring): displacement x [m], valve opening s [-], load
    force F [N] and tangent stiffness k >= 0 [N/m] at x, parameters ``prm`` (:func:`ram_constants`)."""
    A, V0, port, restr, cd, rho = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    K_oil, air, n, dpt, patm, preg = prm[6], prm[7], prm[8], prm[9], prm[10], prm[11]
    x0, stroke, linear = prm[12], prm[13], prm[14] != 0.0
    p = F / A
    root = cd * math.sqrt(2.0 / rho)
    Qs = root * _series_area(s, port, restr) * _g(preg - p, dpt, linear)
    Qe = root * _series_area(1.0 - s, port, restr) * _g(p, dpt, linear)
    V = max(V0 + A * (x - x0) * stroke, 1e-3 * V0)
    K = _k_eff(p, K_oil, air, patm, n)
    return (Qs - Qe) / (A + V * k / (K * A))


def orifice_flow(dp, area, discharge_coefficient: float, density: float, transition_pressure: float):
    """Orifice flow with a laminar band, Q = C_d A √(2/ρ) g(Δp) [m³/s] (see module docstring).

    dp [Pa] (array), area [m²] (array, >= 0), density [kg/m³], transition_pressure Δp_t [Pa].
    """
    dp = check_finite("dp", dp)
    area = check_finite("area", area)
    sq = math.sqrt(transition_pressure)
    adp = np.abs(dp)
    g = np.where(adp >= transition_pressure, np.sign(dp) * np.sqrt(adp), dp / sq)
    return discharge_coefficient * area * math.sqrt(2.0 / density) * g


def linear_orifice_flow(dp, area, discharge_coefficient: float, density: float, transition_pressure: float):
    """Linearised orifice, Q = Δp / R_hyd with R_hyd = √(ρ Δp_t/2)/(C_d A): the laminar band
    extended to every Δp [m³/s]."""
    dp = check_finite("dp", dp)
    area = check_finite("area", area)
    return discharge_coefficient * area * math.sqrt(2.0 / density) * dp / math.sqrt(transition_pressure)


def laminar_resistance(area: float, discharge_coefficient: float, density: float,
                       transition_pressure: float) -> float:
    """R_hyd = √(ρ Δp_t / 2) / (C_d A) [Pa s/m³]: slope Δp/Q of the orifice law inside its band."""
    if not area > 0:
        raise InputError("area", area, "(0, inf) m^2")
    return math.sqrt(density * transition_pressure / 2.0) / (discharge_coefficient * area)


def series_orifice_area(a1, a2):
    """Effective area of two orifices in series (same C_d), (a1⁻² + a2⁻²)^(-1/2) [m²]; 0 if either is 0."""
    a1 = np.asarray(a1, dtype=float)
    a2 = np.asarray(a2, dtype=float)
    den = np.sqrt(a1 * a1 + a2 * a2)
    safe = np.where(den > 0, den, 1.0)
    return np.where(den > 0, a1 * a2 / safe, 0.0)


def path_area(params: HydraulicParams, opening):
    """Effective area of the path valve port (opening · A_v) + restrictor [m²]; opening [-]."""
    return series_orifice_area(np.asarray(opening, dtype=float) * params.valve_port_area, params.restrictor_area)


def air_volume_fraction(pressure, params: HydraulicParams):
    """Gas volume fraction α(p) [-] at gauge pressure p [Pa] (polytropic compression of α_0)."""
    p_abs = np.maximum(check_finite("pressure", pressure) + params.atmospheric_pressure, _MIN_ABS_PRESSURE)
    a0 = params.air_fraction
    r = (params.atmospheric_pressure / p_abs) ** (1.0 / params.polytropic_index)
    return a0 * r / ((1.0 - a0) + a0 * r)


def effective_bulk_modulus(pressure, params: HydraulicParams):
    """Effective bulk modulus of oil with entrained air (Wood / series formula) [Pa] at gauge
    pressure p [Pa]: 1/K_eff = (1 − α)/K_oil + α/(n p_abs)."""
    p_abs = np.maximum(check_finite("pressure", pressure) + params.atmospheric_pressure, _MIN_ABS_PRESSURE)
    a = air_volume_fraction(pressure, params)
    return 1.0 / ((1.0 - a) / params.oil_bulk_modulus + a / (params.polytropic_index * p_abs))


def hydraulic_resistance(params: HydraulicParams, opening: float = 1.0) -> float:
    """Linearised resistance R_hyd of the supply (or exhaust) path at valve opening [-] [Pa s/m³]."""
    return laminar_resistance(float(path_area(params, opening)), params.discharge_coefficient,
                              params.oil_density, params.transition_pressure)


def total_capacitance(params: HydraulicParams, stiffness: float, pressure: float = 0.0) -> float:
    """C_total = V_0/K_eff(p) + A²/k [m³/Pa]; stiffness k [N/m] of a linear load path, p [Pa]."""
    if not (math.isfinite(stiffness) and stiffness > 0):
        raise InputError("stiffness", stiffness, "(0, inf) N/m")
    return (params.chamber_volume / float(effective_bulk_modulus(pressure, params))
            + params.ram_area**2 / stiffness)


def rise_time_constant(params: HydraulicParams, stiffness: float, pressure: float = 0.0,
                       opening: float = 1.0) -> float:
    """τ = R_hyd C_total [s] of the linearised-orifice station (derivation: module docstring)."""
    return hydraulic_resistance(params, opening) * total_capacitance(params, stiffness, pressure)


def linear_step_response(t, params: HydraulicParams, stiffness: float, pressure: float = 0.0):
    """Chamber pressure after an instant valve opening at t = 0 in the linear limit,
    p(t) = p_s (1 − exp(−t/τ)) [Pa]; t [s] (array)."""
    tau = rise_time_constant(params, stiffness, pressure)
    return params.regulator_pressure * -np.expm1(-np.asarray(t, dtype=float) / tau)


# ----------------------------------------------------------------------------- inputs

class _Load:
    """A load path: force F(x) [N] and tangent stiffness dF/dx [N/m]."""

    def __init__(self, load, name: str):
        self.name = name
        if callable(load):
            self.k = None
            self.fn = load
        else:
            try:
                k = float(load)
            except (TypeError, ValueError):
                raise InputError(name, load, "a stiffness k > 0 [N/m] or a callable x [m] -> force [N]") from None
            if not (math.isfinite(k) and k > 0):
                raise InputError(name, load, "a stiffness k > 0 [N/m] or a callable x [m] -> force [N]")
            self.k = k
            self.fn = None

    def force(self, x: float) -> float:
        if self.k is not None:
            return self.k * x
        f = float(self.fn(x))
        if not math.isfinite(f):
            raise InputError(self.name, f"F({x!r}) = {f!r}", "finite forces [N]")
        return f

    def force_array(self, x: np.ndarray) -> np.ndarray:
        """Forces at many displacements: one vectorised call when the callable takes arrays."""
        x = np.asarray(x, float)
        if self.k is not None:
            return self.k * x
        try:
            f = np.asarray(self.fn(x), float)
        except Exception:  # a scalar-only callable
            f = None
        if f is None or f.shape != x.shape:
            f = np.array([self.force(xx) for xx in x])
        if not np.all(np.isfinite(f)):
            raise InputError(self.name, "non-finite F(x)", "finite forces [N]")
        return f

    def tangent_array(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        if self.k is not None:
            return np.full(x.shape, self.k)
        deriv = getattr(self.fn, "tangent", None)
        if deriv is not None:
            return np.asarray(deriv(x), float)
        h = 1.0e-9 + 1.0e-6 * np.abs(x)
        return (self.force_array(x + h) - self.force_array(x - h)) / (2.0 * h)

    def tangent(self, x: float) -> float:
        if self.k is not None:
            return self.k
        deriv = getattr(self.fn, "tangent", None)
        if deriv is not None:  # the load supplies its own (smooth) tangent stiffness
            return float(deriv(x))
        h = 1.0e-9 + 1.0e-6 * abs(x)
        return (self.force(x + h) - self.force(x - h)) / (2.0 * h)

    def invert(self, target: float, x_guess: float = 0.0) -> float:
        """x with F(x) = target (F increasing), by bracketing + Brent."""
        if self.k is not None:
            return target / self.k
        lo, hi, step = x_guess, x_guess, 1.0e-4
        while self.force(lo) > target:
            lo -= step
            step *= 2.0
            if step > 10.0:
                raise InputError(self.name, target, "a load path whose force reaches the commanded force")
        step = 1.0e-4
        while self.force(hi) < target:
            hi += step
            step *= 2.0
            if step > 10.0:
                raise InputError(self.name, target, "a load path whose force reaches the commanded force")
        if lo == hi:
            return lo
        from scipy.optimize import brentq  # scipy's solvers are imported where used (start-up)

        return brentq(lambda x: self.force(x) - target, lo, hi, xtol=1e-15, rtol=1e-12)


class _Command:
    """Valve opening s(t) [-]: a ValveSchedule-like object, an array on t, a constant or a callable."""

    def __init__(self, command, t: np.ndarray, name: str):
        self.name = name
        self.times = self.values = None
        self.fn = None
        self._sampled = False
        self.schedule = None
        if hasattr(command, "times") and hasattr(command, "values") and hasattr(command, "limit"):
            self.times = np.asarray(command.times, dtype=float)
            self.values = np.asarray(command.values, dtype=float)
            self._limit = command.limit
            if type(command) is ValveSchedule:  # its limit is timer._limit on (times, values)
                self.schedule = command
        elif callable(command):
            self.fn = command
        elif np.ndim(command) == 0:
            try:
                v = float(command)
            except (TypeError, ValueError):
                raise InputError(name, command, "a valve opening in [0, 1], an array on t, a callable or a schedule") from None
            self._check(np.array([v]))
            self.fn = lambda tt: v
        else:
            arr = np.asarray(command, dtype=float)
            if arr.shape != t.shape:
                raise InputError(name, arr.shape, f"an opening array of the shape of t {t.shape}, a callable or a schedule")
            self._check(arr)
            self.times, self.values = t, arr
            self._limit = self._pl_limit
            self._sampled = True
        if self.values is not None:
            self._check(self.values)

    def _check(self, v):
        v = np.asarray(v, dtype=float)
        if not (np.all(np.isfinite(v)) and np.all((v >= 0.0) & (v <= 1.0))):
            bad = v[~(np.isfinite(v) & (v >= 0.0) & (v <= 1.0))]
            raise InputError(self.name, float(bad.flat[0]), "valve opening fractions in [0, 1]")

    def _pl_limit(self, t, side="right"):
        t = np.asarray(t, dtype=float)
        return np.interp(t, self.times, self.values)

    @property
    def breakpoints(self) -> np.ndarray:
        """Times where s may jump or change slope (a sampled array: only where its slope changes)."""
        if self.times is None:
            return np.empty(0)
        if not self._sampled:
            return np.unique(self.times)
        slope = np.diff(self.values) / np.diff(self.times)
        scale = max(1.0, float(np.max(np.abs(slope))))
        kink = np.abs(np.diff(slope)) > 1e-12 * scale
        return self.times[1:-1][kink]

    def segment(self, a: float, b: float) -> Callable[[float], float]:
        """s on [a, b], where no breakpoint lies strictly inside (linear, one-sided end values)."""
        if self.fn is not None:
            fn = self.fn

            def s(tt):
                v = float(fn(tt))
                if not (0.0 <= v <= 1.0):
                    raise InputError(self.name, v, "valve opening fractions in [0, 1]")
                return v
            return s
        va = float(self._limit(np.array([a]), side="right")[0])
        vb = float(self._limit(np.array([b]), side="left")[0]) if b > a else va
        span = b - a
        if span <= 0 or va == vb:
            return lambda tt: va
        return lambda tt: va + (vb - va) * min(max((tt - a) / span, 0.0), 1.0)

    def at(self, t: np.ndarray) -> np.ndarray:
        """s at the output times (right-continuous)."""
        if self.fn is not None:
            v = np.array([float(self.fn(tt)) for tt in t])
            self._check(v)
            return v
        return np.asarray(self._limit(t, side="right"), dtype=float)


def _check_time(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return memo_on_array(t, "hydraulics.time", _checked_time)


def _checked_time(t: np.ndarray) -> np.ndarray:
    if t.ndim != 1 or t.size < 2:
        raise InputError("t", t.shape, "a 1-D array of at least two times [s]")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError("t", "unsorted or non-finite", "finite, strictly increasing times [s]")
    return t


# ----------------------------------------------------------------------------- the load path

@nb.njit(cache=True)
def _spline(x, xb, c, x_end, F_end, k_end, k_0):
    """Force and tangent (>= 0) of a :class:`LoadPath` at x: its cubic pieces, linear outside."""
    if x > x_end:
        return F_end + k_end * (x - x_end), k_end
    if x < 0.0:
        return k_0 * x, k_0
    j = _search_piece(xb, x)
    F, k = _cubic(c, j, x - xb[j])
    return F, max(k, 0.0)


@nb.njit(cache=True, inline="always")
def _search_piece(xb, x):
    """The cubic piece of the load path at x: np.searchsorted(xb, x) − 1 clamped to the pieces."""
    return min(max(np.searchsorted(xb, x) - 1, 0), xb.size - 2)


@nb.njit(cache=True, inline="always")
def _cubic(c, j, h):
    """Force and tangent (not clipped) of the load path's cubic piece j at h = x − x_j, as
    scipy's PPoly sums the powers."""
    return ((c[0, j] * h + c[1, j]) * h + c[2, j]) * h + c[3, j], (3.0 * c[0, j] * h + 2.0 * c[1, j]) * h + c[2, j]


@nb.njit(cache=True)
def _rate_on_path(x, s, prm, xb, c, spl):
    F, k = _spline(x, xb, c, spl[0], spl[1], spl[2], spl[3])
    return ram_velocity(x, s, F, k, prm)


@nb.njit(cache=True, inline="always")
def _k_abs(p_abs, K_oil, air, patm, n):
    """:func:`_k_eff` at the (floored) absolute pressure p_abs, its operations in order; pow(r, 1.0)
    is r exactly (a result within 0.52 ulp of an exactly representable one), so n = 1 skips it."""
    if air == 0.0:
        return K_oil
    r = patm / p_abs
    if n != 1.0:
        r = r ** (1.0 / n)
    a = air * r / ((1.0 - air) + air * r)
    return 1.0 / ((1.0 - a) / K_oil + a / (n * p_abs))


@nb.njit(cache=True, inline="always")
def _rate_step(x, q_supply, q_exhaust, j, xb, c, K):
    """:func:`_rate_on_path` at x with what stays fixed over a run or a step passed in, every
    operation of ram_velocity in its order (the same doubles); returns (dx/dt, the spline piece).

    q_supply, q_exhaust : C_d √(2/ρ) × the series area of the supply and exhaust paths at the
        step's valve opening (a shut path, q = +0, passes 0 × g = a zero of g's sign, which is
        its argument's);
    j : the spline piece of the previous call, 0 at the first: :func:`_spline`'s piece
        (np.searchsorted(xb, x) - 1, clamped to the pieces) is j while x is in (xb[j], xb[j+1]];
    K : the run's constants (:func:`_trapezoid`): the load path's ends, the station's parameters,
        √Δp_t (math.sqrt is correctly rounded: the same double at every call), 10⁻³ V_0, and
        K_eff(p_atm) × A (at rest p + p_atm rounds to p_atm, where K × A is that product).
    """
    x_end, F_end, k_end, k_0, A, V0, V_min, dpt, sq_dpt, patm, preg, x0, stroke, linear, ka_atm, \
        K_oil, air, n = K
    if x > x_end:
        F, k = F_end + k_end * (x - x_end), k_end
    elif x < 0.0:
        F, k = k_0 * x, k_0
    else:
        if not (xb[j] < x <= xb[j + 1]):  # the piece of the last call unless x left it
            j = _search_piece(xb, x)
        F, k = _cubic(c, j, x - xb[j])
        k = max(k, 0.0)
    p = F / A
    if q_supply != 0.0:
        d = preg - p
        Qs = q_supply * (d / sq_dpt if (linear != 0.0 or abs(d) < dpt) else math.copysign(math.sqrt(abs(d)), d))
    else:
        Qs = math.copysign(0.0, preg - p)
    if q_exhaust != 0.0:
        Qe = q_exhaust * (p / sq_dpt if (linear != 0.0 or abs(p) < dpt) else math.copysign(math.sqrt(abs(p)), p))
    else:
        Qe = math.copysign(0.0, p)
    V = max(V0 + A * (x - x0) * stroke, V_min)
    p_abs = max(p + patm, _MIN_ABS_PRESSURE)
    KA = ka_atm if p_abs == patm else _k_abs(p_abs, K_oil, air, patm, n) * A
    return (Qs - Qe) / (A + V * k / KA), j


@nb.njit(cache=True, inline="always")
def _newton_update(y, xn, dt, f_n, fy, fh, h):
    """One update of the Newton iteration of :func:`_trapezoid` on g(y) = y − x_n − dt/2 (f_n +
    f(y)) from f(y) and f(y + h): (the new y, converged)."""
    dfy = (fh - fy) / h
    gy = y - xn - 0.5 * dt * (f_n + fy)
    dg = 1.0 - 0.5 * dt * dfy
    if dg <= 0.0:
        dg = 1.0
    step = gy / dg
    y -= step
    return y, abs(step) <= 1e-13 * max(abs(y), 1e-12)


@nb.njit(cache=True)
def _trapezoid(t, s_vals, prm, xb, c, spl):
    """Ram displacement at the sample times t (from x = 0), valve opening s_vals at t: the
    implicit trapezoidal rule, a Newton iteration per step (difference quotient for the slope)
    from an explicit predictor.  The right-hand side is :func:`_rate_on_path` evaluated by
    :func:`_rate_step` (inlined; what is fixed over the run or a step computed once):
    :func:`_trapezoid_reference` evaluates it whole at every call, to the same doubles."""
    n_t = t.size
    x = np.zeros(n_t)
    A, V0, port, restr = prm[0], prm[1], prm[2], prm[3]
    K_oil, air, n, dpt, patm = prm[6], prm[7], prm[8], prm[9], prm[10]
    root = prm[4] * math.sqrt(2.0 / prm[5])
    k_atm = _k_abs(max(patm, _MIN_ABS_PRESSURE), K_oil, air, patm, n)
    K = (spl[0], spl[1], spl[2], spl[3], A, V0, 1e-3 * V0, dpt, math.sqrt(dpt), patm, prm[11], prm[12], prm[13],
         prm[14], k_atm * A, K_oil, air, n)
    xn = 0.0
    s_prev = s_vals[0]
    qs = root * _series_area(s_prev, port, restr)
    qe = root * _series_area(1.0 - s_prev, port, restr)
    f_n, j = _rate_step(xn, qs, qe, 0, xb, c, K)
    for i in range(1, n_t):
        dt = t[i] - t[i - 1]
        s1 = s_vals[i]
        if s1 != s_prev:
            qs = root * _series_area(s1, port, restr)
            qe = root * _series_area(1.0 - s1, port, restr)
            s_prev = s1
        y = xn + dt * f_n  # the predictor, then Newton on g(y) = y − x_n − dt/2 (f_n + f(y))
        for _ in range(30):
            fy, j = _rate_step(y, qs, qe, j, xb, c, K)
            h = 1e-9 * max(abs(y), 1e-9)
            fh, j = _rate_step(y + h, qs, qe, j, xb, c, K)
            y, done = _newton_update(y, xn, dt, f_n, fy, fh, h)
            if done:
                break
        xn = y
        f_n, j = _rate_step(xn, qs, qe, j, xb, c, K)
        x[i] = xn
    return x


@nb.njit(cache=True)
def _trapezoid_on_schedule(t, kt, kv, prm, xb, c, spl):
    """:func:`_trapezoid` on the valve schedule (knot times kt, values kv) sampled at t as
    ``ValveSchedule.limit(t)`` samples it (:func:`timer._limit`, right-continuous): the two
    kernels a cycle always calls together in one (one cache load per process, one call per
    cycle; the same doubles)."""
    return _trapezoid(t, _limit(kt, kv, t, True), prm, xb, c, spl)


@nb.njit(cache=True)
def _trapezoid_reference(t, s_vals, prm, xb, c, spl):
    """:func:`_trapezoid` evaluating :func:`_rate_on_path` whole at every call (the form before
    its factors were hoisted; tests compare the two bit for bit)."""
    n_t = t.size
    x = np.zeros(n_t)
    xn = 0.0
    f_n = _rate_on_path(xn, s_vals[0], prm, xb, c, spl)
    for i in range(1, n_t):
        dt = t[i] - t[i - 1]
        s1 = s_vals[i]
        y = xn + dt * f_n
        for _ in range(30):
            fy = _rate_on_path(y, s1, prm, xb, c, spl)
            h = 1e-9 * max(abs(y), 1e-9)
            y, done = _newton_update(y, xn, dt, f_n, fy, _rate_on_path(y + h, s1, prm, xb, c, spl), h)
            if done:
                break
        xn = y
        f_n = _rate_on_path(xn, s1, prm, xb, c, spl)
        x[i] = xn
    return x


# ----------------------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class HydraulicResponse:
    """Time history of one station (SI, gauge pressures).

    t [s], pressure (chamber) [Pa], ram_force [N], displacement (ram) [m], flow (net into the
    chamber) [m³/s], supply_flow [m³/s], exhaust_flow (to tank) [m³/s], valve_opening [-],
    supply_pressure (downstream of the regulator) [Pa], events.
    """

    t: np.ndarray
    pressure: np.ndarray
    ram_force: np.ndarray
    displacement: np.ndarray
    flow: np.ndarray
    supply_flow: np.ndarray
    exhaust_flow: np.ndarray
    valve_opening: np.ndarray
    supply_pressure: np.ndarray
    events: tuple = field(default_factory=tuple)


@dataclass(frozen=True, eq=False)
class RamDrive:
    """What :meth:`RamHydraulics.drive` gives the loading chain: ram force [N] and ram
    displacement [m] at the sample times, and the events of the solve."""

    ram_force: np.ndarray
    displacement: np.ndarray
    events: tuple = ()


# ----------------------------------------------------------------------------- engine

def _integrate(t, command, load, p, orifice, x0, stroke_volume, rtol, atol, method) -> HydraulicResponse:
    flow_fn = orifice_flow if orifice == "turbulent" else linear_orifice_flow
    prm = ram_constants(p, x0, stroke_volume, orifice)

    def make_rhs(seg):
        def rhs(tt, y):
            if not np.all(np.isfinite(y)):
                raise VirtualLabError(f"hydraulics state became non-finite at t = {tt} s: {y}")
            x = float(y[0])
            return np.array([ram_velocity(x, seg(tt), load.force(x), max(load.tangent(x), 0.0), prm)])
        return rhs

    t0, t1 = float(t[0]), float(t[-1])
    b = command.breakpoints
    bounds = np.unique(np.array([t0, t1] + b[(b > t0) & (b < t1)].tolist()))
    y = np.array([float(x0)])
    atol_v = np.full(1, float(atol))
    X = np.empty(t.size)
    f_peak = 0.0
    for j in range(bounds.size - 1):
        a, b = float(bounds[j]), float(bounds[j + 1])
        last = j == bounds.size - 2
        mask = (t >= a) & ((t <= b) if last else (t < b))
        te = np.unique(np.concatenate([t[mask], [b]]))
        seg = command.segment(a, b)
        # With the valve shut to supply over the segment the ram only exhausts: once the force
        # has decayed below 1e-9 of its peak the state is at rest to far below any instrument's
        # resolution, and the rest of the segment is that state (saves the solver the long
        # laminar tail).
        events = None
        if seg(a) == 0.0 and seg(b) == 0.0 and seg(0.5 * (a + b)) == 0.0 and f_peak > 0.0:
            thresh = 1.0e-9 * f_peak

            def settled(tt, yy):
                return abs(load.force(yy[0])) - thresh

            settled.terminal = True
            settled.direction = -1
            events = settled
        from scipy.integrate import solve_ivp  # the "radau" solver only (issue 11: start-up)

        sol = solve_ivp(make_rhs(seg), (a, b), y, method=method, t_eval=te, rtol=rtol, atol=atol_v, events=events)
        if not sol.success:
            raise VirtualLabError(f"hydraulics ODE solver failed on [{a}, {b}] s: {sol.message}")
        # te is sorted and ends with b; the masked output times come first
        tm = t[mask]
        idx = np.searchsorted(te, tm)
        done = idx < sol.t.size
        Xm = np.empty(tm.size)
        Xm[done] = sol.y[0, idx[done]]
        if not np.all(done):  # stopped at rest: hold the settled state
            y_end = sol.y_events[0][-1] if sol.status == 1 and sol.y_events and len(sol.y_events[0]) else sol.y[:, -1]
            Xm[~done] = y_end[0]
            y = np.array(y_end, float)
        else:
            y = sol.y[:, -1].copy()
        X[mask] = Xm
        f_peak = max(f_peak, float(np.max(np.abs(load.force_array(Xm)))) if Xm.size else 0.0)

    s = command.at(t)
    ps = np.full(t.size, p.regulator_pressure)
    F = load.force_array(X)
    pressure = F / p.ram_area
    Qs = flow_fn(ps - pressure, path_area(p, s), p.discharge_coefficient, p.oil_density, p.transition_pressure)
    Qe = flow_fn(pressure, path_area(p, 1.0 - s), p.discharge_coefficient, p.oil_density, p.transition_pressure)
    events = []
    kt = load.tangent_array(X)
    if np.any(kt < 0):
        k = int(np.argmax(kt < 0))
        events.append(Event("load_path_softening", time=float(t[k]), step=k,
                            values={"station": 0, "displacement": float(X[k]), "tangent_stiffness": float(kt[k])},
                            detail="negative tangent stiffness of the load path clipped to zero"))
    return HydraulicResponse(t=t, pressure=pressure, ram_force=F, displacement=X, flow=Qs - Qe, supply_flow=Qs,
                             exhaust_flow=Qe, valve_opening=s, supply_pressure=ps, events=tuple(events))


def _ideal(t, command: _Command, load: _Load, p: HydraulicParams, x0: float) -> HydraulicResponse:
    s = command.at(t)
    pressure = s * p.regulator_pressure
    F = pressure * p.ram_area
    cache: dict[float, float] = {}
    x = np.empty(t.size)
    for j, f in enumerate(F):
        if f not in cache:
            cache[f] = load.invert(f, x0)
        x[j] = cache[f]
    flow = p.ram_area * np.gradient(x, t)
    return HydraulicResponse(t=t, pressure=pressure, ram_force=F, displacement=x, flow=flow,
                             supply_flow=np.maximum(flow, 0.0), exhaust_flow=np.maximum(-flow, 0.0),
                             valve_opening=s, supply_pressure=np.full(t.size, p.regulator_pressure))


def _check_solver(orifice, rtol, atol, method):
    check_choice("orifice", orifice, ORIFICE_MODELS)
    if not (1e-13 <= rtol <= 1e-2):
        raise InputError("rtol", rtol, "[1e-13, 1e-2]")
    if not (0 < atol <= 1e-3):
        raise InputError("atol", atol, "(0, 1e-3] m")
    check_choice("method", method, ("Radau", "BDF", "LSODA"))


class RamHydraulics:
    """One station: regulator, solenoid valve ports, restrictor, ram chamber with aerated oil, ram.

    fidelity : "full" (ODE model) or "ideal" (the ideal servo: ram force = s(t) p_set A instantly).
    orifice  : "turbulent" (square-root law with laminar band) or "linear" (laminar law everywhere,
               first-order rise with τ = `rise_time_constant`).
    solver, rtol : how :meth:`drive` integrates the full model: "trapezoid" (compiled, at the
               sample times) or "radau" (scipy's stiff solver at relative tolerance ``rtol``).
    """

    def __init__(self, params: HydraulicParams | None = None, fidelity: str = "full",
                 orifice: str = "turbulent", solver: str = "radau", rtol: float = 1e-6):
        self.params = params if params is not None else HydraulicParams()
        check_choice("fidelity", fidelity, VERSIONS)
        check_choice("orifice", orifice, ORIFICE_MODELS)
        check_choice("solver", solver, SOLVERS)
        if solver == "trapezoid" and orifice != "turbulent":
            raise InputError("solver", solver, "radau with the linear orifice (the trapezoid solves the turbulent one)")
        self.fidelity, self.orifice, self.solver, self.rtol = fidelity, orifice, solver, float(rtol)

    def with_solver(self, solver: str, rtol: float = 1e-6) -> "RamHydraulics":
        """The same station integrated by ``solver`` at ``rtol`` (the ideal servo has none: itself)."""
        if self.fidelity == "ideal":
            return self
        return RamHydraulics(self.params, self.fidelity, self.orifice, solver, rtol)

    def time_constant(self, stiffness: float, pressure: float = 0.0) -> float:
        """Linearised rise time constant τ = R_hyd C_total [s] for a linear load of stiffness [N/m]."""
        return rise_time_constant(self.params, stiffness, pressure)

    def simulate(self, t, command, load_stiffness, *, x0: float = 0.0, stroke_volume: bool = True,
                 rtol: float = 1e-6, atol: float = 1e-12, method: str = "Radau") -> HydraulicResponse:
        """Chamber pressure, ram force, ram displacement and valve flow at times ``t`` [s] (the
        scipy solver; :meth:`drive` is the rig's entry).

        command        : valve opening s [-] — a `timer.ValveSchedule`, an array on ``t``
                         (linear between samples), a constant, or a callable t -> s. Schedules
                         and arrays are integrated piecewise between their breakpoints; a
                         callable is one segment, so give jumps as a schedule.
        load_stiffness : linear stiffness k [N/m] of the load path, or a callable x [m] -> force [N]
                         (increasing; may be nonlinear, e.g. specimen + cell seating).
        x0             : ram displacement at t[0] [m] (the chamber is at F(x0)/A there).
        stroke_volume  : include the chamber volume change A (x − x0) (True) or hold V = V_0.
        rtol, atol     : solver tolerances (atol on the displacement [m]).
        method         : stiff solve_ivp method.
        """
        t = _check_time(t)
        cmd = _Command(command, t, "command")
        load = _Load(load_stiffness, "load_stiffness")
        if not math.isfinite(x0):
            raise InputError("x0", x0, "a finite displacement [m]")
        if self.fidelity == "ideal":
            return _ideal(t, cmd, load, self.params, x0)
        _check_solver(self.orifice, rtol, atol, method)
        return _integrate(t, cmd, load, self.params, self.orifice, float(x0), stroke_volume, rtol, atol, method)

    def drive(self, t, opening, load_path: LoadPath | None, regulator_pressure: float | None = None) -> RamDrive:
        """Ram force [N] and displacement [m] at the uniform sample times ``t`` [s] for the valve
        opening ``opening`` (a schedule or an array on t), the load path (a :class:`LoadPath`;
        unused by the ideal servo) and the regulator setting [Pa] (default: the parameters').
        The ideal servo's ram force follows the command, its motion is not modelled (0)."""
        t = _check_time(t)
        cmd = _Command(opening, t, "opening")
        if self.fidelity != "ideal" and self.solver == "trapezoid" and isinstance(load_path, LoadPath):
            return self._drive_trapezoid(t, cmd, load_path, regulator_pressure)
        p = self.params if regulator_pressure is None else replace(self.params, regulator_pressure=regulator_pressure)
        if self.fidelity == "ideal":
            F = cmd.at(t) * p.regulator_pressure * p.ram_area
            return RamDrive(np.asarray(F, float), np.zeros_like(t))
        if not isinstance(load_path, LoadPath):
            raise InputError("load_path", load_path, "a LoadPath (the load path of the full hydraulics)")
        if self.solver == "radau":
            res = _integrate(t, cmd, _Load(load_path, "load_path"), p, self.orifice, 0.0, True, self.rtol, 1e-12,
                             "Radau")
            return RamDrive(np.asarray(res.ram_force, float), np.asarray(res.displacement, float), res.events)
        return self._drive_trapezoid(t, cmd, load_path, regulator_pressure)

    def _drive_trapezoid(self, t, cmd, load_path: LoadPath, regulator_pressure) -> RamDrive:
        """:meth:`drive` by the compiled trapezoid: the station's parameter vector made once per
        parameter set, the regulator setting (checked against its range) put in its place."""
        memo = getattr(self, "_constants", None)
        if memo is None or memo[0] is not self.params:
            memo = self._constants = (self.params, ram_constants(self.params))
        prm = memo[1]
        if regulator_pressure is not None:
            check_range("regulator_pressure", regulator_pressure, *HydraulicParams.RANGES["regulator_pressure"],
                        HydraulicParams.UNITS["regulator_pressure"])
            prm = prm.copy()
            prm[_PRM.index("regulator_pressure")] = regulator_pressure
        spl = np.array([load_path.x_end, load_path.F_end, load_path.k_end, load_path.k_0], float)
        # t read-only (the rig's grid is; a caller's array is viewed so): one specialisation of the kernel
        coefficients = np.ascontiguousarray(load_path.coefficients, dtype=float)
        if cmd.schedule is not None:  # the valve schedule sampled in the same call (cmd.at(t) is _limit)
            x = _trapezoid_on_schedule(read_only(t), read_only(cmd.schedule.times), read_only(cmd.schedule.values),
                                       prm, load_path.knots, coefficients, spl)
        else:
            x = _trapezoid(read_only(t), np.ascontiguousarray(cmd.at(t), dtype=float), prm, load_path.knots,
                           coefficients, spl)
        return RamDrive(np.asarray(load_path(x), float), x)


class IdealRamHydraulics(RamHydraulics):
    """Null hydraulics (the ideal servo): the ram force follows the commanded force s(t) p_set A
    instantly."""

    def __init__(self, params: HydraulicParams | None = None, orifice: str = "turbulent"):
        super().__init__(params, fidelity="ideal", orifice=orifice)


#: the hydraulics' versions (virtual_lab.hardware.registry)
VERSIONS = {"full": RamHydraulics, "ideal": IdealRamHydraulics}


def simulate(t, command, load_stiffness, params: HydraulicParams | None = None, *,
             fidelity: str = "full", orifice: str = "turbulent", **kwargs) -> HydraulicResponse:
    """One station: `RamHydraulics(params, fidelity, orifice).simulate(t, command, load_stiffness, ...)`."""
    return RamHydraulics(params, fidelity=fidelity, orifice=orifice).simulate(t, command, load_stiffness, **kwargs)
