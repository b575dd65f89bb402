"""The report's figures, chosen by the test (:mod:`.content`), as :class:`~.svg.Figure` s in the
report's unit system.

- :func:`repetitions`  resilient modulus and permanent strain against repetitions (log axis when
  they span a decade), volume and degree of saturation against repetitions (report 99-1, Ch. IV)
- :func:`moduli_sigma3` resilient and secant moduli and M_z against σ3 with the Eq 1.1 line
  M = K2 + 2 K3 σ3 (report 99-1, Eq 1.1, Figures 1.1 and 5.18)
- :func:`bulk_stress`   resilient modulus against bulk stress θ by σ3, with the universal model
  (NCHRP 1-28A) along each σ3 (AASHTO T 307)
- :func:`loops`        every recorded cycle's dynamic stress-strain curve: the reduced loading
  branch at the 0.01-s readings, the band its reading resolution allows and, for a synthetic
  record, the true loop (loading and unloading) over it
- :func:`factorial_fans` the curve fans of each factorial: Δσ1 against ε1 by initial σ3, the
  median over the parameter sets and their range (report 99-1, Figures 4.11-4.13)
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from .content import ReportData
from .svg import Figure, colour, data_limits
from .units import number

WIDTH = 1100.0  # [px] figure width on the page
#: one panel per cycle up to this many recorded cycles; beyond, one panel per label
MAX_CYCLE_PANELS = 24


def _log_if_wide(values) -> bool:
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    return bool(v.size) and v.max() / v.min() >= 10


def _sigma3_groups(cycles: pd.DataFrame, units) -> list[tuple[str, pd.DataFrame]]:
    """Reduced cycles grouped by confining-pressure level (labels in display units)."""
    if cycles.empty:
        return []
    s3 = units.show(cycles["sigma3 [Pa]"].to_numpy(float), "stress")
    key = np.round(s3, 1)
    return [(f"σ3 = {k:g} {units.label('stress')}", cycles[key == k]) for k in np.unique(key[np.isfinite(key)])]


# --------------------------------------------------------------------------- repetitive loading
def repetitions(data: ReportData) -> Figure | None:
    red, u = data.reduction, data.units
    if red is None:
        return None
    cyc = data.reduced_cycles
    hist = red.history
    fig = Figure(WIDTH, 330.0, cols=2)
    reps_all = np.concatenate([cyc["repetition"].to_numpy(float) if not cyc.empty else np.zeros(0),
                               hist["repetition"].to_numpy(float) if not hist.empty else np.zeros(0)])
    xlog = _log_if_wide(reps_all)
    xlim = data_limits([reps_all], xlog)  # one repetitions axis for the four panels
    # resilient modulus, with the reading-resolution bound of each cycle and the truth
    p = fig.panel(title="resilient modulus against repetitions", xlabel="repetitions",
                  ylabel=u.head("resilient modulus M_r", "modulus"), xlog=xlog, xlim=xlim, legend="lower left")
    if not cyc.empty:
        n = cyc["repetition"].to_numpy(float)
        m = u.show(cyc["resilient modulus [Pa]"].to_numpy(float), "modulus")
        b = cyc["resilient modulus resolution [-]"].to_numpy(float)
        b = np.where(np.isfinite(b), b, 0.0)
        p.errorbars(n, m, m * (1 - b), m * (1 + b), color="#9aa9b8")
        p.line(n, m, color=colour(0), width=1.2)
        p.markers(n, m, color=colour(0), label="reduced (bar: reading resolution)")
        if data.comparison is not None:
            t = data.comparison.cycles.set_index("cycle").loc[cyc["cycle"], "truth resilient modulus [Pa]"]
            p.markers(n, u.show(t.to_numpy(float), "modulus"), color=colour(1), shape="square", size=3.4,
                      filled=False, label="truth")
    else:
        p.note("no reduced cycle", "upper right")
    # permanent strain from the dial readings
    p = fig.panel(title="permanent strain against repetitions", xlabel="repetitions",
                  ylabel="permanent axial strain [%]", xlog=xlog, xlim=xlim, legend="upper left")
    crit = 100 * red.failure["criterion [-]"]
    if not hist.empty and np.isfinite(hist["permanent strain [-]"]).any():
        eps = 100 * hist["permanent strain [-]"].to_numpy(float)
        p.line(hist["repetition"], eps, color=colour(0), width=1.4)
        p.markers(hist["repetition"], eps, color=colour(0), size=2.8, label="dial readings")
        top = float(np.nanmax(eps))
        if top >= 0.5 * crit:
            p.hline(crit, color="#b22222", label=f"arbitrary failure ({crit:g} %)")
        else:
            p.note(f"the {crit:g} % failure strain is off the scale: largest {top:.3g} %", "lower right")
    else:
        p.note("no dial readings", "upper right")
    # volume and degree of saturation from the burette
    for col, kind, scale, title, ylabel in (
            ("volume [m^3]", "volume", None, "specimen volume against repetitions", u.head("volume", "volume")),
            ("degree of saturation [-]", None, 100.0, "degree of saturation against repetitions",
             "degree of saturation [%]")):
        p = fig.panel(title=title, xlabel="repetitions", ylabel=ylabel, xlog=xlog, xlim=xlim, legend=None)
        if not hist.empty and np.isfinite(hist[col]).any():
            y = hist[col].to_numpy(float)
            y = u.show(y, kind) if kind else scale * y
            p.line(hist["repetition"], y, color=colour(2), width=1.4)
            p.markers(hist["repetition"], y, color=colour(2), size=2.8)
        else:
            p.note("not computed (see the notes)", "upper right")
    return fig


# --------------------------------------------------------------------------- step-down: Eq 1.1
def _one_panel(height: float, **options):
    """A figure of one panel, 62 % of the page's figure width."""
    fig = Figure(WIDTH * 0.62, height, cols=1)
    return fig, fig.panel(legend="upper left", **options)


def moduli_sigma3(data: ReportData) -> Figure | None:
    cyc, u = data.reduced_cycles, data.units
    if cyc.empty:
        return None
    s3 = u.show(cyc["sigma3 [Pa]"].to_numpy(float), "stress")
    fig, p = _one_panel(380.0, title="moduli against confining pressure (Eq 1.1)",
                        xlabel=u.head("confining pressure σ3", "stress"), ylabel=u.head("modulus", "modulus"))
    for i, (col, name, shape) in enumerate((("resilient modulus [Pa]", "resilient modulus M_r", "circle"),
                                            ("secant modulus [Pa]", "secant modulus", "square"),
                                            ("M_z [Pa]", "M_z = σ1/ε (Table V.2)", "triangle"))):
        p.markers(s3, u.show(cyc[col].to_numpy(float), "modulus"), color=colour(i), shape=shape,
                  filled=i == 0, label=name)
    h = data.reduction.hypothesis
    p.include_x = (0.0,)
    if h.K2 is not None:
        x = np.linspace(0.0, float(cyc["sigma3 [Pa]"].max()) * 1.05, 40)
        p.line(u.show(x, "stress"), u.show(h.K2 + 2 * h.K3 * x, "modulus"), color="#333333", width=1.2, dash="6,3",
               label=f"Eq 1.1 fit to the {h.modulus} modulus: K2 = {u.text(h.K2, 'modulus')}, K3 = {h.K3:.4g}")
    else:
        p.note("Eq 1.1 not fitted: " + "; ".join(h.notes), "lower right")
    return fig


# --------------------------------------------------------------------------- AASHTO T 307
def bulk_stress(data: ReportData) -> Figure | None:
    """Resilient modulus against θ by σ3 level; the universal model along each level."""
    groups = _sigma3_groups(data.reduced_cycles, data.units)
    if not groups:
        return None
    u, uni = data.units, data.reduction.universal
    fig, p = _one_panel(400.0, title="resilient modulus against bulk stress (AASHTO T 307)",
                        xlabel=u.head("bulk stress θ", "stress"), ylabel=u.head("resilient modulus M_r", "modulus"))
    for i, (label, g) in enumerate(groups):
        th = u.show(g["bulk stress [Pa]"].to_numpy(float), "stress")
        p.markers(th, u.show(g["resilient modulus [Pa]"].to_numpy(float), "modulus"), color=colour(i), size=3.0,
                  label=label)
        if uni.k1 is not None:
            # the model along this σ3: θ = 3σ3 + q, τ_oct = (√2/3) q over the level's deviators
            s3 = float(g["sigma3 [Pa]"].mean())
            q = np.linspace(float(g["deviator peak [Pa]"].min()) * 0.9, float(g["deviator peak [Pa]"].max()) * 1.1, 30)
            p.line(u.show(3 * s3 + q, "stress"), u.show(uni.predict(3 * s3 + q, math.sqrt(2) / 3 * q), "modulus"),
                   color=colour(i), width=1.1, dash="5,3")
    if uni.k1 is not None:
        fmt = (lambda v: "0 (fixed)" if v is None else f"{v:.4g}")
        p.note(f"universal model (dashed): k1 = {uni.k1:.4g}, k2 = {fmt(uni.k2)}, k3 = {fmt(uni.k3)}"
               + (f", R² = {uni.r2:.4f}" if uni.r2 is not None else ""), "lower right")
    return fig


# --------------------------------------------------------------------------- loops
def resolution_band(row: Mapping, curve: pd.DataFrame, reduction, load_sensitivity: float,
                    deflection_sensitivity: float, strain_height: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Half-widths (δq [Pa], δε [-]) of the band the reading resolution allows at each point of a
    reduced loading branch: the reduction's worst-case bound (docs/reduction.md step 11,
    ``virtual_lab.reduction.cycle.resolution_bound``: a reading within ±step/2, a difference from
    the rest level within ±step) evaluated at each point's force instead of the peak's:

        δF = q_L / s_L + F_c min(1, δv / v_b),   δv = q_D / (s_D Δt)   (velocity friction model)
        δq = δF / A,   δε = [q_D / s_D + (δ_c'(F) + δ_c'(F_rest)) δF / 2] / H

    with the reading steps q_L, q_D [m of paper] the reduction found, the sensitivities s_L, s_D
    [m of paper per N, per m], the static compliance slope δ_c' [m/N], the section A [m²] and
    the strain height H [m].  At the peak, δε / ε_r is the cycle's resilient-strain bound."""
    qL = float(row.get("load reading step [m]", math.nan))
    qD = float(row.get("deflection reading step [m]", math.nan))
    n = len(curve)
    if not (qL > 0 or qD > 0) or not (load_sensitivity > 0 and deflection_sensitivity > 0):
        return np.zeros(n), np.zeros(n)
    cfg, cell, comp = reduction.config, reduction.cell, reduction.compliance
    sL, sD = load_sensitivity, deflection_sensitivity
    if cfg.shunt == "rescale":
        for ratio, which in ((row.get("load shunt ratio [-]"), "L"), (row.get("deflection shunt ratio [-]"), "D")):
            if ratio is not None and math.isfinite(ratio):
                sL, sD = (sL * ratio, sD) if which == "L" else (sL, sD * ratio)
    dF = qL / sL if qL > 0 else 0.0
    if cfg.friction_model == "velocity" and qD > 0 and dt > 0:
        friction = cell.friction + cell.friction_per_pressure * max(float(row["sigma3 [Pa]"]), 0.0)
        dF += abs(friction) * min(1.0, qD / sD / dt / cell.friction_velocity_band)
    F = curve["deviator force [N]"].to_numpy(float)
    F_rest = float(row["deviator force rest [N]"])
    slope = comp.slope_at(F) + float(comp.slope_at(np.asarray(F_rest)))
    d_head = qD / sD if qD > 0 else 0.0
    return np.full(n, dF / float(row["area [m^2]"])), (d_head + slope * dF / 2.0) / strain_height


def _first_truth_points(data: ReportData) -> dict[int, tuple[float, float]]:
    """Cycle -> (time [s], truth axial strain [-]) of its first row in the comparison's curves
    (one pass over the table, instead of a mask of the whole table for every cycle)."""
    if data.comparison is None:
        return {}
    tcv = data.comparison.curves
    if tcv.empty:
        return {}
    cycles, first = np.unique(tcv["cycle"].to_numpy(), return_index=True)
    time, strain = tcv["time [s]"].to_numpy(), tcv["truth axial strain [-]"].to_numpy()
    return {int(c): (time[k], strain[k]) for c, k in zip(cycles, first)}


def _true_loop(data: ReportData, i: int, curve: pd.DataFrame, first: dict[int, tuple[float, float]] | None = None):
    """The true loop of cycle ``i``: deviator [Pa] and strain [-] from the same rest reference as
    the reduced strain (the comparison's truth at the branch's first point), or None.
    ``first``: :func:`_first_truth_points` of ``data``, if already made."""
    rec = data.record
    if rec.truth is None or i not in rec.truth.cycles:
        return None
    tc = rec.truth.cycles[i]
    t = np.asarray(rec.cycles[i].time, float)
    q = tc.sigma1 - tc.sigma3
    e = np.asarray(tc.eps1, float)
    ref = None
    if data.comparison is not None and not curve.empty:
        point = (first if first is not None else _first_truth_points(data)).get(i)
        if point is not None:
            k = int(np.searchsorted(t, float(point[0])))
            ref = float(e[min(k, e.size - 1)] - point[1])
    if ref is None:
        start = float(curve["time [s]"].iloc[0]) if not curve.empty else t[0]
        before = e[t <= start]
        ref = float(np.median(before)) if before.size else float(e[0])
    return q, e - ref


def loops(data: ReportData) -> tuple[Figure | None, list[str]]:
    """Every recorded cycle's loop (one panel per cycle, or per label beyond
    ``MAX_CYCLE_PANELS``); also returns, per panel, the sentence explaining a loading branch that
    starts with negative strain (empty when it does not)."""
    red, u, rec = data.reduction, data.units, data.record
    if red is None or not rec.cycles:
        return None, []
    cyc, cur = red.cycles, red.curves
    by_cycle = {int(k): g for k, g in cur.groupby("cycle")} if not cur.empty else {}
    cycle_rows = cyc.to_dict("records")  # plain values, one dict per cycle (not a Series each)
    sens = {ch.quantity: ch.calibration.sensitivity for ch in rec.channels.values()}
    H0 = rec.start.specimen.height if rec.start.specimen is not None else math.nan
    n = len(rec.cycles)
    if n <= MAX_CYCLE_PANELS:
        groups = [(f"cycle {i + 1} · repetition {rec.cycles[i].repetition}", [i]) for i in range(n)]
    else:
        labels: dict[str, list[int]] = {}
        for i, c in enumerate(rec.cycles):
            labels.setdefault(c.label or f"repetition {c.repetition}", []).append(i)
        groups = [(f"{lab} ({len(ix)} cycles)", ix) for lab, ix in labels.items()]
    cols = 4 if len(groups) > 6 else min(3, len(groups))
    fig = Figure(WIDTH, 270.0, cols=cols)
    stress_u = u.label("stress")
    explanations = []
    first = _first_truth_points(data)
    for g, (title, idx) in enumerate(groups):
        p = fig.panel(title=title, xlabel="axial strain [%]", ylabel=u.head("deviator q", "stress"), legend=None)
        why = ""
        for j, i in enumerate(idx):
            c = by_cycle.get(i)
            row = cycle_rows[i]
            col = colour(0) if len(idx) == 1 else colour(j)
            truth = _true_loop(data, i, c if c is not None else pd.DataFrame(), first)
            if truth is not None:
                p.line(100 * truth[1], u.show(truth[0], "stress"), color="#777777", width=1.0)
            if c is None or c.empty:
                p.note(f"cycle {i + 1} not reduced (see its flags)", "upper left", "#b22222")
                continue
            e = c["axial strain [-]"].to_numpy(float)
            q = c["deviator [Pa]"].to_numpy(float)
            H = H0 if red.config.strain_reference == "initial" else float(row["height [m]"])
            t = np.asarray(rec.cycles[i].time, float)
            dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
            dq, de = resolution_band(row, c, red, sens.get("force", 0.0), sens.get("displacement", 0.0), H, dt)
            if np.any(de > 0):
                p.band(100 * (e + de), 100 * (e - de), u.show(q - dq, "stress"), u.show(q + dq, "stress"),
                       color=col, opacity=0.3)
            p.line(100 * e, u.show(q, "stress"), color=col, width=1.4)
            p.markers(100 * e, u.show(q, "stress"), color=col, size=2.2)
            if not why:
                why = _negative_start(data, i, row, c, red.compliance)
        p.include_x = (0.0,)
        p.include_y = (0.0,)
        if why:
            p.note("negative start: see below", "upper left", "#8a3b12")
        explanations.append(why)
    grey = "grey: the true loop (loading and unloading); " if rec.truth is not None else ""
    fig.footer = (f"{grey}points: the reduced loading branch at the 0.01-s readings; shaded: what the reading "
                  f"resolution alone allows. Deviator in {stress_u}, strain from the rest level before the pulse.")
    return fig, explanations


def _negative_start(data: ReportData, i: int, row, curve: pd.DataFrame, compliance) -> str:
    """Why the loading branch of cycle ``i`` starts with negative strain, with the numbers of its
    first reading below zero; "" when it does not.

    The strain is (head movement − δ_c(F) + δ_c(F_rest)) / H with δ_c the *static* calibration of
    the cell (the concrete cylinder of Ch. V), steepest at its seating end: at low force the
    correction is as large as the head movement itself.  On the fast rise of the pulse each light
    spot lags its signal by its galvanometer's delay 2ζ/ω_n (Eq K3 of the reduction); the
    deflection galvanometer of the 1966 station is the slower one (40 Hz against 100 Hz), so at
    the first 0.01-s reading after the foot the head movement is read further below its value
    than the force, and the correction computed from that force exceeds it.  For a synthetic
    record the truth at that instant shows how far each channel lagged."""
    from ..reduction.calibration import galvanometer_delay

    e = curve["axial strain [-]"].to_numpy(float)
    neg = np.flatnonzero(e[1:] < 0)
    if neg.size == 0:
        return ""
    k = int(neg[0]) + 1
    u, rec = data.units, data.record
    F = curve["deviator force [N]"].to_numpy(float)
    t = curve["time [s]"].to_numpy(float)
    F_rest = float(row["deviator force rest [N]"])
    head = float(curve["head movement [m]"].iloc[k])
    corr = float(compliance.correction(np.asarray([F[k]]), F_rest)[0])
    per = (lambda slope: f"{number(u.show(slope * u.factor('force'), 'length'), 3)} {u.label('length')}/{u.label('force')}")
    slope = float(compliance.slope_at(np.asarray([F[k]]))[0])
    mean_slope = float(compliance.correction(np.asarray([F.max()]), F_rest)[0]) / max(float(F.max()) - F_rest, 1e-300)
    a, b = max(k - 1, 0), min(k + 1, F.size - 1)
    rate = (F[b] - F[a]) / (t[b] - t[a]) if t[b] > t[a] else math.nan
    share = f" ({corr / head:.0%} of it)" if head > 0 else ""
    lags = []
    for role in ("force", "displacement"):
        ch = next((c for c in rec.channels.values() if c.quantity == role), None)
        if ch is not None and ch.galvanometer.natural_frequency:
            delay = galvanometer_delay(ch.galvanometer.natural_frequency, ch.galvanometer.damping)
            lags.append(f"the {ch.name} galvanometer ({ch.galvanometer.natural_frequency:g} Hz) by "
                        f"{1e3 * delay:.1f} ms")
    text = (f"Cycle {i + 1} (repetition {int(row['repetition'])}): {t[k] - t[0]:.2f} s after the foot of the pulse "
            f"the deviator reads {u.text(curve['deviator [Pa]'].iloc[k], 'stress')} and the head has moved "
            f"{u.text(head, 'length', 3)} from rest, but the static cell-compliance correction for that force is "
            f"{u.text(corr, 'length', 3)}{share}, so the specimen strain comes out {100 * e[k]:.2g} %. ")
    if lags:
        text += ("On the fast rise of the pulse (about " + u.text(rate, "force", 3) + "/s at this reading) each light "
                 "spot lags its signal: " + " and ".join(lags) + ". ")
    truth = _truth_at(data, i, t[0], t[k])
    if truth is not None:
        F_true, head_true = truth
        text += (f"The truth at that instant: the head had moved {u.text(head_true, 'length', 3)} (read "
                 f"{head / head_true:.0%} of it) and the force was {u.text(F_true, 'force', 3)} (read "
                 f"{(F[k] - F_rest) / F_true:.0%} of it). " if head_true > 0 and F_true > 0 else "")
    text += (f"The correction is the static (concrete-cylinder) calibration, steepest at its seating end "
             f"({per(slope)} at this force, {per(mean_slope)} on average over the pulse): with the force read less "
             f"short than the head movement, the correction computed from it exceeds the head movement read, and "
             f"the strain of the first reading after the foot comes out negative (the traces are read every "
             f"0.01 s). The reduction's option galvanometer_delay = \"correct\" (reduce "
             f"--galvanometer-delay correct) advances each trace by its galvanometer's delay. The true loop (grey) "
             f"starts at zero strain; the reading-resolution band does not cover the offset, since it is a lag, not "
             f"a reading error.")
    return text


def _truth_at(data: ReportData, i: int, t_foot: float, t_k: float):
    """(true deviator-force rise [N], true head movement [m]) from the foot to ``t_k``, or None."""
    rec = data.record
    if rec.truth is None or i not in rec.truth.cycles:
        return None
    tc = rec.truth.cycles[i]
    t = np.asarray(rec.cycles[i].time, float)
    j0, j = int(np.searchsorted(t, t_foot)), int(np.searchsorted(t, t_k))
    if j >= t.size:
        return None
    return float(tc.force[j] - tc.force[j0]), float(tc.head_movement[j] - tc.head_movement[j0])


# --------------------------------------------------------------------------- factorials
def factorial_fans(data: ReportData) -> Figure | None:
    df, u = data.factorial, data.units
    if df is None or df.empty:
        return None
    names = list(dict.fromkeys(df["factorial"]))
    fig = Figure(WIDTH, 360.0, cols=2 if len(names) > 1 else 1)
    for name in names:
        g = df[df["factorial"] == name]
        sets = int(g["set"].nunique())
        p = fig.panel(title=str(name), xlabel="axial strain ε1 [%]", ylabel=u.head("Δσ1", "stress"), legend="lower right")
        for k, (s3, h) in enumerate(g.groupby("sigma3 start [Pa]")):
            eps = h.pivot(index="dsigma1 [Pa]", columns="set", values="eps1 [-]")
            d = u.show(eps.index.to_numpy(float), "stress")
            vals = 100 * eps.to_numpy(float)
            with np.errstate(all="ignore"):
                ok = np.isfinite(vals).sum(axis=1) > 0
                lo = np.where(ok, np.nanmin(np.where(np.isfinite(vals), vals, np.inf), axis=1), np.nan)
                hi = np.where(ok, np.nanmax(np.where(np.isfinite(vals), vals, -np.inf), axis=1), np.nan)
                med = np.array([np.median(r[np.isfinite(r)]) if np.isfinite(r).any() else np.nan for r in vals])
            col = colour(k)
            if sets > 1:
                p.band(lo[ok], hi[ok], d[ok], d[ok], color=col, opacity=0.16)
            p.line(med, d, color=col, width=1.6, label=f"σ3 = {u.show(s3, 'stress'):.3g} {u.label('stress')}")
        p.note(f"line: median of {sets // max(1, g['sigma3 start [Pa]'].nunique())} parameter sets; band: their range",
               "upper left")
    return fig
