"""One recorded cycle drawn as a light-beam oscillograph strip (report 99-1, Figure 4.10).

:func:`plot_cycle` needs only a :class:`~virtual_lab.records.Record`, so a digitised real
record plots exactly like a synthetic one.  What is drawn:

* the paper: a cream direct-print background, the trace positions across it [in or mm, from
  the paper's reference edge] against time [s] (and, when the record's rig text gives the
  paper speed, the paper length [in or mm] on the top axis); the paper width bounds the
  vertical axis when the rig text gives it, otherwise the traces do;
* the timing lines as thin vertical lines across the paper, a heavier one every 0.1 s
  (as the Visicorder flashes every tenth line heavy);
* each channel's trace as written (readings at the timing lines for a read record, every
  sample for an ideally read one), its zero line dashed, and a label with its calibration,
  e.g. ``load: 1 in = 712 lb`` and the shunt calibration ``shunt cal 7057 lb = 2.23 in``;
  the shunt-calibration steps are part of the traces (both channels step up at rest);
* a calibration bar at the right end of each channel: the shunt step of its calibration
  sheet, up from its zero line, to compare with the step in the trace;
* the cycle's flags, if any, under the strip.

The PNG is written atomically (temporary file, then ``os.replace``) with matplotlib's Agg
canvas, imported when the function runs (no pyplot, no global state).

References: report 99-1, Chapter IV "Measuring system" and Figure 4.10 ("A typical
load-deflection oscillograph"); Honeywell Model 1508 Visicorder (timing lines, every tenth heavy).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..constants import INCH, POUND_FORCE, PSI
from ..errors import InputError

PAPER = "#f2ecd8"  # direct-print paper after exposure to light
INK = "#3a2748"  # the violet-grey of a developed trace
LINE = "#8c7f93"  # timing lines
CAL = "#8a3b12"  # calibration bars (the shunt step of the calibration sheet)
HEAVY_EVERY = 0.1  # [s] a heavier timing line every 0.1 s

#: system -> paper length unit (label, metres per unit) and quantity units (label, SI per unit)
_PAPER_UNIT = {"us": ("in", INCH), "si": ("mm", 0.001)}
_QUANTITY_UNIT = {
    "us": {"force": ("lb", POUND_FORCE), "displacement": ("in", INCH), "pressure": ("psi", PSI)},
    "si": {"force": ("N", 1.0), "displacement": ("mm", 0.001), "pressure": ("kPa", 1000.0)},
}


def _paper_geometry(record) -> tuple[float | None, float | None]:
    """Paper width [m] and speed [m/s] from the ``[visicorder]`` table of the record's rig
    text, if it has one (a digitised record has no rig text: None, None)."""
    text = getattr(record.start, "rig_text", "")
    if not text:
        return None, None
    import tomllib

    from ..units import convert

    out = []
    for key, unit in (("paper_width", "m"), ("paper_speed", "m/s")):
        try:
            entry = tomllib.loads(text)["visicorder"][key]
            value = float(convert(float(entry["value"]), entry.get("unit", ""), unit))
        except Exception:  # noqa: BLE001 — no such table, a foreign rig text, a bad unit: not known
            value = None
        out.append(value if value is not None and math.isfinite(value) and value > 0 else None)
    return out[0], out[1]


def heavy_timing_lines(times: np.ndarray) -> np.ndarray:
    """True for the timing lines drawn heavy: those at whole multiples of 0.1 s (to 1 µs);
    if none are (a free-running generator with a phase), every tenth line from the first."""
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        return np.zeros(0, dtype=bool)
    k = times / HEAVY_EVERY
    heavy = np.abs(k - np.round(k)) * HEAVY_EVERY < 1e-6
    if not heavy.any():
        heavy = (np.arange(times.size) % 10) == 0
    return heavy


def calibration_label(channel, system: str = "us") -> str:
    """``"load: 1 in = 712 lb; shunt cal 7057 lb = 2.23 in"`` for a channel descriptor."""
    plabel, pfac = _PAPER_UNIT[system]
    qlabel, qfac = _QUANTITY_UNIT[system][channel.quantity]
    cal = channel.calibration
    per_unit = pfac / cal.sensitivity / qfac  # quantity per paper unit
    text = f"{channel.name}: 1 {plabel} = {per_unit:.4g} {qlabel}"
    if cal.shunt_value is not None:
        text += f"; shunt cal {cal.shunt_value / qfac:.4g} {qlabel} = {cal.shunt_step / pfac:.3g} {plabel}"
    return text


def plot_cycle(record, index: int, path, *, units: str = "us", title: str | None = None) -> Path:
    """Draw recorded cycle ``index`` of ``record`` as an oscillograph strip; write a PNG to ``path``.

    record : :class:`~virtual_lab.records.Record` (synthetic or digitised)
    index  : position of the cycle in ``record.cycles``, 0-based (the CLI's ``--cycle N`` is N - 1)
    path   : PNG file to write (atomically); its directory must exist
    units  : ``"us"`` (in, lb, psi) or ``"si"`` (mm, N, kPa) for the axes and labels
    title  : first part of the title (e.g. the file name)

    Returns the path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..records import atomic_path, parse_flag

    n = len(record.cycles)
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < n:
        raise InputError("index", index, f"a cycle index 0 <= index < {n}" if n else "a cycle, but the record has none")
    if units not in _PAPER_UNIT:
        raise InputError("units", units, "one of " + ", ".join(_PAPER_UNIT))
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("path", str(path), "a file in an existing directory")
    cycle = record.cycles[index]
    plabel, pfac = _PAPER_UNIT[units]
    width, speed = _paper_geometry(record)
    t = np.asarray(cycle.time, dtype=float)
    t0, t1 = (float(t[0]), float(t[-1])) if t.size else (0.0, 1.0)
    if t1 <= t0:
        t1 = t0 + 1.0

    fig = Figure(figsize=(13.0, 6.8), dpi=110, facecolor="white")
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.07, 0.12, 0.9, 0.7))
    ax.set_facecolor(PAPER)

    # vertical extent: the paper if known, else the traces (and zero lines) with a margin
    positions = [np.asarray(v, float)[np.isfinite(v)] for v in cycle.traces.values()]
    positions += [np.array([ch.calibration.zero_offset]) for ch in record.channels.values()]
    data = np.concatenate(positions) if positions else np.zeros(1)
    lo, hi = float(data.min()), float(data.max())
    if width is not None:
        y0, y1 = 0.0, width
    else:
        pad = max(0.15 * (hi - lo), 0.25 * INCH)
        y0, y1 = lo - pad, hi + pad
    ax.set_xlim(t0, t1)
    ax.set_ylim(y0 / pfac, y1 / pfac)

    # timing lines: thin, every tenth (0.1 s) heavier
    lines = np.asarray(cycle.timing_lines, dtype=float)
    heavy = heavy_timing_lines(lines)
    trans = ax.get_xaxis_transform()
    if lines.size:
        ax.vlines(lines[~heavy], 0.0, 1.0, transform=trans, colors=LINE, linewidths=0.35, alpha=0.8, zorder=1)
        ax.vlines(lines[heavy], 0.0, 1.0, transform=trans, colors=LINE, linewidths=1.2, alpha=0.95, zorder=1)

    # traces, zero lines and calibration labels
    for name, channel in record.channels.items():
        zero = channel.calibration.zero_offset / pfac
        ax.axhline(zero, color=INK, linewidth=0.6, linestyle=(0, (6, 4)), alpha=0.45, zorder=2)
        trace = cycle.traces.get(name)
        label = calibration_label(channel, units)
        if trace is None:
            label += " (no trace in this cycle)"
            ylab, va = zero, "top"
        else:
            y = np.asarray(trace, dtype=float) / pfac
            ax.plot(t, y, color=INK, linewidth=1.3, solid_joinstyle="round", zorder=3)
            finite = y[np.isfinite(y)]
            below = (finite.min() if finite.size else zero) - 0.012 * (y1 - y0) / pfac
            if below > y0 / pfac + 0.05 * (y1 - y0) / pfac:
                ylab, va = below, "top"
            else:
                ylab, va = (finite.max() if finite.size else zero) + 0.012 * (y1 - y0) / pfac, "bottom"
        if channel.calibration.shunt_step is not None:
            # calibration bar at the right end: the shunt step of the sheet, up from the zero line
            xb = t1 - 0.012 * (t1 - t0)
            step = channel.calibration.shunt_step / pfac
            ax.plot([xb, xb], [zero, zero + step], color=CAL, linewidth=2.0, solid_capstyle="butt", zorder=4)
            ax.plot([xb - 0.004 * (t1 - t0), xb + 0.004 * (t1 - t0)], [zero + step] * 2, color=CAL,
                    linewidth=1.2, zorder=4)
            ax.text(xb - 0.006 * (t1 - t0), zero + step, "cal", color=CAL, fontsize=8.5, ha="right",
                    va="center", zorder=4)
        ax.text(t0 + 0.01 * (t1 - t0), ylab, label, fontsize=10, color=INK, va=va, ha="left", zorder=4,
                bbox={"boxstyle": "round,pad=0.25", "facecolor": PAPER, "edgecolor": LINE, "linewidth": 0.6})

    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"paper position from the reference edge [{plabel}]")
    if speed is not None:
        top = ax.secondary_xaxis("top", functions=(lambda x: (x - t0) * speed / pfac,
                                                    lambda s: t0 + s * pfac / speed))
        top.set_xlabel(f"paper length [{plabel}] (paper speed {speed / pfac:.3g} {plabel}/s)")
    for spine in ax.spines.values():
        spine.set_color(LINE)

    # title: record, cycle, repetition, test conditions if the metadata has them
    md = record.start.metadata
    parts = [title] if title else []
    parts.append(f"{record.start.source} record, cycle {index + 1} of {n} (repetition {cycle.repetition})")
    if cycle.label and cycle.label != f"repetition {cycle.repetition}":
        parts.append(cycle.label)
    heading = " — ".join(parts)
    conditions = []
    sys_stress = _QUANTITY_UNIT[units]["pressure"]
    for key, name in (("confining pressure [Pa]", "sigma3"), ("deviator [Pa]", "deviator")):
        v = md.get(key)
        if isinstance(v, (int, float)) and math.isfinite(v):
            conditions.append(f"{name} = {v / sys_stress[1]:.4g} {sys_stress[0]}")
    sheet = ("timing lines every "
             f"{np.median(np.diff(lines)):.3g} s, heavy every 0.1 s" if lines.size > 1 else "no timing lines")
    fig.text(0.07, 0.975, heading, fontsize=12, ha="left", va="top")
    fig.text(0.07, 0.94, "; ".join(conditions + [sheet]), fontsize=9.5, ha="left", va="top", color="#444444")
    if cycle.flags:
        short = []
        for flag in cycle.flags:
            parsed = parse_flag(flag)
            short.append(f"{parsed[0]}:{parsed[1]}" if parsed else flag)
        fig.text(0.07, 0.02, "flags: " + ", ".join(short), fontsize=9, ha="left", va="bottom", color="#9b1c1c")

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", facecolor=fig.get_facecolor())
    return path
