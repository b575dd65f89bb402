"""Cell compliance: the deflection of frame, head and seating that the head transducer adds.

The deflection transducer bears on the loading head, so it sees the specimen's shortening plus
the compliance of everything between the head and the pedestal (report 99-1, Ch. V "Elastic
Strain in the Triaxial Cell": "This deformation was determined under static load conditions
substituting a concrete cylinder for a specimen").  The reduction removes it as

    u_s(t) = Δh(t) − [δ_c(F(t)) − δ_c(F_rest)]                                           (C1)

with Δh the head movement from the rest level before the pulse [m], F the deviator force on the
specimen [N] and δ_c the static calibration.  Three forms of δ_c:

``linear``   δ_c = C F                                     (C [m/N])
``seating``  δ_c = C F + δ_s F⁺ / (F⁺ + F_s)               (frame + hyperbolic seating closure)
``table``    linear interpolation in measured (F, δ) pairs, continued beyond the ends with the
             end slopes

A static calibration misses the rate-dependent part of the compliance (the report: "this static
deformation may not be the same as that induced by dynamic loads"); that residual stays in the
reduced strain and is what the error budget of the rig measures.

References
----------
Armstrong & Dunlap (1966) Research Report 99-1, Ch. V "Elastic Strain in the Triaxial Cell".
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from virtual_lab.errors import InputError

from ._keys import KeyedMapping, split_key, unit_factor

MODELS = ("none", "linear", "seating", "table")


@dataclass(frozen=True)
class CellCompliance:
    """Static cell compliance δ_c(F): cell deflection [m] at deviator force F [N].

    model      : ``"none"``, ``"linear"``, ``"seating"`` or ``"table"`` (module docstring)
    compliance : C [m/N] (linear, seating)
    seating    : δ_s, full closure of the seating [m] (seating)
    seating_force : F_s, force at half closure [N] (seating)
    force, deflection : calibration pairs [N], [m] (table; sorted, unique forces)
    rms        : rms residual of the fit to its calibration pairs [m] (0 if not fitted)
    source     : where it came from (file, record, metadata)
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
        if self.model not in MODELS:
            raise InputError("compliance.model", self.model, "one of " + ", ".join(MODELS))
        for name in ("compliance", "seating", "rms"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"compliance.{name}", v, "a finite number >= 0")
        if not (math.isfinite(self.seating_force) and self.seating_force > 0):
            raise InputError("compliance.seating_force", self.seating_force, "a finite number > 0 [N]")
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
        F, d = _unique_pairs(force, deflection)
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
        """JSON-ready summary, units in the keys."""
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
    def from_mapping(cls, mapping: Mapping[str, Any], where: str) -> "CellCompliance":
        """From ``{"model": "linear", "compliance [m/N]": 1e-8}``, ``{"model": "seating", ...}``
        or ``{"force [N]": [...], "deflection [m]": [...]}`` (table, optionally ``fit = "seating"``)."""
        k = KeyedMapping(mapping, where)
        has_table = k.has("force") or k.has("deflection")
        model = k.text("model", "table" if has_table else None, MODELS)
        if model is None:
            raise InputError(f"{where}.model", None, "one of " + ", ".join(MODELS) + " (or force/deflection lists)")
        source = k.text("source", where) or where
        if model == "none":
            out = cls.none()
        elif model == "linear" and not has_table:
            out = cls.linear(k.quantity("compliance", "compliance", 0.0, lo=0.0), source)
        elif model == "seating" and not has_table:
            out = cls.seating_law(k.quantity("compliance", "compliance", 0.0, lo=0.0),
                                  k.quantity("seating", "length", 0.0, lo=0.0),
                                  k.quantity("seating force", "force", 1.0, lo=0.0, lo_open=True), source)
        else:
            F = k.quantities("force", "force")
            d = k.quantities("deflection", "length")
            if F is None or d is None or len(F) != len(d):
                raise InputError(f"{where}.force", None if F is None else len(F),
                                 "lists 'force [N]' and 'deflection [m]' of equal length")
            out = fit_compliance(F, d, model=model, source=source)
        k.check_all_used()
        return out


def _unique_pairs(force, deflection) -> tuple[np.ndarray, np.ndarray]:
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


def fit_compliance(force, deflection, model: str = "seating", source: str = "") -> CellCompliance:
    """Fit a static compliance to calibration pairs (force [N], deflection [m]).

    ``model``: ``"table"`` (interpolate the pairs), ``"linear"`` (least squares through the
    pairs with an offset: δ = δ0 + C F, the offset dropped since only differences matter) or
    ``"seating"`` (δ = δ0 + C F + δ_s F⁺/(F⁺ + F_s), nonlinear least squares; with fewer than
    four distinct forces it falls back to ``linear``).  The rms residual is kept in ``rms``.
    """
    if model not in ("table", "linear", "seating"):
        raise InputError("compliance.model", model, "table, linear or seating")
    F, d = _unique_pairs(force, deflection)
    if model == "table":
        out = CellCompliance.table(F, d, source)
        return out
    if model == "seating" and F.size >= 4:
        fitted = _fit_seating(F, d)
        if fitted is not None:
            C, ds, Fs, d0, rms = fitted
            return CellCompliance("seating", compliance=C, seating=ds, seating_force=Fs, rms=rms,
                                  source=source, pairs=int(F.size))
    X = np.column_stack([np.ones_like(F), F])
    coef, *_ = np.linalg.lstsq(X, d, rcond=None)
    C = max(float(coef[1]), 0.0)
    rms = float(np.sqrt(np.mean((X @ coef - d) ** 2)))
    return CellCompliance("linear", compliance=C, rms=rms, source=source, pairs=int(F.size))


def _fit_seating(F: np.ndarray, d: np.ndarray):
    from scipy.optimize import least_squares

    Fmax = float(np.max(np.abs(F))) or 1.0
    dmax = float(np.ptp(d)) or 1e-9

    def model(p):
        C, ds, lnFs, d0 = p[0] * dmax / Fmax, p[1] * dmax, p[2], p[3] * dmax
        Fs = Fmax * math.exp(lnFs)
        Fp = np.maximum(F, 0.0)
        return d0 + C * F + ds * Fp / (Fp + Fs)

    best = None
    for lnFs0 in (-3.0, -1.5, 0.0):
        res = least_squares(lambda p: (model(p) - d) / dmax, x0=[0.5, 0.5, lnFs0, 0.0],
                            bounds=([0.0, 0.0, -12.0, -10.0], [np.inf, np.inf, 5.0, 10.0]))
        if res.success and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        return None
    p = best.x
    rms = float(np.sqrt(np.mean((model(p) - d) ** 2)))
    return p[0] * dmax / Fmax, p[1] * dmax, Fmax * math.exp(p[2]), p[3] * dmax, rms


# --------------------------------------------------------------------------- files

def read_compliance_table(path: str | Path) -> CellCompliance:
    """A CSV of calibration pairs: header ``force_<unit>,deflection_<unit>`` (N, kN, lb, lbf; m, mm,
    in), one pair a row; interpolated as a table."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("--compliance", str(p), f"a readable UTF-8 CSV file ({exc})") from None
    rows = [r for r in csv.reader(text.splitlines()) if any(c.strip() for c in r)]
    if len(rows) < 3:
        raise InputError(f"{p.name}", len(rows) - 1 if rows else 0,
                         "a header and at least two (force, deflection) rows")
    header = [h.strip() for h in rows[0]]
    cols = {}
    for j, h in enumerate(header):
        name, _, unit = h.rpartition("_")
        if name in ("force", "deflection"):
            dim = "force" if name == "force" else "length"
            cols[name] = (j, unit_factor(unit, dim, f"{p.name}: column {h!r}"))
        else:
            raise InputError(f"{p.name}: column {h!r}", h,
                             "force_<unit> and deflection_<unit> (e.g. force_lbf, deflection_in)")
    if set(cols) != {"force", "deflection"}:
        raise InputError(f"{p.name}: header", header, "the columns force_<unit> and deflection_<unit>")
    F, d = [], []
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise InputError(f"{p.name}: line {i}", len(row), f"{len(header)} cells")
        vals = {}
        for name, (j, f) in cols.items():
            try:
                x = float(row[j])
            except ValueError:
                raise InputError(f"{p.name}: line {i}, column {header[j]!r}", row[j], "a number") from None
            if not math.isfinite(x):
                raise InputError(f"{p.name}: line {i}, column {header[j]!r}", row[j], "a finite number")
            vals[name] = x * f
        F.append(vals["force"])
        d.append(vals["deflection"])
    return fit_compliance(F, d, model="table", source=str(p))


def read_compliance_file(path: str | Path, **record_options) -> CellCompliance:
    """A compliance calibration from a file: a record (``.h5``: a concrete-cylinder calibration
    record, see :func:`compliance_from_record`), a CSV of pairs (:func:`read_compliance_table`), or a
    TOML/JSON table (:meth:`CellCompliance.from_mapping`)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        from virtual_lab.records import read_record

        return compliance_from_record(read_record(p), source=str(p), **record_options)
    if suffix == ".csv":
        return read_compliance_table(p)
    if suffix in (".toml", ".json"):
        try:
            text = p.read_text(encoding="utf-8")
            doc = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
            raise InputError("--compliance", str(p), f"a readable {suffix[1:].upper()} file ({exc})") from None
        return CellCompliance.from_mapping(doc, p.name)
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
    from .pipeline import reduce_record

    if use not in ("peaks", "branch"):
        raise InputError("use", use, "peaks or branch")
    from .config import ReductionConfig

    cfg = (config or ReductionConfig()).replace(compliance=CellCompliance.none())
    red = reduce_record(record, cfg)
    good = red.cycles[red.cycles["reduced"]]
    if good.empty:
        raise InputError("compliance record", source, "a calibration record with at least one reducible cycle")
    E = cylinder_modulus
    if E is None:
        md = record.start.metadata
        for key, value in md.items():
            if split_key(key)[0] == "cylinder modulus":
                E = KeyedMapping({key: value}, "metadata").quantity("cylinder modulus", "pressure",
                                                                   lo=0.0, lo_open=True)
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
