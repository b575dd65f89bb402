"""Benchmark: the DEM specimen on LAMMPS, time per converged stress point and cost per
particle-step, for 500, 2,000 and 8,000 spheres on 1 and 2 MPI ranks.

Run ``python tests/benchmarks/bench_dem.py [--sizes 500,2000,8000] [--ranks 1,2] [--points 1,2]
[--cache DIR] [--out FILE]``.  Prints figures (and appends them as JSON lines to ``--out``);
asserts nothing (conventions: wall-clock time is never asserted).

Packings: one random packing of 500 uniform spheres (d = 0.2 in, E = 10e6 psi, ν = 0.2, f = 0.5,
seed 1, compressed from a gas to σ3 = 30 psi by ``random_packing``'s defaults; made once and kept
in the cache directory, the same file as tests/benchmarks/dem_random_study.py's) and its
periodic copies tiled 2×2×1 (2,000) and 4×2×2 (8,000), which start without contact history and are
brought to σ3 by the hydrostatic servo.  The tiled copies cost what a packing of their size costs
per step; their steps per point are those of copies of the 500-sphere packing.

Figures printed, per size and ranks: µs per particle-step (a held run of 1,000 steps; wall
time, and the CPU time of rank 0, which is what a dedicated core would take), seconds
and steps of the hydrostatic state and of each triaxial point (Δσ1 = ``--points`` psi, 1 and 2 by
default; below the yield of the packing, which sets in between 2 and 4 psi) with the servo's criterion (1e-3 stress error, 1e-3 unbalanced force), the mean time per
converged point, and the load average of the machine before the run (other jobs share the cores).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

PSI = 6894.757293168
TILES = {500: (1, 1, 1), 2000: (2, 2, 1), 8000: (4, 2, 2)}


def base_packing(cache: str) -> str:
    from virtual_lab.specimen.dem.generate import random_packing
    from virtual_lab.specimen.dem.packing import save_packing

    path = os.path.join(cache, "uniform-500-seed1.npz")
    if not os.path.exists(path):
        t = time.perf_counter()
        pk = random_packing("uniform", 500, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI)
        save_packing(pk, path)
        print(f"# generated the 500-sphere packing in {time.perf_counter() - t:.0f} s, "
              f"{pk.metadata['steps']} steps", flush=True)
    return path


def sized_packing(cache: str, n: int) -> str:
    from virtual_lab.specimen.dem.packing import load_packing, save_packing, tile

    base = base_packing(cache)
    if n == 500:
        return base
    path = os.path.join(cache, f"uniform-{n}-tiled.npz")
    if not os.path.exists(path):
        save_packing(tile(load_packing(base), TILES[n]), path)
    return path


def worker(path: str, points) -> None:
    """Runs on every rank (under mpiexec); rank 0 prints one JSON line."""
    from virtual_lab.specimen.factory import make_specimen

    model = make_specimen("dem", packing=path)
    eng = model.engine
    out = {"particles": eng.n, "ranks": eng.ranks, "points": []}
    if points:
        t, c = time.perf_counter(), time.process_time()
        ok = bool(model.hydrostatic(30 * PSI)[0])
        out["hydrostatic"] = {"seconds": time.perf_counter() - t, "cpu_seconds": time.process_time() - c,
                              "steps": model.reports[-1]["steps"], "converged": ok}
    else:  # the cost per particle-step only, on the packing as loaded
        out["hydrostatic"] = {"seconds": 0.0, "cpu_seconds": 0.0, "steps": 0, "converged": False}
    for d in points:
        t, c = time.perf_counter(), time.process_time()
        ok = bool(model.solve_stress((30 + d) * PSI, 30 * PSI)[0])
        rep = model.reports[-1]
        out["points"].append({"dsigma1_psi": d, "seconds": time.perf_counter() - t,
                              "cpu_seconds": time.process_time() - c, "steps": rep["steps"],
                              "converged": ok, "eps1": float(model.eps[0, 0])})
    eng.run(10)
    t, c = time.perf_counter(), time.process_time()
    eng.run(1000)
    out["us_per_particle_step"] = (time.perf_counter() - t) / (1000 * eng.n) * 1e6
    # CPU time of this rank: on cores shared with other jobs, the wall time measures the load
    out["cpu_us_per_particle_step"] = (time.process_time() - c) / (1000 * eng.n) * 1e6
    rank = eng.rank
    model.close()
    if rank == 0:
        print("RESULT " + json.dumps(out), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="500,2000,8000")
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--points", default="1,2", help="deviator stresses [psi] of the triaxial points "
                    "('' : only the cost per particle-step, on the packing as loaded)")
    ap.add_argument("--cache", default="/work/dem_packings")
    ap.add_argument("--out", default=None, help="append every result as a JSON line to this file")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, [float(x) for x in args.points.split(",") if x.strip()])
        return
    from virtual_lab.specimen.dem.engine import WORKDIR_VARIABLE, mpiexec_path

    os.makedirs(args.cache, exist_ok=True)
    print("particles ranks  us/particle-step  hydrostatic[s] (steps)  point 2 psi [s] (steps)  "
          "... per point [s] (steps)  mean s/point  load average")
    for n in (int(x) for x in args.sizes.split(",")):
        path = sized_packing(args.cache, n)
        for ranks in (int(x) for x in args.ranks.split(",")):
            with tempfile.TemporaryDirectory() as work:
                env = dict(os.environ, **{WORKDIR_VARIABLE: work})
                cmd = [sys.executable, __file__, "--worker", path, "--points", args.points]
                load = os.getloadavg()[0]
                if ranks > 1:
                    cmd = [mpiexec_path(), "-n", str(ranks), *cmd]
                done = subprocess.run(cmd, env=env, capture_output=True, text=True)
            line = [x for x in done.stdout.splitlines() if x.startswith("RESULT ")]
            if not line:
                print(f"{n:9d} {ranks:5d}  failed: {done.stderr.strip().splitlines()[-1:]}")
                continue
            r = json.loads(line[0][7:])
            r["load_average"] = load
            if args.out:
                with open(args.out, "a") as fh:
                    fh.write(json.dumps(r) + "\n")
            h, p = r["hydrostatic"], r["points"]
            conv = [q["seconds"] for q in p if q["converged"]]
            mean = sum(conv) / len(conv) if conv else float("nan")
            print(f"{r['particles']:9d} {ranks:5d}  {r['us_per_particle_step']:7.3f} (cpu {r['cpu_us_per_particle_step']:.3f})  "
                  f"{h['seconds']:10.1f} ({h['steps']:7d})  "
                  + "  ".join(f"{q['seconds']:10.1f} cpu {q['cpu_seconds']:.1f} ({q['steps']:7d}){'' if q['converged'] else ' NC'}"
                              for q in p)
                  + f"  {mean:10.1f}  load {load:.1f}", flush=True)


if __name__ == "__main__":
    main()
