"""Cam timer and solenoid valve: the pulse command of the repetitive loading unit.

Model
-----
*Timer.* A synchronous motor turns at ``motor_speed`` ω_m [rad/s]; a gear train of reduction
``gear_ratio`` G [-] (motor revolutions per cam revolution) turns a shaft-mounted cam that
holds a microswitch closed for the fraction ``dwell_fraction`` D [-] of each revolution::

    T_cycle = 2 π G / ω_m            [s]
    t_on    = D T_cycle,  t_off = (1 - D) T_cycle          [s]
    switch(t) = 1  if  k T + φ T + e_on,k  <=  t  <  k T + (φ + D) T + e_off,k   for some k >= 0
                0  otherwise

with ``cam_phase`` φ [-] the cycle fraction at which the switch first closes and e_on,k,
e_off,k the microswitch actuation jitter of cycle k [s] (normal, standard deviation
``switch_jitter``, clipped to ±¼ min(D, 1 − D) T so the edges never cross). A synchronous
motor is locked to the line frequency, so the period itself has no drift here.

*Valve.* The microswitch energises a solenoid valve (three-way: supply to the ram when
energised, ram to tank when not). The valve opening fraction s(t) ∈ [0, 1] [-] follows the
switch with a pure ``dead_time`` t_d [s] (coil build-up and armature breakaway) and then
ramps linearly: at 1/``opening_time`` [1/s] towards 1 after a closing of the switch, at
1/``closing_time`` [1/s] towards 0 after an opening. A ramp interrupted by the next edge
reverses from where it is. The result is an exact piecewise-linear `ValveSchedule`; the
hydraulics integrate it segment by segment, so the solver never steps across a kink.

Null versions: ``fidelity="ideal"`` (or `IdealCamTimer`, `IdealSolenoidValve`): no jitter;
an instantaneous valve with no dead time (s(t) = switch(t)).

Defaults
--------
* 2.0 s cycle with a 10 % dwell, i.e. 0.2 s on / 1.8 s off: report 99-1, Chapter IV,
  "Repetitive Testing Procedures" ("The load was applied to the specimen for 0.2 second and
  released for 1.8 seconds").
* Dwell limits 2–98 %: report 99-1, Chapter IV, "Repetitive loading unit" ("the microswitch
  remains on from two to 98 percent of the total cycle time").
* Motor 60 rev/min with a 2:1 reduction: assumed (the report gives only the cycle; any
  motor/gear pair with the same ratio gives the same period). 60 rev/min is a common
  output speed of geared synchronous timing motors.
* Valve dead time 10 ms, opening 10 ms, closing 15 ms: assumed, typical of small AC
  solenoid valves of the period (the report and RR 27-3 as summarised there give no figure);
  drop-out is usually a little slower than pull-in.
* Switch jitter 0: assumed (a cam-operated snap-action switch repeats to about a
  millisecond; set it to study that).

References
----------
Armstrong, J. C. & Dunlap, W. A. (1966) Research Report 99-1, Texas Transportation Institute,
Chapter IV (pp. 35–53; the OCR text carries no finer page marks) "Testing Equipment" —
"Repetitive loading unit", Figure 4.6; "Repetitive Testing Procedures" (0.2 s / 1.8 s cycle).
Dunlap, W. A. (1965) A Repetitive Triaxial Loading Apparatus for Large Diameter Specimens of
Granular Materials, Research Report 27-3, Texas Transportation Institute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from .._numba import nb
import numpy as np

from ..errors import InputError
from .validation import all_finite, as_generator, check_choice, check_ranges, read_only

def synchronous_speed(line_frequency: float = 60.0, poles: int = 2) -> float:
    """Speed of a synchronous motor, ω = 4 π f / poles [rad/s].

    line_frequency : supply frequency f [Hz]; poles : number of magnetic poles [-] (even, >= 2).
    """
    if not (math.isfinite(line_frequency) and line_frequency > 0):
        raise InputError("line_frequency", line_frequency, "(0, inf) Hz")
    if int(poles) != poles or poles < 2 or poles % 2:
        raise InputError("poles", poles, "an even integer >= 2")
    return 4.0 * math.pi * line_frequency / poles


@dataclass(frozen=True)
class TimerParams:
    """Cam timer of one station.

    motor_speed    : synchronous motor output speed ω_m [rad/s]; default 2π (60 rev/min), assumed.
    gear_ratio     : motor revolutions per cam revolution G [-]; default 2, assumed (2.0 s cycle).
    dwell_fraction : fraction of the cycle the microswitch is on D [-], 0.02–0.98 (report 99-1,
                     Ch. IV); default 0.1 (0.2 s of 2.0 s, report 99-1, Ch. IV).
    cam_phase      : cycle fraction at which the switch first closes φ [-], [0, 1); default 0.
    switch_jitter  : standard deviation of each switch edge time [s]; default 0, assumed.
    """

    motor_speed: float = 2.0 * math.pi
    gear_ratio: float = 2.0
    dwell_fraction: float = 0.1
    cam_phase: float = 0.0
    switch_jitter: float = 0.0

    UNITS: ClassVar[dict] = {
        "motor_speed": "rad/s",
        "gear_ratio": "",
        "dwell_fraction": "",
        "cam_phase": "",
        "switch_jitter": "s",
    }
    RANGES: ClassVar[dict] = {
        "motor_speed": (1e-4, 1e4),
        "gear_ratio": (1e-3, 1e5),
        "dwell_fraction": (0.02, 0.98),
        "cam_phase": (0.0, 0.999999),
        "switch_jitter": (0.0, 0.1),
    }

    def __post_init__(self):
        check_ranges(self)

    @property
    def period(self) -> float:
        """Cycle time T = 2 π G / ω_m [s]."""
        return 2.0 * math.pi * self.gear_ratio / self.motor_speed

    @property
    def on_time(self) -> float:
        """Time the microswitch is closed per cycle, D T [s]."""
        return self.dwell_fraction * self.period

    @property
    def off_time(self) -> float:
        """Time the microswitch is open per cycle, (1 − D) T [s]."""
        return (1.0 - self.dwell_fraction) * self.period


def timer_params_for(on_time: float, off_time: float, motor_speed: float = 2.0 * math.pi,
                     **kwargs) -> TimerParams:
    """`TimerParams` giving ``on_time`` [s] on and ``off_time`` [s] off with a motor of
    ``motor_speed`` [rad/s]: G = ω_m (t_on + t_off) / 2π, D = t_on / (t_on + t_off).

    Raises InputError("dwell_fraction", ...) when the split is outside the cam's 2–98 %.
    """
    for name, v in (("on_time", on_time), ("off_time", off_time)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(name, v, "(0, inf) s")
    period = on_time + off_time
    return TimerParams(motor_speed=motor_speed, gear_ratio=motor_speed * period / (2.0 * math.pi),
                       dwell_fraction=on_time / period, **kwargs)


class CamTimer:
    """Synchronous-motor cam timer: microswitch state as a function of time.

    ``fidelity="ideal"`` ignores ``switch_jitter``. Methods are vectorised over time arrays.
    """

    def __init__(self, params: TimerParams | None = None, fidelity: str = "full"):
        self.params = params if params is not None else TimerParams()
        check_choice("fidelity", fidelity, TIMER_VERSIONS)
        self.fidelity = fidelity

    @property
    def period(self) -> float:
        """Cycle time [s]."""
        return self.params.period

    @property
    def on_time(self) -> float:
        """Switch-on time per cycle [s]."""
        return self.params.on_time

    @property
    def off_time(self) -> float:
        """Switch-off time per cycle [s]."""
        return self.params.off_time

    @property
    def _jittered(self) -> bool:
        return self.fidelity == "full" and self.params.switch_jitter > 0.0

    def edges(self, t_end: float, rng=None) -> tuple[np.ndarray, np.ndarray]:
        """Closing (on) and opening (off) times of the microswitch for the cycles that start in
        [0, t_end] [s] — arrays of equal length, on[k] < off[k] < on[k+1].

        rng : numpy Generator or int seed, required when jitter is active. Cycle k uses the
        k-th pair of normal draws, so extending ``t_end`` leaves earlier cycles unchanged. A
        Generator advances with each call: pass the same seed to get the same edges again.
        """
        if not (math.isfinite(t_end) and t_end >= 0):
            raise InputError("t_end", t_end, "[0, inf) s")
        p = self.params
        T = p.period
        n = int(math.floor(t_end / T - p.cam_phase)) + 1
        n = max(n, 0)
        k = np.arange(n, dtype=float)
        on = (k + p.cam_phase) * T
        off = (k + p.cam_phase + p.dwell_fraction) * T
        if self._jittered:
            if rng is None:
                raise InputError("rng", rng, "a numpy.random.Generator or an int seed when switch_jitter > 0")
            e = as_generator(rng, needed_for="the switch jitter").standard_normal((n, 2)) * p.switch_jitter
            bound = 0.25 * min(p.dwell_fraction, 1.0 - p.dwell_fraction) * T
            e = np.clip(e, -bound, bound)
            on = np.maximum(on + e[:, 0], 0.0)
            off = off + e[:, 1]
        return on, off

    def switch(self, t, rng=None) -> np.ndarray:
        """Microswitch state (True = closed, solenoid energised) at times ``t`` [s] (array).

        Before t = 0 the switch is open (the timer starts at t = 0).
        """
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise InputError("t", "non-finite values", "finite times [s]")
        t_max = float(np.max(t)) if t.size else 0.0
        on, off = self.edges(max(t_max, 0.0), rng=rng)
        idx = np.searchsorted(on, t, side="right") - 1
        valid = idx >= 0
        state = np.zeros(t.shape, dtype=bool)
        state[valid] = t[valid] < off[idx[valid]]
        return state

    def command(self, t, rng=None) -> np.ndarray:
        """Solenoid command (1.0 on, 0.0 off) at times ``t`` [s], as floats [-]."""
        return self.switch(t, rng=rng).astype(float)

    def pulse(self, start: float, on_time: float, rng=None) -> tuple[float, float]:
        """Closing and opening time [s] of the microswitch for one recorded pulse: the cam
        closes at ``start`` [s] plus the switch jitter of this pulse, one uniform draw on
        [−switch_jitter, switch_jitter] from ``rng`` (needed when the jitter is active), and
        opens ``on_time`` [s] later.  (The rig records one pulse per cycle; :meth:`edges`
        describes a free-running timer with normal jitter on both edges.)"""
        for name, v in (("start", start), ("on_time", on_time)):
            if not (math.isfinite(v) and v >= 0):
                raise InputError(name, v, "[0, inf) s")
        jitter = self.params.switch_jitter
        on = start
        if self._jittered:
            on = start + as_generator(rng, needed_for="the switch jitter").uniform(-jitter, jitter)
        return on, on + on_time


class IdealCamTimer(CamTimer):
    """Null timer: exact period and dwell, no switch jitter."""

    def __init__(self, params: TimerParams | None = None):
        super().__init__(params, fidelity="ideal")


@dataclass(frozen=True, eq=False)
class ValveSchedule:
    """Piecewise-linear valve opening s(t) [-] given by knots.

    times  : knot times, non-decreasing [s]; a repeated time is a jump.
    values : opening fraction at the knots [-], in [0, 1].
    The schedule is right-continuous at jumps; before the first knot it holds values[0],
    after the last it holds values[-1].
    """

    times: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        t = np.array(self.times, dtype=float)
        v = np.array(self.values, dtype=float)
        if t.ndim != 1 or t.size == 0 or t.shape != v.shape:
            raise InputError("values", v.shape, f"a 1-D array of the same length as times {t.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) >= 0)):
            raise InputError("times", "unsorted or non-finite", "finite non-decreasing times [s]")
        if not (np.all(np.isfinite(v)) and np.all((v >= 0) & (v <= 1))):
            raise InputError("values", "outside [0, 1]", "opening fractions in [0, 1]")
        t.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    @property
    def breakpoints(self) -> np.ndarray:
        """Distinct knot times [s]: where s(t) may jump or change slope."""
        return np.unique(self.times)

    def limit(self, t, side: str = "right") -> np.ndarray:
        """One-sided value of s at times ``t`` [s]: ``side="right"`` (the value) or ``"left"``."""
        t = np.asarray(t, dtype=float)
        kt, kv = self.times, self.values
        if t.ndim == 1 and side in ("right", "left") and all_finite(t):
            return _limit(kt, kv, read_only(t), side == "right")  # t read-only: one specialisation
        if side == "right":
            i = np.searchsorted(kt, t, side="right") - 1  # last knot with time <= t
        elif side == "left":
            i = np.searchsorted(kt, t, side="left") - 1  # last knot with time < t
        else:
            raise InputError("side", side, "'left' or 'right'")
        out = np.empty(t.shape, dtype=float)
        before = i < 0
        after = i >= kt.size - 1
        mid = ~(before | after)
        out[before] = kv[0]
        out[after] = kv[-1]
        j = i[mid]
        t0, t1 = kt[j], kt[j + 1]
        v0, v1 = kv[j], kv[j + 1]
        # kt[j] <= t < kt[j+1] (right) or kt[j] < t <= kt[j+1] (left): kt[j+1] > kt[j] always,
        # and the left limit at a jump time is the first duplicate's value kv[j+1].
        out[mid] = v0 + (v1 - v0) * (t[mid] - t0) / (t1 - t0)
        return out

    def __call__(self, t) -> np.ndarray:
        """Opening fraction s(t) [-] (right-continuous)."""
        return self.limit(t, side="right")


@nb.njit(cache=True)
def _limit(kt, kv, t, right):
    """:meth:`ValveSchedule.limit` at the times t (1-D), sample by sample in its operations."""
    out = np.empty(t.size)
    last = kt.size - 1
    for m in range(t.size):
        tm = t[m]
        i = (np.searchsorted(kt, tm, side="right") if right else np.searchsorted(kt, tm, side="left")) - 1
        if i < 0:
            out[m] = kv[0]
        elif i >= last:
            out[m] = kv[last]
        else:
            out[m] = kv[i] + (kv[i + 1] - kv[i]) * (tm - kt[i]) / (kt[i + 1] - kt[i])
    return out


@dataclass(frozen=True)
class ValveParams:
    """Solenoid valve of one station.

    dead_time    : delay between a switch edge and the start of valve motion [s]; default
                   0.010, assumed.
    opening_time : time for a full stroke closed -> open [s]; default 0.010, assumed.
    closing_time : time for a full stroke open -> closed [s]; default 0.015, assumed.
    """

    dead_time: float = 0.010
    opening_time: float = 0.010
    closing_time: float = 0.015

    UNITS: ClassVar[dict] = {"dead_time": "s", "opening_time": "s", "closing_time": "s"}
    RANGES: ClassVar[dict] = {"dead_time": (0.0, 1.0), "opening_time": (0.0, 1.0), "closing_time": (0.0, 1.0)}

    def __post_init__(self):
        check_ranges(self)


class SolenoidValve:
    """Solenoid valve: switch edges -> opening fraction s(t) [-] (dead time + linear ramps).

    ``fidelity="ideal"``: instantaneous valve, no dead time.
    """

    def __init__(self, params: ValveParams | None = None, fidelity: str = "full"):
        self.params = params if params is not None else ValveParams()
        check_choice("fidelity", fidelity, VALVE_VERSIONS)
        self.fidelity = fidelity

    def _times(self) -> tuple[float, float, float]:
        if self.fidelity == "ideal":
            return 0.0, 0.0, 0.0
        p = self.params
        return p.dead_time, p.opening_time, p.closing_time

    def schedule(self, on_times, off_times, t_end: float) -> ValveSchedule:
        """Valve opening from the switch closing times ``on_times`` and opening times
        ``off_times`` [s] (as `CamTimer.edges` gives), up to ``t_end`` [s]. The valve is
        closed at t = 0.
        """
        on = np.asarray(on_times, dtype=float).ravel()
        off = np.asarray(off_times, dtype=float).ravel()
        if not (math.isfinite(t_end) and t_end >= 0):
            raise InputError("t_end", t_end, "[0, inf) s")
        if on.size != off.size:
            raise InputError("off_times", off.size, f"as many edges as on_times ({on.size})")
        edge_t = np.empty(2 * on.size)
        edge_t[0::2], edge_t[1::2] = on, off
        if not (np.all(np.isfinite(edge_t)) and np.all(np.diff(edge_t) > 0) and (edge_t.size == 0 or edge_t[0] >= 0)):
            raise InputError("on_times", "edges", "alternating on/off times, increasing, >= 0 s")
        td, t_open, t_close = self._times()
        targets = np.tile([1.0, 0.0], on.size)
        edge_t = edge_t + td

        kt, kv = [0.0], [0.0]
        t_last, x_last, target = 0.0, 0.0, 0.0

        def advance(t_new):
            """Move from (t_last, x_last) towards ``target`` up to t_new; return x(t_new)."""
            nonlocal t_last, x_last
            ramp = t_open if target > x_last else t_close
            if x_last == target or t_new <= t_last:
                x_new = x_last
            else:
                t_reach = t_last + abs(target - x_last) * ramp
                if t_reach <= t_new:
                    if t_reach > t_last:
                        kt.append(t_reach)
                        kv.append(target)
                    x_new = target
                else:
                    x_new = x_last + math.copysign((t_new - t_last) / ramp, target - x_last)
                    x_new = min(max(x_new, 0.0), 1.0)
            t_last, x_last = max(t_new, t_last), x_new
            return x_new

        for te, tg in zip(edge_t, targets):
            if te > t_end:
                break
            x = advance(te)
            if kt[-1] != te or kv[-1] != x:
                kt.append(te)
                kv.append(x)
            target = tg
            ramp = t_open if target > x else t_close
            if ramp == 0.0 and x != target:
                kt.append(te)
                kv.append(target)
                x_last = target
        x = advance(t_end)
        if kt[-1] < t_end:
            kt.append(t_end)
            kv.append(x)
        return ValveSchedule(np.array(kt), np.array(kv))


class IdealSolenoidValve(SolenoidValve):
    """Null valve: opens and closes instantly with the switch, no dead time."""

    def __init__(self, params: ValveParams | None = None):
        super().__init__(params, fidelity="ideal")


#: the timer's versions (virtual_lab.hardware.registry)
TIMER_VERSIONS = {"full": CamTimer, "ideal": IdealCamTimer}
#: the solenoid valve's versions
VALVE_VERSIONS = {"full": SolenoidValve, "ideal": IdealSolenoidValve}

