"""``virtual-lab reduce FILE``: reduce a record from the command line.

``add_parser(subparsers)`` adds the ``reduce`` subcommand to the ``virtual-lab`` parser (register
``"virtual_lab.cli.reduction"`` in ``virtual_lab.cli.COMMAND_MODULES``); ``main(argv)`` runs it
alone (``python -m virtual_lab.cli.reduction FILE ...``).

FILE is a record file (HDF5, ``.h5``) or the calibration sheet of a digitised record
(``<stem>_calibration.toml``, with ``<stem>_traces.csv`` or ``<stem>_traces/``, and optionally
``<stem>_timing_lines.csv`` and ``<stem>_readings.csv`` next to it, as ``export_digitised``
writes them).  Output on stdout in ``--format table|csv|json``; ``--out DIR`` also writes the
tables (CSV, SI), ``reduction.json`` and the plots, every file through a temporary file, all
renamed only once everything has been made (nothing is written half).  ``--against-truth``
(synthetic records only) adds the truth and the relative error of every reduced quantity.

Bad input: one line ``virtual-lab: error: ...`` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from typing import TYPE_CHECKING

from ..constants import INCH, POUND_FORCE
from ..errors import InputError, VirtualLabError
from .common import option_names

if TYPE_CHECKING:  # the records and the reduction (pandas, h5py) are imported by the handler only
    from ..reduction.config import ReductionConfig
    from ..reduction.result import Reduction

PROG = "virtual-lab"
FORMATS = ("table", "csv", "json")
UNIT_SYSTEMS = ("us", "si")
#: display columns of the table and CSV output: (column, kind, format)
DISPLAY = [("cycle", "", "d"), ("repetition", "", "d"), ("label", "", ""), ("sigma3 [Pa]", "stress", ".4g"),
           ("deviator peak [Pa]", "stress", ".5g"), ("deviator cyclic [Pa]", "stress", ".5g"),
           ("resilient strain [-]", "strain", ".5e"), ("permanent strain [-]", "strain", ".5e"),
           ("resilient modulus [Pa]", "modulus", ".5g"), ("secant modulus [Pa]", "modulus", ".5g"),
           ("M_z [Pa]", "modulus", ".5g"), ("flags", "", "")]
SEQ_DISPLAY = [("sequence", "", "d"), ("cycles", "", "d"), ("sigma3 [Pa]", "stress", ".4g"),
               ("deviator cyclic [Pa]", "stress", ".5g"), ("resilient strain [-]", "strain", ".5e"),
               ("resilient modulus [Pa]", "modulus", ".5g")]
# the records' factors (virtual_lab.records.unit_factor "psi", "ksi"), the same expressions
_PSI = POUND_FORCE / INCH**2
_KSI = 1e3 * POUND_FORCE / INCH**2
_FACTOR = {"us": {"stress": (_PSI, "psi"), "modulus": (_KSI, "ksi"), "strain": (1.0, "-")},
           "si": {"stress": (1e3, "kPa"), "modulus": (1e6, "MPa"), "strain": (1.0, "-")}}


#: the commands' descriptions (argparse reflows them)
REDUCE_DESCRIPTION = """\
Reduce a synthetic or digitised record with the one reduction pipeline (docs/reduction.md): per
cycle the peak deviator, resilient strain, resilient and secant moduli, M_z, permanent strain;
histories of height, volume, unit weight and saturation; moduli against sigma3 with Eq 1.1 and
universal-model constants; AASHTO T 307 summary."""


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE",
                   help="record file (.h5) or digitised calibration sheet (<stem>_calibration.toml)")
    p.add_argument("--format", choices=FORMATS, default="table", help="output on stdout (default table)")
    p.add_argument("--units", choices=UNIT_SYSTEMS, default="us",
                   help="display units of table/csv: us (psi, ksi) or si (kPa, MPa); JSON and --out files are SI")
    p.add_argument("--out", metavar="DIR", help="also write the report to DIR: index.html, tables in the --units system, and the SI machine tables with reduction.json under DIR/reduction/ (the page run writes)")
    p.add_argument("--overwrite", action="store_true", help="replace the report in an existing --out DIR (one "
                   "holding index.html) instead of refusing")
    p.add_argument("--against-truth", action="store_true",
                   help="add the truth and the relative error of every reduced quantity (synthetic records only)")
    p.add_argument("--compliance", metavar="FILE",
                   help="cell-compliance calibration: a concrete-cylinder record (.h5), a CSV force_<unit>,"
                        "deflection_<unit>, or a TOML/JSON table")
    p.add_argument("--config", metavar="FILE", help="TOML reduction config ([cell], [compliance], [confining], "
                                                    "[material], [options]; docs/reduction.md)")
    p.add_argument("--shunt", choices=("check", "rescale", "ignore"), help="shunt-calibration handling (default check)")
    p.add_argument("--galvanometer-delay", choices=("ignore", "correct"),
                   help="correct each trace for its galvanometer's delay 2ζ/ω_n (default ignore)")
    p.add_argument("--reading-resolution", metavar="LENGTH",
                   help="step the traces were read to, with its unit, e.g. '0.01 in' or '0.25 mm' of paper "
                        "(default: found from each trace, 0 for a continuous trace)")
    p.add_argument("--resolution-tolerance", metavar="FRACTION", type=float,
                   help="flag low_resolution when the reading resolution alone can move the resilient modulus by "
                        "more than this fraction (default 0.05)")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``reduce`` to the ``virtual-lab`` subcommands."""
    p = subparsers.add_parser(
        "reduce", help="reduce a record: stress-strain curves, moduli, permanent strain, volume histories",
        description=REDUCE_DESCRIPTION)
    _add_arguments(p)
    p.set_defaults(handler=run)
    return p


#: options of ``reduce`` that set a field of the config (errors about ``config.<field>`` name the option)
CONFIG_OPTIONS = {"shunt": "--shunt", "galvanometer_delay": "--galvanometer-delay",
                  "reading_resolution": "--reading-resolution", "resolution_tolerance": "--resolution-tolerance"}


def build_config(args) -> ReductionConfig:
    from ..reduction.calibration_record import read_compliance_file
    from ..reduction.config import ReductionConfig

    files = {"--config": args.config, "--compliance": args.compliance}
    with option_names({}, files):
        cfg = ReductionConfig.from_toml(args.config) if args.config else ReductionConfig()
    changes, given = {}, {}
    if args.compliance:
        # a calibration record is reduced with this config's cell and options, its own σ3
        with option_names({}, files):
            changes["compliance"] = read_compliance_file(args.compliance, config=cfg.replace(sigma3=None))
    for name, option in CONFIG_OPTIONS.items():
        text = getattr(args, name)
        if text is None:
            continue
        given[f"config.{name}"] = (option, text)
        changes[name] = parse_length(text, option) if name == "reading_resolution" else text
    with option_names(given):
        return cfg.replace(**changes) if changes else cfg


def parse_length(text: str, field: str) -> float:
    """``"0.01 in"`` -> 0.000254 [m]; a unit is required (the CLI never guesses units)."""
    from ..records import unit_factor

    parts = str(text).strip().split()
    if len(parts) != 2:
        raise InputError(field, text, "a number and a length unit, e.g. '0.01 in' or '0.25 mm'")
    try:
        value = float(parts[0])
    except ValueError:
        raise InputError(field, text, "a number and a length unit, e.g. '0.01 in' or '0.25 mm'") from None
    return value * unit_factor(parts[1], "length", field)


# --------------------------------------------------------------------------- output
def _display(value, kind, fmt, system):
    if value is None or (isinstance(value, float) and value != value):
        return "-"
    if kind == "" and isinstance(value, list):
        return str(len(value))
    if kind:
        f, _ = _FACTOR[system][kind]
        value = value / f
    return format(value, fmt) if fmt else str(value)


def _header(col, kind, system):
    if not kind:
        return col
    name = col.rsplit(" [", 1)[0]
    return f"{name} [{_FACTOR[system][kind][1]}]"


def table_text(red: Reduction, system: str) -> str:
    out = io.StringIO()
    out.write(f"reduction of {red.source or 'a record'}: {len(red.cycles)} cycles, "
              f"{int(red.cycles['reduced'].sum()) if len(red.cycles) else 0} reduced\n\n")

    def table(df, cols):
        heads = [_header(c, k, system) for c, k, _ in cols]
        cells = [[_display(row[c], k, f, system) for c, k, f in cols] for _, row in df.iterrows()]
        widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(heads)]
        out.write("  ".join(h.rjust(w) for h, w in zip(heads, widths)).rstrip() + "\n")
        for r in cells:
            out.write("  ".join(v.rjust(w) for v, w in zip(r, widths)).rstrip() + "\n")

    table(red.cycles, DISPLAY)
    if not red.sequences.empty:
        out.write("\nAASHTO T 307 sequences (means of the last cycles):\n")
        table(red.sequences, SEQ_DISPLAY)
    h, u = red.hypothesis, red.universal
    def g(v, fmt=".5g"):
        return "-" if v is None else format(v, fmt)

    out.write("\nEq 1.1 (modulus of deformation K2 + 2 K3 sigma3): ")
    out.write(f"K1 = {g(h.K1, '.4g')}, K2 = {g(h.K2)} Pa, K3 = {g(h.K3)}\n")
    out.write(f"universal model: k1 = {g(u.k1)}, k2 = {g(u.k2)}, k3 = {g(u.k3)}\n")
    f = red.failure
    out.write(f"arbitrary failure ({100 * f['criterion [-]']:g} % permanent strain): "
              + (f"at repetition {f['repetition']:.6g}\n" if f["failed"] else "not reached\n"))
    for flagged in (r for _, r in red.cycles.iterrows() if r["flags"]):
        for fl in flagged["flags"]:
            out.write(f"flag: {fl}\n")
    for note in red.notes + list(h.notes) + list(u.notes):
        out.write(f"note: {note}\n")
    return out.getvalue()


def csv_text(red: Reduction, system: str) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow([_header(c, k, system) for c, k, _ in DISPLAY])
    for _, row in red.cycles.iterrows():
        cells = []
        for c, k, _ in DISPLAY:
            v = row[c]
            if c == "flags":
                cells.append("; ".join(v))
            elif v is None or (isinstance(v, float) and v != v):
                cells.append("")
            else:
                cells.append(repr(float(v) / _FACTOR[system][k][0]) if k else v)
        w.writerow(cells)
    return out.getvalue()


def run(args, out=None) -> int:
    """The ``reduce`` handler; returns the exit status."""
    from ..reduction.output import json_document, load_record
    from ..reduction.pipeline import reduce_record

    out = out or sys.stdout
    if args.out:
        from ..fileio import check_output_folder

        check_output_folder(args.out, "--out", names=("index.html",), overwrite=args.overwrite)
    record = load_record(args.file)
    if args.against_truth and (record.truth is None or not record.is_synthetic):
        raise InputError("--against-truth", record.start.source, "a synthetic record with a truth block")
    red = reduce_record(record, build_config(args), source=str(args.file))
    comparison = None
    if args.against_truth:
        from ..reduction.truth import compare_with_truth

        comparison = compare_with_truth(record, red)
    if args.format == "json":
        text = json.dumps(json_document(red, comparison), indent=2, allow_nan=False) + "\n"
    elif args.format == "csv":
        text = csv_text(red, args.units)
    else:
        text = table_text(red, args.units)
        if comparison is not None:
            text += "\nlargest |relative error| against the truth:\n"
            for k, v in comparison.summary.items():
                text += f"  {k}: {'-' if v is None else format(v, '.3e')}\n"
    if args.out:
        # the same page and tables as a run's report (virtual_lab.report): index.html, the human
        # tables in the display units, the machine tables (SI) under reduction/
        from ..report import write_report

        with option_names({"out_dir": "--out", "units": "--units"}):
            report = write_report(args.file, args.out, units=args.units, reduction=red, record=record)
        if args.format == "table":
            text += f"wrote {report.index} ({len(report.files)} files)\n"
    out.write(text)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``virtual-lab reduce`` on its own: ``python -m virtual_lab.cli.reduction FILE ...``."""

    class _Parser(argparse.ArgumentParser):
        def error(self, message):
            self.exit(2, f"{PROG}: error: {message} (see {self.prog} --help)\n")

    parser = _Parser(prog=f"{PROG} reduce", description=__doc__.splitlines()[0])
    _add_arguments(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    try:
        return run(args)
    except VirtualLabError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
