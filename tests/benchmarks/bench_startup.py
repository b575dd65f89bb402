"""What a user waits for: whole commands as processes, against ``python -c "import numpy"``.

    python tests/benchmarks/bench_startup.py [--repeat N] [--quick]

Each command runs N times (default 5; the long runs 3) as a fresh process; the median wall time
is printed with its ratio to the median of ``python -c "import numpy"`` timed in the same run
(so the ratios do not depend on how busy the machine is), next to the target ratio of issue 11.
``--quick`` leaves out the two whole protocol runs.  Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PY = sys.executable
VL = [PY, "-m", "virtual_lab"]


def commands(tmp: Path, quick: bool):
    yield "python -c 'import numpy'", [PY, "-c", "import numpy"], None, 5
    yield "virtual-lab --help", VL + ["--help"], 2.0, 5
    yield ("virtual-lab curve (loose-3d consistent triaxial, 100 steps, json)",
           VL + ["curve", "--array", "loose-3d", "--formulation", "consistent", "--test", "triaxial",
                 "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30", "--to", "10",
                 "--steps", "100", "--format", "json"], 3.0, 5)
    if quick:
        return
    for name in ("tti_1966_repetitive", "aashto_t307_base"):
        yield (f"virtual-lab run protocols/{name}.protocol (report included)",
               VL + ["run", str(ROOT / "protocols" / f"{name}.protocol"), "--out", str(tmp / f"{name}.h5"),
                     "--overwrite", "--quiet"], 8.0, 3)


def wall(argv) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    t = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{argv}: exit {done.returncode}\n{done.stderr}")
    return t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=None, help="runs per command (default 5, long runs 3)")
    ap.add_argument("--quick", action="store_true", help="leave out the whole protocol runs")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        for label, cmd, target, n in commands(Path(tmp), args.quick):
            n = args.repeat or n
            times = [wall(cmd) for _ in range(n)]
            med = statistics.median(times)
            if base is None:
                base = med
            rows.append((label, med, med / base, target, n))
    print(f"{'command':<72} {'wall [s]':>9} {'ratio':>7} {'target':>7}  runs")
    for label, med, ratio, target, n in rows:
        tgt = f"<= {target:g}x" if target else ""
        mark = "" if target is None else ("  met" if ratio <= target else "  NOT met")
        print(f"{label:<72} {med:9.3f} {ratio:6.2f}x {tgt:>7}  {n}{mark}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
