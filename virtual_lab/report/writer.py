"""Writing a report folder: ``index.html``, the human tables (report units) and the machine
tables (``reduction/``, SI), every file through a temporary file beside it, renamed only when
all the files of its folder are written (a failure leaves the previous files as they were).

The report is made from the run file alone (after the run has closed it), so ``virtual-lab
report RUN.h5`` rebuilds exactly what ``run`` wrote, and a slow figure never holds the data.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, VirtualLabError
from . import tables
from .content import ReportData, factorial_curves, parse_protocol_text, run_kinds
from .page import page
from .units import display_units

INDEX = "index.html"


@dataclass
class Report:
    """A written report: the page, every file written, and what they were made from."""

    index: Path
    files: list[Path] = field(default_factory=list)
    data: ReportData | None = None

    @property
    def reduction(self):
        return None if self.data is None else self.data.reduction

    def summary_text(self) -> str:
        """The per-cycle table for the terminal (``run``), in the report's units."""
        return tables.summary_text(self.data) if self.data is not None else ""


def default_folder(source: str | os.PathLike) -> Path:
    """``out/run.h5`` -> ``out/run-report`` (where ``run`` puts it)."""
    p = Path(source)
    return p.with_name(p.stem + "-report")


def preload() -> None:
    """Import now what writing a report imports on first use (the reduction, its fits' scipy,
    the protocol parser, pandas' CSV and dict writers, the page's helpers), for a process that
    writes a report later and has a core to spare meanwhile: the run command's report worker
    calls it while the run goes on, so that the report after the run pays none of it (the main
    job's report: 0.29 s in a fresh worker, 0.14 s with this; docs/performance.md).  A report of
    a run of the shipped protocols imports nothing more afterwards
    (``tests/unit/test_report_worker.py``); a factorial's curves still import the specimen."""
    import html  # noqa: F401 - tables
    import platform  # noqa: F401 - content.report_versions
    import tomllib  # noqa: F401 - the rig text of the start block

    from ..protocols.parser import parse_protocol  # noqa: F401 - content.parse_protocol_text
    from ..reduction import calibration, compare_with_truth, fits, output, reduce_record  # noqa: F401

    fits.preload()
    from ..specimen import arrays, names  # noqa: F401 - the parser's specimen step

    import pandas as pd

    frame = pd.DataFrame({"a": [1.0], "b": ["x"]})
    frame.to_csv(io.StringIO(), index=False)  # pandas imports its CSV writer on first use
    frame.to_dict("records")  # and its dict conversion


def gather(source: str | os.PathLike, units="us", reduction=None, *, record=None, config=None,
           memo=None) -> ReportData:
    """Everything the report needs, from a run file or a digitised record (or the objects);
    ``memo``: a :class:`~virtual_lab.reduction.pipeline.ReductionMemo` of the growing record
    (the same report, fewer cycles reduced again)."""
    from ..reduction.output import load_record

    u = display_units(units)
    source = str(source)
    if record is None:
        record = load_record(source)
    data = ReportData(source, record, u)
    if reduction is None:
        if record.cycles:
            from ..reduction import reduce_record

            try:
                reduction = reduce_record(record, config, source=source, memo=memo)
            except VirtualLabError as exc:
                data.reduction_error = f"the record was not reduced: {exc}"
    elif len(reduction.cycles) != len(record.cycles):
        raise InputError("reduction", len(reduction.cycles), f"a reduction of this record ({len(record.cycles)} cycles)")
    data.reduction = reduction
    if reduction is not None and record.truth is not None and record.is_synthetic:
        from ..reduction import compare_with_truth

        data.comparison = compare_with_truth(record, reduction, memo=memo)
    name = str((record.start.metadata or {}).get("protocol", ""))
    data.protocol, data.protocol_error = parse_protocol_text(record.start.protocol_text, name)
    data.kinds = run_kinds(data.protocol, reduction, record)
    if data.kinds.factorial and data.protocol is not None:
        data.factorial = factorial_curves(data.protocol)
    return data


def report_files(data: ReportData) -> tuple[dict[str, bytes], dict[str, str]]:
    """The files beside the page (relative name -> bytes) and what each holds."""
    from ..reduction.output import _frame_csv, json_document  # the tables as ``reduce --out`` writes them

    u = data.units
    files: dict[str, bytes] = {}
    about: dict[str, str] = {}
    red = data.reduction
    rows = tables.cycle_rows(data)
    if rows:
        files["recorded_cycles.csv"] = tables.csv_bytes(rows, tables.cycle_columns(data), u)
        about["recorded_cycles.csv"] = "one row per recorded cycle: stresses, resilient modulus, resolution, truth"
    if red is not None and not red.history.empty:
        files["readings.csv"] = tables.csv_bytes(tables.frame_rows(red.history), tables.HISTORY_COLUMNS, u)
        about["readings.csv"] = "height, volume, permanent strain, unit weight and saturation at each reading"
    if red is not None and len(red.levels) >= 2:
        files["moduli_by_sigma3.csv"] = tables.csv_bytes(tables.frame_rows(red.levels), tables.LEVEL_COLUMNS, u)
        about["moduli_by_sigma3.csv"] = "mean moduli at each confining-pressure level"
    if red is not None and not red.sequences.empty:
        files["t307_sequences.csv"] = tables.csv_bytes(tables.frame_rows(red.sequences), tables.SEQUENCE_COLUMNS, u)
        about["t307_sequences.csv"] = "AASHTO T 307 summary: means of the last cycles of each sequence"
    flags = tables.flag_rows(data)
    if flags:
        files["flags.csv"] = tables.csv_bytes(flags, tables.FLAG_COLUMNS, u)
        about["flags.csv"] = "every flag of every cycle"
    if data.record.events:
        files["events.csv"] = tables.events_csv(data.record, u)
        about["events.csv"] = "every event of the run, stresses in the report's units"
    if data.factorial is not None and not data.factorial.empty:
        files["factorial_curves.csv"] = _factorial_csv(data)
        about["factorial_curves.csv"] = "every point of every factorial curve"
    if red is not None:
        machine = {"cycles.csv": red.cycles, "curves.csv": red.curves, "history.csv": red.history,
                   "levels.csv": red.levels, "sequences.csv": red.sequences}
        text = {"cycles.csv": "every cycle column of the reduction", "curves.csv": "loading branches point by point",
                "history.csv": "the readings' histories", "levels.csv": "moduli by σ3 level",
                "sequences.csv": "AASHTO T 307 summary"}
        for name, df in machine.items():
            files[f"reduction/{name}"] = _frame_csv(df)
            about[f"reduction/{name}"] = text[name]
        doc = json_document(red, data.comparison)
        files["reduction/reduction.json"] = (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode()
        about["reduction/reduction.json"] = "the whole reduction (cycles, fits, histories, options, notes)"
        if data.comparison is not None:
            files["reduction/truth.csv"] = _frame_csv(data.comparison.cycles)
            files["reduction/truth_curves.csv"] = _frame_csv(data.comparison.curves)
            about["reduction/truth.csv"] = "reduced against true, per cycle (synthetic record)"
            about["reduction/truth_curves.csv"] = "loading branches against the truth, point by point"
    elif data.reduction_error:
        files["reduction/reduction_error.txt"] = (data.reduction_error + "\n").encode()
        about["reduction/reduction_error.txt"] = "why the record was not reduced"
    return files, about


def _factorial_csv(data: ReportData) -> bytes:
    u = data.units
    df = data.factorial
    out = df[["factorial", "array", "formulation", "test", "set", "friction [-]", "poisson [-]"]].copy()
    for col, name, kind in (("modulus [Pa]", "modulus", "stress"), ("sigma3 start [Pa]", "sigma3 start", "stress"),
                            ("dsigma1 [Pa]", "dsigma1", "stress"), ("sigma1 [Pa]", "sigma1", "stress"),
                            ("sigma3 [Pa]", "sigma3", "stress")):
        out[u.head(name, kind)] = u.show(df[col].to_numpy(float), kind)
    out["eps1 [%]"] = 100 * df["eps1 [-]"]
    buf = io.StringIO()
    out.to_csv(buf, index=False, lineterminator="\n")
    return buf.getvalue().encode()


def write_files(folder: Path, files: dict[str, bytes]) -> list[Path]:
    """Write the files with the reduction's atomic writer (``virtual_lab.reduction.output.write_all``:
    temporary files, fsync, then every rename; nothing replaced on an error), one batch per
    folder: the machine tables first, then the page and the tables for people, so that a page
    never links to a table that is not there."""
    from ..reduction.output import write_all

    batches: dict[Path, dict[str, bytes]] = {}
    for name, blob in files.items():
        target = folder / name
        batches.setdefault(target.parent, {})[target.name] = blob
    created = [d for d in sorted(batches, key=lambda d: len(d.parts), reverse=True) if not d.exists()]
    written = []
    try:
        for sub in sorted(batches, key=lambda d: d == folder):  # the report folder itself last
            written += write_all(sub, batches[sub])
    except BaseException:
        for d in created:  # a failed report leaves no empty folders behind
            try:
                d.rmdir()
            except OSError:
                pass
        raise
    return written


def write_report(source: str | os.PathLike, out_dir: str | os.PathLike | None = None, units="us", reduction=None,
                 *, record=None, config=None, memo=None) -> Report:
    """Write the report of a run file or record into ``out_dir`` (default: ``<stem>-report`` next
    to it); returns the :class:`Report` (``.index`` is the page).

    source    : a run file (``.h5``) or a digitised calibration sheet (``.toml``)
    units     : ``"us"`` (psi, ksi, in) or ``"si"`` (kPa, MPa, mm): the page, figures, human CSVs
    reduction : a :class:`~virtual_lab.reduction.Reduction` of the record, made with the caller's
                config (``reduce --out``); None reduces it with ``config`` (default options)
    record    : the record already read (saves reading ``source`` again)
    memo      : a :class:`~virtual_lab.reduction.pipeline.ReductionMemo` filled while the record
                grew (the run command's report worker): the same report, fewer cycles reduced
    """
    built = build_report(source, out_dir, units, reduction, record=record, config=config, memo=memo)
    return built.write()


@dataclass
class BuiltReport:
    """A report made but not yet written (:func:`build_report`): its folder, every file's bytes
    (the page included) and what they were made from."""

    folder: Path
    files: dict[str, bytes]
    data: ReportData

    def write(self) -> Report:
        written = write_files(self.folder, self.files)
        return Report(self.folder / INDEX, written, self.data)


def build_report(source: str | os.PathLike, out_dir: str | os.PathLike | None = None, units="us", reduction=None,
                 *, record=None, config=None, memo=None) -> BuiltReport:
    """What :func:`write_report` writes, made in memory (the same arguments); ``.write()``
    writes it.  The run command's report worker makes it as soon as the run's close is
    published, and writes it once the run file is closed and holds the record it was made from."""
    folder = Path(out_dir) if out_dir is not None else default_folder(source)
    if folder.exists() and not folder.is_dir():
        raise InputError("--out", str(folder), "a directory (this is a file)")
    data = gather(source, units, reduction, record=record, config=config, memo=memo)
    files, about = report_files(data)
    html = page(data, str(source), about)
    files[INDEX] = html.encode()
    return BuiltReport(folder, files, data)
