"""Random DEM packings: particle-count independence and the small-strain modulus against mean
stress (issue 14, item 3, random part).  A measuring script, not collected by pytest.

Material and preparation (docs/dem.md): uniform spheres d = 0.2 in, E = 10e6 psi, ν = 0.2,
f = prep f = 0.5, compressed from a gas to σ3 = 30 psi (:func:`random_packing`, default
options).  Packings are cached in ``--dir`` (default /work/dem_packings) as
``uniform-N-seedK.npz``; each measurement is a JSON file in ``--dir``/results, so the
commands can be rerun and resumed::

    python tests/benchmarks/dem_random_study.py make 500 1        # one packing
    python tests/benchmarks/dem_random_study.py curve 500 1       # triaxial curve at 30 psi
    python tests/benchmarks/dem_random_study.py moduli 500 1      # E, K at 3 ... 300 psi
    python tests/benchmarks/dem_random_study.py surrogate 500 1   # the Eq 1.1 surrogate, held out
    python tests/benchmarks/dem_random_study.py report            # tables for docs/dem.md
    python tests/benchmarks/dem_random_study.py packings          # how each packing was made (packings.json)

**Curve**: the triaxial driver at σ3 = 30 psi, Δσ1 = :data:`DSIGMA1` psi, with the default servo
of random packings (1e-3 stress error, 1e-3 unbalanced force).

**Moduli** (small-strain, tangent; :mod:`virtual_lab.specimen.dem.moduli`): at each mean stress
p of :data:`PRESSURES` the packing goes from its 30-psi state to the hydrostatic p, is relaxed to
an unbalanced-force ratio of :data:`PROBE_FORCE_TOL` and probed by moves of :data:`PROBE_STRAIN`
times the contact strain: K and E (lateral stresses held), Z at p, the power-law fits and the
exponent of effective-medium theory with the measured Z.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time

import numpy as np

PSI = 6894.757293168
MATERIAL = {"modulus": 10e6 * PSI, "poisson": 0.2, "friction": 0.5}
SIGMA3 = 30 * PSI
DSIGMA1 = (1.0, 2.0)
PRESSURES = (3.0, 10.0, 30.0, 100.0, 300.0)
PROBE_STRAIN = 0.05
PROBE_FORCE_TOL = 1e-5
#: steps allowed to each relaxation of the probes (at 3 psi the 500-sphere packing crept past
#: 300,000 steps without reaching 1e-5; the 100-sphere runs used 200,000)
PROBE_RELAX_STEPS = {100: 200_000}


def _dir(args) -> str:
    os.makedirs(os.path.join(args.dir, "results"), exist_ok=True)
    return args.dir


#: the preparation friction of the packings of this run (``--prep-friction``): 0.5 (= f, loose:
#: Z_mech ≈ 4.4, files ``uniform-…``) or 0 (dense: Z ≈ 6, files ``dense-…``; the dem-vs-arrays
#: study's recipe; ``--method overcompress`` makes them by generate's faster method (the default
#: is ``servo``, the older one): the two are different preparations, docs/dem.md "Dense packings
#: made faster"; the file's metadata says which; ``--servo-gain`` the preparation servo's gain,
#: default generate.SERVO_GAIN of the method: 0.25 for overcompress since "a stable servo")
PREP = {"friction": 0.5, "method": "auto", "servo_gain": None}
#: the servo criterion of the curves (``--servo-tol``): None = the random packings' default
#: (1e-3 stress error and unbalanced force); a tighter one is written as ``curve-tol<T>-…``
SERVO = {"tol": None}


def _prefix() -> str:
    return "uniform" if PREP["friction"] == MATERIAL["friction"] else ("dense" if PREP["friction"] == 0 else
                                                                       f"prep{PREP['friction']:g}")


def packing_path(root: str, n: int, seed: int) -> str:
    return os.path.join(root, f"{_prefix()}-{n}-seed{seed}.npz")


def result_path(root: str, kind: str, n: int, seed: int) -> str:
    tag = "" if _prefix() == "uniform" else _prefix() + "-"
    return os.path.join(root, "results", f"{kind}-{tag}{n}-seed{seed}.json")


def _write(path: str, data: dict) -> None:
    tmp = path + ".part"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1, allow_nan=False)
    os.replace(tmp, path)


def make(root: str, n: int, seed: int) -> str:
    from virtual_lab.specimen.dem.generate import random_packing
    from virtual_lab.specimen.dem.packing import save_packing

    path = packing_path(root, n, seed)
    if os.path.exists(path):
        return path
    t0, c0 = time.perf_counter(), time.process_time()
    pk = random_packing("uniform", n, seed, sigma3=SIGMA3, **MATERIAL, prep_friction=PREP["friction"],
                        method=PREP["method"], servo_gain=PREP["servo_gain"],
                        **({"jam_force_tol": PREP["jam_force_tol"]} if PREP.get("jam_force_tol") else {}),
                        **({"jam_stress_tol": PREP["jam_stress_tol"]} if PREP.get("jam_stress_tol") else {}),
                        **({"unload_friction": True} if PREP.get("unload_friction") else {}),
                        progress=lambda text: print(f"{time.perf_counter() - t0:8.1f} s  {text}", flush=True))
    pk.metadata["generation_seconds"] = time.perf_counter() - t0
    pk.metadata["generation_cpu_seconds"] = time.process_time() - c0
    save_packing(pk, path)
    d = pk.metadata["description"]
    print(f"made {path}: {pk.metadata['steps']} steps, {pk.metadata['generation_seconds']:.0f} s, "
          f"phi {d['solid_fraction']:.4f}, Z {d['coordination']:.3f}, Zm {d['mechanical_coordination']:.3f}", flush=True)
    return path


def curve(root: str, n: int, seed: int, dsigma1=DSIGMA1, sigma3=SIGMA3, kind="curve") -> dict:
    from virtual_lab.specimen import drivers
    from virtual_lab.specimen.factory import make_specimen

    servo = None
    if SERVO["tol"] is not None:
        from virtual_lab.specimen.dem.servo import ServoSettings

        servo = ServoSettings(stress_tol=SERVO["tol"], force_tol=SERVO["tol"], max_steps=400_000)
        kind = f"{kind}-tol{SERVO['tol']:g}"
    out_path = result_path(root, kind, n, seed)
    if os.path.exists(out_path):
        with open(out_path) as fh:
            return json.load(fh)
    model = make_specimen("dem", packing=packing_path(root, n, seed), servo=servo)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        c = drivers.run_test(model, "triaxial", sigma3, np.asarray(dsigma1) * PSI)
        rows = c.rows(0)
        out = {"particles": n, "seed": seed, "sigma3": sigma3, "rows": rows, "seconds": time.perf_counter() - t0,
               "cpu_seconds": time.process_time() - c0,
               "steps": [r["steps"] for r in model.reports], "converged": [r["converged"] for r in model.reports],
               "events": [e.to_dict() for e in c.events[0]]}
    finally:
        model.close()
    _write(out_path, out)
    return out


def moduli(root: str, n: int, seed: int, pressures=PRESSURES) -> dict:
    from virtual_lab.specimen.dem.moduli import emt_exponent, power_law, small_strain_moduli
    from virtual_lab.specimen.factory import make_specimen

    out_path = result_path(root, "moduli", n, seed)
    if os.path.exists(out_path):
        with open(out_path) as fh:
            return json.load(fh)
    model = make_specimen("dem", packing=packing_path(root, n, seed))
    rows = []
    try:
        for p_psi in pressures:
            t0, c0 = time.perf_counter(), time.process_time()
            m = small_strain_moduli(model, p_psi * PSI, probe_strain=PROBE_STRAIN, force_tol=PROBE_FORCE_TOL,
                                    max_relax_steps=PROBE_RELAX_STEPS.get(n, 50_000))
            if m is None:
                rows.append({"p_psi": p_psi, "converged": False})
                continue
            rows.append({"p_psi": p_psi, "converged": True, **m, "seconds": time.perf_counter() - t0,
                         "cpu_seconds": time.process_time() - c0})
            print(json.dumps({k: rows[-1][k] for k in ("p_psi", "E", "K", "nu", "coordination", "steps", "seconds")}),
                  flush=True)
    finally:
        model.close()
    # a probe of a marginal state (the 500-sphere packing unloaded to 10 psi, Z = 4.01) rearranges
    # it: a negative K or ν >= 0.5 is no elastic response and stays out of the fits (kept in rows)
    for r in rows:
        r["elastic"] = bool(r["converged"] and r["K"] > 0 and r["E"] > 0 and r["nu"] < 0.5)
    ok = [r for r in rows if r["elastic"]]
    if len(ok) < 2:
        out = {"particles": n, "seed": seed, "rows": rows, "fit_E": None, "fit_K": None}
        _write(out_path, out)
        return out
    out = {"particles": n, "seed": seed, "probe_strain": PROBE_STRAIN, "probe_force_tol": PROBE_FORCE_TOL,
           "probe_relax_steps": PROBE_RELAX_STEPS.get(n, 50_000), "rows": rows, "fit_E": power_law([r["p_psi"] for r in ok], [r["E"] for r in ok]),
           "fit_K": power_law([r["p_psi"] for r in ok], [r["K"] for r in ok]),
           "emt_exponent": emt_exponent(ok[0]["p_psi"], ok[-1]["p_psi"], ok[0]["coordination"], ok[-1]["coordination"],
                                        ok[0]["solid_fraction"], ok[-1]["solid_fraction"]),
           "emt_exponent_mechanical": emt_exponent(ok[0]["p_psi"], ok[-1]["p_psi"], ok[0]["mechanical_coordination"],
                                                   ok[-1]["mechanical_coordination"], ok[0]["solid_fraction"],
                                                   ok[-1]["solid_fraction"])}
    _write(out_path, out)
    return out


def surrogate(root: str, n: int, seed: int) -> dict:
    """The Eq 1.1 surrogate fitted on the curves at σ3 = 15 and 60 psi (Δσ1/σ3 = 1/30, 1.5/30,
    2/30: below the yield that the 500-sphere packing showed between Δσ1/σ3 = 2/30 and 4/30),
    measured against the curve at 30 psi (Δσ1 = :data:`DSIGMA1`, held out)."""
    from virtual_lab.specimen.dem.hybrid import from_samples
    from virtual_lab.specimen.dem.surrogate import errors, fit, samples_from_curve
    from virtual_lab.specimen.dem.table import fit_table

    out_path = result_path(root, "surrogate", n, seed)
    calib = {}
    for s3 in (15.0, 60.0):
        calib[s3] = curve(root, n, seed, dsigma1=[s3 * k / 30.0 for k in (1.0, 1.5, 2.0)], sigma3=s3 * PSI,
                          kind=f"curve{int(s3)}")
    held = curve(root, n, seed)
    samples = [s for s3, c in calib.items() for s in samples_from_curve(c["sigma3"], c["rows"])]
    held_samples = samples_from_curve(held["sigma3"], held["rows"])
    f = fit(samples)
    table = fit_table(samples)
    # surrogate=auto on the same points: every other held-out point chooses, the others measure
    auto = from_samples(samples, held_samples, None, "auto")
    out = {"particles": n, "seed": seed, "fit": f.to_dict(), "fit_on_psi": list(calib),
           "held_out_psi": 30.0, "held_out": errors(f, held_samples), "table_held_out": errors(table, held_samples),
           "held_out_points": [[s[1] / PSI, s[2], s[3]] for s in held_samples],
           "auto": {"chosen": auto["fit"].to_dict()["kind"], "selection_error": dict(auto["selection_errors"]),
                    "selection_points_psi": [[s[0] / PSI, s[1] / PSI] for s in auto["selection"]],
                    "test_error": auto["held_out"], "other_test_error": dict(auto["alternatives"])}}
    _write(out_path, out)
    return out


def size_dependence(curves: dict, dsigma1_psi: float, key: str = "eps1") -> dict:
    """Particle-count dependence of one strain at one deviator over the packings of ``curves``
    ({particles: [curve result, ...]}, one per seed): per size the mean, the sample standard
    deviation and its ratio to the mean (the seed-to-seed scatter); the least-squares slope of the
    strain against log10 N over every seed's value, with its standard error, and t = slope / s.e.
    (|t| < 2: no dependence on N that the scatter can resolve, at 95 % for normal scatter); and
    for each pair of sizes Welch's t of the difference of their means.  Failed points (no
    equilibrium) are left out and counted."""
    per = {}
    xs, ys = [], []
    for n in sorted(curves):
        vals = []
        for c in curves[n]:
            for r in c["rows"]:
                if abs(r["dsigma1"] - dsigma1_psi * PSI) < 1e-6 * PSI:
                    if r["state"] != "failed" and r[key] is not None:
                        vals.append(float(r[key]))
        if not vals:
            continue
        v = np.asarray(vals)
        sd = float(np.std(v, ddof=1)) if v.size > 1 else None
        per[n] = {"seeds": int(v.size), "mean": float(v.mean()), "sd": sd,
                  "scatter": None if sd is None else sd / abs(float(v.mean())), "values": vals,
                  "failed": len(curves[n]) - int(v.size)}
        xs += [np.log10(n)] * v.size
        ys += vals
    out = {"dsigma1_psi": dsigma1_psi, "strain": key, "sizes": per}
    x, y = np.asarray(xs), np.asarray(ys)
    if len(per) >= 2 and x.size >= 3:
        a = np.vstack([x - x.mean(), np.ones_like(x)]).T
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        resid = y - a @ coef
        s2 = float(resid @ resid) / (x.size - 2)
        se = (s2 / float(((x - x.mean()) ** 2).sum())) ** 0.5
        out["slope_per_decade"] = float(coef[0])
        out["slope_se"] = se
        out["slope_t"] = float(coef[0]) / se if se > 0 else None
        out["slope_relative"] = float(coef[0]) / abs(float(y.mean()))
    pairs = []
    sizes = sorted(per)
    for i, a_n in enumerate(sizes):
        for b_n in sizes[i + 1:]:
            a, b = per[a_n], per[b_n]
            if a["sd"] is None or b["sd"] is None:
                continue
            se = (a["sd"] ** 2 / a["seeds"] + b["sd"] ** 2 / b["seeds"]) ** 0.5
            pairs.append({"sizes": [a_n, b_n], "difference": b["mean"] - a["mean"],
                          "welch_t": (b["mean"] - a["mean"]) / se if se > 0 else None})
    out["pairs"] = pairs
    return out


def report(root: str) -> None:
    res = os.path.join(root, "results")
    curves = {}
    tag = "" if _prefix() == "uniform" else _prefix() + "-"
    # the curves of this run's servo criterion (``--servo-tol``: files ``curve-tol<T>-…``)
    kind = "curve" if SERVO["tol"] is None else f"curve-tol{SERVO['tol']:g}"
    print(f"# packings {_prefix()}-N-seedK (preparation friction {PREP['friction']:g}), {kind}")
    for f in sorted(glob.glob(os.path.join(res, f"{kind}-{tag}[0-9]*.json"))):
        with open(f) as fh:
            c = json.load(fh)
        curves.setdefault(c["particles"], []).append(c)
    print("## triaxial curves at sigma3 = 30 psi: eps1, eps3 (1e-4) per seed; mean and sample std over seeds")

    def strain(c, key, ds):
        for r in c["rows"]:
            if abs(r["dsigma1"] - ds * PSI) < 1e-6 * PSI:
                return np.nan if r[key] is None or r["state"] == "failed" else r[key] * 1e4
        return np.nan

    for n in sorted(curves):
        cs = curves[n]
        for ds in sorted({round(r["dsigma1"] / PSI, 6) for c in cs for r in c["rows"]}):
            e1 = np.array([strain(c, "eps1", ds) for c in cs])
            e3 = np.array([strain(c, "eps3", ds) for c in cs])
            sd = float(np.nanstd(e1, ddof=1)) if np.count_nonzero(np.isfinite(e1)) > 1 else float("nan")
            print(f"N={n:5d} dsigma1={ds:4.1f} seeds={[c['seed'] for c in cs]} eps1={np.round(e1, 3).tolist()} "
                  f"mean={np.nanmean(e1):.3f} sd={sd:.3f}  eps3={np.round(e3, 3).tolist()} "
                  f"secs={[round(c['seconds']) for c in cs]} cpu={[round(c.get('cpu_seconds', -1)) for c in cs]}")
    print("## particle-count dependence (size_dependence): mean +- sd over seeds, scatter = sd/mean; "
          "slope of the strain per decade of N with its t (|t| < 2: none resolved)")
    for ds in sorted({round(r["dsigma1"] / PSI, 6) for cs in curves.values() for c in cs for r in c["rows"]}):
        if ds == 0:
            continue
        for key in ("eps1", "eps3"):
            d = size_dependence(curves, ds, key)
            sizes = "; ".join(f"N={n}: {v['mean'] * 1e4:.4f}e-4 +- {(v['sd'] or 0) * 1e4:.4f}e-4 "
                              f"({(v['scatter'] or 0) * 100:.1f} %, {v['seeds']} seeds{', ' + str(v['failed']) + ' failed' if v['failed'] else ''})"
                              for n, v in d["sizes"].items())
            slope = (f" slope {d['slope_relative'] * 100:+.1f} % of the mean per decade, t = {d['slope_t']:+.2f}"
                     if d.get("slope_t") is not None else "")
            pairs = ", ".join(f"{p['sizes'][0]}->{p['sizes'][1]} t = {p['welch_t']:+.2f}" for p in d["pairs"]
                              if p["welch_t"] is not None)
            print(f"dsigma1={ds:4.2f} {key}: {sizes};{slope}; Welch {pairs}")
    print("## moduli")
    for f in sorted(glob.glob(os.path.join(res, f"moduli-{tag}[0-9]*.json"))):
        with open(f) as fh:
            m = json.load(fh)
        print(f"N={m['particles']} seed={m['seed']} fitE={m['fit_E']} fitK={m['fit_K']} "
              f"emt={m.get('emt_exponent')} emt_mech={m.get('emt_exponent_mechanical')}")
        for r in m["rows"]:
            if r["converged"]:
                print(f"   p={r['p_psi']:6.1f} E={r['E'] / PSI:10.0f} psi K={r['K'] / PSI:10.0f} psi nu={r['nu']:.3f} "
                      f"Z={r['coordination']:.3f} Zm={r['mechanical_coordination']:.3f} steps={r['steps']} s={r['seconds']:.0f}")
    for f in sorted(glob.glob(os.path.join(res, f"surrogate-{tag}[0-9]*.json"))):
        with open(f) as fh:
            print("## surrogate", json.dumps(json.load(fh)))


def packings(root: str) -> list:
    """How each packing of ``root`` (this run's prefix) was made and what it is: written to
    ``root``/packings.json (the summary kept in docs/data/dem_random) and printed."""
    from virtual_lab.specimen.dem.packing import load_packing

    rows = []
    for f in sorted(glob.glob(os.path.join(root, f"{_prefix()}-[0-9]*-seed*.npz")),
                    key=lambda f: (int(os.path.basename(f).split("-")[-2]), f)):
        m = load_packing(f).metadata
        d = m["description"]
        servo = m.get("servo", [])
        row = {"file": os.path.basename(f), "particles": m["particles"], "seed": m["seed"],
               "method": m.get("method", "servo"), "servo_gain": m.get("servo_gain", 1.0), "steps": m["steps"],
               "compression": m.get("compression"), "servo_steps": [r["steps"] for r in servo],
               "unloading": m.get("unloading"),
               "final_servo": {k: servo[-1][k] for k in ("steps", "converged", "stress_error", "unbalanced")} if servo else None,
               "generation_cpu_seconds": m.get("generation_cpu_seconds"), "generation_seconds": m.get("generation_seconds"),
               **{k: d[k] for k in ("void_ratio", "solid_fraction", "coordination", "mechanical_coordination", "rattlers",
                                    "fabric_anisotropy")}}
        rows.append(row)
        print(f"{row['file']}: {row['method']} gain {row['servo_gain']:g}, {row['steps']} steps (servo {row['servo_steps']}, "
              f"unloading {(row['unloading'] or {}).get('steps')}), CPU {row['generation_cpu_seconds'] or float('nan'):.1f} s, "
              f"e {row['void_ratio']:.4f}, phi {row['solid_fraction']:.4f}, Z {row['coordination']:.3f}, "
              f"Zm {row['mechanical_coordination']:.3f}, rattlers {row['rattlers']}")
    _write(os.path.join(root, "packings.json"), rows)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("make", "curve", "moduli", "surrogate", "report", "packings"))
    ap.add_argument("particles", nargs="?", type=int)
    ap.add_argument("seed", nargs="?", type=int)
    ap.add_argument("--dir", default="/work/dem_packings")
    ap.add_argument("--pressures", default=None, help="mean stresses [psi] of the moduli (default: PRESSURES)")
    ap.add_argument("--prep-friction", type=float, default=MATERIAL["friction"],
                    help="friction while compressing (default: the material's 0.5, loose; 0: dense)")
    ap.add_argument("--method", choices=("auto", "servo", "overcompress"), default="auto",
                    help="dense preparation method of generate.random_packing (default auto: servo)")
    ap.add_argument("--servo-gain", type=float, default=None,
                    help="gain of the preparation's servo (default: generate.SERVO_GAIN of the method)")
    ap.add_argument("--jam-force-tol", type=float, default=None,
                    help="unbalanced-force criterion of the overcompression at 16 sigma3 (default: the servo's 1e-4)")
    ap.add_argument("--jam-stress-tol", type=float, default=None,
                    help="stress criterion of the overcompression at 16 sigma3 (default: generate's 0.01)")
    ap.add_argument("--unload-friction", action="store_true",
                    help="the overcompressed packing unloaded with the material's friction (generate.random_packing)")
    ap.add_argument("--servo-tol", type=float, default=None,
                    help="servo stress and unbalanced-force tolerance of the curves (default: the random packings' 1e-3)")
    ap.add_argument("--dsigma1", default=None, help="deviator stresses [psi] of the curve (default: DSIGMA1)")
    args = ap.parse_args(argv)
    root = _dir(args)
    PREP["friction"] = args.prep_friction
    PREP["method"] = args.method
    PREP["servo_gain"] = args.servo_gain
    PREP["jam_force_tol"] = args.jam_force_tol
    PREP["jam_stress_tol"] = args.jam_stress_tol
    PREP["unload_friction"] = args.unload_friction
    SERVO["tol"] = args.servo_tol
    if args.what == "report":
        report(root)
        return 0
    if args.what == "packings":
        packings(root)
        return 0
    if args.what != "make":
        make(root, args.particles, args.seed)
    if args.what == "curve" and args.dsigma1:
        out = curve(root, args.particles, args.seed, [float(x) for x in args.dsigma1.split(",")])
    elif args.what == "moduli" and args.pressures:
        out = moduli(root, args.particles, args.seed, [float(x) for x in args.pressures.split(",")])
    else:
        out = {"make": make, "curve": curve, "moduli": moduli, "surrogate": surrogate}[args.what](root, args.particles, args.seed)
    if isinstance(out, dict):
        print(json.dumps({k: v for k, v in out.items() if k not in ("rows",)})[:2000])
    return 0


if __name__ == "__main__":
    sys.exit(main())
