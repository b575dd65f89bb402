"""The report's tables in its unit system: HTML for the page, CSV for people (units in the
headers), and the terminal summary of a run — all from one column list each, so the three
always agree.

Tables: recorded cycles (with the resilient modulus and the bound the reading resolution puts
on it, and the truth for a synthetic record), readings (height, volume, permanent strain, unit
weight, saturation), moduli by σ3 level, the AASHTO T 307 sequences, events, flags.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from html import escape

import pandas as pd

from ..records import parse_flag
from .content import ReportData
from .units import DisplayUnits, number


@dataclass(frozen=True)
class Column:
    """``source`` column of a DataFrame (SI) shown as ``name`` [unit of ``kind``]; ``kind`` is a
    unit kind of :mod:`.units` ("percent" takes a fraction), "int", "text" or "flags"."""

    name: str
    source: str
    kind: str = "text"
    digits: int = 4
    csv_name: str = ""
    key: str = ""  # a checked number: the cell carries data-key, data-si (the SI value) and data-json
    json: str = ""  # its path in reduction.json below the row's (e.g. "resilient_modulus")

    def head(self, units: DisplayUnits, csv_form: bool = False) -> str:
        name = (self.csv_name or self.name) if csv_form else self.name
        if self.kind in ("text", "int", "flags"):
            return name
        return units.head(name, self.kind)

    def value(self, row, units: DisplayUnits):
        v = row.get(self.source) if isinstance(row, dict) else row[self.source]
        if self.kind == "flags":  # the kinds and channels; the flags table has the details
            flags = v if isinstance(v, (list, tuple)) else ([] if v is None else [str(v)])
            return ", ".join(dict.fromkeys(":".join(p[:2]) if (p := parse_flag(f)) else f for f in flags))
        if self.kind == "text":
            return "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
        if v is None or not math.isfinite(float(v)):
            return None
        if self.kind == "int":
            return int(v)
        return float(units.show(float(v), self.kind))

    def cell(self, row, units: DisplayUnits) -> str:
        v = self.value(row, units)
        if self.kind in ("text", "flags"):
            return escape(v)
        if v is None:
            return "–"
        if self.kind == "strain":  # one format down a column of strains (1.903e-04, 9.749e-05)
            return f"{v:.{self.digits - 1}e}"
        return str(v) if self.kind == "int" else number(v, self.digits)


def cycle_columns(data: ReportData) -> list[Column]:
    cols = [Column("repetition", "repetition", "int"), Column("label", "label"),
            Column("σ3", "sigma3 [Pa]", "stress", 4, "sigma3"),
            Column("deviator peak", "deviator peak [Pa]", "stress", 5),
            Column("cyclic deviator", "deviator cyclic [Pa]", "stress", 5, "deviator cyclic"),
            Column("resilient strain", "resilient strain [-]", "strain", 4),
            Column("resilient modulus M_r", "resilient modulus [Pa]", "modulus", 5, "resilient modulus", "M_r",
                   "resilient_modulus"),
            Column("± reading resolution", "resilient modulus resolution [-]", "percent", 2,
                   "resilient modulus resolution"),
            Column("secant modulus", "secant modulus [Pa]", "modulus", 5),
            Column("M_z", "M_z [Pa]", "modulus", 5),
            Column("permanent strain", "permanent strain [-]", "percent", 4)]
    if data.comparison is not None:
        cols += [Column("true M_r", "truth resilient modulus [Pa]", "modulus", 5, "truth resilient modulus",
                        "true M_r", "truth/resilient_modulus"),
                 Column("M_r error", "relative error resilient modulus [Pa]", "percent", 3,
                        "resilient modulus relative error", "M_r error", "relative_error/resilient_modulus")]
    return cols + [Column("cycle", "cycle number", "int"), Column("flags", "flags", "flags")]


def cycle_rows(data: ReportData) -> list[dict]:
    """One dict per recorded cycle: the reduction's cycle columns (+ truth), SI.  Made once per
    reduction and comparison of ``data`` (the page, the CSV and the summary read the same rows;
    nothing changes them)."""
    kept = data.__dict__.get("_cycle_rows")
    if kept is not None and kept[0] is data.reduction and kept[1] is data.comparison:
        return kept[2]
    rows = _cycle_rows(data)
    data.__dict__["_cycle_rows"] = (data.reduction, data.comparison, rows)
    return rows


def _cycle_rows(data: ReportData) -> list[dict]:
    red = data.reduction
    if red is None or red.cycles.empty:
        return []
    rows = red.cycles.to_dict("records")
    truth = {}
    if data.comparison is not None:
        truth = {int(r["cycle"]): r for r in data.comparison.cycles.to_dict("records")}
    for r in rows:
        t = truth.get(int(r["cycle"]), {})
        r["truth resilient modulus [Pa]"] = t.get("truth resilient modulus [Pa]", math.nan)
        r["relative error resilient modulus [Pa]"] = t.get("relative error resilient modulus [Pa]", math.nan)
        r["cycle number"] = int(r["cycle"]) + 1
    return rows


HISTORY_COLUMNS = [
    Column("repetition", "repetition", "int"), Column("label", "label"),
    Column("height", "height [m]", "length", 6), Column("volume", "volume [m^3]", "volume", 6),
    Column("permanent strain", "permanent strain [-]", "percent", 4),
    Column("volumetric strain", "volumetric strain [-]", "percent", 4),
    Column("dry unit weight", "dry unit weight [N/m^3]", "unit weight", 5),
    Column("degree of saturation", "degree of saturation [-]", "percent", 4),
]
LEVEL_COLUMNS = [
    Column("σ3", "sigma3 [Pa]", "stress", 4, "sigma3"), Column("cycles", "cycles", "int"),
    Column("cyclic deviator", "deviator cyclic [Pa]", "stress", 5, "deviator cyclic"),
    Column("resilient modulus M_r", "resilient modulus [Pa]", "modulus", 5, "resilient modulus"),
    Column("secant modulus", "secant modulus [Pa]", "modulus", 5), Column("M_z", "M_z [Pa]", "modulus", 5),
    Column("permanent strain", "permanent strain [-]", "percent", 4),
]
SEQUENCE_COLUMNS = [
    Column("sequence", "sequence", "int"), Column("cycles", "cycles", "int"),
    Column("σ3", "sigma3 [Pa]", "stress", 4, "sigma3"),
    Column("cyclic deviator", "deviator cyclic [Pa]", "stress", 4, "deviator cyclic"),
    Column("contact deviator", "deviator rest [Pa]", "stress", 4, "deviator rest"),
    Column("resilient strain", "resilient strain [-]", "strain", 4),
    Column("resilient modulus M_r", "resilient modulus [Pa]", "modulus", 5, "resilient modulus", "T307 M_r",
           "resilient_modulus"),
    Column("M_r standard deviation", "resilient modulus std [Pa]", "modulus", 3, "resilient modulus std"),
    Column("± reading resolution", "resilient modulus resolution [-]", "percent", 2, "resilient modulus resolution"),
]


def html_table(rows: list[dict], columns: list[Column], units: DisplayUnits, css: str = "data",
               key_row=None, json_row=None) -> str:
    """An HTML table; cells of checked columns carry ``data-key`` (``key:`` + ``key_row(row)``),
    ``data-si`` and, with ``json_row(row)`` (the row's path in reduction.json), ``data-json``."""
    head = "".join(f"<th>{escape(c.head(units))}</th>" for c in columns)
    body = []
    for i, row in enumerate(rows):
        cells = []
        for c in columns:
            attrs = ""
            if c.key:
                v = row.get(c.source)
                si = repr(float(v)) if v is not None and math.isfinite(float(v)) else ""
                suffix = key_row(row) if key_row else str(i)
                attrs = f' data-key="{c.key}:{suffix}" data-si="{si}" data-kind="{c.kind}" data-digits="{c.digits}"'
                if json_row is not None and c.json:
                    attrs += f' data-json="{json_row(row)}/{c.json}"'
            numeric = c.kind not in ("text", "flags")
            cls = ' class="num"' if numeric else ""
            cells.append(f"<td{cls}{attrs}>{c.cell(row, units)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table class="{css}"><thead><tr>{head}</tr></thead><tbody>' + "\n".join(body)
            + "</tbody></table>")


def csv_bytes(rows: list[dict], columns: list[Column], units: DisplayUnits) -> bytes:
    """A CSV for people: the columns in the report's units (headers say which), full precision."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow([c.head(units, csv_form=True) for c in columns])
    for row in rows:
        vals = []
        for c in columns:
            v = c.value(row, units)
            vals.append("" if v is None else (repr(v) if isinstance(v, float) else v))
        w.writerow(vals)
    return out.getvalue().encode()


def frame_rows(df: pd.DataFrame | None) -> list[dict]:
    return [] if df is None or df.empty else df.to_dict("records")


# --------------------------------------------------------------------------- events and flags
_STRESS_KEYS = ("sigma", "dsigma", "deviator", "u_a", "u_w")


def event_rows(record, units: DisplayUnits) -> tuple[list[str], list[list]]:
    """Header and rows of the events, their stresses in the report's units, strains in %."""
    keys: list[str] = []
    for ev in record.events:
        for k in ev.values:
            if k not in keys:
                keys.append(k)

    def head(k):
        if k.startswith(_STRESS_KEYS):
            return units.head(k, "stress")
        if k.startswith("eps"):
            return f"{k} [%]"
        return k

    header = ["kind", "time [s]", "repetition"] + [head(k) for k in keys] + ["detail"]
    rows = []
    for ev in record.events:
        row = [ev.kind, "" if ev.time is None else ev.time, "" if ev.step is None else ev.step]
        for k in keys:
            v = ev.values.get(k)
            if isinstance(v, bool) or v is None or isinstance(v, str):
                row.append("" if v is None else v)
            elif k.startswith(_STRESS_KEYS):
                row.append(float(units.show(float(v), "stress")))
            elif k.startswith("eps"):
                row.append(100.0 * float(v))
            else:
                row.append(v)
        row.append(ev.detail)
        rows.append(row)
    return header, rows


def events_csv(record, units: DisplayUnits) -> bytes:
    header, rows = event_rows(record, units)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return out.getvalue().encode()


def events_html(record, units: DisplayUnits, limit: int = 30) -> str:
    """The events (all when few; else a count by kind and the first ``limit``)."""
    header, rows = event_rows(record, units)
    if not rows:
        return "<p>No events were recorded.</p>"
    parts = []
    if len(rows) > limit:
        counts: dict[str, int] = {}
        for r in rows:
            counts[r[0]] = counts.get(r[0], 0) + 1
        parts.append("<p>" + escape(f"{len(rows)} events: " + ", ".join(f"{n} {k}" for k, n in counts.items())
                                    + f"; the first {limit} below, all of them in events.csv.") + "</p>")
        rows = rows[:limit]

    def cell(v):
        if isinstance(v, float):
            return f'<td class="num">{number(v, 5)}</td>'
        return f"<td>{escape(str(v))}</td>"

    body = "\n".join("<tr>" + "".join(cell(v) for v in r) + "</tr>" for r in rows)
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    parts.append(f'<table class="data"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>')
    return "\n".join(parts)


def flag_rows(data: ReportData) -> list[dict]:
    """Every flag of every cycle (record and reduction): cycle, repetition, kind, channel, detail."""
    red = data.reduction
    out = []
    if red is not None and not red.cycles.empty:
        source = zip(red.cycles["cycle"], red.cycles["repetition"], red.cycles["flags"])
    else:
        source = ((i, c.repetition, c.flags) for i, c in enumerate(data.record.cycles))
    for i, rep, flags in source:
        for f in flags:
            parsed = parse_flag(f)
            kind, channel, detail = parsed if parsed else ("flag", "", f)
            out.append({"cycle": int(i) + 1, "repetition": int(rep), "kind": kind, "channel": channel,
                        "detail": detail})
    return out


FLAG_COLUMNS = [Column("cycle", "cycle", "int"), Column("repetition", "repetition", "int"), Column("kind", "kind"),
                Column("channel", "channel"), Column("detail", "detail")]


# --------------------------------------------------------------------------- terminal summary
def summary_text(data: ReportData) -> str:
    """The per-cycle table ``run`` prints, in the report's units (the page's summary columns)."""
    u = data.units
    rows = cycle_rows(data)
    if not rows:
        return ""
    cols = [c for c in cycle_columns(data) if c.source in (
        "repetition", "sigma3 [Pa]", "deviator cyclic [Pa]", "resilient strain [-]", "resilient modulus [Pa]",
        "resilient modulus resolution [-]", "permanent strain [-]", "flags")]
    heads = [c.head(u) for c in cols]
    cells = [[_plain(c.cell(r, u)) for c in cols] for r in rows]
    widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(heads)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(heads, widths)).rstrip()]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)).rstrip() for r in cells]
    return "\n".join(lines) + "\n"


def _plain(html_text: str) -> str:
    from html import unescape

    return unescape(html_text).replace("–", "-")

