"""dem_random_study.py with a log of the engine: every ``EVERY``-th measurement (CPU seconds, time
step, mean stress / σ3, the spread of the three stresses relative to their mean, solid fraction,
unbalanced-force ratio, contacts, sliding fraction, friction) and every ``EVERY``-th move (the
strain increment), to see where a preparation's servo spends its steps.  An odd ``EVERY`` shows
both phases of a period-2 cycle (moves alternating in sign: docs/dem.md, "Dense packings: a stable
servo").  The logging only reads: the packing made is the one the study script makes (checked bit
for bit on the 60-sphere seed 1).  A measuring script, not collected by pytest::

    python tests/benchmarks/dem_prep_log.py 21 make 8000 1 --prep-friction 0 --method overcompress --dir D
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import dem_random_study as study  # noqa: E402
from virtual_lab.specimen.dem import engine as dem_engine  # noqa: E402


def install(every: int, out=sys.stdout) -> None:
    """Wrap LammpsEngine.measure and .move to print every ``every``-th call."""
    measure, move = dem_engine.LammpsEngine.measure, dem_engine.LammpsEngine.move
    counts = {"measure": 0, "move": 0}

    def logged_measure(self):
        state = measure(self)
        counts["measure"] += 1
        if counts["measure"] % every == 0:
            stress = np.asarray(state["stress"], float)
            p = float(stress.mean())
            phi = float(np.sum(4.0 / 3.0 * math.pi * self.radii**3) / np.prod(self.box()))
            print(f"  [{time.process_time():8.1f} cpu] step {self.steps:9d} p/s3 {p / study.SIGMA3:8.4f} "
                  f"spread {(stress.max() - stress.min()) / max(abs(p), 1.0):.2e} phi {phi:.5f} "
                  f"unb {state['unbalanced']:.2e} nc {state['contacts']} sl {state['sliding']:.3f} f {self.friction}",
                  file=out, flush=True)
        return state

    def logged_move(self, dstrain, steps, damped=False):
        counts["move"] += 1
        if counts["move"] % every == 0:
            print(f"  move {np.asarray(dstrain).tolist()} steps {steps} damped {damped}", file=out, flush=True)
        return move(self, dstrain, steps, damped)

    dem_engine.LammpsEngine.measure = logged_measure
    dem_engine.LammpsEngine.move = logged_move


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or not argv[0].isdigit() or int(argv[0]) < 1:
        print(__doc__, file=sys.stderr)
        return 2
    install(int(argv[0]))
    return study.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
