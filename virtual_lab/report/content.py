"""What a report holds: the record, its reduction and truth comparison, the kind of test (from
the protocol's steps, else from the record's labels), the factorial curves, and what was run
(protocol, rig and its changes against the shipped rig file, seed, fidelity, versions, date).

The test decides the plots (issue 12; docs/report.md has the table):

- repetitive loading (a ``load`` step not labelled ``sequence N``; without a protocol, readings at
  two or more repetitions under one label): M_r and permanent strain against repetitions (log),
  volume and saturation;
- step-down (a ``stepdown`` step; without a protocol, reduced cycles at two or more σ3 levels):
  moduli against σ3 with Eq 1.1;
- AASHTO T 307 (a ``sequence`` step or load steps labelled ``sequence N``; without a protocol,
  the reduction's sequences): M_r against bulk stress with the universal model, the T 307 table;
- factorial (a ``factorial`` step): the curve fans;
- every record with recorded cycles: the stress-strain loops (with the truth and the resolution
  band of the reading for a synthetic record) and the strips of the first and last cycles.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import VirtualLabError
from .units import DisplayUnits

#: where the shipped rig files are (a source checkout; an installed package may have none)
SHIPPED_RIGS = Path(__file__).resolve().parents[2] / "rigs"
#: the cycle label of an AASHTO T 307 loading sequence (as the reduction groups them)
SEQUENCE_LABEL = re.compile(r"^\s*sequence\s+\d+\b", re.I)


@dataclass(frozen=True)
class RunKinds:
    """Which kinds of test the run holds, and where that was read from."""

    repetitive: bool = False
    stepdown: bool = False
    t307: bool = False
    factorial: bool = False
    source: str = "protocol steps"

    def names(self) -> list[str]:
        out = [n for n, on in (("repetitive loading", self.repetitive), ("confining-pressure step-down", self.stepdown),
                               ("AASHTO T 307 resilient modulus", self.t307), ("parametric factorial", self.factorial))
               if on]
        return out or ["recorded cycles"]


@dataclass
class ReportData:
    """Everything the page, the figures and the tables are made from."""

    source: str
    record: object  # virtual_lab.records.Record
    units: DisplayUnits
    reduction: object | None = None  # virtual_lab.reduction.Reduction
    comparison: object | None = None  # virtual_lab.reduction.TruthComparison
    reduction_error: str = ""
    protocol: object | None = None  # virtual_lab.protocols.parser.Protocol
    protocol_error: str = ""
    kinds: RunKinds = field(default_factory=RunKinds)
    factorial: pd.DataFrame | None = None

    @property
    def reduced_cycles(self) -> pd.DataFrame:
        red = self.reduction
        if red is None or red.cycles.empty:
            return pd.DataFrame()
        return red.cycles[red.cycles["reduced"]]


# --------------------------------------------------------------------------- the test
def parse_protocol_text(text: str, name: str):
    """The protocol of a run file's start block, parsed by the protocol parser (read only);
    (None, reason) when there is none or it no longer parses."""
    if not text.strip():
        return None, "the record carries no protocol text (a digitised or hand-made record)"
    from ..protocols.parser import parse_protocol

    try:
        return parse_protocol(text, f"{name or 'protocol'}.protocol"), ""
    except VirtualLabError as exc:
        return None, f"the protocol text does not parse with this version ({exc})"


def run_kinds(protocol, reduction, record) -> RunKinds:
    """The kinds of test, from the protocol's steps; without a protocol, from the record."""
    if protocol is not None:
        kinds = {s.kind for s in protocol.steps}
        # a ``sequence`` line is parsed into confine + load steps labelled "sequence N"
        loads = [str(getattr(s, "label", "") or "") for s in protocol.steps if s.kind in ("load", "sequence")]
        sequences = [bool(SEQUENCE_LABEL.match(label)) for label in loads]
        return RunKinds(repetitive=bool(loads) and not all(sequences), stepdown="stepdown" in kinds,
                        t307="sequence" in kinds or any(sequences), factorial="factorial" in kinds)
    levels = 0 if reduction is None else len(reduction.levels)
    sequences = reduction is not None and not reduction.sequences.empty
    reps: dict[str, set] = {}  # readings at two or more repetitions under one label: a repetitive test
    for r in record.readings:
        reps.setdefault(r.label, set()).add(r.repetition)
    repetitive = any(len(v) >= 2 for v in reps.values())
    return RunKinds(repetitive=repetitive and not sequences, stepdown=levels >= 2 and not sequences,
                    t307=sequences, factorial=False, source="the record (no protocol)")


def factorial_curves(protocol) -> pd.DataFrame:
    """The curves of every ``factorial`` step of a protocol, recomputed (the run file does not hold
    them; the drivers are deterministic): one row per curve point, SI units.

    The curves are the run's own (``FactorialSweep.run``, the computation the dispatcher runs)."""
    frames = []
    for step in protocol.steps:
        if step.kind != "factorial":
            continue
        sweep = step.sweep
        (f, nu, E, s3), curve = sweep.run()
        P, S = curve.sigma1.shape
        eps1 = np.ma.filled(np.ma.asarray(curve.eps1, dtype=float), np.nan)
        frames.append(pd.DataFrame({
            "factorial": sweep.name,
            "array": sweep.array, "formulation": sweep.formulation, "test": sweep.test,
            "set": np.repeat(np.arange(P), S), "friction [-]": np.repeat(f, S), "poisson [-]": np.repeat(nu, S),
            "modulus [Pa]": np.repeat(E, S), "sigma3 start [Pa]": np.repeat(s3, S),
            "dsigma1 [Pa]": np.tile(curve.dsigma1, P), "sigma1 [Pa]": curve.sigma1.ravel(),
            "sigma3 [Pa]": curve.sigma3.ravel(), "eps1 [-]": eps1.ravel(),
        }))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


# --------------------------------------------------------------------------- what was run
def _flatten(table: dict, prefix: str = "") -> dict:
    """Rig-file entries by dotted name: a ``{value, unit, source}`` entry or a plain value."""
    out = {}
    for key, val in table.items():
        name = f"{prefix}{key}"
        if isinstance(val, dict) and "value" not in val:
            out.update(_flatten(val, name + "."))
        else:
            out[name] = val
    return out


def _entry_text(entry) -> str:
    if isinstance(entry, dict):
        unit = entry.get("unit", "")
        return f"{entry.get('value')!r}" + (f" {unit}" if unit else "")
    return repr(entry)


@dataclass(frozen=True)
class RigComparison:
    """The run's rig text against the shipped rig file of the same name."""

    name: str
    shipped: str | None  # the shipped file compared with (None: none found)
    changes: list[tuple[str, str, str]]  # (entry, shipped value, run value)
    note: str = ""


def compare_rig(rig_text: str, name: str, shipped_dir: Path = SHIPPED_RIGS) -> RigComparison:
    """Changed values of the run's rig against the shipped rig file with the same ``name``
    (sources of values are not compared: a changed source is no changed value)."""
    if not rig_text.strip():
        return RigComparison(name, None, [], "the record carries no rig text")
    try:
        run = _flatten(tomllib.loads(rig_text))
    except tomllib.TOMLDecodeError as exc:
        return RigComparison(name, None, [], f"the rig text is not TOML ({exc})")
    name = str(run.get("name", name) or name)
    candidates = sorted(shipped_dir.glob("*.toml")) if shipped_dir.is_dir() else []
    for path in candidates:
        try:
            text = path.read_text(encoding="utf-8")
            shipped = _flatten(tomllib.loads(text))
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if str(shipped.get("name", path.stem)) != name and path.stem != name:
            continue
        if text == rig_text:
            return RigComparison(name, path.name, [], "identical to the shipped file")
        changes = []
        for key in sorted(set(run) | set(shipped)):
            a, b = shipped.get(key), run.get(key)
            strip = (lambda e: {k: v for k, v in e.items() if k != "source"} if isinstance(e, dict) else e)
            if key in ("description",) or strip(a) == strip(b):
                continue
            changes.append((key, "(absent)" if a is None else _entry_text(a), "(absent)" if b is None else _entry_text(b)))
        note = f"{len(changes)} value(s) differ" if changes else "same values (comments or sources differ)"
        return RigComparison(name, path.name, changes, note)
    return RigComparison(name, None, [], f"no shipped rig file named {name!r} to compare with: changes not determinable")


def run_date(path: str) -> str:
    """When the run file was last written (UTC; the start block carries no date)."""
    try:
        t = os.stat(path).st_mtime
    except OSError:
        return "unknown"
    return _dt.datetime.fromtimestamp(t, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def report_versions() -> dict[str, str]:
    """Versions of the software that made the report (the run's are in its start block)."""
    import platform

    import numpy

    from ..version import __version__

    return {"virtual_lab": __version__, "numpy": numpy.__version__, "pandas": pd.__version__,
            "python": platform.python_version()}


def finite(v) -> bool:
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False
