"""Benchmark: reduce 1,000 recorded cycles (200 samples each, read at 0.01-s timing lines).

Run ``python tests/benchmarks/bench_reduction.py``. Prints figures; asserts nothing
(conventions: wall-clock time is never asserted). Target: under 2 s for the reduction.

The record is built with the records API (tests/unit/reduction/reduction_builders.py: Eq 1.1
specimen, cell with weight, uplift, friction and a compliance line, shunt steps on both
channels), with σ3 stepping through five levels so that the fits have something to fit.

Figures printed: time to build the record [s]; reduction time [s] (best and median of 3) and
per cycle [ms], wall clock and CPU time of this process (the CPU time is the steadier figure on a
shared machine); time of the truth comparison [s]; largest relative error against the truth.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit" / "reduction"))

from reduction_builders import PSI, make_record  # noqa: E402

from virtual_lab.reduction import compare_with_truth, reduce_record  # noqa: E402

N_CYCLES = 1000
SAMPLES = 200


def main() -> None:
    t0 = time.perf_counter()
    sigma3 = np.repeat(np.array([30, 20, 15, 10, 5]) * PSI, N_CYCLES // 5)
    rec = make_record(N_CYCLES, samples=SAMPLES, sigma3=sigma3, deviator=15 * PSI, jitter=0.01, perm=1e-4)
    build = time.perf_counter() - t0
    times, cpu = [], []
    red = None
    for _ in range(3):
        t1, c1 = time.perf_counter(), time.process_time()
        red = reduce_record(rec)
        times.append(time.perf_counter() - t1)
        cpu.append(time.process_time() - c1)
    t2 = time.perf_counter()
    cmp = compare_with_truth(rec, red)
    truth = time.perf_counter() - t2
    worst = max(v for v in cmp.summary.values() if v is not None)
    print(f"record: {N_CYCLES} cycles x {SAMPLES} samples, built in {build:.2f} s")
    print(f"reduce_record: best {min(times):.3f} s, median {statistics.median(times):.3f} s "
          f"({1e3 * min(times) / N_CYCLES:.3f} ms per cycle; target < 2 s); CPU best {min(cpu):.3f} s, "
          f"median {statistics.median(cpu):.3f} s")
    print(f"reduced cycles: {int(red.cycles['reduced'].sum())} / {N_CYCLES}; curve points: {len(red.curves)}")
    print(f"Eq 1.1 fit: K2 = {red.hypothesis.K2:.6g} Pa, K3 = {red.hypothesis.K3:.6g} (specimen 6e7, 400; the secant "
          f"moduli include each cycle's permanent strain)")
    print(f"compare_with_truth: {truth:.3f} s; largest |relative error| {worst:.2e}")


if __name__ == "__main__":
    main()
