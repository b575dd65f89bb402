"""Bit-for-bit regression check of whole runs: every shipped protocol on both shipped rigs.

    python tests/regression/compare_runs.py write DIR     # run everything, keep the outputs in DIR
    python tests/regression/compare_runs.py check DIR     # run again into a temporary folder, compare with DIR

For each protocol x rig it runs ``virtual-lab run PROTOCOL --rig RIG --seed 7 --quiet`` (the
report is not compared: it holds figures) and ``virtual-lab reduce RUN --against-truth
--format json``.  The check compares every dataset and attribute of the run files bit for bit
(the ``writer`` attribute and software versions excepted: they name the library versions) and
the reduction JSON value by value (floats exactly).  It prints one line per difference and a
summary; exit status 1 when anything differs.  Not collected by pytest (it takes minutes):
it is the tool behind "no behaviour change by accident" (issue 10, item 9).

``--only NAME`` restricts to the protocols whose file name contains NAME.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
RIGS = ("tti-1966", "ideal")
SEED = 7
#: attributes that name software, not behaviour
IGNORED_ATTRS = {"writer"}
IGNORED_GROUPS = {"/start/software_versions"}


def cases(only=None):
    for p in sorted((ROOT / "protocols").glob("*.protocol")):
        if only and only not in p.name:
            continue
        for rig in RIGS:
            yield p, ROOT / "rigs" / f"{rig}.toml", f"{p.stem}@{rig}"


def produce(out_dir: Path, only=None) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = [sys.executable, "-m", "virtual_lab"]
    for proto, rig, name in cases(only):
        run = out_dir / f"{name}.h5"
        rep = out_dir / f"{name}-report"
        r = subprocess.run(exe + ["run", str(proto), "--rig", str(rig), "--seed", str(SEED), "--out", str(run),
                                  "--report", str(rep), "--overwrite", "--quiet"], capture_output=True, text=True)
        (out_dir / f"{name}.run.txt").write_text(f"exit {r.returncode}\n{r.stdout}\n--- stderr\n{r.stderr}")
        r = subprocess.run(exe + ["reduce", str(run), "--against-truth", "--format", "json"], capture_output=True, text=True)
        (out_dir / f"{name}.reduce.json").write_text(r.stdout if r.returncode == 0 else json.dumps({"exit": r.returncode, "stderr": r.stderr}))
        print(f"{name}: done", flush=True)


def _walk(f: h5py.File):
    items = {}

    def visit(name, obj):
        items["/" + name] = obj

    f.visititems(visit)
    items["/"] = f
    return items


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "fc":
        return a.tobytes() == b.tobytes()
    return bool(np.array_equal(a, b))


def compare_h5(a: Path, b: Path, diffs: list[str], name: str) -> None:
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ia, ib = _walk(fa), _walk(fb)
        for key in sorted(set(ia) | set(ib)):
            if any(key.startswith(g) for g in IGNORED_GROUPS):
                continue
            if key not in ia or key not in ib:
                diffs.append(f"{name}: {key} only in {'new' if key in ib else 'baseline'}")
                continue
            oa, ob = ia[key], ib[key]
            if isinstance(oa, h5py.Dataset) and not _same(oa[()], ob[()]):
                diffs.append(f"{name}: dataset {key} differs")
            for at in sorted(set(oa.attrs) | set(ob.attrs)):
                if at in IGNORED_ATTRS:
                    continue
                if at not in oa.attrs or at not in ob.attrs:
                    diffs.append(f"{name}: attribute {key}@{at} only in {'new' if at in ob.attrs else 'baseline'}")
                elif not _same(oa.attrs[at], ob.attrs[at]):
                    diffs.append(f"{name}: attribute {key}@{at} differs")


#: reduction JSON keys that name where the files were, not what they hold
IGNORED_JSON = {"/source"}


def compare_json(a, b, path, diffs, name):
    if path in IGNORED_JSON:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                diffs.append(f"{name}: reduction {path}/{k} only in {'new' if k in b else 'baseline'}")
            else:
                compare_json(a[k], b[k], f"{path}/{k}", diffs, name)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            diffs.append(f"{name}: reduction {path} length {len(a)} -> {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            compare_json(x, y, f"{path}[{i}]", diffs, name)
    elif a != b and not (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b)):
        diffs.append(f"{name}: reduction {path}: {a!r} -> {b!r}")


def check(base: Path, only=None) -> int:
    diffs: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        new = Path(tmp)
        produce(new, only)
        for _, _, name in cases(only):
            if not (base / f"{name}.h5").exists():
                diffs.append(f"{name}: no baseline")
                continue
            compare_h5(base / f"{name}.h5", new / f"{name}.h5", diffs, name)
            ja = json.loads((base / f"{name}.reduce.json").read_text())
            jb = json.loads((new / f"{name}.reduce.json").read_text())
            compare_json(ja, jb, "", diffs, name)
    for d in diffs:
        print(d)
    n = len(list(cases(only)))
    print(f"{n} runs compared, {len(diffs)} differences")
    return 1 if diffs else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("action", choices=("write", "check"))
    ap.add_argument("dir", type=Path)
    ap.add_argument("--only", default=None)
    a = ap.parse_args(argv)
    if a.action == "write":
        produce(a.dir, a.only)
        return 0
    return check(a.dir, a.only)


if __name__ == "__main__":
    sys.exit(main())
