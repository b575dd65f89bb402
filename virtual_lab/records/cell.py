"""The triaxial cell on the operator's data sheet: piston corrections and static compliance.

:class:`CellCalibration` is what stands between the ram load cell and the specimen (piston area,
head weight, friction); :class:`CellCompliance` is the static deflection of frame, head and
seating that the head transducer adds to the specimen's shortening.  Both are data with their
validation, evaluation and their text form (``describe()`` / ``from_mapping()``, keys with units
in brackets); fitting a compliance to calibration pairs is the reduction's
(``virtual_lab.reduction.fit_compliance``).

The reduction removes the compliance as

    u_s(t) = Δh(t) − [δ_c(F(t)) − δ_c(F_rest)]                                           (C1)

with Δh the head movement from the rest level before the pulse [m], F the deviator force on the
specimen [N] and δ_c the static calibration.  Three forms of δ_c:

``linear``   δ_c = C F                                     (C [m/N])
``seating``  δ_c = C F + δ_s F⁺ / (F⁺ + F_s)               (frame + hyperbolic seating closure)
``table``    linear interpolation in measured (F, δ) pairs, continued beyond the ends with the
             end slopes

References
----------
Armstrong & Dunlap (1966) Research Report 99-1, Ch. IV "Triaxial compression cells" (1-in piston
in two ball bushings, Fig 4.7), Ch. V "Elastic Strain in the Triaxial Cell" ("This deformation was
determined under static load conditions substituting a concrete cylinder for a specimen").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from virtual_lab.errors import InputError

from .keyed import KeyedMapping, non_negative

#: the forms of the static compliance δ_c(F)
COMPLIANCE_MODELS = ("none", "linear", "seating", "table")

#: fit(force [N], deflection [m], model, source) -> CellCompliance (``virtual_lab.reduction.fit_compliance``)
CompliancePairFit = Callable[..., "CellCompliance"]


@dataclass(frozen=True)
class CellCalibration:
    """What stands between the ram load cell and the specimen (report 99-1, Ch. IV, Fig 4.7).

    The load cell sits on the ram piston and reads the ram force F_ram; the specimen carries

        F_dev = max(F_ram + W − σ3 A_p + F_f, 0)                                        (S1)

    piston_area            : A_p, loading-piston area the cell pressure pushes out [m^2]
    head_weight            : W, weight of piston, head and any dead-weight seating load the
                             load cell does not see [N]
    friction               : F_0, Coulomb friction of bushings and seal [N]
    friction_per_pressure  : c_p, rise of the friction with cell pressure [N/Pa]
    friction_velocity_band : v_b, the friction is −(F_0 + c_p σ3) clip(v / v_b, −1, 1) with v the
                             head velocity [m/s] (``friction_model = "velocity"``)
    source                 : where the values come from
    """

    piston_area: float = 0.0
    head_weight: float = 0.0
    friction: float = 0.0
    friction_per_pressure: float = 0.0
    friction_velocity_band: float = 1e-5
    source: str = ""

    UNITS = {"piston_area": "m^2", "head_weight": "N", "friction": "N", "friction_per_pressure": "N/Pa",
             "friction_velocity_band": "m/s"}

    def __post_init__(self):
        for name in ("piston_area", "head_weight", "friction", "friction_per_pressure"):
            object.__setattr__(self, name, non_negative(f"cell.{name}", getattr(self, name)))
        object.__setattr__(self, "friction_velocity_band",
                           non_negative("cell.friction_velocity_band", self.friction_velocity_band, positive=True))
        if self.piston_area > 0.05:
            raise InputError("cell.piston_area", self.piston_area, "an area <= 0.05 m^2 (inconsistent units?)")
        if not isinstance(self.source, str):
            raise InputError("cell.source", self.source, "text")

    @classmethod
    def none(cls) -> "CellCalibration":
        """No piston corrections: F_dev = F_ram (an ideal cell)."""
        return cls(source="none (F_dev = F_ram)")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], where: str = "cell") -> "CellCalibration":
        """From ``{"piston diameter [in]": 1.0, "piston head weight [lbf]": 5.6, "friction force [lbf]": 0.45}``
        (or ``"piston area [m^2]"``; optional ``"friction per pressure [N/Pa]"``,
        ``"friction velocity band [m/s]"``, ``"source"``)."""
        k = KeyedMapping(mapping, where)
        area = k.quantity("piston area", "area", lo=0.0)
        diameter = k.quantity("piston diameter", "length", lo=0.0)
        if area is not None and diameter is not None:
            raise InputError(f"{where}.piston area", area, "either the piston area or its diameter, not both")
        if area is None:
            area = 0.0 if diameter is None else math.pi * diameter**2 / 4.0
        out = cls(piston_area=area,
                  head_weight=k.quantity("piston head weight", "force", 0.0, lo=0.0),
                  friction=k.quantity("friction force", "force", 0.0, lo=0.0),
                  friction_per_pressure=k.quantity("friction per pressure", "force_per_pressure", 0.0, lo=0.0),
                  friction_velocity_band=k.quantity("friction velocity band", "velocity", 1e-5, lo=0.0, lo_open=True),
                  source=k.text("source", where) or where)
        k.check_all_used()
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-ready form, units in the keys (``from_mapping`` reads it back)."""
        return {"piston area [m^2]": self.piston_area, "piston head weight [N]": self.head_weight,
                "friction force [N]": self.friction, "friction per pressure [N/Pa]": self.friction_per_pressure,
                "friction velocity band [m/s]": self.friction_velocity_band, "source": self.source}


def calibration_pairs(force, deflection) -> tuple[np.ndarray, np.ndarray]:
    """Calibration pairs (force [N], deflection [m]) sorted by force, repeated forces averaged."""
    F = np.asarray(force, dtype=float).ravel()
    d = np.asarray(deflection, dtype=float).ravel()
    if F.shape != d.shape or F.size < 2:
        raise InputError("compliance.force", F.size, "at least two (force, deflection) pairs of equal length")
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(d))):
        raise InputError("compliance.deflection", "non-finite", "finite forces [N] and deflections [m]")
    Fu, inv = np.unique(F, return_inverse=True)
    du = np.bincount(inv, weights=d) / np.bincount(inv)
    if Fu.size < 2:
        raise InputError("compliance.force", Fu.tolist(), "at least two different forces [N]")
    return Fu, du


@dataclass(frozen=True)
class CellCompliance:
    """Static cell compliance δ_c(F): cell deflection [m] at deviator force F [N].

    A static calibration misses the rate-dependent part of the compliance (the report: "this
    static deformation may not be the same as that induced by dynamic loads"); that residual stays
    in the reduced strain and is what the error budget of the rig measures.

    model      : ``"none"``, ``"linear"``, ``"seating"`` or ``"table"`` (module docstring)
    compliance : C [m/N] (linear, seating)
    seating    : δ_s, full closure of the seating [m] (seating)
    seating_force : F_s, force at half closure [N] (seating)
    force, deflection : calibration pairs [N], [m] (table; sorted, unique forces)
    rms        : rms residual of the fit to its calibration pairs [m] (0 if not fitted)
    source     : where it came from (file, record, metadata)
    pairs      : number of calibration pairs behind it (0 if not fitted; not compared)
    """

    model: str = "none"
    compliance: float = 0.0
    seating: float = 0.0
    seating_force: float = 1.0
    force: tuple[float, ...] = ()
    deflection: tuple[float, ...] = ()
    rms: float = 0.0
    source: str = ""
    pairs: int = field(default=0, compare=False)

    def __post_init__(self):
        if self.model not in COMPLIANCE_MODELS:
            raise InputError("compliance.model", self.model, "one of " + ", ".join(COMPLIANCE_MODELS))
        for name in ("compliance", "seating", "rms"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"compliance.{name}", v, "a finite number >= 0")
        if not (math.isfinite(self.seating_force) and self.seating_force > 0):
            raise InputError("compliance.seating_force", self.seating_force, "a finite number > 0 [N]")
        if not isinstance(self.source, str):
            raise InputError("compliance.source", self.source, "text")
        if self.model == "table":
            F = np.asarray(self.force, float)
            d = np.asarray(self.deflection, float)
            if F.ndim != 1 or F.size < 2 or d.shape != F.shape:
                raise InputError("compliance.force", len(self.force), "at least two (force, deflection) pairs")
            if not (np.all(np.isfinite(F)) and np.all(np.isfinite(d))):
                raise InputError("compliance.deflection", "non-finite", "finite forces [N] and deflections [m]")
            if np.any(np.diff(F) <= 0):
                raise InputError("compliance.force", "not increasing", "strictly increasing forces [N]")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def none(cls) -> "CellCompliance":
        """No compliance correction (a stiff cell, or an ideal rig)."""
        return cls("none", source="no correction")

    @classmethod
    def linear(cls, compliance: float, source: str = "") -> "CellCompliance":
        """δ_c = C F, C [m/N]."""
        return cls("linear", compliance=float(compliance), source=source)

    @classmethod
    def seating_law(cls, compliance: float, seating: float, seating_force: float, source: str = "") -> "CellCompliance":
        """δ_c = C F + δ_s F⁺/(F⁺ + F_s); C [m/N], δ_s [m], F_s [N]."""
        return cls("seating", compliance=float(compliance), seating=float(seating),
                   seating_force=float(seating_force), source=source)

    @classmethod
    def table(cls, force, deflection, source: str = "") -> "CellCompliance":
        """Interpolation in (force [N], deflection [m]) pairs; repeated forces are averaged."""
        F, d = calibration_pairs(force, deflection)
        return cls("table", force=tuple(F.tolist()), deflection=tuple(d.tolist()), source=source, pairs=len(F))

    # ------------------------------------------------------------------ evaluation
    def deflection_at(self, force) -> np.ndarray:
        """δ_c(F) [m] for deviator forces F [N] (array)."""
        F = np.asarray(force, dtype=float)
        if self.model == "none":
            return np.zeros_like(F)
        if self.model == "linear":
            return self.compliance * F
        if self.model == "seating":
            Fp = np.maximum(F, 0.0)
            return self.compliance * F + self.seating * Fp / (Fp + self.seating_force)
        Ft = np.asarray(self.force)
        dt = np.asarray(self.deflection)
        out = np.interp(F, Ft, dt)
        lo_slope = (dt[1] - dt[0]) / (Ft[1] - Ft[0])
        hi_slope = (dt[-1] - dt[-2]) / (Ft[-1] - Ft[-2])
        out = np.where(F < Ft[0], dt[0] + lo_slope * (F - Ft[0]), out)
        return np.where(F > Ft[-1], dt[-1] + hi_slope * (F - Ft[-1]), out)

    def slope_at(self, force) -> np.ndarray:
        """dδ_c/dF [m/N] at deviator forces F [N] (array): what an error in the force does to
        the corrected deflection (Eq C1)."""
        F = np.asarray(force, dtype=float)
        if self.model == "none":
            return np.zeros_like(F)
        if self.model == "linear":
            return np.full_like(F, self.compliance)
        if self.model == "seating":
            Fp = np.maximum(F, 0.0)
            return self.compliance + np.where(F > 0, self.seating * self.seating_force / (Fp + self.seating_force) ** 2,
                                              0.0)
        Ft = np.asarray(self.force)
        dt = np.asarray(self.deflection)
        slopes = np.diff(dt) / np.diff(Ft)
        i = np.clip(np.searchsorted(Ft, F, side="right") - 1, 0, slopes.size - 1)
        return slopes[i]

    def correction(self, force, rest_force: float) -> np.ndarray:
        """δ_c(F) − δ_c(F_rest) [m]: the cell's share of the head movement from rest (Eq C1)."""
        return self.deflection_at(force) - float(self.deflection_at(np.asarray(rest_force)))

    def describe(self) -> dict[str, Any]:
        """JSON-ready form, units in the keys (``from_mapping`` reads it back)."""
        out: dict[str, Any] = {"model": self.model, "source": self.source}
        if self.model in ("linear", "seating"):
            out["compliance [m/N]"] = self.compliance
        if self.model == "seating":
            out["seating [m]"] = self.seating
            out["seating force [N]"] = self.seating_force
        if self.model == "table":
            out["force [N]"] = list(self.force)
            out["deflection [m]"] = list(self.deflection)
        if self.rms:
            out["fit rms [m]"] = self.rms
        return out

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], where: str = "compliance", *,
                     fit: CompliancePairFit | None = None) -> "CellCompliance":
        """From ``{"model": "linear", "compliance [m/N]": 1e-8}``, ``{"model": "seating", ...}``
        or ``{"force [N]": [...], "deflection [m]": [...]}`` (a table).

        Pairs with ``"model" = "linear"`` or ``"seating"`` ask for a fit: ``fit(force, deflection,
        model=..., source=...)`` does it (``virtual_lab.reduction.fit_compliance``); without one
        they are an error.  A ``"none"`` compliance always reads back as :meth:`none` (its source
        is not kept).  ``"fit rms [m]"`` (written by ``describe``) is read back into ``rms``.
        """
        k = KeyedMapping(mapping, where)
        has_table = k.has("force") or k.has("deflection")
        model = k.text("model", "table" if has_table else None, COMPLIANCE_MODELS)
        if model is None:
            raise InputError(f"{where}.model", None,
                             "one of " + ", ".join(COMPLIANCE_MODELS) + " (or force/deflection lists)")
        source = k.text("source", where) or where
        if model == "none":
            out = cls.none()
        elif model == "linear" and not has_table:
            out = cls("linear", compliance=k.quantity("compliance", "compliance", 0.0, lo=0.0),
                      rms=k.quantity("fit rms", "length", 0.0, lo=0.0), source=source)
        elif model == "seating" and not has_table:
            out = cls("seating", compliance=k.quantity("compliance", "compliance", 0.0, lo=0.0),
                      seating=k.quantity("seating", "length", 0.0, lo=0.0),
                      seating_force=k.quantity("seating force", "force", 1.0, lo=0.0, lo_open=True),
                      rms=k.quantity("fit rms", "length", 0.0, lo=0.0), source=source)
        else:
            F = k.quantities("force", "force")
            d = k.quantities("deflection", "length")
            if F is None or d is None or len(F) != len(d):
                raise InputError(f"{where}.force", None if F is None else len(F),
                                 "lists 'force [N]' and 'deflection [m]' of equal length")
            if model == "table":
                out = cls.table(F, d, source)
            elif fit is None:
                raise InputError(f"{where}.model", model, "'table' for calibration pairs read here (fitting pairs "
                                                          "to a law is the reduction's: ReductionConfig files, "
                                                          "virtual_lab.reduction.fit_compliance)")
            else:
                out = fit(F, d, model=model, source=source)
        k.check_all_used()
        return out
