"""``virtual-lab study dem-vs-arrays``: the resilient modulus against the confining pressure of
the regular arrays and of random DEM packings, on the ideal and the realistic rig — the first
answer to the report's Recommendation 1 ("Vary the diameter of the spheres, calculate the number
of contact points and relate these to experimental conditions", report 99-1, Chapter VII).

Specimens (:data:`SPECIMENS`), one material: E = 10e6 psi, ν = 0.2, f = 0.5 (the shipped
protocols' fcc specimen)

* ``fcc array``, ``simple cubic array``: the consistent formulation of the face-centred cubic
  and the loose three-dimensional (simple cubic on [111]) arrays, Mindlin–Deresiewicz contacts;
* ``random uniform``, ``random graded``: DEM packings on LAMMPS (``specimen model=dem``) of
  ``particles`` spheres (:data:`PARTICLES`) of one size (``uniform``, d = 0.2 in) and of the 20–40 mesh sand PSD
  (``sand-20-40``, five sizes 0.425–0.85 mm), compressed from a gas without friction
  (``prep_friction`` = 0: dense packings, Z ≈ 6, as a compacted specimen) to the largest σ3, then
  given f = 0.5, and saved in ``packings_dir`` (made once, reused while their parameters match),
  one packing per seed of ``seeds``.  (Loose packings compressed at f = 0.5, Z ≈ 4.2, are no
  specimen for this scene: a 250-sphere one flowed at σ1/σ3 = 1.125 and its servo did not settle
  the unloading from 30 to 20 psi in 2·10⁵ steps, docs/dem.md.)

Scene, every specimen alike (:func:`protocol_text`): confined at σ3 = 30 psi, then 20, 10, 5 psi
(:data:`SIGMA3`, the step-down order of the 1966 tests: the random packings are made at the
largest), at each one recorded cycle of a square 0.2 s pulse of cyclic deviator ``ratio``·σ3 (the
random packings' strength is low: about σ1/σ3 = 1.5 for a 100-sphere packing, docs/dem.md).  All
cycles are recorded, so the DEM runs every one (no surrogate).  Rigs: ``rigs/ideal.toml`` and
``rigs/tti-1966.toml`` with ``[rig] specimen_points`` set to ``specimen_points`` (default 16: a
DEM point costs 10⁴–10⁵ steps; the peak and rest strains the resilient modulus is made of are
solved levels either way, and the arrays give the effect of the setting: ``points_check``).
The resilient modulus is the reduction's (``reduce_file``) on every recorded cycle.

The random packings' coordination at each σ3 (:func:`fabric_task`, ``fabric=True``): the DEM
specimen alone, outside the rig, along the scene's stress path (hydrostatic at the first σ3,
then at each σ3 the confining state and the peak of the pulse, σ1 = (1 + ``ratio``) σ3, and back),
each state relaxed by the specimen's own servo; the contacts, coordination number Z = 2 N_c / N,
the mechanical coordination (rattlers, spheres with fewer than two contacts, left out; Thornton
2000) and the void ratio of every state (:func:`~virtual_lab.specimen.dem.packing.describe`).
The rig's path between these states is finer (``specimen_points``); the states are the same.

Outputs: ``dem_vs_arrays.csv`` (specimen, seed, rig, σ3, M_R, particles; Z, Z_mech, rattlers and
e at that σ3 — the arrays' closed forms, the random packings' confining state of the fabric
path, or the packing as made with ``fabric=False``), ``dem_vs_arrays.png`` (M_R against σ3,
log–log, one panel per rig), ``exponents.csv`` (the power law M_R ∝ σ3^n fitted per specimen,
seed and rig, with Z at the smallest and largest σ3), ``fabric.csv`` (every state of the fabric
paths), ``summary.md`` (with M_R mean ± sample standard deviation over the seeds per σ3,
:func:`seed_scatter`).

References: report 99-1 Chapter V (M_z against σ3 of the 3D array, "too high by about one order
of magnitude", Chapter VI conclusion 5) and Chapter VII; Hertzian effective-medium theory gives
n = 1/3 at a constant coordination number (Walton 1987, J. Mech. Phys. Solids 35, 213; Goddard
1990, Proc. R. Soc. A 430, 105, on n ≈ 1/2 when contacts are made with pressure); Makse et al.
1999, Phys. Rev. Lett. 83, 5070 (DEM: n above 1/3 from the growth of Z).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..constants import PSI
from ..errors import InputError
from .executors import run_tasks
from .output import StudyOutput, markdown_table

ROOT = Path(__file__).resolve().parents[2]
RIGS = {"ideal": ROOT / "rigs" / "ideal.toml", "realistic (tti-1966)": ROOT / "rigs" / "tti-1966.toml"}
MATERIAL = {"modulus": 10e6 * PSI, "poisson": 0.2, "friction": 0.5}
SIGMA3 = (30.0, 20.0, 10.0, 5.0)  # [psi]
SPECIMENS = {
    "fcc array": 'specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 radius="0.1 in"',
    "simple cubic array": 'specimen array=loose-3d formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5 '
                          'radius="0.1 in"',
    "random uniform": "uniform",
    "random graded": "sand-20-40",
}
DEM_SPECIMENS = ("random uniform", "random graded")
#: the arrays' coordination and void ratio (closed forms: Z = 12, 6; e = 6/(√2 π) − 1, 6/π − 1)
ARRAY_FABRIC = {"fcc array": (12.0, 6.0 / (math.sqrt(2.0) * math.pi) - 1.0, "lattice"),
                "simple cubic array": (6.0, 6.0 / math.pi - 1.0, "lattice")}


def protocol_text(specimen_line: str, sigma3=SIGMA3, ratio: float = 0.2) -> str:
    """The scene (module docstring) for one specimen line; stresses in psi."""
    lines = [specimen_line]
    for s3 in sigma3:
        lines.append(f'confine sigma3="{s3:g} psi"')
        lines.append(f'load deviator="{ratio * s3:g} psi" on="0.2 s" off="1.8 s" shape=square cycles=1 record=1 '
                     f'label="sigma3 {s3:g} psi"')
    return "\n".join(lines) + "\n"


def packing_file(folder: Path, psd: str, particles: int, seed: int) -> Path:
    return Path(folder) / f"{psd}-{particles}-seed{seed}.npz"


def reusable(meta: dict, size: int, psd: str, particles: int, seed: int, sigma3: float, prep_friction: float) -> bool:
    """True if a saved packing (its metadata and ``size`` spheres) is the one :func:`packing_task`
    would make: the same seed, count, PSD, material friction, σ3 [Pa], preparation friction and
    preparation method (``make_packing``'s default, ``servo``; files from before the ``method``
    field are ``servo``)."""
    material = meta.get("material")
    return bool(meta.get("seed") == seed and size == particles and meta.get("psd_spec", psd) == psd
                and material and abs(material["friction"] - MATERIAL["friction"]) < 1e-12
                and abs(meta.get("sigma3", 0.0) / sigma3 - 1.0) < 1e-12
                and abs(float(meta.get("prep_friction", -1.0)) - prep_friction) < 1e-12
                and meta.get("method", "servo") == "servo")


def packing_task(path: str, psd: str, particles: int, seed: int, sigma3: float, prep_friction: float = 0.0) -> dict:
    """Make (or reuse) the random packing ``path`` [made at σ3 = ``sigma3`` Pa with the
    preparation friction ``prep_friction``]; its description."""
    from ..specimen.dem.generate import make_packing
    from ..specimen.dem.packing import describe, load_packing, save_packing

    p = Path(path)
    wanted = {"particles": int(particles), "psd": psd, "seed": int(seed)}
    if p.exists():
        try:
            pk = load_packing(p)
            if reusable(pk.metadata, pk.radii.size, psd, particles, seed, sigma3, prep_friction):
                return {"path": str(p), "made": False, "seconds": 0.0, **wanted, **_fabric(describe(pk))}
        except InputError:
            pass
    t0 = time.perf_counter()
    pk = make_packing(particles=int(particles), psd=psd, seed=int(seed), sigma3=float(sigma3),
                      prep_friction=float(prep_friction), **MATERIAL)
    pk.metadata["psd_spec"] = psd
    p.parent.mkdir(parents=True, exist_ok=True)
    save_packing(pk, p)
    return {"path": str(p), "made": True, "seconds": time.perf_counter() - t0, **wanted, **_fabric(describe(pk))}


def _fabric(d: dict) -> dict:
    return {"void_ratio": float(d["void_ratio"]), "coordination": float(d["coordination"]),
            "mechanical_coordination": float(d["mechanical_coordination"]), "rattlers": int(d["rattlers"])}


def rig_task(label: str, seed: int, rig_name: str, rig_spec, protocol: str, sigma3) -> dict:
    """Run the scene of one specimen on one rig; the reduced resilient modulus of each cycle."""
    from ..protocols.engine import run_protocol
    from ..protocols.parser import parse_protocol
    from ..reduction import reduce_file

    folder = Path(tempfile.mkdtemp(prefix="vl-dem-arrays-"))
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        summary = run_protocol(parse_protocol(protocol, str(folder / "scene.protocol")), rig_spec, folder / "run.h5",
                               seed=7)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        rows = []
        if summary.exit_status == "success":
            cyc = reduce_file(folder / "run.h5").cycles
            moduli = cyc["resilient modulus [Pa]"].to_numpy(float)
            rows = [{"sigma3 [psi]": float(s), "resilient modulus [psi]": float(m) / PSI} for s, m in zip(sigma3, moduli)]
        return {"specimen": label, "seed": seed, "rig": rig_name, "rows": rows, "status": summary.exit_status,
                "reason": summary.reason, "wall": wall, "cpu": cpu}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def power_law(sigma3, modulus) -> tuple[float, float]:
    """(n, M at 10 psi [psi]) of M = M10 (σ3/10 psi)^n, least squares in the logarithms."""
    s, m = np.asarray(sigma3, float), np.asarray(modulus, float)
    ok = np.isfinite(m) & (m > 0) & (s > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan, math.nan
    n, c = np.polyfit(np.log(s[ok] / 10.0), np.log(m[ok]), 1)
    return float(n), float(math.exp(c))


def fabric_task(path: str, sigma3, ratio: float) -> list[dict]:
    """The fabric path of the random packing ``path`` (module docstring): one row per state,
    ``sigma3 [psi]``, ``state`` (``confined`` or ``peak``), ``converged``, and for a converged
    state ``contacts``, ``coordination Z``, ``mechanical coordination Z_m``, ``rattlers``,
    ``void ratio e``, ``steps`` (time steps to reach it); the specimen's servo settings are those
    of the rig runs (the packing kind's defaults)."""
    from ..specimen.dem.model import DemSpecimen
    from ..specimen.dem.packing import Packing, describe

    model = DemSpecimen(path)
    rows = []
    try:
        def state(s3, label, ok, steps0):
            row = {"sigma3 [psi]": float(s3), "state": label, "converged": bool(ok),
                   "steps": int(model.engine.steps - steps0)}
            if ok:
                pos, rad = model.engine.gather()
                box = model.engine.box()
                d = describe(Packing(pos, rad, box, box.copy()))
                row.update({"contacts": int(d["contacts"]), "coordination Z": float(d["coordination"]),
                            "mechanical coordination Z_m": float(d["mechanical_coordination"]),
                            "rattlers": int(d["rattlers"]), "void ratio e": float(d["void_ratio"])})
            rows.append(row)
            return ok

        for k, s3 in enumerate(sigma3):
            p = float(s3) * PSI
            steps0 = model.engine.steps
            ok = bool(model.hydrostatic(p)[0]) if k == 0 else bool(model.solve_stress(p, p)[0])
            if not state(s3, "confined", ok, steps0):
                break  # the rest of the path starts from a state the servo did not reach
            steps0 = model.engine.steps
            state(s3, "peak", bool(model.solve_stress((1.0 + ratio) * p, p)[0]), steps0)
            if not bool(model.solve_stress(p, p)[0]):
                break
    finally:
        model.close()
    return rows


def seed_scatter(df):
    """M_R mean, sample standard deviation (ddof 1; 0 with one seed) and count over the seeds,
    per specimen, rig and σ3, of the rows of ``dem_vs_arrays.csv`` that carry a seed."""
    import pandas as pd

    cols = ["specimen", "rig", "sigma3 [psi]", "seeds", "M_R mean [psi]", "M_R sd [psi]", "sd / mean [-]"]
    sub = df[df["seed"] != ""] if len(df) else df
    if not len(sub):
        return pd.DataFrame(columns=cols)
    g = sub.groupby(["specimen", "rig", "sigma3 [psi]"], sort=False)["resilient modulus [psi]"]
    out = g.agg(["count", "mean", lambda m: float(np.std(m, ddof=1)) if len(m) > 1 else 0.0]).reset_index()
    out.columns = cols[:-1]
    out["sd / mean [-]"] = out["M_R sd [psi]"] / out["M_R mean [psi]"]
    return out


def _rig_spec(path, specimen_points):
    from ..rig.rigfile import load_rig

    spec = load_rig(path)
    if specimen_points is None:
        return spec
    return spec.replace_values({"rig.specimen_points": int(specimen_points)}, source="dem-vs-arrays study setting")


#: spheres of the default packings: 250 of one size, 200 of the sand (their frictionless compression
#: took 53 s and 73 s of CPU here; the 200-sphere uniform one of seed 1 had not settled after 330 s)
PARTICLES = {"uniform": 250, "sand-20-40": 200}


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True, particles=None, seeds=(1,),
        sigma3=SIGMA3, ratio=0.2, specimen_points=16, packings_dir=None, rigs=None, specimens=None,
        points_check=True, prep_friction=0.0, fabric=True):
    """Run the study (module docstring); returns the file names written.

    particles : spheres of each random packing (>= 50), a number or {psd: number}
                (default :data:`PARTICLES`)                 seeds : one packing per seed and PSD
    sigma3    : confining pressures [psi], the first the largest (the packings are made there)
    ratio     : cyclic deviator / σ3                         specimen_points : the rigs' setting
    packings_dir : where the packings are kept (default ``out/dem-packings``)
    rigs, specimens : subsets of :data:`RIGS` and :data:`SPECIMENS` (names)
    points_check : run the arrays at the rigs' own specimen_points too (the setting's effect)
    prep_friction : friction while the random packings are compressed (0: dense)
    fabric    : measure the random packings' coordination at each σ3 (:func:`fabric_task`)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    sigma3 = tuple(float(s) for s in sigma3)
    if not sigma3 or any(not (math.isfinite(s) and s > 0) for s in sigma3) or max(sigma3) != sigma3[0]:
        raise InputError("sigma3", sigma3, "confining pressures > 0 [psi], the largest first")
    if not (isinstance(ratio, (int, float)) and 0 < ratio <= 2):
        raise InputError("ratio", ratio, "a cyclic deviator / sigma3 in (0, 2]")
    rig_names = list(RIGS) if rigs is None else list(rigs)
    spec_names = list(SPECIMENS) if specimens is None else list(specimens)
    for name in rig_names:
        if name not in RIGS:
            raise InputError("rigs", name, "one of " + ", ".join(RIGS))
    for name in spec_names:
        if name not in SPECIMENS:
            raise InputError("specimens", name, "one of " + ", ".join(SPECIMENS))
    seeds = tuple(int(s) for s in seeds)
    if not seeds or any(s < 0 for s in seeds):
        raise InputError("seeds", seeds, "integers >= 0")
    folder = Path(packings_dir) if packings_dir is not None else Path("out") / "dem-packings"
    sizes = dict(PARTICLES) if particles is None else (
        dict(particles) if isinstance(particles, dict) else {psd: particles for psd in PARTICLES})
    for psd, n in sizes.items():
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 50:
            raise InputError("particles", n, "an integer >= 50 spheres per packing")
    t_start = time.perf_counter()

    # 1. the random packings, made once and kept
    pk_tasks = [(str(packing_file(folder, SPECIMENS[name], sizes[SPECIMENS[name]], seed)), SPECIMENS[name],
                 int(sizes[SPECIMENS[name]]), seed,
                 sigma3[0] * PSI, float(prep_friction)) for name in spec_names if name in DEM_SPECIMENS for seed in seeds]
    made = run_tasks(packing_task, pk_tasks, executor=executor, scheduler=scheduler, workers=workers,
                     desc="packings", quiet=quiet) if pk_tasks else []
    packings = {(SPECIMENS_BY_PSD[m["psd"]], m["seed"]): m for m in made}

    # 2. every specimen on every rig
    specs = {name: _rig_spec(RIGS[name], specimen_points) for name in rig_names}
    tasks = []
    for name in spec_names:
        for seed in (seeds if name in DEM_SPECIMENS else (None,)):
            line = (f"specimen model=dem packing={packings[(name, seed)]['path']}" if name in DEM_SPECIMENS
                    else SPECIMENS[name])
            for rig in rig_names:
                tasks.append((name, seed, rig, specs[rig], protocol_text(line, sigma3, ratio), sigma3))
                if points_check and name not in DEM_SPECIMENS and specimen_points is not None:
                    tasks.append((name + " (rig's own specimen_points)", seed, rig, _rig_spec(RIGS[rig], None),
                                  protocol_text(line, sigma3, ratio), sigma3))
    results = run_tasks(rig_task, tasks, executor=executor, scheduler=scheduler, workers=workers, desc="dem-vs-arrays",
                        quiet=quiet)
    fab_keys = [(name, seed) for name in spec_names if name in DEM_SPECIMENS for seed in seeds] if fabric else []
    fab_rows = run_tasks(fabric_task, [(packings[k]["path"], sigma3, ratio) for k in fab_keys], executor=executor,
                         scheduler=scheduler, workers=workers, desc="fabric paths", quiet=quiet) if fab_keys else []
    fabric_at = {(k, r["sigma3 [psi]"]): r for k, rs in zip(fab_keys, fab_rows) for r in rs if r["state"] == "confined"}
    elapsed = time.perf_counter() - t_start

    rows, exps = [], []
    for res in results:
        base = res["specimen"].split(" (")[0]
        zs = []
        for r in res["rows"]:
            fab = _point_fabric(base, res["seed"], r["sigma3 [psi]"], packings, fabric_at, fabric)
            zs.append(fab["coordination Z"])
            rows.append({"specimen": res["specimen"], "seed": "" if res["seed"] is None else res["seed"], "rig": res["rig"],
                         **r, **fab})
        n, m10 = power_law([r["sigma3 [psi]"] for r in res["rows"]], [r["resilient modulus [psi]"] for r in res["rows"]])
        exps.append({"specimen": res["specimen"], "seed": "" if res["seed"] is None else res["seed"], "rig": res["rig"],
                     "exponent n": n, "M_R at 10 psi [psi]": m10,
                     "Z at largest sigma3": zs[0] if zs else None, "Z at smallest sigma3": zs[-1] if zs else None,
                     "status": res["status"], "reason": res["reason"],
                     "wall time [s]": res["wall"], "cpu time [s]": res["cpu"]})
    df = pd.DataFrame(rows)
    ex = pd.DataFrame(exps)
    with StudyOutput(out_dir) as out:
        out.write_csv("dem_vs_arrays.csv", df)
        out.write_csv("exponents.csv", ex)
        fab_df = pd.DataFrame([{"specimen": k[0], "seed": k[1], **r} for k, rs in zip(fab_keys, fab_rows) for r in rs])
        if fabric:
            out.write_csv("fabric.csv", fab_df)
        fig, axes = plt.subplots(1, len(rig_names), figsize=(6.5 * len(rig_names), 5.0), squeeze=False)
        for ax, rig in zip(axes[0], rig_names):
            sub = df[(df["rig"] == rig) & ~df["specimen"].str.contains("own specimen_points")] if len(df) else df
            for (name, seed), g in (sub.groupby(["specimen", "seed"], sort=False) if len(sub) else []):
                label = name + (f", seed {seed}" if seed != "" else "")
                ax.plot(g["sigma3 [psi]"], g["resilient modulus [psi]"] / 1e3, marker="o", label=label)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("confining pressure σ3 [psi]")
            ax.set_ylabel("resilient modulus M_R [ksi]")
            ax.set_title(f"{rig} rig")
            ax.legend(fontsize=7)
        fig.suptitle(f"resilient modulus against σ3: arrays and random DEM packings "
                     f"({', '.join(f'{k} {v}' for k, v in sizes.items())} spheres), "
                     f"cyclic deviator {ratio:g}·σ3")
        fig.tight_layout()
        out.savefig("dem_vs_arrays.png", fig)
        plt.close(fig)
        lines = ["# Resilient modulus against confining pressure: arrays and random packings", "",
                 f"Material E = 10e6 psi, nu = 0.2, f = 0.5; sigma3 = {', '.join(f'{s:g}' for s in sigma3)} psi, one "
                 f"recorded square pulse of {ratio:g} sigma3 at each; rigs with specimen_points = {specimen_points}; "
                 f"random packings of {', '.join(f'{v} {k}' for k, v in sizes.items())} spheres made at {sigma3[0]:g} psi (f = {prep_friction:g} during "
                 "compression, then 0.5), "
                 f"seeds {', '.join(map(str, seeds))}.", "",
                 "## Packings", "", markdown_table(pd.DataFrame(made)) if made else "(none)", "",
                 "## Power law M_R = M10 (sigma3 / 10 psi)^n", "", markdown_table(ex), "",
                 "## Seed scatter of M_R (mean, sample sd over the seeds)", "",
                 markdown_table(seed_scatter(df)) if len(df) else "(none)", "",
                 "## Fabric paths of the random packings (confined and peak states, outside the rig)", "",
                 markdown_table(fab_df) if len(fab_df) else "(not measured)", "",
                 "## Resilient moduli", "", markdown_table(df) if len(df) else "(none)", "",
                 f"{len(tasks)} runs and {len(pk_tasks)} packings in {elapsed:.1f} s (executor {executor})."]
        out.write_text("summary.md", "\n".join(lines) + "\n")
    return out.files


def _point_fabric(base, seed, s3, packings, fabric_at, fabric) -> dict:
    """Z, Z_m, rattlers, e and particles of a specimen at σ3 = ``s3`` [psi] (module docstring)."""
    if base not in DEM_SPECIMENS:
        z, e, _ = ARRAY_FABRIC[base]
        return {"coordination Z": z, "mechanical coordination Z_m": z, "rattlers": 0, "void ratio e": e,
                "particles": "lattice"}
    m = packings[(base, seed)]
    if not fabric:  # the packing as made, at the first σ3
        return {"coordination Z": m["coordination"], "mechanical coordination Z_m": m["mechanical_coordination"],
                "rattlers": m["rattlers"], "void ratio e": m["void_ratio"], "particles": m["particles"]}
    f = fabric_at.get(((base, seed), s3), {})
    return {k: f.get(k) for k in ("coordination Z", "mechanical coordination Z_m", "rattlers",
                                            "void ratio e")} | {"particles": m["particles"]}


SPECIMENS_BY_PSD = {SPECIMENS[name]: name for name in DEM_SPECIMENS}
