"""The one reduction pipeline for real (digitised) and synthetic records.

``reduce_record(record, config)`` resolves the inputs once (:mod:`.inputs`: channels, the
operator's data sheet, the specimen, σ3), runs the stages of :mod:`.stages` on every recorded
cycle (:func:`.cycle.run_stages`: pulse, shunt check, calibration, piston corrections,
compliance, stresses on the section V/H of the readings, strains, moduli, resolution bound,
loading branch), then the histories of :mod:`.state` (height, volume, unit weight, saturation,
permanent strain, failure at 5 %) and the fits of :mod:`.fits` (moduli against σ3, Eq 1.1,
universal model, AASHTO T 307).  It reads the record only (never ``record.truth``: see
:mod:`.truth` for the comparison), and a cycle that cannot be reduced is flagged, never fatal to
the others.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd

from virtual_lab.errors import InputError, VirtualLabError
from virtual_lab.records import Record, operator_sheet, read_record

from . import fits, state
from .compliance import fit_compliance
from .config import ReductionConfig
from .cycle import run_stages
from .cycle_state import CycleNotReduced, CycleSetup, CycleState
from .inputs import pool_grids, record_channels, resolve_basis, resolve_cell, resolve_compliance, resolve_sigma3
from .result import CURVE_COLUMNS, CYCLE_COLUMNS, Reduction
from .stages import check_record_flags, check_traces

_CONFIG_FIELDS = frozenset(f.name for f in dataclasses.fields(ReductionConfig))


def _config(config: ReductionConfig | None, options: dict) -> ReductionConfig:
    """``config`` (default: the defaults) with ``options`` (ReductionConfig fields) replaced."""
    if config is not None and not isinstance(config, ReductionConfig):
        raise InputError("config", type(config).__name__, "a ReductionConfig or None")
    cfg = config or ReductionConfig()
    unknown = sorted(set(options) - _CONFIG_FIELDS)
    if unknown:
        raise InputError(unknown[0], options[unknown[0]], "a ReductionConfig field: " + ", ".join(sorted(_CONFIG_FIELDS)))
    return cfg.replace(**options) if options else cfg


def _empty_cycle_row(i, cycle) -> dict:
    row = {c: math.nan for c in CYCLE_COLUMNS}
    row.update({"cycle": i, "repetition": cycle.repetition, "label": cycle.label, "reduced": False,
                "state from": "", "samples": int(cycle.time.size)})
    return row


def _healthy_cycles(record: Record, setup: CycleSetup) -> list[int]:
    """The cycles whose traces pass the checks of step 1 (record flags, sample count, units, the
    paper): the ones the channels' reading grids are pooled over."""
    out = []
    for i, c in enumerate(record.cycles):
        probe = CycleState(c.time, c.traces.get(setup.load.name), c.traces.get(setup.deflection.name), 0.0, 1.0, 1.0,
                           record_flags=tuple(c.flags))
        try:
            check_record_flags(probe, setup)
            check_traces(probe, setup)
        except CycleNotReduced:
            continue
        out.append(i)
    return out


def _curve_block(i, cycle, sigma3: float, curve: dict) -> dict:
    """The loading branch of cycle ``i`` as columns of ``CURVE_COLUMNS``."""
    m = curve["time [s]"].size
    return {"cycle": np.full(m, i, dtype=np.int64), "repetition": np.full(m, cycle.repetition, dtype=np.int64),
            "label": [cycle.label] * m, "sigma3 [Pa]": np.full(m, sigma3), "point": np.arange(m, dtype=np.int64),
            **{k: curve[k] for k in CURVE_COLUMNS[5:]}}


def _frames(rows: list[dict], curves: list[dict]) -> tuple[pd.DataFrame, pd.DataFrame]:
    cycles = pd.DataFrame(rows, columns=CYCLE_COLUMNS)
    if not rows:
        cycles = cycles.astype({"cycle": np.int64, "repetition": np.int64, "reduced": bool})
    cycles["reduced"] = cycles["reduced"].astype(bool)
    if curves:
        curve_df = pd.DataFrame({k: (np.concatenate([cv[k] for cv in curves]) if k != "label"
                                     else sum((cv[k] for cv in curves), [])) for k in CURVE_COLUMNS})
    else:
        curve_df = pd.DataFrame({k: pd.Series(dtype=object if k == "label" else float) for k in CURVE_COLUMNS})
    return cycles, curve_df


class ReductionMemo:
    """The per-cycle results of earlier reductions of a growing record, each kept with
    everything it was computed from, so that reducing the record again recomputes only the
    cycles whose inputs changed — the same numbers as without it, bit for bit.

    A cycle's stages (:func:`.cycle.run_stages`) depend only on its own traces and flags, its
    section and strain height (from the readings around it), its σ3 and the record's
    :class:`CycleSetup` (the channels with the reading grid pooled over the healthy cycles, the
    cell, the compliance, the options); the comparison with the truth
    (:func:`.truth.true_quantities`) only on the cycle's time base, its truth and the settle
    time.  A result is reused only when the cycle is the same object (a record read again with a
    :class:`~virtual_lab.records.hdf5.RecordCache` hands back the cycles it read before) and
    every other input is equal; anything else is computed again.  The run command's report
    worker fills one (:func:`prime`) while the run goes on, so that the report after the run
    reduces only the last cycles (docs/performance.md, "Eighth pass").
    """

    def __init__(self) -> None:
        self._setup: CycleSetup | None = None
        self._grids: tuple | None = None
        self._stages: dict[int, tuple] = {}
        self.truth: dict[int, tuple] = {}  # for .truth.compare_with_truth
        self.hits = self.misses = 0

    def _use_setup(self, setup: CycleSetup) -> None:
        try:
            same = self._setup is not None and bool(self._setup == setup)
        except Exception:  # noqa: BLE001 -- an uncomparable setup is another setup
            same = False
        if not same:
            self._stages = {}
            self._setup = setup

    def grids(self, record: Record, cfg: ReductionConfig, channels: tuple, healthy: list[int]) -> tuple:
        """:func:`.inputs.pool_grids`, reused when the healthy cycles are the same objects and the
        channels and options equal (the pooled grid depends on nothing else)."""
        key = (channels, cfg, tuple(healthy))
        kept = self._grids
        try:
            same = (kept is not None and kept[0] == key and len(kept[1]) == len(healthy)
                    and all(a is record.cycles[i] for a, i in zip(kept[1], healthy)))
        except Exception:  # noqa: BLE001 -- uncomparable inputs are other inputs
            same = False
        if same:
            return kept[2]
        out = pool_grids(record, cfg, channels, healthy)
        self._grids = (key, [record.cycles[i] for i in healthy], out)
        return out

    def stages(self, i: int, c, key: tuple, cycle: CycleState, setup: CycleSetup):
        kept = self._stages.get(i)
        if kept is not None and kept[0] is c and kept[1] == key:
            self.hits += 1
            return kept[2]
        self.misses += 1
        out = run_stages(cycle, setup)
        self._stages[i] = (c, key, out)
        return out


class _Interrupted(Exception):
    """:func:`prime` was told to stop."""


def _cycle_outputs(record: Record, cfg: ReductionConfig, notes: list[str], memo: ReductionMemo | None,
                   interrupt=None):
    """Steps 1-12 of every cycle: the inputs resolved once, then each cycle's stages (from
    ``memo`` where its inputs are unchanged); returns what :func:`reduce_record` assembles.
    ``interrupt``: None, or a callable asked before each cycle (True: raise _Interrupted)."""
    load, deflection = record_channels(record, cfg)
    sheet = operator_sheet(record, fit=fit_compliance)
    cell = resolve_cell(sheet, cfg)
    compliance = resolve_compliance(sheet, cfg, notes)
    basis = resolve_basis(record, sheet, cfg, notes)
    hist, table = state.history(record.readings, basis)
    if table.reps_h.size == 1:
        notes.append("no dial readings: the initial height is used, permanent strain not known")
    if table.reps_v.size == 1:
        notes.append("no burette readings: the initial volume is used for the section")
    sig3 = resolve_sigma3(record, sheet, cfg, notes)
    if cfg.galvanometer_delay == "correct":
        notes.append(f"galvanometer delays corrected: load {load.delay * 1e3:.3f} ms, "
                     f"deflection {deflection.delay * 1e3:.3f} ms")
    if record.stop is None:
        notes.append("the record has no stop block: the run did not finish (or is still running)")
    setup = CycleSetup(load, deflection, cell, compliance, cfg)
    healthy = _healthy_cycles(record, setup)
    if memo is not None:
        load, deflection = memo.grids(record, cfg, (load, deflection), healthy)
    else:
        load, deflection = pool_grids(record, cfg, (load, deflection), healthy)
    setup = CycleSetup(load, deflection, cell, compliance, cfg)
    if memo is not None:
        memo._use_setup(setup)
    rows, curves = [], []
    no_dial = table.reps_h.size == 1
    for i, c in enumerate(record.cycles):
        if interrupt is not None and interrupt():
            raise _Interrupted
        row = _empty_cycle_row(i, c)
        H, dV, how = table.at(c.repetition, c.label)
        A = (basis.volume - dV) / H
        row.update({"height [m]": H, "area [m^2]": A, "state from": how,
                    "permanent strain [-]": math.nan if no_dial else (basis.height - H) / basis.height})
        s3 = float(sig3[i]) if math.isfinite(sig3[i]) else None
        H_strain = basis.height if cfg.strain_reference == "initial" else H
        where = f"cycle {i} (repetition {c.repetition})"
        cycle = CycleState(c.time, c.traces.get(load.name), c.traces.get(deflection.name), s3, A, H_strain,
                           where, tuple(c.flags))
        if memo is not None:
            out = memo.stages(i, c, (s3, A, H_strain, where, tuple(c.flags)), cycle, setup)
        else:
            out = run_stages(cycle, setup)
        row["flags"] = list(c.flags) + out.flags
        row["sigma3 [Pa]"] = float(sig3[i])
        if out.reduced:
            row.update(out.values)
            row["reduced"] = True
            curves.append(_curve_block(i, c, float(sig3[i]), out.curve))
        rows.append(row)
    return rows, curves, hist, cell, compliance


def prime(record: Record, memo: ReductionMemo, config: ReductionConfig | None = None, *, interrupt=None) -> bool:
    """Fill ``memo`` with the stages (and true quantities) of every cycle of ``record`` not
    already in it (a record still growing: the report worker's work while the run goes on).  A
    record that cannot be reduced yet leaves the memo as it was.  ``interrupt``: None, or a
    callable asked before each cycle; when it returns True the priming stops there (what is
    done is kept).  Returns False if it was interrupted."""
    if not isinstance(memo, ReductionMemo):
        raise InputError("memo", type(memo).__name__, "a ReductionMemo")
    if not record.cycles:
        return True
    cfg = _config(config, {})
    try:
        _cycle_outputs(record, cfg, [], memo, interrupt)
    except _Interrupted:
        return False
    except VirtualLabError:
        pass
    if record.truth is not None and record.is_synthetic:
        from .truth import true_quantities

        for i, c in enumerate(record.cycles):
            if interrupt is not None and interrupt():
                return False
            tc = record.truth.cycles.get(i)
            kept = memo.truth.get(i)
            if tc is None or (kept is not None and kept[0] is c and kept[1] is tc and kept[2] == cfg.settle):
                continue
            memo.truth[i] = (c, tc, cfg.settle, true_quantities(c.time, tc, cfg.settle))
    return True


def reduce_record(record: Record, config: ReductionConfig | None = None, *, source: str = "",
                  memo: ReductionMemo | None = None, **options) -> Reduction:
    """Reduce a record (see the module docstring and docs/reduction.md).

    record  : a ``virtual_lab.records.Record`` (synthetic or digitised; a file: :func:`reduce_file`)
    config  : a ``ReductionConfig`` (None: the defaults)
    source  : where the record came from (kept in the result)
    memo    : a :class:`ReductionMemo` of earlier reductions of the same growing record (the
              same result, fewer cycles computed); None: every cycle computed
    options : ``ReductionConfig`` fields that replace the config's, e.g. ``shunt="rescale"``,
              ``cell=CellCalibration.none()``; an unknown name is an ``InputError``
    """
    if not isinstance(record, Record):
        raise InputError("record", type(record).__name__, "a virtual_lab.records.Record")
    if memo is not None and not isinstance(memo, ReductionMemo):
        raise InputError("memo", type(memo).__name__, "None or a ReductionMemo")
    cfg = _config(config, options)
    notes: list[str] = []
    rows, curves, hist, cell, compliance = _cycle_outputs(record, cfg, notes, memo)
    cycles, curve_df = _frames(rows, curves)
    n_bad = int((~cycles["reduced"]).sum()) if rows else 0
    if n_bad:
        notes.append(f"{n_bad} of {len(rows)} cycles not reduced (see their flags)")
    levels = fits.modulus_levels(cycles, cfg.sigma3_tolerance)
    return Reduction(cycles, curve_df, hist, levels, fits.t307_summary(cycles, cfg.last_cycles),
                     fits.fit_hypothesis(levels, cfg.eq11_modulus), fits.fit_universal(cycles),
                     state.failure(hist, cfg.failure_strain), cell, compliance, cfg, source, notes)


def reduce_file(path: str | Path, config: ReductionConfig | None = None, **options) -> Reduction:
    """Read a record file (HDF5, ``virtual_lab.records.read_record``) and reduce it
    (``options`` as in :func:`reduce_record`)."""
    return reduce_record(read_record(path), config, source=str(path), **options)
