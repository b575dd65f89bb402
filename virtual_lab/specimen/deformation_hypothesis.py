"""The empirical deformation hypothesis for granular materials (report 99-1, Eq 1.1 and 2.6).

Armstrong & Dunlap (1966) open the report with the "new deformation hypothesis for granular
materials analogous to Hooke's Law for metals" proposed on Project 2-8-62-27 (Bratton 1966,
Dunlap 1963)::

    ε_z = [σ_z − K1 (σ_r + σ_θ)] / [K2 + K3 (σ_r + σ_θ)]                        (Eq 1.1)

with ε_r and ε_θ "by a cyclical interchange of the subscripts"::

    ε_r = [σ_r − K1 (σ_θ + σ_z)] / [K2 + K3 (σ_θ + σ_z)]
    ε_θ = [σ_θ − K1 (σ_z + σ_r)] / [K2 + K3 (σ_z + σ_r)].

Stresses and strains are compression-positive totals from the stress-free state (the
hypothesis is a secant law: each strain is a function of the present stresses only).

Meaning of the constants (report pp. 1–2 and Figure 1.1, p. ≈3, "Experimental modulus of
deformation versus lateral pressure for Texas triaxial material"): the denominator
``M = K2 + K3 (σ_r + σ_θ)`` is the *modulus of deformation* in the direction z, which
"instead of being constant as assumed in elasticity theory, varies when the stresses vary":

* ``K2`` [Pa] is the modulus at zero lateral pressure (the intercept of Figure 1.1),
* ``K3`` [-] is the rate at which the modulus rises with the lateral pressure σ_r + σ_θ (the
  slope of the straight line of Figure 1.1: in a triaxial test σ_r = σ_θ = σ3 and
  M = K2 + 2 K3 σ3),
* ``K1`` [-] plays the part of Poisson's ratio (the lateral stresses' share of the numerator).

Proportional loading (Eq 2.5, report p. 20): with σ_r = σ_θ = m σ_z the hypothesis becomes::

    ε_z = (1 − 2 K1 m) σ_z / (K2 + 2 K3 m σ_z)                                 (Eq 2.6)

Figure 2.9 (pp. 21–22) compares Eq 2.6 for typical K's with "the strict elastic case for which
K3 is assumed to be zero, K1 is Poisson's ratio and K2 is the modulus of elasticity": with
K3 > 0 the secant modulus σ_z/ε_z = (K2 + 2 K3 m σ_z)/(1 − 2 K1 m) grows linearly with the
stress, so the curve is concave to the stress axis (stiffening), while the elastic line is
straight.  O'Brien's variable-confining-pressure tests (report p. 20, ref. 20) were planned
to check Eq 2.6.

:class:`DeformationHypothesis` is a specimen model with the interface of the particulate
models of :mod:`virtual_lab.specimen.models` (``hydrostatic``, ``solve_stress``,
``solve_oned``, ``stress``, ``status``, ``open_contacts``, attributes ``P`` and ``eps``), so the
drivers of :mod:`virtual_lab.specimen.drivers` (triaxial, one-dimensional, proportional,
arbitrary stress paths) run it unchanged.  Everything is closed form and vectorised over P
parameter sets (K1, K2, K3 may be arrays that broadcast together).

Failure.  A modulus of deformation ``K2 + K3 (...)`` <= 0 (possible only under lateral
tension when K3 > 0) leaves the hypothesis without a finite strain: the model reports the set
as failed (``solve_stress`` returns False, status ``failed``, the driver records a collapse
event and masks the strains) and never returns NaN or inf.  The closed-form functions raise
:class:`~virtual_lab.errors.InputError` for such stresses instead.

Units: K2 and stresses in Pa, K1, K3 and strains dimensionless.

References
----------
Report 99-1 (Armstrong & Dunlap 1966): Chapter I pp. 1–3 (Eq 1.1, Figure 1.1), Chapter II
p. 20 (Eq 2.5, 2.6), pp. 21–22 (Figure 2.9), Chapter V (Figure 5.18 and Table V.2, M_z versus
confining pressure of the three-dimensional array compared with Figure 1.1).
Bratton, J. L. (1966) A deformation hypothesis for granular materials subjected to rapid
repetitive loadings, M.S. thesis, Texas A&M (report ref. 10).
Dunlap, W. A. (1963) A report on a mathematical model describing the deformation
characteristics of granular materials, TTI Research Report 27-1 (report ref. 27).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .base import SequentialPath
from .models import ELASTIC, FAILED

__all__ = [
    "HypothesisConstants",
    "DeformationHypothesis",
    "modulus_of_deformation",
    "axial_strain",
    "strains",
    "axisymmetric_strains",
    "proportional_strain",
    "oned_lateral_stress",
]


def _finite(name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(name, value, "finite numbers")
    return arr


@dataclass(frozen=True)
class HypothesisConstants:
    """Constants of the deformation hypothesis (Eq 1.1); each may be an array (parameter sets).

    ``K1`` [-] the Poisson-like constant, ``-1 < K1 < 0.5``: the bounds of Poisson's ratio
    for which the strict elastic limit (K3 = 0) is a stable Hooke's law (positive shear and
    bulk compliances; K1 >= 0.5 would make a hydrostatic pressure dilate the material).
    ``K2`` [Pa] the modulus of deformation at zero lateral pressure, ``K2 > 0``.
    ``K3`` [-] the rise of the modulus with the lateral pressure, ``K3 >= 0`` (Figure 1.1:
    the modulus rises linearly with lateral pressure; a falling modulus is outside the
    hypothesis as the report states it).

    ``RANGES`` gives the closed hull of the allowed values; the end points -1 and 0.5 of K1
    and 0 of K2 are themselves excluded (checked in ``__post_init__``).
    """

    K1: np.ndarray | float
    K2: np.ndarray | float
    K3: np.ndarray | float

    UNITS = {"K1": "", "K2": "Pa", "K3": ""}
    RANGES = {"K1": (-1.0, 0.5), "K2": (0.0, None), "K3": (0.0, None)}

    def __post_init__(self):
        K1 = _finite("K1", self.K1)
        K2 = _finite("K2", self.K2)
        K3 = _finite("K3", self.K3)
        if np.any(K1 <= -1.0) or np.any(K1 >= 0.5):
            raise InputError("K1", self.K1, "-1 < K1 < 0.5 [-]")
        if np.any(K2 <= 0.0):
            raise InputError("K2", self.K2, "K2 > 0 [Pa]")
        if np.any(K3 < 0.0):
            raise InputError("K3", self.K3, "K3 >= 0 [-] (modulus rising with lateral pressure, Figure 1.1)")
        try:
            np.broadcast_shapes(K1.shape, K2.shape, K3.shape)
        except ValueError:
            raise InputError("K1, K2, K3", (K1.shape, K2.shape, K3.shape), "shapes that broadcast together") from None
        for k, v in zip(("K1", "K2", "K3"), (K1, K2, K3)):
            object.__setattr__(self, k, v)

    @classmethod
    def elastic(cls, E, nu):
        """The strict elastic limit (report p. 20, Figure 2.9): K1 = ν, K2 = E [Pa], K3 = 0."""
        E = _finite("E", E)
        return cls(K1=nu, K2=E, K3=np.zeros_like(E))


def _constants(K1, K2, K3):
    return K1 if isinstance(K1, HypothesisConstants) else HypothesisConstants(K1, K2, K3)


def modulus_of_deformation(lateral_sum, K2, K3):
    """M = K2 + K3 (σ_r + σ_θ) [Pa] (denominator of Eq 1.1; Figure 1.1's straight line)."""
    return np.asarray(K2, float) + np.asarray(K3, float) * np.asarray(lateral_sum, float)


def _check_denominator(M, name="stress"):
    if np.any(M <= 0.0):
        raise InputError(name, float(np.min(M)),
                         "stresses with K2 + K3 (sum of the other two stresses) > 0 "
                         "(a modulus of deformation <= 0 has no finite strain)")


def axial_strain(sz, sr, st, K1, K2=None, K3=None):
    """ε_z of Eq 1.1 [-] for stresses σ_z, σ_r, σ_θ [Pa] (compression positive).

    ``K1`` may be a :class:`HypothesisConstants` (then K2, K3 are not given).  Raises
    :class:`InputError` where K2 + K3 (σ_r + σ_θ) <= 0.
    """
    c = _constants(K1, K2, K3)
    sz, sr, st = (_finite(n, v) for n, v in (("sigma_z", sz), ("sigma_r", sr), ("sigma_theta", st)))
    lateral = sr + st
    M = modulus_of_deformation(lateral, c.K2, c.K3)
    _check_denominator(M)
    return (sz - c.K1 * lateral) / M


def strains(sz, sr, st, K1, K2=None, K3=None):
    """(ε_z, ε_r, ε_θ) [-] from Eq 1.1 and its cyclic interchange (report p. 2)."""
    c = _constants(K1, K2, K3)
    return (axial_strain(sz, sr, st, c), axial_strain(sr, st, sz, c), axial_strain(st, sz, sr, c))


def axisymmetric_strains(s1, s3, K1, K2=None, K3=None):
    """(ε1, ε3) [-] for σ_z = σ1, σ_r = σ_θ = σ3 [Pa] (the triaxial specimen):

    ε1 = (σ1 − 2 K1 σ3) / (K2 + 2 K3 σ3),   ε3 = (σ3 − K1 (σ1 + σ3)) / (K2 + K3 (σ1 + σ3)).
    """
    c = _constants(K1, K2, K3)
    return axial_strain(s1, s3, s3, c), axial_strain(s3, s3, s1, c)


def proportional_strain(sz, m, K1, K2=None, K3=None):
    """Eq 2.6: ε_z = (1 − 2 K1 m) σ_z / (K2 + 2 K3 m σ_z) [-] for σ_r = σ_θ = m σ_z (Eq 2.5).

    ``m`` [-] is the constant ratio σ_r/σ_z of a variable-confining-pressure test (report p. 20).
    """
    c = _constants(K1, K2, K3)
    sz = _finite("sigma_z", sz)
    m = _finite("ratio", m)
    M = c.K2 + 2.0 * c.K3 * m * sz
    _check_denominator(M)
    return (1.0 - 2.0 * c.K1 * m) * sz / M


def oned_lateral_stress(s1, eps3, K1, K2=None, K3=None):
    """σ3 [Pa] that holds the lateral strain at ``eps3`` under σ1 [Pa] (closed form).

    From ε3 = (σ3 − K1 (σ1 + σ3)) / (K2 + K3 (σ1 + σ3)) = e, linear in σ3:

        σ3 = [K1 σ1 + e (K2 + K3 σ1)] / (1 − K1 − e K3).

    σ3 is linear in σ1: the hypothesis has a constant one-dimensional stress ratio
    K0 = Δσ3/Δσ1 = (K1 + e K3)/(1 − K1 − e K3); for e = 0 and K3 = 0 it is the elastic
    K0 = ν/(1 − ν).  (The report's particulate arrays, Table V.3, instead show a ratio that
    rises and then locks at the sliding value.)  Raises :class:`InputError` if
    1 − K1 − e K3 <= 0 or if the solution leaves a modulus of deformation <= 0.
    """
    c = _constants(K1, K2, K3)
    s1 = _finite("sigma1", s1)
    e = _finite("eps3", eps3)
    den = 1.0 - c.K1 - e * c.K3
    if np.any(den <= 0.0):
        raise InputError("eps3", float(np.max(e)), "lateral strains with 1 − K1 − eps3·K3 > 0")
    s3 = (c.K1 * s1 + e * (c.K2 + c.K3 * s1)) / den
    _check_denominator(modulus_of_deformation(s1 + s3, c.K2, c.K3))
    _check_denominator(modulus_of_deformation(2.0 * s3, c.K2, c.K3))
    return s3


class DeformationHypothesis(SequentialPath):
    """Specimen model of the deformation hypothesis (Eq 1.1), vectorised over P sets.

    ``DeformationHypothesis(K1, K2, K3)``: K1 [-], K2 [Pa], K3 [-] (scalars or arrays that
    broadcast; see :class:`HypothesisConstants` for the allowed ranges).  Interface of the
    particulate models (drivers.py): ``hydrostatic(p)``, ``solve_stress(s1, s3)``,
    ``solve_oned(s1, eps3)`` (σ3 in closed form), ``stress()`` (P, 2) [Pa], ``status()``,
    ``open_contacts()`` (always 0: no contacts), attributes ``P`` and ``eps`` (P, 2) total
    strains (ε1, ε3) from the stress-free state.

    Status per set: ``elastic`` (the hypothesis has no slip or sliding: every state it can
    carry is reversible) or ``failed`` (a modulus of deformation K2 + K3 (...) <= 0 at the
    requested stresses: no finite strain; the step is not taken).
    """

    formulation = "deformation-hypothesis"
    can_unload = True  # path-independent: unloading retraces loading
    tangential = None

    def __init__(self, K1, K2=None, K3=None):
        c = _constants(K1, K2, K3)
        K1b, K2b, K3b = np.broadcast_arrays(c.K1, c.K2, c.K3)
        self.constants = HypothesisConstants(K1b.ravel().copy(), K2b.ravel().copy(), K3b.ravel().copy())
        self.P = int(self.constants.K1.size)
        self.eps = np.zeros((self.P, 2))
        self.s = np.zeros((self.P, 2))
        self._status = np.full(self.P, ELASTIC)

    @classmethod
    def elastic(cls, E, nu):
        """Strict elastic limit (Figure 2.9): K1 = ν, K2 = E [Pa], K3 = 0 — Hooke's law."""
        return cls(HypothesisConstants.elastic(E, nu))

    # ------------------------------------------------------------------ closed forms
    @property
    def K1(self):
        return self.constants.K1

    @property
    def K2(self):
        return self.constants.K2

    @property
    def K3(self):
        return self.constants.K3

    def modulus(self, sigma3):
        """Triaxial modulus of deformation M_z = K2 + 2 K3 σ3 [Pa] (Figure 1.1, Figure 5.18)."""
        return self.K2 + 2.0 * self.K3 * np.asarray(sigma3, float)

    def _strains(self, s1, s3):
        """(ε1, ε3, ok) per set; ε's are 0 where a denominator is <= 0 (ok False)."""
        K1, K2, K3 = self.K1, self.K2, self.K3
        M1 = K2 + 2.0 * K3 * s3
        M3 = K2 + K3 * (s1 + s3)
        ok = (M1 > 0.0) & (M3 > 0.0) & np.isfinite(s1) & np.isfinite(s3)
        M1s = np.where(ok, M1, 1.0)
        M3s = np.where(ok, M3, 1.0)
        e1 = np.where(ok, (s1 - 2.0 * K1 * s3) / M1s, 0.0)
        e3 = np.where(ok, (s3 - K1 * (s1 + s3)) / M3s, 0.0)
        return e1, e3, ok

    def _commit(self, s1, s3, active):
        e1, e3, ok = self._strains(s1, s3)
        ok &= active
        self.eps[ok, 0] = e1[ok]
        self.eps[ok, 1] = e3[ok]
        self.s[ok, 0] = s1[ok]
        self.s[ok, 1] = s3[ok]
        self._status[ok] = ELASTIC
        self._status[active & ~ok] = FAILED
        return ok

    def _sets(self, v, name):
        return np.broadcast_to(_finite(name, v), (self.P,)).astype(float)

    # ------------------------------------------------------------------ driver interface
    def hydrostatic(self, p):
        """Load to σ1 = σ3 = p [Pa] from the stress-free state; returns the sets that carry it."""
        p = self._sets(p, "sigma3")
        if np.any(p < 0):
            raise InputError("sigma3", p, "a confining pressure >= 0")
        self.eps[:] = 0.0
        self.s[:] = 0.0
        self._status[:] = ELASTIC
        return self._commit(p, p, np.ones(self.P, bool))

    def solve_stress(self, s1, s3, active=None):
        """Strains under stresses (s1, s3) [Pa]; commits and returns the sets that carry them."""
        s1 = self._sets(s1, "sigma1")
        s3 = self._sets(s3, "sigma3")
        active = np.ones(self.P, bool) if active is None else np.asarray(active, bool)
        return self._commit(s1, s3, active)

    def solve_oned(self, s1, eps3, active=None):
        """σ3 in closed form holding ε3 = eps3 under σ1 = s1 [Pa] (one-dimensional compression).

        σ3 = [K1 σ1 + e (K2 + K3 σ1)] / (1 − K1 − e K3), e = eps3; sets where the denominator
        or a modulus of deformation is <= 0 fail (not committed)."""
        s1 = self._sets(s1, "sigma1")
        e = self._sets(eps3, "eps3")
        active = np.ones(self.P, bool) if active is None else np.asarray(active, bool)
        den = 1.0 - self.K1 - e * self.K3
        good = den > 0.0
        s3 = np.where(good, (self.K1 * s1 + e * (self.K2 + self.K3 * s1)) / np.where(good, den, 1.0), 0.0)
        ok = self._commit(s1, s3, active & good)
        self._status[active & ~good] = FAILED
        return ok

    def stress(self):
        return self.s.copy()

    def snapshot(self):
        """A copy of the state (the model is path-independent: strains, stresses, status)."""
        return self.eps.copy(), self.s.copy(), self._status.copy()

    def restore(self, snap, mask):
        for cur, val in zip((self.eps, self.s, self._status), snap):
            cur[mask] = val[mask]

    def status(self):
        return self._status.copy()

    def open_contacts(self):
        return np.zeros(self.P, int)
