"""Benchmark: one recorded 2-s cycle of the virtual rig (rigs/tti-1966.toml, full fidelity).

Run ``python tests/benchmarks/bench_rig.py``.  Prints figures, asserts nothing about time
(docs/conventions.md "Tests").  What is measured:

1. ``Rig.record_cycle`` at full fidelity (the rig file's internal rate and specimen points,
   2 kHz and 96 since the speed-error study; for comparison also at the earlier 10 kHz and 48
   points): timer and valve, hydraulics
   coupled to the specimen, the specimen solves, cell compliance, both bridges and balance
   units with the shunt-calibration steps, galvanometers, paper, the reader, the burette —
   best of 5 after a warm-up, each on a fresh rig (same seed, same work);
2. the same with the galvanometers at their static gain (``spec.with_fidelity(galvanometer=
   "static")``), and the difference in the peak of the deflection (head) trace during the load
   pulse between the two, read as recorded (0.01-in reader) and read at every sample (ideal
   reader, to see the galvanometer's own effect);
3. where the time goes: cProfile cumulative times of the two chains (``LoadingChain.run``,
   ``MeasurementChain.measure``), the hydraulics (``RamHydraulics.drive``: the compiled trapezoid,
   or scipy's Radau with ``hydraulic_solver = "radau"``), the specimen solves
   (``solve_stress_path``), the visicorder (``Visicorder.record``, including the galvanometers),
   the galvanometers alone and the reader.

"""

from __future__ import annotations

import cProfile
import pstats
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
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
    ("load-path and strain splines (Pchip)", "interpolate/_cubic.py", "__init__"),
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


def peak_deflection(result) -> float:
    """Peak of the deflection trace above its first reading during the load pulse [m of paper]."""
    t = result.cycle.time
    trace = result.cycle.traces["deflection"][t < SHUNT_WINDOW[0]]
    return float(trace.max() - trace[0])


def profile(spec) -> dict[str, float]:
    rig = fresh_rig(spec)
    prof = cProfile.Profile()
    prof.enable()
    rig.record_cycle(DEVIATOR)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = max(v[3] for v in stats.values())
    out = {"record_cycle (total)": total}
    for label, suffix, name in STAGES:
        out[label] = sum(v[3] for (file, _, func), v in stats.items()
                         if func == name and file.replace("\\", "/").endswith(suffix))
    return out


def earlier_settings(spec):
    """The rig at the settings before the speed-error study's choice: 10 kHz, 48 specimen points."""
    out = spec.replace_values({"rig.internal_rate": 10_000.0, "rig.specimen_points": 48})
    assert (out.params["rig"].internal_rate, out.params["rig"].specimen_points) == (10000, 48)
    return out


def main() -> int:
    spec = load_rig(ROOT / "rigs" / "tti-1966.toml")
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

    print("time by stage (cProfile cumulative, one full-fidelity cycle; profiling adds overhead):")
    for label, seconds in profile(spec).items():
        print(f"  {label:40s} {seconds * 1e3:8.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
