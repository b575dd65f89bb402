"""Interpreted kernels against numba's start-up: where the crossover lies (issue 11, item 1).

Run:  python tests/benchmarks/bench_interpreted.py [--repeat N]

For each curve (array, formulation, law, test, points, parameter sets) it prints its work
(``drivers.work``: points x sets x contact families) and the CPU time (``time.process_time``) of
the curve run interpreted (``VIRTUAL_LAB_JIT=never``, in a process that never imports numba) and
compiled (numba imported, every kernel loaded: the second run in the process), per work unit;
then numba's start-up for a curve — ``import numba``, the first dispatch (the target's registry
refresh) and loading the cached kernels — in fresh processes.  A job is worth running
interpreted while its interpreted CPU is below the start-up plus its compiled CPU: the crossover
work is start-up / (interpreted - compiled per unit).  Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

PSI = 6894.757293168
CASES = [
    # array, formulation, law, test, points, sets (friction values), top (x sigma3)
    ("loose-3d", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2], 1.0 / 3.0),
    ("loose-3d", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2], 3.0),  # to collapse
    ("loose-3d", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2, 0.3, 0.4, 0.5], 1.0),
    ("loose-3d", "consistent", "no-slip", "triaxial", 100, [0.2], 1.0),
    ("loose-3d", "consistent", "mindlin-deresiewicz", "one-dimensional", 100, [0.2], 1.0),
    ("loose-3d", "consistent", "mindlin-deresiewicz", "proportional", 100, [0.2], 1.0),
    ("dense-planar", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2], 1.0),
    ("loose-planar", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2], 1.0),
    ("fcc", "consistent", "mindlin-deresiewicz", "triaxial", 100, [0.2], 1.0),
    ("loose-3d", "published", "mindlin-deresiewicz", "triaxial", 100, [0.2], 1.0),
    ("dense-planar", "published", "mindlin-deresiewicz", "one-dimensional", 100, [0.2], 1.0),
]

CHILD = r"""
import json, sys, time
import numpy as np
mode, cases, repeat = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
from virtual_lab import _numba
from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model
PSI = 6894.757293168
out = []
for array, formulation, law, test, points, f, top in cases:
    mat = Material(10e6 * PSI, 0.2, np.array(f), 0.1 * 0.0254)
    s3 = 10 * PSI
    d = np.linspace(top / points, top, points) * s3
    best = float("inf")
    work = None
    for k in range(repeat + (mode == "always")):  # compiled: the first run loads the kernels
        model = make_model(array, formulation, mat, law)
        work = drivers.work(model, points)
        t0 = time.process_time()
        with _numba.jit_mode(mode):
            drivers.run_test(model, test, s3, d, 0.3 if test == "proportional" else None)
        if mode == "never" or k > 0:
            best = min(best, time.process_time() - t0)
    out.append((work, best))
print(json.dumps([out, "numba" in sys.modules]))
"""

STARTUP = r"""
import time
c0 = time.process_time()
import numpy as np
from virtual_lab import _numba
from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model
PSI = 6894.757293168
mat = Material(10e6 * PSI, 0.2, 0.2, 0.00254)
model = make_model("loose-3d", "consistent", mat)
c1 = time.process_time()
with _numba.jit_mode("always"):
    drivers.triaxial(model, 10 * PSI, np.linspace(0.1, 10.0, 100) * PSI)
c2 = time.process_time()
with _numba.jit_mode("always"):
    drivers.triaxial(make_model("loose-3d", "consistent", mat), 10 * PSI, np.linspace(0.1, 10.0, 100) * PSI)
c3 = time.process_time()
print(c1 - c0, c2 - c1, c3 - c2)
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per curve (best of) and start-up processes (median)")
    args = ap.parse_args(argv)
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_LAB_JIT"}
    print(f"load average {os.getloadavg()[0]:.2f}")
    runs = {}
    for mode in ("never", "always"):
        done = subprocess.run([sys.executable, "-c", CHILD, mode, json.dumps(CASES), str(args.repeat)],
                              capture_output=True, text=True, check=True, env=env)
        runs[mode], imported = json.loads(done.stdout.splitlines()[-1])
        print(f"{mode:>6}: numba imported: {imported}")
    start = []
    for _ in range(args.repeat):
        done = subprocess.run([sys.executable, "-c", STARTUP], capture_output=True, text=True, check=True, env=env)
        start.append([float(x) for x in done.stdout.split()])
    imports, first, second = (statistics.median(col) for col in zip(*start))
    startup = first - second
    print(f"numba's start-up for a curve (fresh process, kernels cached on disk; median of {args.repeat}): "
          f"first compiled 100-point curve {first:.3f} s CPU, second {1e3 * second:.2f} ms: start-up {startup:.3f} s "
          f"(the specimen modules imported before: {imports:.3f} s)")
    print(f"\n{'curve':64} {'work':>6} {'interp. ms':>11} {'compiled ms':>11} {'us/unit':>8} {'crossover':>10}")
    per_unit = []
    for case, (work, t_i), (_, t_c) in zip(CASES, runs["never"], runs["always"]):
        array, formulation, law, test, points, f, top = case
        name = f"{array} {formulation} {law} {test} {points} pts x {len(f)} sets to {top:.2g} s3"
        unit = (t_i - t_c) / work
        per_unit.append(unit)
        print(f"{name:64} {work:6d} {1e3 * t_i:11.2f} {1e3 * t_c:11.3f} {1e6 * unit:8.1f} {startup / unit:10.0f}")
    print(f"\nper unit: median {1e6 * statistics.median(per_unit):.1f} us, max {1e6 * max(per_unit):.1f} us; "
          f"crossover at the max: {startup / max(per_unit):.0f} units, at the median: "
          f"{startup / statistics.median(per_unit):.0f} units")


if __name__ == "__main__":
    main()
