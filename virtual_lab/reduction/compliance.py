"""Cell compliance from calibration pairs: the fits of a static compliance δ_c(F).

A static calibration of the cell (report 99-1, Ch. V "Elastic Strain in the Triaxial Cell": "This
deformation was determined under static load conditions substituting a concrete cylinder for a
specimen") gives pairs of deviator force F [N] and cell deflection δ [m].  :func:`fit_compliance`
turns them into a :class:`virtual_lab.records.CellCompliance` (``table``, ``linear`` or
``seating``, see :mod:`virtual_lab.records.cell`); :func:`read_compliance_table` reads the pairs
from a CSV file.  Fitting from a calibration *record* is one level up
(:mod:`.calibration_record`), since it runs the reduction pipeline.

References
----------
Armstrong & Dunlap (1966) Research Report 99-1, Ch. V "Elastic Strain in the Triaxial Cell".
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from virtual_lab.errors import InputError
from virtual_lab.records import CellCompliance, calibration_pairs
from virtual_lab.records.keyed import unit_factor


def fit_compliance(force, deflection, model: str = "seating", source: str = "") -> CellCompliance:
    """Fit a static compliance to calibration pairs (force [N], deflection [m]).

    ``model``: ``"table"`` (interpolate the pairs), ``"linear"`` (least squares through the
    pairs with an offset: δ = δ0 + C F, the offset dropped since only differences matter) or
    ``"seating"`` (δ = δ0 + C F + δ_s F⁺/(F⁺ + F_s), nonlinear least squares; with fewer than
    four distinct forces it falls back to ``linear``).  The rms residual is kept in ``rms``.
    """
    if model not in ("table", "linear", "seating"):
        raise InputError("compliance.model", model, "table, linear or seating")
    F, d = calibration_pairs(force, deflection)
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
        text = p.read_text(encoding="utf-8-sig")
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
