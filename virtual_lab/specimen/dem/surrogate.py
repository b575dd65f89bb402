"""A surrogate of the DEM specimen: the deformation hypothesis (report 99-1, Eq 1.1) calibrated on
the DEM specimen's own responses (issue 14, item 4).

The hypothesis ε_z = [σ_z − K1 (σ_r + σ_θ)] / [K2 + K3 (σ_r + σ_θ)] (and its cyclic
interchanges) gives, for a triaxial point (σ1 = σ3 + Δσ1, σ_r = σ_θ = σ3) counted from the
hydrostatic state at σ3 as the drivers count it::

    Δε1 = Δσ1 / (K2 + 2 K3 σ3)
    Δε3 = [σ3 − K1 (σ1 + σ3)] / [K2 + K3 (σ1 + σ3)] − σ3 (1 − 2 K1) / (K2 + 2 K3 σ3)

:func:`fit` finds K1, K2, K3 by least squares on DEM samples (σ3, Δσ1, Δε1, Δε3), each residual
relative to the largest |Δε| of its component in the samples; :func:`errors` measures the
surrogate against samples it was not fitted on (held-out stresses), as the largest and the RMS
relative error of each strain.  :meth:`HypothesisFit.model` is the calibrated
:class:`~virtual_lab.specimen.deformation_hypothesis.DeformationHypothesis`, a specimen model the
drivers and the rig run unchanged.

Only points that converged and are not past the strength belong in a calibration (the
hypothesis has no failure but a vanishing modulus).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError


def samples_from_curve(sigma3: float, rows) -> list[tuple]:
    """(σ3, Δσ1, Δε1, Δε3) of the rows of a curve (``Curve.rows()`` or the ``rows`` of
    :func:`~.parallel.run_curve`) that carry strains (not failed)."""
    return [(float(sigma3), float(r["dsigma1"]), float(r["eps1"]), float(r["eps3"])) for r in rows
            if r.get("eps1") is not None and r.get("state") != "failed"]


def predict(K, sigma3, dsigma1):
    """(Δε1, Δε3) of the hypothesis with K = (K1, K2 [Pa], K3) at σ3, Δσ1 [Pa] (arrays)."""
    K1, K2, K3 = (float(k) for k in K)
    s3 = np.asarray(sigma3, float)
    s1 = s3 + np.asarray(dsigma1, float)
    m_h = K2 + 2.0 * K3 * s3
    m_r = K2 + K3 * (s1 + s3)
    if np.any(m_h <= 0) or np.any(m_r <= 0):
        raise InputError("K", (K1, K2, K3), "constants whose modulus of deformation K2 + K3 (σ_a + σ_b) stays > 0 here")
    return (s1 - s3) / m_h, (s3 - K1 * (s1 + s3)) / m_r - s3 * (1.0 - 2.0 * K1) / m_h


@dataclass(frozen=True)
class HypothesisFit:
    """K1 [-], K2 [Pa], K3 [-] fitted on ``samples`` points; ``rms`` the relative RMS residual
    of the fit (ε1, ε3)."""

    K1: float
    K2: float
    K3: float
    samples: int
    rms: tuple

    @property
    def K(self):
        return (self.K1, self.K2, self.K3)

    def predict(self, sigma3, dsigma1):
        """(Δε1, Δε3) of the calibrated hypothesis at σ3, Δσ1 [Pa] (:func:`predict`)."""
        return predict(self.K, sigma3, dsigma1)

    def model(self):
        from ..deformation_hypothesis import DeformationHypothesis

        return DeformationHypothesis(self.K1, self.K2, self.K3)

    def to_dict(self) -> dict:
        return {"kind": "hypothesis", "K1": self.K1, "K2": self.K2, "K3": self.K3, "samples": self.samples,
                "rms": list(self.rms)}


def _arrays(samples):
    arr = np.asarray(samples, float).reshape(-1, 4)
    if arr.shape[0] < 3:
        raise InputError("samples", arr.shape[0], "at least 3 points (σ3, Δσ1, Δε1, Δε3) for 3 constants")
    if not np.all(np.isfinite(arr)):
        raise InputError("samples", "non-finite", "finite stresses and strains")
    return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]


def fit(samples) -> HypothesisFit:
    """K1, K2, K3 of the hypothesis fitted to DEM samples (module docstring), within the
    hypothesis' own bounds (-1 < K1 < 0.5, K2 > 0, K3 >= 0; ``HypothesisConstants``).

    Δε1 depends on K2 and K3 only, so they start from the straight line of the secant axial
    modulus Δσ1/Δε1 against 2σ3 (Figure 1.1) and K1 from a scan of Δε3 at those; the three are
    then refined together (bounded least squares: unbounded, K1 ran off to -1e3 on a lattice's
    small lateral strains, where a large K3 and a large negative K1 nearly cancel)."""
    from scipy.optimize import least_squares

    s3, d1, e1, e3 = _arrays(samples)
    w1 = max(float(np.max(np.abs(e1))), 1e-300)
    w3 = max(float(np.max(np.abs(e3))), 1e-300)
    m = d1 / np.where(e1 != 0, e1, np.nan)
    ok = np.isfinite(m) & (m > 0)
    if not np.any(ok):
        raise InputError("samples", "no positive axial strain", "DEM points with Δε1 of the sign of Δσ1")
    if np.count_nonzero(ok) >= 2 and np.ptp(s3[ok]) > 0:
        slope, icpt = np.polyfit(2.0 * s3[ok], m[ok], 1)
    else:
        slope, icpt = 0.0, float(np.mean(m[ok]))
    scale = float(np.max(m[ok]))
    k2 = max(icpt, 1e-3 * scale) / scale
    k3 = max(slope, 0.0)

    def residual(x):
        K = (x[0], x[1] * scale, x[2])
        try:
            p1, p3 = predict(K, s3, d1)
        except InputError:
            return np.full(2 * s3.size, 1e6)
        return np.concatenate([(p1 - e1) / w1, (p3 - e3) / w3])

    scan = np.linspace(-0.95, 0.49, 145)
    k1 = float(scan[np.argmin([np.sum(residual((k, k2, k3)) ** 2) for k in scan])])
    lo, hi = np.array([-1.0 + 1e-9, 1e-9, 0.0]), np.array([0.5 - 1e-9, np.inf, np.inf])
    sol = least_squares(residual, np.clip([k1, k2, k3], lo, hi), bounds=(lo, hi),
                        x_scale=np.array([0.1, 1.0, max(k3, 1.0)]), xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=4000)
    r = sol.fun
    n = s3.size
    rms = (float(np.sqrt(np.mean(r[:n] ** 2))), float(np.sqrt(np.mean(r[n:] ** 2))))
    return HypothesisFit(float(sol.x[0]), float(sol.x[1] * scale), float(sol.x[2]), n, rms)


def errors(calibration, samples) -> dict:
    """The surrogate ``calibration`` (a :class:`HypothesisFit` or a table, anything with
    ``predict(sigma3, dsigma1)``) against DEM ``samples`` (held out of the fit): largest and RMS
    error of Δε1 and Δε3, each relative to the largest |Δε| of that strain among the samples."""
    s3, d1, e1, e3 = _arrays(samples) if len(samples) >= 3 else tuple(np.asarray(samples, float).reshape(-1, 4).T)
    p1, p3 = calibration.predict(s3, d1)
    w1 = max(float(np.max(np.abs(e1))), 1e-300)
    w3 = max(float(np.max(np.abs(e3))), 1e-300)
    r1, r3 = (p1 - e1) / w1, (p3 - e3) / w3
    return {"points": int(np.size(s3)), "eps1_max": float(np.max(np.abs(r1))), "eps3_max": float(np.max(np.abs(r3))),
            "eps1_rms": float(np.sqrt(np.mean(r1**2))), "eps3_rms": float(np.sqrt(np.mean(r3**2)))}
