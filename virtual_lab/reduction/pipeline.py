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

from virtual_lab.errors import InputError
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


def reduce_record(record: Record, config: ReductionConfig | None = None, *, source: str = "",
                  **options) -> Reduction:
    """Reduce a record (see the module docstring and docs/reduction.md).

    record  : a ``virtual_lab.records.Record`` (synthetic or digitised; a file: :func:`reduce_file`)
    config  : a ``ReductionConfig`` (None: the defaults)
    source  : where the record came from (kept in the result)
    options : ``ReductionConfig`` fields that replace the config's, e.g. ``shunt="rescale"``,
              ``cell=CellCalibration.none()``; an unknown name is an ``InputError``
    """
    if not isinstance(record, Record):
        raise InputError("record", type(record).__name__, "a virtual_lab.records.Record")
    cfg = _config(config, options)
    notes: list[str] = []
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
    load, deflection = pool_grids(record, cfg, (load, deflection), _healthy_cycles(record, setup))
    setup = CycleSetup(load, deflection, cell, compliance, cfg)
    rows, curves = [], []
    no_dial = table.reps_h.size == 1
    for i, c in enumerate(record.cycles):
        row = _empty_cycle_row(i, c)
        H, dV, how = table.at(c.repetition, c.label)
        A = (basis.volume - dV) / H
        row.update({"height [m]": H, "area [m^2]": A, "state from": how,
                    "permanent strain [-]": math.nan if no_dial else (basis.height - H) / basis.height})
        cycle = CycleState(c.time, c.traces.get(load.name), c.traces.get(deflection.name),
                           float(sig3[i]) if math.isfinite(sig3[i]) else None, A,
                           basis.height if cfg.strain_reference == "initial" else H,
                           f"cycle {i} (repetition {c.repetition})", tuple(c.flags))
        out = run_stages(cycle, setup)
        row["flags"] = list(c.flags) + out.flags
        row["sigma3 [Pa]"] = float(sig3[i])
        if out.reduced:
            row.update(out.values)
            row["reduced"] = True
            curves.append(_curve_block(i, c, float(sig3[i]), out.curve))
        rows.append(row)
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
