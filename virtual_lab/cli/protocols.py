"""``virtual-lab run`` and ``virtual-lab protocol show``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import InputError
from .common import load_rig_file, option_names

DEFAULT_RIG = Path(__file__).resolve().parents[2] / "rigs" / "tti-1966.toml"


#: the commands' descriptions (argparse reflows them)
RUN_DESCRIPTION = """\
Replay a protocol (protocols/*.protocol) on a modelled rig; write the run file (HDF5 record,
written incrementally: a kill leaves every completed cycle) and a report folder (index.html);
print the recorded cycles with their resilient modulus in the units of --units."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "run", help="replay a protocol on the virtual rig",
        description=RUN_DESCRIPTION)
    p.add_argument("protocol", metavar="PROTOCOL", help="protocol file")
    p.add_argument("--rig", default=str(DEFAULT_RIG), help="rig file (default: rigs/tti-1966.toml)")
    p.add_argument("--out", default=None, help="run file to write (default: out/<protocol>.h5)")
    p.add_argument("--report", default=None, metavar="DIR", help="report folder (default: next to the run file)")
    p.add_argument("--seed", type=int, default=0, help="seed of every noise source (integer >= 0)")
    p.add_argument("--fidelity", default="auto", choices=("auto", "full"),
                   help="auto: model only what each cycle needs; full: every cycle through the hydraulic pulse, no jumps")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run file (and rebuild its report)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing run file and report instead of refusing; the old file stays until the "
                        "new run has finished (meanwhile it is written to <stem>.partial.h5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--units", choices=("us", "si"), default="us",
                   help="units of the summary and the report: us = psi, ksi, in, in/in, %% (default); si = kPa, MPa, mm")
    p.set_defaults(handler=run_cmd)

    q = subparsers.add_parser("protocol", help="inspect protocol files")
    qs = q.add_subparsers(dest="protocol_command", required=True)
    show = qs.add_parser("show", help="list the steps, readings, recordings and simulated duration without running")
    show.add_argument("file", metavar="FILE")
    show.add_argument("--format", choices=("table", "json"), default="table")
    show.set_defaults(handler=show_cmd)
    return p


def show_cmd(args) -> int:
    from ..protocols.parser import load_protocol
    from ..protocols.program import compile_protocol
    from ..protocols.summary import summarise

    proto = load_protocol(args.file)
    summary = summarise(compile_protocol(proto))
    rows = [s.row() for s in summary.steps]
    if args.format == "json":
        print(json.dumps({"protocol": proto.name, "steps": rows, "simulated duration [s]": summary.duration,
                          "repetitions": summary.repetitions, "recordings": summary.recordings,
                          "readings": summary.readings}, allow_nan=False, indent=1))
        return 0
    print(f"protocol {proto.name} ({proto.path})")
    print(f"{'line':>4}  {'step':9s} {'duration [h]':>12} {'readings':>8} {'records':>7}  detail")
    for r in rows:
        print(f"{r['line']:4d}  {r['step']:9s} {r['duration [s]'] / 3600:12.3f} {r['readings']:8d} {r['recordings']:7d}  {r['detail']}")
    print(f"simulated duration: {summary.duration / 86400:.3f} days; {summary.recordings} dynamic records, "
          f"{summary.readings} height/volume readings")
    return 0


#: run_protocol's parameters -> the options of ``virtual-lab run`` (errors name what was typed)
RUN_OPTIONS = {"protocol": "PROTOCOL", "rig": "--rig", "out": "--out", "seed": "--seed", "fidelity": "--fidelity",
               "resume": "--resume", "overwrite": "--overwrite",
               # fields raised deep inside (the run file's start block) that come from an option
               "start.seed": "--seed"}


def run_outputs(args) -> tuple[Path, Path]:
    """The run file and the report folder, checked before any work (virtual_lab.fileio): a run
    that could not write its report is refused before it starts, not after it has run."""
    from ..fileio import check_output_file, check_output_folder

    out = Path(args.out) if args.out else Path("out") / f"{Path(args.protocol).stem}.h5"
    report = Path(args.report) if args.report else out.with_name(out.stem + "-report")
    if args.overwrite and args.resume:
        raise InputError("--overwrite", True, "not together with --resume")
    if not (args.resume and out.is_file()):  # --resume of a missing file: the engine says so
        check_output_file(out, "--out", overwrite=args.overwrite)
    # --resume continues the run and rebuilds its report; --overwrite replaces both
    check_output_folder(report, "--report", names=("index.html",), overwrite=args.overwrite or args.resume)
    return out, report


def run_cmd(args) -> int:
    from ..report.units import display_units

    units = display_units(args.units)
    if args.seed < 0:
        raise InputError("--seed", args.seed, "an integer >= 0")
    out, report = run_outputs(args)
    # the report's modules imported by a child on the other core while the run goes on
    from ._report_worker import ReportWorker

    worker = ReportWorker.start()
    try:
        return _run_and_report(args, units, out, report, worker)
    finally:
        if worker is not None:
            worker.cancel()


def _run_and_report(args, units, out, report, worker) -> int:
    from ..api.runs import run_protocol
    from ..fileio import partial_path

    load_rig_file(args.rig)  # checked first, so that its errors name --rig and the file
    if worker is not None:
        worker.plan(out, report, units.system)
    try:
        with option_names(RUN_OPTIONS):
            summary = run_protocol(args.protocol, rig=args.rig, out=out, seed=args.seed, fidelity=args.fidelity,
                                   resume=args.resume, overwrite=args.overwrite, quiet=args.quiet,
                                   on_publish=None if worker is None else worker.published)
    except KeyboardInterrupt:
        partial = partial_path(out)
        if partial.exists():
            sys.stderr.write(f"interrupted: {out} is unchanged; the new run so far is in {partial} (every completed "
                             f"cycle; continue it with --resume, which replaces {out} when it finishes)\n")
        else:
            sys.stderr.write(f"interrupted: {out} holds every completed cycle, exit status aborted "
                             "(continue it with --resume)\n")
        return 130
    out = Path(summary.path)
    # after the run has closed the run file; in process if the worker could not
    written = worker.write(out, report, units.system) if worker is not None else None
    if written is None:
        from ..report import write_report

        written = write_report(out, report, units=units.system)
    print(f"run file: {out}  ({summary.exit_status}{': ' + summary.reason if summary.reason else ''})")
    print(f"{summary.repetitions} repetitions, {summary.simulated_time / 86400:.3f} simulated days, "
          f"{summary.recorded} dynamic records, {summary.readings} readings")
    sys.stdout.write(written.summary_text())
    for ev in summary.events:
        if ev.kind in ("specimen_failure", "arbitrary_failure", "max_time", "collapse"):
            vals = []
            for k, v in ev.values.items():
                if k.startswith("sigma") or k.startswith("deviator"):
                    vals.append(f"{k} = {units.show(v, 'stress'):.4g} {units.label('stress')}")
                elif isinstance(v, float):
                    vals.append(f"{k} = {v:.6g}")
                else:
                    vals.append(f"{k} = {v}")
            print(f"event {ev.kind}: " + ", ".join(vals))
    print(f"report: {written.index} ({len(written.files)} files)")
    sys.stdout.flush()
    return 0 if summary.exit_status in ("success", "failed") else 1
