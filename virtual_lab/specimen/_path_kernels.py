"""Compiled solves of the consistent model over contact families, and whole compiled paths.

Contact families
----------------
A lattice under axisymmetric load has few kinds of contact.  Contacts c and c' whose
kinematic coefficients are equal, (a1, a3, b1, b3)_c' = (a1, a3, s·b1, s·b3)_c with s = ±1
bit for bit, receive the same approach α and the same tangential displacement δ (times s) at
every strain, so under the same history they carry the same N and the same T (times s): they
are images of each other under a symmetry of the lattice that keeps the loading axis (the
120° rotation about [111] of the simple cubic array, the 90° rotation and the mirrors about
[001] of fcc, the mirror of the planar arrays), and s = −1 is a contact seen from its other
side.  A trial step is therefore evaluated once per family; the stress still sums every
contact in its own order, so it is the same sum of the same numbers as the full lattice's.
The mirrored contacts' trial force is the representative's negated: exact, because every
operation of ``_kernels._clip_step`` is odd in (w, Δ) under round-to-nearest (negation is
exact and rounding is symmetric).  Commits step one contact per sign class (``crep``) with
the law itself and copy it to its identical members, so the committed state is the full
lattice's bit for bit (tests/unit/specimen/test_families.py).

The solves are those the consistent model had as compiled kernels before the families (a damped
Newton iteration with a forward-difference Jacobian for stress control, a safeguarded Newton
iteration in ε1 for one-dimensional compression), operation for operation, with the family
evaluation in place of the contact loop, for either tangential law (``law``: 0
Mindlin–Deresiewicz, 1 no-slip).  With every contact its own family they are those kernels.

``drive`` runs a whole driver curve — every level, the sliding-onset and collapse bisections
and the event bookkeeping of ``drivers._path_driver_reference`` — for each parameter set in
one call.  ``closed`` (no-slip, stress paths, one family carrying N and T: a statically
determinate lattice) integrates the no-slip law along each straight segment of the force path
in closed form (``_noslip_closed``) instead of in straight strain steps.
"""

from __future__ import annotations

import math

from .._numba import nb
import numpy as np

from ._kernels import (OPEN, SLIDING, SLIP, STICK, _approach_from_force, _clip_step, _force_from_approach, md_step_one,
                       noslip_step_one)

MD = 0
NOSLIP = 1
# status codes of a parameter set (models.ELASTIC ... FAILED)
SET_ELASTIC = 0
SET_SLIPPING = 1
SET_SLIDING = 2
SET_FAILED = 3
# the bisections of ``drive``
NONE = 0
ONSET = 1
COLLAPSE = 2
# event kinds written by ``drive``
EV_ONSET = 0
EV_COLLAPSE = 1
EV_OPENING = 2
# Arrays travel flat between these functions (a tuple of arrays unpacked in a hot function
# costs a reference count per array per call, several times the contact law itself): the
# entry points take the tuples (state, material, lattice) and unpack them once.


@nb.njit(cache=True)
def _trial_noslip(i, alpha, dl, d, delta, T, gp, rstar, fric, kf):
    """(N, T) [N] of contact i after a straight step to (α, δ) = (alpha, dl), α > 0, by the
    no-slip law (``NoSlip.trial_force``); the committed state is not changed.  (The
    Mindlin–Deresiewicz trial, ``md_evaluate``, is written out in ``_set_stress``.)"""
    # kf = (4/3) E* √R*: the kernels' own product, per contact (``_material_args``)
    Nn = kf[i] * alpha * math.sqrt(alpha)
    a_mid = 0.5 * (math.sqrt(rstar[i] * d[i]) + math.sqrt(rstar[i] * alpha))
    kt = 2.0 * gp[i] * a_mid
    fN = fric[i] * Nn
    T_old = T[i] if d[i] > 0.0 else 0.0
    Tt = T_old + kt * (dl - delta[i])
    if Tt > fN:
        return Nn, fN
    if Tt < -fN:
        return Nn, -fN
    return Nn, Tt


@nb.njit(cache=True, inline="always")
def _set_stress(law, p, e1, e3, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V,
                rep, sgn, dim, C, Nf, Tf, dummy):
    """Love–Weber stresses (σ1, σ3) [Pa] of set p after a trial straight step to the strains
    (e1, e3): one trial per family, the sum over every contact in the lattice's order."""
    base = p * C
    for c in range(C):
        if rep[c] != c:
            continue
        alpha = A1[p, c] * e1 + A3[p, c] * e3
        if alpha <= 0.0:
            continue
        dl = B1[p, c] * e1 + B3[p, c] * e3
        i = base + c
        if law == MD:
            # md_evaluate; kf = (4/3) E* √R*, lam = f E*/G_p, pref = 2 G_p √R* per contact
            Nf[c] = kf[i] * alpha * math.sqrt(alpha)
            Tf[c] = 0.0
            if fric[i] > 0.0 and (B1[p, c] != 0.0 or B3[p, c] != 0.0):
                Iw, _, _, _, _ = _clip_step(ys[i], ws[i], nbk[i], d[i], alpha, dl - delta[i], lam[i], dummy, dummy,
                                            False)
                Tf[c] = pref[i] * Iw
        else:
            Nf[c], Tf[c] = _trial_noslip(i, alpha, dl, d, delta, T, gp, rstar, fric, kf)
    s1 = 0.0
    s3 = 0.0
    for c in range(C):
        alpha = A1[p, c] * e1 + A3[p, c] * e3
        if alpha <= 0.0:
            continue
        r = rep[c]
        Nc = Nf[r]
        Tc = sgn[c] * Tf[r]
        s1 += Nc * A1[p, c] + Tc * B1[p, c]
        s3 += Nc * A3[p, c] + Tc * B3[p, c]
    return s1 / V[p], s3 / (V[p] * (dim - 1))


@nb.njit(cache=True, inline="always")
def _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C):
    """(σ1, σ3) [Pa] of the committed state of set p (``ConsistentModel.stress``)."""
    s1 = 0.0
    s3 = 0.0
    for c in range(C):
        i = p * C + c
        s1 += N[i] * A1[p, c] + T[i] * B1[p, c]
        s3 += N[i] * A3[p, c] + T[i] * B3[p, c]
    return s1 / V[p], s3 / (V[p] * (dim - 1))


@nb.njit(cache=True, inline="always")
def _set_status(p, cstate, C):
    """(status code, open contacts) of set p (``ConsistentModel.status`` / ``open_contacts``)."""
    slip = False
    sliding = False
    n_open = 0
    for c in range(C):
        s = cstate[p * C + c]
        if s == SLIP:
            slip = True
        elif s == SLIDING:
            sliding = True
        elif s == OPEN:
            n_open += 1
    if sliding:
        return SET_SLIDING, n_open
    if slip:
        return SET_SLIPPING, n_open
    return SET_ELASTIC, n_open


@nb.njit(cache=True)
def _newton_set(law, p, t0, t1, x0, x1, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1,
                B3, V, rep, sgn, dim, C, tol, max_iter, Nf, Tf, dummy):
    """Strains of set p carrying (t0, t1) from the guess (x0, x1): damped Newton with a
    forward-difference Jacobian and backtracking.
    Returns (x0, x1, converged)."""
    scale = max(abs(t0), abs(t1), 1e-300)
    g0, g1 = _set_stress(law, p, x0, x1, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3,
                         B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
    r0 = g0 - t0
    r1 = g1 - t1
    rn = max(abs(r0), abs(r1))
    for it in range(max_iter):
        if rn <= tol * scale:
            break
        xs = max(abs(x0), abs(x1), 1e-12)
        h = 1e-9 * xs
        g0, g1 = _set_stress(law, p, x0 + h, x1, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref,
                             A1, A3, B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
        j00 = (g0 - t0 - r0) / h
        j10 = (g1 - t1 - r1) / h
        g0, g1 = _set_stress(law, p, x0, x1 + h, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref,
                             A1, A3, B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
        j01 = (g0 - t0 - r0) / h
        j11 = (g1 - t1 - r1) / h
        det = j00 * j11 - j01 * j10
        if not (abs(det) > 0.0) or not math.isfinite(det):
            break
        dx0 = -(j11 * r0 - j01 * r1) / det
        dx1 = -(-j10 * r0 + j00 * r1) / det
        big = max(abs(dx0), abs(dx1))
        lim = 0.5 * xs + 1e-12
        if big > lim:
            dx0 *= lim / big
            dx1 *= lim / big
        step = 1.0
        improved = False
        y0 = x0
        y1 = x1
        q0 = r0
        q1 = r1
        qn = rn
        for _ls in range(20):
            y0 = x0 + step * dx0
            y1 = x1 + step * dx1
            g0, g1 = _set_stress(law, p, y0, y1, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref,
                                 A1, A3, B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
            q0 = g0 - t0
            q1 = g1 - t1
            qn = max(abs(q0), abs(q1))
            if qn <= rn * (1.0 - 1e-4 * step):
                improved = True
                break
            step *= 0.5
        if not improved:
            break
        x0, x1, r0, r1, rn = y0, y1, q0, q1, qn
    return x0, x1, rn <= tol * scale


@nb.njit(cache=True)
def _oned_set(law, p, t, e3, x, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V,
              rep, sgn, dim, C, tol, max_iter, Nf, Tf, dummy):
    """ε1 of set p carrying σ1 = t with ε3 = e3 held, from the guess x: Newton on the monotone
    σ1(ε1) with bisection safeguards.
    Returns (x, converged)."""
    scale = max(abs(t), 1e-300)
    g0, g1 = _set_stress(law, p, x, e3, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1,
                         B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
    r = g0 - t
    lo = -np.inf
    hi = np.inf
    for it in range(max_iter):
        if abs(r) <= tol * scale:
            break
        if r < 0:
            lo = x
        else:
            hi = x
        h = 1e-9 * max(abs(x), abs(e3), 1e-12)
        g0, g1 = _set_stress(law, p, x + h, e3, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1,
                             A3, B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
        k = (g0 - t - r) / h
        if k > 0.0 and math.isfinite(k):
            xn = x - r / k
        else:
            xn = x + (1.0 if r < 0 else -1.0) * max(abs(x), 1e-9)
        if np.isfinite(lo) and np.isfinite(hi):
            if not (lo < xn < hi):
                xn = 0.5 * (lo + hi)
        elif np.isfinite(hi) and xn >= hi:
            xn = 0.5 * (x + hi)
        elif np.isfinite(lo) and xn <= lo:
            xn = 0.5 * (x + lo)
        if xn == x:
            break
        x = xn
        g0, g1 = _set_stress(law, p, x, e3, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3,
                             B1, B3, V, rep, sgn, dim, C, Nf, Tf, dummy)
        r = g0 - t
    return x, abs(r) <= tol * scale


@nb.njit(cache=True, inline="always")
def _commit_set(law, p, x0, x1, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar, fric,
                A1, A3, B1, B3, V, rep, sgn, crep, C, work_y, work_w):
    """Step set p's contacts straight to the strains (x0, x1) with the law (one contact per
    sign class, copied to its identical members).  Returns False if a contact's breakpoint
    capacity ran out (the set is then partly stepped: the caller restores it)."""
    base = p * C
    for c in range(C):
        if crep[c] != c:
            continue
        i = base + c
        dn = A1[p, c] * x0 + A3[p, c] * x1
        xn = B1[p, c] * x0 + B3[p, c] * x1
        if law == MD:
            if md_step_one(i, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar, fric, dn,
                           xn, False, work_y, work_w, 0.0):
                return False
        else:
            noslip_step_one(i, d, delta, slide, diss, T, N, cstate, estar, gp, rstar, fric, dn, xn, False)
    for c in range(C):
        if crep[c] == c:
            continue
        src = base + crep[c]
        dst = base + c
        for j in range(ys.shape[1]):
            ys[dst, j] = ys[src, j]
            ws[dst, j] = ws[src, j]
        nbk[dst] = nbk[src]
        d[dst] = d[src]
        delta[dst] = delta[src]
        slide[dst] = slide[src]
        diss[dst] = diss[src]
        T[dst] = T[src]
        N[dst] = N[src]
        cstate[dst] = cstate[src]
        stick_y[dst] = stick_y[src]
    return True


@nb.njit(cache=True)
def _scratch(C, cap):
    """Work arrays of a solve: family forces N, T (C,), a dummy, two breakpoint buffers."""
    return np.zeros(C), np.zeros(C), np.empty(1), np.empty(2 * cap + 8), np.empty(2 * cap + 8)


@nb.njit(cache=True)
def _snapshot(C, cap):
    """Buffers (floats, ints) holding one set's contacts and strains."""
    return np.zeros(C * (2 * cap + 7) + 2), np.zeros(2 * C, dtype=np.int64)


@nb.njit(cache=True, inline="always")
def _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf, bi, save):
    """Copy set p's contacts and strains into the buffers (``save``) or back from them."""
    base = p * C
    k = 0
    for arr in (ys, ws):
        for c in range(C):
            for j in range(arr.shape[1]):
                if save:
                    bf[k] = arr[base + c, j]
                else:
                    arr[base + c, j] = bf[k]
                k += 1
    for vec in (d, delta, slide, diss, T, N, stick_y):
        for c in range(C):
            if save:
                bf[k] = vec[base + c]
            else:
                vec[base + c] = bf[k]
            k += 1
    for c in range(C):
        if save:
            bi[2 * c] = nbk[base + c]
            bi[2 * c + 1] = cstate[base + c]
        else:
            nbk[base + c] = bi[2 * c]
            cstate[base + c] = bi[2 * c + 1]
    if save:
        bf[k] = X[p, 0]
        bf[k + 1] = X[p, 1]
    else:
        X[p, 0] = bf[k]
        X[p, 1] = bf[k + 1]


# ---------------------------------------------------------------------------- model solves
@nb.njit(cache=True)
def _commit_sets(law, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar, fric, A1, A3, B1,
                 B3, V, rep, sgn, crep, C, X, sol, ok, start):
    """Commit the converged sets from ``start`` on; −1, or the set that ran out (restored)."""
    P = X.shape[0]
    cap = ys.shape[1]
    _, _, _, work_y, work_w = _scratch(C, cap)
    bf, bi = _snapshot(C, cap)
    for p in range(start, P):
        if ok[p] == 0:
            continue
        _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf, bi, True)
        if not _commit_set(law, p, sol[p, 0], sol[p, 1], ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y,
                           estar, gp, rstar, fric, A1, A3, B1, B3, V, rep, sgn, crep, C, work_y, work_w):
            _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf, bi, False)
            return p
        X[p, 0] = sol[p, 0]
        X[p, 1] = sol[p, 1]
    return -1


@nb.njit(cache=True)
def solve_sets(law, oned, state, material, lattice, dim, C, targets, eps3, X, guess, active, tol, ok, start):
    """``ConsistentModel.solve_stress`` (the strains carrying targets (P, 2) [Pa]) or, with
    ``oned``, ``solve_oned`` (ε1 carrying σ1 = targets[:, 0] with ε3 = eps3 (P,) held), from
    the guesses (P, 2, overwritten by the solutions) for the active sets, committed where
    converged (ok[p] = 1) and written to X.  ``start`` = 0 solves and commits; > 0 only commits
    the sets from ``start`` on (after the state grew).  Returns −1, or the set whose
    breakpoint capacity ran out (restored)."""
    ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y = state
    estar, gp, rstar, fric, kf, lam, pref = material
    A1, A3, B1, B3, V, rep, sgn, crep = lattice
    P = X.shape[0]
    Nf, Tf, dummy, _, _ = _scratch(C, 1)
    if start == 0:
        for p in range(P):
            ok[p] = 0
            if not active[p]:
                continue
            if oned:
                x0, conv = _oned_set(law, p, targets[p, 0], eps3[p], guess[p, 0], ys, ws, nbk, d, delta, T, estar,
                                     gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V, rep, sgn, dim, C, tol, 200,
                                     Nf, Tf, dummy)
                x1 = eps3[p]
            else:
                x0, x1, conv = _newton_set(law, p, targets[p, 0], targets[p, 1], guess[p, 0], guess[p, 1],
                                           ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3,
                                           B1, B3, V, rep, sgn, dim, C, tol, 60, Nf, Tf, dummy)
            guess[p, 0] = x0
            guess[p, 1] = x1
            ok[p] = 1 if conv else 0
    return _commit_sets(law, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar, fric, A1,
                        A3, B1, B3, V, rep, sgn, crep, C, X, guess, ok, start)


@nb.njit(cache=True, inline="always")
def _stress_guess(p, t0, t1, T, N, A1, A3, B1, B3, V, dim, C, X):
    """Hertzian scaling of the committed strains toward the target mean stress
    (``ConsistentModel._extrapolated_guess``)."""
    s1, s3 = _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C)
    m_now = 0.5 * (s1 + s3)
    m_t = 0.5 * (t0 + t1)
    fac = 1.0
    if m_now > 0.0 and m_t > 0.0:
        fac = math.pow(m_t / m_now, 2.0 / 3.0)
    return X[p, 0] * fac, X[p, 1] * fac


@nb.njit(cache=True)
def stress_path(law, state, material, lattice, dim, C, targets, X, tol, max_iter, eps_out):
    """``ConsistentModel.solve_stress_path`` (either law): level l carries targets[l] (P, 2);
    returns (levels committed, reason) with reason 0 done, 1 some set found no equilibrium at
    the next level, 2 the breakpoint capacity ran out at the next level (state as before it)."""
    ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y = state
    estar, gp, rstar, fric, kf, lam, pref = material
    A1, A3, B1, B3, V, rep, sgn, crep = lattice
    cap = ys.shape[1]
    Nf, Tf, dummy, work_y, work_w = _scratch(C, cap)
    Lv, P = targets.shape[0], X.shape[0]
    G = np.empty((P, 2))
    ok = np.zeros(P, dtype=np.int64)
    size = C * (2 * cap + 7) + 2
    bf = np.zeros((P, size))
    bi = np.zeros((P, 2 * C), dtype=np.int64)
    for lev in range(Lv):
        for p in range(P):
            g0, g1 = _stress_guess(p, targets[lev, p, 0], targets[lev, p, 1], T, N, A1, A3, B1, B3, V, dim, C, X)
            x0, x1, conv = _newton_set(law, p, targets[lev, p, 0], targets[lev, p, 1], g0, g1, ys, ws, nbk, d,
                                       delta, T, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V, rep, sgn,
                                       dim, C,
                                       tol, max_iter, Nf, Tf, dummy)
            G[p, 0] = x0
            G[p, 1] = x1
            ok[p] = 1 if conv else 0
        for p in range(P):
            if ok[p] == 0:
                return lev, 1
        for p in range(P):
            _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf[p], bi[p], True)
            if not _commit_set(law, p, G[p, 0], G[p, 1], ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y,
                               estar, gp, rstar, fric, A1, A3, B1, B3, V, rep, sgn, crep, C, work_y, work_w):
                for q in range(p + 1):
                    _transfer(q, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf[q], bi[q],
                              False)
                return lev, 2
        for p in range(P):
            X[p, 0] = G[p, 0]
            X[p, 1] = G[p, 1]
            eps_out[lev, p, 0] = G[p, 0]
            eps_out[lev, p, 1] = G[p, 1]
    return Lv, 0


# ---------------------------------------------------------------------------- closed form
@nb.njit(cache=True)
def noslip_delta(T0, T1, N0, N1, gp, estar, rstar):
    """Tangential displacement increment [m] of the no-slip law dT = 2 G_p a(N) dδ along the
    straight force segment (N0, T0) → (N1, T1) [N] in stick: with a = c N^{1/3},
    c = (3R*/4E*)^{1/3}, Δδ = ΔT/(2 G_p c) · ∫ N^{-1/3} dN / ΔN = ΔT/(2 G_p c) ·
    (3/2)(x + y)/(x² + xy + y²), x = N1^{1/3}, y = N0^{1/3} (free of cancellation; ΔT/2G_p a
    at constant N)."""
    x = np.cbrt(N1)
    y = np.cbrt(N0)
    c = np.cbrt(0.75 * rstar / estar)
    q = x * x + x * y + y * y
    if q <= 0.0:
        return 0.0
    return (T1 - T0) * 1.5 * (x + y) / (2.0 * gp * c * q)


@nb.njit(cache=True)
def _noslip_closed(p, t0, t1, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar, fric, A1,
                   A3, B1, B3, V, rep, sgn, crep, dim, C, X):
    """Step set p (one family, no-slip law) along the straight force path from its committed
    forces to those carrying (t0, t1) [Pa] (Love–Weber: σ1 V = C (N a1 + T b1),
    (D − 1) σ3 V = C (N a3 + T b3)), in closed form.  Returns the fraction s ∈ [0, 1] of the
    segment carried: 1 if the whole segment sticks (|T| − fN is convex along it, so its end
    decides), else the exact crossing of |T| = fN (or of N = 0), where the set is left at gross
    sliding onset: the whole family slides, there is no equilibrium beyond."""
    i = p * C
    f = fric[i]
    N0 = N[i] if d[i] > 0.0 else 0.0
    T0 = T[i] if d[i] > 0.0 else 0.0
    a1 = A1[p, 0]
    a3 = A3[p, 0]
    b1 = B1[p, 0]
    b3 = B3[p, 0]
    det = a1 * b3 - a3 * b1
    u = t0 * V[p] / C
    v = t1 * V[p] * (dim - 1) / C
    N1 = (u * b3 - v * b1) / det
    T1 = (a1 * v - a3 * u) / det
    dN = N1 - N0
    dT = T1 - T0
    s = 1.0
    if T1 > f * N1 and dT - f * dN > 0.0:
        s = min(s, max(0.0, (f * N0 - T0) / (dT - f * dN)))
    if -T1 > f * N1 and -dT - f * dN > 0.0:
        s = min(s, max(0.0, (f * N0 + T0) / (-dT - f * dN)))
    if N1 < 0.0:
        s = min(s, N0 / (N0 - N1))
    if s < 1.0:
        Ns = N0 + s * dN
        Ts = T0 + s * dT
        Ts = f * Ns if Ts > 0.0 else -f * Ns
    else:
        Ns = N1
        Ts = T1
    if Ns < 0.0:
        Ns = 0.0
    alpha = _approach_from_force(Ns, estar[i], rstar[i])
    dl = delta[i] + noslip_delta(T0, Ts, N0, Ns, gp[i], estar[i], rstar[i])
    # strains from the representative's (α, δ): α = a1 ε1 + a3 ε3, δ = b1 ε1 + b3 ε3
    X[p, 0] = (alpha * b3 - dl * a3) / det
    X[p, 1] = (a1 * dl - b1 * alpha) / det
    Nn = _force_from_approach(alpha, estar[i], rstar[i])
    for c in range(C):
        j = i + c
        d[j] = alpha
        delta[j] = sgn[c] * dl
        N[j] = Nn
        T[j] = sgn[c] * Ts if alpha > 0.0 else 0.0
        cstate[j] = OPEN if alpha <= 0.0 else (SLIDING if s < 1.0 else STICK)
    return s


# ---------------------------------------------------------------------------- whole drivers
@nb.njit(cache=True)
def _solve_commit(law, oned, closed, p, t0, t1, e3ref, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y,
                  estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V, rep, sgn, crep, dim, C, X, tol,
                  max_iter, Nf, Tf, dummy,
                  work_y, work_w, bf, bi):
    """One ``solve`` of the per-point driver for set p: returns (converged, capacity ran out)."""
    if closed:
        return _noslip_closed(p, t0, t1, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp,
                              rstar, fric, A1, A3, B1, B3, V, rep, sgn, crep, dim, C, X) >= 1.0, False
    if oned:
        s_now, _ = _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C)
        x = X[p, 0]
        if s_now > 0.0:
            x = X[p, 0] * math.pow(max(t0, 1e-300) / s_now, 2.0 / 3.0)
        x0, conv = _oned_set(law, p, t0, e3ref, x, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf, lam, pref,
                             A1, A3, B1, B3, V, rep, sgn, dim, C, tol, 200, Nf, Tf, dummy)
        x1 = e3ref
    else:
        g0, g1 = _stress_guess(p, t0, t1, T, N, A1, A3, B1, B3, V, dim, C, X)
        x0, x1, conv = _newton_set(law, p, t0, t1, g0, g1, ys, ws, nbk, d, delta, T, estar, gp, rstar, fric, kf,
                                   lam, pref, A1, A3, B1, B3, V, rep, sgn, dim, C, tol, max_iter, Nf, Tf, dummy)
    if not conv:
        return False, False
    _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf, bi, True)
    if not _commit_set(law, p, x0, x1, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, estar, gp, rstar,
                       fric, A1, A3, B1, B3, V, rep, sgn, crep, C, work_y, work_w):
        _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf, bi, False)
        return False, True
    X[p, 0] = x0
    X[p, 1] = x1
    return True, False


@nb.njit(cache=True)
def _event(ev_i, ev_f, n_ev, p, kind, k, s1, s3, count):
    ev_i[n_ev, 0] = p
    ev_i[n_ev, 1] = kind
    ev_i[n_ev, 2] = k
    ev_i[n_ev, 3] = count
    ev_f[n_ev, 0] = s1
    ev_f[n_ev, 1] = s3
    return n_ev + 1


@nb.njit(cache=True, nogil=True)
def drive(law, oned, closed, state, material, lattice, dim, C, targets, X, e3ref, alive, was_sliding, prev_open,
          last, out_f, out_i, ev_i, ev_f, n_ev, start_p, start_k, end_p, tol, max_iter, nbisect):
    """A whole driver curve for every set: ``drivers._path_driver_reference`` level by level,
    its sliding-onset and collapse bisections included.

    targets (K, P, 2) absolute (σ1, σ3) [Pa] (σ3 ignored when ``oned``: ε3 = e3ref held);
    X (P, 2) committed strains; per set ``alive``, ``was_sliding``, ``prev_open`` (open
    contacts) and ``last`` (the last carried stresses), all updated.  out_f (4, P, K): σ1, σ3
    carried (requested where failed), ε1, ε3 (absolute); out_i (2, P, K): status, failed.
    Events: ev_i (E, 4) set, kind, level, contacts; ev_f (E, 2) σ1, σ3; ``n_ev`` used so far.
    Sets ``start_p`` to ``end_p`` − 1 are run (each set touches only its own contacts, strains and
    rows: disjoint ranges may run at once in threads, each with its own event arrays; the GIL is
    released).  Returns (p, k, n_ev): p = −1 when done, else the breakpoint capacity ran out at
    level k of set p (that level undone): grow the state and call again with start_p, start_k = p, k.
    """
    ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y = state
    estar, gp, rstar, fric, kf, lam, pref = material
    A1, A3, B1, B3, V, rep, sgn, crep = lattice
    K = targets.shape[0]
    P = X.shape[0]
    cap = ys.shape[1]
    Nf, Tf, dummy, work_y, work_w = _scratch(C, cap)
    bf_level, bi_level = _snapshot(C, cap)
    bf_mid, bi_mid = _snapshot(C, cap)
    bf_commit, bi_commit = _snapshot(C, cap)
    for p in range(start_p, end_p):
        k_first = start_k if p == start_p else 0
        for k in range(k_first, K):
            t0 = targets[k, p, 0]
            t1 = targets[k, p, 1]
            e3 = e3ref[p]
            n_ev0 = n_ev
            sliding0 = was_sliding[p]
            if alive[p]:
                ok, full = _solve_commit(law, oned, closed, p, t0, t1, e3, ys, ws, nbk, d, delta, slide, diss, T, N,
                                         cstate, stick_y, estar, gp, rstar, fric, kf, lam, pref, A1, A3, B1, B3, V,
                                         rep, sgn, crep, dim, C, X, tol, max_iter,
                                         Nf, Tf, dummy, work_y, work_w, bf_commit, bi_commit)
                if full:
                    return p, k, n_ev0
                status, n_open = _set_status(p, cstate, C)
                phase = NONE
                if ok and status == SET_SLIDING and not was_sliding[p] and not closed:
                    # the sliding onset lies between the last point and this one: back to the
                    # level's start (the commit just made saved it in bf_commit) and halve
                    phase = ONSET
                    bf_level[:] = bf_commit
                    bi_level[:] = bi_commit
                    _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf_level,
                              bi_level, False)
                elif not ok:
                    phase = COLLAPSE  # between the last carried point and this one
                    _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf_level,
                              bi_level, True)  # (nothing was committed)
                while phase != NONE:
                    lo0, lo1, hi0, hi1 = last[p, 0], last[p, 1], t0, t1
                    n_solves = 0 if closed else (nbisect + 2 if phase == ONSET else nbisect)
                    for j in range(n_solves):
                        if j < nbisect:
                            m0, m1 = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1)
                            if phase == ONSET:
                                _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X,
                                          bf_mid, bi_mid, True)
                        elif j == nbisect:
                            m0, m1 = hi0, hi1  # just beyond the onset
                        else:
                            m0, m1 = t0, t1  # and on to the requested point
                        okm, full = _solve_commit(law, oned, closed, p, m0, m1, e3, ys, ws, nbk, d, delta, slide,
                                                  diss, T, N, cstate, stick_y, estar, gp, rstar, fric, kf, lam,
                                                  pref, A1, A3, B1, B3, V, rep, sgn, crep, dim, C, X, tol,
                                                  max_iter, Nf, Tf, dummy, work_y, work_w, bf_commit, bi_commit)
                        if full:
                            _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X, bf_level,
                                      bi_level, False)
                            was_sliding[p] = sliding0
                            return p, k, n_ev0
                        if j < nbisect:
                            below = okm
                            if phase == ONSET:
                                below = okm and _set_status(p, cstate, C)[0] != SET_SLIDING
                                if not below:
                                    _transfer(p, C, ys, ws, nbk, d, delta, slide, diss, T, N, cstate, stick_y, X,
                                              bf_mid, bi_mid, False)
                            if below:
                                lo0, lo1 = m0, m1
                            else:
                                hi0, hi1 = m0, m1
                        elif j == nbisect:
                            s_on0, s_on1 = _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C)
                            n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, s_on0, s_on1, 0)
                            was_sliding[p] = True
                        else:
                            ok = okm
                    if phase == ONSET:
                        phase = NONE if ok else COLLAPSE
                    else:
                        sn0, sn1 = _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C)
                        if not was_sliding[p]:
                            n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, sn0, sn1, 0)
                            was_sliding[p] = True
                        n_ev = _event(ev_i, ev_f, n_ev, p, EV_COLLAPSE, k, sn0, sn1, 0)
                        alive[p] = False
                        phase = NONE
            status, n_open = _set_status(p, cstate, C)
            s1, s3 = _committed_stress(p, T, N, A1, A3, B1, B3, V, dim, C)
            if alive[p]:
                if status == SET_SLIDING and not was_sliding[p]:
                    n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, s1, s3, 0)
                    was_sliding[p] = True
                if n_open > prev_open[p]:
                    n_ev = _event(ev_i, ev_f, n_ev, p, EV_OPENING, k, s1, s3, n_open - prev_open[p])
            prev_open[p] = n_open
            if alive[p]:
                out_f[0, p, k] = s1
                out_f[1, p, k] = s3
                out_i[0, p, k] = status
                out_i[1, p, k] = 0
                last[p, 0] = s1
                last[p, 1] = s3
            else:
                out_f[0, p, k] = t0
                if oned:
                    out_f[1, p, k] = s3 if k == 0 else out_f[1, p, k - 1]
                else:
                    out_f[1, p, k] = t1
                out_i[0, p, k] = SET_FAILED
                out_i[1, p, k] = 1
            out_f[2, p, k] = X[p, 0]
            out_f[3, p, k] = X[p, 1]
    return -1, 0, n_ev
