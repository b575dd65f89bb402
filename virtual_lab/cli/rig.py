"""``virtual-lab record`` and ``virtual-lab plot``: recorded cycles of the virtual rig.

``record`` builds a specimen model (the options of ``virtual-lab curve``) and a
:class:`~virtual_lab.rig.rig.Rig` from a rig file, runs N consecutive recorded load cycles at
one peak deviator and writes them to an HDF5 record (docs/records.md) with
:class:`~virtual_lab.records.RecordWriter`: after each cycle the file on disk is a valid
record holding every cycle so far (crash safe), and the run closes with exit status
``success``, or ``failed`` with the reason when the specimen fails (event
``specimen_failure``); nothing recorded before the failure is lost.  One line per cycle is
printed: repetition, peak deviator, axial strain ε1 after the cycle (from the hydrostatic
state, compression positive) and the cycle's flags.  The start block carries the rig's operator
data sheet (:meth:`~virtual_lab.rig.rig.Rig.operator_sheet`, with the σ3 of the record), so
``virtual-lab reduce`` reads the record with no further option.

``plot`` renders one recorded cycle of a record file as an oscillograph strip in the manner
of report 99-1, Figure 4.10 (:func:`virtual_lab.rig.plot.plot_cycle`); it needs only the
record, so digitised real records plot too.

Heavy imports (the rig, the records package with h5py and pandas, matplotlib) happen inside
the handlers, so that building the command-line parser stays cheap.

References: DESIGN.md "Data flow of one recorded cycle" and "Records"; report 99-1 Chapter IV
"Repetitive Testing Procedures" (0.2 s load, 1.8 s rest) and Figure 4.10.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..version import __version__
from .. import units as U
from .common import (
    DEFAULT_RADIUS, FORMULATIONS, _material, _material_parameters, _Options, add_material_options,
    add_output_options, load_rig_file, write_csv, write_json,
)
from ..errors import InputError
from ..fileio import check_output_file, check_output_folder, partial_path
from ..specimen.arrays import ARRAY_NAMES

#: most cycles one ``record`` run may ask for (every cycle republishes the whole file)
MAX_CYCLES = 1000
SEED_LIMIT = 2**63  # Start.seed is an int64 on file

#: the per-cycle summary: (key, kind for the unit label or "" for text, number format)
SUMMARY_COLUMNS = [
    ("repetition", "", "d"),
    ("peak_deviator", "stress", ".6g"),
    ("eps1", "strain", ".6e"),
    ("flags", "", ""),
]
_WIDTHS = (10, 20, 16)


# --------------------------------------------------------------------------- record: library part
#: the commands' descriptions (argparse reflows them)
PLOT_DESCRIPTION = """\
Draw recorded cycle N of a record file (synthetic or digitised) as an oscillograph strip like
report 99-1 Figure 4.10: the load and deflection traces (paper position against time), the
timing lines (heavier every 0.1 s), the shunt-calibration steps, and each channel's calibration.
Writes DIR/cycle-NNN.png atomically."""


@dataclass
class RecordRun:
    """What :func:`record_run` made: the record as written (in memory), and each cycle's result."""

    record: Any  # virtual_lab.records.Record, equal to read_record(path)
    path: Path
    results: list = field(default_factory=list)  # virtual_lab.rig.rig.CycleResult per cycle run

    @property
    def failed(self) -> bool:
        return bool(self.results) and self.results[-1].failed


def software_versions() -> dict[str, str]:
    """Versions of the packages that made a record."""
    import h5py
    import numpy
    import scipy

    return {"virtual_lab": __version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "h5py": h5py.__version__}


def failure_reason(result) -> str:
    """Stop reason of a run ended by a specimen failure (from its ``specimen_failure`` event)."""
    for ev in result.events:
        if ev.kind == "specimen_failure":
            s1 = ev.values.get("sigma1")
            s3 = ev.values.get("sigma3")
            where = ""
            if s1 is not None and s3 is not None:
                where = f" at sigma1 - sigma3 = {float(s1) - float(s3):.6g} Pa (sigma3 = {float(s3):.6g} Pa)"
            return f"specimen_failure in repetition {result.repetition}{where}: {ev.detail}"
    return f"specimen failure in repetition {result.repetition}"


def record_run(rig, deviator: float, cycles: int, out: str | Path, *, start_metadata: dict | None = None,
               truth_metadata: dict | None = None, overwrite: bool = False,
               on_cycle: Callable[[Any], None] | None = None, fsync: bool = True) -> RecordRun:
    """Run ``cycles`` consecutive recorded cycles of ``rig`` at the peak deviator ``deviator``
    [Pa] and write them to the HDF5 record ``out``.

    The start block holds the rig file text, the software versions, the rig's seed and
    fidelities, ``start_metadata`` and the specimen block; the channels are ``rig.channels``.
    Each cycle is appended with its truth, its reading and its events, and published at once.
    The record closes with exit status ``success``, or ``failed`` (reason: the failure event)
    when the specimen fails; an exception closes it as ``failed`` (``aborted`` for
    KeyboardInterrupt) and propagates.  ``on_cycle(result)`` is called after each cycle is
    on disk.  Returns a :class:`RecordRun` whose ``record`` equals the file read back.
    """
    from ..records import Record, RecordWriter, Start, Stop, Truth

    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 1 <= cycles <= MAX_CYCLES:
        raise InputError("cycles", cycles, f"an integer 1 <= N <= {MAX_CYCLES}")
    rig.check_deviator(deviator)  # before the file is made: a 0-cycle record is not left behind
    start = Start(source="synthetic", rig_text=rig.spec.text, software_versions=software_versions(),
                  seed=rig.seed, fidelity={k: str(v) for k, v in rig.spec.fidelity.items()},
                  metadata=dict(start_metadata or {}), specimen=rig.specimen_block())
    truth_md = dict(truth_metadata or {})
    run = RecordRun(record=None, path=Path(out))
    if run.path.exists() and not overwrite:
        raise InputError("out", os.fspath(out), "a file that does not exist yet (or overwrite=True)")
    # an existing record is replaced only by a complete one: until then the new one is the partial file
    work = partial_path(run.path) if run.path.exists() else run.path
    run.path.parent.mkdir(parents=True, exist_ok=True)
    cycles_done, truths, readings, events = [], {}, [], []
    stop = None
    with RecordWriter(work, start, rig.channels, truth_metadata=truth_md, overwrite=True,
                      fsync=fsync) as writer:
        for _ in range(cycles):
            res = rig.record_cycle(deviator)
            run.results.append(res)
            if res.reading is not None:
                writer.add_reading(res.reading, publish=False)
                readings.append(res.reading)
            writer.add_events(res.events)
            events.extend(res.events)
            if res.cycle is not None:
                index = writer.append(res.cycle, res.truth)  # publishes the cycle, reading and events
                cycles_done.append(res.cycle)
                if res.truth is not None:
                    truths[index] = res.truth
            if res.failed:
                stop = Stop("failed", failure_reason(res))
                writer.close(stop.exit_status, stop.reason)
            else:
                writer.publish()  # events of a cycle without a trace (none so far); no-op otherwise
            if on_cycle is not None:
                on_cycle(res)
            if res.failed:
                break
        if stop is None:
            stop = Stop("success", f"{len(cycles_done)} cycles recorded")
            writer.close(stop.exit_status, stop.reason)
    if work != run.path:
        os.replace(work, run.path)
    run.record = Record(start, rig.channels, cycles_done, readings, events, stop,
                        Truth(truths, truth_md))
    return run


# --------------------------------------------------------------------------- record: command
RECORD_DESCRIPTION = """\
Run N consecutive recorded load cycles of the virtual rig (rig file --rig) on a particulate
specimen (the options of 'virtual-lab curve') at the confining pressure --sigma3 and the peak
deviator --deviator, and write them to an HDF5 record (docs/records.md): oscillograph traces in
paper position, calibration sheet, readings, events and the ground truth. The file is valid
after every cycle; it closes with exit status 'success', or 'failed' with the reason when the
specimen fails (the cycles before are kept). Prints one line per cycle: repetition, peak
deviator, axial strain eps1 after the cycle (from the hydrostatic state, compression positive),
flags."""


def add_record_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("record", help="record load cycles of the virtual rig into an HDF5 record",
                              description=RECORD_DESCRIPTION)
    p.add_argument("--rig", required=True, metavar="RIG",
                   help="rig description file (TOML), e.g. rigs/tti-1966.toml or rigs/ideal.toml")
    p.add_argument("--array", required=True, choices=ARRAY_NAMES, help="regular array of spheres")
    p.add_argument("--formulation", required=True, choices=FORMULATIONS,
                   help="consistent (the rig unloads the specimen every cycle, which the "
                        "published equations do not cover: published is refused)")
    add_material_options(p, radius_required=False)
    p.add_argument("--sigma3", required=True, metavar="S",
                   help="confining pressure, >= 0 (psi, or Pa with --units si, or a quantity)")
    p.add_argument("--deviator", required=True, metavar="D",
                   help="peak deviator stress sigma1 - sigma3 of each load pulse, > 0 (psi, or Pa)")
    p.add_argument("--cycles", required=True, type=int, metavar="N",
                   help=f"number of consecutive recorded cycles, 1 <= N <= {MAX_CYCLES}")
    p.add_argument("--seed", type=int, default=0, metavar="K",
                   help="seed of every noise source, 0 <= K < 2**63 (default 0); the same seed "
                        "gives a bit-identical record")
    p.add_argument("--out", required=True, metavar="FILE.h5", help="record file to write")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out file (once the new record is complete; meanwhile it is written "
                        "to <stem>.partial.h5)")
    add_output_options(p)
    p.set_defaults(handler=run_record)
    return p


def _flag_summary(cycle) -> str:
    from ..records import parse_flag

    if cycle is None:
        return ""
    out = []
    for flag in cycle.flags:
        parsed = parse_flag(flag)
        out.append(f"{parsed[0]}:{parsed[1]}" if parsed else flag)
    return ",".join(out)


def _summary_row(res, system: str) -> dict:
    flags = _flag_summary(res.cycle)
    if res.failed:
        flags = ",".join(x for x in (flags, "specimen_failure") if x)
    return {
        "repetition": int(res.repetition),
        "peak_deviator": U.to_display(res.peak_deviator, "stress", system) if res.peak_deviator > 0 else None,
        "eps1": None if res.failed else float(res.strain[0]),
        "flags": flags or None,
    }


def _table_line(row: dict) -> str:
    cells = []
    for (key, _, fmt), width in zip(SUMMARY_COLUMNS, (*_WIDTHS, 0)):
        v = row[key]
        text = "-" if v is None else (v if isinstance(v, str) else format(v, fmt))
        cells.append(text.rjust(width) if width else text)
    return "  ".join(cells).rstrip()


def _table_header(system: str) -> str:
    heads = []
    for (key, kind, _), width in zip(SUMMARY_COLUMNS, (*_WIDTHS, 0)):
        label = U.unit_label(kind, system) if kind else ""
        name = key.replace("_", " ") + (f" [{label}]" if label else "")
        heads.append(name.rjust(width) if width else name)
    return "  ".join(heads).rstrip()


def record_setup(args):
    """Parse the ``record`` options: (rig, deviator [Pa], metadata, truth metadata, options)."""
    from ..rig.rig import Rig
    from ..specimen.models import make_model

    system = args.units
    opts = _Options(system)
    if not 1 <= args.cycles <= MAX_CYCLES:
        raise InputError("--cycles", args.cycles, f"an integer 1 <= N <= {MAX_CYCLES}")
    if not 0 <= args.seed < SEED_LIMIT:
        raise InputError("--seed", args.seed, "an integer 0 <= K < 2**63")
    check_output_file(args.out, "--out", overwrite=args.overwrite)
    spec = load_rig_file(args.rig)
    with opts.blame():
        radius = args.radius if args.radius is not None else DEFAULT_RADIUS
        mat = _material(opts, args, radius)
        sigma3 = opts.quantity("sigma3", args.sigma3, "stress")
        deviator = opts.quantity("deviator", args.deviator, "stress")
        if not deviator > 0.0:
            raise InputError("--deviator", args.deviator, "a peak deviator stress > 0")
        for name in ("array", "formulation", "tangential", "seed"):
            opts.note(name, "--" + name, getattr(args, name))
        # fields raised deep inside that come from an option (the regulator setting is the deviator's)
        opts.note("regulator_pressure", "--deviator", args.deviator)
        opts.note("start.seed", "--seed", args.seed)
        model = make_model(args.array, args.formulation, mat, args.tangential)
        rig = Rig(spec, model, sigma3, seed=args.seed)
        rig.check_deviator(deviator)
    specimen = {
        "array": args.array, "formulation": args.formulation, "tangential": args.tangential,
        "modulus [Pa]": float(mat.E), "poisson [-]": float(mat.nu), "friction [-]": float(mat.f),
        "radius [m]": float(mat.r),
    }
    metadata = {
        "command": "virtual-lab record",
        "rig": spec.name,
        "rig file": str(args.rig),
        "confining pressure [Pa]": float(sigma3),
        "deviator [Pa]": float(deviator),
        "cycles requested": int(args.cycles),
        "specimen options": specimen,
        **rig.operator_sheet(float(sigma3)).to_metadata(),  # what the reduction reads (records.OperatorSheet)
    }
    truth_metadata = {
        "specimen model": type(model).__name__,
        **specimen,
        "confining pressure [Pa]": float(sigma3),
        "deviator [Pa]": float(deviator),
    }
    return rig, deviator, metadata, truth_metadata, {"mat": mat, "sigma3": sigma3}


def run_record(args, out=None) -> int:
    out = out or sys.stdout
    system = args.units
    rig, deviator, metadata, truth_metadata, parsed = record_setup(args)
    su = U.unit_label("stress", system)
    p = _material_parameters(parsed["mat"], system)
    rows: list[dict] = []

    if args.format == "table":
        out.write(f"rig {rig.spec.name} ({args.rig}); {args.array} array, {args.formulation} formulation, "
                  f"{args.tangential} contacts\n")
        out.write(f"E = {p['modulus']:.6g} {su}, nu = {p['poisson']:g}, f = {p['friction']:g}, "
                  f"r = {p['radius']:.6g} {U.unit_label('length', system)}; sigma3 = "
                  f"{U.to_display(parsed['sigma3'], 'stress', system):.6g} {su}, deviator = "
                  f"{U.to_display(deviator, 'stress', system):.6g} {su}; {args.cycles} cycles, seed {args.seed}\n")
        out.write("eps1: from the hydrostatic state, compression positive\n\n")
        out.write(_table_header(system) + "\n")
        out.flush()
    elif args.format == "csv":
        write_csv(out, SUMMARY_COLUMNS, [], system)
        out.flush()

    def on_cycle(res):
        row = _summary_row(res, system)
        rows.append(row)
        if args.format == "table":
            out.write(_table_line(row) + "\n")
        elif args.format == "csv":
            out.write(",".join("" if row[k] is None else str(row[k]) for k, _, _ in SUMMARY_COLUMNS) + "\n")
        out.flush()

    try:
        run = record_run(rig, deviator, args.cycles, args.out, start_metadata=metadata,
                         truth_metadata=truth_metadata, overwrite=args.overwrite, on_cycle=on_cycle)
    except KeyboardInterrupt:
        partial = partial_path(args.out)
        if partial.exists():
            sys.stderr.write(f"interrupted: {args.out} is unchanged; {partial} holds the {len(rows)} new cycles "
                             "recorded, exit status aborted\n")
        else:
            sys.stderr.write(f"interrupted: {args.out} holds the {len(rows)} cycles recorded, exit status aborted\n")
        return 130
    stop = run.record.stop
    n = len(run.record.cycles)
    if args.format == "json":
        write_json(out, {
            "out": str(args.out), "rig": rig.spec.name, "exit_status": stop.exit_status, "reason": stop.reason,
            "cycles_recorded": n,
            "units": {k: U.unit_label(k, system) for k in ("stress", "strain")},
            "rows": rows,
        })
    elif args.format == "table":
        out.write(f"\nwrote {args.out}: {n} cycle{'s' if n != 1 else ''}, exit status {stop.exit_status}"
                  + (f" ({stop.reason})" if stop.exit_status != "success" else "") + "\n")
    return 0


# --------------------------------------------------------------------------- plot
def add_plot_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "plot", help="draw a recorded cycle as an oscillograph strip (PNG)",
        description=PLOT_DESCRIPTION)
    p.add_argument("file", metavar="FILE.h5",
                   help="HDF5 record file: from virtual-lab record, or a digitised real record imported "
                        "with virtual_lab.records.import_digitised and saved with write_record")
    p.add_argument("--cycle", required=True, type=int, metavar="N",
                   help="which recorded cycle: 1-based position in the record's cycles (1 = the first "
                        "cycle recorded, whatever its repetition number)")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for cycle-NNN.png (created if missing)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing cycle-NNN.png instead of refusing")
    p.add_argument("--units", choices=U.UNIT_SYSTEMS, default="us",
                   help="units of the labels: us = in, lb, psi (default); si = mm, N, kPa")
    p.set_defaults(handler=run_plot)
    return p


def run_plot(args, out=None) -> int:
    from ..records import read_record
    from ..rig.plot import plot_cycle

    out = out or sys.stdout
    name = f"cycle-{args.cycle:03d}.png"
    directory = check_output_folder(args.out, "--out", names=(name,), overwrite=args.overwrite)
    record = read_record(args.file)  # RecordError (missing, damaged, not a record) -> exit 2
    n = len(record.cycles)
    if n == 0:
        raise InputError("--cycle", args.cycle, f"a recorded cycle, but {args.file} holds no cycles")
    if not 1 <= args.cycle <= n:
        raise InputError("--cycle", args.cycle, f"1 <= N <= {n} (1-based position in the {n} recorded cycles)")
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    plot_cycle(record, args.cycle - 1, path, units=args.units, title=Path(args.file).name)
    out.write(f"wrote {path}\n")
    return 0


def add_parser(subparsers) -> None:
    """Registry entry (virtual_lab.cli.COMMAND_MODULES): the ``record`` and ``plot`` commands."""
    add_record_parser(subparsers)
    add_plot_parser(subparsers)
