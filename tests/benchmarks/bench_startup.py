"""What a user waits for: whole commands as processes, against ``python -c "import numpy"``.

    python tests/benchmarks/bench_startup.py [--repeat N] [--quick] [--code DIR] [--imports]

Each command runs once to warm the caches (numba's kernels, the OS's file cache), then N times
(default 5; the long runs 3) as a fresh process; printed per command: the median wall time and
its ratio to the median of ``python -c "import numpy"`` timed in the same run (so that the ratio
depends less on how busy the machine is), the target ratio of issue 11, the median CPU time
(user + system, ``os.wait4``) and its ratio to numpy's, and the peak resident memory.
``--quick`` leaves out the two whole protocol runs.  ``--code DIR`` runs the commands on the
virtual_lab source tree DIR (``PYTHONPATH=DIR``; e.g. a ``git archive`` of an older commit, for
the "before" column).  ``--imports`` also prints which heavy libraries each command loads.
Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
HEAVY = ("pint", "scipy", "scipy.signal", "scipy.stats", "matplotlib", "pandas", "h5py", "dask", "numba", "tqdm")


def commands(tmp: Path, quick: bool):
    vl = [PY, "-m", "virtual_lab"]
    yield "python -c 'import numpy'", [PY, "-c", "import numpy"], None, 5
    yield "virtual-lab --help", vl + ["--help"], 2.0, 5
    yield ("virtual-lab curve (loose-3d consistent triaxial, 100 steps, json)",
           vl + ["curve", "--array", "loose-3d", "--formulation", "consistent", "--test", "triaxial",
                 "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30", "--to", "10",
                 "--steps", "100", "--format", "json"], 3.0, 5)
    if quick:
        return
    for name in ("tti_1966_repetitive", "aashto_t307_base"):
        yield (f"virtual-lab run protocols/{name}.protocol (report included)",
               vl + ["run", str(ROOT / "protocols" / f"{name}.protocol"), "--out", str(tmp / f"{name}.h5"),
                     "--overwrite", "--quiet"], 8.0, 3)


def measure(argv, env) -> tuple[float, float, float]:
    """(wall [s], CPU user + system [s], peak resident memory [MiB]) of one process, run in the
    code tree (``python -m`` puts the working directory first on sys.path)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=env["PYTHONPATH"], env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        raise SystemExit(f"{argv}: exit {proc.returncode}\n{err}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0


def loaded_modules(argv, env) -> list[str]:
    """The heavy libraries a command loads (``python -X importtime``, top-level names)."""
    done = subprocess.run([PY, "-X", "importtime", *argv[1:]], capture_output=True, text=True, cwd=env["PYTHONPATH"],
                          env=env)
    names = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    return [m for m in HEAVY if m in names]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=None, help="runs per command (default 5, long runs 3)")
    ap.add_argument("--quick", action="store_true", help="leave out the whole protocol runs")
    ap.add_argument("--code", type=Path, default=ROOT, help="virtual_lab source tree to run (default: this one)")
    ap.add_argument("--imports", action="store_true", help="print the heavy libraries each command loads")
    args = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(args.code.resolve()))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        for label, cmd, target, n in commands(Path(tmp), args.quick):
            n = args.repeat or n
            measure(cmd, env)  # warm-up: numba's cache written, files in the OS cache
            runs = [measure(cmd, env) for _ in range(n)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            peak = max(r[2] for r in runs)
            if base is None:
                base = (wall, cpu)
            mods = loaded_modules(cmd, env) if args.imports else None
            rows.append((label, wall, wall / base[0], target, cpu, cpu / base[1], peak, n, mods))
    load = os.getloadavg()[0]
    print(f"code: {args.code.resolve()}; load average {load:.1f} on {os.cpu_count()} cores")
    print(f"{'command':<68} {'wall [s]':>8} {'ratio':>7} {'target':>7} {'':8} {'CPU [s]':>7} {'ratio':>7} "
          f"{'peak [MiB]':>10}  runs")
    for label, wall, ratio, target, cpu, cpu_ratio, peak, n, mods in rows:
        tgt = f"<= {target:g}x" if target else ""
        mark = "" if target is None else ("met" if ratio <= target else "NOT met")
        print(f"{label:<68} {wall:8.3f} {ratio:6.2f}x {tgt:>7} {mark:8} {cpu:7.3f} {cpu_ratio:6.2f}x {peak:10.0f}  {n}")
        if mods is not None:
            print(f"    loads: {', '.join(mods) or 'none of ' + ', '.join(HEAVY)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
