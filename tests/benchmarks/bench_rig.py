"""Benchmark: one recorded 2-s cycle of the virtual rig (rigs/tti-1966.toml, full fidelity).

Run ``python tests/benchmarks/bench_rig.py`` (about a minute; ``--quick``: the per-cycle figures
only; ``--contact-path``: the 1,000,000-step contact path of bench_specimen.py, wall against CPU).  ``--before DIR`` also times a checkout of the code before the speed work (``git archive
90c874c | tar -x -C DIR``) in a subprocess, alternating with this tree so both see the same load
on the shared machine.  Prints figures, asserts nothing about time (docs/conventions.md "Tests").
Every time is given as CPU time of the process (``time.process_time``) and wall time; the
machine is shared, so the load average is printed with them.  What is measured:

1. ``Rig.record_cycle`` at full fidelity (the rig file's internal rate and specimen points,
   2 kHz and 96 since the speed-error study; for comparison also at the earlier 10 kHz and 48
   points): timer and valve, hydraulics
   coupled to the specimen, the specimen solves, cell compliance, both bridges and balance
   units with the shunt-calibration steps, galvanometers, paper, the reader, the burette —
   best of 5 after a warm-up, each on a fresh rig (same seed, same work); and the same cycle
   as the 2nd … 21st of one rig (the steady state of a run: the rig's per-grid constants made);
2. the same with the galvanometers at their static gain (``spec.with_fidelity(galvanometer=
   "static")``), and the difference in the peak of the deflection (head) trace during the load
   pulse between the two, read as recorded (0.01-in reader) and read at every sample (ideal
   reader, to see the galvanometer's own effect);
3. how the cost grows: recorded cycles, unrecorded cycles (``record=False``: the loading chain
   only) and ``Rig.advance`` cycles (the specimen only), each at three counts on one rig, the
   exponent the slope of log time against log count; peak resident memory;
4. where the time goes: cProfile cumulative times of the two chains (``LoadingChain.run``,
   ``MeasurementChain.measure``), the hydraulics (``RamHydraulics.drive``: the compiled trapezoid,
   or scipy's Radau with ``hydraulic_solver = "radau"``), the specimen solves
   (``solve_stress_path``), the visicorder (``Visicorder.record``, including the galvanometers),
   the galvanometers alone and the reader.

"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import os
import pstats
import resource
import subprocess
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
if "--worker" in sys.argv:  # timing another tree: its code first on the path
    ROOT = Path(sys.argv[sys.argv.index("--worker") + 1]).resolve()
sys.path.insert(0, str(ROOT))

from virtual_lab.rig.rig import PULSE_START, Rig, shunt_window  # noqa: E402
from virtual_lab.rig.rigfile import load_rig  # noqa: E402
from virtual_lab.specimen.contact import Material  # noqa: E402
from virtual_lab.specimen.models import make_model  # noqa: E402

PSI = 6894.757293168  # [Pa]
IN = 0.0254  # [m]
SIGMA3 = 20 * PSI
DEVIATOR = 10 * PSI
SEED = 1
REPEAT = 5

#: (label, file suffix, function name) of the stages reported from the profile
STAGES = (
    ("loading chain", "rig/loading.py", "run"),
    ("  hydraulics (RamHydraulics.drive)", "hardware/hydraulics.py", "drive"),
    ("specimen paths (solve_stress_path)", "specimen/models.py", "solve_stress_path"),
    ("specimen solves (solve_stress)", "specimen/models.py", "solve_stress"),
    ("load-path spline (LoadPath, compiled)", "hardware/hydraulics.py", "__init__"),
    ("strain interpolation (pchip, compiled)", "rig/_pchip.py", "pchip"),
    ("measurement chain", "rig/measurement.py", "measure"),
    ("visicorder.record (with galvanometers)", "hardware/visicorder.py", "record"),
    ("  galvanometer.respond", "hardware/galvanometer.py", "respond"),
    ("reader.read", "hardware/reader.py", "read"),
    ("bridge balance (output + shunt step)", "hardware/bridge_balance.py", "add_calibration_step"),
)


SHUNT_WINDOW = shunt_window(PULSE_START + 0.2, 2.0)


def fresh_rig(spec, static_paper: bool = False) -> Rig:
    model = make_model("fcc", "consistent", Material(10e6 * PSI, 0.2, 0.5, 0.1 * IN))
    return Rig(spec, model, SIGMA3, seed=SEED)


def time_cycle(spec, static_paper: bool = False) -> tuple[float, object]:
    fresh_rig(spec, static_paper).record_cycle(DEVIATOR)  # warm-up (caches, lazy imports)
    best, result = float("inf"), None
    for _ in range(REPEAT):
        rig = fresh_rig(spec, static_paper)
        t0 = time.perf_counter()
        result = rig.record_cycle(DEVIATOR)
        best = min(best, time.perf_counter() - t0)
    return best, result


def cycle_costs(spec, repeat: int = 7) -> dict[str, float]:
    """Best CPU and wall time [s] of one recorded cycle: on a fresh rig (its first cycle), and
    as the 2nd … of one rig (what a run repeats); unrecorded and advance cycles of one rig."""
    out = {}
    fresh_rig(spec).record_cycle(DEVIATOR)  # warm-up
    for label, make in (("fresh", None), ("steady", fresh_rig(spec))):
        cpu = wall = float("inf")
        for _ in range(repeat):
            rig = make if make is not None else fresh_rig(spec)
            w0, c0 = time.perf_counter(), time.process_time()
            rig.record_cycle(DEVIATOR)
            cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
        out[f"{label} cpu"], out[f"{label} wall"] = cpu, wall
    rig = fresh_rig(spec)
    for label, run in (("unrecorded", lambda: rig.record_cycle(DEVIATOR, record=False)),
                       ("advance", lambda: rig.advance(DEVIATOR, 1))):
        cpu = wall = float("inf")
        for _ in range(repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            run()
            cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
        out[f"{label} cpu"], out[f"{label} wall"] = cpu, wall
    return out


def growth(spec, sizes=(5, 20, 80)) -> dict[str, list[float]]:
    """CPU time [s] of n recorded, unrecorded and advance cycles on one rig, n in sizes."""
    out = {"recorded": [], "unrecorded": [], "advance": []}
    for n in sizes:
        for kind, run in (("recorded", lambda r: r.record_cycle(DEVIATOR)),
                          ("unrecorded", lambda r: r.record_cycle(DEVIATOR, record=False)),
                          ("advance", lambda r: r.advance(DEVIATOR, 1))):
            rig = fresh_rig(spec)
            rig.record_cycle(DEVIATOR)
            c0 = time.process_time()
            for _ in range(n):
                run(rig)
            out[kind].append(time.process_time() - c0)
    return out


def exponent(sizes, times) -> float:
    """Slope of log time against log size (least squares)."""
    x, y = [math.log(v) for v in sizes], [math.log(v) for v in times]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def worker() -> int:
    """``--worker TREE``: print this tree's cycle costs as JSON (for ``--before``)."""
    spec = load_rig(ROOT / "rigs" / "tti-1966.toml")
    out = cycle_costs(spec)
    out.update({f"profile {k}": v for k, v in profile(spec).items()})
    print(json.dumps(out))
    return 0


def compare(before: str, rounds: int = 3) -> None:
    """Cycle costs of this tree and of the tree ``before``, alternating subprocesses; best of
    the rounds."""
    here = Path(__file__).resolve().parents[2]
    best = {}
    for _ in range(rounds):
        for label, tree in (("after", here), ("before", Path(before).resolve())):
            env = dict(os.environ, PYTHONPATH=str(tree))
            res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(tree)], env=env,
                                 capture_output=True, text=True, check=True)
            for k, v in json.loads(res.stdout.strip().splitlines()[-1]).items():
                best[(label, k)] = min(best.get((label, k), float("inf")), v)
    print(f"before ({before}) and after (this tree), best of {rounds} alternating processes, load average "
          f"{os.getloadavg()[0]:.1f}:")
    print(f"  {'':28s} {'before CPU':>11s} {'after CPU':>10s} {'before wall':>12s} {'after wall':>11s}  ratio (CPU)")
    for kind, text in (("fresh", "recorded cycle, fresh rig"), ("steady", "recorded cycle, 2nd … of a rig"),
                       ("unrecorded", "unrecorded cycle"), ("advance", "advance (specimen only)")):
        b, a = best[("before", f"{kind} cpu")], best[("after", f"{kind} cpu")]
        print(f"  {text:28s} {b * 1e3:8.2f} ms {a * 1e3:7.2f} ms {best[('before', f'{kind} wall')] * 1e3:9.2f} ms "
              f"{best[('after', f'{kind} wall')] * 1e3:8.2f} ms  {b / a:5.2f}x")
    print("  by stage, cProfile cumulative CPU time per cycle (10 cycles of one rig; profiling adds overhead), "
          "best of the rounds:")
    order = [k for label, k in best if label == "after" and k.startswith("profile ")]
    for key in order:
        b, a = best.get(("before", key)), best[("after", key)]
        unit, scale = ("", 1.0) if key.endswith("per cycle") else (" ms", 1e3)
        print(f"    {key[8:]:40s} {'—' if b is None else f'{b * scale:9.2f}{unit}':>12s} {a * scale:9.2f}{unit}")


def peak_deflection(result) -> float:
    """Peak of the deflection trace above its first reading during the load pulse [m of paper]."""
    t = result.cycle.time
    trace = result.cycle.traces["deflection"][t < SHUNT_WINDOW[0]]
    return float(trace.max() - trace[0])


def profile(spec, cycles: int = 10) -> dict[str, float]:
    """cProfile cumulative CPU time per cycle [s] of the stages, over ``cycles`` recorded cycles of
    one rig (after its first), and the Python-level calls per cycle."""
    rig = fresh_rig(spec)
    rig.record_cycle(DEVIATOR)
    prof = cProfile.Profile(time.process_time)  # CPU time: the machine is shared
    prof.enable()
    for _ in range(cycles):
        rig.record_cycle(DEVIATOR)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = max(v[3] for v in stats.values())
    out = {"record_cycle (total)": total / cycles}
    for label, suffix, name in STAGES:
        out[label] = sum(v[3] for (file, _, func), v in stats.items()
                         if func == name and file.replace("\\", "/").endswith(suffix)) / cycles
    out["function calls per cycle"] = sum(v[1] for v in stats.values()) / cycles
    return out


def earlier_settings(spec):
    """The rig at the settings before the speed-error study's choice: 10 kHz, 48 specimen points."""
    out = spec.replace_values({"rig.internal_rate": 10_000.0, "rig.specimen_points": 48})
    assert (out.params["rig"].internal_rate, out.params["rig"].specimen_points) == (10000, 48)
    return out


def contact_path_check(n: int = 1_000_000, repeat: int = 3) -> None:
    """``--contact-path``: the 1,000,000-step cyclic contact path of bench_specimen.py (N and T
    varying) in wall and CPU time, split into the compiled kernel and the Python that builds the
    result, with the process's page faults: whether wall time beyond CPU time is this process's
    own (system time, faults) or the shared machine's."""
    import numpy as np

    import virtual_lab.specimen.contact as contact

    k = np.arange(n)
    N0 = 2 * 4.4482216152605
    N = N0 * (1 + 0.5 * np.sin(2 * np.pi * k / 50.0 + 1.0))
    T = 0.3 * N0 * 0.6 * np.sin(2 * np.pi * k / 50.0)  # the path of bench_specimen.contact_paths
    mat = contact.Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
    contact.contact_path(mat, N[:100], T[:100])  # kernels loaded
    before = resource.getrusage(resource.RUSAGE_SELF)
    rows = {"whole contact_path": [], "kernel (md_path)": []}
    for _ in range(repeat):
        for label, run in (("whole contact_path", lambda: contact.contact_path(mat, N, T)),
                           ("kernel (md_path)", lambda: contact.K.md_path(N, T, float(mat.estar), float(mat.gp),
                                                                          float(mat.rstar), float(mat.f), 16, False))):
            w0, c0 = time.perf_counter(), time.process_time()
            run()
            rows[label].append((time.perf_counter() - w0, time.process_time() - c0))
    after = resource.getrusage(resource.RUSAGE_SELF)
    print(f"1,000,000-step contact path, N and T varying, best of {repeat} (load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores):")
    for label, ts in rows.items():
        print(f"  {label:22s} wall {min(t[0] for t in ts):6.3f} s   CPU {min(t[1] for t in ts):6.3f} s")
    print(f"  over the {2 * repeat} runs: user {after.ru_utime - before.ru_utime:.2f} s, system "
          f"{after.ru_stime - before.ru_stime:.2f} s, minor faults {after.ru_minflt - before.ru_minflt}, "
          f"major faults {after.ru_majflt - before.ru_majflt}; peak resident {peak_mib():.0f} MiB")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the per-cycle figures only")
    ap.add_argument("--before", metavar="DIR", help="also time the checkout DIR (the code before), alternating")
    ap.add_argument("--contact-path", action="store_true",
                    help="only the 1,000,000-step contact path of bench_specimen.py, wall against CPU time")
    ap.add_argument("--worker", metavar="TREE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker()
    if args.contact_path:
        contact_path_check()
        return 0
    spec = load_rig(ROOT / "rigs" / "tti-1966.toml")
    costs = cycle_costs(spec)
    print(f"one cycle at the rig defaults (rigs/tti-1966.toml, fcc consistent, seed {SEED}), best of 7, "
          f"load average {os.getloadavg()[0]:.1f}:")
    for kind, text in (("fresh", "recorded cycle, fresh rig"), ("steady", "recorded cycle, 2nd … of a rig"),
                       ("unrecorded", "unrecorded cycle (record=False)"), ("advance", "advance (specimen only)")):
        print(f"  {text:34s} CPU {costs[kind + ' cpu'] * 1e3:7.2f} ms   wall {costs[kind + ' wall'] * 1e3:7.2f} ms")
    print(f"  peak resident memory {peak_mib():.0f} MiB")
    if args.before:
        compare(args.before)
    if args.quick:
        return 0
    sizes = (5, 20, 80)
    g = growth(spec, sizes)
    print(f"how the cost grows (CPU time of n cycles on one rig, n = {', '.join(map(str, sizes))}):")
    for kind, ts in g.items():
        print(f"  {kind:11s} " + ", ".join(f"{t * 1e3:8.1f} ms" for t in ts)
              + f"   per cycle {ts[-1] / sizes[-1] * 1e3:6.2f} ms, exponent {exponent(sizes, ts):.2f}")
    print(f"  peak resident memory after {sum(sizes) * 3 + 3} more cycles: {peak_mib():.0f} MiB")
    rate = spec.params["rig"].internal_rate
    print(f"rig {spec.name}: internal rate {rate:g} Hz, {spec.params['rig'].specimen_points} specimen points, "
          f"{spec.params['timer'].period:g}-s cycle, "
          f"fcc consistent specimen E = 10e6 psi, sigma3 = 20 psi, deviator = 10 psi, seed {SEED}")
    print(f"time per recorded cycle, best of {REPEAT} after a warm-up:")
    rows = []
    for label, s, static_paper in (
            ("full fidelity", spec, False),
            ("galvanometers at static gain", spec.with_fidelity(galvanometer="static"), False),
            ("full fidelity, 10 kHz and 48 points", earlier_settings(spec), False)):
        best, res = time_cycle(s, static_paper)
        res_ideal_reader = fresh_rig(s.with_fidelity(reader="ideal"), static_paper).record_cycle(DEVIATOR)
        rows.append((label, best, res, res_ideal_reader))
        print(f"  {label:36s} {best * 1e3:8.1f} ms   ({res.cycle.time.size} readings, "
              f"{len(res.events)} events, flags {res.cycle.flags or 'none'})")

    sens = fresh_rig(spec).channels["deflection"].calibration.sensitivity  # [m of paper per m of head]
    full = rows[0]
    print("peak of the deflection trace during the pulse (above its rest reading):")
    print(f"  {'':36s} {'as read [in]':>14s} {'every sample [in]':>18s} {'head, every sample [in]':>24s}")
    for label, _, res, res_i in rows:
        print(f"  {label:36s} {peak_deflection(res) / IN:14.5f} {peak_deflection(res_i) / IN:18.6f} "
              f"{peak_deflection(res_i) / sens / IN:24.4e}")
    for label, _, res, res_i in rows[1:]:
        d_read = (peak_deflection(res) - peak_deflection(full[2])) / IN
        d_all = (peak_deflection(res_i) - peak_deflection(full[3])) / IN
        print(f"  difference {label} - full: {d_read:+.5f} in as read, {d_all:+.6f} in of paper at every sample "
              f"({d_all * IN / sens / IN:+.3e} in of head movement, "
              f"{d_all / (peak_deflection(full[3]) / IN) * 100:+.2f} % of the full-fidelity peak)")

    print("time by stage (cProfile cumulative CPU time per cycle, 10 full-fidelity cycles of one rig; profiling adds overhead):")
    for label, seconds in profile(spec).items():
        print(f"  {label:40s} {seconds:8.0f}" if label.endswith("per cycle") else f"  {label:40s} {seconds * 1e3:8.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
