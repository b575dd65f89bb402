"""The operator's data sheet: what a record's reader needs that the traces do not carry.

Every producer of records (the protocol engine, ``virtual-lab record``, the studies) writes one
:class:`OperatorSheet` into ``Start.metadata`` (:meth:`OperatorSheet.to_metadata`); the
reduction reads it through :func:`operator_sheet` and nothing else.  The sheet holds

- the cell calibration (piston area, head weight, friction: :class:`CellCalibration`),
- the static cell compliance (concrete-cylinder calibration: :class:`CellCompliance`),
- the confining pressure σ3 [Pa]: one number, one per recorded cycle, or by cycle label,
- the soil constants: specific gravity Gs [-], water content w [-], dry mass [kg],
- for a compliance calibration record, the concrete cylinder's modulus [Pa].

In ``Start.metadata`` the sheet is one table, ``"operator sheet"``, its keys carrying their
units in brackets (JSON-able).  Records written before the sheet existed carry the same values
as loose keys (``"cell"``, ``"cell compliance"``, ``"confining pressure [Pa]"``,
``"specific gravity [-]"``, ``"water content [-]"``; a digitised sheet's flat
``"cell piston diameter [in]"`` ...): :meth:`OperatorSheet.from_metadata` reads both, and both
give the same sheet, hence the same reduction.

References
----------
Armstrong & Dunlap (1966) Research Report 99-1, Ch. IV "Engineering Characteristics of the
Material" (caliche gravel: maximum dry unit weight 135.4 pcf at the optimum water content 6.8 %,
Tex-113-E; specific gravity 2.653, Tex-201-F).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from virtual_lab.errors import InputError

from ..constants import PCF
from .cell import CellCalibration, CellCompliance, CompliancePairFit
from .keyed import KeyedMapping, non_negative, split_key, unit_factor

#: the metadata key of the sheet in ``Start.metadata``
SHEET_KEY = "operator sheet"

#: σ3 [Pa] on a sheet: one value, one per recorded cycle, or {cycle label: value}; None: not given
Confining = float | tuple[float, ...] | Mapping[str, float] | None


def _specific_gravity(field: str, value: Any) -> float:
    gs = non_negative(field, value, positive=True)
    if not 1.0 < gs < 10.0:
        raise InputError(field, value, "a specific gravity 1 < Gs < 10")
    return gs


def _water_content(field: str, value: Any) -> float:
    w = non_negative(field, value)
    if w > 5.0:
        raise InputError(field, value, "a ratio M_w/M_d in [0, 5] (a percentage given as a ratio?)")
    return w


def _text(field: str, value: Any) -> str:
    if not isinstance(value, str):
        raise InputError(field, value, "text")
    return value


@dataclass(frozen=True)
class SoilData:
    """Index properties of a soil as a laboratory reports them.

    specific_gravity : Gs of the solids [-]
    water_content    : water content w = M_w / M_d [-] (of the compacted specimen)
    dry_density      : dry density ρ_d [kg/m^3] (of the compacted specimen)
    source           : where the values come from
    """

    specific_gravity: float
    water_content: float
    dry_density: float
    source: str = ""

    def __post_init__(self):
        object.__setattr__(self, "specific_gravity", _specific_gravity("soil.specific_gravity", self.specific_gravity))
        object.__setattr__(self, "water_content", _water_content("soil.water_content", self.water_content))
        rho = non_negative("soil.dry_density", self.dry_density, positive=True)
        if rho > 2.0e4:
            raise InputError("soil.dry_density", self.dry_density, "a dry density in (0, 20000] kg/m^3 "
                                                                  "(a unit weight in N/m^3?)")
        object.__setattr__(self, "dry_density", rho)
        _text("soil.source", self.source)


#: The research material of report 99-1 (Ch. IV): crushed caliche gravel compacted at the optimum,
#: 135.4 pcf dry at w = 6.8 % (Tex-113-E), Gs = 2.653 (Tex-201-F).
CALICHE_GRAVEL = SoilData(specific_gravity=2.653, water_content=0.068, dry_density=135.4 * PCF,
                          source="report 99-1 Ch. IV: 135.4 pcf dry at w = 6.8 %, Gs = 2.653")


def _confining(field: str, value: Any) -> Confining:
    """σ3 normalised: a float, a tuple of floats (per cycle) or a dict {label: float}, each >= 0 [Pa]."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        out = {}
        for label, v in value.items():
            if not isinstance(label, str):
                raise InputError(field, label, "cycle labels (text) as keys")
            out[label] = non_negative(f"{field}.{label}", v)
        if not out:
            raise InputError(field, value, "at least one {label: σ3 [Pa]}")
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        values = tuple(non_negative(f"{field}[{i}]", v) for i, v in enumerate(value))
        if not values:
            raise InputError(field, value, "at least one σ3 [Pa]")
        return values
    if isinstance(value, np.generic):
        value = value.item()
    return non_negative(field, value)


@dataclass(frozen=True)
class OperatorSheet:
    """The operator's data sheet of one record (validated, immutable; SI units).

    cell             : piston corrections (:class:`CellCalibration`), None if not given
    compliance       : static cell compliance (:class:`CellCompliance`), None if not given
    confining        : σ3 [Pa]: a number, a tuple (one per recorded cycle) or {cycle label: σ3};
                       None if not given
    specific_gravity : Gs of the solids [-], None if not given
    water_content    : initial water content w0 = M_w / M_d [-], None if not given
    dry_mass         : dry mass of the specimen M_d [kg], None if not given
    cylinder_modulus : modulus of the concrete cylinder of a compliance calibration record [Pa],
                       None if not given (or not a calibration record)
    source           : where the sheet comes from
    """

    cell: CellCalibration | None = None
    compliance: CellCompliance | None = None
    confining: Confining = None
    specific_gravity: float | None = None
    water_content: float | None = None
    dry_mass: float | None = None
    cylinder_modulus: float | None = None
    source: str = ""

    def __post_init__(self):
        if self.cell is not None and not isinstance(self.cell, CellCalibration):
            raise InputError("sheet.cell", self.cell, "a CellCalibration or None")
        if self.compliance is not None and not isinstance(self.compliance, CellCompliance):
            raise InputError("sheet.compliance", self.compliance, "a CellCompliance or None")
        object.__setattr__(self, "confining", _confining("sheet.confining", self.confining))
        checks = {"specific_gravity": _specific_gravity, "water_content": _water_content,
                  "dry_mass": lambda f, v: non_negative(f, v, positive=True),
                  "cylinder_modulus": lambda f, v: non_negative(f, v, positive=True)}
        for name, check in checks.items():
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check(f"sheet.{name}", value))
        _text("sheet.source", self.source)

    def replace(self, **changes) -> "OperatorSheet":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ metadata
    def to_metadata(self) -> dict[str, Any]:
        """``{"operator sheet": {...}}`` for ``Start.metadata``: JSON-able, units in the keys,
        fields that are not given left out.  :meth:`from_metadata` reads it back equal."""
        block: dict[str, Any] = {"source": self.source}
        if self.cell is not None:
            block["cell"] = self.cell.describe()
        if self.compliance is not None:
            block["cell compliance"] = self.compliance.describe()
        if self.confining is not None:
            c = self.confining
            block["confining pressure [Pa]"] = dict(c) if isinstance(c, Mapping) else list(c) if isinstance(c, tuple) else c
        for name, key in _SCALAR_KEYS.items():
            if getattr(self, name) is not None:
                block[key] = getattr(self, name)
        return {SHEET_KEY: block}

    @classmethod
    def from_metadata(cls, metadata: Mapping[str, Any], *, fit: CompliancePairFit | None = None) -> "OperatorSheet":
        """The sheet in a record's ``Start.metadata``: the ``"operator sheet"`` table when there is
        one (then nothing else is read), else the loose keys of records written before it.

        ``fit`` fits a compliance given as calibration pairs with a law (``"model" = "seating"``);
        the reduction passes ``virtual_lab.reduction.fit_compliance``.  Bad values raise
        ``InputError`` naming the metadata key.
        """
        if not isinstance(metadata, Mapping):
            raise InputError("metadata", metadata, "a dict (Start.metadata)")
        key, block = _entry(metadata, SHEET_KEY)
        if key is not None:
            return _from_block(block, f"metadata.{key}", fit)
        return _from_loose_keys(metadata, fit)


#: scalar fields of the sheet -> their metadata key (dimension read from the unit)
_SCALAR_KEYS = {"specific_gravity": "specific gravity [-]", "water_content": "water content [-]",
                "dry_mass": "dry mass [kg]", "cylinder_modulus": "cylinder modulus [Pa]"}
_DIMENSIONS = {"specific_gravity": "dimensionless", "water_content": "dimensionless", "dry_mass": "mass",
               "cylinder_modulus": "pressure"}


def _entry(metadata: Mapping[str, Any], name: str) -> tuple[str | None, Any]:
    """The first ``(key, value)`` whose key names ``name`` (units and case aside)."""
    for key, value in metadata.items():
        if isinstance(key, str) and split_key(key)[0] == name:
            return key, value
    return None, None


def confining_from_keyed(k: KeyedMapping, where: str) -> Confining:
    """``"confining pressure [psi]"`` (or ``"sigma3 [...]"``) as a number, a list (per cycle) or a
    table {label: value}, in Pa; None if absent."""
    for key_name in ("confining pressure", "sigma3"):
        if not k.has(key_name):
            continue
        raw = k.raw(key_name)
        key, unit, _ = k.items[key_name]
        if unit is None:
            raise InputError(f"{where}.{key}", raw, "a key with its unit in brackets, e.g. 'confining pressure [Pa]'")
        f = unit_factor(unit, "pressure", f"{where}.{key}")
        if isinstance(raw, Mapping):
            return {str(lab): non_negative(f"{where}.{key}.{lab}", v) * f for lab, v in raw.items()}
        if isinstance(raw, (list, tuple)):
            return [non_negative(f"{where}.{key}[{i}]", v) * f for i, v in enumerate(raw)]
        return non_negative(f"{where}.{key}", raw) * f
    return None


def _scalars(k: KeyedMapping) -> dict[str, float | None]:
    """The scalar fields, in SI; a value <= 0 (< 0 for the water content) names its key."""
    return {name: k.quantity(key.split(" [")[0], _DIMENSIONS[name], lo=0.0, lo_open=name != "water_content")
            for name, key in _SCALAR_KEYS.items()}


def _from_block(block: Any, where: str, fit: CompliancePairFit | None) -> OperatorSheet:
    k = KeyedMapping(block, where)
    cell = k.raw("cell")
    compliance = k.raw("cell compliance")
    out = OperatorSheet(
        cell=None if cell is None else CellCalibration.from_mapping(cell, f"{where}.cell"),
        compliance=None if compliance is None else CellCompliance.from_mapping(compliance, f"{where}.cell compliance",
                                                                               fit=fit),
        confining=confining_from_keyed(k, where), **_scalars(k), source=k.text("source", "") or "")
    k.check_all_used()
    return out


def _flat_cell(metadata: Mapping[str, Any]) -> dict[str, Any]:
    """Flat metadata keys ``"cell <name> [unit]"`` (a digitised sheet's [record] table is flat)."""
    out = {}
    for key, value in metadata.items():
        name, unit = split_key(key)
        if name.startswith("cell ") and not name.startswith("cell compliance") and not isinstance(value, dict):
            out[f"{name[5:]} [{unit}]" if unit is not None else name[5:]] = value
    return out


def _from_loose_keys(metadata: Mapping[str, Any], fit: CompliancePairFit | None) -> OperatorSheet:
    """The sheet as records written before it carried it: loose keys among the other metadata."""
    key, value = _entry(metadata, "cell")
    if key is not None and isinstance(value, dict):
        cell = CellCalibration.from_mapping(value, f"metadata.{key}")
    else:
        flat = _flat_cell(metadata)
        cell = CellCalibration.from_mapping(flat, "metadata (cell ...)") if flat else None
    key, value = _entry(metadata, "cell compliance")
    if key is None:
        compliance = None
    elif isinstance(value, dict):
        compliance = CellCompliance.from_mapping(value, f"metadata.{key}", fit=fit)
    else:
        C = KeyedMapping({key: value}, "metadata").quantity("cell compliance", "compliance", lo=0.0)
        compliance = CellCompliance.linear(C, f"metadata.{key}")
    sheet_names = ("confining pressure", "sigma3") + tuple(k.split(" [")[0] for k in _SCALAR_KEYS.values())
    k = KeyedMapping({kk: v for kk, v in metadata.items() if split_key(kk)[0] in sheet_names}, "metadata")
    return OperatorSheet(cell=cell, compliance=compliance, confining=confining_from_keyed(k, "metadata"),
                         **_scalars(k), source="record metadata (loose keys, before the operator sheet)")


def operator_sheet(record, *, fit: CompliancePairFit | None = None) -> OperatorSheet:
    """The operator's data sheet of ``record`` (a :class:`~virtual_lab.records.Record`): its
    ``Start.metadata`` (:meth:`OperatorSheet.from_metadata`) completed by the specimen block's dry
    mass.  The one way the reduction reads the sheet.

    A dry mass on both the sheet and the specimen block must agree (InputError otherwise).
    """
    start = getattr(record, "start", None)
    if start is None or not hasattr(start, "metadata"):
        raise InputError("record", type(record).__name__, "a virtual_lab.records.Record")
    sheet = OperatorSheet.from_metadata(start.metadata, fit=fit)
    specimen_mass = None if start.specimen is None else start.specimen.dry_mass
    if specimen_mass is None:
        return sheet
    if sheet.dry_mass is None:
        return sheet.replace(dry_mass=specimen_mass)
    if sheet.dry_mass != specimen_mass:
        raise InputError("operator sheet.dry mass [kg]", sheet.dry_mass,
                         f"the dry mass of the specimen block ({specimen_mass!r} kg), or no dry mass on the sheet")
    return sheet
