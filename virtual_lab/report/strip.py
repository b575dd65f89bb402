"""Recorded cycles drawn as light-beam oscillograph strips, in SVG (report 99-1, Figure 4.10).

The same drawing as :func:`virtual_lab.rig.plot.plot_cycle` (``virtual-lab plot``; its colours,
timing lines and calibration labels are reused): cream direct-print paper, the timing lines
(heavier every 0.1 s), each channel's trace as read with its dashed zero line, its calibration
label and a calibration bar (the shunt step of its sheet) at the right end, the paper length on
the top axis when the rig text gives the paper speed.  Made as SVG text for the report page:
several strips in one figure, no matplotlib, no unit registry (the paper geometry is read from
the rig text with the few length units rig files use).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np

from ..constants import INCH
from ..rig.plot import CAL, INK, LINE, PAPER, calibration_label, heavy_timing_lines
from .svg import Figure

#: the length units of a rig file's [visicorder] table, in metres
_LENGTH = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "in": INCH, "inch": INCH}
#: display system -> paper unit (label, metres per unit), as ``virtual-lab plot`` draws it
_PAPER_UNIT = {"us": ("in", INCH), "si": ("mm", 1e-3)}


def paper_geometry(rig_text: str) -> tuple[float | None, float | None]:
    """Paper width [m] and speed [m/s] from the ``[visicorder]`` table of a rig text (None when
    absent or in a unit this table does not know)."""
    if not rig_text:
        return None, None
    try:
        table = tomllib.loads(rig_text).get("visicorder", {})
    except tomllib.TOMLDecodeError:
        return None, None
    out = []
    for key, per_second in (("paper_width", False), ("paper_speed", True)):
        entry = table.get(key)
        value = None
        if isinstance(entry, dict) and isinstance(entry.get("value"), (int, float)):
            unit = str(entry.get("unit", "")).replace(" ", "")
            if per_second and unit.endswith("/s"):
                unit = unit[:-2]
            elif per_second:
                unit = None
            factor = _LENGTH.get(unit) if unit is not None else None
            if factor is not None:
                value = float(entry["value"]) * factor
        out.append(value if value is not None and math.isfinite(value) and value > 0 else None)
    return out[0], out[1]


def strips(record, indices: list[int], system: str = "us") -> Figure:
    """One strip per recorded cycle in ``indices`` (positions in ``record.cycles``)."""
    plabel, pfac = _PAPER_UNIT[system]
    width, speed = paper_geometry(getattr(record.start, "rig_text", ""))
    fig = Figure(1100.0, 360.0, cols=1)
    n = len(record.cycles)
    for index in indices:
        cycle = record.cycles[index]
        t = np.asarray(cycle.time, dtype=float)
        t0, t1 = (float(t[0]), float(t[-1])) if t.size else (0.0, 1.0)
        if t1 <= t0:
            t1 = t0 + 1.0
        positions = [np.asarray(v, float)[np.isfinite(v)] for v in cycle.traces.values()]
        positions += [np.array([ch.calibration.zero_offset]) for ch in record.channels.values()]
        data = np.concatenate(positions) if positions else np.zeros(1)
        if width is not None:
            y0, y1 = 0.0, width
        else:
            pad = max(0.15 * float(data.max() - data.min()), 0.25 * INCH)
            y0, y1 = float(data.min()) - pad, float(data.max()) + pad
        title = f"cycle {index + 1} of {n}, repetition {cycle.repetition}"
        if cycle.label and cycle.label != f"repetition {cycle.repetition}":
            title += f" ({cycle.label})"
        lines = np.asarray(cycle.timing_lines, dtype=float)
        if lines.size > 1:
            title += f"; timing lines every {np.median(np.diff(lines)):.3g} s, heavy every 0.1 s"
        p = fig.panel(title=title, xlabel="time [s]", ylabel=f"paper position [{plabel}]", xlim=(t0, t1),
                      ylim=(y0 / pfac, y1 / pfac), legend=None, background=PAPER, grid=False)
        if speed is not None:
            p.top_axis = ((lambda x, t0=t0: (x - t0) * speed / pfac),
                          f"paper length [{plabel}] (paper speed {speed / pfac:.3g} {plabel}/s)")
        heavy = heavy_timing_lines(lines)
        if lines.size:
            p.vlines(lines[~heavy], color=LINE, width=0.4, opacity=0.8)
            p.vlines(lines[heavy], color=LINE, width=1.2, opacity=0.95)
        span = (y1 - y0) / pfac
        for name, channel in record.channels.items():
            zero = channel.calibration.zero_offset / pfac
            p.hline(zero, color=INK, dash="6,4", width=0.6, include=False)
            trace = cycle.traces.get(name)
            label = calibration_label(channel, system)
            if trace is None:
                p.text(t0 + 0.01 * (t1 - t0), zero, label + " (no trace in this cycle)", color=INK, baseline="top",
                       box=PAPER)
                continue
            y = np.asarray(trace, dtype=float) / pfac
            p.line(t, y, color=INK, width=1.4)
            finite = y[np.isfinite(y)]
            lowest = float(finite.min()) if finite.size else zero
            if lowest - 0.03 * span > y0 / pfac + 0.08 * span:
                p.text(t0 + 0.01 * (t1 - t0), lowest - 0.02 * span, label, color=INK, baseline="top", box=PAPER)
            else:
                top = float(finite.max()) if finite.size else zero
                p.text(t0 + 0.01 * (t1 - t0), top + 0.02 * span, label, color=INK, baseline="bottom", box=PAPER)
            step = channel.calibration.shunt_step
            if step is not None:
                xb = t1 - 0.012 * (t1 - t0)
                p.line([xb, xb], [zero, zero + step / pfac], color=CAL, width=2.0)
                p.line([xb - 0.004 * (t1 - t0), xb + 0.004 * (t1 - t0)], [zero + step / pfac] * 2, color=CAL, width=1.2)
                p.text(xb - 0.006 * (t1 - t0), zero + step / pfac, "cal", color=CAL, size=10, anchor="end")
        if cycle.flags:
            p.note("flags: " + "; ".join(f.split(":", 2)[0] + ":" + f.split(":", 2)[1] if f.count(":") >= 2 else f
                                         for f in cycle.flags), "upper right", "#9b1c1c")
    return fig
