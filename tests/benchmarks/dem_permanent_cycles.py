"""The DEM specimen's permanent strain per load cycle — what an elastic surrogate does not carry
on unrecorded cycles (docs/dem.md "Permanent strain on unrecorded cycles").  A measuring script,
not collected by pytest.

Each cycle is two servo points from the hydrostatic state at σ3: the peak σ1 = σ3 + Δσ1, then
back to the rest σ1 = σ3; the permanent strain after cycle N is the strain at the rest counted
from the hydrostatic state.  ``summary`` fits (``specimen.dem.permanent.fit_permanent``), on the
first K cycles, a power law
ε_p = a N^b (Monismith, Ogawa & Freeme 1975, TRR 537), Tseng & Lytton's ε_p = ε0 exp(−(ρ/N)^β)
(1989, ASTM STP 1016, 154–172) and a straight line through cycles 2..K, and gives each one's
largest error on the later cycles relative to the largest permanent strain there::

    python tests/benchmarks/dem_permanent_cycles.py run random 30 2 30 --tol 1e-4 > r.json
    python tests/benchmarks/dem_permanent_cycles.py run lattice 6 20 20 > l.json
    python tests/benchmarks/dem_permanent_cycles.py summary r.json --fit 10

``random``: ``--packing FILE`` (default tests/validation/data/dem/uniform-100-seed1.npz, 100
uniform spheres; its material);
``lattice``: the fcc lattice of 2³ cells of the shipped scene (E = 10e6 psi, ν = 0.2, f = 0.5).
``--tol``: the servo's stress and force tolerance (default: the packing kind's).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

PSI = 6894.757293168
ROOT = Path(__file__).resolve().parents[2]


DEFAULT_PACKING = ROOT / "tests/validation/data/dem/uniform-100-seed1.npz"


def run(kind: str, cycles: int, deviator_psi: float, sigma3_psi: float, tol: float | None,
        packing: str | None = None) -> dict:
    from virtual_lab.specimen.dem.servo import ServoSettings
    from virtual_lab.specimen.factory import make_specimen

    servo = None if tol is None else ServoSettings(stress_tol=tol, force_tol=tol)
    if kind == "random":
        packing = str(packing or DEFAULT_PACKING)
        sp = make_specimen("dem", packing=packing, servo=servo)
    else:
        sp = make_specimen("dem", packing={"lattice": "fcc", "cells": 2, "radius": 0.00254, "sigma3": 30 * PSI},
                           modulus=10e6 * PSI, poisson=0.2, friction=0.5, servo=servo)
    s3, dev = sigma3_psi * PSI, deviator_psi * PSI
    t = time.process_time()
    try:
        ok = bool(np.all(sp.hydrostatic(s3)))
        rest0 = sp.eps[0].copy()
        rows = []
        for n in range(1, cycles + 1):
            up = bool(np.all(sp.solve_stress(s3 + dev, s3)))
            peak = sp.eps[0].copy()
            down = bool(np.all(sp.solve_stress(s3, s3)))
            rest = sp.eps[0].copy()
            rows.append({"N": n, "converged": up and down, "peak": (peak - rest0).tolist(),
                         "rest": (rest - rest0).tolist(), "steps": [r["steps"] for r in sp.reports[-2:]]})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    finally:
        sp.close()
    return {"kind": kind, "packing": packing, "sigma3_psi": sigma3_psi, "deviator_psi": deviator_psi, "tol": tol, "hydrostatic_ok": ok,
            "cpu_s": time.process_time() - t, "load": os.getloadavg(), "cycles": rows}


def summary(d: dict, k: int) -> str:
    from virtual_lab.errors import InputError
    from virtual_lab.specimen.dem.permanent import FORMS, fit_permanent

    n = np.array([r["N"] for r in d["cycles"]], float)
    ep = np.array([r["rest"][0] for r in d["cycles"]])
    res = np.array([r["peak"][0] - r["rest"][0] for r in d["cycles"]])
    inc = np.diff(np.concatenate([[0.0], ep]))
    lines = [f"{d['kind']} tol {d['tol']} cpu {d['cpu_s']:.1f} s load {d['load'][0]:.2f} cycles {n.size} "
             f"all converged {all(r['converged'] for r in d['cycles'])}",
             f"  resilient eps1 {res.min():.3e} .. {res.max():.3e}",
             "  permanent eps1 increments [1e-6]: " + " ".join(f"{x * 1e6:.2f}" for x in inc)]
    if k < n.size:
        for form in FORMS:
            try:
                f = fit_permanent(n, ep, k, form)
            except InputError as exc:
                lines.append(f"  {form}: {exc}")
                continue
            lines.append(f"  {form} on cycles 1-{k}: " + ", ".join(f"{p:.4g}" for p in f.params)
                         + f"; fit rms {f.rms:.4f}; on {k + 1}-{n.size}: max {f.held_out['max']:.4f}, "
                         f"rms {f.held_out['rms']:.4f}")
        slope, icpt = np.polyfit(n[1:k], ep[1:k], 1)
        w = float(np.abs(ep[k:]).max()) or 1.0
        lines.append(f"  line (cycles 2-{k}) slope {slope:.3e}: max {np.abs(icpt + slope * n[k:] - ep[k:]).max() / w:.4f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("kind", choices=("random", "lattice"))
    r.add_argument("cycles", type=int)
    r.add_argument("deviator_psi", type=float)
    r.add_argument("sigma3_psi", type=float)
    r.add_argument("--tol", type=float, default=None)
    r.add_argument("--packing", default=None, help="packing file of 'random' (default: the 100-sphere seed 1)")
    s = sub.add_parser("summary")
    s.add_argument("file")
    s.add_argument("--fit", type=int, default=10, help="cycles the laws are fitted on (the later ones measure)")
    args = ap.parse_args(argv)
    if args.what == "run":
        print(json.dumps(run(args.kind, args.cycles, args.deviator_psi, args.sigma3_psi, args.tol, args.packing)))
    else:
        print(summary(json.loads(Path(args.file).read_text()), args.fit))
    return 0


if __name__ == "__main__":
    sys.exit(main())
