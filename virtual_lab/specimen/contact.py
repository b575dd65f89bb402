"""Contact of two identical elastic spheres: Hertz normal, Mindlin–Deresiewicz tangential.

Closed forms (functions, vectorised with numpy) and the two history-carrying tangential laws:

* ``mindlin-deresiewicz`` — exact Mindlin–Deresiewicz (1953) response for any history of
  N and T (turning-point memory, wipe-out of nested loops, varying normal force, gross
  sliding and counter-sliding with the slide carried, contacts opening); see ``_kernels``.
* ``no-slip`` — the incremental no-slip Mindlin stiffness dT = 8 G*_M a(N) dδ capped at f N,
  the law of DEM codes (YADE ``HertzMindlin``, LAMMPS ``granular mindlin``, PFC Hertz model).

Symbols (SI): E Young's modulus [Pa], ν Poisson's ratio [-], f friction coefficient [-],
r sphere radius [m], N normal force [N], T tangential force [N], α approach of the centres
[m], δ tangential displacement of the centres [m], a contact radius [m].

References
----------
Report 99-1, Eq 2.1–2.4 (Hertz radius and approach, Mindlin stick radius and displacement).
Mindlin, R. D. & Deresiewicz, H. (1953) Elastic spheres in contact under varying oblique
forces. J. Appl. Mech. 20, 327–344.
Johnson, K. L. (1985) Contact Mechanics, §7.2–7.3 (Eq 7.40 energy per cycle, Fig 7.9 loops).
Popov, V. L. & Heß, M. (2015) Method of Dimensionality Reduction, ch. 5 (tangential contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numba import job
from ..errors import InputError
from . import _kernels as K
from ._libm import cbrt, expm1, log1p
from .names import TANGENTIAL_LAWS  # (also contact.TANGENTIAL_LAWS)

STATE_NAMES = {K.STICK: "stick", K.SLIP: "slip", K.SLIDING: "sliding", K.OPEN: "open"}
_NAMES = np.array([STATE_NAMES[k] for k in range(len(STATE_NAMES))], dtype=object)  # by code, for whole paths


def _as_array(name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InputError(name, value, "finite numbers")
    return arr


@dataclass(frozen=True)
class Material:
    """Elastic spheres: ``E`` [Pa] > 0, ``nu`` [-] in [0, 0.5), ``f`` [-] >= 0, ``r`` [m] > 0.

    Each may be an array (parameter sets); they broadcast together.
    """

    E: np.ndarray | float
    nu: np.ndarray | float
    f: np.ndarray | float
    r: np.ndarray | float

    UNITS = {"E": "Pa", "nu": "", "f": "", "r": "m"}
    RANGES = {"E": (0.0, None), "nu": (0.0, 0.5), "f": (0.0, None), "r": (0.0, None)}  # E, r > 0; nu < 0.5

    def __post_init__(self):
        E = _as_array("modulus", self.E)
        nu = _as_array("poisson", self.nu)
        f = _as_array("friction", self.f)
        r = _as_array("radius", self.r)
        if np.any(E <= 0):
            raise InputError("modulus", self.E, "E > 0")
        if np.any(nu < 0) or np.any(nu >= 0.5):
            raise InputError("poisson", self.nu, "0 <= nu < 0.5")
        if np.any(f < 0):
            raise InputError("friction", self.f, "f >= 0")
        if np.any(r <= 0):
            raise InputError("radius", self.r, "r > 0")
        for k, v in zip("E nu f r".split(), (E, nu, f, r)):
            object.__setattr__(self, k, v)

    @classmethod
    def _checked(cls, E, nu, f, r):
        """A Material of arrays already checked by another Material (no second check)."""
        new = object.__new__(cls)
        for k, v in zip("E nu f r".split(), (E, nu, f, r)):
            object.__setattr__(new, k, v)
        return new

    @property
    def G(self):
        """Shear modulus G = E / 2(1 + ν) [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def estar(self):
        """Contact modulus of two identical spheres E* = E / 2(1 − ν²) [Pa]."""
        return self.E / (2.0 * (1.0 - self.nu**2))

    @property
    def gp(self):
        """Tangential spring modulus (Popov's G*) of two identical spheres, 2G/(2 − ν) [Pa]."""
        return 2.0 * self.G / (2.0 - self.nu)

    @property
    def rstar(self):
        """Effective radius R* = r/2 [m]."""
        return 0.5 * self.r

    def broadcast(self, n: int | None = None):
        """Arrays (estar, gp, rstar, f) broadcast together (and to length ``n``)."""
        arrs = np.broadcast_arrays(self.estar, self.gp, self.rstar, self.f)
        if n is not None:
            arrs = [np.broadcast_to(a, (n,)) if a.ndim == 0 else np.broadcast_to(a.ravel(), (n,)) for a in arrs]
        return [np.ascontiguousarray(a, dtype=float) for a in arrs]


# --------------------------------------------------------------------------- closed forms
def hertz_radius(N, mat: Material):
    """Contact radius a = [3(1 − ν²) N r / 4E]^{1/3} [m] (Eq 2.1); 0 for N <= 0."""
    N = np.maximum(np.asarray(N, float), 0.0)
    return cbrt(3.0 * (1.0 - mat.nu**2) * N * mat.r / (4.0 * mat.E))


def hertz_approach(N, mat: Material):
    """Approach of the centres α = 2a²/r [m] (Eq 2.2)."""
    a = hertz_radius(N, mat)
    return 2.0 * a * a / mat.r


def hertz_force(alpha, mat: Material):
    """Normal force for an approach α (inverse of Eq 2.2) [N]; 0 for α <= 0."""
    alpha = np.maximum(np.asarray(alpha, float), 0.0)
    return (4.0 / 3.0) * mat.estar * np.sqrt(mat.rstar) * alpha**1.5


def _one_minus_pow(x, p):
    """1 − (1 − x)^p without cancellation for small x: −expm1(p log1p(−x))."""
    x = np.asarray(x, float)
    with np.errstate(divide="ignore"):
        return np.where(x >= 1.0, 1.0, -expm1(p * log1p(-np.minimum(x, 1.0))))


def _md_scale(N, mat):
    """3(2 − ν) f N / (8 G a) [m], the Mindlin displacement scale at full slip (= λ d)."""
    a = hertz_radius(N, mat)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(a > 0, 3.0 * (2.0 - mat.nu) * mat.f * N / (8.0 * mat.G * np.where(a > 0, a, 1.0)), 0.0)


def md_first_loading(N, T, mat: Material):
    """δ = 3(2 − ν) f N / 8Ga · [1 − (1 − T/fN)^{2/3}] at constant N (Eq 2.4) [m].

    Odd in T; |T| must not exceed fN (InputError).  Computed with expm1/log1p so that
    small T keeps full relative precision.
    """
    N = np.asarray(N, float)
    T = np.asarray(T, float)
    fN = mat.f * N
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(fN > 0, np.abs(T) / np.where(fN > 0, fN, 1.0), np.where(T == 0, 0.0, np.inf))
    if np.any(x > 1.0):
        raise InputError("T", T, "|T| <= f N (beyond it the contact slides)")
    return np.sign(T) * _md_scale(N, mat) * _one_minus_pow(x, 2.0 / 3.0)


def md_stick_radius(N, T, mat: Material):
    """c = a (1 − |T|/fN)^{1/3} [m] (Eq 2.3)."""
    x = np.abs(np.asarray(T, float)) / (mat.f * np.asarray(N, float))
    return hertz_radius(N, mat) * cbrt(np.clip(1.0 - x, 0.0, 1.0))


def md_unloading(N, T_star, T, mat: Material):
    """Unloading branch from the turning point T* at constant N (Masing rule) [m].

    δ = δ₁(T*) − 2 δ₁((T* − T)/2): Mindlin & Deresiewicz (1953) Eq (41); Johnson (1985)
    Eq 7.55.  δ₁ is the first-loading curve (Eq 2.4).
    """
    return md_first_loading(N, T_star, mat) - 2.0 * md_first_loading(N, 0.5 * (np.asarray(T_star) - np.asarray(T)), mat)


def md_reloading(N, T_star, T, mat: Material):
    """Reloading branch from the lower turning point −T* at constant N [m]: −δ_unload(−T)."""
    return -md_unloading(N, T_star, -np.asarray(T, float), mat)


def md_energy_per_cycle(N, T_amp, mat: Material):
    """Energy dissipated per full cycle ±T* at constant N [J] (Johnson 1985, Eq 7.59).

    W = 9(2 − ν) f² N² / (5 G a) · [1 − (1 − x)^{5/3} − (5x/6)(1 + (1 − x)^{2/3})],
    x = T*/fN (two identical spheres; DESIGN.md "Physics notes").
    """
    N = np.asarray(N, float)
    x = np.asarray(T_amp, float) / (mat.f * N)
    a = hertz_radius(N, mat)
    bracket = _one_minus_pow(x, 5.0 / 3.0) - (5.0 * x / 6.0) * (2.0 - _one_minus_pow(x, 2.0 / 3.0))
    return 9.0 * (2.0 - mat.nu) * mat.f**2 * N**2 / (5.0 * mat.G * a) * bracket


def noslip_proportional_delta(N, T, mat: Material):
    """No-slip law under proportional loading T = λN from zero: δ = 3(2 − ν) T / (8 G a) [m]."""
    a = hertz_radius(N, mat)
    return 3.0 * (2.0 - mat.nu) * np.asarray(T, float) / (8.0 * mat.G * a)


# --------------------------------------------------------------------------- history laws
class ContactState:
    """History of ``n`` contacts (explicit state object; arrays of length n).

    Attributes: ``alpha`` approach [m], ``delta`` tangential displacement [m], ``N``, ``T``
    forces [N], ``slide`` accumulated slide displacement [m] (Eq 3.5's S), ``dissipated``
    energy [J], ``state`` last-step slip code (see ``STATE_NAMES``), ``stick_depth`` depth of
    the stick-zone edge after the last step [m]; for the Mindlin–Deresiewicz law also the
    breakpoints ``ys``, ``ws`` (n, capacity) and their counts ``nbk``.
    """

    def __init__(self, n: int, capacity: int = 16):
        self.n = int(n)
        self.alpha = np.zeros(n)
        self.delta = np.zeros(n)
        self.N = np.zeros(n)
        self.T = np.zeros(n)
        self.slide = np.zeros(n)
        self.dissipated = np.zeros(n)
        self.state = np.full(n, K.OPEN, dtype=np.int64)
        self.stick_depth = np.zeros(n)
        self.ys = np.zeros((n, capacity))
        self.ws = np.zeros((n, capacity))
        self.nbk = np.ones(n, dtype=np.int64)

    def copy(self) -> "ContactState":
        new = ContactState.__new__(ContactState)
        new.__dict__ = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}
        return new

    def grow(self):
        """Double the breakpoint capacity (memory grows only with the surviving history)."""
        cap = self.ys.shape[1]
        for name in ("ys", "ws"):
            old = getattr(self, name)
            new = np.zeros((self.n, 2 * cap))
            new[:, :cap] = old
            setattr(self, name, new)

    @property
    def state_names(self):
        return [STATE_NAMES[int(s)] for s in self.state]


class TangentialLaw:
    """Common interface: ``new_state(n)``, ``step_force`` and ``step_displacement``."""

    name = ""

    def __init__(self, mat: Material):
        self.mat = mat

    def new_state(self, n: int) -> ContactState:
        return ContactState(n)

    def _arrays(self, n):
        cache = self.__dict__.setdefault("_broadcast_cache", {})
        if n not in cache:
            cache[n] = self.mat.broadcast(n)
        return cache[n]

    def stiffness(self, st: ContactState):
        """Instantaneous no-slip tangential stiffness 2 G_p a [N/m] (upper bound)."""
        estar, gp, rstar, f = self._arrays(st.n)
        return 2.0 * gp * np.sqrt(rstar * st.alpha)


class MindlinDeresiewicz(TangentialLaw):
    """Exact Mindlin–Deresiewicz tangential law with complete history."""

    name = "mindlin-deresiewicz"

    def _run(self, st, alpha_new, x, force_mode, N_new=None):
        estar, gp, rstar, f = self._arrays(st.n)
        alpha_new = np.ascontiguousarray(np.broadcast_to(alpha_new, (st.n,)), dtype=float)
        x = np.ascontiguousarray(np.broadcast_to(x, (st.n,)), dtype=float)
        N_new = np.zeros(st.n) if N_new is None else np.ascontiguousarray(np.broadcast_to(N_new, (st.n,)), dtype=float)
        while True:
            trial = st.copy()
            cap = trial.ys.shape[1]
            bad = K.md_step(
                trial.ys, trial.ws, trial.nbk, trial.alpha, trial.delta, trial.slide, trial.dissipated,
                trial.T, trial.N, trial.state, trial.stick_depth, estar, gp, rstar, f, alpha_new, x,
                force_mode, np.empty(2 * cap + 8), np.empty(2 * cap + 8), N_new,
            )
            if bad < 0:
                st.__dict__.update(trial.__dict__)
                return st
            st.grow()

    def step_force(self, st: ContactState, N, T) -> ContactState:
        """Advance to forces (N, T) [N] along a straight step in (α, δ); returns ``st``.

        |T| >= fN leaves the contact at gross-sliding onset (state ``sliding``, |T| = fN:
        under force control the slide displacement is indeterminate).
        """
        N = _as_array("N", N)
        alpha_new = np.where(N > 0, hertz_approach(np.maximum(N, 0.0), self.mat), 0.0)
        alpha_new = np.broadcast_to(alpha_new, (st.n,))
        return self._run(st, alpha_new, _as_array("T", T), True, np.maximum(N, 0.0))

    def step_displacement(self, st: ContactState, alpha, delta) -> ContactState:
        """Advance to displacements (α, δ) [m]; gross sliding carries the slide (Eq 3.5)."""
        return self._run(st, _as_array("alpha", alpha), _as_array("delta", delta), False)

    def trial_force(self, st: ContactState, alpha, delta):
        """T [N] that ``step_displacement(st, alpha, delta)`` would give, without changing st."""
        estar, gp, rstar, f = self._arrays(st.n)
        alpha = np.ascontiguousarray(np.broadcast_to(alpha, (st.n,)), dtype=float)
        step = np.ascontiguousarray(np.broadcast_to(delta, (st.n,)) - st.delta, dtype=float)
        out = np.empty(st.n)
        K.md_evaluate(st.ys, st.ws, st.nbk, st.alpha, estar, gp, rstar, f, alpha, step, out)
        return out

    def stored_energy(self, st: ContactState):
        """Elastic energy in the tangential field [J]."""
        estar, gp, rstar, f = self._arrays(st.n)
        out = np.empty(st.n)
        K.md_stored_energy(st.ys, st.ws, st.nbk, gp, rstar, out)
        return out


class NoSlip(TangentialLaw):
    """Incremental no-slip Mindlin stiffness capped at f·N (DEM codes' law)."""

    name = "no-slip"

    def _run(self, st, alpha_new, x, force_mode):
        estar, gp, rstar, f = self._arrays(st.n)
        alpha_new = np.ascontiguousarray(np.broadcast_to(alpha_new, (st.n,)), dtype=float)
        x = np.ascontiguousarray(np.broadcast_to(x, (st.n,)), dtype=float)
        K.noslip_step(st.alpha, st.delta, st.slide, st.dissipated, st.T, st.N, st.state,
                      estar, gp, rstar, f, alpha_new, x, force_mode)
        return st

    def step_force(self, st, N, T):
        N = _as_array("N", N)
        alpha_new = np.broadcast_to(np.where(N > 0, hertz_approach(np.maximum(N, 0.0), self.mat), 0.0), (st.n,))
        return self._run(st, alpha_new, _as_array("T", T), True)

    def step_displacement(self, st, alpha, delta):
        return self._run(st, _as_array("alpha", alpha), _as_array("delta", delta), False)

    def trial_force(self, st, alpha, delta):
        trial = st.copy()
        self.step_displacement(trial, alpha, delta)
        return trial.T

    def stored_energy(self, st):
        """T²/(2 k_t) [J] at the current stiffness (the law is not hyperelastic when N varies)."""
        k = self.stiffness(st)
        return np.where(k > 0, st.T**2 / (2.0 * np.where(k > 0, k, 1.0)), 0.0)


def make_law(name: str, mat: Material) -> TangentialLaw:
    """Tangential law by name: ``mindlin-deresiewicz`` or ``no-slip``."""
    if name == "mindlin-deresiewicz":
        return MindlinDeresiewicz(mat)
    if name == "no-slip":
        return NoSlip(mat)
    raise InputError("tangential", name, "one of " + ", ".join(TANGENTIAL_LAWS))


def contact_path(mat: Material, N_path, T_path, tangential: str = "mindlin-deresiewicz", *, reference: bool = False):
    """Drive one contact along points (N_k, T_k) [N]; returns a dict of arrays per point.

    Keys: ``N``, ``T`` (carried) [N], ``alpha``, ``delta``, ``slide`` [m], ``stick_radius``
    [m], ``state`` (names), ``dissipated`` [J].  Each step is straight in (α, δ).
    ``reference``: solve the force steps by the bracketing method of before (the closed form
    agrees with it to rounding: tests/unit/specimen/test_force_steps.py).
    """
    N_path = np.ascontiguousarray(_as_array("N", N_path), dtype=float).ravel()
    T_path = np.ascontiguousarray(_as_array("T", T_path), dtype=float).ravel()
    if N_path.shape != T_path.shape:
        raise InputError("path", (N_path.size, T_path.size), "as many N values as T values")
    if mat.E.ndim or mat.nu.ndim or mat.f.ndim or mat.r.ndim:
        raise InputError("material", mat, "scalar parameters for a single contact path")
    # a job of one unit a point (56 us of CPU a point interpreted, against the curves' 10-430 us a
    # unit: docs/performance.md, "Start-up", third pass): a short path runs without numba
    with job(N_path.size):
        _check_within_hertz(mat, N_path)
        values = _drive_path(mat, N_path, T_path, tangential, reference)
        _check_carried(mat, N_path, T_path, values)
    return values


def _check_carried(mat: Material, N_path, T_path, values: dict) -> None:
    """Floating-point overflow beyond the Hertz check (extreme products of E, r and N) shows as
    a value that is not finite, or a contact that does not carry the forces asked for: a closed
    contact carries N, and T unless it slides (then |T| = f N).  Either is refused, never
    printed."""
    allowed = "forces, modulus and radius whose contact mechanics stay within floating point"
    n_max = float(np.max(np.abs(N_path), initial=0.0))
    for key, v in values.items():
        if key != "state" and not np.all(np.isfinite(v)):
            raise InputError("N", n_max, f"{allowed} (the {key} overflows here)")
    state = np.asarray(values["state"], dtype=object)
    asked_N = np.maximum(N_path, 0.0)
    closed = state != "open"
    sliding = state == "sliding"
    T = np.asarray(values["T"], float)
    # rounding is relative to the largest force of the path (a contact unloaded to nearly nothing
    # keeps the rounding of its loaded state)
    scale = max(float(np.max(np.abs(T_path), initial=0.0)), float(mat.f) * n_max, 1e-9 * n_max) + 1e-300
    # a force so small that its Hertz approach underflows to 0 may rightly leave the contact open
    with np.errstate(over="ignore"):  # an overflowing approach is inf, which is > 0: refused
        approach = hertz_approach(asked_N, mat)
    wrong = (~closed & (approach > 0)) | (closed & ~sliding & (np.abs(T - T_path) > 1e-6 * scale)) \
        | (sliding & (np.abs(np.abs(T) - float(mat.f) * asked_N) > 1e-6 * scale))
    if np.any(wrong):
        k = int(np.argmax(wrong))
        raise InputError("N", n_max, f"{allowed} (at point {k + 1} the contact would carry N = "
                                     f"{float(values['N'][k]):.6g} N, T = {float(T[k]):.6g} N)")


#: largest approach of the centres over the sphere radius the contact command accepts: Hertz's
#: theory wants alpha << r; beyond alpha = r the spheres would have passed through each other
#: (and the closed forms overflow: E = 1e-300 psi gave a dissipated energy of inf)
MAX_APPROACH_OVER_RADIUS = 1.0


def _check_within_hertz(mat: Material, N_path) -> None:
    """Refuse a path whose largest normal force N_max would push the spheres an approach
    alpha > r together, N_max > (4/3) E* sqrt(R*) r^1.5 (inverse of Eq 2.2 at alpha = r),
    naming the modulus (or, when no finite modulus is enough, the radius, then the forces) and
    the range that is allowed; worked in logarithms so that extreme values cannot overflow."""
    n_max = float(np.max(N_path, initial=0.0))
    if n_max <= 0.0:
        return
    estar_per_e = 1.0 / (2.0 * (1.0 - float(mat.nu) ** 2))
    # log of the largest force the material carries within alpha <= r, and of the one asked for
    log_capacity = (math.log(4.0 / 3.0) + math.log(float(mat.E)) + math.log(estar_per_e)
                    + 0.5 * math.log(float(mat.rstar)) + 1.5 * math.log(MAX_APPROACH_OVER_RADIUS * float(mat.r)))
    excess = math.log(n_max) - log_capacity  # > 0: too much force for this E and r
    if excess <= 0.0:
        return
    why = (f"(Hertz contact: the approach of the centres under the largest normal force, N = {n_max:.6g} N, "
           f"must stay below the sphere radius r = {float(mat.r):.6g} m)")
    e_min = _exp(math.log(float(mat.E)) + excess)
    if math.isfinite(e_min):
        raise InputError("modulus", float(mat.E), f"E >= {e_min:.6g} Pa for this path and radius {why}")
    r_min = _exp(math.log(float(mat.r)) + excess / 2.0)  # the capacity goes as r^2
    if math.isfinite(r_min):
        raise InputError("radius", float(mat.r), f"r >= {r_min:.6g} m for this path and modulus {why}")
    raise InputError("N", n_max, f"normal forces up to {_exp(log_capacity):.6g} N for this modulus and radius {why}")


def _exp(x: float) -> float:
    """exp(x), inf when it overflows."""
    return math.exp(x) if x < 709.0 else math.inf


def _drive_path(mat: Material, N_path, T_path, tangential: str, reference: bool) -> dict:
    if tangential == "mindlin-deresiewicz":
        cap = 16
        while True:
            out, bad, maxnb = K.md_path(N_path, T_path, float(mat.estar), float(mat.gp), float(mat.rstar), float(mat.f), cap,
                                        bool(reference))
            if bad < 0:
                break
            cap *= 4
        return {
            "N": np.where(out[:, 3] == K.OPEN, 0.0, np.maximum(N_path, 0.0)),
            "T": out[:, 5],
            "alpha": out[:, 0],
            "delta": out[:, 1],
            "slide": out[:, 6],
            "stick_radius": out[:, 2],
            "state": _NAMES[out[:, 3].astype(np.int64)].tolist(),
            "dissipated": out[:, 4],
            "max_breakpoints": int(maxnb),
        }
    law = make_law(tangential, mat)
    st = law.new_state(1)
    rows = {k: [] for k in ("N", "T", "alpha", "delta", "slide", "stick_radius", "state", "dissipated")}
    for Nk, Tk in zip(N_path, T_path):
        law.step_force(st, Nk, Tk)
        rows["N"].append(st.N[0])
        rows["T"].append(st.T[0])
        rows["alpha"].append(st.alpha[0])
        rows["delta"].append(st.delta[0])
        rows["slide"].append(st.slide[0])
        a = float(np.sqrt(mat.rstar * st.alpha[0]))
        rows["stick_radius"].append(0.0 if st.state[0] == K.SLIDING else a)
        rows["state"].append(STATE_NAMES[int(st.state[0])])
        rows["dissipated"].append(st.dissipated[0])
    return {k: (np.array(v) if k != "state" else v) for k, v in rows.items()}
