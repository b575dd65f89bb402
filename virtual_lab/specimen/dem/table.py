"""An interpolation-table surrogate of the DEM specimen (issue 14, item 4): the DEM's own strain
increments, tabulated on its calibration curves and interpolated in σ3 and the deviator.

**Table.**  At each calibration pressure σ_i (a *level*) the fitted DEM points (Δσ1, Δε1, Δε3),
counted from the hydrostatic state at σ_i, and the origin (0, 0, 0) are the knots of a
monotone, shape-preserving cubic in Δσ1 (PCHIP, Fritsch & Carlson 1980, SIAM J. Numer. Anal.
17(2) 238–246: no overshoot, a monotone strain stays monotone).  The level's hydrostatic strain
H_i (from the packing's reference state to σ_i) is kept with it.

**Between levels** σ_a < σ3 < σ_b the table uses the Hertzian homogeneity of a packing of
elastic spheres: Hertz contacts (force ∝ overlap^(3/2)) with the no-slip Mindlin stiffness
(∝ contact radius) and Coulomb friction make the stress–strain law homogeneous, so that scaling
every stress by λ scales every strain by λ^(1−n), n = 1/3 (:data:`HERTZ_EXPONENT`; the
small-strain modulus ∝ p^(1/3) at constant coordination, Goddard 1990, Proc. R. Soc. Lond. A 430,
105–131; Makse et al. 1999, PRL 83, 5070).  Each level i is read at the query's stress ratio
r = Δσ1/σ3 (Δσ1_i = r σ_i) and scaled by (σ3/σ_i)^(1−n); the two are combined with weights
w = (1 − t, t) linear in log σ3, geometrically (exp Σ w log|v| per strain, where the two have one
strict sign; Σ w v otherwise), so that

* a homogeneous (Hertzian) packing is reproduced exactly up to the PCHIP's error in Δσ1, and
* a power law in σ3 between the levels (any exponent) is exact in the linear range.

A level whose curve stops short of r (the calibration curves of a protocol run to the same Δσ1 at
every σ3, so a higher σ3 reaches a smaller ratio) is carried on by its ratio to the longer
curve, held from its last point: continuous in Δσ1, and exact for a homogeneous packing and for a
power law.  Hydrostatic strains: H(σ3) the same way from the levels' H_i (scaled by
(σ3/σ_i)^(1−n)).

**Outside the table** (σ3 beyond the levels, Δσ1 < 0 or beyond what the levels' curves reach) the
policy ``outside`` decides, never a silent NaN: ``"extend"`` (default) continues the table
(linearly beyond the longest curve: the end tangents of the PCHIPs; the weights in log σ3 beyond
the end levels) as long as the *excursion* — how far outside, relative to the range (Δσ1/top − 1
with ``top`` the curves' ends interpolated in log σ3, −Δσ1/top, σ_min/σ3 − 1, or σ3/σ_max − 1) —
is at most ``reach`` (default 0.25), and refuses beyond; each new
largest excursion is reported as an Event ``surrogate_extrapolated`` (:attr:`TableSurrogate.events`;
the rig writes them into the run file); ``"refuse"`` refuses any point outside.  A refused point is
a failed solve (``solve_stress`` returns False, status ``failed``, an Event ``surrogate_refused``),
as a DEM point past the strength is.

The table is elastic: the strains are a function of the present stresses only (a secant law, as
the deformation hypothesis), so unloading retraces loading and the specimen shakes down at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from ...events import Event
from ..base import SequentialPath, one_set_targets
from ..models import ELASTIC, FAILED

#: n of the Hertzian modulus ∝ σ^n (strains ∝ σ^(1−n)) the table's σ3-scaling uses
HERTZ_EXPONENT = 1.0 / 3.0
OUTSIDE = ("extend", "refuse")
#: how far outside its range (relative) the "extend" policy continues the table
REACH = 0.25
#: relative round-off below which a point counts as inside the table
_TOL = 1e-9


def _pchip(x, y):
    from scipy.interpolate import PchipInterpolator

    if x.size == 2:  # one DEM point and the origin: a straight line
        return lambda q, nu=0: (y[0] + (y[1] - y[0]) * (q - x[0]) / (x[1] - x[0])) if nu == 0 else \
            np.full_like(np.asarray(q, float), (y[1] - y[0]) / (x[1] - x[0]))
    return PchipInterpolator(x, y, extrapolate=False)


class _Level:
    """One calibration curve: PCHIPs of Δε1 and Δε3 in Δσ1 through the origin, extended linearly."""

    def __init__(self, sigma3, d, e1, e3, hydro):
        self.sigma3 = float(sigma3)
        order = np.argsort(d)
        self.x = np.concatenate([[0.0], np.asarray(d, float)[order]])
        self.y = np.stack([np.concatenate([[0.0], np.asarray(e, float)[order]]) for e in (e1, e3)])
        self.top = float(self.x[-1])
        self.hydro = np.asarray(hydro, float)
        self._f = [_pchip(self.x, y) for y in self.y]
        self._slope0 = np.array([float(f(0.0, 1)) for f in self._f])
        self._slope1 = np.array([float(f(self.top, 1)) for f in self._f])

    def __call__(self, q: float) -> np.ndarray:
        if q < 0.0:
            return self._slope0 * q
        if q > self.top:
            return self.y[:, -1] + self._slope1 * (q - self.top)
        return np.array([float(f(q)) for f in self._f])


def _combine(values) -> np.ndarray:
    """Σ over the levels of the scaled strains with weights w (linear in log σ3), per component:
    geometric (exp Σ w log|v|: a power law in σ3 between the levels) where the levels' values have
    one strict sign, arithmetic (Σ w v) where they do not (a zero or a change of sign)."""
    w = np.array([x[0] for x in values])
    v = np.array([x[1] for x in values])
    out = np.empty(v.shape[1])
    for k in range(v.shape[1]):
        col = v[:, k]
        if np.all(col > 0) or np.all(col < 0):
            out[k] = math.copysign(math.exp(float(np.dot(w, np.log(np.abs(col))))), col[0])
        else:
            out[k] = float(np.dot(w, col))
    return out


@dataclass(frozen=True)
class TableFit:
    """The table: ``levels`` [(σ3 Pa, [[Δσ1 Pa, Δε1, Δε3], ...], [H1, H3]), ...] (the fitted DEM
    points of each calibration pressure and its hydrostatic strain), the σ3-scaling ``exponent``,
    the extrapolation policy ``outside`` and its ``reach``; ``samples`` the DEM points tabulated."""

    levels: tuple
    exponent: float = HERTZ_EXPONENT
    outside: str = "extend"
    reach: float = REACH

    def __post_init__(self):
        if self.outside not in OUTSIDE:
            raise InputError("surrogate.outside", self.outside, "one of " + ", ".join(OUTSIDE))
        if not (isinstance(self.reach, float) and math.isfinite(self.reach) and 0.0 <= self.reach <= 10.0):
            raise InputError("surrogate.reach", self.reach, "a number 0 <= reach <= 10 (relative excursion)")
        if not (math.isfinite(self.exponent) and 0.0 <= self.exponent < 1.0):
            raise InputError("surrogate.exponent", self.exponent, "a number 0 <= n < 1 (modulus ∝ sigma3^n)")
        if not self.levels:
            raise InputError("samples", 0, "DEM points at one confining pressure at least")
        built = []
        for s3, pts, hydro in self.levels:
            pts = np.asarray(pts, float).reshape(-1, 3)
            if not (np.isfinite(s3) and s3 > 0):
                raise InputError("samples", s3, "confining pressures > 0 [Pa]")
            if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(hydro))):
                raise InputError("samples", "non-finite", "finite stresses and strains")
            if np.any(pts[:, 0] <= 0) or np.unique(pts[:, 0]).size != pts.shape[0]:
                raise InputError("samples", f"deviators {pts[:, 0].tolist()} at sigma3 = {s3}",
                                 "distinct deviators > 0 at each confining pressure")
            built.append(_Level(s3, pts[:, 0], pts[:, 1], pts[:, 2], hydro))
        object.__setattr__(self, "_levels", sorted(built, key=lambda lv: lv.sigma3))

    # ------------------------------------------------------------------ the table's closed form
    @property
    def samples(self) -> int:
        return sum(np.asarray(p).reshape(-1, 3).shape[0] for _, p, _ in self.levels)

    @property
    def sigma3_range(self) -> tuple:
        return self._levels[0].sigma3, self._levels[-1].sigma3

    def _weights(self, s3: float):
        lv = self._levels
        if len(lv) == 1:
            return [(lv[0], 1.0)]
        j = int(np.clip(np.searchsorted([x.sigma3 for x in lv], s3), 1, len(lv) - 1))
        a, b = lv[j - 1], lv[j]
        t = (math.log(s3) - math.log(a.sigma3)) / (math.log(b.sigma3) - math.log(a.sigma3))
        return [(a, 1.0 - t), (b, t)]

    def _sigma3_excursion(self, s3: float) -> float:
        lo, hi = self.sigma3_range
        return max(0.0, lo / s3 - 1.0, s3 / hi - 1.0)

    def evaluate(self, s3: float, d: float) -> tuple[np.ndarray, float]:
        """(Δε1, Δε3) from the hydrostatic state at σ3 = ``s3`` under Δσ1 = ``d`` [Pa] and the
        excursion (0 inside the table; module docstring), the table continued where outside;
        (0, 0) and an infinite excursion where no finite continuation exists (σ3 <= 0, or
        stresses so far off that a power overflows)."""
        if not (math.isfinite(s3) and math.isfinite(d)):
            raise InputError("stress", (s3, d), "finite stresses [Pa]")
        if s3 <= 0.0:
            return np.zeros(2), math.inf
        try:
            with np.errstate(all="ignore"):
                return self._evaluate(s3, d)
        except (OverflowError, ZeroDivisionError):
            return np.zeros(2), math.inf

    def _evaluate(self, s3: float, d: float) -> tuple[np.ndarray, float]:
        n, r = self.exponent, d / s3
        pairs = self._weights(s3)
        excursion = self._sigma3_excursion(s3)

        def scaled(lv, ratio):  # the level's strains at the stress ratio, scaled to σ3 (Hertz)
            return (s3 / lv.sigma3) ** (1.0 - n) * lv(ratio * lv.sigma3)

        reach = [lv.top / lv.sigma3 for lv, _ in pairs]
        longest = int(np.argmax(reach))
        top = math.exp(sum(w * math.log(lv.top) for lv, w in pairs))  # the DEM curves' end, in log σ3
        excursion = max(excursion, d / top - 1.0, -d / top)
        values = []
        for k, (lv, w) in enumerate(pairs):
            if r <= reach[k] or k == longest:
                values.append((w, scaled(lv, r)))
            else:  # this level's curve stops short: its ratio to the longest one's, held from its end
                long_lv = pairs[longest][0]
                end, long_end = scaled(lv, reach[k]), scaled(long_lv, reach[k])
                ok = (end * long_end) > 0
                held = np.where(ok, end / np.where(ok, long_end, 1.0), 1.0)
                values.append((w, held * scaled(long_lv, r)))
        out = _combine(values)
        if not np.all(np.isfinite(out)):  # (stresses many decades off the table) refused, not inf
            return np.zeros(2), math.inf
        return out, (0.0 if excursion <= _TOL else excursion)

    def hydrostatic(self, s3: float) -> tuple[np.ndarray, float]:
        """The hydrostatic strain (ε1, ε3) at σ3 [Pa] and the excursion in σ3."""
        if not (math.isfinite(s3) and s3 > 0.0):
            return np.zeros(2), math.inf
        try:
            with np.errstate(all="ignore"):
                out = _combine([(w, (s3 / lv.sigma3) ** (1.0 - self.exponent) * lv.hydro)
                                for lv, w in self._weights(s3)])
        except (OverflowError, ZeroDivisionError):
            return np.zeros(2), math.inf
        if not np.all(np.isfinite(out)):
            return np.zeros(2), math.inf
        exc = self._sigma3_excursion(s3)
        return out, (0.0 if exc <= _TOL else exc)

    def predict(self, sigma3, dsigma1):
        """(Δε1, Δε3) arrays at the points σ3, Δσ1 [Pa] (the table continued where outside)."""
        s3, d1 = np.broadcast_arrays(np.asarray(sigma3, float), np.asarray(dsigma1, float))
        res = np.array([self.evaluate(float(a), float(b))[0] for a, b in zip(s3.ravel(), d1.ravel())]).reshape(-1, 2)
        return res[:, 0].reshape(s3.shape), res[:, 1].reshape(s3.shape)

    def allowed(self, excursion: float) -> bool:
        return excursion == 0.0 or (self.outside == "extend" and excursion <= self.reach)

    def model(self) -> TableSurrogate:
        return TableSurrogate(self)

    def to_dict(self) -> dict:
        lo, hi = self.sigma3_range
        return {"kind": "table", "samples": self.samples, "rms": [0.0, 0.0],
                "levels [sigma3 Pa, [[dsigma1 Pa, deps1, deps3], ...], hydrostatic [eps1, eps3]]":
                    [[float(s3), np.asarray(p, float).reshape(-1, 3).tolist(), [float(h) for h in hydro]]
                     for s3, p, hydro in self.levels],
                "exponent": self.exponent, "outside": self.outside, "reach": self.reach,
                "sigma3 range [Pa]": [lo, hi],
                "interpolation": "PCHIP in dsigma1 through the origin at each sigma3; linear in log sigma3 "
                                 "between levels after the Hertzian scaling (specimen.dem.table)"}

    @classmethod
    def from_dict(cls, d: dict) -> TableFit:
        key = "levels [sigma3 Pa, [[dsigma1 Pa, deps1, deps3], ...], hydrostatic [eps1, eps3]]"
        return cls(tuple((float(s3), tuple(map(tuple, p)), tuple(h)) for s3, p, h in d[key]),
                   float(d.get("exponent", HERTZ_EXPONENT)), d.get("outside", "extend"), float(d.get("reach", REACH)))


def fit_table(samples, hydrostatic=None, *, outside: str = "extend", reach: float = REACH,
              exponent: float = HERTZ_EXPONENT) -> TableFit:
    """The table of the DEM ``samples`` (σ3, Δσ1, Δε1, Δε3) [Pa, -]; ``hydrostatic`` {σ3: (H1, H3)}
    the hydrostatic strains of the levels (None or missing: 0, the table then gives strains
    from the hydrostatic state at every σ3)."""
    arr = np.asarray(samples, float).reshape(-1, 4)
    if arr.shape[0] < 1:
        raise InputError("samples", 0, "at least one DEM point (sigma3, dsigma1, deps1, deps3)")
    if not np.all(np.isfinite(arr)):
        raise InputError("samples", "non-finite", "finite stresses and strains")
    hydro = dict(hydrostatic or {})
    levels = []
    for s3 in sorted(set(arr[:, 0].tolist())):
        pts = arr[arr[:, 0] == s3][:, 1:]
        levels.append((float(s3), tuple(map(tuple, pts.tolist())), tuple(float(h) for h in hydro.get(s3, (0.0, 0.0)))))
    return TableFit(tuple(levels), float(exponent), outside, float(reach))


class TableSurrogate(SequentialPath):
    """The table as a specimen model (P = 1; the interface of ``DeformationHypothesis``):
    strains ε = H(σ3) + Δε(σ3, σ1 − σ3) of the present stresses (module docstring)."""

    P = 1
    can_unload = True  # a secant law: unloading retraces loading
    formulation = "dem-table"
    tangential = None

    def __init__(self, table: TableFit):
        self.table = table
        self.eps = np.zeros((1, 2))
        self.s = np.zeros((1, 2))
        self._status = np.array([ELASTIC])
        self.events: list[Event] = []
        self.largest_excursion = 0.0
        self.extrapolated = 0

    def _commit(self, s1: float, s3: float) -> bool:
        if not (math.isfinite(s1) and math.isfinite(s3)):
            raise InputError("stress", (s1, s3), "finite stresses [Pa]")
        h, ex_h = self.table.hydrostatic(s3)
        d, ex_d = self.table.evaluate(s3, s1 - s3) if s3 > 0 else (np.zeros(2), math.inf)
        excursion = max(ex_h, ex_d)
        values = {"sigma1": float(s1), "sigma3": float(s3), "excursion": excursion if math.isfinite(excursion) else None,
                  "reach": self.table.reach}
        lo, hi = self.table.sigma3_range
        where = (f"table: sigma3 {lo:.6g}..{hi:.6g} Pa, deviators up to each level's largest DEM point; "
                 f"policy {self.table.outside}, reach {self.table.reach:g}")
        if not self.table.allowed(excursion):
            self._status[0] = FAILED
            self.events.append(Event("surrogate_refused", values=values, detail="outside the DEM calibration " + where))
            return False
        if excursion > 0.0:
            self.extrapolated += 1
            if excursion > self.largest_excursion:
                self.largest_excursion = excursion
                self.events.append(Event("surrogate_extrapolated", values=values,
                                         detail="the table continued linearly outside its " + where))
        self.eps[0] = h + d
        self.s[0] = (s1, s3)
        self._status[0] = ELASTIC
        return True

    def hydrostatic(self, p) -> np.ndarray:
        p = float(np.broadcast_to(np.asarray(p, float), (1,))[0])
        if not (math.isfinite(p) and p >= 0):
            raise InputError("sigma3", p, "a confining pressure >= 0")
        return np.array([self._commit(p, p)])

    def solve_stress(self, s1, s3, active=None) -> np.ndarray:
        targets = one_set_targets(s1, s3, active)
        if targets is None:
            return np.zeros(1, bool)
        return np.array([self._commit(*targets)])

    def stress(self) -> np.ndarray:
        return self.s.copy()

    def status(self) -> np.ndarray:
        return self._status.copy()

    def open_contacts(self) -> np.ndarray:
        return np.zeros(1, int)

    def snapshot(self):
        return self.eps.copy(), self.s.copy(), self._status.copy()

    def restore(self, snap, mask) -> None:
        if bool(np.asarray(mask).ravel()[0]):
            for cur, val in zip((self.eps, self.s, self._status), snap):
                cur[:] = val
