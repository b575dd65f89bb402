"""Honeywell Model 82-6 bridge balance unit: excitation, balance, attenuation, shunt calibration.

Model
-----
The report (99-1, Ch. IV, Measuring system; Fig. 4.9) says only that two Model 82-6 Honeywell
Bridge Balance units "were used to regulate voltage and balance the transducers" ahead of the
Visicorder. The unit is modelled by its four functions; every number below is assumed.

Excitation. The regulated supply gives

    V(t) = V_nom (1 + e_reg) (1 + x(t))                                           (1)

with a static regulation error e_reg and an optional slow drift x(t), a stationary
Ornstein-Uhlenbeck process of rms sigma and correlation time tau, sampled exactly on any time grid
(Gillespie 1996):

    x_0 ~ N(0, sigma^2),  x_k = x_{k-1} phi_k + sigma sqrt(1 - phi_k^2) n_k,
    phi_k = exp(-(t_k - t_{k-1}) / tau),  n_k ~ N(0, 1) from a seeded Generator.   (2)

Drawn at the requested times, the draws follow the sample count: another sampling rate of the
same record is another realisation. With ``grid_step = h`` the process is drawn exactly, by (2),
on the fixed grid s_j = j h (j from floor(t_0/h) to ceil(t_end/h)) and interpolated linearly to
the requested times: one generator gives one drift x(t) whatever the sampling of the record
(the draws depend only on the grid; a longer record extends it without changing the start). The
interpolation replaces the Brownian-bridge wiggle between grid points (rms below
sigma sqrt(h / (2 tau)); 8e-7 for sigma = 5e-4, tau = 1800 s, h = 0.01 s) by a straight line.
:data:`DRIFT_GRID_STEP` is the rig's grid step.

Balance. The balance network injects a fraction of the excitation against the bridge output, so
it subtracts a setting b in ratio units: the signal is ``V(t) (r(t) - b)`` with r the transducer
ratio e_out/V. The operator nulls the initial ratio r_0 to the nearest step of the control,

    b = clip(q round(r_0 / q), -b_max, b_max),  |r_0 - b| <= q/2 inside the range;  (3)

beyond +-b_max the unit cannot balance and an Event ``"balance_out_of_range"`` is reported.

Attenuation. A step switch divides the signal sent to the galvanometer by A (one of
``ATTENUATION_STEPS``): ``e_signal = V(t) (r(t) - b) / A``.                        (4)

Shunt calibration. Switching R_cal across arm k (resistance R_k) changes that arm to
``R_k R_cal / (R_k + R_cal)``, a fractional change

    delta = -R_k / (R_k + R_cal),                                                 (5)

the change a gauge strain ``eps_eq = delta / GF = -R_k / (GF (R_k + R_cal))`` would make. The
calibration output is the exact bridge ratio (bridge Eq. 5) of the shunted arms minus that of the
unshunted ones; for four equal arms and no leads, shunting arm 1 gives ``delta / (4 + 2 delta)``
(arms 2 or 4 the negative of that). The "equivalent force" (or deflection) is that ratio divided
by the transducer's small-signal ratio sensitivity at zero: ``X_eq = dr_cal / (dr/dX)``. The
shunt is taken at the bridge terminals (its leads neglected) and the bridge is at zero strain;
on a loaded bridge the step differs by a relative O(GF eps), which is neglected.

Ideal (null) unit: V(t) = V_nom exactly (no regulation error, no drift), exact balance
(zero residual offset, no range limit); attenuation and shunt calibration as above.

Defaults (all assumed, no data on the 82-6 have been found): 5 V excitation (18 mW in a 350 ohm
gauge), 0.2 % regulation error (a transistor-regulated supply of the period), no drift,
balance range +-5 mV/V with 1e-5 V/V steps (a ten-turn potentiometer of 1000 divisions across the
range), R_cal = 100 kohm across arm 2 (0.87 mV/V, ~80 % of the assumed load cell's 2000 lbf output,
and of the sign of a compressive load), attenuation 1.

References
----------
- Report 99-1, Chapter IV, "Testing Equipment - Measuring system", Fig. 4.9.
- K. Hoffmann, *An Introduction to Measurements using Strain Gages*, HBM, 1989 (shunt calibration).
- D. T. Gillespie, "Exact numerical simulation of the Ornstein-Uhlenbeck process and its
  integral", Phys. Rev. E 54, 2084 (1996).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.events import Event
from virtual_lab.hardware.bridge import Bridge
from virtual_lab.hardware.recurrence import lfilter  # scipy.signal.lfilter's doubles, without importing scipy.signal
from .validation import as_generator, check_choice, check_finite, check_ranges, finite_result, parameters_of
from .validation import scalar_or_array

__all__ = [
    "ATTENUATION_STEPS",
    "DRIFT_GRID_STEP",
    "BridgeBalanceParams",
    "BridgeBalanceUnit",
    "IdealBridgeBalanceUnit",
    "make_bridge_balance",
    "shunt_fraction",
    "shunt_equivalent_strain",
    "as_generator",
]

ATTENUATION_STEPS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)
"""Signal divisors of the attenuator switch [-] (assumed 1-2-5 sequence)."""

DRIFT_GRID_STEP = 0.01
"""Grid step h [s] of the excitation drift in the rig (``excitation(..., grid_step=h)``): 201 draws
per 2-s cycle whatever the internal rate; the drift moves by ~sigma sqrt(2 h / tau) = 1.7e-6 of
the excitation per step at the rig file's sigma = 5e-4, tau = 1800 s."""


def shunt_fraction(arm_resistance, calibration_resistance):
    """Fractional change of an arm shunted by R_cal, Eq. (5): -R / (R + R_cal) [-]."""
    r = check_finite("arm_resistance", arm_resistance, positive=True)
    rc = check_finite("calibration_resistance", calibration_resistance, positive=True)
    return scalar_or_array(-r / (r + rc))


def shunt_equivalent_strain(arm_resistance, calibration_resistance, gauge_factor):
    """Strain of the shunted arm's gauge equivalent to the shunt: -R / (GF (R + R_cal)) [-]."""
    gf = check_finite("gauge_factor", gauge_factor, positive=True)
    return scalar_or_array(np.asarray(shunt_fraction(arm_resistance, calibration_resistance)) / gf)


@dataclass(frozen=True)
class BridgeBalanceParams:
    """Parameters of the bridge balance unit (all defaults assumed, see the module docstring).

    Fields
    ------
    nominal_excitation : nominal regulated bridge excitation V_nom [V].
    regulation_error : static relative error of the regulated excitation e_reg [-].
    drift_rms : stationary relative rms sigma of the slow excitation drift [-] (0 = no drift).
    drift_time_constant : correlation time tau of the drift [s].
    balance_range : largest ratio the balance control can null, b_max [V/V].
    balance_resolution : step q of the balance control [V/V].
    calibration_resistance : shunt calibration resistor R_cal [ohm].
    calibration_arm : bridge arm (1..4) that R_cal is switched across [-].
    attenuation : signal divisor A, one of ``ATTENUATION_STEPS`` [-].
    """

    nominal_excitation: float = 5.0
    regulation_error: float = 0.002
    drift_rms: float = 0.0
    drift_time_constant: float = 1800.0
    balance_range: float = 5.0e-3
    balance_resolution: float = 1.0e-5
    calibration_resistance: float = 100.0e3
    calibration_arm: int = 2
    attenuation: float = 1.0

    UNITS = {
        "nominal_excitation": "V",
        "regulation_error": "",
        "drift_rms": "",
        "drift_time_constant": "s",
        "balance_range": "",
        "balance_resolution": "",
        "calibration_resistance": "ohm",
        "calibration_arm": "",
        "attenuation": "",
    }
    RANGES = {
        "nominal_excitation": (1.0e-3, 50.0),
        "regulation_error": (-0.1, 0.1),
        "drift_rms": (0.0, 0.05),
        "drift_time_constant": (1.0, 1.0e8),
        "balance_range": (1.0e-6, 0.1),
        "balance_resolution": (1.0e-9, 1.0e-2),
        "calibration_resistance": (100.0, 1.0e9),
        "calibration_arm": (1, 4),
        "attenuation": (1.0, 1000.0),
    }

    def __post_init__(self):
        check_ranges(self)
        if int(self.calibration_arm) != self.calibration_arm:
            raise InputError("calibration_arm", self.calibration_arm, "an integer 1..4")
        check_choice("attenuation", self.attenuation, ATTENUATION_STEPS)
        if self.balance_resolution > self.balance_range:
            raise InputError("balance_resolution", self.balance_resolution,
                             f"<= balance_range = {self.balance_range}")

    @property
    def regulated_excitation(self) -> float:
        """V_nom (1 + e_reg) [V], the excitation without drift."""
        return self.nominal_excitation * (1.0 + self.regulation_error)


def _times(times) -> np.ndarray:
    t = check_finite("times", times)
    if t.ndim != 1:
        raise InputError("times", np.shape(times), "a 1-D array of times [s]")
    if t.size > 1 and np.any(np.diff(t) < 0.0):
        raise InputError("times", "decreasing values", "non-decreasing times [s]")
    return t


class BridgeBalanceUnit:
    """Bridge balance unit with regulation error, optional drift and finite balance resolution."""

    fidelity = "full"

    def __init__(self, params: BridgeBalanceParams | None = None):
        self.params = parameters_of(BridgeBalanceParams, params)

    # -- excitation
    def excitation(self, times, rng=None, grid_step=None) -> np.ndarray:
        """Excitation V(t) [V] at ``times`` [s] (1-D, non-decreasing), Eqs. (1)-(2).

        ``rng`` (Generator or seed) is required when ``drift_rms > 0`` and unused otherwise.
        ``grid_step`` [s]: None draws the drift at ``times``; h > 0 draws it on the fixed grid
        j h and interpolates (the same drift for any sampling of the record, see the module
        docstring).
        """
        t = _times(times)
        p = self.params
        v = np.full(t.shape, p.regulated_excitation)
        if p.drift_rms == 0.0 or t.size == 0:
            return v
        gen = as_generator(rng, needed_for="the excitation drift (drift_rms > 0)")
        if grid_step is None:
            return v * (1.0 + self._ou(t, gen))
        h = float(check_finite("grid_step", grid_step, positive=True))
        if not h <= p.drift_time_constant:
            raise InputError("grid_step", h, f"0 < grid_step <= drift_time_constant = {p.drift_time_constant} s")
        j0 = math.floor(t[0] / h + 1e-9)
        j1 = max(math.ceil(t[-1] / h - 1e-9), j0 + 1)
        if j1 - j0 > 100_000_000:
            raise InputError("grid_step", h, f"a grid of at most 1e8 steps over the {t[-1] - t[0]:g}-s record")
        grid = np.arange(j0, j1 + 1) * h
        return v * (1.0 + np.interp(t, grid, self._ou(grid, gen)))

    def _ou(self, t, gen) -> np.ndarray:
        """The stationary OU drift x at the times t (Eq. 2), from the generator's normals."""
        p = self.params
        noise = gen.standard_normal(t.size)
        drive = p.drift_rms * noise
        if t.size == 1:
            return drive
        dt = np.diff(t)
        drive[1:] *= np.sqrt(-np.expm1(-2.0 * dt / p.drift_time_constant))
        phi = np.exp(-dt / p.drift_time_constant)
        if np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):
            # uniform sampling: Eq. (2) is the first-order recursive filter x_k = phi x_{k-1} + drive_k
            return lfilter([1.0], [1.0, -phi[0]], drive)
        x = np.empty(t.size)
        x[0] = drive[0]
        for k in range(1, t.size):
            x[k] = x[k - 1] * phi[k - 1] + drive[k]
        return x

    # -- balance
    def balance(self, offset_ratio) -> tuple[float, list[Event]]:
        """Balance setting b [V/V] nulling the initial ratio ``offset_ratio`` [V/V], Eq. (3),
        and the events (``"balance_out_of_range"`` if |offset| > balance_range)."""
        r0 = float(check_finite("offset_ratio", offset_ratio))
        p = self.params
        q = p.balance_resolution
        with np.errstate(over="ignore", invalid="ignore"):  # huge offsets clip to the range
            setting = float(np.clip(q * np.round(r0 / q), -p.balance_range, p.balance_range))
        events = []
        if abs(r0) > p.balance_range:
            events.append(Event("balance_out_of_range",
                                values={"offset_ratio": r0, "balance_setting": setting},
                                detail=f"bridge offset exceeds the balance range +-{p.balance_range} V/V"))
        return float(setting), events

    def residual_offset(self, offset_ratio) -> float:
        """Offset left after balancing, r_0 - b [V/V]."""
        setting, _ = self.balance(offset_ratio)
        return float(offset_ratio) - setting

    # -- signal
    def output(self, ratio, excitation=None, balance_setting=0.0):
        """Signal sent to the galvanometer, V (r - b) / A [V], Eq. (4).

        ratio : transducer output per volt r(t) [V/V]; excitation : V(t) [V] (array from
        ``excitation`` or scalar; default the regulated excitation); balance_setting : b [V/V].
        """
        r = check_finite("ratio", ratio)
        v = self.params.regulated_excitation if excitation is None else excitation
        v = check_finite("excitation", v, positive=True)
        b = float(check_finite("balance_setting", balance_setting))
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # overflow is caught just below
                out = v * (r - b) / self.params.attenuation
        except ValueError:
            raise InputError("excitation", v.shape, f"broadcastable to ratio {r.shape}") from None
        return scalar_or_array(finite_result("ratio", ratio, out))

    # -- shunt calibration
    def shunt_equivalent_strain(self, bridge: Bridge) -> float:
        """Strain of the shunted arm's gauge equivalent to R_cal: -R/(GF (R+R_cal)) [-]."""
        k = int(self.params.calibration_arm) - 1
        r = bridge.nominal_resistances[k]
        return float(shunt_equivalent_strain(r, self.params.calibration_resistance, bridge.params.gauge_factor))

    def calibration_ratio(self, bridge: Bridge) -> float:
        """Exact change of e_out/V_ex when R_cal is switched across the calibration arm [V/V]
        (bridge at zero strain; ``bridge.ratio_from_resistances`` of the shunted arms minus the
        unshunted ones)."""
        if not isinstance(bridge, Bridge):
            raise InputError("bridge", bridge, "a virtual_lab.hardware.bridge.Bridge")
        k = int(self.params.calibration_arm) - 1
        r0 = bridge.nominal_resistances
        rs = r0.copy()
        rc = self.params.calibration_resistance
        rs[k] = r0[k] * rc / (r0[k] + rc)
        return float(bridge.ratio_from_resistances(rs) - bridge.ratio_from_resistances(r0))

    def equivalent_measurand(self, transducer) -> float:
        """Force [N] (load cell) or head movement [m] (deflection transducer) whose small-signal
        output equals the calibration step: dr_cal / (dr/dX at X = 0)."""
        bridge = getattr(transducer, "bridge", None)
        if bridge is None or not hasattr(transducer, "ratio_sensitivity"):
            raise InputError("transducer", transducer, "an object with .bridge and .ratio_sensitivity()")
        sens = float(transducer.ratio_sensitivity())
        if sens == 0.0 or not np.isfinite(sens):
            raise InputError("transducer", transducer, "a transducer with a finite, non-zero sensitivity")
        return self.calibration_ratio(bridge) / sens

    def calibration_step_voltage(self, bridge: Bridge, excitation=None):
        """Height of the calibration step in the signal, V dr_cal / A [V]."""
        v = self.params.regulated_excitation if excitation is None else excitation
        v = check_finite("excitation", v, positive=True)
        return scalar_or_array(v * self.calibration_ratio(bridge) / self.params.attenuation)

    def add_calibration_step(self, times, volts, t0, t1, bridge: Bridge, excitation=None) -> np.ndarray:
        """Copy of the signal ``volts`` [V] (same shape as ``times`` [s]) with the calibration
        step added for t0 <= t < t1 [s]. ``excitation`` [V]: scalar or array like ``times``."""
        t = _times(times)
        u = check_finite("volts", volts)
        if u.shape != t.shape:
            raise InputError("volts", u.shape, f"the shape of times {t.shape}")
        t0 = float(check_finite("t0", t0))
        t1 = float(check_finite("t1", t1))
        if t1 <= t0:
            raise InputError("t1", t1, f"> t0 = {t0} s")
        step = np.broadcast_to(self.calibration_step_voltage(bridge, excitation), t.shape)
        on = (t >= t0) & (t < t1)
        return np.where(on, u + step, u)


class IdealBridgeBalanceUnit(BridgeBalanceUnit):
    """Ideal (null) unit: excitation exactly V_nom, no drift, exact balance (zero residual,
    no range limit). Attenuation and shunt calibration as in ``BridgeBalanceUnit``."""

    fidelity = "ideal"

    def excitation(self, times, rng=None, grid_step=None) -> np.ndarray:
        t = _times(times)
        return np.full(t.shape, self.params.nominal_excitation)

    def balance(self, offset_ratio) -> tuple[float, list[Event]]:
        return float(check_finite("offset_ratio", offset_ratio)), []

    def output(self, ratio, excitation=None, balance_setting=0.0):
        v = self.params.nominal_excitation if excitation is None else excitation
        return super().output(ratio, v, balance_setting)

    def calibration_step_voltage(self, bridge: Bridge, excitation=None):
        v = self.params.nominal_excitation if excitation is None else excitation
        return super().calibration_step_voltage(bridge, v)


VERSIONS = {"full": BridgeBalanceUnit, "ideal": IdealBridgeBalanceUnit}
"""The versions (virtual_lab.hardware.registry): ``"full"`` (every modelled effect) or ``"ideal"``."""


def make_bridge_balance(params: BridgeBalanceParams | None = None, fidelity: str = "full") -> BridgeBalanceUnit:
    """Bridge balance unit of the named fidelity, ``"full"`` or ``"ideal"``."""
    check_choice("fidelity", fidelity, VERSIONS)
    return VERSIONS[fidelity](params)
