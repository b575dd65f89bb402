"""A RecordWriter killed with SIGKILL in the middle of a long run leaves a readable record.

The child process appends cycles as fast as it can and prints each index once ``append`` has
returned; the parent kills it (no cleanup, no atexit, no flush) while it is writing the next cycle.
The file must read back with every cycle whose append returned, each bit-identical to what was
appended, and no stop block (the run did not finish); in journal mode (what runs use) the file
and its journal beside it, with a snapshot of the file every few publishes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from records_builders import make_cycle, make_record

from virtual_lab.records import read_record

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL (POSIX)")

HERE = Path(__file__).resolve().parent
N_SAMPLES = 2000

CHILD = f"""
import sys
sys.path.insert(0, {str(HERE)!r})
import numpy as np
from records_builders import make_cycle, make_record
from virtual_lab.records import RecordWriter

record = make_record(n_cycles=0)
rng = np.random.default_rng(11)
journal = sys.argv[2] == "journal"
with RecordWriter(sys.argv[1], record.start, record.channels, truth_metadata={{}}, journal=journal,
                  snapshot_interval=0.02) as writer:
    print("open", flush=True)
    for i in range(100000):
        cycle, truth = make_cycle(i, rng, n={N_SAMPLES})
        writer.append(cycle, truth)
        print(i, flush=True)
"""


@pytest.mark.parametrize("mode", ["whole", "journal"])
@pytest.mark.parametrize("kill_after, delay", [(4, 0.0), (12, 0.003)])
def test_sigkill_mid_write_leaves_every_completed_cycle(tmp_path, kill_after, delay, mode):
    path = tmp_path / "long.h5"
    pythonpath = [str(HERE.parents[2])] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(pythonpath))
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path), mode], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
    seen = None
    try:
        for line in child.stdout:
            if line.strip() == str(kill_after):
                seen = line.strip()
                time.sleep(delay)  # land somewhere inside a later append
                break
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait(timeout=10)
        # what the child printed before it died: through the same buffered reader (communicate()
        # reads the pipe itself and would miss the lines this reader had already buffered)
        rest, err = child.stdout.read(), child.stderr.read()
        child.stdout.close()
        child.stderr.close()
    assert seen == str(kill_after), f"child ended early: {err}"
    assert child.returncode == -signal.SIGKILL
    # the child may have run ahead of the parent: the last index it printed before dying
    printed = [int(x) for x in rest.split() if x.isdigit()]
    last = max([kill_after] + printed)

    back = read_record(path)
    # every append that returned is in the file; at most the one being written when killed is extra
    assert last + 1 <= len(back.cycles) <= last + 2
    assert back.stop is None
    rng = np.random.default_rng(11)
    for i, got in enumerate(back.cycles):
        cycle, truth = make_cycle(i, rng, n=N_SAMPLES)
        assert got == cycle, f"cycle {i} differs"
        assert back.truth.cycles[i] == truth
    assert back.start == make_record(n_cycles=0).start
    leftovers = [p.name for p in tmp_path.iterdir() if p.name not in ("long.h5", "long.h5.journal")]
    assert (tmp_path / "long.h5.journal").exists() == (mode == "journal")
    assert all(name.startswith("long.h5.tmp-") for name in leftovers) and len(leftovers) <= 1
