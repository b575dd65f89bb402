"""Benchmark: the replay engine on the shipped protocols, and full fidelity against the default.

Run ``python tests/benchmarks/bench_protocols.py [--full-reps N] [--skip-full]``.  Prints
figures, asserts nothing about time (docs/conventions.md "Tests").  Every run goes through
:func:`virtual_lab.protocols.engine.run_protocol` in this process (after a warm-up run, so
numba's compiled kernels and pint's registry are loaded), on the default rig
``rigs/tti-1966.toml``, seed 0, writing its run file to a temporary folder.  What is measured:

(a) ``protocols/tti_1966_repetitive.protocol`` as shipped: a million 0.2 s / 1.8 s pulses with
    the 19 height/volume readings and the 12 dynamic records of report 99-1, Ch. IV "Repetitive
    Testing Procedures" — wall time (target 10 s), and the command line end to end
    (``python -m virtual_lab run ... --quiet`` in a subprocess, start-up included);
(b) ``protocols/aashto_t307_base.protocol`` (AASHTO T 307 Table 1: 500 conditioning + 15 x 100
    haversine pulses, the last five of each recorded, 75 records) — wall time (target 5 s),
    and the command line end to end;
(c) the 1966 repetitive protocol cut to 10 000 repetitions (``cycles=10000``, same schedule:
    records at 325, 650, 1300, 2500, 5000, 10000) with ``fidelity="full"`` against the default
    ``"auto"``: the speed ratio, and the largest difference in every recorded quantity —
    paper traces [in], truth strains and head movement, the burette and dial readings, and the
    reduced quantities per cycle (``virtual_lab.reduction.reduce_record``: resilient and secant
    modulus, resilient and permanent strain, cyclic deviator).  A full-fidelity cycle of the
    default rig runs the hydraulic ODE (0.03 s with the current rig module, 0.25 s with an
    earlier one): when
    a pilot of 30 full cycles projects more than 10 minutes, the comparison runs at
    ``--full-reps`` repetitions (default 700: records at 325 and 650) and the full-fidelity time
    at 10 000 repetitions is extrapolated as t_auto(10 000) + 10 000 x (t_full − t_auto)/N
    measured at N = ``--full-reps`` (printed as such).

The reduction takes the cell calibration and the confining pressure from the run file's
metadata; for a run file without them (older engines) they are given here from the rig file
(piston diameter, head weight, friction) and the protocol (σ3 = 10 psi), without a
cell-compliance correction (the same for both runs, so it cancels in the difference).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from virtual_lab.protocols.engine import run_protocol  # noqa: E402
from virtual_lab.protocols.parser import load_protocol, parse_protocol  # noqa: E402
from virtual_lab.records import read_record  # noqa: E402
from virtual_lab.rig.rigfile import load_rig  # noqa: E402

PSI = 6894.757293168  # [Pa] NIST SP 811
IN = 0.0254  # [m]
RIG = ROOT / "rigs" / "tti-1966.toml"
REPETITIVE = ROOT / "protocols" / "tti_1966_repetitive.protocol"
AASHTO = ROOT / "protocols" / "aashto_t307_base.protocol"
SHIPPED_CYCLES = "cycles=1000000"
TARGET_REPS = 10_000
PILOT_REPS = 30
BUDGET = 600.0  # [s] longest full-fidelity run this benchmark makes
TRUTH_FIELDS = ("force", "sigma1", "eps1", "eps3", "head_movement")
REDUCED = ("resilient modulus [Pa]", "secant modulus [Pa]", "M_z [Pa]", "resilient strain [-]",
           "permanent strain [-]", "deviator cyclic [Pa]", "strain peak [-]")


def repetitive(cycles: int):
    """The shipped 1966 protocol with its load step cut to ``cycles`` repetitions."""
    text = REPETITIVE.read_text(encoding="utf-8")
    if text.count(SHIPPED_CYCLES) != 1:
        raise SystemExit(f"{REPETITIVE} changed: update bench_protocols.repetitive")
    return parse_protocol(text.replace(SHIPPED_CYCLES, f"cycles={cycles}"), f"tti_1966_repetitive_{cycles}.protocol")


def timed_run(protocol, spec, out: Path, fidelity="auto"):
    t0 = time.perf_counter()
    summary = run_protocol(protocol, spec, out, seed=0, fidelity=fidelity, quiet=True)
    return time.perf_counter() - t0, summary


def cli_time(protocol_path: Path, out: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "virtual_lab", "run", str(protocol_path), "--rig", str(RIG),
                    "--out", str(out), "--quiet"], check=True, capture_output=True, cwd=out.parent)
    return time.perf_counter() - t0


def line(label, value):
    print(f"  {label:58s} {value}")


SHIPPED = (("(a) tti_1966_repetitive.protocol, 1 000 000 repetitions, rigs/tti-1966.toml", REPETITIVE, 10, "a"),
           ("(b) aashto_t307_base.protocol, 2000 repetitions (500 + 15 x 100), rigs/tti-1966.toml", AASHTO, 5, "b"))


def bench_shipped(spec, tmp: Path):
    for title, path, target, key in SHIPPED:
        print(title)
        wall, s = timed_run(load_protocol(path), spec, tmp / f"{key}.h5")
        line(f"wall time, run_protocol in process [s] (target {target})", f"{wall:.2f}")
        line("exit status", f"{s.exit_status} {s.reason}".strip())
        line("repetitions, simulated days", f"{s.repetitions}, {s.simulated_time / 86400:.3f}")
        line("dynamic records, readings", f"{s.recorded}, {s.readings}")
        line("wall time per recorded cycle [s]", f"{wall / max(s.recorded, 1):.3f}")
        line("file size [MB]", f"{(tmp / f'{key}.h5').stat().st_size / 1e6:.1f}")
        line("command line end to end [s] (start-up included)", f"{cli_time(path, tmp / f'{key}_cli.h5'):.2f}")


def max_abs(pairs):
    return max((float(np.max(np.abs(a - b))) if a.size else 0.0) for a, b in pairs)


def compare_records(ra, rb):
    """Largest differences between two run files of the same schedule (auto, full)."""
    if [c.repetition for c in ra.cycles] != [c.repetition for c in rb.cycles]:
        raise SystemExit("auto and full recorded different repetitions: nothing to compare")
    out = {}
    for ch in ra.channels:
        out[f"trace {ch} [in]"] = max_abs((a.traces[ch], b.traces[ch]) for a, b in zip(ra.cycles, rb.cycles)) / IN
    for f in TRUTH_FIELDS:
        d = max_abs((getattr(ra.truth.cycles[i], f), getattr(rb.truth.cycles[i], f)) for i in range(len(ra.cycles)))
        scale = max(float(np.ptp(getattr(rb.truth.cycles[i], f))) for i in range(len(rb.cycles)))
        out[f"truth {f} (abs, rel. to its range in a cycle)"] = f"{d:.3e} ({d / scale:.2e})" if scale else f"{d:.3e}"
    for f in ("burette_water", "dial_height"):
        out[f"reading {f} [SI]"] = max(abs(getattr(a, f) - getattr(b, f)) for a, b in zip(ra.readings, rb.readings))
    return out


def compare_reduced(path_a, path_b, spec):
    try:
        from virtual_lab.reduction import CellCalibration, ReductionConfig, reduce_file
    except ImportError:
        return None
    from virtual_lab.errors import InputError

    try:  # the run file carries the cell calibration and the confining pressure
        a, b = reduce_file(path_a).cycles, reduce_file(path_b).cycles
        how = "from the run file's metadata"
    except InputError:  # older engines did not write them: take them from the rig file and the protocol
        cp = spec.params["cell"]
        cell = CellCalibration(piston_area=np.pi * cp.piston_diameter**2 / 4, head_weight=cp.piston_head_weight,
                               friction=cp.friction_force, source="rigs/tti-1966.toml [cell]")
        cfg = ReductionConfig(cell=cell, sigma3=10 * PSI)
        a, b = reduce_file(path_a, cfg).cycles, reduce_file(path_b, cfg).cycles
        how = "given here (cell from the rig file, sigma3 = 10 psi)"
    out = {"cell calibration and sigma3": how,
           "cycles reduced (auto, full)": f"{int(a['reduced'].sum())}, {int(b['reduced'].sum())} of {len(a)}"}
    for col in REDUCED:
        x, y = a[col].to_numpy(float), b[col].to_numpy(float)
        ok = np.isfinite(x) & np.isfinite(y)
        if not ok.any():
            out[col] = "not reduced"
            continue
        rel = np.abs(x[ok] - y[ok]) / np.maximum(np.abs(y[ok]), 1e-300)
        out[col] = f"max rel. diff {rel.max():.2e} (full: {y[ok][0]:.6g} at repetition {int(b['repetition'].iloc[0])})"
    return out


def bench_fidelity(spec, tmp: Path, full_reps: int):
    print("(c) --fidelity full against auto, 1966 schedule, rigs/tti-1966.toml")
    t_auto_target, s = timed_run(repetitive(TARGET_REPS), spec, tmp / "c_auto_target.h5")
    line(f"auto, {TARGET_REPS} repetitions [s] ({s.recorded} records)", f"{t_auto_target:.2f}")
    t_pilot, _ = timed_run(repetitive(PILOT_REPS), spec, tmp / "c_pilot.h5", "full")
    per_cycle = t_pilot / PILOT_REPS
    projected = per_cycle * TARGET_REPS
    line(f"full, pilot of {PILOT_REPS} repetitions [s/repetition]", f"{per_cycle:.3f}")
    if projected <= BUDGET:
        n, measured = TARGET_REPS, True
    else:
        n, measured = full_reps, False
        line(f"projected full time at {TARGET_REPS} [s] > {BUDGET:.0f} s: compare at", f"{n} repetitions")
    prot = repetitive(n)
    t_auto, _ = (t_auto_target, None) if measured else timed_run(prot, spec, tmp / "c_auto.h5")
    pa = tmp / ("c_auto_target.h5" if measured else "c_auto.h5")
    t_full, s_full = timed_run(prot, spec, tmp / "c_full.h5", "full")
    line(f"auto, {n} repetitions [s]", f"{t_auto:.2f}")
    line(f"full, {n} repetitions [s] ({s_full.recorded} records)", f"{t_full:.2f}")
    if measured:
        line(f"speed ratio full / auto at {TARGET_REPS} (measured)", f"{t_full / t_auto_target:.0f}")
    else:
        per = (t_full - t_auto) / n  # the extra cost of simulating each cycle through the pulse
        t_full_target = t_auto_target + per * TARGET_REPS
        line(f"full at {TARGET_REPS}, extrapolated [s] = auto + {per:.3f} s x {TARGET_REPS}", f"{t_full_target:.0f}")
        line(f"speed ratio full / auto at {TARGET_REPS} (extrapolated)", f"{t_full_target / t_auto_target:.0f}")
        line(f"speed ratio full / auto at {n} (measured)", f"{t_full / t_auto:.0f}")
    ra, rb = read_record(pa), read_record(tmp / "c_full.h5")
    print(f"  largest differences auto - full over the {len(rb.cycles)} recorded cycles "
          f"(repetitions {[c.repetition for c in rb.cycles]}):")
    for k, v in compare_records(ra, rb).items():
        line("  " + k, v if isinstance(v, str) else f"{v:.3e}")
    red = compare_reduced(pa, tmp / "c_full.h5", spec)
    if red is None:
        print("  virtual_lab.reduction not importable: reduced quantities not compared")
    else:
        print("  reduced quantities (virtual_lab.reduction.reduce_file), auto against full:")
        for k, v in red.items():
            line("  " + k, v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full-reps", type=int, default=700,
                    help="repetitions of the full-fidelity comparison when 10 000 would take > 10 min (default 700)")
    ap.add_argument("--skip-full", action="store_true", help="only (a) and (b)")
    args = ap.parse_args(argv)
    spec = load_rig(RIG)
    with tempfile.TemporaryDirectory(prefix="bench_protocols-") as d:
        tmp = Path(d)
        run_protocol(repetitive(400), spec, tmp / "warmup.h5", quiet=True)  # numba, pint, imports
        bench_shipped(spec, tmp)
        if not args.skip_full:
            bench_fidelity(spec, tmp, args.full_reps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
