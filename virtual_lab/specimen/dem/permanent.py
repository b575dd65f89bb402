"""Permanent strain against the number of load cycles, fitted on the DEM specimen's own cycles
and measured on later ones (issue 14, item 4: what an elastic surrogate does not carry;
docs/dem.md "Permanent strain on unrecorded cycles").  Not yet applied on the rig.

Two laws of the pavement literature (:data:`FORMS`), ε_p the permanent axial strain after N
load cycles:

``tseng-lytton``  ε_p = ε0 exp(−(ρ/N)^β)  (Tseng & Lytton 1989, "Prediction of permanent
                  deformation in flexible pavement materials", ASTM STP 1016, 154–172): it
                  saturates at ε0; ρ [cycles] the scale, β the shape
``power``         ε_p = a N^b  (Monismith, Ogawa & Freeme 1975, TRR 537, 1–17; the rig's
                  ``permanent model=power`` step): it does not saturate

:func:`fit_permanent` fits one on the first cycles and gives its error on the others (the
largest and the RMS |law − DEM|, relative to the largest |DEM| among them), as the surrogates'
:func:`~.surrogate.errors` do for stresses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InputError

FORMS = ("tseng-lytton", "power")


def tseng_lytton(n, eps0: float, rho: float, beta: float) -> np.ndarray:
    """ε_p = ε0 exp(−(ρ/N)^β) at the cycles ``n`` (> 0)."""
    n = np.asarray(n, float)
    with np.errstate(over="ignore"):
        return eps0 * np.exp(-((rho / n) ** beta))


def power_law(n, a: float, b: float) -> np.ndarray:
    """ε_p = a N^b at the cycles ``n`` (> 0)."""
    return a * np.asarray(n, float) ** b


@dataclass(frozen=True)
class PermanentFit:
    """``form`` (:data:`FORMS`) with ``params`` (ε0, ρ, β or a, b) fitted on cycles 1..``fit_cycles``
    of the samples; ``held_out`` its error on the later ones (empty when none was held out)."""

    form: str
    params: tuple
    fit_cycles: int
    rms: float
    held_out: dict

    def predict(self, n) -> np.ndarray:
        return (tseng_lytton if self.form == "tseng-lytton" else power_law)(n, *self.params)

    def to_dict(self) -> dict:
        names = ("eps0", "rho", "beta") if self.form == "tseng-lytton" else ("a", "b")
        return {"form": self.form, **dict(zip(names, self.params)), "fit_cycles": self.fit_cycles,
                "fit rms": self.rms, "held_out_error": dict(self.held_out),
                "error measure": "largest |law - DEM| of the permanent strain over the later cycles, relative to "
                                 "the largest |DEM| among them"}


def _samples(cycles, permanent):
    n = np.asarray(cycles, float).ravel()
    e = np.asarray(permanent, float).ravel()
    if n.size != e.size or n.size == 0:
        raise InputError("permanent", f"{n.size} cycles and {e.size} strains", "one strain per cycle number")
    if not (np.all(np.isfinite(n)) and np.all(np.isfinite(e))):
        raise InputError("permanent", "non-finite", "finite cycle numbers and strains")
    if np.any(n < 1) or np.any(np.diff(n) <= 0):
        raise InputError("cycles", n.tolist()[:5], "increasing cycle numbers >= 1")
    return n, e


def _error(pred, e) -> dict:
    w = max(float(np.max(np.abs(e))), 1e-300)
    r = (pred - e) / w
    return {"cycles": int(e.size), "max": float(np.max(np.abs(r))), "rms": float(np.sqrt(np.mean(r**2)))}


def _fit_tseng_lytton(n, e):
    """ε0 is linear given (ρ, β): a grid over log ρ and β with ε0 in closed form, then refined
    together (bounded least squares; deterministic)."""
    from scipy.optimize import least_squares

    scale = max(float(np.max(np.abs(e))), 1e-300)
    y = e / scale

    def eps0_of(rho, beta):
        g = tseng_lytton(n, 1.0, rho, beta)
        gg = float(g @ g)
        return float(g @ y) / gg if gg > 0 else 0.0

    best = None
    for log_rho in np.linspace(math.log(1e-2), math.log(1e4), 61):
        for beta in np.linspace(0.05, 3.0, 60):
            rho = math.exp(log_rho)
            e0 = eps0_of(rho, beta)
            cost = float(np.sum((tseng_lytton(n, e0, rho, beta) - y) ** 2))
            if best is None or cost < best[0]:
                best = (cost, e0, log_rho, beta)
    _, e0, log_rho, beta = best

    def residual(x):
        return tseng_lytton(n, x[0], math.exp(x[1]), x[2]) - y

    lo, hi = [-np.inf, math.log(1e-6), 1e-3], [np.inf, math.log(1e8), 10.0]
    sol = least_squares(residual, [e0, log_rho, beta], bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14,
                        max_nfev=4000)
    return float(sol.x[0] * scale), float(math.exp(sol.x[1])), float(sol.x[2])


def _fit_power(n, e):
    from scipy.optimize import least_squares

    scale = max(float(np.max(np.abs(e))), 1e-300)
    y = e / scale
    pos = y > 0
    if np.count_nonzero(pos) >= 2:
        b0, la0 = np.polyfit(np.log(n[pos]), np.log(y[pos]), 1)
    else:
        b0, la0 = 0.5, math.log(max(float(np.mean(np.abs(y))), 1e-12))
    sol = least_squares(lambda x: power_law(n, x[0], x[1]) - y, [math.exp(la0), float(b0)],
                        xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=4000)
    return float(sol.x[0] * scale), float(sol.x[1])


def fit_permanent(cycles, permanent, fit_cycles: int, form: str = FORMS[0]) -> PermanentFit:
    """The law ``form`` fitted on the samples of the first ``fit_cycles`` cycle numbers of
    ``cycles`` (the permanent strains ``permanent`` after them), its error on the rest."""
    if form not in FORMS:
        raise InputError("form", form, "one of " + ", ".join(FORMS))
    n, e = _samples(cycles, permanent)
    need = 3 if form == "tseng-lytton" else 2
    if isinstance(fit_cycles, bool) or not isinstance(fit_cycles, (int, np.integer)) or not need <= fit_cycles <= n.size:
        raise InputError("fit_cycles", fit_cycles, f"an integer {need} <= K <= {n.size} (the cycles given)")
    nf, ef = n[:fit_cycles], e[:fit_cycles]
    params = _fit_tseng_lytton(nf, ef) if form == "tseng-lytton" else _fit_power(nf, ef)
    fit = PermanentFit(form, params, int(fit_cycles), 0.0, {})
    rms = _error(fit.predict(nf), ef)["rms"]
    held = _error(fit.predict(n[fit_cycles:]), e[fit_cycles:]) if fit_cycles < n.size else {}
    if not all(math.isfinite(p) for p in params):  # never a NaN out: the fit did not converge
        raise InputError("permanent", "no finite fit", f"strains a {form} law can be fitted on")
    return PermanentFit(form, params, int(fit_cycles), rms, held)
