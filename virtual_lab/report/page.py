"""The report page: one self-contained HTML file (figures as SVG data URIs, tables as HTML, the
style sheet inline; no script, nothing fetched from the network).

Sections, in reading order: the headline (what the test showed, how far to trust it), the plots
of this kind of test, the recorded cycles, the stress-strain loops and oscillograph strips, the
other tables, flags and events, what was run (protocol text, rig and its changes, seed,
fidelity, versions, date), and the files beside the page.

Headline numbers carry ``data-key``, ``data-si`` (the SI value, ``repr``) and ``data-json`` (its
path in ``reduction/reduction.json``) so that a test can check the page against the JSON.
"""

from __future__ import annotations

import base64
from html import escape

import numpy as np

from . import figures, tables
from .content import ReportData, compare_rig, finite, report_versions, run_date
from .strip import strips
from .units import number

STYLE = """
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; color: #1d1d1f; margin: 0; background: #f6f6f4; }
main { max-width: 1160px; margin: 0 auto; padding: 18px 24px 40px; background: #ffffff; }
h1 { font-size: 1.55em; margin: 0.2em 0 0.1em; }
h2 { font-size: 1.2em; margin: 1.6em 0 0.5em; border-bottom: 1px solid #d8d8d8; padding-bottom: 0.2em; }
h3 { font-size: 1.0em; margin: 1.1em 0 0.4em; }
p, li { line-height: 1.45; }
.sub { color: #555555; margin: 0 0 0.8em; }
.headline { display: flex; flex-wrap: wrap; gap: 12px; margin: 12px 0; }
.card { border: 1px solid #d0d7de; border-radius: 6px; padding: 8px 12px; min-width: 200px; background: #fbfcfd; }
.card .what { font-size: 0.85em; color: #555555; }
.card .value { font-size: 1.35em; font-weight: bold; }
.card .more { font-size: 0.8em; color: #555555; }
.trust { border-left: 4px solid #e69f00; background: #fffaf0; padding: 6px 14px; }
table.data { border-collapse: collapse; font-size: 0.85em; margin: 6px 0 12px; }
table.data th, table.data td { border: 1px solid #d8d8d8; padding: 3px 7px; vertical-align: top; }
table.data th { background: #f0f2f4; text-align: left; }
table.data td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.data tbody tr:nth-child(even) { background: #fafafa; }
.scroll { overflow-x: auto; }
figure { margin: 14px 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #e4e4e4; }
figcaption { font-size: 0.88em; color: #333333; margin-top: 4px; max-width: 1100px; }
pre { background: #f6f8fa; border: 1px solid #e1e4e8; padding: 8px 10px; font-size: 0.8em; white-space: pre-wrap; }
.explain { font-size: 0.88em; background: #f7f3ee; border-left: 4px solid #8a3b12; padding: 6px 12px; }
.flagged { color: #9b1c1c; }
code { background: #f3f3f3; padding: 0 3px; }
"""


def figure_html(fig, alt: str, caption: str, uid: str) -> str:
    """A figure as an ``<img>`` with an SVG data URI and its caption."""
    svg = fig.svg(uid)
    data = base64.b64encode(svg.encode()).decode()
    return (f'<figure><img src="data:image/svg+xml;base64,{data}" width="{fig.width:.0f}" '
            f'height="{fig.height:.0f}" alt="{escape(alt)}"><figcaption>{caption}</figcaption></figure>')


def _headline(what: str, value_html: str, more: str = "") -> str:
    more = f'<div class="more">{more}</div>' if more else ""
    return f'<div class="card"><div class="what">{escape(what)}</div><div class="value">{value_html}</div>{more}</div>'


def _number_span(value_si, kind: str, key: str, json_path: str, data: ReportData, digits: int = 4) -> str:
    """A headline number in display units with its SI value and JSON path for the tests."""
    u = data.units
    if not finite(value_si):
        return "–"
    shown = number(u.show(float(value_si), kind), digits) if kind not in ("", "int") else number(value_si, digits)
    unit = f" {u.label(kind)}" if kind not in ("", "int") else ""
    return (f'<span class="number" data-key="{key}" data-si="{float(value_si)!r}" data-kind="{kind}" '
            f'data-json="{json_path}" data-digits="{digits}">{shown}</span>{unit}')


# --------------------------------------------------------------------------- headline
def headline_html(data: ReportData) -> str:
    red, u = data.reduction, data.units
    cards = []
    if data.factorial is not None and not data.factorial.empty:
        df = data.factorial
        counts: dict[str, int] = {}
        for ev in data.record.events:
            counts[ev.kind] = counts.get(ev.kind, 0) + 1
        sets = df.groupby("factorial")["set"].nunique()
        cards.append(_headline(
            "factorial curves", f"{int(sets.sum())} curves",
            escape(f"{len(sets)} factorials; events: " + (", ".join(f"{n} {k}" for k, n in counts.items()) or "none"))))
    if red is None:
        return '<div class="headline">' + "".join(cards) + "</div>" if cards else ""
    cyc = data.reduced_cycles
    k = data.kinds
    if not cyc.empty and (k.repetitive or not (k.stepdown or k.t307)):
        first, last = cyc.iloc[0], cyc.iloc[-1]
        i0, i1 = int(first["cycle"]), int(last["cycle"])
        if i0 != i1:
            change = (last["resilient modulus [Pa]"] / first["resilient modulus [Pa]"] - 1.0)
            cards.append(_headline(
                "resilient modulus, first → last recorded cycle",
                _number_span(first["resilient modulus [Pa]"], "modulus", "M_r first", f"cycles/{i0}/resilient_modulus",
                             data) + " → " +
                _number_span(last["resilient modulus [Pa]"], "modulus", "M_r last", f"cycles/{i1}/resilient_modulus",
                             data),
                f"repetition {int(first['repetition'])} → {int(last['repetition'])}; change {100 * change:+.2f} %"))
        else:
            cards.append(_headline("resilient modulus", _number_span(
                first["resilient modulus [Pa]"], "modulus", "M_r first", f"cycles/{i0}/resilient_modulus", data),
                f"repetition {int(first['repetition'])}"))
    f = red.failure
    if data.kinds.repetitive and finite(f.get("max permanent strain [-]")):
        verdict = (f"reached at repetition {f['repetition']:.6g}" if f["failed"] else "not reached")
        cards.append(_headline(
            "largest permanent strain (dial)",
            _number_span(f["max permanent strain [-]"], "percent", "permanent strain max",
                         "failure/max permanent strain [-]", data),
            f"arbitrary failure at {100 * f['criterion [-]']:g} %: {verdict}"))
    h = red.hypothesis
    if data.kinds.stepdown or h.K2 is not None:
        if h.K2 is not None:
            k1 = "not identifiable" if h.K1 is None else f"K1 = {h.K1:.4g}"
            cards.append(_headline(
                f"Eq 1.1 fit ({h.levels} σ3 levels, {h.modulus} modulus)",
                "K2 = " + _number_span(h.K2, "modulus", "K2", "fits/eq_1_1/K2 [Pa]", data)
                + ", K3 = " + _number_span(h.K3, "", "K3", "fits/eq_1_1/K3 [-]", data),
                f"{k1}; rms {u.text(h.rms, 'modulus', 3)}"))
        else:
            cards.append(_headline("Eq 1.1 fit", "not fitted", escape("; ".join(h.notes))))
    seq = red.sequences
    if k.t307 and not seq.empty and np.isfinite(seq["resilient modulus [Pa]"]).any():
        lo, hi = int(seq["resilient modulus [Pa]"].idxmin()), int(seq["resilient modulus [Pa]"].idxmax())
        cards.append(_headline(
            "AASHTO T 307 resilient modulus, lowest → highest sequence",
            _number_span(seq.loc[lo, "resilient modulus [Pa]"], "modulus", "T307 M_r min",
                         f"sequences/{lo}/resilient_modulus", data) + " → " +
            _number_span(seq.loc[hi, "resilient modulus [Pa]"], "modulus", "T307 M_r max",
                         f"sequences/{hi}/resilient_modulus", data),
            f"sequence {int(seq.loc[lo, 'sequence'])} (σ3 {u.text(seq.loc[lo, 'sigma3 [Pa]'], 'stress')}) → "
            f"sequence {int(seq.loc[hi, 'sequence'])} (σ3 {u.text(seq.loc[hi, 'sigma3 [Pa]'], 'stress')})"))
    uni = red.universal
    if data.kinds.t307 and uni.k1 is not None:
        r2 = "" if uni.r2 is None else f"R² = {uni.r2:.4f}, "
        cards.append(_headline(
            "universal model M_r = k1 p_a (θ/p_a)^k2 (τ_oct/p_a + 1)^k3",
            "k1 = " + _number_span(uni.k1, "", "k1", "fits/universal/k1 [-]", data)
            + ", k2 = " + _number_span(uni.k2, "", "k2", "fits/universal/k2 [-]", data)
            + ", k3 = " + _number_span(uni.k3, "", "k3", "fits/universal/k3 [-]", data),
            f"{r2}{uni.points} cycles" + ("; " + escape("; ".join(uni.notes)) if uni.notes else "")))
    return '<div class="headline">' + "".join(cards) + "</div>"


def trust_html(data: ReportData) -> str:
    """How far the numbers can be trusted: reading resolution, truth, flags, notes."""
    red = data.reduction
    items = []
    if red is not None and not red.cycles.empty:
        n = len(red.cycles)
        ok = int(red.cycles["reduced"].sum())
        items.append(f"{ok} of {n} recorded cycles reduced.")
        b = red.cycles["resilient modulus resolution [-]"].to_numpy(float)
        b = b[np.isfinite(b)]
        if b.size:
            tol = red.config.resolution_tolerance
            items.append(f"The reading resolution alone can move a cycle's resilient modulus by up to "
                         f"±{100 * b.max():.3g} % (median ±{100 * float(np.median(b)):.3g} %; the reduction flags "
                         f"cycles above ±{100 * tol:g} %).")
    if data.comparison is not None:
        s = data.comparison.summary
        parts = [f"{k.replace('_', ' ')} {number(100 * v, 3)} %" for k, v in s.items()
                 if v is not None and k in ("resilient_modulus", "resilient_strain", "deviator_cyclic",
                                            "permanent_strain", "secant_modulus")]
        if parts:
            items.append("Synthetic record: largest |reduced − true| / true over the reduced cycles: "
                         + ", ".join(parts) + ".")
    flags = tables.flag_rows(data)
    if flags:
        kinds: dict[str, int] = {}
        for fl in flags:
            kinds[fl["kind"]] = kinds.get(fl["kind"], 0) + 1
        items.append('<span class="flagged">' + escape(f"{len(flags)} flags: " + ", ".join(
            f"{n} {k}" for k, n in kinds.items())) + "</span> (listed under Flags and events).")
    else:
        items.append("No cycle carries a flag.")
    if data.reduction_error:
        items.append('<span class="flagged">' + escape(data.reduction_error) + "</span>")
    notes = list(red.notes) if red is not None else []
    if notes:
        items.append("Reduction notes: " + escape("; ".join(notes)) + ".")
    return '<div class="trust"><ul>' + "".join(f"<li>{x}</li>" for x in items) + "</ul></div>"


# --------------------------------------------------------------------------- sections
def _levels_table(data: ReportData) -> str:
    return tables.html_table(tables.frame_rows(data.reduction.levels), tables.LEVEL_COLUMNS, data.units,
                        key_row=lambda r: f"{r['sigma3 [Pa]']:.6g}")


def _sequences_table(data: ReportData) -> str:
    seq = tables.frame_rows(data.reduction.sequences) if data.reduction is not None else []
    if not seq:
        return ""
    return (f"<p>AASHTO T 307 summary: per loading sequence the means of its last {data.reduction.config.last_cycles} "
            "cycles (section 10.3).</p>" + '<div class="scroll">' + tables.html_table(
                seq, tables.SEQUENCE_COLUMNS, data.units, key_row=lambda r: str(int(r["sequence"])),
                json_row=_sequence_path(seq)) + "</div>")


#: the plot sections: (shown for, figure, heading, alt text, caption, table after it)
PLOTS = (
    ("repetitive", figures.repetitions, "Repetitive loading",
     "resilient modulus, permanent strain, volume and saturation against repetitions",
     "Resilient modulus (cyclic deviator over recoverable strain) of every recorded cycle with the bound the reading "
     "resolution puts on it, and the permanent axial strain, specimen volume and degree of saturation from the dial "
     "and burette readings, against repetitions (report 99-1, Ch. IV).", None),
    ("stepdown", figures.moduli_sigma3, "Moduli against confining pressure",
     "moduli against confining pressure with the Eq 1.1 line",
     "Moduli of the recorded cycles at each confining pressure and the line M(σ3) = K2 + 2 K3 σ3 of Eq 1.1 fitted to "
     "them (report 99-1, Eq 1.1, Figures 1.1 and 5.18).", _levels_table),
    ("t307", figures.bulk_stress, "AASHTO T 307", "resilient modulus against bulk stress with the universal model",
     "Resilient modulus of every recorded cycle against the bulk stress θ = σ1 + 2σ3, one colour per confining "
     "pressure, and the universal model (NCHRP 1-28A) along each σ3 (dashed).", _sequences_table),
    ("factorial", figures.factorial_fans, "Factorial curve fans", "curve fans of the factorials",
     "Stress–strain curves of each factorial from the hydrostatic state, by initial confining pressure: the median "
     "over the factorial's parameter sets (modulus, Poisson's ratio, friction) and the range they span (report 99-1, "
     "Figures 4.11–4.13). Recomputed from the protocol's factorial lines.", None),
)


def plots_html(data: ReportData) -> str:
    """The plots that fit the test (:data:`PLOTS`, chosen by :attr:`ReportData.kinds`)."""
    out = []
    for kind, make, heading, alt, caption, table in PLOTS:
        if not getattr(data.kinds, kind):
            continue
        fig = make(data)
        if fig is not None:
            out.append(f"<h3>{heading}</h3>" + figure_html(fig, alt, caption, kind))
            if table is not None:
                out.append(table(data))
    return "\n".join(out) or "<p>No plot fits this record (no reduced cycle and no factorial).</p>"


def _sequence_path(rows: list[dict]):
    index = {int(r["sequence"]): i for i, r in enumerate(rows)}
    return lambda r: f"sequences/{index[int(r['sequence'])]}"


def loops_html(data: ReportData) -> str:
    fig, why = figures.loops(data)
    if fig is None:
        return ""
    synthetic = data.record.truth is not None
    caption = ("The dynamic stress–strain curve of every recorded cycle: the reduced loading branch at the "
               "0.01-s readings (points) with the band the reading resolution allows around it (docs/reduction.md "
               "step 11, at each point's force)")
    caption += ("; the true loop of the synthetic record (loading and unloading, grey) over it." if synthetic
                else ". A real record has no truth; the reduction gives the loading branch only.")
    out = [figure_html(fig, "stress-strain loops of the recorded cycles", caption, "loop")]
    first = next((w for w in why if w), "")
    if first:
        count = sum(1 for w in why if w)
        out.append(f'<div class="explain"><p><b>Why a curve starts with negative strain</b> ({count} of '
                   f"{len(why)} panels). {escape(first)}</p></div>")
    return "\n".join(out)


def strips_html(data: ReportData) -> str:
    rec = data.record
    if not rec.cycles:
        return ""
    idx = [0] if len(rec.cycles) == 1 else [0, len(rec.cycles) - 1]
    fig = strips(rec, idx, data.units.system)
    return figure_html(fig, "oscillograph strips of the first and last recorded cycles",
                       "The first and last recorded cycles as the Visicorder paper shows them (report 99-1, Figure "
                       "4.10): traces as read at the timing lines, their zero lines (dashed), calibrations and the "
                       "shunt-calibration bar of each channel (<code>virtual-lab plot</code> draws any cycle).", "strip")


def run_html(data: ReportData, source: str) -> str:
    """What was run: protocol, rig and its changes, seed, fidelity, versions, date, exit status."""
    rec = data.record
    st = rec.start
    md = st.metadata or {}
    rows = [("run file", escape(source)), ("record source", escape(st.source)),
            ("file written", escape(run_date(source))),
            ("protocol", escape(str(md.get("protocol", "–")))),
            ("test", escape(", ".join(data.kinds.names())) + f" <small>(from {escape(data.kinds.source)})</small>"),
            ("seed", escape(str(st.seed)) if st.seed is not None else "–"),
            ("exit status", escape(f"{rec.stop.exit_status}" + (f": {rec.stop.reason}" if rec.stop.reason else ""))
             if rec.stop is not None else "no stop block (the run did not finish)")]
    models = md.get("models")
    if isinstance(models, dict):
        rows.append(("models", escape("; ".join(f"{k}: {v}" for k, v in models.items()))))
    if st.specimen is not None:
        rows.append(("specimen", escape(f"height {data.units.text(st.specimen.height, 'length')}, diameter "
                                        f"{data.units.text(st.specimen.diameter, 'length')}")))
    rig = compare_rig(st.rig_text, str(md.get("rig", "")))
    rig_cell = escape(rig.name or "–")
    if rig.shipped:
        rig_cell += escape(f" — against the shipped rigs/{rig.shipped}: {rig.note}")
    elif rig.note:
        rig_cell += escape(f" — {rig.note}")
    rows.append(("rig", rig_cell))
    versions = st.software_versions or {}
    rows.append(("software of the run", escape(", ".join(f"{k} {v}" for k, v in versions.items()) or "–")))
    rows.append(("software of the report", escape(", ".join(f"{k} {v}" for k, v in report_versions().items()))))
    out = ['<table class="data">' + "".join(f"<tr><th>{k}</th><td>{v}</td></tr>" for k, v in rows) + "</table>"]
    if rig.changes:
        out.append("<h3>Rig values changed from the shipped file</h3>")
        out.append('<table class="data"><thead><tr><th>entry</th><th>shipped</th><th>this run</th></tr></thead><tbody>'
                   + "".join(f"<tr><td><code>{escape(k)}</code></td><td>{escape(a)}</td><td>{escape(b)}</td></tr>"
                             for k, a, b in rig.changes) + "</tbody></table>")
    if st.fidelity:
        comp = {k.split(".", 1)[1]: v for k, v in st.fidelity.items() if k.startswith("component.")}
        scene = {k.split(".", 1)[1]: v for k, v in st.fidelity.items() if k.startswith("scene.")}
        other = {k: v for k, v in st.fidelity.items() if "." not in k}
        out.append("<h3>Fidelity choices</h3>")
        if comp:
            out.append("<p>Components: " + escape(", ".join(f"{k} {v}" for k, v in comp.items())) + ".</p>")
        if scene:
            out.append("<p>Scene: " + escape("; ".join(f"{k}: {v}" for k, v in scene.items())) + ".</p>")
        if other:
            out.append("<p>" + escape(", ".join(f"{k} = {v}" for k, v in other.items())) + ".</p>")
    out.append("<h3>Protocol text</h3>")
    if st.protocol_text.strip():
        out.append("<p>As written (its values carry their own units).</p><pre>" + escape(st.protocol_text) + "</pre>")
    else:
        out.append("<p>" + escape(data.protocol_error or "none") + "</p>")
    if data.protocol_error and st.protocol_text.strip():
        out.append('<p class="flagged">' + escape(data.protocol_error) + "</p>")
    return "\n".join(out)


def files_html(files: dict[str, str]) -> str:
    """Links to the files beside the page: name -> what it holds."""
    human = [(n, d) for n, d in files.items() if not n.startswith("reduction/")]
    machine = [(n, d) for n, d in files.items() if n.startswith("reduction/")]
    out = []
    if human:
        out.append("<p>Tables for people, in this report's units (units in the headers):</p><ul>"
                   + "".join(f'<li><a href="{escape(n)}">{escape(n)}</a> — {escape(d)}</li>' for n, d in human)
                   + "</ul>")
    if machine:
        out.append("<p>Tables for machines, <b>SI units</b> (Pa, m, N, m³, s; units in the headers and in "
                   "<code>reduction.json</code>), as <code>virtual-lab reduce --format json</code> gives them:</p><ul>"
                   + "".join(f'<li><a href="{escape(n)}">{escape(n)}</a> — {escape(d)}</li>' for n, d in machine)
                   + "</ul>")
    return "\n".join(out)


def page(data: ReportData, source: str, files: dict[str, str]) -> str:
    """The whole page; ``files`` lists the files written beside it (relative name -> description)."""
    u = data.units
    rec = data.record
    name = str((rec.start.metadata or {}).get("protocol", "")) or "record"
    status = rec.stop.exit_status if rec.stop is not None else "unfinished"
    sections = [f"<h1>{escape(name)}: {escape(', '.join(data.kinds.names()))}</h1>",
                f'<p class="sub">{escape(source)} · {len(rec.cycles)} recorded cycles, {len(rec.readings)} readings · '
                f"run {escape(status)} · units: {escape(_units_line(u))}</p>",
                "<h2>What the test showed</h2>", headline_html(data),
                "<h3>How far to trust it</h3>", trust_html(data),
                "<h2>Plots</h2>", plots_html(data)]
    rows = tables.cycle_rows(data)
    if rows:
        sections += ["<h2>Recorded cycles</h2>",
                     "<p>Per recorded cycle: stresses, the resilient modulus and the bound the reading resolution puts "
                     "on it" + (", the truth of the synthetic record and the reduction's error against it" if
                                data.comparison is not None else "") + ".</p>",
                     '<div class="scroll">' + tables.html_table(rows, tables.cycle_columns(data), u,
                                                           key_row=lambda r: str(int(r["cycle"])),
                                                           json_row=lambda r: f"cycles/{int(r['cycle'])}") + "</div>",
                     "<h2>Stress–strain loops</h2>", loops_html(data)]
    if rec.cycles:  # the strips need the record only (a cycle that was not reduced is drawn too)
        sections += ["<h2>Oscillograph strips</h2>", strips_html(data)]
    hist = tables.frame_rows(data.reduction.history) if data.reduction is not None else []
    if hist:
        sections += ["<h2>Readings</h2>", '<div class="scroll">' + tables.html_table(hist, tables.HISTORY_COLUMNS, u) + "</div>"]
    flags = tables.flag_rows(data)
    sections += ["<h2>Flags and events</h2>",
                 ('<div class="scroll">' + tables.html_table(flags, tables.FLAG_COLUMNS, u) + "</div>") if flags
                 else "<p>No cycle carries a flag.</p>",
                 tables.events_html(rec, u),
                 "<h2>What was run</h2>", run_html(data, source),
                 "<h2>Files beside this page</h2>", files_html(files)]
    body = "\n".join(s for s in sections if s)
    return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{escape(name)} — virtual_lab report</title><style>{STYLE}</style></head>"
            f"<body><main>\n{body}\n</main></body></html>\n")


def _units_line(u) -> str:
    kinds = ("stress", "modulus", "length", "volume", "unit weight", "strain")
    return ", ".join(u.label(k) for k in kinds) + ", % (permanent strain, saturation)"

