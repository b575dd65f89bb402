"""The calibration-from-record workflow: a cell compliance from a concrete-cylinder record.

The report calibrated the cell "under static load conditions substituting a concrete cylinder for
a specimen" (report 99-1, Ch. V).  :func:`compliance_from_record` reduces such a record with the
pipeline (no compliance correction) and fits the pairs of deviator force and head movement
(:func:`.compliance.fit_compliance`); :func:`read_compliance_file` takes a calibration from any
file (a record, a CSV of pairs, a TOML/JSON table).  This module sits above the pipeline: the
pipeline never imports it.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.records import CellCompliance, operator_sheet, read_record

from .compliance import fit_compliance, read_compliance_table
from .config import ReductionConfig
from .pipeline import reduce_record


def read_compliance_file(path: str | Path, **record_options) -> CellCompliance:
    """A compliance calibration from a file: a record (``.h5``: a concrete-cylinder calibration
    record, see :func:`compliance_from_record`), a CSV of pairs (:func:`read_compliance_table`), or a
    TOML/JSON table (:meth:`CellCompliance.from_mapping`)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        return compliance_from_record(read_record(p), source=str(p), **record_options)
    if suffix == ".csv":
        return read_compliance_table(p)
    if suffix in (".toml", ".json"):
        try:
            text = p.read_text(encoding="utf-8-sig")
            doc = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
            raise InputError("--compliance", str(p), f"a readable {suffix[1:].upper()} file ({exc})") from None
        return CellCompliance.from_mapping(doc, p.name, fit=fit_compliance)
    raise InputError("--compliance", str(p), "a .h5 calibration record, a .csv of force/deflection pairs, "
                                             "or a .toml/.json compliance table")


def compliance_from_record(record, config=None, *, use: str = "peaks", model: str = "seating",
                           cylinder_modulus: float | None = None, source: str = "calibration record") -> CellCompliance:
    """Fit the cell compliance from a calibration record: a specimen much stiffer than soil (a
    concrete cylinder) loaded in the cell.

    Every reduced cycle gives pairs of deviator force and head movement from rest (reduced
    without any compliance correction): ``use="peaks"`` takes the rest point and the peak of
    each cycle (static points: the pulse plateau; several cycles at different loads make a
    curve), ``use="branch"`` every sample of the loading branch (includes the rate-dependent
    part).  The cylinder's own shortening F H / (E_c A) is subtracted when its modulus E_c [Pa]
    is known (``cylinder_modulus`` or metadata ``"cylinder modulus [Pa]"``); otherwise it is
    neglected (it is part of the fitted compliance).  The pairs are fitted with
    :func:`fit_compliance` (``model``).
    """
    if use not in ("peaks", "branch"):
        raise InputError("use", use, "peaks or branch")
    cfg = (config or ReductionConfig()).replace(compliance=CellCompliance.none())
    red = reduce_record(record, cfg)
    good = red.cycles[red.cycles["reduced"]]
    if good.empty:
        raise InputError("compliance record", source, "a calibration record with at least one reducible cycle")
    E = cylinder_modulus if cylinder_modulus is not None else operator_sheet(record).cylinder_modulus
    F, d = [], []
    for _, row in good.iterrows():
        i = int(row["cycle"])
        H = float(row["height [m]"])
        A = float(row["area [m^2]"])
        if use == "peaks":
            Fi = np.array([row["deviator force rest [N]"], row["deviator force peak [N]"]])
            di = np.array([0.0, row["head movement peak [m]"]])
        else:
            c = red.curves[red.curves["cycle"] == i]
            Fi = c["deviator force [N]"].to_numpy()
            di = c["head movement [m]"].to_numpy()
        if E is not None:
            di = di - (Fi - Fi[0]) * H / (E * A)
        F.extend(Fi.tolist())
        d.extend(di.tolist())
    return fit_compliance(F, d, model=model, source=source)
