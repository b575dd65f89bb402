"""What a user waits for: whole commands as processes, against ``python -c "import numpy"``.

    python tests/benchmarks/bench_startup.py [--repeat N] [--quick] [--code DIR] [--before OLD] [--imports]
                                             [--parts] [--no-bytecode-cache]

Each command runs once to warm the caches (numba's kernels, the OS's file cache), then N times
(default 5; the long runs 3) as a fresh process; printed per command: the median wall time and
its ratio to the median of ``python -c "import numpy"`` timed in the same run (so that the ratio
depends less on how busy the machine is), the target ratio of issue 11, the median CPU time
(user + system, ``os.wait4``) and its ratio to numpy's, and the peak resident memory.
``--quick`` leaves out the two whole protocol runs.  ``--code DIR`` runs the commands on the
virtual_lab source tree DIR (``PYTHONPATH=DIR``; e.g. a ``git archive`` of an older commit, for
the "before" column).  ``--before OLD`` runs every command on OLD as well, alternating with DIR
run by run, so that both columns see the same load (the machine is shared); each tree's ratios
are to its own interleaved ``import numpy``.  ``--imports`` also prints which heavy libraries each command loads;
``--parts`` the in-process CPU of each part of ``curve`` (compiled: numba imported first; and
interpreted, as the command runs it) and of the main job, and the CPU the
``curve`` process spends in its exit with and without ``gc.freeze()``.
The processes run as an installed package does, with a bytecode cache: ``PYTHONDONTWRITEBYTECODE``
is dropped and ``PYTHONPYCACHEPREFIX`` points into a temporary directory, so the warm-up run
writes the ``.pyc`` files of DIR's modules there (DIR itself gets none) and the timed runs read
them.  ``--no-bytecode-cache`` keeps the caller's environment instead (with
``PYTHONDONTWRITEBYTECODE=1`` every module of DIR is compiled from source in every process).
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


#: in-process CPU of the parts of a command (``--parts``): each step's ``time.process_time``
PARTS_HEAD = """
import sys, time
c = time.process_time(); out = []
def mark(name):
    global c
    t = time.process_time(); out.append(f"{name} {t - c:.3f}"); c = t
"""
SPECIMEN_CURVES = """
from virtual_lab.specimen.specimen import Specimen; mark("specimen modules")
s = Specimen("loose-3d", "consistent", "mindlin-deresiewicz", modulus=6.894757e10, poisson=0.2, friction=0.2,
             radius=0.00254)
s.curve("triaxial", 206842.0, [1000.0], None); mark(FIRST)
s.curve("triaxial", 206842.0, [103421.0 * k / 100 for k in range(1, 101)], None); mark("100-point curve")
"""
CURVE_PARTS = PARTS_HEAD + """
import numpy; mark("numpy")
import numba; mark("numba")
try:
    import virtual_lab._numba; mark("virtual_lab._numba (arraymath's BLAS check deferred)")
except ImportError:  # a tree from before virtual_lab._numba: numba's BLAS check imports scipy.linalg
    import scipy.linalg; mark("scipy.linalg (numba's BLAS check imports it)")
FIRST = "first curve (numba registries, 2 cached kernels)"
""" + SPECIMEN_CURVES + """
print("curve parts [s CPU]: " + ", ".join(out))
"""
CURVE_PARTS_INTERPRETED = PARTS_HEAD + """
import numpy; mark("numpy")
try:
    from virtual_lab._numba import job
except ImportError:
    sys.exit(print("curve parts, interpreted: this tree has no interpreted mode"))
FIRST = "first curve"
""" + SPECIMEN_CURVES + """
print(f"curve parts, interpreted (numba imported: {'numba' in sys.modules}) [s CPU]: " + ", ".join(out))
"""
RUN_PARTS = PARTS_HEAD + """
import numpy; mark("numpy")
import h5py; mark("h5py")
import pandas; mark("pandas")
import numba; mark("numba")
import scipy.linalg; mark("scipy.linalg (no longer imported by a run: the galvanometer is closed-form)")
import scipy.optimize; mark("scipy.optimize (with special, sparse: the universal fit)")
import scipy.interpolate; mark("scipy.interpolate")
import virtual_lab.protocols.engine; mark("rig and protocol modules")
from virtual_lab.api.runs import run_protocol
from virtual_lab.report import write_report; mark("report modules")
run_protocol("protocols/tti_1966_repetitive.protocol", out=sys.argv[1], overwrite=True); mark("run")
write_report(sys.argv[1], sys.argv[1] + "-report"); mark("report")
print("main job parts [s CPU]: " + ", ".join(out))
"""


def parts(env, tmp: Path, repeat: int) -> None:
    """The in-process parts of ``curve`` and of the main job, and the cost of the exit."""
    for code, args in ((CURVE_PARTS, []), (CURVE_PARTS_INTERPRETED, []), (RUN_PARTS, [str(tmp / "parts.h5")])):
        for i in range(repeat + 1):  # the first run warms the caches (bytecode, numba) and is not shown
            done = subprocess.run([PY, "-c", code, *args], capture_output=True, text=True, cwd=env["PYTHONPATH"],
                                  env=env, check=True)
            if i:
                print(done.stdout.strip())
    argv = ["curve", "--array", "loose-3d", "--formulation", "consistent", "--test", "triaxial", "--modulus", "10e6",
            "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30", "--to", "10", "--steps", "100", "--format", "json"]
    frozen = [PY, "-m", "virtual_lab", *argv]  # main() without argv: gc.freeze() before the exit
    plain = [PY, "-c", f"import sys; from virtual_lab.cli import main; sys.exit(main({argv!r}))"]
    cpu = {name: statistics.median(measure(cmd, env)[1] for _ in range(max(repeat, 3)))
           for name, cmd in (("frozen", frozen), ("plain", plain))}
    print(f"curve command CPU: {cpu['plain']:.3f} s with the interpreter's last garbage collection, "
          f"{cpu['frozen']:.3f} s with gc.freeze() before the exit")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=None, help="runs per command (default 5, long runs 3)")
    ap.add_argument("--quick", action="store_true", help="leave out the whole protocol runs")
    ap.add_argument("--code", type=Path, default=ROOT, help="virtual_lab source tree to run (default: this one)")
    ap.add_argument("--imports", action="store_true", help="print the heavy libraries each command loads")
    ap.add_argument("--parts", action="store_true", help="also the in-process CPU of the parts of curve and run")
    ap.add_argument("--no-bytecode-cache", action="store_true",
                    help="run with the caller's environment (PYTHONDONTWRITEBYTECODE as it is)")
    ap.add_argument("--before", type=Path, default=None,
                    help="also run the commands on this older source tree, interleaved run by run with --code "
                         "(both see the same load)")
    args = ap.parse_args(argv)
    pyc = tempfile.TemporaryDirectory()
    trees = ([args.before.resolve()] if args.before else []) + [args.code.resolve()]
    envs = {}
    for tree in trees:
        envs[tree] = env = dict(os.environ, PYTHONPATH=str(tree))
        # a missing ahead-of-time module is built by the warm-up run, not in the background
        # during the timed runs (VIRTUAL_LAB_AOT=auto would), in a tree that has the mode
        aot = tree / "virtual_lab" / "_aot.py"
        if aot.exists() and '"wait"' in aot.read_text():
            env.setdefault("VIRTUAL_LAB_AOT", "wait")
        if not args.no_bytecode_cache:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = pyc.name  # one tree of .pyc files per source path
    env = envs[trees[-1]]
    rows = {tree: [] for tree in trees}
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        base = {}
        for label, cmd, target, n in commands(Path(tmp), args.quick):
            n = args.repeat or n
            for tree in trees:
                measure(cmd, envs[tree])  # warm-up: numba's cache written, .pyc written, files in the OS cache
            runs = {tree: [] for tree in trees}
            for _ in range(n):
                for tree in trees:  # interleaved: a change of load hits both trees alike
                    runs[tree].append(measure(cmd, envs[tree]))
            for tree in trees:
                wall = statistics.median(r[0] for r in runs[tree])
                cpu = statistics.median(r[1] for r in runs[tree])
                peak = max(r[2] for r in runs[tree])
                base.setdefault(tree, (wall, cpu))
                mods = loaded_modules(cmd, envs[tree]) if args.imports else None
                rows[tree].append((label, wall, wall / base[tree][0], target, cpu, cpu / base[tree][1], peak, n,
                                   mods))
            loads.append(os.getloadavg()[0])
    cache = "none (caller's environment)" if args.no_bytecode_cache else "written by the warm-up run"
    print(f"bytecode cache: {cache}; load average {min(loads):.1f} to {max(loads):.1f} on {os.cpu_count()} cores")
    for tree in trees:
        print(f"code: {tree}" + (" (before)" if args.before and tree == trees[0] else ""))
        print(f"{'command':<68} {'wall [s]':>8} {'ratio':>7} {'target':>7} {'':8} {'CPU [s]':>7} {'ratio':>7} "
              f"{'peak [MiB]':>10}  runs")
        for label, wall, ratio, target, cpu, cpu_ratio, peak, n, mods in rows[tree]:
            tgt = f"<= {target:g}x" if target else ""
            mark = "" if target is None else ("met" if ratio <= target else "NOT met")
            print(f"{label:<68} {wall:8.3f} {ratio:6.2f}x {tgt:>7} {mark:8} {cpu:7.3f} {cpu_ratio:6.2f}x {peak:10.0f}"
                  f"  {n}")
            if mods is not None:
                print(f"    loads: {', '.join(mods) or 'none of ' + ', '.join(HEAVY)}")
    if args.parts:
        with tempfile.TemporaryDirectory() as tmp:
            parts(env, Path(tmp), args.repeat or 2)
    pyc.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
