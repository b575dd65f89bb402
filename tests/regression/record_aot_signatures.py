"""Record the entry kernels of the shipped protocols' runs for the ahead-of-time module.

    python tests/regression/record_aot_signatures.py [--check]

Runs every shipped protocol but the DEM one on both shipped rigs through numba's JIT and writes
``virtual_lab/_aot_kernels.json``: each kernel Python code called in the runs, with the argument
and result types of its specialisations (see ``virtual_lab/_aot.py``).  The runs are made twice,
in two processes: the first fills numba's cache; in the second every kernel is *loaded* from the
cache, and a loaded kernel does not type its callees, so the kernels with specialisations are
exactly those called from Python (the second run fails if numba compiled anything).  ``--check``
compares with the file instead of writing it (exit status 1 when they differ).  Not collected by
pytest (it runs every protocol: half a minute with numba's cache warm).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from virtual_lab import _aot, _numba  # noqa: E402
from virtual_lab.cli import main  # noqa: E402


def run_all(protocols=None, rigs=("tti-1966", "ideal")) -> None:
    _numba.materialise()
    protocols = protocols or [p for p in sorted((ROOT / "protocols").glob("*.protocol")) if "dem" not in p.name]
    with tempfile.TemporaryDirectory() as tmp:
        for rig in rigs:
            for p in protocols:
                argv = ["run", str(p), "--rig", str(ROOT / "rigs" / f"{rig}.toml"), "--out",
                        os.path.join(tmp, "r.h5"), "--report", os.path.join(tmp, "report"), "--overwrite", "--quiet"]
                with contextlib.redirect_stdout(io.StringIO()):
                    code = main(argv)
                if code not in (0, None):
                    raise SystemExit(f"{p.name} on {rig}: exit status {code}")


def record() -> dict:
    from numba.core.registry import CPUDispatcher

    run_all()
    out: dict[str, list] = {}
    for kernel in _numba._REGISTRY:
        d = kernel.dispatcher
        if not isinstance(d, CPUDispatcher) or kernel.options.get("inline") == "always":
            continue
        if d.stats.cache_misses:
            raise SystemExit(f"numba compiled {kernel.__qualname__} in the recording run; run again")
        for sig in d.signatures:
            try:
                codes = [_aot.encode_type(t) for t in sig]
                _aot.make_guard(codes)
                result = _aot.encode_type(d.overloads[sig].signature.return_type)
            except ValueError:
                continue
            out.setdefault(f"{kernel.__module__}:{kernel.__qualname__}", []).append({"args": codes, "result": result})
    return dict(sorted(out.items()))


def main_(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the file, do not write it")
    parser.add_argument("--warm-up", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.warm_up:
        run_all()
        return 0
    subprocess.run([sys.executable, __file__, "--warm-up"], check=True)
    kernels = record()
    if args.check:
        old = json.loads(_aot.SIGNATURES_FILE.read_text(encoding="utf-8"))["kernels"]
        same = old == kernels
        print(f"{_aot.SIGNATURES_FILE.name}: {'up to date' if same else 'DIFFERS from the runs'}")
        return 0 if same else 1
    text = json.dumps({"about": "entry kernels of the shipped protocols' runs with their argument and result types "
                       "(tests/regression/record_aot_signatures.py; see virtual_lab/_aot.py)", "kernels": kernels},
                      indent=1) + "\n"
    tmp = _aot.SIGNATURES_FILE.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, _aot.SIGNATURES_FILE)
    print(f"{_aot.SIGNATURES_FILE}: {len(kernels)} kernels, {sum(map(len, kernels.values()))} signatures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
