"""Light-beam (mirror) galvanometer of a recording oscillograph, as a second-order system.

Model
-----
A moving-coil mirror galvanometer turns the coil current ``i`` into a deflection ``y`` of the
light spot on the recording paper. Its motion is that of a damped torsional oscillator
(Doebelin 1990, sec. 10.2; Ogata 2010, ch. 5)::

    y'' + 2 zeta omega_n y' + omega_n**2 y = omega_n**2 S_i i(t)           (1)

    omega_n = 2 pi f_n                                                       [rad/s]
    S_i     = static current sensitivity (spot deflection per coil current)  [m/A]

Electrical circuit. The galvanometer is driven from a voltage source ``u`` (the open-circuit
output of a bridge balance unit) through the external damping (series) resistance ``R_d``; the
coil has resistance ``R_c``. The coil inductance is neglected (its electrical time constant
L/R is far below 1/f_n for the M-series coils), so the current follows the voltage at once::

    i = u / (R_c + R_d)                                                       (2)
    K = S_i / (R_c + R_d)          static voltage sensitivity (DC gain)      [m/V]

and (1) becomes ``y'' + 2 zeta omega_n y' + omega_n**2 y = omega_n**2 K u(t)``.

Damping model taken: **fluid damping**. High-frequency Honeywell M-series galvanometers
(M1000 and above) are damped by a silicone fluid in the galvanometer case, held at a
controlled temperature in the oscillograph's magnet block; their damping ratio is a property
of the fluid and the suspension and does not depend on the circuit resistance. Here ``zeta``
is therefore a fixed parameter and ``R_d`` only sets the current, hence the gain K, through
(2). Low-frequency, electromagnetically damped galvanometers (damping from the back-EMF,
zeta roughly proportional to 1/(R_c + R_d)) are *not* modelled as such: for them give the
damping ratio that holds for the actual external resistance. The spot deflection is taken as
linear in coil angle (small angles: the optical-lever tangent nonlinearity is neglected).

Discretisation. For an input sampled uniformly at step ``h`` and taken as piecewise linear
between the samples (first-order hold), (1) is integrated *exactly*: with the state
``x = [y/K, y'/(omega_n K)]`` (scaled for conditioning)::

    x' = A x + B u,   A = omega_n [[0, 1], [-1, -2 zeta]],   B = [0, omega_n]

    x[k+1] = Phi x[k] + (G0 - G1) u[k] + G1 u[k+1]                           (3)

    Phi = exp(A h),  G0 = int_0^h exp(A s) ds B,
    G1  = (1/h) int_0^h exp(A s) (h - s) ds B

(Franklin, Powell & Workman 1998, sec. 6.3.2 "triangle hold equivalent"), the blocks of the
exponential of the augmented 4x4 matrix ``[[A h, B h, 0], [0, 0, 1], [0, 0, 0]]`` (Van Loan
1978). They are computed in closed form (:func:`_responses`): in the time T = omega_n t, with
s the unit-step response, s' its derivative and r the unit-ramp response from rest,
``Phi = [[1 - s, s'], [-s', s'']]``, ``G0 = [s, s']``, ``G1 = [r, s] / (omega_n h)``, each
written where it neither cancels nor overflows (a Taylor series for small steps; the trig or
hyperbolic forms; divided differences of expm1-type functions for separated over-damped
roots). ``tests/unit/hardware/test_galvanometer_discretisation.py`` checks them against a
high-precision series (within 4 eps (1 + rho omega_n h)) and against scipy.linalg.expm of the
4x4 matrix (the form before; less accurate than the closed form where they differ).
With ``xi[k] = x[k] - G1 u[k]``, (3) is the state-space system
``(Phi, Phi G1 + G0 - G1, C = [1, 0], D = C G1)`` whose transfer function
``(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)`` is run by ``scipy.signal.lfilter``'s loop (``virtual_lab.hardware.recurrence``, compiled) with its initial conditions
set from the initial state. The result is exact, to rounding, at every sample for any
piecewise-linear input (a step held from t = 0, a ramp, a trapezoid with corners on the
sample grid); for a smooth input the only error is that of the linear interpolation between
samples: for a sine of angular frequency omega the fundamental is scaled by
sinc^2(omega h / 2) = 1 - (omega h)^2/12 + ..., without phase error. Rounding in the
direct-form recurrence grows like eps / (omega_n h)^2: ~1e-15 of full scale at
f_s / f_n = 10, ~1e-11 at 1000, ~1e-8 at 10000 (sample no faster than needed).

Fidelities
----------
``"full"``   : the dynamics (1) as above.
``"static"`` : output = K u (the DC gain; infinite bandwidth). A shortcut for a scene whose
               signal band lies far below f_n; its error is measured, never assumed.
``"ideal"``  : the null version: exact gain K, infinite bandwidth. In this model the
               galvanometer's only error source is its dynamics, so "ideal" and "static"
               give the same numbers; they are kept apart by name because they answer
               different questions (error source switched off vs fidelity shortcut).
:class:`IdealGalvanometer` is the same null version as a class with a given gain.

Analytic helpers
----------------
Unit-step response (Ogata 2010, eqs. 5-10, 5-14, 5-16; Doebelin 1990, eq. 3.88), with
``sigma = zeta omega_n``::

    zeta < 1 : s(t) = 1 - exp(-sigma t) [cos(omega_d t) + sigma sin(omega_d t)/omega_d],
               omega_d = omega_n sqrt(1 - zeta^2)
    zeta = 1 : s(t) = 1 - exp(-omega_n t) (1 + omega_n t)
    zeta > 1 : s(t) = 1 - exp(-sigma t) [cosh(s t) + sigma sinh(s t)/s],
               s = omega_n sqrt(zeta^2 - 1)   (evaluated in an overflow-free form)

Steady-state sine response, ``r = f / f_n`` (Doebelin 1990, eq. 3.93)::

    amplitude ratio  M(r)   = 1 / sqrt((1 - r^2)^2 + (2 zeta r)^2)
    phase lag        phi(r) = atan2(2 zeta r, 1 - r^2)    [rad], y = K M sin(omega t - phi)

Default parameters (Honeywell M1000-type galvanometer)
------------------------------------------------------
``natural_frequency = 1000 Hz`` and ``damping_ratio = 0.64``: the M1000 rating (fluid
damped, damping set near 0.64 of critical for the flattest amplitude response).
``current_sensitivity = 5.08 m/A`` (0.2 in/mA at the recorder's optical arm): assumed, an
order-of-magnitude figure for a 1000-Hz M-series galvanometer, not read from a data sheet.
``coil_resistance = 35 ohm``: assumed, typical of the M-series coils.
``damping_resistance = 350 ohm``: assumed, the output resistance of a full bridge of
350-ohm strain gauges feeding the galvanometer through a passive bridge balance unit (the
fluid-damped M1000 needs no particular external resistance).
The rig file should override these with the values of the galvanometers actually fitted.

References
----------
- TTI Research Report 99-1 (1966), ch. IV "Measuring system", p. 44 and Figures 4.9-4.10:
  24-channel Honeywell Model 1508 Visicorder oscillograph.
- Honeywell Inc., Test Instruments Division: Visicorder oscillograph and M-series
  galvanometer data (f_n, damping, sensitivity, coil and damping resistances).
- E. O. Doebelin, *Measurement Systems: Application and Design*, 4th ed., McGraw-Hill,
  1990: sec. 3.3 (second-order instruments), sec. 10.2 (galvanometer oscillographs).
- K. Ogata, *Modern Control Engineering*, 5th ed., Prentice Hall, 2010: sec. 5-3
  (second-order step and ramp responses).
- C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans.
  Automatic Control 23 (1978) 395-404.
- N. J. Higham, *Functions of Matrices: Theory and Computation*, SIAM, 2008: ch. 1 (functions
  of a matrix by divided differences of its eigenvalues).
- G. F. Franklin, J. D. Powell, M. L. Workman, *Digital Control of Dynamic Systems*, 3rd ed.,
  Addison-Wesley, 1998, sec. 6.3 (hold equivalents).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.hardware.recurrence import abs_max, offset_filter
from virtual_lab.hardware.validation import all_finite, check_choice, check_ranges, memo_on_array

__all__ = [
    "MODES",
    "VERSIONS",
    "GalvanometerParams",
    "Galvanometer",
    "IdealGalvanometer",
    "DiscreteGalvanometer",
    "discretise",
    "step_response",
    "ramp_response",
    "sine_amplitude_ratio",
    "sine_phase",
    "check_uniform_time",
]

#: the response modes of :meth:`Galvanometer.respond` (full dynamics, static gain, ideal)
MODES = ("full", "static", "ideal")

#: relative tolerance on the spacing of a "uniformly sampled" time vector
UNIFORM_RTOL = 1e-6


def check_uniform_time(t: Any, name: str = "t") -> tuple[np.ndarray, float]:
    """Return ``(t as float array, step h [s])`` after checking uniform sampling.

    ``t`` must be one-dimensional, finite, strictly increasing and uniformly spaced
    (every step within ``UNIFORM_RTOL`` of the mean step). A single sample is allowed
    (``h = 0``).
    """
    t = np.asarray(t, dtype=float)
    return memo_on_array(t, ("uniform time", name), lambda tt: _checked_uniform_time(tt, name))


def _checked_uniform_time(t: np.ndarray, name: str) -> tuple[np.ndarray, float]:
    if t.ndim != 1 or t.size < 1:
        raise InputError(name, f"array of shape {t.shape}", "a 1-D array of at least one time [s]")
    if not np.all(np.isfinite(t)):
        raise InputError(name, "array with NaN or inf", "finite times [s]")
    if t.size == 1:
        return t, 0.0
    h = (t[-1] - t[0]) / (t.size - 1)
    if not h > 0.0:
        raise InputError(name, f"t[0]={t[0]!r}, t[-1]={t[-1]!r}", "strictly increasing times [s]")
    dev = np.max(np.abs(np.diff(t) - h))
    if dev > UNIFORM_RTOL * h:
        raise InputError(
            name, f"non-uniform sampling (max step deviation {dev:.3g} s)",
            f"uniform steps (within {UNIFORM_RTOL:g} relative)",
        )
    return t, float(h)


@dataclass(frozen=True)
class GalvanometerParams:
    """Parameters of one light-beam galvanometer (SI units).

    natural_frequency   : undamped natural frequency f_n [Hz]
    damping_ratio       : damping ratio zeta [-] (fluid damping: independent of resistance)
    current_sensitivity : static spot deflection on the paper per coil current S_i [m/A]
    coil_resistance     : coil resistance R_c [ohm]
    damping_resistance  : external series (damping) resistance R_d between the voltage
                          source and the coil, source resistance included [ohm]

    DC voltage gain: ``K = current_sensitivity / (coil_resistance + damping_resistance)``
    [m/V]. Defaults: an M1000-type galvanometer (see the module docstring for which values
    are rated and which are assumed).
    """

    natural_frequency: float = 1000.0
    damping_ratio: float = 0.64
    current_sensitivity: float = 5.08
    coil_resistance: float = 35.0
    damping_resistance: float = 350.0

    UNITS: ClassVar[dict[str, str]] = {
        "natural_frequency": "Hz",
        "damping_ratio": "",
        "current_sensitivity": "m/A",
        "coil_resistance": "ohm",
        "damping_resistance": "ohm",
    }
    RANGES: ClassVar[dict[str, tuple[float | None, float | None]]] = {
        "natural_frequency": (1.0, 1.0e5),
        "damping_ratio": (0.0, 10.0),
        "current_sensitivity": (1.0e-6, 1.0e6),
        "coil_resistance": (1.0e-3, 1.0e6),
        "damping_resistance": (0.0, 1.0e8),
    }

    def __post_init__(self) -> None:
        check_ranges(self)

    @property
    def omega_n(self) -> float:
        """Undamped natural angular frequency [rad/s]."""
        return 2.0 * math.pi * self.natural_frequency

    @property
    def circuit_resistance(self) -> float:
        """Total resistance of the galvanometer loop R_c + R_d [ohm]."""
        return self.coil_resistance + self.damping_resistance

    @property
    def voltage_sensitivity(self) -> float:
        """Static voltage sensitivity (DC gain) K = S_i / (R_c + R_d) [m/V]."""
        return self.current_sensitivity / self.circuit_resistance


# ----------------------------------------------------------------------------------------
# Analytic responses (normalised: unit DC gain)
# ----------------------------------------------------------------------------------------

def _check_dynamics(natural_frequency: float, damping_ratio: float) -> None:
    lo, hi = GalvanometerParams.RANGES["natural_frequency"]
    if not (math.isfinite(natural_frequency) and lo <= natural_frequency <= hi):
        raise InputError("natural_frequency", natural_frequency, f"a finite number in [{lo}, {hi}] Hz")
    lo, hi = GalvanometerParams.RANGES["damping_ratio"]
    if not (math.isfinite(damping_ratio) and lo <= damping_ratio <= hi):
        raise InputError("damping_ratio", damping_ratio, f"a finite number in [{lo}, {hi}]")


def _response_variables(t: Any, natural_frequency: float, damping_ratio: float):
    """(t, max(t, 0), omega_n, zeta, sigma = zeta omega_n) of the analytic responses."""
    _check_dynamics(natural_frequency, damping_ratio)
    t = np.asarray(t, dtype=float)
    wn = 2.0 * math.pi * natural_frequency
    return t, np.maximum(t, 0.0), wn, damping_ratio, damping_ratio * wn


def step_response(t: Any, natural_frequency: float, damping_ratio: float) -> np.ndarray:
    """Unit-step response s(t) [-] of (1) with unit gain, from rest; s = 0 for t < 0.

    Under-, critically and over-damped closed forms (Ogata 2010, sec. 5-3). The
    over-damped branch is written as ``exp(p1 t) (1 + e) / 2 + sigma exp(p1 t) (1 - e)/(2 s)``
    with ``e = exp(-2 s t)`` and ``p1 = -omega_n / (zeta + sqrt(zeta^2 - 1))``, which neither
    overflows nor cancels.
    """
    t, tp, wn, z, sigma = _response_variables(t, natural_frequency, damping_ratio)
    if z < 1.0:
        wd = wn * math.sqrt((1.0 - z) * (1.0 + z))
        out = 1.0 - np.exp(-sigma * tp) * (np.cos(wd * tp) + sigma * np.sin(wd * tp) / wd)
    elif z == 1.0:
        out = 1.0 - np.exp(-wn * tp) * (1.0 + wn * tp)
    else:
        s = wn * math.sqrt((z - 1.0) * (z + 1.0))
        p1 = -wn / (z + math.sqrt((z - 1.0) * (z + 1.0)))  # = -sigma + s, slow root
        e1 = np.exp(p1 * tp)
        one_minus_e = -np.expm1(-2.0 * s * tp)
        out = 1.0 - e1 * ((2.0 - one_minus_e) / 2.0 + sigma * one_minus_e / (2.0 * s))
    return np.where(t < 0.0, 0.0, out)


def ramp_response(t: Any, natural_frequency: float, damping_ratio: float) -> np.ndarray:
    """Unit-ramp response [s] (input u = t for t >= 0) of (1) with unit gain, from rest.

    The integral of :func:`step_response` (Ogata 2010, sec. 5-3, unit-ramp response)::

        zeta < 1 : t - 2 zeta/omega_n + exp(-sigma t) [(2 zeta/omega_n) cos(omega_d t)
                   + ((2 zeta^2 - 1)/omega_d) sin(omega_d t)]
        zeta = 1 : t - 2/omega_n + exp(-omega_n t) (2/omega_n + t)
        zeta > 1 : t - 2 zeta/omega_n - (p2 exp(p1 t)/p1 - p1 exp(p2 t)/p2) / (p2 - p1)
                   with roots p1 = -sigma + s, p2 = -sigma - s

    The over-damped form cancels for zeta within ~1e-4 of 1: use it away from critical.
    """
    t, tp, wn, z, sigma = _response_variables(t, natural_frequency, damping_ratio)
    if z < 1.0:
        wd = wn * math.sqrt((1.0 - z) * (1.0 + z))
        out = tp - 2.0 * z / wn + np.exp(-sigma * tp) * (
            (2.0 * z / wn) * np.cos(wd * tp) + ((2.0 * z * z - 1.0) / wd) * np.sin(wd * tp)
        )
    elif z == 1.0:
        out = tp - 2.0 / wn + np.exp(-wn * tp) * (2.0 / wn + tp)
    else:
        s = wn * math.sqrt((z - 1.0) * (z + 1.0))
        p1 = -wn / (z + math.sqrt((z - 1.0) * (z + 1.0)))
        p2 = -sigma - s
        out = tp - 2.0 * z / wn - (p2 * np.exp(p1 * tp) / p1 - p1 * np.exp(p2 * tp) / p2) / (p2 - p1)
    return np.where(t < 0.0, 0.0, out)


def sine_amplitude_ratio(frequency: Any, natural_frequency: float, damping_ratio: float) -> np.ndarray:
    """Steady-state amplitude ratio M = 1/sqrt((1 - r^2)^2 + (2 zeta r)^2) [-], r = f/f_n.

    ``frequency`` [Hz] (scalar or array, >= 0). Doebelin (1990) eq. 3.93.
    """
    _check_dynamics(natural_frequency, damping_ratio)
    r = np.asarray(frequency, dtype=float) / natural_frequency
    if np.any(~np.isfinite(r)) or np.any(r < 0.0):
        raise InputError("frequency", frequency, "finite frequencies >= 0 Hz")
    denominator = np.hypot(1.0 - r * r, 2.0 * damping_ratio * r)
    if np.any(denominator == 0.0):
        raise InputError("frequency", frequency, "not the resonance f = f_n of an undamped galvanometer")
    return 1.0 / denominator


def sine_phase(frequency: Any, natural_frequency: float, damping_ratio: float) -> np.ndarray:
    """Steady-state phase lag phi = atan2(2 zeta r, 1 - r^2) [rad], r = f/f_n, in [0, pi].

    The output lags the input: ``y = K M sin(omega t - phi)`` for ``u = sin(omega t)``.
    """
    _check_dynamics(natural_frequency, damping_ratio)
    r = np.asarray(frequency, dtype=float) / natural_frequency
    if np.any(~np.isfinite(r)) or np.any(r < 0.0):
        raise InputError("frequency", frequency, "finite frequencies >= 0 Hz")
    return np.arctan2(2.0 * damping_ratio * r, 1.0 - r * r)


# ----------------------------------------------------------------------------------------
# Exact discretisation (first-order hold)
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DiscreteGalvanometer:
    """Exact first-order-hold discretisation of the unit-gain galvanometer at step ``dt``.

    State ``x = [y/K, y'/(omega_n K)]`` (dimensionless scaled state, in volts of input).
    ``x[k+1] = phi @ x[k] + (g0 - g1) u[k] + g1 u[k+1]``; transfer function
    ``b / a`` in powers of z^-1 (``a[0] = 1``).

    dt : sampling step [s]; phi : 2x2 transition matrix; g0, g1 : hold vectors (2,);
    b, a : numerator and denominator (3,) for ``scipy.signal.lfilter``.
    """

    dt: float
    phi: np.ndarray
    g0: np.ndarray
    g1: np.ndarray
    b: np.ndarray
    a: np.ndarray

    def initial_conditions(self, x0: np.ndarray, u0: float) -> np.ndarray:
        """``zi`` for ``lfilter`` (transposed direct form II) from the state x0 and u[0]."""
        b0, b1, _ = self.b
        a1 = self.a[1]
        y0 = x0[0]
        z0 = y0 - b0 * u0
        z1 = (self.phi[0] @ x0) + (self.g0[0] - self.g1[0]) * u0 - b1 * u0 + a1 * y0
        return np.array([z0, z1])


#: the dimensionless step omega_n h times the fastest rate (1 under-damped, zeta + sqrt(zeta^2 - 1)
#: over-damped) up to which :func:`_responses` sums the Taylor series
SERIES_REACH = 2.0
#: sqrt(zeta^2 - 1) from which :func:`_responses` writes an over-damped step with the two roots
SEPARATED_ROOTS = 0.5


def _phi2(x: float) -> float:
    """(e^x - 1 - x) / x^2 for x < 0: the Taylor series for |x| < 1, the closed form (divided by x
    twice, no overflow of x^2) beyond."""
    if x > -1.0:
        term, total = 0.5, 0.5
        for k in range(3, 30):
            term *= x / k
            total += term
        return total
    return ((math.expm1(x) - x) / x) / x


def _responses(z: float, tau: float) -> tuple[float, float, float, float, float, float]:
    """The unit-gain galvanometer (1) in dimensionless time T = omega_n t after tau = omega_n h:
    ``(1 - s, s, s', s'', r / tau, s / tau)`` with s the unit-step response from rest, s' and s''
    its derivatives in T and r the unit-ramp response (input T) from rest (1 - s from its own
    closed form, not by subtraction, where s is near 1).

    Everything the exact first-order-hold step needs: with A_T = [[0, 1], [-1, -2 zeta]] and
    B_T = [0, 1], ``exp(A_T tau) = [[1 - s, s'], [-s', s'']]`` (its columns the responses to unit
    initial deflection and velocity: the step response's complement and the impulse response
    s', and its derivative), ``G0 = [s, s']`` (the step response's state) and ``G1 = [r, s] / tau``
    (the ramp response's state over tau).  Three forms, each where it neither cancels nor
    overflows (no NaN or inf for any zeta in [0, 10], tau > 0):

    * ``x = rho tau <= SERIES_REACH`` (rho the largest |root|): the Taylor series of r in tau
      from the ODE, ``r'' + 2 zeta r' + r = T`` from rest, a_3 = 1/6,
      ``(k+2)(k+1) a_{k+2} = -2 zeta (k+1) a_{k+1} - a_k``, s, s', s'' term by term
      (the small-step limit, where 1 - cos and tau - 2 zeta + ... cancel);
    * zeta <= 1, or over-damped with close roots (sqrt(zeta^2 - 1) < SEPARATED_ROOTS): the
      closed forms of Ogata (2010, sec. 5-3; the module docstring) with
      ``C = cos(omega_d T)``, ``S = sin(omega_d T)/omega_d`` (``cosh``, ``sinh/beta`` written as
      e^{p1 T} (1 ± (1 - expm1 ...)) / 2 over-damped), which are smooth through zeta = 1;
    * over-damped with separated roots p1 = -1/(zeta + beta), p2 = -(zeta + beta): the
      divided differences of phi1(x) = expm1(x)/x and phi2(x) = (e^x - 1 - x)/x^2 at p1 tau and
      p2 tau (G0 = tau phi1(A_T tau) B_T, G1 = tau phi2(A_T tau) B_T; a function of a 2x2
      matrix with distinct eigenvalues by their divided difference, Higham 2008, ch. 1).
    """
    rho = 1.0 if z <= 1.0 else z + math.sqrt((z - 1.0) * (z + 1.0))
    if rho * tau <= SERIES_REACH:
        # d_k = a_k tau^(k-3): r = tau^3 sum d_k, s = tau^2 sum k d_k, s' = tau sum k(k-1) d_k,
        # s'' = sum k(k-1)(k-2) d_k
        d_prev, d = 0.0, 1.0 / 6.0
        sr, ss, sp, spp = d, 3.0 * d, 6.0 * d, 6.0 * d
        for k in range(2, 60):  # d_{k+2} from d_{k+1} (d) and d_k (d_prev); d_2 = 0
            d_prev, d = d, -(2.0 * z * (k + 1) * d * tau + d_prev * tau * tau) / ((k + 2) * (k + 1))
            m = k + 2
            sr += d
            ss += m * d
            sp += m * (m - 1) * d
            spp += m * (m - 1) * (m - 2) * d
            if m > 8 and abs(m**3 * d) + abs((m - 1)**3 * d_prev) <= 1e-18 * min(abs(spp), 1.0) + 1e-300:
                break
        s = tau * tau * ss
        return 1.0 - s, s, tau * sp, spp, tau * tau * sr, tau * ss
    if z <= 1.0 or (z - 1.0) * (z + 1.0) < SEPARATED_ROOTS * SEPARATED_ROOTS:
        if z <= 1.0:
            wd = math.sqrt((1.0 - z) * (1.0 + z))
            e = math.exp(-z * tau)
            ec = e * math.cos(wd * tau)
            es = e * (math.sin(wd * tau) / wd if wd > 0.0 else tau)
        else:
            beta = math.sqrt((z - 1.0) * (z + 1.0))
            e1 = math.exp(-tau / (z + beta))
            ec = 0.5 * (e1 + math.exp(-(z + beta) * tau))
            es = e1 * (-math.expm1(-2.0 * beta * tau) / (2.0 * beta))
        c = ec + z * es
        s = 1.0 - c
        r = tau - 2.0 * z + (2.0 * z * ec + (2.0 * z * z - 1.0) * es)
        return c, s, es, ec - z * es, r / tau, s / tau
    beta = math.sqrt((z - 1.0) * (z + 1.0))
    p1, p2 = -1.0 / (z + beta), -(z + beta)
    x1, x2 = p1 * tau, p2 * tau
    e1, e2 = math.exp(x1), math.exp(x2)
    sd = e1 * (-math.expm1(-2.0 * beta * tau) / (2.0 * beta))
    s = tau * ((math.expm1(x1) / x1 - math.expm1(x2) / x2) / (2.0 * beta))
    g1_0 = tau * ((_phi2(x1) - _phi2(x2)) / (2.0 * beta))
    c = (p1 * e2 - p2 * e1) / (2.0 * beta)
    return c, s, sd, (p1 * e1 - p2 * e2) / (2.0 * beta), g1_0, s / tau


@functools.lru_cache(maxsize=512)
def _discretise_cached(omega_n: float, damping_ratio: float, dt: float) -> DiscreteGalvanometer:
    # exp(A h), G0, G1 of (3) in closed form (:func:`_responses`); the tests compare them with the
    # 4x4 matrix exponential of Van Loan (1978) (scipy.linalg.expm) and the analytic responses
    w = omega_n
    c, s, sd, sdd, g1_0, g1_1 = _responses(float(damping_ratio), w * dt)
    phi = np.array([[c, sd], [-sd, sdd]])
    g0 = np.array([s, sd])
    g1 = np.array([g1_0, g1_1])
    # xi[k] = x[k] - g1 u[k]:  xi[k+1] = phi xi[k] + gam u[k],  y = xi[0] + d u
    gam = phi @ g1 + g0 - g1
    d = g1[0]
    a1 = -(phi[0, 0] + phi[1, 1])
    a2 = math.exp(-2.0 * damping_ratio * w * dt)  # det(expm(A dt)) = exp(tr(A) dt), exactly
    b = np.array([d, d * a1 + gam[0], d * a2 - phi[1, 1] * gam[0] + phi[0, 1] * gam[1]])
    a = np.array([1.0, a1, a2])
    for arr in (phi, g0, g1, b, a):
        arr.setflags(write=False)
    return DiscreteGalvanometer(dt=dt, phi=phi, g0=g0, g1=g1, b=b, a=a)


def discretise(natural_frequency: float, damping_ratio: float, dt: float) -> DiscreteGalvanometer:
    """Exact first-order-hold discretisation of (1) with unit gain at step ``dt`` [s].

    Cached on ``(natural_frequency, damping_ratio, dt)``.
    """
    _check_dynamics(natural_frequency, damping_ratio)
    if not (math.isfinite(dt) and dt > 0.0 and math.isfinite(2.0 * math.pi * float(natural_frequency) * float(dt))):
        raise InputError("dt", dt, "a finite step > 0 s (with 2 pi natural_frequency dt finite)")
    return _discretise_cached(2.0 * math.pi * float(natural_frequency), float(damping_ratio), float(dt))


def _check_fidelity(fidelity: str) -> str:
    check_choice("fidelity", fidelity, MODES)
    return fidelity


def _check_input(t: Any, u: Any) -> tuple[np.ndarray, np.ndarray, float]:
    t, h = check_uniform_time(t)
    u = np.asarray(u, dtype=float)
    if u.shape != t.shape:
        raise InputError("u", f"array of shape {u.shape}", f"an array of the shape of t {t.shape} [V]")
    if not all_finite(u):
        raise InputError("u", "array with NaN or inf", "finite voltages [V]")
    return t, u, h


class Galvanometer:
    """A light-beam galvanometer: volts in, spot deflection on the paper [m] out.

    Parameters
    ----------
    params   : :class:`GalvanometerParams` (default: an M1000-type galvanometer); or give the
               fields as keyword arguments.
    fidelity : default fidelity of :meth:`respond`: ``"full"``, ``"static"`` or ``"ideal"``.
    """

    def __init__(self, params: GalvanometerParams | None = None, *, fidelity: str = "full", **fields_: Any):
        if params is not None and fields_:
            raise InputError("params", params, "either a GalvanometerParams or field keywords, not both")
        if params is None:
            unknown = set(fields_) - {f.name for f in fields(GalvanometerParams)}
            if unknown:
                raise InputError(sorted(unknown)[0], fields_[sorted(unknown)[0]], "a GalvanometerParams field")
            params = GalvanometerParams(**fields_)
        if not isinstance(params, GalvanometerParams):
            raise InputError("params", params, "a GalvanometerParams")
        self.params = params
        self.fidelity = _check_fidelity(fidelity)

    def __repr__(self) -> str:
        return f"Galvanometer({self.params!r}, fidelity={self.fidelity!r})"

    @property
    def gain(self) -> float:
        """Static voltage sensitivity (DC gain) K [m/V]."""
        return self.params.voltage_sensitivity

    def respond(self, t: Any, u: Any, *, fidelity: str | None = None, initial: Any = "steady") -> np.ndarray:
        """Spot deflection y [m] for the source voltage u(t) [V] sampled uniformly at t [s].

        ``u`` is taken as piecewise linear between samples; the "full" response is exact for
        such an input (see the module docstring). ``initial`` sets the state at t[0] for the
        full fidelity: ``"steady"`` (at rest at the deflection K u[0]; default), ``"rest"``
        (at rest at zero deflection), or a pair ``(y0 [m], v0 [m/s])``. Static and ideal
        fidelities return ``K u`` and ignore ``initial``.
        """
        fidelity = _check_fidelity(self.fidelity if fidelity is None else fidelity)
        t, u, h = _check_input(t, u)
        k = self.gain
        if fidelity in ("static", "ideal"):
            return k * u
        p = self.params
        if isinstance(initial, str) and initial == "steady":
            x0 = np.array([u[0], 0.0])
        elif isinstance(initial, str) and initial == "rest":
            x0 = np.zeros(2)
        else:
            try:
                y0, v0 = (float(v) for v in initial)
            except (TypeError, ValueError):
                raise InputError("initial", initial, "'steady', 'rest' or a pair (y0 [m], v0 [m/s])") from None
            if not (math.isfinite(y0) and math.isfinite(v0)):
                raise InputError("initial", initial, "finite (y0 [m], v0 [m/s])")
            x0 = np.array([y0 / k, v0 / (p.omega_n * k)])
        if t.size == 1:
            return np.array([k * x0[0]])
        disc = discretise(p.natural_frequency, p.damping_ratio, h)
        # Run the filter on u + c, c = 2 max(|u|, |x0|) (steady state x = [c, 0] added to the
        # initial state), then subtract c. The response is the same by linearity (unit DC
        # gain), to rounding of order eps * max|u|; without the offset, a long stretch of
        # zero input decays into subnormal numbers, where the recurrence falls into a
        # rounding limit cycle that runs several times slower.
        scale = max(abs_max(u), float(np.max(np.abs(x0))))
        c = 2.0 * scale if scale > 0.0 else 1.0
        zi = disc.initial_conditions(x0 + np.array([c, 0.0]), u[0] + c)
        # lfilter(disc.b, disc.a, u + c, zi), then (y − c) × k: one compiled pass, the same doubles
        return offset_filter(disc.b, disc.a, np.ascontiguousarray(u), np.array(zi, dtype=float), float(c), float(k))

    def step_response(self, t: Any, amplitude: float = 1.0) -> np.ndarray:
        """Analytic deflection [m] for a voltage step of ``amplitude`` [V] at t = 0, from rest."""
        p = self.params
        return self.gain * amplitude * step_response(t, p.natural_frequency, p.damping_ratio)

    def sine_amplitude_ratio(self, frequency: Any) -> np.ndarray:
        """Steady-state amplitude ratio M(f) [-] (deflection amplitude / (K x input amplitude))."""
        p = self.params
        return sine_amplitude_ratio(frequency, p.natural_frequency, p.damping_ratio)

    def sine_phase(self, frequency: Any) -> np.ndarray:
        """Steady-state phase lag phi(f) [rad]."""
        p = self.params
        return sine_phase(frequency, p.natural_frequency, p.damping_ratio)


class IdealGalvanometer:
    """Null galvanometer: deflection = gain x voltage, exactly, at every frequency.

    gain : static voltage sensitivity [m/V] (default: that of the default
           :class:`GalvanometerParams`). ``IdealGalvanometer.like(g)`` copies a galvanometer's gain.
    """

    fidelity = "ideal"

    def __init__(self, gain: float | None = None):
        if gain is None:
            gain = GalvanometerParams().voltage_sensitivity
        if isinstance(gain, bool) or not isinstance(gain, (int, float, np.integer, np.floating)) \
                or not math.isfinite(gain) or gain <= 0.0:
            raise InputError("gain", gain, "a finite number > 0 m/V")
        self._gain = float(gain)

    @classmethod
    def like(cls, galvanometer: Galvanometer) -> IdealGalvanometer:
        """The ideal version of ``galvanometer``: its gain, infinite bandwidth."""
        return cls(galvanometer.gain)

    def __repr__(self) -> str:
        return f"IdealGalvanometer(gain={self._gain!r})"

    @property
    def gain(self) -> float:
        """Voltage sensitivity [m/V]."""
        return self._gain

    def respond(self, t: Any, u: Any, *, fidelity: str | None = None, initial: Any = "steady") -> np.ndarray:
        """Deflection gain x u [m]; ``fidelity`` and ``initial`` are accepted and ignored."""
        if fidelity is not None:
            _check_fidelity(fidelity)
        _, u, _ = _check_input(t, u)
        return self._gain * u

    def step_response(self, t: Any, amplitude: float = 1.0) -> np.ndarray:
        """Deflection [m] for a voltage step at t = 0: gain x amplitude for t >= 0."""
        t = np.asarray(t, dtype=float)
        return np.where(t < 0.0, 0.0, self._gain * amplitude)

    def sine_amplitude_ratio(self, frequency: Any) -> np.ndarray:
        """1 at every frequency [-]."""
        return np.ones_like(np.asarray(frequency, dtype=float))

    def sine_phase(self, frequency: Any) -> np.ndarray:
        """0 at every frequency [rad]."""
        return np.zeros_like(np.asarray(frequency, dtype=float))


def _version(mode: str):
    def build(params: GalvanometerParams | None = None) -> Galvanometer:
        return Galvanometer(params, fidelity=mode)

    build.__name__ = build.__qualname__ = f"{mode}_galvanometer"
    build.__doc__ = f"A :class:`Galvanometer` responding at fidelity {mode!r}."
    return build


#: the galvanometer's versions (virtual_lab.hardware.registry): one per response mode
VERSIONS = {mode: _version(mode) for mode in MODES}
