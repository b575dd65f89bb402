"""Wheatstone full bridge of four strain-gauge arms: exact and ideal (linear) output.

Model
-----
Arm numbering and wiring (the convention of Hoffmann 1989 and of most gauge literature, for
which the linearised output has the familiar ``+ - + -`` sign pattern)::

            +V_b
           /    \\
         R2      R3
         /        \\
       (B)        (D)        e_out = V_B - V_D
         \\        /
         R1      R4
           \\    /
             0 V

R1 and R2 form one half-bridge, R4 and R3 the other; R1 and R3 are opposite arms, R1 and R2
adjacent. With ``V_B = V_b R1/(R1+R2)`` and ``V_D = V_b R4/(R3+R4)`` the exact open-circuit output is

    e_out / V_b = R1/(R1+R2) - R4/(R3+R4) = (R1 R3 - R2 R4) / ((R1+R2)(R3+R4))          (1)

Each arm is a gauge ``R_i = R0_i (1 + GF (eps_i + eps_app_i))`` with unstrained resistance ``R0_i``,
gauge factor GF, mechanical strain ``eps_i`` and apparent (thermal) strain ``eps_app_i``. Writing
``R_i = R_ref (1 + y_i)`` with ``R_ref`` the mean unstrained arm resistance, Eq. (1) becomes

    e_out / V_b = N / D,   N = y1 - y2 + y3 - y4 + y1 y3 - y2 y4,
                           D = (2 + y1 + y2)(2 + y3 + y4)                                   (2)

which is what the code evaluates (no cancellation of two numbers near 1/2 for small signals).
Linearised, Eq. (2) gives the ideal bridge ``e_out/V = GF (eps1 - eps2 + eps3 - eps4)/4``.        (3)

Lead resistance. The transducers are full bridges on a four-conductor cable (two excitation,
two signal conductors). The excitation reaches the bridge over a **2-wire excitation circuit**
(one conductor out, one back, no remote-sense lines; a 1966 bridge-balance unit is assumed to
have none). Each excitation conductor has resistance R_L in series with the bridge input
resistance ``R_b = (R1+R2) || (R3+R4)``, so the bridge sees

    V_b = V_ex R_b / (R_b + 2 R_L)                                                          (4)

and, with ``S = 4 + y1 + y2 + y3 + y4`` and ``rho = R_L / R_ref``, Eqs. (2) and (4) combine to

    e_out / V_ex = N / (D + 2 rho S).                                                       (5)

(The 3-wire lead compensation used for quarter bridges does not apply to a full bridge; the
signal conductors carry only the detector current and add ``2 R_L`` to the source resistance.)

Temperature. A uniform gauge temperature change dT gives each gauge an apparent strain
``eps_app = c dT`` with ``c`` the apparent strain coefficient of the gauge on its substrate:
small for self-temperature-compensated gauges, larger for uncompensated ones. In a full bridge
equal apparent strains cancel to first order (Eq. 3); per-arm temperatures make them show.

Exact full bridge with Poisson arms. Axial gauges (strain eps) in arms 1 and 3 and transverse
(Poisson) gauges (strain -nu eps) in arms 2 and 4 give, from Eq. (2) with y1 = y3 = GF eps and
y2 = y4 = -nu GF eps,

    e_out / V = [GF eps (1 + nu)/2] / [1 + GF eps (1 - nu)/2]                              (6)

i.e. the output falls below the linear value in tension and exceeds it in compression, by the
relative amount ``-GF eps (1-nu)/2`` to first order.

References
----------
- Report 99-1 (Armstrong & Dunlap 1966), Chapter IV, "Testing Equipment - Measuring system":
  load and deflection transducers are full bridges of four temperature-compensated gauges (Fig. 4.8).
- K. Hoffmann, *An Introduction to Measurements using Strain Gages*, HBM, 1989, ch. 7 (bridge
  circuit, Eq. 1-3, non-linearity of the full bridge with Poisson arms, lead resistance).
- J. W. Dally & W. F. Riley, *Experimental Stress Analysis*, McGraw-Hill, ch. on the Wheatstone
  bridge (Eq. 1, lead-wire effects, temperature compensation).
- C. C. Perry & H. R. Lissner, *The Strain Gage Primer*, 2nd ed., McGraw-Hill, 1962.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from .._numba import nb
import numpy as np

from virtual_lab.errors import InputError
from .validation import check_bool, check_choice, check_finite, check_ranges, finite_result, parameters_of
from .validation import read_only, scalar_or_array

__all__ = [
    "BridgeParams",
    "Bridge",
    "IdealBridge",
    "make_bridge",
    "bridge_ratio",
    "linear_bridge_ratio",
    "poisson_full_bridge_ratio",
    "lead_attenuation",
]

ARM_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])
"""Signs of the four arms in the linearised output, Eq. (3)."""

MAX_GAUGE_STRAIN = 0.1
"""Largest |strain| [-] a gauge arm accepts: foil gauges fail at a few percent; the limit also
keeps every arm resistance > 0 for GF <= 5 (GF x 0.1 < 1)."""


# --------------------------------------------------------------------------- functions
def bridge_ratio(r1, r2, r3, r4):
    """Exact open-circuit output of a Wheatstone bridge, Eq. (1) [V/V].

    Parameters
    ----------
    r1, r2, r3, r4 : arm resistances [ohm], > 0, broadcastable arrays.

    Returns
    -------
    e_out / V_b = (R1 R3 - R2 R4) / ((R1+R2)(R3+R4)) [V/V]
    """
    r = [check_finite(f"r{i + 1}", v, positive=True) for i, v in enumerate((r1, r2, r3, r4))]
    r1, r2, r3, r4 = np.broadcast_arrays(*r)
    out = (r1 * r3 - r2 * r4) / ((r1 + r2) * (r3 + r4))
    return scalar_or_array(out)


def linear_bridge_ratio(strains, gauge_factor):
    """Linearised bridge output, Eq. (3): GF (eps1 - eps2 + eps3 - eps4) / 4 [V/V].

    strains : array (..., 4) of arm strains [-].
    """
    eps = _strain_array(strains)
    gf = check_finite("gauge_factor", gauge_factor, positive=True)
    return scalar_or_array(gf * (eps @ ARM_SIGNS) / 4.0)


def poisson_full_bridge_ratio(axial_strain, gauge_factor, poisson_ratio):
    """Exact output of a full bridge with axial gauges in arms 1, 3 and Poisson gauges in 2, 4.

    Eq. (6): e/V = [GF eps (1+nu)/2] / [1 + GF eps (1-nu)/2]   [V/V]

    axial_strain : signed axial strain eps (tension > 0) [-]; gauge_factor [-]; poisson_ratio [-].
    """
    eps = check_finite("axial_strain", axial_strain)
    gf = float(check_finite("gauge_factor", gauge_factor, positive=True))
    nu = float(check_finite("poisson_ratio", poisson_ratio))
    den = 1.0 + gf * eps * (1.0 - nu) / 2.0
    if not np.all(den > 0.0) or not np.all(gf * eps > -1.0) or not np.all(gf * nu * eps < 1.0):
        raise InputError("axial_strain", axial_strain, "strains for which every arm resistance stays > 0")
    return scalar_or_array(gf * eps * (1.0 + nu) / 2.0 / den)


def lead_attenuation(bridge_resistance, lead_resistance):
    """Fraction of the excitation reaching the bridge over two leads, Eq. (4) [-].

    bridge_resistance : bridge input resistance R_b [ohm] (> 0);
    lead_resistance   : resistance of each excitation conductor R_L [ohm] (>= 0).
    """
    rb = check_finite("bridge_resistance", bridge_resistance, positive=True)
    rl = check_finite("lead_resistance", lead_resistance)
    if np.any(rl < 0.0):
        raise InputError("lead_resistance", lead_resistance, ">= 0 ohm")
    return scalar_or_array(rb / (rb + 2.0 * rl))


def _strain_array(strains, name: str = "strains") -> np.ndarray:
    eps = check_finite(name, strains)
    if eps.ndim == 0 or eps.shape[-1] != 4:
        raise InputError(name, getattr(strains, "shape", strains), "an array whose last axis has length 4 (arms R1..R4)")
    return eps


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class BridgeParams:
    """Parameters of a four-gauge Wheatstone bridge.

    Fields
    ------
    arm_resistance : unstrained resistances of arms R1..R4 [ohm]. Default 350 ohm each, assumed
        (the report gives no gauge resistance; 350 ohm foil gauges were on the market in 1966 and
        allow a higher excitation than 120 ohm ones). Unequal values model an initial unbalance.
    gauge_factor : gauge factor GF [-]. Default 2.0, assumed (constantan foil gauges, GF ~ 2.0-2.1).
    lead_resistance : resistance of each excitation conductor [ohm]; 2-wire excitation, Eq. (4).
        Default 0, assumed (short cables; set it to study the attenuation).
    temperature_compensated : gauges self-temperature-compensated for their substrate [bool].
        Default True, from the report (Ch. IV, Measuring system: "four temperature compensated
        strain gages").
    compensated_apparent_strain : apparent strain per kelvin of compensated gauges [1/K].
        Default 1.8e-6 /K (= 1 microstrain/degF), assumed: the usual tolerance of
        self-temperature-compensated foil gauges near room temperature.
    uncompensated_apparent_strain : apparent strain per kelvin of uncompensated gauges [1/K].
        Default 1.0e-5 /K, assumed: the order of the expansion mismatch between aluminium
        (23e-6 /K) and constantan (15e-6 /K) plus the untreated alloy's resistance coefficient / GF.
    """

    arm_resistance: tuple = (350.0, 350.0, 350.0, 350.0)
    gauge_factor: float = 2.0
    lead_resistance: float = 0.0
    temperature_compensated: bool = True
    compensated_apparent_strain: float = 1.8e-6
    uncompensated_apparent_strain: float = 1.0e-5

    UNITS = {
        "arm_resistance": "ohm",
        "gauge_factor": "",
        "lead_resistance": "ohm",
        "temperature_compensated": "",
        "compensated_apparent_strain": "1/K",
        "uncompensated_apparent_strain": "1/K",
    }
    RANGES = {
        "arm_resistance": (1.0, 1.0e6),
        "gauge_factor": (0.5, 5.0),
        "lead_resistance": (0.0, 1.0e3),
        "compensated_apparent_strain": (-1.0e-4, 1.0e-4),
        "uncompensated_apparent_strain": (-1.0e-4, 1.0e-4),
    }

    def __post_init__(self):
        arms = self.arm_resistance
        if isinstance(arms, (list, np.ndarray)):
            arms = tuple(np.asarray(arms).tolist())
            object.__setattr__(self, "arm_resistance", arms)
        if not isinstance(arms, tuple) or len(arms) != 4:
            raise InputError("arm_resistance", arms, "a sequence of 4 resistances [ohm]")
        check_bool("temperature_compensated", self.temperature_compensated)
        check_ranges(self)

    @property
    def apparent_strain_per_kelvin(self) -> float:
        """Apparent strain coefficient in use [1/K]."""
        if self.temperature_compensated:
            return self.compensated_apparent_strain
        return self.uncompensated_apparent_strain

    @classmethod
    def equal_arms(cls, resistance: float, gauge_factor: float, **kwargs) -> BridgeParams:
        """Bridge of four equal gauges of ``resistance`` [ohm]; other fields by keyword."""
        names = {f.name for f in fields(cls)} - {"arm_resistance", "gauge_factor"}
        for key in kwargs:
            if key not in names:
                raise InputError(key, kwargs[key], f"a field of BridgeParams: {sorted(names)}")
        return cls(arm_resistance=(resistance,) * 4, gauge_factor=gauge_factor, **kwargs)


# --------------------------------------------------------------------------- components
class Bridge:
    """Exact full bridge (Eqs. 2, 4, 5) with lead resistance and gauge temperature drift.

    Strains are arrays whose last axis holds the four arm strains eps1..eps4 [-]; temperature
    changes [K] broadcast against them (a scalar for a uniform change, shape (..., 4) per arm).
    """

    fidelity = "full"

    def __init__(self, params: BridgeParams | None = None):
        self.params = parameters_of(BridgeParams, params)
        self._r0 = np.asarray(self.params.arm_resistance, dtype=float)
        self._rref = float(np.mean(self._r0))

    @property
    def nominal_resistances(self) -> np.ndarray:
        """Unstrained arm resistances R0_1..R0_4 [ohm]."""
        return self._r0.copy()

    # -- arms
    def apparent_strain(self, temperature_change):
        """Apparent strain of each gauge for a temperature change [K] -> [-]."""
        dT = check_finite("temperature_change", temperature_change)
        return scalar_or_array(self.params.apparent_strain_per_kelvin * dT)

    def _y(self, strains, temperature_change) -> np.ndarray:
        """Fractional arm resistance relative to R_ref: R_i = R_ref (1 + y_i)."""
        eps = _strain_array(strains)
        eps_app = np.asarray(self.apparent_strain(temperature_change), dtype=float)
        try:
            total = eps + eps_app
        except ValueError:
            raise InputError("temperature_change", np.shape(temperature_change),
                             f"a scalar or an array broadcastable to strains {eps.shape}") from None
        if np.any(np.abs(total) > MAX_GAUGE_STRAIN):
            raise InputError("strains", strains,
                             f"|strain + apparent strain| <= {MAX_GAUGE_STRAIN} (beyond any foil gauge's range)")
        gx = self.params.gauge_factor * total
        scale = self._r0 / self._rref
        return (scale - 1.0) + scale * gx

    def arm_resistances(self, strains, temperature_change=0.0):
        """Arm resistances R_i = R0_i (1 + GF (eps_i + eps_app_i)) [ohm], shape (..., 4)."""
        return self._rref * (1.0 + self._y(strains, temperature_change))

    # -- output
    def _ratio_y(self, y: np.ndarray) -> np.ndarray:
        y1, y2, y3, y4 = np.moveaxis(y, -1, 0)
        n = y1 - y2 + y3 - y4 + y1 * y3 - y2 * y4
        d = (2.0 + y1 + y2) * (2.0 + y3 + y4)
        s = 4.0 + y1 + y2 + y3 + y4
        rho = self.params.lead_resistance / self._rref
        return n / (d + 2.0 * rho * s)

    def ratio(self, strains, temperature_change=0.0):
        """Exact output per volt of excitation at the unit, e_out / V_ex, Eq. (5) [V/V]."""
        if type(self)._y is Bridge._y and type(self)._ratio_y is Bridge._ratio_y:
            fast = self._ratio_compiled(strains, temperature_change)
            if fast is not None:
                return fast
        return scalar_or_array(self._ratio_y(self._y(strains, temperature_change)))

    def _ratio_compiled(self, strains, temperature_change):
        """:meth:`ratio` of a 2-D array of arm strains at one temperature change in one compiled
        pass (:func:`_bridge_ratio`: the operations of ``_y`` and ``_ratio_y`` in their order, the
        same doubles); None for other shapes (the array path then answers)."""
        eps = _strain_array(strains)
        if eps.ndim != 2 or np.ndim(temperature_change) != 0:
            return None
        eps_app = float(np.asarray(self.apparent_strain(temperature_change), dtype=float))
        out, biggest = _bridge_ratio(np.ascontiguousarray(eps), eps_app, float(self.params.gauge_factor),
                                     self._r0 / self._rref, self.params.lead_resistance / self._rref)
        if biggest > MAX_GAUGE_STRAIN:
            raise InputError("strains", strains,
                             f"|strain + apparent strain| <= {MAX_GAUGE_STRAIN} (beyond any foil gauge's range)")
        return out

    def ratio_from_resistances(self, resistances):
        """Eq. (5) for given arm resistances (..., 4) [ohm] -> e_out / V_ex [V/V]."""
        r = check_finite("resistances", resistances, positive=True)
        if r.ndim == 0 or r.shape[-1] != 4:
            raise InputError("resistances", r.shape, "an array whose last axis has length 4")
        return scalar_or_array(self._ratio_y(r / self._rref - 1.0))

    def ratio_derivative(self, strains, strain_direction, temperature_change=0.0):
        """Exact directional derivative d(e_out/V_ex)/ds where the arm strains are eps(s) and
        ``strain_direction`` = d eps/ds (..., 4) [per unit of s]. Differentiates Eq. (5)."""
        y = self._y(strains, temperature_change)
        de = _strain_array(strain_direction, "strain_direction")
        dy = (self._r0 / self._rref) * self.params.gauge_factor * de
        y, dy = np.broadcast_arrays(y, dy)
        y1, y2, y3, y4 = np.moveaxis(y, -1, 0)
        d1, d2, d3, d4 = np.moveaxis(dy, -1, 0)
        rho = self.params.lead_resistance / self._rref
        n = y1 - y2 + y3 - y4 + y1 * y3 - y2 * y4
        dn = d1 - d2 + d3 - d4 + y3 * d1 + y1 * d3 - y4 * d2 - y2 * d4
        a, b = 2.0 + y1 + y2, 2.0 + y3 + y4
        den = a * b + 2.0 * rho * (a + b)
        dden = (d1 + d2) * b + a * (d3 + d4) + 2.0 * rho * (d1 + d2 + d3 + d4)
        return scalar_or_array((dn * den - n * dden) / den**2)

    def output(self, strains, excitation, temperature_change=0.0):
        """Open-circuit output voltage e_out [V] for excitation V_ex [V] (> 0, broadcastable)."""
        v = check_finite("excitation", excitation, positive=True)
        out = np.asarray(self.ratio(strains, temperature_change)) * v
        return scalar_or_array(finite_result("excitation", excitation, out))

    # -- resistances seen from outside
    def input_resistance(self, strains=(0.0, 0.0, 0.0, 0.0), temperature_change=0.0):
        """Bridge input resistance R_b = (R1+R2)||(R3+R4) [ohm], leads excluded."""
        r = self.arm_resistances(strains, temperature_change)
        r1, r2, r3, r4 = np.moveaxis(r, -1, 0)
        return scalar_or_array((r1 + r2) * (r3 + r4) / (r1 + r2 + r3 + r4))

    def output_resistance(self, strains=(0.0, 0.0, 0.0, 0.0), temperature_change=0.0):
        """Thevenin source resistance at the signal end of the cable [ohm]:
        R1||R2 + R3||R4 + 2 R_L (excitation source taken as ideal, its leads neglected)."""
        r = self.arm_resistances(strains, temperature_change)
        r1, r2, r3, r4 = np.moveaxis(r, -1, 0)
        rout = r1 * r2 / (r1 + r2) + r3 * r4 / (r3 + r4) + 2.0 * self.params.lead_resistance
        return scalar_or_array(rout)

    def excitation_attenuation(self, strains=(0.0, 0.0, 0.0, 0.0), temperature_change=0.0):
        """V_b / V_ex = R_b / (R_b + 2 R_L), Eq. (4) [-]."""
        return lead_attenuation(self.input_resistance(strains, temperature_change), self.params.lead_resistance)


class IdealBridge(Bridge):
    """Ideal (null) bridge: linear output GF (eps1 - eps2 + eps3 - eps4)/4, Eq. (3).

    No non-linearity, no lead attenuation, no temperature drift, no initial unbalance (arm
    resistances are used only through their fractional change). Same interface as ``Bridge``.
    """

    fidelity = "ideal"

    def apparent_strain(self, temperature_change):
        dT = check_finite("temperature_change", temperature_change)
        return scalar_or_array(np.zeros_like(dT))

    def ratio(self, strains, temperature_change=0.0):
        eps = _strain_array(strains)
        check_finite("temperature_change", temperature_change)
        return scalar_or_array(self.params.gauge_factor * (eps @ ARM_SIGNS) / 4.0)

    def ratio_from_resistances(self, resistances):
        r = check_finite("resistances", resistances, positive=True)
        if r.ndim == 0 or r.shape[-1] != 4:
            raise InputError("resistances", r.shape, "an array whose last axis has length 4")
        return scalar_or_array(((r / self._r0 - 1.0) @ ARM_SIGNS) / 4.0)

    def ratio_derivative(self, strains, strain_direction, temperature_change=0.0):
        _strain_array(strains)
        de = _strain_array(strain_direction, "strain_direction")
        out = self.params.gauge_factor * (de @ ARM_SIGNS) / 4.0
        shape = np.broadcast_shapes(np.shape(strains)[:-1], de.shape[:-1])
        return scalar_or_array(np.broadcast_to(out, shape).copy())

    def excitation_attenuation(self, strains=(0.0, 0.0, 0.0, 0.0), temperature_change=0.0):
        shape = _strain_array(strains).shape[:-1]
        return scalar_or_array(np.ones(shape))


@nb.njit(cache=True)
def _bridge_ratio(eps, eps_app, gauge_factor, scale, rho):
    """Eq. (5) for the arm strains eps (n, 4) at one apparent strain: Bridge._y then
    Bridge._ratio_y, element by element in their order of operations; and max |total strain|
    (NaN if any is NaN)."""
    n = eps.shape[0]
    out = np.empty(n)
    biggest = 0.0
    y = np.empty(4)
    for i in range(n):
        for k in range(4):
            total = eps[i, k] + eps_app
            a = abs(total)
            if not a <= biggest:
                biggest = a
            y[k] = (scale[k] - 1.0) + scale[k] * (gauge_factor * total)
        out[i] = _ratio_of_arms(y[0], y[1], y[2], y[3], rho)
    return out, biggest


@nb.njit(cache=True)
def _ratio_of_arms(y1, y2, y3, y4, rho):
    """Bridge._ratio_y for one sample, its operations in order."""
    num = y1 - y2 + y3 - y4 + y1 * y3 - y2 * y4
    d = (2.0 + y1 + y2) * (2.0 + y3 + y4)
    s = 4.0 + y1 + y2 + y3 + y4
    return num / (d + 2.0 * rho * s)


@nb.njit(cache=True)
def _linear_bridge_ratio(x, mult, div, eps_app, gauge_factor, scale, rho):
    """Eq. (5) for arm strains (x_i mult_k) / div made on the fly (a transducer's arm_strains,
    in its operations) then :func:`_bridge_ratio`'s; with max |arm strain| and max |total|."""
    n = x.size
    out = np.empty(n)
    big_eps = 0.0
    big_total = 0.0
    y = np.empty(4)
    for i in range(n):
        for k in range(4):
            e = x[i] * mult[k] / div
            a = abs(e)
            if not a <= big_eps:
                big_eps = a
            total = e + eps_app
            a = abs(total)
            if not a <= big_total:
                big_total = a
            y[k] = (scale[k] - 1.0) + scale[k] * (gauge_factor * total)
        out[i] = _ratio_of_arms(y[0], y[1], y[2], y[3], rho)
    return out, big_eps, big_total


VERSIONS = {"full": Bridge, "ideal": IdealBridge}
"""The bridge's versions: ``"full"`` (every modelled effect) or ``"ideal"``."""


class GaugedParams:
    """Mixin for transducer parameters with four equal gauges on a full bridge: fields
    ``gauge_resistance`` [ohm], ``gauge_factor``, ``lead_resistance`` [ohm],
    ``temperature_compensated``."""

    def bridge_params(self) -> BridgeParams:
        """The four equal gauges as a ``BridgeParams``."""
        return BridgeParams.equal_arms(
            self.gauge_resistance,
            self.gauge_factor,
            lead_resistance=self.lead_resistance,
            temperature_compensated=self.temperature_compensated,
        )


class BridgeTransducer:
    """Base of the strain-gauge transducers: a measurand x -> arm strains -> exact bridge.

    Subclasses set ``PARAMS`` (their parameter class, with ``excitation`` [V] and
    ``bridge_params()``), ``MEASURAND`` (the name blamed in errors), and define
    ``arm_strains(x)`` (shape (..., 4), linear in x) and ``_unit_arm_strains()`` (d arm
    strains / dx, shape (4,)).
    """

    fidelity = "full"
    _bridge_class = Bridge
    PARAMS: type = object
    MEASURAND = "x"

    def __init__(self, params=None):
        self.params = parameters_of(self.PARAMS, params)
        self.bridge = self._bridge_class(self.params.bridge_params())

    def ratio(self, x, temperature_change=0.0):
        """Output per volt of excitation e_out / V_ex [V/V] for the measurand x."""
        bridge = self.bridge
        if type(bridge) is Bridge and np.ndim(temperature_change) == 0:
            form = self._linear_arm_strains(x)
            if form is not None and form[0].ndim == 1:
                values, mult, div = form
                eps_app = float(np.asarray(bridge.apparent_strain(temperature_change), dtype=float))
                out, big_eps, big_total = _linear_bridge_ratio(  # the measurand read-only: one specialisation
                    read_only(values), mult, float(div), eps_app, float(bridge.params.gauge_factor),
                    bridge._r0 / bridge._rref, bridge.params.lead_resistance / bridge._rref)
                if big_eps <= MAX_GAUGE_STRAIN and big_total <= MAX_GAUGE_STRAIN:
                    return out
                # beyond a gauge's range: the array path raises its error (or answers, at NaN)
        return bridge.ratio(self.arm_strains(x), temperature_change)

    def _linear_arm_strains(self, x):
        """The arm strains as (values, mult (4,), div) with arm_strains(x)[..., k] exactly
        values × mult[k] / div (so one compiled pass makes them), or None."""
        return None

    def _per_params(self, name: str, compute):
        """``compute()`` once per parameter set (a frozen dataclass): the transducer's constants
        (section, strain per unit of the measurand) that a recorded cycle asks for at every call."""
        memo = self.__dict__.setdefault("_params_memo", {})
        hit = memo.get(name)
        if hit is None or hit[0] is not self.params:
            hit = memo[name] = (self.params, compute())
        return hit[1]

    def _excitation(self, excitation):
        v = self.params.excitation if excitation is None else excitation
        return check_finite("excitation", v, positive=True)

    def output(self, x, excitation=None, temperature_change=0.0):
        """Output voltage [V]; excitation [V] defaults to ``params.excitation``; broadcasts."""
        return scalar_or_array(np.asarray(self.ratio(x, temperature_change)) * self._excitation(excitation))

    def ratio_sensitivity(self, x=0.0):
        """d(e_out/V_ex)/dx at x (exact bridge derivative) [1 per unit of x]."""
        d = check_finite(self.MEASURAND, x)
        direction = np.broadcast_to(self._unit_arm_strains(), d.shape + (4,))
        return self.bridge.ratio_derivative(self.arm_strains(d), direction)

    def sensitivity(self, x=0.0, excitation=None):
        """dV/dx [V per unit of x] at x (default: the small-signal value at zero)."""
        return scalar_or_array(np.asarray(self.ratio_sensitivity(x)) * self._excitation(excitation))


def make_bridge(params: BridgeParams | None = None, fidelity: str = "full") -> Bridge:
    """Bridge of the named fidelity: ``"full"`` (Eq. 5) or ``"ideal"`` (Eq. 3)."""
    check_choice("fidelity", fidelity, VERSIONS)
    return VERSIONS[fidelity](params)
