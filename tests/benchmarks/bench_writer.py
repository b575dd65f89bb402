"""Benchmark: the run file's writer and its read-back in a protocol run (issue 11, item 1).

    python tests/benchmarks/bench_writer.py [--repeat 3] [--protocol protocols/aashto_t307_base.protocol]
    PYTHONPATH=/work/before python tests/benchmarks/bench_writer.py ...   # an older tree, same figures
    python tests/benchmarks/bench_writer.py --growth [--sizes 50,200,800]

Runs the protocol in this process (``virtual_lab.api.runs.run_protocol`` on rigs/tti-1966.toml,
seed 0, the run file in a temporary folder) ``--repeat`` times after one warm-up run (numba's
kernels loaded, the imports done), then writes its report (``write_report``) as many times, and
prints the medians of: the CPU (``time.process_time``) and wall time of the run and of the report,
and of their parts -- ``RecordWriter.publish`` (how many; the HDF5 appends inside them, and, in a
tree that has it, the image written, fsynced and renamed; the rest of a publish is the copy of the
file, its opening and closing, the fsyncs and the rename), ``read_record`` (the report reading the run file back), the
reduction, the truth comparison, the page and the files.  A part a tree does not have (an older
writer had no ``_publish_image``) is left out.  The wall times include the fsyncs, so they
depend on the disk and on what else the machine is doing; the CPU times much less.

``--growth``: how the writer's cost grows with the recorded cycles of a run, whole-file
snapshots against the journal (``RecordWriter(journal=True)``, what runs use): N synthetic
cycles of 1,000 samples (two traces and the truth, as a rig writes them), each published with a
reading, for each N of ``--sizes``; prints the CPU of all the publishes and the close, per
cycle, and the exponent of the growth between the sizes (1: linear).  Prints figures; asserts
nothing.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--protocol", default=str(ROOT / "protocols" / "aashto_t307_base.protocol"))
    ap.add_argument("--growth", action="store_true", help="the writer's cost against the recorded cycles")
    ap.add_argument("--sizes", default="50,200,800", help="recorded cycles for --growth (comma separated)")
    args = ap.parse_args(argv)
    if args.growth:
        return growth([int(x) for x in args.sizes.split(",")])

    import virtual_lab
    import virtual_lab.reduction as reduction
    import virtual_lab.reduction.output as output
    from virtual_lab.api.runs import run_protocol
    from virtual_lab.records import hdf5
    from virtual_lab.report import writer as report_writer

    parts: dict[str, list[float]] = {}

    def timed(owner, name, label):
        f = getattr(owner, name, None)
        if f is None:
            return

        @functools.wraps(f)
        def wrapper(*a, **k):
            c, w = time.process_time(), time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc = parts.setdefault(label, [0.0, 0.0, 0])
                acc[0] += time.process_time() - c
                acc[1] += time.perf_counter() - w
                acc[2] += 1

        setattr(owner, name, wrapper)

    for owner, name, label in (
            (hdf5.RecordWriter, "publish", "run: RecordWriter.publish"),
            (hdf5, "_append", "run:   HDF5 appends (_append)"),
            (hdf5.RecordWriter, "_publish_image", "run:   image, temporary file, fsync, rename"),
            (output, "read_record", "report: read_record"),
            (reduction, "reduce_record", "report: reduce_record"),
            (reduction, "compare_with_truth", "report: compare_with_truth"),
            (report_writer, "report_files", "report: report_files"),
            (report_writer, "page", "report: page"),
            (report_writer, "write_files", "report: write_files")):
        timed(owner, name, label)

    rows: dict[str, list[tuple[float, float, int]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.h5"
        for i in range(args.repeat + 1):  # the first: the warm-up, not shown
            for phase, call in (("run", lambda: run_protocol(args.protocol, out=out, overwrite=True)),
                                ("report", lambda: report_writer.write_report(out, Path(tmp) / f"report-{i}"))):
                parts.clear()
                c, w = time.process_time(), time.perf_counter()
                call()
                c, w = time.process_time() - c, time.perf_counter() - w
                if i:
                    rows.setdefault(f"{phase} (whole)", []).append((c, w, 1))
                    for label, (pc, pw, n) in parts.items():
                        if label.startswith(phase):
                            rows.setdefault(label, []).append((pc, pw, n))
    load = os.getloadavg()[0]
    print(f"code: {Path(virtual_lab.__file__).parents[1]}; {Path(args.protocol).name}; medians of {args.repeat} "
          f"runs after a warm-up; load average {load:.1f} on {os.cpu_count()} cores")
    print(f"{'part':<52} {'calls':>5} {'CPU [s]':>8} {'wall [s]':>8}")
    for label, vals in rows.items():
        print(f"{label:<52} {vals[0][2]:5d} {statistics.median(v[0] for v in vals):8.3f} "
              f"{statistics.median(v[1] for v in vals):8.3f}")
    return 0


def growth(sizes: list[int]) -> int:
    import math

    import numpy as np

    sys.path.insert(0, str(ROOT / "tests" / "unit" / "records"))
    from records_builders import make_cycle, make_record

    from virtual_lab.records import Reading, RecordWriter

    start = make_record(n_cycles=0)
    rng = np.random.default_rng(0)
    cycles = [make_cycle(i % 2, rng, n=1000) for i in range(max(sizes))]  # (cycle 2 of the builders lacks a trace)
    print(f"the writer against the recorded cycles (1,000 samples each, a reading with each; fsync off; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"{'cycles':>7} {'whole file: CPU [s]':>20} {'per cycle [ms]':>15} {'journal: CPU [s]':>17} {'per cycle [ms]':>15}")
    results: dict[str, list[float]] = {"whole": [], "journal": []}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for mode in ("whole", "journal"):
                path = Path(tmp) / f"{mode}-{n}.h5"
                c = time.process_time()
                w = RecordWriter(path, start.start, start.channels, truth_metadata={}, fsync=False,
                                 journal=mode == "journal")
                for k in range(n):
                    cycle, truth = cycles[k]
                    cycle = type(cycle)(repetition=k + 1, time=cycle.time, traces=cycle.traces,
                                        timing_lines=cycle.timing_lines, flags=cycle.flags, label=cycle.label)
                    w.append(cycle, truth, publish=False)
                    w.add_reading(Reading(k + 1, burette_water=1e-6))
                w.close("success", "")
                results[mode].append(time.process_time() - c)
            a, b = results["whole"][-1], results["journal"][-1]
            print(f"{n:7d} {a:20.3f} {1e3 * a / n:15.2f} {b:17.3f} {1e3 * b / n:15.2f}")
    for mode, vals in results.items():
        exps = [math.log(vals[i + 1] / vals[i]) / math.log(sizes[i + 1] / sizes[i]) for i in range(len(sizes) - 1)]
        print(f"exponent of the growth, {mode}: " + ", ".join(f"{e:.2f}" for e in exps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
