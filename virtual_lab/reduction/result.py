"""The result of a reduction: its tables, its JSON document, its plots.

:class:`Reduction` holds pandas DataFrames with units in the column names (``CYCLE_COLUMNS``,
``CURVE_COLUMNS``, docs/reduction.md "Outputs"); ``to_json()`` gives the JSON document,
``to_pandas()`` the tables by name, ``plot(kind)`` one figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from virtual_lab.errors import InputError
from virtual_lab.records import CellCalibration, CellCompliance
from virtual_lab.records.keyed import split_key

from .config import ReductionConfig
from .fits import HypothesisFit, UniversalFit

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
#: the DataFrames of a reduction (``Reduction.to_pandas``)
TABLES = ("cycles", "curves", "history", "levels", "sequences")
#: the plots of a reduction (``Reduction.plot``)
PLOTS = ("stress_strain", "modulus_sigma3", "permanent_strain", "volume_saturation")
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
    hypothesis: HypothesisFit
    universal: UniversalFit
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

    def to_pandas(self) -> dict[str, pd.DataFrame]:
        """The tables of the reduction, by name: ``"cycles"``, ``"curves"``, ``"history"``,
        ``"levels"``, ``"sequences"`` (the DataFrames themselves, units in the column names)."""
        return {name: getattr(self, name) for name in TABLES}

    def plot(self, kind: str = "stress_strain"):
        """One plot of the reduction as a ``matplotlib.figure.Figure`` (no pyplot state):
        ``"stress_strain"`` (the loading branches by σ3), ``"modulus_sigma3"`` (moduli against σ3
        with the Eq 1.1 line), ``"permanent_strain"`` or ``"volume_saturation"``
        (:mod:`.plotting`; matplotlib is imported only here)."""
        if kind not in PLOTS:
            raise InputError("kind", kind, "one of " + ", ".join(PLOTS))
        from . import plotting

        return getattr(plotting, kind)(self)

    def figures(self) -> dict:
        """Every plot: file name (``"stress_strain.png"``, ...) -> Figure."""
        from .plotting import figures

        return figures(self)
