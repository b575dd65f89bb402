"""Plots of a reduction (matplotlib is imported inside each function, as the CLI requires).

Each function takes a :class:`~virtual_lab.reduction.pipeline.Reduction` and returns a
``matplotlib.figure.Figure`` (no pyplot state); ``figures(reduction)`` gives all four:

- ``stress_strain``     the family of dynamic stress-strain curves (loading branches), by σ3
- ``modulus_sigma3``    resilient, secant moduli and M_z against σ3, the Eq 1.1 line K2 + 2 K3 σ3
- ``permanent_strain``  permanent axial strain against repetitions, the 5 % failure line
- ``volume_saturation`` specimen volume, dry unit weight and degree of saturation against repetitions

Axes in kPa, % and cm^3 (SI multiples), repetitions on a log axis when they span a decade.

References
----------
Report 99-1, Figure 5.17 (a fan-shaped family of curves), Figure 1.1 and 5.18 (modulus against
lateral pressure), Ch. IV (progressive failure: height and volume throughout the specimen's life).
"""

from __future__ import annotations

import numpy as np

MAX_CURVES = 24


def _figure(rows=1, cols=1, size=(6.4, 4.4)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _empty(ax, text: str = "no reduced cycle") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)


def _labels(ax, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)


def _log_if_wide(ax, reps):
    r = np.asarray(reps, float)
    r = r[np.isfinite(r) & (r > 0)]
    if r.size and r.max() / r.min() >= 10:
        ax.set_xscale("log")


def stress_strain(red):
    """Loading branches: deviator [kPa] against axial strain [%], coloured by σ3."""
    fig, ax = _figure()
    ax = ax[0, 0]
    cur = red.curves
    if cur.empty:
        _empty(ax)
    else:
        cycles = np.unique(cur["cycle"].to_numpy())
        if cycles.size > MAX_CURVES:
            cycles = cycles[np.unique(np.linspace(0, cycles.size - 1, MAX_CURVES).round().astype(int))]
        s3 = cur.groupby("cycle")["sigma3 [Pa]"].first()
        lo, hi = float(s3.min()), float(s3.max())
        from matplotlib import colormaps

        cmap = colormaps["viridis"]
        seen = set()
        for c in cycles:
            g = cur[cur["cycle"] == c]
            s = float(s3[c])
            colour = cmap(0.5 if hi == lo else (s - lo) / (hi - lo))
            key = round(s / 1e3, 1)
            ax.plot(100 * g["axial strain [-]"], g["deviator [Pa]"] / 1e3, color=colour, lw=1.0,
                    label=f"σ3 = {key:g} kPa" if key not in seen else None)
            seen.add(key)
        ax.legend(fontsize=7)
    _labels(ax, "axial strain [%]", "deviator stress σ1 − σ3 [kPa]", "dynamic stress-strain curves (loading branch)")
    return fig


def modulus_sigma3(red):
    """Moduli [MPa] against σ3 [kPa], with the Eq 1.1 fit."""
    fig, ax = _figure()
    ax = ax[0, 0]
    c = red.cycles[red.cycles["reduced"]] if not red.cycles.empty else red.cycles
    if not c.empty:
        s3 = c["sigma3 [Pa]"] / 1e3
        ax.plot(s3, c["resilient modulus [Pa]"] / 1e6, "o", ms=4, label="resilient modulus")
        ax.plot(s3, c["secant modulus [Pa]"] / 1e6, "s", ms=4, mfc="none", label="secant modulus")
        ax.plot(s3, c["M_z [Pa]"] / 1e6, "^", ms=4, mfc="none", label="M_z = σ1/ε (Table V.2)")
        h = red.hypothesis
        if h.K2 is not None:
            x = np.linspace(0.0, float(c["sigma3 [Pa]"].max()) * 1.05, 50)
            ax.plot(x / 1e3, (h.K2 + 2 * h.K3 * x) / 1e6, "-", lw=1,
                    label=f"Eq 1.1: K2 = {h.K2 / 1e6:.4g} MPa, K3 = {h.K3:.4g}")
        ax.legend(fontsize=7)
    else:
        _empty(ax)
    _labels(ax, "confining pressure σ3 [kPa]", "modulus [MPa]", "modulus against confining pressure")
    return fig


def permanent_strain(red):
    """Permanent axial strain [%] against repetitions (dial readings), failure criterion."""
    fig, ax = _figure()
    ax = ax[0, 0]
    h = red.history
    if not h.empty and np.isfinite(h["permanent strain [-]"]).any():
        ax.plot(h["repetition"], 100 * h["permanent strain [-]"], "o-", ms=3, label="dial readings")
        _log_if_wide(ax, h["repetition"])
    else:
        _empty(ax, "no dial readings")
    crit = red.failure["criterion [-]"]
    ax.axhline(100 * crit, color="r", lw=0.8, ls="--", label=f"arbitrary failure ({100 * crit:g} %)")
    ax.legend(fontsize=7)
    _labels(ax, "repetitions", "permanent axial strain [%]", "permanent strain against repetitions")
    return fig


def volume_saturation(red):
    """Volume [cm^3], dry unit weight [kN/m^3] and degree of saturation [%] against repetitions."""
    fig, axes = _figure(3, 1, size=(6.4, 7.0))
    h = red.history
    specs = [("volume [m^3]", 1e6, "volume [cm³]"), ("dry unit weight [N/m^3]", 1e-3, "dry unit weight [kN/m³]"),
             ("degree of saturation [-]", 100.0, "degree of saturation [%]")]
    for ax, (col, f, label) in zip(axes[:, 0], specs):
        if not h.empty and np.isfinite(h[col]).any():
            ax.plot(h["repetition"], h[col] * f, "o-", ms=3)
            _log_if_wide(ax, h["repetition"])
        else:
            _empty(ax, "not computed (see the notes)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("repetitions")
    axes[0, 0].set_title("volume, unit weight and saturation against repetitions")
    return fig


def figures(red) -> dict:
    """All plots: file name -> Figure."""
    return {"stress_strain.png": stress_strain(red), "modulus_sigma3.png": modulus_sigma3(red),
            "permanent_strain.png": permanent_strain(red), "volume_saturation.png": volume_saturation(red)}
