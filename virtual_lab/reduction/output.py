"""Loading records and writing the reduction's files (shared by the CLI and a run's report).

``load_record`` reads a ``.h5`` record or a digitised calibration sheet with its companion
files; ``output_files`` makes, in memory, everything ``--out`` writes (tables as CSV in SI,
``reduction.json``, the plots, the truth comparison); ``write_all`` writes a set of files
atomically (temporary files, fsync, then every rename; nothing replaced on error);
``reduce_record_file`` is the hook a run's report calls (``virtual_lab.protocols.report``).
"""

from __future__ import annotations

import io
import json
import os
import re
import tempfile
from pathlib import Path

from virtual_lab.errors import InputError, VirtualLabError
from virtual_lab.fileio import usual_mode
from virtual_lab.records import import_digitised, read_record

from .config import ReductionConfig
from .pipeline import reduce_record
from .result import Reduction


def _natural_key(path: Path) -> list:
    """Sort key of a file name with its runs of digits compared as numbers."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def load_record(path: str):
    """A record from a ``.h5`` file or a digitised calibration sheet (companion files by stem)."""
    p = Path(path)
    if not p.exists():
        raise InputError("FILE", str(p), "an existing record file (.h5) or calibration sheet (.toml)")
    if p.suffix.lower() == ".toml":
        stem = p.name[: -len("_calibration.toml")] if p.name.endswith("_calibration.toml") else p.stem
        folder = p.parent / f"{stem}_traces"
        long = p.parent / f"{stem}_traces.csv"
        if long.exists():
            traces = long
        elif folder.is_dir():
            # natural order (cycle_8.csv before cycle_10.csv); the import orders the cycles by
            # their ids anyway and flags a cycle whose file came out of order
            traces = sorted(folder.glob("*.csv"), key=_natural_key)
        else:
            raise InputError("FILE", str(p), f"a calibration sheet with {long.name} or {folder.name}/ next to it")
        timing = p.parent / f"{stem}_timing_lines.csv"
        readings = p.parent / f"{stem}_readings.csv"
        return import_digitised(traces, p, timing_lines=timing if timing.exists() else None,
                                readings=readings if readings.exists() else None)
    return read_record(p)


def json_document(red: Reduction, comparison=None) -> dict:
    doc = red.to_json()
    if comparison is not None:
        truths = comparison.json_cycles()
        for row, t in zip(doc["cycles"], truths):
            row["truth"] = t["truth"]
            row["relative_error"] = t["relative_error"]
            row["absolute_error"] = t["absolute_error"]
        doc["truth_summary"] = {"max_abs_relative_error": comparison.summary}
    return doc


def _frame_csv(df) -> bytes:
    df = df.copy()
    if "flags" in df.columns:
        df["flags"] = ["; ".join(f) for f in df["flags"]]
    return df.to_csv(index=False, lineterminator="\n").encode()


def output_files(red: Reduction, comparison=None) -> dict[str, bytes]:
    """Everything ``--out`` writes, made in memory first: name -> bytes."""
    from .plotting import figures

    files = {"cycles.csv": _frame_csv(red.cycles), "curves.csv": _frame_csv(red.curves),
             "history.csv": _frame_csv(red.history), "levels.csv": _frame_csv(red.levels),
             "sequences.csv": _frame_csv(red.sequences),
             "reduction.json": (json.dumps(json_document(red, comparison), indent=2, allow_nan=False) + "\n").encode()}
    if comparison is not None:
        files["truth.csv"] = _frame_csv(comparison.cycles)
        files["truth_curves.csv"] = _frame_csv(comparison.curves)
    for name, fig in figures(red).items():
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        files[name] = buf.getvalue()
    return files


def write_all(directory: str | os.PathLike, files: dict[str, bytes]) -> list[Path]:
    """Write every file through a temporary file in ``directory``; rename them all only when all
    are written and synced (on any error the temporaries are removed and nothing is replaced)."""
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", str(d), f"a directory that can be created ({exc.strerror})") from None
    temps: list[tuple[str, Path]] = []
    try:
        for name, data in files.items():
            fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{name}.", suffix=".tmp")
            temps.append((name, Path(tmp)))
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, usual_mode())  # mkstemp's 0600 would follow the file: the umask decides
        written = []
        for name, tmp in temps:
            os.replace(tmp, d / name)
            written.append(d / name)
        temps = []
        return written
    except OSError as exc:
        raise InputError("--out", str(d), f"a writable directory ({exc.strerror or exc})") from None
    finally:
        for _, tmp in temps:
            tmp.unlink(missing_ok=True)


def reduce_record_file(run_file: str | os.PathLike, folder: str | os.PathLike,
                       config: ReductionConfig | None = None) -> list[Path]:
    """Reduce a run file into ``folder/reduction/`` (the tables, ``reduction.json``, the plots and,
    for a synthetic record, the truth comparison); returns the files written.

    The hook of a run's report (``virtual_lab.protocols.report``): a record the reduction
    cannot reduce (no cell calibration, no σ3, ...) does not fail the run — the reason is
    written to ``folder/reduction/reduction_error.txt`` (the one file returned) instead.
    """
    target = Path(folder) / "reduction"
    try:
        record = load_record(str(run_file))
        red = reduce_record(record, config, source=str(run_file))
        comparison = None
        if record.truth is not None and record.is_synthetic:
            from .truth import compare_with_truth

            comparison = compare_with_truth(record, red)
        files = output_files(red, comparison)
    except VirtualLabError as exc:
        files = {"reduction_error.txt": f"the run file was not reduced: {exc}\n".encode()}
    return write_all(target, files)


