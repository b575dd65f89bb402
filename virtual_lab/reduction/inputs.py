"""What the pipeline needs besides the traces, resolved once per record.

Each input comes from the ``ReductionConfig`` when it gives it, else from the record: the
channels by name or quantity, the operator's data sheet (``virtual_lab.records.operator_sheet``:
cell, compliance, σ3, soil constants), a pressure channel for σ3, the specimen block.  The
precedence is the table "Inputs" of docs/reduction.md.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.records import CellCalibration, CellCompliance, OperatorSheet, Record

from . import calibration, signals, state
from .config import GS_REPORT, ReductionConfig
from .cycle_state import ChannelCal
from .resolution import configured_resolution


def find_channel(record: Record, role: str, quantity: str, cfg: ReductionConfig):
    """The channel that plays ``role`` ("load", "deflection"): the config's, else by name, else
    the one of ``quantity``."""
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


def channel_cal(ch) -> ChannelCal:
    """What the reduction uses of a channel descriptor (sensitivity, zero, shunt, delay, the
    declared reading resolution)."""
    cal = ch.calibration
    if not (cal.sensitivity > 0 and math.isfinite(cal.sensitivity)):
        raise InputError(f"channels.{ch.name}.calibration.sensitivity", cal.sensitivity, "a finite number > 0")
    delay = calibration.galvanometer_delay(ch.galvanometer.natural_frequency, ch.galvanometer.damping)
    return ChannelCal(ch.name, float(cal.sensitivity), float(cal.zero_offset), cal.shunt_step, delay,
                      getattr(cal, "reading_resolution", None))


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


def resolve_basis(record: Record, sheet: OperatorSheet, cfg: ReductionConfig, notes: list) -> state.SpecimenBasis:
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
    return state.SpecimenBasis(sp.height, sp.diameter, dry, float(gs), w0, mat.water_density, mat.gravity)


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


def record_channels(record: Record, cfg: ReductionConfig) -> tuple[ChannelCal, ChannelCal]:
    """The load and deflection channels, each with the reading step its calibration sheet
    declares (None: not declared; the grid is then found from the traces, :func:`pool_grids`)."""
    channels = []
    for role, quantity in (("load", "force"), ("deflection", "displacement")):
        channels.append(channel_cal(find_channel(record, role, quantity, cfg)))
    return channels[0], channels[1]


def pool_grids(record: Record, cfg: ReductionConfig, channels: tuple[ChannelCal, ...],
               healthy: list[int]) -> tuple[ChannelCal, ...]:
    """Each channel whose step is neither configured nor declared, with the pitch of the reading
    grid of its traces in the ``healthy`` cycles (those that pass the checks of step 1): one
    cycle's pulse may skip levels, many will not; a damaged cycle (a 1e300, a trace in the wrong
    units) is left out, so it moves nothing elsewhere.  Each cycle's own step is then found on
    this grid and refined over its own readings (:func:`.resolution.channel_resolution`)."""
    out = []
    for ch in channels:
        if configured_resolution(cfg, ch.name) is None and ch.resolution is None:
            traces = [record.cycles[i].traces[ch.name] for i in healthy
                      if record.cycles[i].traces.get(ch.name) is not None]
            step = signals.reading_grid(traces).step if traces else 0.0
            ch = dataclasses.replace(ch, grid=step if step > 0 else None)
        out.append(ch)
    return tuple(out)
