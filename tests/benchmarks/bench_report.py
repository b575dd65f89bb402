"""Benchmark: the CPU time of the main job's report (issue 11 item 2: under 1 s of CPU).

Runs the README's main job (protocols/tti_1966_repetitive.protocol on rigs/tti-1966.toml, seed
0) in this process, as ``virtual-lab run`` does, then times ``virtual_lab.report.write_report``
on the closed run file: CPU (``time.process_time``) and wall time, median of ``--repeat`` runs
(the first one includes the imports the run did not need, so it is printed apart), and the
parts: reading the run file, the reduction and truth comparison, the tables, the figures and
the page.  Also times ``virtual-lab report RUN.h5`` as a whole process (imports included).

    python tests/benchmarks/bench_report.py [--repeat 5] [--units us] [--no-scaling]

Then the peak memory of one report (``tracemalloc``: the Python allocations the report makes,
the run file read included) and how the report's cost grows with the number of recorded cycles:
the AASHTO T 307 run (protocols/aashto_t307_base.protocol, 75 recorded cycles) cut to its first
5, 25 and 75 cycles (``write_record`` of the shortened record; every cycle is a panel of the
loops figure and a row of every table), each report timed (CPU, median of ``--repeat``), the
exponent the slope of log CPU against log cycles.

Before this package (the four matplotlib PNGs with constrained layout, no page): 3.2 s CPU for
the same report in the same process.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def timed(fn):
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--units", default="us", choices=("us", "si"))
    ap.add_argument("--no-scaling", action="store_true", help="leave out the growth with the number of cycles")
    args = ap.parse_args(argv)
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.protocols.parser import load_protocol
    from virtual_lab.rig.rigfile import load_rig

    tmp = Path(tempfile.mkdtemp(prefix="bench_report_"))
    run_file = tmp / "tti_1966_repetitive.h5"
    proto = load_protocol(ROOT / "protocols" / "tti_1966_repetitive.protocol")
    _, cpu, wall = timed(lambda: run_protocol(proto, load_rig(ROOT / "rigs" / "tti-1966.toml"), run_file, seed=0))
    print(f"main job run: {cpu:.2f} s CPU, {wall:.2f} s wall")

    from virtual_lab.report import write_report

    first = None
    cpus, walls = [], []
    for k in range(args.repeat + 1):
        rep, cpu, wall = timed(lambda: write_report(run_file, tmp / "report", units=args.units))
        if k == 0:
            first = (cpu, wall)
        else:
            cpus.append(cpu)
            walls.append(wall)
    print(f"report, first in the run's process (imports it needs): {first[0]:.3f} s CPU, {first[1]:.3f} s wall")
    print(f"report, again (median of {args.repeat}): {statistics.median(cpus):.3f} s CPU, "
          f"{statistics.median(walls):.3f} s wall; {len(rep.files)} files, index.html "
          f"{rep.index.stat().st_size / 1e3:.0f} kB")

    from virtual_lab.records import read_record
    from virtual_lab.report import figures, page, writer

    record, c_read, _ = timed(lambda: read_record(run_file))
    data, c_gather, _ = timed(lambda: writer.gather(run_file, args.units, record=record))
    (files, about), c_files, _ = timed(lambda: writer.report_files(data))
    _, c_figs, _ = timed(lambda: [f.svg() for f in (figures.repetitions(data), figures.loops(data)[0])])
    _, c_page, _ = timed(lambda: page.page(data, str(run_file), about))
    print(f"parts [s CPU]: read run file {c_read:.3f}, reduce + truth + protocol {c_gather:.3f}, "
          f"tables {c_files:.3f}, page {c_page:.3f} (of which repetitions + loops figures {c_figs:.3f})")

    cmd = [sys.executable, "-m", "virtual_lab", "report", str(run_file), "--out", str(tmp / "cli-report")]
    import virtual_lab  # the code tree timed (PYTHONPATH): ``-m`` puts the working directory first on sys.path

    code = Path(virtual_lab.__file__).resolve().parents[1]
    res = subprocess.run(["/usr/bin/time", "-f", "%U %S %e", *cmd], capture_output=True, text=True, cwd=code)
    if res.returncode == 0:
        user, system, elapsed = (float(x) for x in res.stderr.strip().splitlines()[-1].split())
        print(f"virtual-lab report (whole process): {user + system:.2f} s CPU, {elapsed:.2f} s wall")
    else:
        print("virtual-lab report failed:", res.stderr.strip().splitlines()[-1:])

    tracemalloc.start()
    write_report(run_file, tmp / "report-mem", units=args.units)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"report peak memory (tracemalloc, Python allocations): {peak / 2**20:.1f} MiB")
    if not args.no_scaling:
        scaling(tmp, args.repeat, args.units)
    return 0


def scaling(tmp: Path, repeat: int, units: str) -> None:
    """Report CPU against the number of recorded cycles (the AASHTO run cut to 5, 25, 75)."""
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.protocols.parser import load_protocol
    from virtual_lab.records import Truth, read_record, write_record
    from virtual_lab.report import write_report
    from virtual_lab.rig.rigfile import load_rig

    full = tmp / "aashto_t307_base.h5"
    run_protocol(load_protocol(ROOT / "protocols" / "aashto_t307_base.protocol"),
                 load_rig(ROOT / "rigs" / "tti-1966.toml"), full, seed=0)
    record = read_record(full)
    sizes, cpus = [], []
    for n in (5, 25, len(record.cycles)):
        truth = record.truth and Truth({i: c for i, c in record.truth.cycles.items() if i < n}, record.truth.metadata)
        part = dataclasses.replace(record, cycles=record.cycles[:n], truth=truth)
        path = write_record(part, tmp / f"aashto-{n}.h5", fsync=False)
        times = [timed(lambda: write_report(path, tmp / f"aashto-{n}-report", units=units))[1]
                 for _ in range(repeat)]
        sizes.append(n)
        cpus.append(statistics.median(times))
    xs, ys = [math.log(v) for v in sizes], [math.log(v) for v in cpus]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    print("report CPU against recorded cycles (AASHTO T 307 run cut short): "
          + ", ".join(f"{n} cycles {c:.3f} s" for n, c in zip(sizes, cpus))
          + f"; exponent {slope:.2f} over the three sizes, "
          f"{math.log(cpus[2] / cpus[1]) / math.log(sizes[2] / sizes[1]):.2f} from {sizes[1]} to {sizes[2]} cycles; "
          f"{1e3 * (cpus[-1] - cpus[0]) / (sizes[-1] - sizes[0]):.1f} ms per cycle")


if __name__ == "__main__":
    sys.exit(main())
