"""Moduli against the stress state: Eq 1.1 (K1, K2, K3), the universal model (k1, k2, k3),
the AASHTO T 307 sequence summary.

Eq 1.1 in a triaxial test (report 99-1, p. 1).  With σ_z = σ1 and σ_r = σ_θ = σ3,

    ε_z = (σ1 − 2 K1 σ3) / (K2 + 2 K3 σ3)                                               (F1)

is a secant law from the stress-free state.  At constant σ3 a deviator q = σ1 − σ3 adds

    Δε_z = q / (K2 + 2 K3 σ3),   so   M(σ3) = q / Δε_z = K2 + 2 K3 σ3                     (F2)

the modulus of deformation of Figure 1.1 (and of M_z in Figure 5.18): linear in σ3, it
identifies K2 (intercept) and K3 (half the slope) from the moduli at two or more confining
pressures (the 30 → 5 psi step-down), by linear least squares.  K1 does not enter Δε_z: it
sits in the strain of the hydrostatic state, ε_z(q = 0) = σ3 (1 − 2 K1) / M(σ3), which the
dynamic traces (strain from the rest level) cannot see.  It is identifiable only from the
change of the specimen's height between confining pressures at rest (dial readings):

    ε_p(σ3) = ε_0 + (1 − 2 K1) σ3 / M(σ3)                                                 (F3)

(ε_0 an unknown reference), linear in (ε_0, 1 − 2 K1) once K2, K3 are known; it needs dial
readings at two or more σ3 and assumes the rest-state strain changes with σ3 only (any
permanent strain accrued during the stabilising repetitions biases K1).  Otherwise K1 is
reported as not identifiable.  The modulus fitted is the secant modulus of the loading
branch (``eq11_modulus``; Eq 1.1 is a secant law) or the resilient one.

The M_z column of the cycles (Table V.2's σ1/ε form) is σ1_peak / ε_peak: with ε from the
hydrostatic state it equals M(σ3) (1 + σ3/q); it reduces to M(σ3) only for strains from the
stress-free state with K1 = 0.

Universal model (NCHRP 1-28A, Witczak & Uzan):

    M_r = k1 p_a (θ / p_a)^k2 (τ_oct / p_a + 1)^k3,   p_a = 101.325 kPa                     (F4)
    ln(M_r / p_a) = ln k1 + k2 ln(θ / p_a) + k3 ln(τ_oct / p_a + 1)

fitted in the log form by ``scipy.optimize.least_squares`` (linear in ln k1, k2, k3; started
from the linear solution, which is taken as it is, without scipy.optimize, when least_squares's
first convergence test already passes: ``_least_squares_stops_at_start``).  A stress that
varies by less than 2 % of its mean (one deviator level: τ_oct constant; one bulk stress)
makes its exponent not identifiable, and so do two log regressors correlated beyond 0.9999
(k3 then): it is fixed at 0 and said so.

AASHTO T 307 (2007) section 10.3: for each loading sequence the resilient modulus, the
stresses and the strain are the means of the last five cycles; cycles carry the label
``"sequence N"`` (sequence 0 is the conditioning).

References
----------
Report 99-1 (1966) Eq 1.1, Figure 1.1, Figure 5.18, Table V.2; NCHRP Project 1-28A (2004),
Harmonized test methods for laboratory determination of resilient modulus, Eq (1);
AASHTO T 307-99 (2007), sections 8 and 10.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .config import PA

SEQUENCE = re.compile(r"^\s*sequence\s+(\d+)\b", re.I)
SPREAD = 0.02  # a stress varying by less than 2 % of its mean does not identify its exponent
COLLINEAR = 0.9999  # |correlation| of the two log regressors above which k3 is not identifiable
#: ``scipy.optimize.least_squares``'s default gradient tolerance (``gtol``), and the scipy
#: releases whose finite-difference Jacobian ``_least_squares_stops_at_start`` reproduces
GTOL = 1e-8
LSQ_CHECKED_SCIPY = ("1.17",)


@dataclass(frozen=True)
class HypothesisFit:
    """Fit of Eq 1.1 to the moduli at the confining-pressure levels.

    K1 [-] (None: not identifiable), K2 [Pa], K3 [-]; ``levels`` used; ``rms`` residual of
    M(σ3) [Pa]; ``modulus`` which modulus was fitted; ``notes``."""

    K1: float | None
    K2: float | None
    K3: float | None
    levels: int
    rms: float | None
    modulus: str
    notes: tuple[str, ...] = ()

    def describe(self) -> dict:
        return {"K1 [-]": self.K1, "K2 [Pa]": self.K2, "K3 [-]": self.K3, "levels": self.levels,
                "rms [Pa]": self.rms, "modulus": self.modulus, "notes": list(self.notes)}


@dataclass(frozen=True)
class UniversalFit:
    """Fit of Eq F4: k1 [-], k2 [-], k3 [-] (None: not identifiable, fixed at 0), n points,
    rms of the log residual [-], R² of ln M_r [-], notes."""

    k1: float | None
    k2: float | None
    k3: float | None
    points: int
    rms_log: float | None
    r2: float | None
    notes: tuple[str, ...] = ()

    def describe(self) -> dict:
        return {"k1 [-]": self.k1, "k2 [-]": self.k2, "k3 [-]": self.k3, "points": self.points,
                "rms log residual [-]": self.rms_log, "R2 [-]": self.r2, "p_a [Pa]": PA, "notes": list(self.notes)}

    def predict(self, theta, tau) -> np.ndarray:
        """M_r [Pa] of Eq F4 at θ, τ_oct [Pa]."""
        k2 = self.k2 or 0.0
        k3 = self.k3 or 0.0
        return self.k1 * PA * (np.asarray(theta) / PA) ** k2 * (np.asarray(tau) / PA + 1.0) ** k3


def sigma3_levels(sigma3: np.ndarray, tolerance: float) -> np.ndarray:
    """Group confining pressures [Pa] into levels: sorted values closer than ``tolerance``
    (relative) or 50 Pa belong together. Returns the level index of each value (-1 for NaN)."""
    s = np.asarray(sigma3, dtype=float)
    out = np.full(s.size, -1, dtype=np.int64)
    ok = np.flatnonzero(np.isfinite(s))
    if ok.size == 0:
        return out
    order = ok[np.argsort(s[ok], kind="stable")]
    level = 0
    ref = s[order[0]]
    for i in order:
        if abs(s[i] - ref) > max(50.0, tolerance * abs(ref)):
            level += 1
            ref = s[i]
        out[i] = level
    return out


def modulus_levels(cycles: pd.DataFrame, tolerance: float) -> pd.DataFrame:
    """Moduli against σ3: one row per confining-pressure level of the reduced cycles (means)."""
    cols = ["sigma3 [Pa]", "cycles", "deviator cyclic [Pa]", "resilient strain [-]", "resilient modulus [Pa]",
            "secant modulus [Pa]", "M_z [Pa]", "permanent strain [-]"]
    good = cycles[cycles["reduced"]] if not cycles.empty else cycles
    if good.empty:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in cols})
    lev = sigma3_levels(good["sigma3 [Pa]"].to_numpy(), tolerance)
    rows = []
    for k in np.unique(lev[lev >= 0]):
        g = good[lev == k]
        row = {"sigma3 [Pa]": float(g["sigma3 [Pa]"].mean()), "cycles": int(len(g))}
        for c in cols[2:]:
            v = g[c].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            row[c] = float(v.mean()) if v.size else math.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=cols)


def fit_hypothesis(levels: pd.DataFrame, modulus: str = "secant") -> HypothesisFit:
    """Eq F2 (K2, K3) by linear least squares over the levels and Eq F3 (K1) from the levels'
    permanent strains (dial readings) when available."""
    col = "secant modulus [Pa]" if modulus == "secant" else "resilient modulus [Pa]"
    notes = []
    if levels.empty:
        return HypothesisFit(None, None, None, 0, None, modulus, ("no reduced cycles",))
    s3 = levels["sigma3 [Pa]"].to_numpy(dtype=float)
    M = levels[col].to_numpy(dtype=float)
    ok = np.isfinite(s3) & np.isfinite(M)
    s3, M = s3[ok], M[ok]
    if s3.size < 2:
        return HypothesisFit(None, None, None, int(s3.size), None, modulus,
                             ("K2, K3 need moduli at two or more confining pressures",))
    X = np.column_stack([np.ones_like(s3), 2.0 * s3])
    (K2, K3), *_ = np.linalg.lstsq(X, M, rcond=None)
    rms = float(np.sqrt(np.mean((X @ np.array([K2, K3]) - M) ** 2)))
    if s3.size == 2:
        notes.append("two levels: K2, K3 determined exactly (no residual to judge the fit)")
    K1 = None
    eps_p = levels["permanent strain [-]"].to_numpy(dtype=float)[ok]
    Mfit = K2 + 2.0 * K3 * s3
    good = np.isfinite(eps_p) & (Mfit > 0)
    if good.sum() >= 2 and np.ptp(s3[good] / Mfit[good]) > 0:
        A = np.column_stack([np.ones(int(good.sum())), s3[good] / Mfit[good]])
        (e0, b), *_ = np.linalg.lstsq(A, eps_p[good], rcond=None)
        K1 = float((1.0 - b) / 2.0)
        notes.append("K1 from the dial heights at rest at each confining pressure (Eq F3); biased by any "
                     "permanent strain accrued between the levels")
    else:
        notes.append("K1 not identifiable: the dynamic strain from rest does not depend on it; it needs dial "
                     "readings at rest at two or more confining pressures")
    return HypothesisFit(K1, float(K2), float(K3), int(s3.size), rms, modulus, tuple(notes))


def preload() -> None:
    """Import what the fits import on first use: scipy's package (the check of
    :func:`_least_squares_stops_at_start`; scipy.optimize only when that check cannot decide)."""
    import scipy  # noqa: F401


def _least_squares_stops_at_start(X: np.ndarray, y: np.ndarray, p0: np.ndarray, lm: bool) -> bool:
    """True when ``least_squares(lambda p: X @ p - y, p0, method="lm" if lm else "trf")`` (default
    tolerances) returns ``p0`` itself, decided without importing scipy.optimize (0.1–0.2 s of CPU
    in every run's report: issue 11, start-up).

    Both methods test the gradient before their first step, on the Jacobian estimated by
    forward differences (scipy's ``approx_derivative``, "2-point": ``h = √eps · sign(x) ·
    max(1, |x|)``, column j from ``x + h_j e_j``, divided by ``(x_j + h_j) − x_j``), and stop with
    ``x`` unchanged when it passes: MINPACK's ``lmder`` ("lm") when
    ``max_j |J_jᵀ f| / (‖J_j‖ ‖f‖) ≤ gtol`` (``gnorm``, info 4; 0 when f = 0; zero columns
    skipped), ``trf`` when ``‖Jᵀ f‖_∞ < gtol``.  Here J is computed the same way (bit for bit
    the Jacobian least_squares reports, checked in tests/unit/reduction/test_universal_fast.py)
    and the test is passed with a margin of a factor 2 for the rounding of MINPACK's QR-based
    ``gnorm``; anything else (a larger gradient, a non-finite value, a scipy release not in
    ``LSQ_CHECKED_SCIPY``) returns False and least_squares runs.
    """
    import scipy  # the package only (numba has imported it already in a run)

    if ".".join(scipy.__version__.split(".")[:2]) not in LSQ_CHECKED_SCIPY:
        return False
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y)) and np.all(np.isfinite(p0))):
        return False
    f = X @ p0 - y
    sign = (p0 >= 0).astype(float) * 2 - 1
    rstep = np.finfo(float).eps ** 0.5
    h = rstep * sign * np.maximum(1.0, np.abs(p0))
    h = np.where((p0 + h) - p0 == 0, rstep * sign * np.maximum(1.0, np.abs(p0)), h)
    J = np.empty(X.shape)
    for j in range(p0.size):
        x1 = p0.copy()
        x1[j] = p0[j] + h[j]
        J[:, j] = (X @ x1 - y - f) / (x1[j] - p0[j])
    if not np.all(np.isfinite(J)):
        return False
    g = J.T @ f
    if not lm:
        return bool(np.max(np.abs(g)) < 0.5 * GTOL)
    fnorm = float(np.sqrt(np.sum(f * f)))
    if fnorm == 0.0:
        return True
    norms = np.sqrt(np.sum(J * J, axis=0))
    cols = norms > 0
    return bool(np.max(np.abs(g[cols]) / (norms[cols] * fnorm), initial=0.0) <= 0.5 * GTOL)


def fit_universal(cycles: pd.DataFrame) -> UniversalFit:
    """Eq F4 over the reduced cycles with a finite resilient modulus (``least_squares`` is run,
    and scipy.optimize imported, only when ``_least_squares_stops_at_start`` cannot show that it
    would return the linear solution unchanged)."""
    need = ["resilient modulus [Pa]", "bulk stress [Pa]", "octahedral shear stress [Pa]"]
    good = cycles[cycles["reduced"]] if not cycles.empty else cycles
    if good.empty:
        return UniversalFit(None, None, None, 0, None, None, ("no reduced cycles",))
    Mr, th, tau = (good[c].to_numpy(dtype=float) for c in need)
    ok = np.isfinite(Mr) & (Mr > 0) & np.isfinite(th) & (th > 0) & np.isfinite(tau) & (tau >= 0)
    Mr, th, tau = Mr[ok], th[ok], tau[ok]
    n = int(Mr.size)
    if n < 1:
        return UniversalFit(None, None, None, 0, None, None, ("no cycle with a resilient modulus",))
    y = np.log(Mr / PA)
    cols = {"k2": np.log(th / PA), "k3": np.log(tau / PA + 1.0)}
    stress = {"k2": th, "k3": tau}
    notes = []
    free = []
    for name, x in cols.items():
        s = stress[name]
        if np.ptp(s) < SPREAD * max(float(np.mean(s)), 1e-300):
            what = "the bulk stress" if name == "k2" else "the octahedral shear stress"
            notes.append(f"{name} not identifiable: {what} does not vary (spread < {100 * SPREAD:g} %); fixed at 0")
        else:
            free.append(name)
    if len(free) == 2 and abs(np.corrcoef(cols["k2"], cols["k3"])[0, 1]) > COLLINEAR:
        # θ and τ_oct move together (one σ3 with varying deviator, proportional paths): keep k2
        notes.append("k3 not identifiable: ln(θ/p_a) and ln(τ_oct/p_a + 1) are collinear; fixed at 0")
        free = ["k2"]
    X = np.column_stack([np.ones(n)] + [cols[c] for c in free])
    if n < X.shape[1]:
        return UniversalFit(None, None, None, n, None, None, (f"{n} points for {X.shape[1]} parameters",))
    p0, *_ = np.linalg.lstsq(X, y, rcond=None)
    lm = n > X.shape[1]
    if _least_squares_stops_at_start(X, y, p0, lm):
        p = p0  # what least_squares returns from here (its first convergence test passes)
    else:
        from scipy.optimize import least_squares

        p = least_squares(lambda p: X @ p - y, p0, method="lm" if lm else "trf").x
    fitted = dict(zip(["lnk1"] + free, p.tolist()))
    resid = X @ p - y
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss if ss > 0 else None
    return UniversalFit(float(math.exp(fitted["lnk1"])), fitted.get("k2"), fitted.get("k3"), n,
                        float(np.sqrt(np.mean(resid**2))), r2, tuple(notes))


def t307_summary(cycles: pd.DataFrame, last: int = 5) -> pd.DataFrame:
    """AASHTO T 307: per labelled sequence, the means of its last ``last`` reduced cycles (and
    the mean of their reading-resolution bounds on M_r)."""
    cols = ["sequence", "label", "cycles", "sigma3 [Pa]", "deviator cyclic [Pa]", "deviator rest [Pa]",
            "deviator peak [Pa]", "resilient strain [-]", "resilient modulus [Pa]", "resilient modulus std [Pa]",
            "resilient modulus resolution [-]"]
    if cycles.empty:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in cols})
    seq = cycles["label"].map(lambda s: int(m[1]) if (m := SEQUENCE.match(s or "")) else -1)
    rows = []
    for k in sorted(set(seq[seq >= 0])):
        g = cycles[(seq == k) & cycles["reduced"]].tail(last)
        row = {"sequence": int(k), "label": str(cycles.loc[seq == k, "label"].iloc[-1]), "cycles": int(len(g))}
        for c in cols[3:9]:
            v = g[c].to_numpy(dtype=float) if len(g) else np.zeros(0)
            v = v[np.isfinite(v)]
            row[c] = float(v.mean()) if v.size else math.nan
        v = g["resilient modulus [Pa]"].to_numpy(dtype=float) if len(g) else np.zeros(0)
        v = v[np.isfinite(v)]
        row["resilient modulus std [Pa]"] = float(v.std(ddof=1)) if v.size > 1 else math.nan
        # the mean of the cycles' worst-case resolution bounds bounds the mean's (errors of one
        # sequence's cycles can be alike: the same levels read on the same grid)
        b = g["resilient modulus resolution [-]"].to_numpy(dtype=float) if (
            len(g) and "resilient modulus resolution [-]" in g) else np.zeros(0)
        row["resilient modulus resolution [-]"] = float(b.mean()) if b.size else math.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=cols)
