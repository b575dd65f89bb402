"""The DEM knobs of ``virtual-lab study speed-error`` (``--dem``): work–precision of the DEM
specimen's particle count and servo tolerance, against the finest setting of both.

Scene: ``protocols/dem_lattice_surrogate.protocol`` (the fcc packing on the recorded cycles, its
calibrated surrogate between) on the speed-error study's rig (``rigs/tti-1966.toml``, the reader
ideal, the rig knobs at their defaults but ``specimen_points``, :data:`SPECIMEN_POINTS`: a DEM
point costs thousands of steps, and the DEM knobs are what is studied here).

Knobs (:data:`KNOBS`; :data:`DEFAULTS` are the shipped protocol's and the servo's defaults)

``particles``  spheres of the fcc packing, 4·cells³ (``cells=`` of the protocol line)
``tolerance``  the servo's stress error and unbalanced-force ratio (``stress_tol`` and
               ``force_tol``, set together)

A regular lattice deforms affinely: its strains do not depend on the number of cells, so the
particle knob measures the cost of a bigger cell and whatever the servo's criterion lets through
at that size.  The errors are the speed-error study's (:func:`.speed_error.errors_against`):
resilient modulus and loading-branch curve of the recorded cycles against the reference.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from .executors import run_tasks
from .output import StudyOutput

KNOBS = {"particles": (32, 108), "tolerance": (1e-3, 1e-4, 1e-5, 1e-6)}
DEFAULTS = {"particles": 32, "tolerance": 1e-4}
REFERENCE = {"particles": 108, "tolerance": 1e-7}
SPECIMEN_POINTS = 16
_SPECIMEN = "specimen model=dem lattice=fcc cells=2"


def scene_text(config: dict) -> str:
    """The shipped DEM protocol with the configuration's cells and servo tolerance."""
    from .speed_error import ROOT

    cells = round((config["particles"] / 4) ** (1 / 3))
    if 4 * cells**3 != config["particles"]:
        raise InputError("knobs.particles", config["particles"], "4 cells^3 spheres (32, 108, 256, ...)")
    text = (ROOT / "protocols" / "dem_lattice_surrogate.protocol").read_text(encoding="utf-8")
    if _SPECIMEN not in text:  # pragma: no cover - guards the shipped file
        raise InputError("scene", "dem_lattice_surrogate.protocol", f"a protocol with '{_SPECIMEN}'")
    tol = config["tolerance"]
    return text.replace(_SPECIMEN, f"specimen model=dem lattice=fcc cells={cells} stress_tol={tol:g} force_tol={tol:g}")


def _check(name, value):
    ok = {"particles": lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 32 <= v <= 4 * 20**3,
          "tolerance": lambda v: isinstance(v, float) and 1e-9 <= v <= 1e-2}[name]
    if not ok(value):
        raise InputError(f"knobs.{name}", value, {"particles": "4 cells^3 with 2 <= cells <= 20",
                                                  "tolerance": "a float in [1e-9, 1e-2]"}[name])


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True, knobs=None, repeats=1, seed=1,
        reference=None):
    """The DEM part of the speed-error study (module docstring); returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from ..rig.rigfile import load_rig
    from .speed_error import DEFAULTS as RIG_DEFAULTS
    from .speed_error import RIG_FILE, _md, errors_against, front_status, speed_task

    sel = dict(KNOBS) if knobs is None else {k: tuple(v) for k, v in dict(knobs).items()}
    for name, settings in sel.items():
        if name not in KNOBS:
            raise InputError("knobs", name, "one of " + ", ".join(KNOBS))
        if not settings:
            raise InputError(f"knobs.{name}", "[]", "at least one setting")
        for s in settings:
            _check(name, s)
    ref_cfg = dict(reference or REFERENCE)
    if set(ref_cfg) != set(DEFAULTS):
        raise InputError("reference", sorted(ref_cfg), "a configuration of every knob: " + ", ".join(DEFAULTS))
    if isinstance(repeats, bool) or not isinstance(repeats, (int, np.integer)) or repeats < 1:
        raise InputError("repeats", repeats, "an integer >= 1")
    configs = {"reference": ref_cfg, "default": dict(DEFAULTS)}
    points = []
    for name, settings in sel.items():
        for s in settings:
            cfg = {**DEFAULTS, name: s}
            label = "default" if cfg == DEFAULTS else f"{name}={s:g}"
            configs.setdefault(label, cfg)
            points.append((name, s, label))
    rig_cfg = {**RIG_DEFAULTS, "specimen_points": SPECIMEN_POINTS}
    rig_spec = load_rig(RIG_FILE)
    labels = list(configs)
    tasks = [(lab, rig_cfg, rig_spec, scene_text(configs[lab]), int(seed), int(repeats)) for lab in labels]
    t0 = time.perf_counter()
    results = dict(zip(labels, run_tasks(speed_task, tasks, executor=executor, scheduler=scheduler, workers=workers,
                                         desc="speed-error (DEM)", quiet=quiet)))
    elapsed = time.perf_counter() - t0
    ref = results["reference"]
    rows = []
    for lab in labels:
        r = results[lab]
        e_mod, e_cur = errors_against(r, ref)
        rows.append({"point": lab, "particles": configs[lab]["particles"], "tolerance": configs[lab]["tolerance"],
                     "wall time [s]": r["wall"], "cpu time [s]": r["cpu"], "modulus error [-]": e_mod,
                     "curve error [-]": e_cur, "error [-]": max(e_mod, e_cur),
                     "modulus cycle 1 [Pa]": float(r["modulus"][0]) if r["modulus"].size else float("nan")})
    df = pd.DataFrame(rows)
    cand = df[df["point"] != "reference"].reset_index(drop=True)
    wall = front_status(cand, "error [-]")
    cpu = front_status(cand, "error [-]", "cpu time [s]")
    df["pareto (cpu)"] = df["point"].map(dict(zip(cand["point"], cpu["mask"]))).fillna(False).astype(bool)
    with StudyOutput(out_dir) as out:
        out.write_csv("dem_speed_error.csv", df)
        fig, ax = plt.subplots(figsize=(7, 5))
        for name in sel:
            pts = [(float(df.loc[df["point"] == lab, "cpu time [s]"].iloc[0]),
                    max(float(df.loc[df["point"] == lab, "error [-]"].iloc[0]), 1e-16), s) for _, s, lab in points
                   if _ == name]
            xs, ys, ss = zip(*pts)
            ax.plot(xs, ys, marker="o", label=name)
            for x, y, s in pts:
                ax.annotate(f"{s:g}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.plot([cpu["t"]], [cpu["e"]], marker="*", ms=16, color="gold", mec="k", ls="none", label="default")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU time of the scene [s]")
        ax.set_ylabel("error against the reference [-]")
        ax.set_title("DEM knobs (fcc packing, tti-1966 rig with exact traces)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        out.savefig("dem_speed_error.png", fig)
        plt.close(fig)
        lines = ["# Speed against error of the DEM knobs", "",
                 f"Scene: protocols/dem_lattice_surrogate.protocol on rigs/tti-1966.toml (reader ideal, specimen_points "
                 f"{SPECIMEN_POINTS}); reference {ref_cfg}; seed {seed}; best of {repeats} run(s).", "",
                 f"* CPU time: the default ({cpu['t']:.2f} s, {cpu['e']:.2e}) is {'ON' if cpu['on'] else 'NOT on'} the "
                 "front" + ("" if cpu["on"] else ": dominated by " + "; ".join(cpu["dominating"])) + ".",
                 f"* wall time: the default ({wall['t']:.2f} s, {wall['e']:.2e}) is {'ON' if wall['on'] else 'NOT on'} "
                 "the front" + ("" if wall["on"] else ": dominated by " + "; ".join(wall["dominating"])) + ".",
                 "* front (CPU): " + ", ".join(cpu["front"]), "", _md(df), "",
                 f"{len(tasks)} configurations in {elapsed:.1f} s (executor {executor})."]
        out.write_text("summary.md", "\n".join(lines) + "\n")
    return out.files
