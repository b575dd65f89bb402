"""Specimen models of the particulate arrays, vectorised over P parameter sets.

Two formulations (DESIGN.md "The specimen"):

* :class:`ConsistentModel` — any :class:`~virtual_lab.specimen.arrays.Lattice`: affine
  kinematics, Love–Weber stresses, full contact history by a tangential law; stress-
  controlled steps solved for the strains by a damped Newton iteration, so statically
  indeterminate arrays (dense planar with F0, fcc) are solved by compatibility.
* :class:`PublishedModel` — the report's equations as printed (Eq 2.2, 2.4, 3.3–3.4,
  3.8–3.18, OCR sign errors corrected, see docs/specimen.md), closed form.

Both expose the same interface, used by the drivers:
``hydrostatic(p)``, ``solve_stress(s1, s3)``, ``solve_oned(s1)``, and report per set a
status code: 0 elastic (no contact slipped), 1 slipping, 2 sliding (some contact in gross
sliding, equilibrium still held), 3 failed (no equilibrium: collapse).
Strains are total from the stress-free state, compression positive; stresses in Pa.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from . import _kernels as K
from . import _path_kernels as PK
from ._libm import power
from .arrays import Lattice, contact_families, get_lattice
from .base import SequentialPath, path_targets
from .contact import Material, MindlinDeresiewicz, _one_minus_pow, hertz_approach, hertz_force, make_law, md_first_loading

ELASTIC, SLIPPING, SLIDING, FAILED = 0, 1, 2, 3
STATUS_NAMES = {ELASTIC: "elastic", SLIPPING: "slipping", SLIDING: "sliding", FAILED: "failed"}


class ConsistentModel:
    """Affine / Love–Weber model of a lattice with history-carrying contacts.

    Solves run compiled over the lattice's contact families (``_path_kernels``); with
    ``reference = True`` the model solves contact by contact, and the no-slip law by the Python
    Newton iteration it had before it was compiled — the reference the tests compare against
    (the drivers then run point by point: ``drivers._path_driver_reference``).
    """

    formulation = "consistent"
    can_unload = True  # full Mindlin–Deresiewicz (or no-slip) contact history
    reference = False

    def __init__(self, lattice: Lattice | str, mat: Material, tangential: str = "mindlin-deresiewicz"):
        self.lattice = get_lattice(lattice) if isinstance(lattice, str) else lattice
        E, nu, f, r = np.broadcast_arrays(mat.E, mat.nu, mat.f, mat.r)
        self.P = int(np.size(E))
        C = self.lattice.n_contacts
        self.C = C
        # (mat checked its values: the per-set and per-contact copies need no second check)
        self.set_material = Material._checked(*(np.array(a, dtype=float).ravel() for a in (E, nu, f, r)))
        rep = lambda a: np.repeat(np.ravel(a), C)  # noqa: E731  (per-contact copy of a per-set value)
        self.mat = Material._checked(rep(E), rep(nu), rep(f), rep(r))
        self.law = make_law(tangential, self.mat)
        self.tangential = tangential
        a1, a3, b1, b3 = self.lattice.coefficients(self.set_material.r)
        self.coef = (a1, a3, b1, b3)  # (P, C) each
        self.V = self.lattice.volume(self.set_material.r)  # (P,)
        self.dim = self.lattice.dim
        self.state = self.law.new_state(self.P * C)
        self.eps = np.zeros((self.P, 2))
        self._J = None  # last converged Jacobian dσ/dε (predictor for the next solve)
        self.families = contact_families(a1, a3, b1, b3, self.lattice.families)  # (rep, sgn, crep) per contact
        self._law_code = PK.MD if isinstance(self.law, MindlinDeresiewicz) else PK.NOSLIP

    # ------------------------------------------------------------------ compiled-kernel arguments
    def _kernel_args(self, families=None):
        """(S, M, L): the state, material and lattice tuples of the ``_path_kernels`` solves."""
        st = self.state
        S = (st.ys, st.ws, st.nbk, st.alpha, st.delta, st.slide, st.dissipated, st.T, st.N, st.state, st.stick_depth)
        M = self._material_args(st.n)
        lat = self.__dict__.get("_lattice_args")
        if lat is None:
            lat = tuple(np.ascontiguousarray(c, dtype=float) for c in self.coef) + (np.ascontiguousarray(self.V, dtype=float),)
            self._lattice_args = lat
        if families is None:
            families = self._identity_families() if self.reference else self.families
        return S, M, lat + tuple(families)

    def _identity_families(self):
        """Every contact its own family: the solves contact by contact (the reference)."""
        C = self.C
        return np.arange(C, dtype=np.int64), np.ones(C), np.arange(C, dtype=np.int64)

    def _material_args(self, n):
        """(E*, G_p, R*, f) per contact and the products the trial steps use: (4/3) E* √R*,
        f E*/G_p, 2 G_p √R* (computed as the kernels compute them, so the same doubles)."""
        cache = self.__dict__.setdefault("_material_cache", {})
        if n not in cache:
            estar, gp, rstar, f = self.law._arrays(n)
            cache[n] = (estar, gp, rstar, f, (4.0 / 3.0) * estar * np.sqrt(rstar), f * estar / gp, 2.0 * gp * np.sqrt(rstar))
        return cache[n]

    def _run_sets(self, oned, targets, eps3, x0, active):
        """Solve and commit through a ``_path_kernels`` set solve, growing the breakpoint
        memory when a contact runs out of it (the sets committed so far stay committed)."""
        ok = np.zeros(self.P, dtype=np.int64)
        sol = np.ascontiguousarray(x0, dtype=float).copy()
        act = np.ascontiguousarray(active, dtype=np.bool_)
        start = 0
        while True:
            S, M, L = self._kernel_args()
            bad = PK.solve_sets(self._law_code, oned, S, M, L, self.dim, self.C, targets, eps3, self.eps, sol, act,
                                1e-12, ok, start)
            if bad < 0:
                return ok.astype(bool) & active
            self.state.grow()
            start = int(bad)  # 0: the first set ran out, solve again (same result)

    # ------------------------------------------------------------------ kinematics/statics
    def _displacements(self, x):
        a1, a3, b1, b3 = self.coef
        alpha = a1 * x[:, :1] + a3 * x[:, 1:]
        delta = b1 * x[:, :1] + b3 * x[:, 1:]
        return alpha.ravel(), delta.ravel()

    def _stress_from_forces(self, N, T):
        a1, a3, b1, b3 = self.coef
        N = N.reshape(self.P, self.C)
        T = T.reshape(self.P, self.C)
        s1 = (N * a1 + T * b1).sum(axis=1) / self.V
        s3 = (N * a3 + T * b3).sum(axis=1) / (self.V * (self.dim - 1))
        return np.stack([s1, s3], axis=1)

    def stress_trial(self, x):
        """Stresses (P, 2) [Pa] after a straight step from the committed state to strains x."""
        alpha, delta = self._displacements(x)
        N = hertz_force(alpha, self.mat)
        T = self.law.trial_force(self.state, alpha, delta)
        return self._stress_from_forces(N, T)

    def stress(self):
        """Stresses (P, 2) [Pa] of the committed state."""
        return self._stress_from_forces(self.state.N, self.state.T)

    def _commit(self, x, mask):
        if not np.any(mask):
            return
        alpha, delta = self._displacements(x)
        all_ok = bool(np.all(mask))
        keep = None if all_ok else self.state.copy()
        self.law.step_displacement(self.state, alpha, delta)
        # restore the sets that did not converge (their step is not taken)
        bad = np.repeat(~mask, self.C)
        if not all_ok:
            for name, val in keep.__dict__.items():
                if isinstance(val, np.ndarray) and val.shape[:1] == (self.state.n,):
                    cur = getattr(self.state, name)
                    if cur.shape == val.shape:
                        cur[bad] = val[bad]
                    else:  # breakpoint arrays grew during the step
                        cur[bad, : val.shape[1]] = val[bad]
                        cur[bad, val.shape[1]:] = 0.0
        self.eps[mask] = x[mask]

    def status(self):
        st = self.state.state.reshape(self.P, self.C)
        out = np.full(self.P, ELASTIC)
        out[np.any(st == K.SLIP, axis=1)] = SLIPPING
        out[np.any(st == K.SLIDING, axis=1)] = SLIDING
        return out

    def snapshot(self):
        """A copy of the committed state (for event location by re-solving)."""
        return self.state.copy(), self.eps.copy()

    def restore(self, snap, mask):
        """Put the sets in ``mask`` back to a snapshot."""
        state, eps = snap
        rows = np.repeat(mask, self.C)
        for name, val in state.__dict__.items():
            if isinstance(val, np.ndarray) and val.shape[:1] == (self.state.n,):
                cur = getattr(self.state, name)
                if cur.shape[1:] != val.shape[1:]:
                    val = np.pad(val, [(0, 0)] + [(0, cur.shape[1] - val.shape[1])])
                cur[rows] = val[rows]
        self.eps[mask] = eps[mask]

    def open_contacts(self):
        """Number of open contacts per set."""
        return np.sum(self.state.state.reshape(self.P, self.C) == K.OPEN, axis=1)

    def contact_forces(self):
        return self.state.N.reshape(self.P, self.C).copy(), self.state.T.reshape(self.P, self.C).copy()

    # ------------------------------------------------------------------ Newton solver
    def _newton(self, residual, x0, scale_r, active, max_iter=60, tol=1e-12, J0=None):
        """Damped Newton on 2 unknowns per set (vectorised); returns (x, converged, J).

        The Jacobian (forward differences) is kept while the residual falls by 10x per
        iteration (chord steps) and recomputed otherwise; ``J0`` seeds it.
        """
        x = x0.copy()
        R = residual(x)
        conv = np.zeros(self.P, bool)
        conv[~active] = True
        xs = np.maximum(np.abs(x).max(axis=1, keepdims=True), 1e-12)
        active = active.copy()
        J = None if J0 is None else J0.copy()
        fresh = False
        r_prev = None
        for _ in range(max_iter):
            rn = np.abs(R).max(axis=1) / scale_r
            conv |= rn <= tol
            todo = ~conv
            if not np.any(todo):
                break
            slow = r_prev is not None and np.any(todo & (rn > 0.1 * r_prev))
            if J is None or slow and not fresh:
                J = np.empty((self.P, 2, 2))
                for j in range(2):
                    h = np.zeros_like(x)
                    h[:, j] = 1e-9 * xs[:, 0]
                    J[:, :, j] = (residual(x + h) - R) / h[:, j : j + 1]
                fresh = True
            else:
                fresh = False
            r_prev = rn
            det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
            ok = np.isfinite(det) & (np.abs(det) > 0)
            safe = np.where(ok, det, 1.0)
            dx0 = -(J[:, 1, 1] * R[:, 0] - J[:, 0, 1] * R[:, 1]) / safe
            dx1 = -(-J[:, 1, 0] * R[:, 0] + J[:, 0, 0] * R[:, 1]) / safe
            dx = np.stack([dx0, dx1], axis=1)
            dx[~(todo & ok)] = 0.0
            # limit the step to keep contacts from jumping far (and from NaN)
            lim = 0.5 * xs + 1e-12
            big = np.abs(dx).max(axis=1, keepdims=True)
            dx = np.where(big > lim, dx * (lim / np.maximum(big, 1e-300)), dx)
            step = np.ones(self.P)
            xn = x + dx
            Rn = residual(xn)
            for _ls in range(20):
                worse = todo & ok & (np.abs(Rn).max(axis=1) > np.abs(R).max(axis=1) * (1 - 1e-4 * step))
                if not np.any(worse):
                    break
                step = np.where(worse, 0.5 * step, step)
                xn = np.where(worse[:, None], x + step[:, None] * dx, xn)
                Rn = np.where(worse[:, None], residual(xn), Rn)
            # a set whose line search could not reduce the residual even with a fresh
            # Jacobian has no nearby equilibrium (e.g. beyond collapse): stop iterating it
            worse_now = todo & ok & (np.abs(Rn).max(axis=1) > np.abs(R).max(axis=1))
            if np.any(worse_now) and not fresh:
                J = None  # retry with a fresh Jacobian before giving up
                r_prev = None
                continue
            stalled = worse_now
            stalled |= todo & ~ok
            active = active & ~stalled
            conv |= stalled
            x = np.where((todo & ok & ~stalled)[:, None], xn, x)
            R = np.where((todo & ok & ~stalled)[:, None], Rn, R)
            xs = np.maximum(np.abs(x).max(axis=1, keepdims=True), 1e-12)
        rn = np.abs(R).max(axis=1) / scale_r
        return x, (rn <= 1e3 * tol) & active, J

    # ------------------------------------------------------------------ public steps
    def hydrostatic(self, p):
        """Load from the stress-free state to σ1 = σ3 = p [Pa] (one proportional step)."""
        p = np.broadcast_to(np.asarray(p, float), (self.P,))
        if np.any(p < 0):
            raise InputError("sigma3", p, "a confining pressure >= 0")
        self.state = self.law.new_state(self.P * self.C)
        self.eps[:] = 0.0
        self._J = None
        if np.all(p == 0):
            return np.ones(self.P, bool)
        # isotropic guess: for isotropic fabric N = p V / (2r Σ n·n / D) on every contact
        a1, a3, b1, b3 = self.coef
        Nguess = p * self.V * self.dim / (2.0 * self.set_material.r * self.C)
        alpha = hertz_approach(Nguess, self.set_material)
        e0 = alpha / (2.0 * self.set_material.r)
        return self.solve_stress(p, p, guess=np.stack([e0, e0], axis=1))

    def solve_stress(self, s1, s3, guess=None, active=None):
        """Strains that carry stresses (s1, s3) [Pa]; commits converged sets, returns them."""
        if self.reference and self._law_code == PK.NOSLIP:
            return self._solve_stress_python(s1, s3, guess, active)
        target = np.stack([np.broadcast_to(np.asarray(s1, float), (self.P,)),
                           np.broadcast_to(np.asarray(s3, float), (self.P,))], axis=1)
        active = np.ones(self.P, bool) if active is None else active
        x0 = self._extrapolated_guess(target, self.eps.copy()) if guess is None else guess
        # equilibrium to 1e-12 of the stress itself, compiled, one trial per contact family
        return self._run_sets(False, target, target[:, 1].copy(), x0, active)

    def _solve_stress_python(self, s1, s3, guess=None, active=None):
        """``solve_stress`` of the no-slip law as before it was compiled: the Python Newton
        iteration with the tangent predictor (the reference)."""
        target = np.stack([np.broadcast_to(np.asarray(s1, float), (self.P,)),
                           np.broadcast_to(np.asarray(s3, float), (self.P,))], axis=1)
        scale = np.maximum(np.abs(target).max(axis=1), 1e-300)
        active = np.ones(self.P, bool) if active is None else active
        x0 = self.eps.copy() if guess is None else guess
        J0 = None
        if guess is None:
            if self._J is not None:
                # predictor: the last converged tangent from the committed state
                J0 = self._J
                d = target - self.stress()
                det = J0[:, 0, 0] * J0[:, 1, 1] - J0[:, 0, 1] * J0[:, 1, 0]
                okd = np.isfinite(det) & (np.abs(det) > 0)
                sd = np.where(okd, det, 1.0)
                dx = np.stack([(J0[:, 1, 1] * d[:, 0] - J0[:, 0, 1] * d[:, 1]) / sd,
                               (-J0[:, 1, 0] * d[:, 0] + J0[:, 0, 0] * d[:, 1]) / sd], axis=1)
                x0 = np.where(okd[:, None], self.eps + dx, self._extrapolated_guess(target, x0))
            else:
                x0 = self._extrapolated_guess(target, x0)
        x, ok, J = self._newton(lambda x: self.stress_trial(x) - target, x0, scale, active, J0=J0)
        ok &= self._equilibrium_ok(x, target, scale)
        self._commit(x, ok)
        if J is not None and np.all(np.isfinite(J)) and np.all(ok):
            self._J = J
        elif not np.all(ok):
            self._J = None  # near a failure the old tangent is a poor predictor
        return ok

    def solve_stress_path(self, s1, s3):
        """A sequence of ``solve_stress`` steps: level l carries (s1[l], s3[l]) [Pa] (arrays of
        length L, or (L, P)).  Returns (eps, n): ``eps`` (n, P, 2) the strains after each level
        committed, n <= L the number committed — the path stops before the first level at which
        some set finds no equilibrium (that level is committed for no set; ``solve_stress`` then
        tells which sets fail).  The committed state is that of n sequential ``solve_stress``
        calls, to the solver's tolerance (1e-12 of the stress); the whole path runs compiled,
        without Python between the levels."""
        if self.reference and self._law_code == PK.NOSLIP:
            return SequentialPath.solve_stress_path(self, s1, s3)
        targets = path_targets(self.P, s1, s3)
        L = targets.shape[0]
        eps = np.empty((L, self.P, 2))
        done = 0
        while done < L:
            S, M, lat = self._kernel_args()
            n, reason = PK.stress_path(self._law_code, S, M, lat, self.dim, self.C, np.ascontiguousarray(targets[done:]),
                                       self.eps, 1e-12, 60, eps[done:])
            done += int(n)
            if reason == 2:
                self.state.grow()  # the breakpoint memory ran out: the level is retried with room
                continue
            if reason == 1:
                break
        return eps[:done], done

    def solve_oned(self, s1, eps3, active=None):
        """Strain ε1 with ε3 = eps3 held (one-dimensional compression) carrying σ1 = s1."""
        if self.reference and self._law_code == PK.NOSLIP:
            return self._solve_oned_python(s1, eps3, active)
        s1 = np.ascontiguousarray(np.broadcast_to(np.asarray(s1, float), (self.P,)))
        eps3 = np.ascontiguousarray(np.broadcast_to(np.asarray(eps3, float), (self.P,)))
        active = np.ones(self.P, bool) if active is None else active
        x0 = self.eps.copy()
        x0[:, 1] = eps3
        s_now = self.stress()[:, 0]
        x0[:, 0] = np.where(s_now > 0, self.eps[:, 0] * power(np.maximum(s1, 1e-300) / np.where(s_now > 0, s_now, 1.0), 2 / 3), self.eps[:, 0])
        return self._run_sets(True, np.stack([s1, s1], axis=1), eps3, x0, active)

    def _solve_oned_python(self, s1, eps3, active=None):
        """``solve_oned`` of the no-slip law as before it was compiled: the Python Newton
        iteration (the reference)."""
        s1 = np.broadcast_to(np.asarray(s1, float), (self.P,))
        eps3 = np.broadcast_to(np.asarray(eps3, float), (self.P,))
        scale = np.maximum(np.abs(s1), 1e-300)
        active = np.ones(self.P, bool) if active is None else active
        es = np.maximum(np.abs(self.eps).max(axis=1), 1e-12)

        def residual(x):
            st = self.stress_trial(x)
            return np.stack([st[:, 0] - s1, (x[:, 1] - eps3) / es * scale], axis=1)

        x0 = self.eps.copy()
        x0[:, 1] = eps3
        s_now = self.stress()[:, 0]
        x0[:, 0] = np.where(s_now > 0, self.eps[:, 0] * power(np.maximum(s1, 1e-300) / np.where(s_now > 0, s_now, 1.0), 2 / 3), self.eps[:, 0])
        x, ok, _ = self._newton(residual, x0, scale, active)
        self._commit(x, ok)
        return ok

    def _extrapolated_guess(self, target, x0):
        s_now = self.stress()
        # Hertzian scaling of the current strain toward the target's mean stress
        m_now = s_now.mean(axis=1)
        m_t = target.mean(axis=1)
        fac = np.where((m_now > 0) & (m_t > 0), power(np.maximum(m_t, 1e-300) / np.where(m_now > 0, m_now, 1.0), 2 / 3), 1.0)
        return x0 * fac[:, None]

    def _equilibrium_ok(self, x, target, scale):
        st = self.stress_trial(x)
        return np.all(np.isfinite(st), axis=1) & (np.abs(st - target).max(axis=1) <= 1e-9 * scale)


# ============================================================================ published
class PublishedModel(SequentialPath):
    """The report's closed-form equations (Chapter III), vectorised over P sets.

    Coefficients per array: N = r² (n1 σ1 + n3 σ3), T = r² (t1 σ1 + t3 σ3), and strains
    ε1 = (e1a Δα + e1d Δδ)/r, ε3 = (e3a Δα + e3d Δδ)/r with Δ from the hydrostatic state.
    δ(N, T) is Eq 2.4 (Eq 3.16) for the loose arrays; for the dense planar array Eq 3.12,
    reconstructed as the Mindlin–Deresiewicz reloading branch from the lowest tangential
    force T_L = −f N0 (Appendix A: at the hydrostatic state the inclined contacts are at
    the friction limit, the excess carried by F0):
    δ = 3(2−ν) fN / 8Ga · 2 [1 − (1 − (T − T_L)/2fN)^{2/3}].
    """

    formulation = "published"
    can_unload = False  # the report's equations describe first loading only
    COEFFS = {
        #               n1      n3      t1     t3      e1a     e1d     e3a     e3d
        "loose-planar": (2.0, 2.0, 2.0, -2.0, 0.5, 0.5, 0.5, -0.5),  # Eq 3.3, 3.4, 3.8, 3.9
        "dense-planar": (np.sqrt(3.0), np.sqrt(3.0), 1.0, -3.0, 0.5, 0.5 / np.sqrt(3.0), 0.5, -0.5 * np.sqrt(3.0)),  # Eq 3.10–3.14
        "loose-3d": (0.665, 1.771, 0.940, -0.940, 0.5, 0.706, 0.66, -0.47),  # Eq 3.14–3.18
    }

    def __init__(self, array: str, mat: Material, tangential: str = "mindlin-deresiewicz"):
        if array not in self.COEFFS:
            get_lattice(array)  # unknown names get the generic message
            raise InputError("formulation", "published", f"the arrays {', '.join(self.COEFFS)} (the report has no equations for {array}; use --formulation consistent)")
        if tangential != "mindlin-deresiewicz":
            raise InputError("tangential", tangential, "mindlin-deresiewicz with --formulation published (the report's Eq 2.4)")
        self.array = array
        self.tangential = tangential
        E, nu, f, r = np.broadcast_arrays(mat.E, mat.nu, mat.f, mat.r)
        # copies: views of broadcast_arrays warn (FutureWarning) when numba reads their flags
        self.mat = Material(*(np.array(a, dtype=float).ravel() for a in (E, nu, f, r)))
        self.P = self.mat.E.size
        self.c = self.COEFFS[array]
        self.eps = np.zeros((self.P, 2))
        self.slide = np.zeros(self.P)
        self._status = np.full(self.P, ELASTIC)
        self.N0 = np.zeros(self.P)
        self.TL = np.zeros(self.P)

    def forces(self, s1, s3):
        n1, n3, t1, t3 = self.c[:4]
        r2 = self.mat.r**2
        return r2 * (n1 * s1 + n3 * s3), r2 * (t1 * s1 + t3 * s3)

    def _ratio(self, num, N):
        f = self.mat.f
        fN = np.where(N > 0, f * N, 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(f > 0, num / fN, np.where(num == 0, 0.0, np.inf))
        return np.where(N > 0, x, np.where((N == 0) & (num == 0), 0.0, np.inf))

    def _branch(self, N, T):
        """Argument of the δ law: |T|/fN (Eq 2.4) or (T − T_L)/2fN (Eq 3.12, dense planar)."""
        if self.array == "dense-planar":
            return self._ratio(0.5 * (T - self.TL), N)
        return self._ratio(np.abs(T), N)

    def _mobilised(self, N, T):
        """Slip ratio x (x = 1: gross sliding): the branch end, and for the dense planar array
        also T = fN itself (the reloading branch from T_L may otherwise pass fN when N grows)."""
        x = self._branch(N, T)
        if self.array == "dense-planar":
            x = np.maximum(x, self._ratio(T, N))
        return x

    def delta(self, N, T):
        m = self.mat
        x = np.minimum(self._branch(N, T), 1.0)
        if self.array == "dense-planar":
            scale = 3.0 * (2.0 - m.nu) * m.f * N / (8.0 * m.G * np.maximum(hertz_radius_safe(N, m), 1e-300))
            return 2.0 * scale * _one_minus_pow(x, 2.0 / 3.0)
        return md_first_loading(N, np.clip(T, -m.f * N, m.f * N), m)

    def _strain(self, N, T, extra_slide=0.0):
        e1a, e1d, e3a, e3d = self.c[4:]
        r = self.mat.r
        da = hertz_approach(N, self.mat) - self.alpha0
        dd = self.delta(N, T) - self.delta0 + extra_slide
        return (e1a * da + e1d * dd) / r + self.eps0[:, 0], (e3a * da + e3d * dd) / r + self.eps0[:, 1]

    def hydrostatic(self, p):
        p = np.broadcast_to(np.asarray(p, float), (self.P,)).copy()
        if np.any(p < 0):
            raise InputError("sigma3", p, "a confining pressure >= 0")
        N, T = self.forces(p, p)
        self.N0 = N
        # lowest tangential force: the hydrostatic one, capped at the friction limit (Appendix A)
        self.TL = np.maximum(T, -self.mat.f * N)
        self.alpha0 = hertz_approach(N, self.mat)
        x = self._mobilised(N, T)
        self.delta0 = np.where(x <= 1, self.delta(N, T), 0.0)
        # the report starts its strains at the hydrostatic state (Δα, Δδ from α0, δ0)
        self.eps0 = np.zeros((self.P, 2))
        self.eps[:] = 0.0
        self.slide[:] = 0.0
        self.s = np.stack([p, p], axis=1)
        self._status = np.full(self.P, ELASTIC)
        ok = (x <= 1) | (self.array == "dense-planar")
        self._status[~ok] = FAILED
        return ok

    def solve_stress(self, s1, s3, active=None):
        if active is not None and 0 < np.count_nonzero(active) < self.P // 2:
            return self._on_subset("solve_stress", active, s1, s3)
        s1 = np.broadcast_to(np.asarray(s1, float), (self.P,))
        s3 = np.broadcast_to(np.asarray(s3, float), (self.P,))
        active = np.ones(self.P, bool) if active is None else active
        N, T = self.forces(s1, s3)
        x = self._mobilised(N, T)
        # The report's equations describe first loading from the hydrostatic state; its
        # unloading/reloading equations (3.6, 3.7) are garbled beyond a faithful
        # reconstruction, so a decrease of the mobilised friction is refused, not faked.
        b_now = self._branch(*self.forces(self.s[:, 0], self.s[:, 1]))
        if np.any(active & np.isfinite(b_now) & (self._branch(N, T) < b_now - 1e-12)):
            raise InputError("formulation", "published",
                             "monotone loading from the hydrostatic state (use --formulation consistent for unloading and reloading)")
        ok = active & (x <= 1.0)  # exactly at the friction limit: sliding onset, still carried
        e1, e3 = self._strain(N, np.where(ok, T, 0.0))
        self.eps[ok, 0] = e1[ok]
        self.eps[ok, 1] = e3[ok]
        self.s[ok] = np.stack([s1, s3], axis=1)[ok]
        self._status[ok] = np.where(x[ok] >= 1.0, SLIDING, SLIPPING)
        return ok

    _STATE = ("eps", "s", "slide", "_status", "N0", "TL", "alpha0", "delta0", "eps0")

    def _subset(self, idx):
        """A model over the parameter sets ``idx`` only (same state, copied)."""
        sub = PublishedModel.__new__(PublishedModel)
        sub.array, sub.tangential, sub.c = self.array, self.tangential, self.c
        m = self.mat
        sub.mat = Material(m.E[idx], m.nu[idx], m.f[idx], m.r[idx])
        sub.P = idx.size
        for name in self._STATE:
            setattr(sub, name, getattr(self, name)[idx].copy())
        return sub

    def _merge(self, sub, idx):
        for name in self._STATE:
            getattr(self, name)[idx] = getattr(sub, name)

    def _on_subset(self, method, active, *arrays):
        """Run ``method`` on the active sets only when they are a minority (event location)."""
        idx = np.flatnonzero(active)
        sub = self._subset(idx)
        ok_sub = getattr(sub, method)(*[np.broadcast_to(np.asarray(a, float), (self.P,))[idx] for a in arrays])
        self._merge(sub, idx)
        ok = np.zeros(self.P, bool)
        ok[idx] = ok_sub
        return ok

    def solve_oned(self, s1, eps3, active=None):
        if active is not None and 0 < np.count_nonzero(active) < self.P // 2:
            return self._on_subset("solve_oned", active, s1, eps3)
        return self._solve_oned(s1, eps3, active)

    def _solve_oned(self, s1, eps3, active=None):
        """ε3 = 0 from the hydrostatic state: σ3 by a vectorised bracketing solve of
        e3a Δα + e3d Δδ = 0; beyond the friction limit the sliding branch holds T = fN and
        the slide S_L of Eq 3.5 keeps ε3 = 0."""
        s1 = np.broadcast_to(np.asarray(s1, float), (self.P,))
        active = np.ones(self.P, bool) if active is None else active
        if np.any(active & (s1 < self.s[:, 0] * (1 - 1e-12))):
            raise InputError("formulation", "published",
                             "monotone loading from the hydrostatic state (use --formulation consistent for unloading and reloading)")
        n1, n3, t1, t3 = self.c[:4]
        f = self.mat.f
        # σ3 at the friction limit (x = 1) for this σ1
        s3_lim = (t1 - f * n1) * s1 / (f * n3 - t3)  # T = fN
        if self.array == "dense-planar":
            # or the end of the reloading branch, T − T_L = 2 f N, whichever σ3 is higher
            s3_lim = np.maximum(s3_lim, (2 * f * n1 * s1 - t1 * s1 + self.TL / self.mat.r**2) / (t3 - 2 * f * n3))
        lo = np.clip(s3_lim, 0.0, None) * (1 + 1e-12)
        hi = s1.copy()

        def g(s3):
            N, T = self.forces(s1, s3)
            return self._strain(N, T)[1]

        with np.errstate(all="ignore"):
            glo, ghi = g(lo), g(hi)
        elastic = (glo <= 0) & (ghi >= 0)
        # vectorised Illinois iteration on [lo, hi] where a root is bracketed
        a, b, fa, fb = lo.copy(), hi.copy(), glo.copy(), ghi.copy()
        side = np.zeros(self.P)
        todo = elastic & active
        b_prev = np.full(self.P, np.inf)
        for _ in range(100):
            c = np.where(fb != fa, (a * fb - b * fa) / np.where(fb != fa, fb - fa, 1.0), 0.5 * (a + b))
            c = np.where(np.isfinite(c), c, 0.5 * (a + b))
            c = np.clip(c, np.minimum(a, b), np.maximum(a, b))
            with np.errstate(all="ignore"):
                fc = g(c)
            left = np.sign(fc) * np.sign(fb) < 0
            a = np.where(left, b, a)
            fa = np.where(left, fb, np.where(side == -1, 0.5 * fa, fa))
            b, fb = c, fc
            side = np.where(left, 0.0, -1.0)
            # converged: the bracket is closed, the iterate no longer moves, or f = 0
            done = (np.abs(b - a) <= 1e-14 * np.abs(b)) | (fb == 0) | (np.abs(b - b_prev) <= 1e-15 * np.abs(b))
            b_prev = b
            if np.all(~todo | done):
                break
        s3 = np.where(elastic, b, lo)
        N, T = self.forces(s1, s3)
        slide = np.zeros(self.P)
        sliding = active & ~elastic
        if np.any(sliding):
            # Eq 3.5 with the slide S chosen to hold ε3 = 0: e3a Δα + e3d (Δδ + S) = 0
            e3a, e3d = self.c[6], self.c[7]
            da = hertz_approach(N, self.mat) - self.alpha0
            dd = self.delta(N, T) - self.delta0
            slide = np.where(sliding, -(e3a * da + e3d * dd) / e3d, 0.0)
        e1, e3 = self._strain(N, T, extra_slide=slide)
        e3 = np.where(active, 0.0 + self.eps0[:, 1], e3)
        ok = active & np.isfinite(e1) & (s1 > 0) & (N > 0)
        self.eps[ok, 0] = e1[ok]
        self.eps[ok, 1] = e3[ok]
        self.s[ok] = np.stack([s1, s3], axis=1)[ok]
        self.slide = np.where(sliding, slide, self.slide)
        self._status[ok] = np.where(sliding[ok], SLIDING, SLIPPING)
        return ok

    def stress(self):
        return self.s.copy()

    def snapshot(self):
        return self.eps.copy(), self.s.copy(), self.slide.copy(), self._status.copy()

    def restore(self, snap, mask):
        for cur, val in zip((self.eps, self.s, self.slide, self._status), snap):
            cur[mask] = val[mask]

    def status(self):
        return self._status.copy()

    def open_contacts(self):
        return np.zeros(self.P, int)


def hertz_radius_safe(N, mat):
    from .contact import hertz_radius

    return hertz_radius(N, mat)


def make_model(array: str, formulation: str, mat: Material, tangential: str = "mindlin-deresiewicz"):
    """Specimen model by names (array, formulation, tangential law)."""
    if formulation == "consistent":
        return ConsistentModel(array, mat, tangential)
    if formulation == "published":
        return PublishedModel(array, mat, tangential)
    raise InputError("formulation", formulation, "one of published, consistent")
