"""``virtual-lab study NAME [--out DIR] [--executor serial|processes|dask] [--scheduler ADDR]``."""

from __future__ import annotations

import importlib
import time

from ..errors import InputError
from ..fileio import check_output_folder
from ..studies.executors import EXECUTORS

#: study name -> module with ``run(out_dir, executor, scheduler, workers, quiet, **options)``
STUDIES = {
    "factorial": "virtual_lab.studies.factorial",
    "reduction-validation": "virtual_lab.studies.reduction_validation",
    "instrument-error": "virtual_lab.studies.instrument_error",
    "speed-error": "virtual_lab.studies.speed_error",
    "dem-vs-arrays": "virtual_lab.studies.dem_vs_arrays",
}


def add_parser(subparsers):
    p = subparsers.add_parser("study", help="run a study of the lab (tables and figures into a folder)",
                              description="Studies: " + ", ".join(STUDIES) + ". Results (CSV, Markdown, PNG) "
                              "appear in --out only when the whole study succeeded.")
    p.add_argument("name", metavar="NAME", help="one of " + ", ".join(STUDIES))
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: out/study-NAME, -dem added with --dem)")
    p.add_argument("--executor", default="processes", choices=EXECUTORS, help="where the tasks run (default: processes)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask distributed scheduler (with --executor dask); without it a local cluster is started")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: the machine's cores)")
    p.add_argument("--samples", type=int, default=None, help="Monte Carlo samples (instrument-error)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling (integer >= 0)")
    p.add_argument("--dem", action="store_true",
                   help="speed-error: the DEM specimen's knobs (particles, servo tolerance; needs the 'dem' extra)")
    p.add_argument("--repeats", type=int, default=None,
                   help="speed-error: runs per point, its times the best of them (default 3; with --dem 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--overwrite", action="store_true", help="write into an --out folder that already holds files "
                   "(each file the study writes is replaced) instead of refusing")
    p.set_defaults(handler=study_cmd)
    return p


def study_cmd(args) -> int:
    if args.name not in STUDIES:
        raise InputError("NAME", args.name, "one of " + ", ".join(STUDIES))
    try:
        mod = importlib.import_module(STUDIES[args.name])
    except ModuleNotFoundError:
        raise InputError("NAME", args.name, "a study available in this version") from None
    if args.seed < 0:
        raise InputError("--seed", args.seed, "an integer >= 0")
    opts = {}
    # (option, value, the study it belongs to, what a valid value is)
    for option, value, study, allowed in (
            ("--samples", args.samples, "instrument-error", "an integer >= 1 (an empty sweep has no result)"),
            ("--repeats", args.repeats, "speed-error", "an integer >= 1")):
        if value is None:
            continue
        if args.name != study:
            raise InputError(option, value, f"only with the {study} study")
        if value < 1:
            raise InputError(option, value, allowed)
        opts[option[2:]] = value
    if args.name == "instrument-error":
        opts["seed"] = args.seed
    if args.dem:
        if args.name != "speed-error":
            raise InputError("--dem", True, "only with the speed-error study")
        mod = importlib.import_module("virtual_lab.studies.speed_error_dem")
    out = args.out or f"out/study-{args.name}" + ("-dem" if args.dem else "")
    check_output_folder(out, "--out", any_file=True, overwrite=args.overwrite)  # before the study runs
    t0 = time.perf_counter()
    files = mod.run(out, executor=args.executor, scheduler=args.scheduler, workers=args.workers, quiet=args.quiet, **opts)
    print(f"study {args.name}: {len(files)} files in {out} ({time.perf_counter() - t0:.1f} s, executor {args.executor})")
    for f in files:
        print(f"  {f}")
    return 0
