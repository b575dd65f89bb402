"""``virtual-lab report RUN.h5 [--out DIR] [--units us|si]``: (re)build the report page.

The page and its tables are made from the run file alone (or a digitised record's calibration
sheet), so a report can be made again after a change without re-running; ``run`` and
``reduce --out`` call the same :func:`virtual_lab.report.write_report`.
"""

from __future__ import annotations

import sys

UNIT_SYSTEMS = ("us", "si")  # virtual_lab.report.UNIT_SYSTEMS (not imported: keeps --help light)


HELP = "(re)build the report page of a run file or record"
DESCRIPTION = ("Write the report of a run file (or a digitised record): index.html, one self-contained page (figures "
               "chosen by the test, tables, what was run, flags and events; no script, no network), tables for people "
               "in the chosen units, and the reduction's tables in SI under reduction/.")


def add_parser(subparsers):
    p = subparsers.add_parser("report", help=HELP, description=DESCRIPTION)
    p.add_argument("file", metavar="RUN", help="run file (.h5) or digitised calibration sheet (<stem>_calibration.toml)")
    p.add_argument("--out", metavar="DIR", help="report folder (default: <RUN without .h5>-report next to it)")
    p.add_argument("--units", choices=UNIT_SYSTEMS, default="us", help="units of the page, its plots and the human "
                   "tables: us = psi, ksi, in (default); si = kPa, MPa, mm")
    p.add_argument("--overwrite", action="store_true", help="replace the report in a folder that already holds one "
                   "(index.html) instead of refusing")
    p.set_defaults(handler=report_cmd)
    return p


def report_cmd(args) -> int:
    from ..fileio import check_output_folder
    from ..report import default_folder, write_report

    folder = args.out if args.out is not None else default_folder(args.file)
    check_output_folder(folder, "--out", names=("index.html",), overwrite=args.overwrite)
    report = write_report(args.file, folder, units=args.units)
    text = report.summary_text()
    if text:
        sys.stdout.write(text)
    if report.data is not None and report.data.reduction_error:
        sys.stdout.write(report.data.reduction_error + "\n")
    print(f"report: {report.index} ({len(report.files)} files)")
    return 0
