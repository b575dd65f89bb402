"""``virtual-lab study reduction-validation``: truth against reduced, whole protocols, one
instrument at a time.

For each protocol (``protocols/tti_1966_repetitive.protocol``, ``tti_1966_stepdown``,
``aashto_t307_base``) and each rig variant — the ideal rig (``rigs/tti-1966.toml`` with every
component at fidelity ``"ideal"``, the null versions: what ``rigs/ideal.toml`` describes), then
that rig with **one** component switched to each of its other fidelity levels (the component's
parameters are those of ``tti-1966.toml``), and last the realistic rig (``tti-1966.toml`` as it
is, every component full) — the protocol is run by the engine (``protocols.engine.run_protocol``,
scene-aware fidelity ``"auto"``), the run file is reduced (``reduction.reduce_record``, with the
operator's data sheet the engine writes) and compared with the truth the run file carries
(``reduction.compare_with_truth``).  A component's ``"ideal"`` level is the first row (the ideal
rig) and is not repeated.

Table per protocol (``validation_<protocol>.csv/.md``), one row per component/level:
the largest |relative error| over the reduced cycles of the resilient modulus, the peak and the
cyclic deviator, the resilient strain and the (accumulated, dial) permanent strain; the largest
absolute error of the permanent strain increment of a cycle (its truth is ~0 for shaken-down
specimens, so it has no relative error); the curve error (largest |ε_reduced − ε_true| at the
same sample time along the loading branch, relative to the cycle's true peak strain); the cycles
recorded, reduced, and flagged (any reduction flag, warnings included).

Long protocols are shortened: every ``cycles=N`` of a load, stepdown or sequence line above
``max_cycles`` is capped (the repetitive test's 1,000,000 cycles to 2,500 by default: records
at 325, 650, 1300 and 2500); the summary says which lines were capped.

Tasks are the (protocol, rig variant) pairs, run by ``executors.run_tasks``; each writes its run
file into a temporary folder of its own, removed afterwards.  docs/studies.md gives the measured
figures.

References
----------
Report 99-1, Ch. IV "Repetitive Testing Procedures" (the 1966 test and its step-down); AASHTO T
307-99, Table 1 (base and subbase sequences); DESIGN.md "Records" (synthetic records carry the
truth; the reduction never reads it) and "Scenes and fidelity" (every component has a null
version, so one error source can be switched on at a time).
"""

from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from .executors import run_tasks
from .output import TIMINGS, StudyOutput

ROOT = Path(__file__).resolve().parents[2]
RIG_FILE = ROOT / "rigs" / "tti-1966.toml"
PROTOCOLS = {
    "tti_1966_repetitive": ROOT / "protocols" / "tti_1966_repetitive.protocol",
    "tti_1966_stepdown": ROOT / "protocols" / "tti_1966_stepdown.protocol",
    "aashto_t307_base": ROOT / "protocols" / "aashto_t307_base.protocol",
}
MAX_CYCLES = 2500
COLUMNS = ["component", "level", "resilient modulus", "deviator peak", "deviator cyclic", "resilient strain",
           "permanent strain", "permanent strain increment abs [-]", "curve error", "cycles", "reduced", "flagged",
           "exit", "note"]  # each run's time: timings.md (not determined by the inputs)
#: relative errors taken from compare_with_truth's summary (json keys)
SUMMARY_KEYS = {"resilient modulus": "resilient_modulus", "deviator peak": "deviator_peak",
                "deviator cyclic": "deviator_cyclic", "resilient strain": "resilient_strain",
                "permanent strain": "permanent_strain"}


def cap_cycles(text: str, max_cycles: int) -> tuple[str, list[str]]:
    """The protocol text with every ``cycles=N`` (N > max_cycles) of a load, stepdown or sequence
    line set to max_cycles; and the list of what was capped."""
    out, notes = [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        body = line.strip()
        step = body.split(None, 1)[0] if body and not body.startswith("#") else ""
        if step in ("load", "stepdown", "sequence"):
            def sub(m, lineno=lineno, step=step):
                n = int(m.group(2))
                if n > max_cycles:
                    notes.append(f"line {lineno} ({step}): cycles {n} -> {max_cycles}")
                    return f"{m.group(1)}{max_cycles}"
                return m.group(0)

            line = re.sub(r"(\bcycles=)(\d+)", sub, line)
        out.append(line)
    return "\n".join(out) + ("\n" if text.endswith("\n") else ""), notes


def rig_variants(components=None) -> list[tuple[str, str, dict]]:
    """(component, level, fidelity table) of every row: the ideal rig, one component at each of its
    non-ideal levels, and the realistic rig (``None`` fidelity: the file's own)."""
    from ..hardware.registry import COMPONENTS as FIDELITY_CHOICES  # component -> its versions

    if components is None:
        comps = list(FIDELITY_CHOICES)
    else:
        comps = list(components)
        if not comps:
            raise InputError("components", "[]", "at least one component (an empty sweep has no result)")
        for c in comps:
            if c not in FIDELITY_CHOICES:
                raise InputError("components", c, "one of " + ", ".join(FIDELITY_CHOICES))
    ideal = {k: "ideal" for k in FIDELITY_CHOICES}
    rows = [("every component", "ideal", ideal)]
    for c in comps:
        for lev in FIDELITY_CHOICES[c]:
            if lev != "ideal":
                rows.append((c, lev, {**ideal, c: lev}))
    rows.append(("every component (tti-1966)", "full", None))
    return rows


def validation_task(protocol_name: str, protocol_text: str, rig_text: str, fidelity: dict | None, seed: int) -> dict:
    """Run one protocol on one rig variant, reduce it, compare with the truth; a row of the table."""
    from ..protocols.engine import run_protocol
    from ..protocols.parser import parse_protocol
    from ..records import RecordError, read_record
    from ..reduction import compare_with_truth, reduce_record
    from ..rig.rigfile import parse_rig_text

    spec = parse_rig_text(rig_text, str(RIG_FILE))
    if fidelity is not None:
        spec = spec.with_fidelity(**fidelity)
    proto = parse_protocol(protocol_text, f"{protocol_name}.protocol")
    folder = Path(tempfile.mkdtemp(prefix="vl-validation-"))
    row = {k: math.nan for k in COLUMNS}
    row.update({"cycles": 0, "reduced": 0, "flagged": 0, "note": ""})
    try:
        t0 = time.perf_counter()
        summ = run_protocol(proto, spec, folder / "run.h5", seed=seed)
        row["run time [s]"] = time.perf_counter() - t0
        row["exit"] = summ.exit_status + (f" ({summ.reason})" if summ.reason else "")
        try:
            rec = read_record(folder / "run.h5")
            red = reduce_record(rec)
            cmp = compare_with_truth(rec, red)
        except (InputError, RecordError) as exc:
            row["note"] = f"not reduced: {exc}"
            return row
        row["cycles"] = len(rec.cycles)
        row["reduced"] = int(red.cycles["reduced"].sum()) if len(red.cycles) else 0
        row["flagged"] = int(red.cycles["flags"].map(len).gt(0).sum()) if len(red.cycles) else 0
        for col, key in SUMMARY_KEYS.items():
            v = cmp.summary.get(key)
            row[col] = math.nan if v is None else float(v)
        c = cmp.cycles[cmp.cycles["reduced"]] if len(cmp.cycles) else cmp.cycles
        if len(c):
            inc = np.abs(c["absolute error permanent strain increment [-]"].to_numpy(float))
            inc = inc[np.isfinite(inc)]
            row["permanent strain increment abs [-]"] = float(inc.max()) if inc.size else math.nan
            curve = c["curve max abs strain error [-]"].to_numpy(float) / np.abs(c["truth strain peak [-]"].to_numpy(float))
            curve = curve[np.isfinite(curve)]
            row["curve error"] = float(curve.max()) if curve.size else math.nan
        if not row["cycles"]:
            row["note"] = "no cycle recorded"
        return row
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _fmt(v):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{v:.3g}"


def _md(df) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.itertuples(index=False, name=None):
        lines.append("| " + " | ".join(_fmt(v) for v in row) + " |")
    return "\n".join(lines)


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True, protocols=None, components=None,
        max_cycles=MAX_CYCLES, seed=1):
    """Run the study; returns the file names written (see the module docstring).

    protocols  : names among :data:`PROTOCOLS` (None: all three)
    components : rig components to switch one at a time (None: every component of the rig file)
    max_cycles : cap on the cycles of a load/stepdown/sequence line (>= 1)
    seed       : seed of every run (>= 0)
    """
    import pandas as pd

    names = list(PROTOCOLS) if protocols is None else list(protocols)
    if not names:
        raise InputError("protocols", "[]", "at least one protocol (an empty sweep has no result)")
    for n in names:
        if n not in PROTOCOLS:
            raise InputError("protocols", n, "one of " + ", ".join(PROTOCOLS))
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1:
        raise InputError("max_cycles", max_cycles, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("--seed", seed, "an integer >= 0")
    variants = rig_variants(components)
    rig_text = RIG_FILE.read_text(encoding="utf-8")
    texts, capped = {}, {}
    for n in names:
        texts[n], capped[n] = cap_cycles(PROTOCOLS[n].read_text(encoding="utf-8"), int(max_cycles))
    tasks, keys = [], []
    for n in names:
        for comp, lev, fid in variants:
            tasks.append((n, texts[n], rig_text, fid, int(seed)))
            keys.append((n, comp, lev))
    t0 = time.perf_counter()
    results = run_tasks(validation_task, tasks, executor=executor, scheduler=scheduler, workers=workers,
                        desc="reduction-validation", quiet=quiet)
    elapsed = time.perf_counter() - t0
    tables = {}
    for (n, comp, lev), row in zip(keys, results):
        row = dict(row)
        row["component"], row["level"] = comp, lev
        tables.setdefault(n, []).append(row)
    with StudyOutput(out_dir) as out:
        summary = ["# Reduction validation: truth against reduced, one instrument at a time", "",
                   "Rows: the ideal rig (every component at its null version), then that rig with one component at "
                   "the fidelity level shown (its parameters from rigs/tti-1966.toml), and the realistic rig "
                   "(tti-1966.toml as it is). Columns: the largest |relative error| over the reduced cycles "
                   "(compare_with_truth); the permanent strain increment as the largest absolute error (its truth is "
                   "~0); curve error = largest |ε_red − ε_true| at the same time along the loading branch over the "
                   "true peak strain; flagged = cycles with any reduction flag. '–': no meaningful value "
                   "(a truth of ~0, or no reduced cycle).", "",
                   f"Seed {seed}; engine fidelity 'auto'; {len(tasks)} runs (timings, date, host and executor: "
                   f"{TIMINGS}).", ""]
        for n in names:
            df = pd.DataFrame(tables[n], columns=COLUMNS)
            out.write_csv(f"validation_{n}.csv", df)
            head = [f"# {n}: truth against reduced", ""]
            if capped[n]:
                head += [f"Shortened to at most {max_cycles} cycles per step: " + "; ".join(capped[n]) + ".", ""]
            out.write_text(f"validation_{n}.md", "\n".join(head) + "\n" + _md(df) + "\n")
            summary += [f"## {n}", ""]
            if capped[n]:
                summary += [f"Shortened to at most {max_cycles} cycles per step: " + "; ".join(capped[n]) + ".", ""]
            summary += [_md(df.drop(columns=["exit", "note"])), ""]
            notes = [f"{r['component']}/{r['level']}: {r['note']}" for r in tables[n] if r.get("note")]
            notes += [f"{r['component']}/{r['level']}: exit {r['exit']}" for r in tables[n]
                      if isinstance(r.get("exit"), str) and not r["exit"].startswith("success")]
            if notes:
                summary += ["Notes: " + "; ".join(notes), ""]
        out.write_text("summary.md", "\n".join(summary) + "\n")
        out.write_timings(executor, [f"* {len(tasks)} runs: {elapsed:.1f} s", ""] + [
            f"* {n}, {row['component']}/{row['level']}: run {row.get('run time [s]', math.nan):.2f} s"
            for n in names for row in tables[n]])
    return out.files
