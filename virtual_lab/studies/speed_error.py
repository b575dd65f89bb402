"""``virtual-lab study speed-error``: work–precision of every fidelity knob of the rig, against
the full-fidelity reference (DESIGN.md "Scenes and fidelity": the error each shortcut introduces
is measured, never assumed).

Scene
-----
``rigs/tti-1966.toml`` with the reader at ``"ideal"`` (the reduction reads the traces exactly as
written on the paper, at every internal sample: the 0.01-in reading of the rig would hide every
simulation error below one reading step, ~0.3 % of the deflection excursion, and make the errors
jump by whole steps); everything else as the file has it, the balance units' excitation drift
included: it is drawn on a fixed time grid from each unit's own stream
(``hardware.bridge_balance.DRIFT_GRID_STEP``, ``Rig.excitation``), so every point of the study
and the reference see the same drift, whatever their internal rate (``drift=False`` switches it
off, ``drift_rms = 0``, for comparison). The fcc specimen of the 1966 protocols, σ3 = 10 psi, 20
square 30-psi pulses (0.2 s / 1.8 s), cycles 3, 6 (before shakedown), 10, 15 and 20 (after)
recorded — :data:`SCENE_PROTOCOL`.

Knobs (:data:`KNOBS`; :data:`DEFAULTS` are the rig file's settings, a test checks it)
---------------------------------------------------------------------------------
``internal_rate``    ``[rig] internal_rate`` [Hz]: samples per second of a recorded cycle
``specimen_points``  ``[rig] specimen_points``: specimen solves per pulse (and the load-path table)
``hydraulic_solver`` ``[rig] hydraulic_solver``: ``"trapezoid"`` (compiled implicit trapezoidal
                     rule, one step per internal sample: its step is the internal rate's) or
                     ``"radau"`` (scipy's stiff solver)
``radau_rtol``       ``[rig] hydraulic_rtol``: relative tolerance of the Radau solver (acts only
                     with ``hydraulic_solver = "radau"``, so each point of this series sets both;
                     its atol stays 1e-12 m).  Not reached: the specimen's Newton tolerance
                     (1e-12, ``specimen.models``) and the engine's shakedown tolerance (1e-13,
                     ``protocols.engine.SHAKEDOWN_TOL``).
``cycle_jumping``    the engine's ``fidelity="auto"`` (unrecorded cycles through the specimen only,
                     shaken-down cycles jumped) or ``"full"`` (every cycle through the hydraulic pulse)
``galvanometer``     ``[fidelity] galvanometer``: ``"full"`` dynamics or ``"static"`` gain

The reference runs every knob at its finest setting (:data:`REFERENCE`); each other point changes
one knob from the default.  A point's wall and CPU times are the best of ``repeats`` runs of
``run_protocol`` (the simulation; the reduction is the same for every point) with single-threaded
BLAS; its errors, against the reference: the resilient modulus (largest relative error over the
recorded cycles) and the curve (the reduced loading branch's strain at 19 deviator levels, 5 % to
95 % of the cyclic deviator, largest difference relative to the reference's peak strain); the
work–precision error is the larger of the two.  The Pareto front is the set of points no other
point beats in both time and error, on wall and on CPU time; the summary says whether the default
is on it and by how much (:func:`margins`: the faster points' smallest error ratio to the default
and the more accurate points' smallest time ratio; if it is not on the front, the time and error
factors to the front).  The defaults (2 kHz, 96 specimen points) were chosen with this study: on
all three fronts, docs/studies.md gives the margins.

Outputs: ``speed_error.csv``, ``speed_error.png`` (log–log, one series per knob, the default
starred, the front drawn), ``summary.md``.  docs/studies.md gives the measured figures.

References
----------
DESIGN.md "Scenes and fidelity"; E. Hairer & G. Wanner, *Solving Ordinary Differential Equations
II*, 2nd ed., Springer 1996, §IV.10 (work–precision diagrams); Report 99-1, Ch. IV "Repetitive
Testing Procedures" (0.2-s load, 1.8-s rest).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from .executors import run_tasks
from .output import TIMINGS, StudyOutput

ROOT = Path(__file__).resolve().parents[2]
RIG_FILE = ROOT / "rigs" / "tti-1966.toml"
SCENE_PROTOCOL = """# scene of the speed-error study: the specimen and stresses of the 1966 repetitive test
specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"
seat sigma3="3 psi" air_release=yes
confine sigma3="10 psi"
load deviator="30 psi" on="0.2 s" off="1.8 s" shape=square cycles=20 read=3,6,10,15,20 record=3,6,10,15,20 label="speed scene"
"""
#: the rig file's Radau tolerance ([rig] hydraulic_rtol)
DEFAULT_RTOL = 1e-6
DEFAULTS = {"internal_rate": 2_000.0, "specimen_points": 96, "hydraulic_solver": "trapezoid",
            "radau_rtol": DEFAULT_RTOL, "cycle_jumping": "auto", "galvanometer": "full"}
KNOBS = {
    "internal_rate": (1_000.0, 2_000.0, 5_000.0, 10_000.0, 20_000.0, 50_000.0),
    "specimen_points": (8, 16, 24, 48, 96, 192),
    "hydraulic_solver": ("trapezoid", "radau"),
    "radau_rtol": (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8),
    "cycle_jumping": ("auto", "full"),
    "galvanometer": ("full", "static"),
}
#: knobs whose series also sets another knob (radau_rtol acts only with the Radau solver)
IMPLIES = {"radau_rtol": {"hydraulic_solver": "radau"}}
REFERENCE = {"internal_rate": 50_000.0, "specimen_points": 192, "hydraulic_solver": "radau", "radau_rtol": 1e-9,
             "cycle_jumping": "full", "galvanometer": "full"}
#: one step coarser than the reference in every numeric knob: an estimate of the reference's own error
REFERENCE_CHECK = {"internal_rate": 20_000.0, "specimen_points": 96, "hydraulic_solver": "radau", "radau_rtol": 1e-8,
                   "cycle_jumping": "full", "galvanometer": "full"}
LEVELS = np.linspace(0.05, 0.95, 19)
ERROR_FLOOR = 1e-16


def select_knobs(knobs=None) -> dict:
    """The knobs by name with their settings: None (all of :data:`KNOBS`), a list of names, or a
    dict name -> settings; unknown names, settings the rig refuses and empty sweeps are InputErrors."""
    if knobs is None:
        return dict(KNOBS)
    items = knobs.items() if isinstance(knobs, dict) else ((k, KNOBS.get(k)) for k in knobs)
    out = {}
    for name, settings in items:
        if name not in KNOBS:
            raise InputError("knobs", name, "one of " + ", ".join(KNOBS))
        settings = tuple(settings) if settings is not None else ()
        if not settings:
            raise InputError(f"knobs.{name}", "[]", "at least one setting (an empty sweep has no result)")
        for s in settings:
            _check_setting(name, s)
        out[name] = settings
    if not out:
        raise InputError("knobs", "[]", "at least one knob (an empty sweep has no result)")
    return out


def _check_setting(name, s):
    ok = {"internal_rate": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and 100 <= v <= 1e6,
          "specimen_points": lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 4 <= v <= 100_000,
          "hydraulic_solver": lambda v: v in ("trapezoid", "radau"),
          "radau_rtol": lambda v: isinstance(v, float) and 1e-13 <= v <= 1e-2,
          "cycle_jumping": lambda v: v in ("auto", "full"),
          "galvanometer": lambda v: v in ("full", "static")}[name]
    if not ok(s):
        allowed = {"internal_rate": "100 to 1e6 Hz", "specimen_points": "an integer 4 to 100000",
                   "hydraulic_solver": "trapezoid or radau", "radau_rtol": "a float in [1e-13, 1e-2]",
                   "cycle_jumping": "auto or full",
                   "galvanometer": "full or static"}[name]
        raise InputError(f"knobs.{name}", s, allowed)


#: rig-file key of each rig knob and its type
RIG_KEYS = {"internal_rate": ("rig.internal_rate", float), "specimen_points": ("rig.specimen_points", int),
            "hydraulic_solver": ("rig.hydraulic_solver", str), "radau_rtol": ("rig.hydraulic_rtol", float)}


def rig_spec_for(spec, config: dict, drift: bool = True):
    """The rig spec with the rig knobs of ``config`` set (``RigSpec.replace``), every component at
    "full" but the reader ("ideal") and the galvanometers (the config's); ``drift=False``: the
    balance units' excitation drift off."""
    changes = {key: kind(config[knob]) for knob, (key, kind) in RIG_KEYS.items()}
    if not drift:
        changes.update({"balance.load.drift_rms": 0.0, "balance.deflection.drift_rms": 0.0})
    fidelity = {**{k: "full" for k in spec.fidelity}, "reader": "ideal", "galvanometer": config["galvanometer"]}
    return spec.replace_values(changes, source="speed-error study point").with_fidelity(**fidelity)


def strains_at_levels(curves, cycles) -> np.ndarray:
    """Reduced strain at LEVELS of the cyclic deviator on each recorded cycle's loading branch,
    shape (cycles, levels); and the peak strain of each cycle as the last column."""
    out = np.full((len(cycles), LEVELS.size + 1), np.nan)
    for i, (_, row) in enumerate(cycles.iterrows()):
        g = curves[curves["cycle"] == row["cycle"]]
        if g.empty or not row["reduced"]:
            continue
        q = np.maximum.accumulate(g["deviator [Pa]"].to_numpy(float)) - float(row["deviator rest [Pa]"])
        e = g["axial strain [-]"].to_numpy(float)
        qu, first = np.unique(q, return_index=True)
        out[i, :-1] = np.interp(LEVELS * float(row["deviator cyclic [Pa]"]), qu, e[first])
        out[i, -1] = float(row["strain peak [-]"])
    return out


def speed_task(label: str, config: dict, rig_spec, protocol_text: str, seed: int, repeats: int,
               drift: bool = True) -> dict:
    """Run the scene at one configuration ``repeats`` times; the best wall time and the reduced
    resilient moduli and loading-branch strains of the recorded cycles."""
    from ..protocols.engine import run_protocol
    from ..protocols.parser import parse_protocol
    from ..reduction import reduce_file
    from .instrument_error import single_thread_blas

    spec = rig_spec_for(rig_spec, config, drift)
    proto = parse_protocol(protocol_text, "speed-scene.protocol")
    folder = Path(tempfile.mkdtemp(prefix="vl-speed-"))
    walls, cpus = [], []
    try:
        with single_thread_blas():
            for k in range(repeats):
                path = folder / f"run{k}.h5"
                t0, c0 = time.perf_counter(), time.process_time()
                summ = run_protocol(proto, spec, path, seed=seed, fidelity=config["cycle_jumping"])
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
                if summ.exit_status != "success":
                    raise InputError("scene", summ.exit_status, f"a scene the rig completes ({summ.reason})")
        red = reduce_file(folder / "run0.h5")
        cyc = red.cycles
        return {"label": label, "config": dict(config), "wall": min(walls), "cpu": min(cpus),
                "modulus": cyc["resilient modulus [Pa]"].to_numpy(float),
                "strains": strains_at_levels(red.curves, cyc),
                "flags": int(cyc["flags"].map(len).sum()), "samples": int(cyc["samples"].sum())}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def errors_against(res: dict, ref: dict) -> tuple[float, float]:
    """(resilient modulus error, curve error) of a result against the reference."""
    m, mr = res["modulus"], ref["modulus"]
    e_mod = float(np.nanmax(np.abs(m / mr - 1.0))) if m.size == mr.size else math.nan
    s, sr = res["strains"], ref["strains"]
    if s.shape != sr.shape:
        return e_mod, math.nan
    d = np.abs(s[:, :-1] - sr[:, :-1]) / np.abs(sr[:, -1:])
    return e_mod, float(np.nanmax(d))


def pareto_front(times, errors) -> np.ndarray:
    """Mask of the points no other point beats in both (time <=, error <=, one strictly)."""
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    on = np.ones(t.size, bool)
    for i in range(t.size):
        beat = (t <= t[i]) & (e <= e[i]) & ((t < t[i]) | (e < e[i]))
        on[i] = not beat.any()
    return on


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True, knobs=None, repeats=3, seed=1,
        protocol_text=None, reference=None, reference_check=None, drift=True):
    """Run the study; returns the file names written (see the module docstring).

    The DEM specimen's knobs (particles, servo tolerance) are :mod:`.speed_error_dem`
    (``virtual-lab study speed-error --dem``).

    knobs   : None (all of :data:`KNOBS`), names, or {name: settings}
    repeats : runs per point for its wall time (best of, >= 1)
    seed    : seed of the runs (>= 0)
    protocol_text : the scene (default :data:`SCENE_PROTOCOL`)
    reference, reference_check : configurations (default :data:`REFERENCE`, :data:`REFERENCE_CHECK`)
    drift   : the balance units' excitation drift as the rig file has it (True) or off
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    sel = select_knobs(knobs)
    if isinstance(repeats, bool) or not isinstance(repeats, (int, np.integer)) or repeats < 1:
        raise InputError("repeats", repeats, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("--seed", seed, "an integer >= 0")
    if not isinstance(drift, (bool, np.bool_)):
        raise InputError("drift", drift, "true or false")
    from ..rig.rigfile import load_rig

    rig_spec = load_rig(RIG_FILE)
    scene = SCENE_PROTOCOL if protocol_text is None else protocol_text
    ref_cfg, check_cfg = dict(reference or REFERENCE), dict(reference_check or REFERENCE_CHECK)
    for cfg in (ref_cfg, check_cfg):
        if set(cfg) != set(DEFAULTS):
            raise InputError("reference", sorted(cfg), "a configuration of every knob: " + ", ".join(DEFAULTS))
        for k, v in cfg.items():
            _check_setting(k, v)
    configs = {"reference": ref_cfg, "reference check": check_cfg, "default": dict(DEFAULTS)}
    points = []  # (knob, setting, config label)
    for name, settings in sel.items():
        for s in settings:
            cfg = {**DEFAULTS, **IMPLIES.get(name, {}), name: s}
            label = "default" if cfg == DEFAULTS else f"{name}={s}"
            configs.setdefault(label, cfg)
            points.append((name, s, label))
    labels = list(configs)
    tasks = [(lab, configs[lab], rig_spec, scene, int(seed), int(repeats), bool(drift)) for lab in labels]
    t0 = time.perf_counter()
    results = run_tasks(speed_task, tasks, executor=executor, scheduler=scheduler, workers=workers,
                        desc="speed-error", quiet=quiet)
    elapsed = time.perf_counter() - t0
    res = dict(zip(labels, results))
    ref = res["reference"]
    rows = []
    for lab in labels:
        r = res[lab]
        e_mod, e_cur = errors_against(r, ref)
        knob_of = [(k, s) for k, s, l in points if l == lab]
        rows.append({"point": lab, "knobs": ", ".join(f"{k}={s}" for k, s in knob_of) or lab,
                     "internal_rate [Hz]": r["config"]["internal_rate"], "specimen_points": r["config"]["specimen_points"],
                     "hydraulic_solver": r["config"]["hydraulic_solver"], "radau_rtol": r["config"]["radau_rtol"],
                     "cycle_jumping": r["config"]["cycle_jumping"],
                     "galvanometer": r["config"]["galvanometer"], "wall time [s]": r["wall"], "cpu time [s]": r["cpu"],
                     "modulus error [-]": e_mod, "curve error [-]": e_cur, "error [-]": max(e_mod, e_cur),
                     "modulus cycle 1 [Pa]": r["modulus"][0] if r["modulus"].size else math.nan,
                     "modulus last [Pa]": r["modulus"][-1] if r["modulus"].size else math.nan,
                     "flags": r["flags"], "samples read": r["samples"]})
    df = pd.DataFrame(rows)
    cand = df[df["point"] != "reference"].reset_index(drop=True)
    fronts = {m: front_status(cand, col) for m, col in MEASURES.items()}
    for m, col in MEASURES.items():
        df[f"pareto {m}"] = df["point"].map(dict(zip(cand["point"], fronts[m]["mask"]))).fillna(False).astype(bool)
    check = df[df["point"] == "reference check"].iloc[0]
    with StudyOutput(out_dir) as out:
        out.write_csv("speed_error.csv", df)
        fig, axes = plt.subplots(1, 3, figsize=(17, 5.5))
        for ax, (m, col) in zip(axes, MEASURES.items()):
            for name in sel:
                pts = [(s_, lab) for k, s_, lab in points if k == name]
                sub = [(float(df.loc[df["point"] == lab, "wall time [s]"].iloc[0]),
                        max(float(df.loc[df["point"] == lab, col].iloc[0]), ERROR_FLOOR), s_) for s_, lab in pts]
                xs, ys, _ = zip(*sub)
                ax.plot(xs, ys, marker="o", label=name)
                for x, y, s_ in sub:
                    ax.annotate(f"{s_:g}" if isinstance(s_, float) else str(s_), (x, y), fontsize=6,
                                xytext=(3, 3), textcoords="offset points")
            fr = cand[fronts[m]["mask"]].sort_values("wall time [s]")
            ax.step(fr["wall time [s]"], fr[col].clip(lower=ERROR_FLOOR), where="post", color="k", lw=0.8, ls="--",
                    label="Pareto front")
            ax.plot([fronts[m]["t"]], [fronts[m]["e"]], marker="*", ms=16, color="gold", mec="k", ls="none",
                    label="default", zorder=5)
            ax.plot([float(check["wall time [s]"])], [max(float(check[col]), ERROR_FLOOR)], marker="s", color="gray",
                    ls="none", label="reference check")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("wall time of the scene [s]")
            ax.set_ylabel(f"{m} error against the reference [-]")
            ax.set_title(f"{m} error")
        axes[0].legend(fontsize=7)
        fig.suptitle("work–precision of the fidelity knobs (tti-1966 rig, exact traces, "
                     f"excitation drift {'on' if drift else 'off'})")
        fig.tight_layout()
        out.savefig("speed_error.png", fig)
        plt.close(fig)
        show = df[["point", "wall time [s]", "cpu time [s]", "modulus error [-]", "curve error [-]", "error [-]"]
                  + [f"pareto {m}" for m in MEASURES]]
        t_ref = float(df.loc[df["point"] == "reference", "wall time [s]"].iloc[0])
        lines = ["# Speed against error of the fidelity knobs", "",
                 "Scene: rigs/tti-1966.toml with the reader ideal (exact traces), the excitation drift "
                 f"{'as the rig file has it (the same drift for every point)' if drift else 'off'}, the protocol "
                 f"below; seed {seed}; wall and CPU time = best of {repeats} runs of run_protocol.", "",
                 "```", scene.strip(), "```", "",
                 f"Reference: {', '.join(f'{k} = {v}' for k, v in ref_cfg.items())} ({t_ref:.2f} s). Its own error, "
                 f"estimated by a coarser configuration "
                 f"({', '.join(f'{k} = {v}' for k, v in check_cfg.items())}): modulus "
                 f"{float(check['modulus error [-]']):.2e}, curve {float(check['curve error [-]']):.2e}.", "",
                 "## The default and the Pareto front", ""]
        for m, col in MEASURES.items():
            f = fronts[m]
            if f["on"]:
                margin = f" (nearest rival: {f['rival']})" if f["rival"] else ""
                lines.append(f"* {m} error: the default ({f['t']:.3f} s, {f['e']:.2e}) is ON the front{margin}.")
            else:
                lines.append(f"* {m} error: the default ({f['t']:.3f} s, {f['e']:.2e}) is NOT on the front: dominated by "
                             + "; ".join(f["dominating"]) + f". At its error the front is {f['t'] / f['t_front']:.2f}x "
                             f"faster ({f['t_front']:.3f} s); at its time it is {f['e'] / f['e_front']:.3g}x more "
                             f"accurate ({f['e_front']:.2e}).")
        lines += ["", "On CPU time instead of wall time (less sensitive to other load on the machine):", ""]
        for m, col in MEASURES.items():
            cpu = front_status(cand, col, "cpu time [s]")
            lines.append(f"* {m} error: the default ({cpu['t']:.3f} s CPU) is {'ON' if cpu['on'] else 'NOT on'} the front"
                         + ("" if cpu["on"] else ": dominated by " + "; ".join(cpu["dominating"]))
                         + (f" (nearest rival: {cpu['rival']})" if cpu["on"] and cpu["rival"] else "") + ".")
        lines += ["", "Margins of the default (each error, wall and CPU time): the faster points' smallest error over "
                  "the default's, and the more accurate points' shortest time over the default's (> 1: the default "
                  "is on the front with that margin).", ""]
        for m, col in MEASURES.items():
            for tcol in ("wall time [s]", "cpu time [s]"):
                mg = margins(cand, col, tcol)
                lines.append(f"* {m} error, {tcol.split()[0]} time: faster points' error >= {mg['error']:.3g}x "
                             f"({mg['error_point']}); more accurate points' time >= {mg['time']:.3g}x ({mg['time_point']})")
        lines += ["", "Fronts (point, wall time, error): "]
        for m in MEASURES:
            lines.append(f"* {m}: " + ", ".join(fronts[m]["front"]))
        lines += ["", "## Points", "", _md(show), "",
                  "## Knobs not reached", "",
                  "The Radau solver's rtol is the rig file's [rig] hydraulic_rtol (the radau_rtol series sets it "
                  "with hydraulic_solver = radau). The trapezoid solver's step is the internal rate's (the "
                  "internal_rate series). Not reached: the ODE's atol (1e-12 m), the specimen's Newton tolerance "
                  "(1e-12) and the engine's shakedown tolerance (1e-13).", "",
                  f"{len(tasks)} configurations (the executor and the study's own time: {TIMINGS}; with two tasks "
                  "at a time the wall times include their contention; executor serial gives the cleanest timing)."]
        out.write_text("summary.md", "\n".join(lines) + "\n")
        # this study measures time: its table, figure and summary are timing results too
        out.write_timings(executor, [f"* {len(tasks)} configurations: {elapsed:.1f} s"],
                          varies=("speed_error.csv", "speed_error.png", "summary.md"))
    return out.files


#: error measures: name -> column (the combined one is the larger of the other two)
MEASURES = {"combined": "error [-]", "modulus": "modulus error [-]", "curve": "curve error [-]"}


def front_status(cand, col, time_col="wall time [s]") -> dict:
    """Pareto front of (time, error in ``col``) over the points, and where the default is."""
    t = cand[time_col].to_numpy(float)
    e = cand[col].to_numpy(float).clip(min=ERROR_FLOOR)
    mask = pareto_front(t, e)
    i = int(np.flatnonzero(cand["point"].to_numpy() == "default")[0])
    t_d, e_d = t[i], e[i]
    dom = (t <= t_d) & (e <= e_d) & ((t < t_d) | (e < e_d))
    pts = cand["point"].to_numpy()
    faster = mask & (e <= e_d)
    better = mask & (t <= t_d)
    # nearest rival of a default on the front: the fastest point within 1 % of its error
    near = (np.abs(e - e_d) <= 0.01 * e_d) & (t < t_d)
    rival = ""
    if mask[i] and near.any():
        j = int(np.flatnonzero(near)[np.argmin(t[near])])
        rival = (f"{pts[j]} has its error within {abs(e[j] / e_d - 1):.1e} relative and takes {t[j] / t_d:.2f}x "
                 f"its time ({t[j]:.3f} s, {e[j]:.3e} against {e_d:.3e})")
    return {"mask": mask, "on": bool(mask[i]), "t": t_d, "e": e_d,
            "dominating": [f"{pts[j]} ({t[j]:.3f} s, {e[j]:.2e})" for j in np.flatnonzero(dom)],
            "t_front": float(t[faster].min()) if faster.any() else t_d,
            "e_front": float(e[better].min()) if better.any() else e_d, "rival": rival,
            "front": [f"{pts[j]} ({t[j]:.3f} s, {e[j]:.2e})" for j in np.flatnonzero(mask)[np.argsort(t[mask])]]}


def margins(cand, col, time_col="wall time [s]") -> dict:
    """How far the default is from being dominated, in ``col`` against ``time_col``: the smallest
    error ratio (point / default) over the points faster than the default, and the smallest time
    ratio over the points more accurate than it (inf when there are none); both > 1 means on the
    front, the smaller of the two is the margin."""
    t = cand[time_col].to_numpy(float)
    e = cand[col].to_numpy(float).clip(min=ERROR_FLOOR)
    pts = cand["point"].to_numpy()
    i = int(np.flatnonzero(pts == "default")[0])
    others = np.arange(t.size) != i
    faster = others & (t < t[i])
    better = others & (e < e[i])
    out = {"error": math.inf, "error_point": "none", "time": math.inf, "time_point": "none"}
    if faster.any():
        j = int(np.flatnonzero(faster)[np.argmin(e[faster])])
        out["error"], out["error_point"] = float(e[j] / e[i]), str(pts[j])
    if better.any():
        j = int(np.flatnonzero(better)[np.argmin(t[better])])
        out["time"], out["time_point"] = float(t[j] / t[i]), str(pts[j])
    return out


def _md(df) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False, name=None):
        cells = []
        for v in row:
            if isinstance(v, (bool, np.bool_)):
                cells.append("yes" if v else "")
            elif isinstance(v, float):
                cells.append("–" if not math.isfinite(v) else f"{v:.3g}")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
