"""Bit-for-bit check of recorded rig cycles between two checkouts of the code.

    python tests/regression/compare_rig_cycles.py OTHER_TREE      # this tree against OTHER_TREE

Runs 84 cycles in each tree (a subprocess with the tree first on the path): both shipped rigs
and seven variants of the TTI rig (static galvanometers, ideal reader, Radau, 10 kHz / 48 points,
haversine pulses, other timings, eight cycles of one rig to shakedown), the fcc and loose-3d
arrays, a seating load and a permanent-strain law, recorded, unrecorded and advanced cycles,
off-paper events and a specimen failure;
and compares every array (bytes), reading and event list.  Exit status 1 when anything differs.
Faster than ``compare_runs.py`` (no run files, no reductions) and closer to the rig's code: the
check behind the speed work of issue 11 item 3 (docs/performance.md, "Rig").
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def dump(root: Path, out: Path) -> None:
    """Run the cycles with the code of ``root`` (already first on sys.path) and pickle them."""
    import dataclasses

    from virtual_lab.rig.rig import Rig
    from virtual_lab.rig.rigfile import load_rig
    from virtual_lab.specimen.contact import Material
    from virtual_lab.specimen.models import make_model

    psi, inch = 6894.757293168, 0.0254
    spec, ideal = load_rig(root / "rigs" / "tti-1966.toml"), load_rig(root / "rigs" / "ideal.toml")
    res = {}

    def keep(key, r):
        res.update({f"{key}.rep": r.repetition, f"{key}.peak": r.peak_deviator, f"{key}.strain": np.array(r.strain),
                    f"{key}.events": repr(r.events)})
        if r.cycle is not None:
            res.update({f"{key}.time": r.cycle.time, f"{key}.tl": r.cycle.timing_lines,
                        f"{key}.flags": repr(r.cycle.flags), f"{key}.reading": repr(r.reading)})
            res.update({f"{key}.tr.{k}": v for k, v in r.cycle.traces.items()})
            res.update({f"{key}.truth.{f.name}": np.asarray(getattr(r.truth, f.name))
                        for f in dataclasses.fields(r.truth)})

    def model(kind):
        return make_model(kind, "consistent", Material(10e6 * psi, 0.2, 0.5, 0.1 * inch))

    variants = [("default", spec, {}, 3), ("static", spec.with_fidelity(galvanometer="static"), {}, 2),
                ("idealreader", spec.with_fidelity(reader="ideal"), {}, 1), ("idealrig", ideal, {}, 2),
                ("radau", spec.replace_values({"rig.hydraulic_solver": "radau"}), {}, 1),
                ("10k48", spec.replace_values({"rig.internal_rate": 10_000.0, "rig.specimen_points": 48}), {}, 1),
                ("haversine", spec, {"shape": "haversine"}, 2), ("ontime", spec, {"on_time": 0.1, "off_time": 1.0}, 1),
                ("steady", spec, {}, 8)]  # shaken down: the load path is answered from the last cycle's
    for name, s, kw, n in variants:
        for kind in ("fcc", "loose-3d"):
            dev = 10 * psi if kind == "fcc" else 3 * psi
            rig = Rig(s, model(kind), 20 * psi, seed=3)
            if name == "default" and kind == "fcc":
                rig.set_contact(2 * psi)
                rig.set_permanent_law(1e-4, 0.2)
            for i in range(n):
                keep(f"{name}.{kind}.{i}", rig.record_cycle(dev, **kw))
            keep(f"{name}.{kind}.big", rig.record_cycle(40 * psi if kind == "fcc" else 7 * psi))
            if rig.failed:
                continue
            rig.advance(dev / 2, 3)
            keep(f"{name}.{kind}.after", rig.record_cycle(dev / 2, record=False))
            res[f"{name}.{kind}.reading2"] = repr(rig.take_reading("x"))
            res[f"{name}.{kind}.exc"] = rig.excitation("load", 2, np.arange(100) / 50.0)
    rig = Rig(spec, model("loose-3d"), 20 * psi, seed=3)
    for dev in (5, 10, 15, 20, 30, 60):  # off the paper, then the specimen fails
        try:
            keep(f"fail.{dev}", rig.record_cycle(dev * psi))
        except Exception as exc:  # the cycles after the failure refuse: their error is compared too
            res[f"fail.{dev}.exc"] = repr(exc)
    res["fail.events"] = repr(rig.events)
    with open(out, "wb") as fh:
        pickle.dump(res, fh)


def run_in(tree: Path, out: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--dump", str(tree), str(out)], env=env, check=True)


def differences(a: dict, b: dict) -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            out.append(f"{k}: only in one tree")
        elif isinstance(a[k], np.ndarray):
            x, y = a[k], b[k]
            if x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes():
                d = float(np.max(np.abs(x - y))) if x.shape == y.shape and x.size else None
                out.append(f"{k}: arrays differ (largest difference {d})")
        elif a[k] != b[k]:
            out.append(f"{k}: {str(a[k])[:120]} | {str(b[k])[:120]}")
    return out


def main(argv: list[str]) -> int:
    if argv[:1] == ["--dump"]:
        sys.path.insert(0, argv[1])
        dump(Path(argv[1]), Path(argv[2]))
        return 0
    if len(argv) != 1:
        print(__doc__)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        here, there = Path(tmp) / "here.pkl", Path(tmp) / "there.pkl"
        run_in(ROOT, here)
        run_in(Path(argv[0]).resolve(), there)
        a, b = (pickle.load(open(p, "rb")) for p in (here, there))
    diffs = differences(a, b)
    for line in diffs:
        print(line)
    print(f"{len(a)} items compared, {len(diffs)} differences")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
