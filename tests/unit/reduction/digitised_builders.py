"""Digitised records as a person or another program writes them, for the reduction tests.

A cycle is a 2-s window: rest, a 0.2-s load pulse (faster rise than fall, as a valve and a
restrictor give) on a linear specimen of modulus ``M`` with a small permanent set, rest.  The
traces are paper positions read off the strip to 0.01 in at the chosen sample times and written
as a person types them: inches with two decimals.  Files are written by the tests into tmp_path.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

IN = 0.0254
LBF = 4.4482216152605
PSI = LBF / IN**2
Q_IN = 0.01  # reading resolution [in of paper]
H_IN, D_IN = 8.0, 4.0  # specimen [in]
AREA_IN2 = np.pi * D_IN**2 / 4
SL_IN_LB = 0.003  # load: paper inches per lb
SD_IN_IN = 400.0  # deflection: paper inches per inch of head movement
ZL_IN, ZD_IN = 1.0, 1.5  # zero lines [in of paper]
MODULUS_PSI = 20e3
T_FOOT, T_RISE, T_FALL = 0.6, 0.03, 0.07  # [s] (a 0.1-s pulse, as T 307 haversine)

SHEET = textwrap.dedent(f"""\
    [record]
    title = "hand-read record"
    "cell piston area [in^2]" = 0.0
    {{sigma3}}

    [specimen]
    "height [in]" = {H_IN}
    "diameter [in]" = {D_IN}

    [channels.load]
    quantity = "force"
    "sensitivity [in/lb]" = {SL_IN_LB}
    "zero offset [in]" = {ZL_IN}
    {{load_resolution}}

    [channels.deflection]
    quantity = "displacement"
    "sensitivity [in/in]" = {SD_IN_IN}
    {{deflection_resolution}}
    """)


def sheet_text(sigma3_psi: float | None = 15.0, resolution_in: float | None = None) -> str:
    """The calibration sheet: an ideal cell (piston area 0), σ3 (None: not on the sheet), and
    optionally a declared reading resolution on both channels."""
    res = "" if resolution_in is None else f'"reading resolution [in]" = {resolution_in}'
    return SHEET.format(sigma3="" if sigma3_psi is None else f'"confining pressure [psi]" = {sigma3_psi}',
                        load_resolution=res, deflection_resolution=res)


def pulse_shape(t: np.ndarray) -> np.ndarray:
    """0 at rest, 1 at the peak: a half-cosine rise over T_RISE and fall over T_FALL."""
    s = np.zeros_like(t)
    rise = (t >= T_FOOT) & (t < T_FOOT + T_RISE)
    s[rise] = 0.5 * (1 - np.cos(np.pi * (t[rise] - T_FOOT) / T_RISE))
    fall = (t >= T_FOOT + T_RISE) & (t < T_FOOT + T_RISE + T_FALL)
    s[fall] = 0.5 * (1 + np.cos(np.pi * (t[fall] - T_FOOT - T_RISE) / T_FALL))
    return s


def paper_traces(t: np.ndarray, deviator_psi: float, contact_psi: float = 1.0, set_fraction: float = 0.02,
                 delayed_fraction: float = 0.0, delay_time: float = 0.15):
    """Exact paper positions [in] of the load and deflection traces at times ``t`` [s]: a
    permanent set of ``set_fraction`` of the elastic movement, and optionally a delayed elastic
    part (``delayed_fraction`` of it, built up over the pulse, recovered with time constant
    ``delay_time`` after it)."""
    s = pulse_shape(t)
    force_lb = (contact_psi + deviator_psi * s) * AREA_IN2
    peak = deviator_psi / MODULUS_PSI * H_IN  # elastic head movement at the peak [in]
    after = t >= T_FOOT + T_RISE
    permanent = set_fraction * peak * np.where(after, 1.0, s)
    end = T_FOOT + T_RISE + T_FALL
    ramp = np.clip((t - T_FOOT) / (T_RISE + T_FALL), 0.0, 1.0)
    delayed = delayed_fraction * peak * np.where(t < end, ramp, np.exp(-(t - end) / delay_time))
    return ZL_IN + SL_IN_LB * force_lb, ZD_IN + SD_IN_IN * (peak * s + permanent + delayed)


def read_off(x_in: np.ndarray, q_in: float = Q_IN, offset_in: float = 0.0) -> np.ndarray:
    """What a reader writes: the nearest line of a grid of pitch q (shifted by ``offset_in``)."""
    return np.rint((x_in - offset_in) / q_in) * q_in + offset_in


def uniform_times(dt: float = 0.01, duration: float = 2.0) -> np.ndarray:
    return np.arange(int(round(duration / dt))) * dt


def dense_on_pulse_times(rest_dt: float = 0.02, pulse_dt: float = 0.001, duration: float = 2.0,
                         dense: tuple[float, float] = (T_FOOT - 0.04, T_FOOT + T_RISE + T_FALL + 0.1)) -> np.ndarray:
    """How a person digitises: every ``rest_dt`` at rest, every ``pulse_dt`` where the trace changes."""
    coarse = np.arange(int(round(duration / rest_dt))) * rest_dt
    fine = dense[0] + np.arange(int(round((dense[1] - dense[0]) / pulse_dt))) * pulse_dt
    keep = coarse[(coarse < dense[0] - 1e-9) | (coarse > dense[1] + 1e-9)]
    return np.unique(np.round(np.concatenate([keep, fine]), 6))


def cycle_rows(cid: int, repetition: int, t: np.ndarray, load_in: np.ndarray, deflection_in: np.ndarray,
               digits: int = 2, extra: str = "") -> list[str]:
    return [f"{cid},{repetition}{extra},{ti:.6g},{x:.{digits}f},{y:.{digits}f}"
            for ti, x, y in zip(t, load_in, deflection_in)]


def write_record(folder: Path, cycles: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]], *,
                 sheet: str | None = None, per_cycle: bool = False, digits: int = 2,
                 extra_header: str = "", extras: list[str] | None = None, readings: str | None = None) -> Path:
    """Write ``cycles`` = [(cycle id, repetition, t, load_in, deflection_in), ...] as
    ``rec_traces.csv`` (or ``rec_traces/cycle_<id>.csv``) and ``rec_calibration.toml`` in
    ``folder``; returns the sheet's path (what ``virtual-lab reduce`` takes)."""
    folder.mkdir(parents=True, exist_ok=True)
    header = f"cycle,repetition{extra_header},time_s,load_in,deflection_in"
    extras = extras or [""] * len(cycles)
    blocks = [cycle_rows(cid, rep, t, xl, xd, digits, ex) for (cid, rep, t, xl, xd), ex in zip(cycles, extras)]
    if per_cycle:
        (folder / "rec_traces").mkdir(exist_ok=True)
        for (cid, *_), rows in zip(cycles, blocks):
            (folder / "rec_traces" / f"cycle_{cid}.csv").write_text("\n".join([header, *rows]) + "\n")
    else:
        (folder / "rec_traces.csv").write_text("\n".join([header, *(r for b in blocks for r in b)]) + "\n")
    if readings is not None:
        (folder / "rec_readings.csv").write_text(readings)
    path = folder / "rec_calibration.toml"
    path.write_text(sheet if sheet is not None else sheet_text())
    return path


def hand_read_cycles(deviators_psi, dt: float = 0.01) -> list:
    """Cycles read at the 0.01-s timing lines (200 samples) to 0.01 in, ids 1, 2, ..."""
    t = uniform_times(dt)
    out = []
    for i, dev in enumerate(deviators_psi):
        xl, xd = paper_traces(t, dev)
        out.append((i + 1, 325 * (i + 1), t, read_off(xl), read_off(xd)))
    return out
