"""Benchmark: the compiled kernels the main job loads from numba's cache, and its cold compile.

    python tests/benchmarks/bench_kernel_loads.py [--before OLD] [--rounds N] [--cold]

Runs ``virtual-lab run protocols/tti_1966_repetitive.protocol --quiet`` (report included) in a
fresh process per round, with ``numba.core.caching.Cache.load_overload`` wrapped to time each
kernel's load (``time.process_time``), and prints the kernels loaded, their load time (all, and
those of ``virtual_lab.hardware`` and ``virtual_lab.rig``) and the process's CPU from its start
to the end of the run; medians over the rounds.  ``--before OLD`` does the same for the tree OLD,
alternating round by round with this one (the machine is shared).  ``--cold`` also runs the job
once per tree with an empty ``NUMBA_CACHE_DIR`` (a new temporary folder: every kernel compiled)
and prints its user + system CPU (``os.wait4``), then once more warm.  Prints figures, asserts
nothing (docs/performance.md, Rig, "A rig's start").
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PROTOCOL = "protocols/tti_1966_repetitive.protocol"

WORKER = r"""
import json, sys, time
from numba.core import caching
loads = []
real = caching.Cache.load_overload
def timed(self, sig, target_context):
    c0 = time.process_time()
    out = real(self, sig, target_context)
    if out is not None:
        loads.append((self._py_func.__module__ + "." + self._py_func.__qualname__, time.process_time() - c0))
    return out
caching.Cache.load_overload = timed
from virtual_lab.cli import main
status = main(["run", sys.argv[1], "--out", sys.argv[2], "--overwrite", "--quiet"])
print(json.dumps({"status": status, "cpu": time.process_time(), "loads": loads}))
"""


def one_round(tree: Path, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-c", WORKER, str(tree / PROTOCOL), str(out)], env=env, cwd=tree,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def cold(tree: Path) -> list[tuple[str, float, float]]:
    """(label, CPU [s], wall [s]) of the job with an empty numba cache, then warm."""
    out = []
    with tempfile.TemporaryDirectory(prefix="nbcache-") as cache:
        env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=cache)
        for label in ("empty numba cache", "warm"):
            w0 = time.perf_counter()
            p = subprocess.Popen([sys.executable, "-m", "virtual_lab", "run", str(tree / PROTOCOL), "--out",
                                  str(Path(cache) / "run.h5"), "--overwrite", "--quiet"], env=env, cwd=tree,
                                 stdout=subprocess.DEVNULL)
            _, _, usage = os.wait4(p.pid, 0)
            out.append((label, usage.ru_utime + usage.ru_stime, time.perf_counter() - w0))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", type=Path, default=None, help="another tree, alternating with this one")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--cold", action="store_true", help="also the job with an empty numba cache")
    a = ap.parse_args()
    trees = {"this tree": ROOT}
    if a.before is not None:
        trees = {"before": a.before.resolve(), "after (this tree)": ROOT}
    rows = {label: [] for label in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(a.rounds):
            for label, tree in trees.items():
                rows[label].append(one_round(tree, Path(tmp) / "run.h5"))
    print(f"main job ({PROTOCOL}, report included), medians of {a.rounds} alternating processes, "
          f"load average {os.getloadavg()[0]:.1f}:")
    for label, runs in rows.items():
        ours = [[t for name, t in r["loads"] if ".hardware." in name or ".rig." in name] for r in runs]
        print(f"  {label}: {len(runs[0]['loads'])} kernels loaded ({len(ours[0])} of virtual_lab.hardware and .rig), "
              f"load time {statistics.median(sum(t for _, t in r['loads']) for r in runs) * 1e3:.0f} ms "
              f"(hardware and rig {statistics.median(sum(o) for o in ours) * 1e3:.0f} ms, the first "
              f"{statistics.median(r['loads'][0][1] for r in runs) * 1e3:.0f} ms), "
              f"process CPU {statistics.median(r['cpu'] for r in runs):.2f} s")
        for name, t in runs[0]["loads"]:
            print(f"      {t * 1e3:6.1f} ms  {name}")
    if a.cold:
        for label, tree in trees.items():
            for what, cpu, wall in cold(tree):
                print(f"  {label}: {what}: CPU {cpu:.1f} s, wall {wall:.1f} s, load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
