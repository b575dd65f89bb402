"""Specimen height, volume, section, unit weight and saturation from the dial and burette readings.

With H0, D0 the initial height and diameter (``Start.specimen``), V0 = (π D0²/4) H0:

    ΔV = (W − W_0) + (A_r − A_0)      volume expelled: water + air on the burettes, less the
                                      zero reading (the reading at repetition 0, if any)      (V1)
    V  = V0 − ΔV,   H = dial height,   A = V / H                                             (V2)
    ε_p = (H0 − H) / H0                permanent (accumulated) axial strain                   (V3)
    ε_v = ΔV / V0                      volumetric strain                                      (V4)
    V_s = M_d / (Gs ρ_w),   e = V / V_s − 1                                                   (V5)
    γ_d = M_d g / V,   w = w0 − ρ_w (W − W_0) / M_d,   γ = M_d (1 + w) g / V                   (V6)
    S  = (w M_d / ρ_w) / (V − V_s)                                                            (V7)

Between readings (and for a recorded cycle) H and ΔV are interpolated linearly in the
repetition number; before the first reading the initial state (repetition 0: H0, ΔV = 0)
is the other end; after the last reading its values are held.  A reading at the same
repetition as a cycle is used as it is (the rig reads right after the recorded cycle).

References
----------
Report 99-1, Ch. IV "Repetitive Testing Procedures" ("Knowing the volume of the specimen, its
unit weight and degree of saturation could be plotted throughout its life"), Fig 4.5 (volume
change device), Gs = 2.653 (Ch. IV, Tex-201-F).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from virtual_lab.errors import InputError


@dataclass(frozen=True)
class SpecimenBasis:
    """Initial geometry and the solids: H0 [m], D0 [m], V0 [m^3], A0 [m^2]; dry mass [kg] (or
    None), Gs [-], initial water content [-] (or None), ρ_w [kg/m^3], g [m/s^2]."""

    height: float
    diameter: float
    dry_mass: float | None
    specific_gravity: float
    water_content: float | None
    water_density: float
    gravity: float

    @property
    def area(self) -> float:
        return math.pi * self.diameter**2 / 4.0

    @property
    def volume(self) -> float:
        return self.area * self.height


@dataclass(frozen=True)
class StateTable:
    """Heights and volume changes known at repetitions, for interpolation to any repetition."""

    reps_h: np.ndarray
    heights: np.ndarray
    reps_v: np.ndarray
    dvolumes: np.ndarray
    exact: dict[tuple[int, str], tuple[float, float]]  # (repetition, label) -> (H, ΔV) of a complete reading
    exact_rep: dict[int, tuple[float, float]]
    read_reps: frozenset = frozenset()  # repetitions with a reading, complete or not

    def at(self, repetition: int, label: str = "") -> tuple[float, float, str]:
        """(H [m], ΔV [m^3], how) at a repetition: how = "reading", "interpolated", "held" or
        "initial"; where the reading at this repetition lacks the dial or the burettes (NaN: not
        read), how says where the height and the volume came from instead, e.g. "reading at
        repetition 650 without a dial value: height interpolated between the dial readings at
        repetitions 325 and 1300, volume from the reading"."""
        hit = self.exact.get((repetition, label)) or self.exact_rep.get(repetition)
        if hit is not None:
            return hit[0], hit[1], "reading"
        H = float(np.interp(repetition, self.reps_h, self.heights))
        dV = float(np.interp(repetition, self.reps_v, self.dvolumes))
        last = max(self.reps_h[-1], self.reps_v[-1])
        if repetition in self.read_reps:
            how = (f"reading at repetition {repetition} without a "
                   + ("dial value" if repetition not in self.reps_h else "burette value")
                   + f": height {_source(self.reps_h, repetition, 'dial')}, "
                   f"volume {_source(self.reps_v, repetition, 'burette')}")
        elif self.reps_h.size == 1 and self.reps_v.size == 1:
            how = "initial"
        elif repetition > last:
            how = "held"
        else:
            how = "interpolated"
        return H, dV, how


def _source(reps: np.ndarray, repetition: int, kind: str) -> str:
    """Where a quantity known at the repetitions ``reps`` (0: the initial state) comes from at
    ``repetition``: its reading, held from the last one, or interpolated between two."""
    if repetition in reps:
        return "from the reading" if repetition else "initial"
    if repetition > reps[-1]:
        return f"held from the {kind} reading at repetition {int(reps[-1])}"
    i = int(np.searchsorted(reps, repetition))
    lo, hi = int(reps[i - 1]), int(reps[i])
    low = "the initial state" if lo == 0 else f"the {kind} reading at repetition {lo}"
    return f"interpolated between {low} and the {kind} reading at repetition {hi}"


def _col(readings, name) -> np.ndarray:
    return np.array([np.nan if getattr(r, name) is None else getattr(r, name) for r in readings], dtype=float)


def history(readings, basis: SpecimenBasis) -> tuple[pd.DataFrame, StateTable]:
    """The readings reduced (Eqs V1–V7): one row per reading; and the interpolation table."""
    n = len(readings)
    rep = np.array([r.repetition for r in readings], dtype=np.int64)
    water = _col(readings, "burette_water")
    air = _col(readings, "burette_air")
    dial = _col(readings, "dial_height")
    H0, V0 = basis.height, basis.volume
    zero = [i for i, r in enumerate(readings) if r.repetition == 0]
    w_zero = water[zero[0]] if zero and np.isfinite(water[zero[0]]) else 0.0
    a_zero = air[zero[0]] if zero and np.isfinite(air[zero[0]]) else 0.0
    for i in range(n):
        if np.isfinite(dial[i]) and not 0.5 * H0 <= dial[i] <= 1.5 * H0:
            raise InputError(f"readings[{i}].dial_height", float(dial[i]),
                             f"a height within 50 % of the initial height {H0:.6g} m (inconsistent units?)")
    d_water = water - w_zero
    d_air = np.where(np.isfinite(air), air - a_zero, 0.0)
    dV = d_water + d_air
    for i in range(n):
        if np.isfinite(dV[i]) and abs(dV[i]) >= 0.5 * V0:
            raise InputError(f"readings[{i}].burette_water", float(water[i]),
                             f"a volume change below half the specimen volume {V0:.6g} m^3 (inconsistent units?)")
    # interpolation table (repetition 0 = the initial state unless a reading says otherwise)
    def series(values):
        ok = np.isfinite(values)
        reps = rep[ok]
        vals = values[ok]
        last: dict[int, float] = {}
        for r_, v_ in zip(reps.tolist(), vals.tolist()):
            last[r_] = v_
        return last

    hs = series(dial)
    vs = series(dV)
    hs.setdefault(0, H0)
    vs.setdefault(0, 0.0)
    rh = np.array(sorted(hs), dtype=float)
    rv = np.array(sorted(vs), dtype=float)
    exact, exact_rep = {}, {}
    for i, r in enumerate(readings):
        if np.isfinite(dial[i]) and np.isfinite(dV[i]):
            exact[(r.repetition, r.label)] = (float(dial[i]), float(dV[i]))
            exact_rep[r.repetition] = (float(dial[i]), float(dV[i]))
    table = StateTable(rh, np.array([hs[int(k)] for k in rh]), rv, np.array([vs[int(k)] for k in rv]),
                       exact, exact_rep, frozenset(int(x) for x in rep.tolist()))
    # the frame: heights / volumes filled in by interpolation where one of them was not read
    H = np.array([dial[i] if np.isfinite(dial[i]) else table.at(int(rep[i]))[0] for i in range(n)])
    dVf = np.array([dV[i] if np.isfinite(dV[i]) else table.at(int(rep[i]))[1] for i in range(n)])
    V = V0 - dVf
    frame = pd.DataFrame({
        "repetition": rep,
        "label": [r.label for r in readings],
        "dial height [m]": dial,
        "burette water [m^3]": water,
        "burette air [m^3]": air,
        "height [m]": H,
        "volume change [m^3]": dVf,
        "volume [m^3]": V,
        "area [m^2]": V / H if n else np.zeros(0),
        "permanent strain [-]": (H0 - H) / H0,
        "volumetric strain [-]": dVf / V0,
    })
    frame = pd.concat([frame, material_columns(V, d_water, basis)], axis=1)
    return frame, table


def material_columns(V: np.ndarray, water_out: np.ndarray, basis: SpecimenBasis) -> pd.DataFrame:
    """Eqs V5–V7 for volumes V [m^3] and water expelled [m^3]; NaN where the dry mass or the
    water content is not known (the result's notes say which)."""
    n = V.size
    nan = np.full(n, np.nan)
    Md = basis.dry_mass
    if Md is None:
        return pd.DataFrame({"dry unit weight [N/m^3]": nan, "unit weight [N/m^3]": nan, "void ratio [-]": nan,
                             "water content [-]": nan, "degree of saturation [-]": nan})
    rho_w, g = basis.water_density, basis.gravity
    Vs = Md / (basis.specific_gravity * rho_w)
    out = {"dry unit weight [N/m^3]": Md * g / V, "void ratio [-]": V / Vs - 1.0}
    if basis.water_content is None:
        out.update({"unit weight [N/m^3]": nan, "water content [-]": nan, "degree of saturation [-]": nan})
    else:
        w = basis.water_content - rho_w * np.where(np.isfinite(water_out), water_out, 0.0) / Md
        out.update({"unit weight [N/m^3]": Md * (1.0 + w) * g / V, "water content [-]": w,
                    "degree of saturation [-]": (w * Md / rho_w) / (V - Vs)})
    cols = ["dry unit weight [N/m^3]", "unit weight [N/m^3]", "void ratio [-]", "water content [-]",
            "degree of saturation [-]"]
    return pd.DataFrame({c: out[c] for c in cols})


def failure(frame: pd.DataFrame, criterion: float) -> dict:
    """Arbitrary failure (report 99-1 Ch. IV: 5 percent strain): the first repetition at which
    the permanent strain of the readings reaches ``criterion``, interpolated linearly between
    the reading before (or the initial state) and the first one at or above it."""
    out = {"criterion [-]": criterion, "failed": False, "repetition": None, "max permanent strain [-]": None}
    if frame.empty:
        return out
    eps = frame["permanent strain [-]"].to_numpy()
    reps = frame["repetition"].to_numpy().astype(float)
    ok = np.isfinite(eps)
    if not ok.any():
        return out
    eps, reps = eps[ok], reps[ok]
    order = np.argsort(reps, kind="stable")
    eps, reps = eps[order], reps[order]
    out["max permanent strain [-]"] = float(np.max(eps))
    hit = np.flatnonzero(eps >= criterion)
    if hit.size:
        i = int(hit[0])
        r0, e0 = (reps[i - 1], eps[i - 1]) if i > 0 else (0.0, 0.0)
        r1, e1 = reps[i], eps[i]
        r = r1 if e1 == e0 else r0 + (criterion - e0) / (e1 - e0) * (r1 - r0)
        out["failed"] = True
        out["repetition"] = float(min(max(r, r0), r1))
    return out
