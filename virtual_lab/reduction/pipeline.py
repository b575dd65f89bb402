"""The one reduction pipeline for real (digitised) and synthetic records.

``reduce_record(record, config)`` runs, for every recorded cycle, the steps of
:mod:`.cycle` (pulse, shunt check, calibration, piston corrections, compliance, stresses on the
section V/H of the readings, strains, moduli, loading branch), then the histories of
:mod:`.state` (height, volume, unit weight, saturation, permanent strain, failure at 5 %) and
the fits of :mod:`.fits` (moduli against σ3, Eq 1.1, universal model, AASHTO T 307).  It reads
the record only (never ``record.truth``: see :mod:`.truth` for the comparison), and a cycle
that cannot be reduced is flagged, never fatal to the others.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from virtual_lab.errors import InputError
from virtual_lab.records import CellCalibration, CellCompliance, OperatorSheet, Record, operator_sheet, read_record
from virtual_lab.records.keyed import split_key

from . import calibration as K
from . import fits as FI
from . import signals as S
from . import state as SS
from .compliance import fit_compliance
from .config import GS_REPORT, ReductionConfig
from .cycle import FATAL_KINDS, ChannelCal, configured_resolution, reduce_cycle

CYCLE_COLUMNS = [
    "cycle", "repetition", "label", "reduced", "sigma3 [Pa]", "deviator peak [Pa]", "deviator rest [Pa]",
    "deviator cyclic [Pa]", "sigma1 peak [Pa]", "strain peak [-]", "resilient strain [-]",
    "permanent strain increment [-]", "permanent strain [-]", "resilient modulus [Pa]", "secant modulus [Pa]",
    "M_z [Pa]", "bulk stress [Pa]", "octahedral shear stress [Pa]", "height [m]", "area [m^2]", "state from",
    "deviator force peak [N]", "deviator force rest [N]", "ram force rest [N]", "head movement peak [m]",
    "load shunt ratio [-]", "deflection shunt ratio [-]", "pulse start [s]", "peak time [s]", "pulse end [s]",
    "samples", "load reading step [m]", "deflection reading step [m]", "load pulse steps [-]",
    "deflection pulse steps [-]", "deviator cyclic resolution [-]", "resilient strain resolution [-]",
    "resilient modulus resolution [-]", "flags",
]
CURVE_COLUMNS = ["cycle", "repetition", "label", "sigma3 [Pa]", "point", "time [s]", "deviator [Pa]", "sigma1 [Pa]",
                 "axial strain [-]", "deviator force [N]", "head movement [m]"]
#: cycle columns in the JSON output (key = name without units, spaces as "_")
JSON_CYCLE_COLUMNS = [c for c in CYCLE_COLUMNS if c not in ("flags",)]


def json_key(column: str) -> tuple[str, str]:
    """``"deviator peak [Pa]"`` -> ``("deviator_peak", "Pa")``; no unit -> ``""``."""
    name, unit = split_key(column)
    key = name.replace(" ", "_")
    if key == "m_z":
        key = "M_z"
    return key, ("" if unit is None else unit)


def _plain(v: Any) -> Any:
    """A JSON value: numpy scalars to Python, NaN/inf to None."""
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def frame_records(df: pd.DataFrame) -> tuple[list[dict], dict[str, str]]:
    """Rows of a DataFrame as JSON objects (keys without units) and the units of the keys."""
    keys = [json_key(c) for c in df.columns]
    units = {k: u for k, u in keys}
    rows = []
    for rec in df.itertuples(index=False, name=None):
        rows.append({k: _plain(v) for (k, _), v in zip(keys, rec)})
    return rows, units


@dataclass
class Reduction:
    """What the reduction gives (pandas DataFrames, units in the column names).

    cycles     : one row per recorded cycle (``CYCLE_COLUMNS``); not-reduced cycles have NaN
                 values and flags that say why
    curves     : loading-branch pairs (ε, q) of every reduced cycle (``CURVE_COLUMNS``)
    history    : one row per reading: height, volume, section, permanent and volumetric strain,
                 unit weights, void ratio, water content, degree of saturation
    levels     : moduli against σ3 (one row per confining-pressure level)
    sequences  : AASHTO T 307 summary (empty if the cycles carry no "sequence N" labels)
    hypothesis : Eq 1.1 fit (K1, K2, K3);  universal : k1, k2, k3
    failure    : arbitrary failure at ``config.failure_strain``
    cell, compliance : the calibrations used;  notes : what was assumed or missing
    """

    cycles: pd.DataFrame
    curves: pd.DataFrame
    history: pd.DataFrame
    levels: pd.DataFrame
    sequences: pd.DataFrame
    hypothesis: FI.HypothesisFit
    universal: FI.UniversalFit
    failure: dict
    cell: CellCalibration
    compliance: CellCompliance
    config: ReductionConfig
    source: str = ""
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        """A JSON-ready dict: ``units``, ``cycles`` (with ``flags``), ``sequences``, ``levels``,
        ``history``, ``fits``, ``failure``, ``cell``, ``compliance``, ``notes``. SI units."""
        cyc, units = frame_records(self.cycles[JSON_CYCLE_COLUMNS])
        for row, flags in zip(cyc, self.cycles["flags"]):
            row["flags"] = list(flags)
        seq, u2 = frame_records(self.sequences)
        lev, u3 = frame_records(self.levels)
        hist, u4 = frame_records(self.history)
        for u in (u2, u3, u4):
            units.update(u)
        units = {k: v for k, v in units.items() if v}
        return _plain({
            "format": "virtual_lab.reduction", "format_version": 1, "source": self.source,
            "units": units, "cycles": cyc, "sequences": seq, "levels": lev, "history": hist,
            "fits": {"eq_1_1": self.hypothesis.describe(), "universal": self.universal.describe()},
            "failure": self.failure, "cell": self.cell.describe(), "compliance": self.compliance.describe(),
            "options": self.config.describe(), "notes": list(self.notes),
        })


# --------------------------------------------------------------------------- resolving inputs

def _find_channel(record: Record, role: str, quantity: str, cfg: ReductionConfig):
    name = (cfg.channels or {}).get(role)
    if name is None:
        if role in record.channels:
            name = role
        else:
            cands = [c.name for c in record.channels.values() if c.quantity == quantity]
            if len(cands) != 1:
                raise InputError("channels", list(record.channels),
                                 f"a channel named {role!r} or exactly one of quantity {quantity!r} "
                                 f"(or ReductionConfig(channels={{{role!r}: name}}))")
            name = cands[0]
    if name not in record.channels:
        raise InputError(f"config.channels.{role}", name, f"one of the record's channels {list(record.channels)}")
    ch = record.channels[name]
    if ch.quantity != quantity:
        raise InputError(f"channels.{name}.quantity", ch.quantity,
                         f"{quantity!r} for the {role} channel (inconsistent units)")
    return ch


def _channel_cal(ch) -> ChannelCal:
    cal = ch.calibration
    if not (cal.sensitivity > 0 and math.isfinite(cal.sensitivity)):
        raise InputError(f"channels.{ch.name}.calibration.sensitivity", cal.sensitivity, "a finite number > 0")
    delay = K.galvanometer_delay(ch.galvanometer.natural_frequency, ch.galvanometer.damping)
    return ChannelCal(ch.name, float(cal.sensitivity), float(cal.zero_offset), cal.shunt_step, delay)


def resolve_cell(sheet: OperatorSheet, cfg: ReductionConfig) -> CellCalibration:
    """The cell calibration: config, else the operator sheet."""
    if cfg.cell is not None:
        return cfg.cell
    if sheet.cell is not None:
        return sheet.cell
    raise InputError("cell", None, "a cell calibration: metadata 'cell' {'piston diameter [m]': ..., "
                                   "'piston head weight [N]': ..., 'friction force [N]': ...} (or flat "
                                   "'cell piston diameter [in]' ... keys), ReductionConfig(cell=CellCalibration(...)), "
                                   "a [cell] table in --config, or CellCalibration.none() for no piston corrections")


def resolve_compliance(sheet: OperatorSheet, cfg: ReductionConfig, notes: list) -> CellCompliance:
    """The static cell compliance: config, else the operator sheet, else none (noted)."""
    if cfg.compliance is not None:
        return cfg.compliance
    if sheet.compliance is None:
        notes.append("no cell-compliance calibration given: head movement taken as specimen shortening")
        return CellCompliance.none()
    return sheet.compliance


def resolve_basis(record: Record, sheet: OperatorSheet, cfg: ReductionConfig, notes: list) -> SS.SpecimenBasis:
    """The specimen's initial state: dimensions from the record, soil constants from the config,
    else the operator sheet (Gs: else the report's caliche gravel, noted)."""
    sp = record.start.specimen
    if sp is None:
        raise InputError("start.specimen", None, "the initial height and diameter of the specimen")
    if not 0.01 <= sp.height <= 2.0 or not 0.01 <= sp.diameter <= 1.0:
        raise InputError("start.specimen", (sp.height, sp.diameter),
                         "a height in [0.01, 2] m and a diameter in [0.01, 1] m (inconsistent units?)")
    mat = cfg.material
    gs = mat.specific_gravity
    if gs is None:
        gs = sheet.specific_gravity
    if gs is None:
        gs = GS_REPORT
        notes.append(f"specific gravity Gs = {GS_REPORT} (report 99-1, Ch. IV) assumed")
    w0 = mat.water_content if mat.water_content is not None else sheet.water_content
    dry = mat.dry_mass if mat.dry_mass is not None else sheet.dry_mass
    if dry is None:
        notes.append("no dry mass (Start.specimen.dry_mass or config): unit weights and saturation not computed")
    elif w0 is None:
        notes.append("no water content (metadata 'water content [-]' or config): saturation and moist unit "
                     "weight not computed")
    return SS.SpecimenBasis(sp.height, sp.diameter, dry, float(gs), w0, mat.water_density, mat.gravity)


def resolve_sigma3(record: Record, sheet: OperatorSheet, cfg: ReductionConfig, notes: list) -> np.ndarray:
    """σ3 [Pa] per cycle (NaN where unknown)."""
    n = len(record.cycles)
    value = cfg.sigma3
    where = "config.sigma3"
    if value is None:
        pname = cfg.pressure_channel
        if pname is None:
            cands = [c.name for c in record.channels.values() if c.quantity == "pressure"]
            pname = cands[0] if len(cands) == 1 else None
        if pname is not None:
            if pname not in record.channels or record.channels[pname].quantity != "pressure":
                raise InputError("config.pressure_channel", pname, "a channel of quantity 'pressure'")
            cal = record.channels[pname].calibration
            out = np.full(n, np.nan)
            for i, c in enumerate(record.cycles):
                x = c.traces.get(pname)
                if x is not None and np.isfinite(x).any():
                    out[i] = float(np.median(cal.to_quantity(x[np.isfinite(x)])))
            notes.append(f"σ3 from the pressure channel {pname!r} (median over each cycle)")
            return out
        value = sheet.confining
        where = "metadata.confining pressure"
        if value is None:
            raise InputError("confining pressure", None,
                             "metadata 'confining pressure [Pa]' (a number, a list per cycle or {label: value}), "
                             "a channel of quantity 'pressure', or ReductionConfig(sigma3=...) / [confining] in "
                             "--config")
    if isinstance(value, Mapping):
        return np.array([float(value[c.label]) if c.label in value else np.nan for c in record.cycles])
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise InputError(where, f"{len(value)} values", f"one confining pressure per cycle ({n})")
        arr = np.asarray(value, dtype=float)
    else:
        arr = np.full(n, float(value))
    if np.any(~np.isfinite(arr)) or np.any(arr < 0):
        raise InputError(where, value, "confining pressures >= 0 [Pa]")
    return arr


# --------------------------------------------------------------------------- the pipeline

def _empty_cycle_row(i, cycle) -> dict:
    row = {c: math.nan for c in CYCLE_COLUMNS}
    row.update({"cycle": i, "repetition": cycle.repetition, "label": cycle.label, "reduced": False,
                "state from": "", "samples": int(cycle.time.size)})
    return row


def reduce_record(record: Record, config: ReductionConfig | None = None, source: str = "") -> Reduction:
    """Reduce a record (see the module docstring and docs/reduction.md)."""
    if not isinstance(record, Record):
        raise InputError("record", type(record).__name__, "a virtual_lab.records.Record")
    cfg = config or ReductionConfig()
    notes: list[str] = []
    load_ch = _find_channel(record, "load", "force", cfg)
    defl_ch = _find_channel(record, "deflection", "displacement", cfg)
    load, defl = _channel_cal(load_ch), _channel_cal(defl_ch)
    # the reading step of each channel, from all its traces (one cycle's pulse may skip levels)
    load, defl = (dataclasses.replace(ch, resolution=S.reading_step(
        [c.traces[ch.name] for c in record.cycles if c.traces.get(ch.name) is not None]))
        if configured_resolution(cfg, ch.name) is None else ch for ch in (load, defl))
    sheet = operator_sheet(record, fit=fit_compliance)
    cell = resolve_cell(sheet, cfg)
    comp = resolve_compliance(sheet, cfg, notes)
    basis = resolve_basis(record, sheet, cfg, notes)
    hist, table = SS.history(record.readings, basis)
    if table.reps_h.size == 1:
        notes.append("no dial readings: the initial height is used, permanent strain not known")
    if table.reps_v.size == 1:
        notes.append("no burette readings: the initial volume is used for the section")
    sig3 = resolve_sigma3(record, sheet, cfg, notes)
    if cfg.galvanometer_delay == "correct":
        notes.append(f"galvanometer delays corrected: load {load.delay * 1e3:.3f} ms, "
                     f"deflection {defl.delay * 1e3:.3f} ms")
    if record.stop is None:
        notes.append("the record has no stop block: the run did not finish (or is still running)")
    rows = []
    curves = []
    no_dial = table.reps_h.size == 1
    for i, c in enumerate(record.cycles):
        row = _empty_cycle_row(i, c)
        where = f"cycle {i} (repetition {c.repetition})"
        H, dV, how = table.at(c.repetition, c.label)
        V = basis.volume - dV
        A = V / H
        row.update({"height [m]": H, "area [m^2]": A, "state from": how,
                    "permanent strain [-]": math.nan if no_dial else (basis.height - H) / basis.height})
        H_ref = basis.height if cfg.strain_reference == "initial" else H
        out = reduce_cycle(c.time, c.traces.get(load.name), c.traces.get(defl.name), load=load, deflection=defl,
                           sigma3=float(sig3[i]) if math.isfinite(sig3[i]) else None, cell=cell, compliance=comp,
                           area=A, strain_height=H_ref, config=cfg, where=where, record_flags=c.flags)
        row["flags"] = list(c.flags) + out.flags
        row["sigma3 [Pa]"] = float(sig3[i])
        if out.reduced:
            row.update(out.values)
            row["reduced"] = True
            cv = out.curve
            m = cv["time [s]"].size
            curves.append({
                "cycle": np.full(m, i, dtype=np.int64), "repetition": np.full(m, c.repetition, dtype=np.int64),
                "label": [c.label] * m, "sigma3 [Pa]": np.full(m, float(sig3[i])),
                "point": np.arange(m, dtype=np.int64),
                **{k: cv[k] for k in CURVE_COLUMNS[5:]},
            })
        rows.append(row)
    cycles = pd.DataFrame(rows, columns=CYCLE_COLUMNS)
    if not rows:
        cycles = cycles.astype({"cycle": np.int64, "repetition": np.int64, "reduced": bool})
    cycles["reduced"] = cycles["reduced"].astype(bool)
    if curves:
        curve_df = pd.DataFrame({k: (np.concatenate([cv[k] for cv in curves]) if k != "label"
                                     else sum((cv[k] for cv in curves), [])) for k in CURVE_COLUMNS})
    else:
        curve_df = pd.DataFrame({k: pd.Series(dtype=object if k == "label" else float) for k in CURVE_COLUMNS})
    n_bad = int((~cycles["reduced"]).sum()) if rows else 0
    if n_bad:
        notes.append(f"{n_bad} of {len(rows)} cycles not reduced (see their flags)")
    levels = FI.modulus_levels(cycles, cfg.sigma3_tolerance)
    hyp = FI.fit_hypothesis(levels, cfg.eq11_modulus)
    uni = FI.fit_universal(cycles)
    seq = FI.t307_summary(cycles, cfg.last_cycles)
    fail = SS.failure(hist, cfg.failure_strain)
    return Reduction(cycles, curve_df, hist, levels, seq, hyp, uni, fail, cell, comp, cfg, source, notes)


def reduce_file(path: str | Path, config: ReductionConfig | None = None) -> Reduction:
    """Read a record file (HDF5, ``virtual_lab.records.read_record``) and reduce it."""
    return reduce_record(read_record(path), config, source=str(path))


def fatal(flags) -> bool:
    """True when one of ``flags`` stops a cycle from being reduced."""
    from virtual_lab.records import parse_flag

    return any((p := parse_flag(f)) is not None and p[0] in FATAL_KINDS for f in flags)
