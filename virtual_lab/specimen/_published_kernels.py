"""The published formulation's driver curves in one compiled call.

``path`` is ``drivers._path_driver_reference`` run on a ``models.PublishedModel``, level by
level and bisection by bisection, for every parameter set at once.
``PublishedModel._solve_oned`` is vectorised: its Illinois iteration for σ3 runs all the sets it
is asked to solve in lockstep and stops when the last of them has converged, so a set's answer
depends on which sets were solved with it.  ``_solve`` therefore runs exactly the sets the
per-point driver would pass together (those alive at a level, those whose sliding onset or
collapse is being located at it) in lockstep, with every expression of the numpy code written
out in the same order: the answers are the same doubles (tests/unit/specimen/
test_published_path.py), which the run files of the shipped factorial protocol depend on.
"""

from __future__ import annotations

from .._numba import nb
import numpy as np

from ._path_kernels import _event

SLIPPING = 1
SLIDING = 2
FAILED = 3
EV_ONSET = 0
EV_COLLAPSE = 1
OK = 0
NOT_MONOTONE = 1  # a requested σ1 below the carried one (the report's equations load only)
BEYOND_LIMIT = 2  # |T| > fN inside Eq 2.4 (never reached from the driver: T is clipped)

_JIT = dict(cache=True, error_model="numpy")


@nb.njit(inline="always", **_JIT)
def _maximum(a, b):
    """np.maximum: NaN propagates, a tie returns the second operand (signed zeros)."""
    return a if (a > b or a != a) else b


@nb.njit(inline="always", **_JIT)
def _minimum(a, b):
    return a if (a < b or a != a) else b


@nb.njit(inline="always", **_JIT)
def _clip(x, lo, hi):
    """np.clip(x, lo, hi) = min(max(x, lo), hi), keeping x at a tie."""
    y = lo if x < lo else x
    return hi if y > hi else y


@nb.njit(inline="always", **_JIT)
def _hertz_radius(N, E, nu, r):
    """``contact.hertz_radius``."""
    Nn = _maximum(N, 0.0)
    return np.cbrt(3.0 * (1.0 - nu * nu) * Nn * r / (4.0 * E))


@nb.njit(inline="always", **_JIT)
def _hertz_approach(N, E, nu, r):
    a = _hertz_radius(N, E, nu, r)
    return 2.0 * a * a / r


@nb.njit(inline="always", **_JIT)
def _one_minus_pow(x, p):
    """``contact._one_minus_pow``: 1 − (1 − x)^p as −expm1(p log1p(−x))."""
    if x >= 1.0:
        return 1.0
    return -np.expm1(p * np.log1p(-_minimum(x, 1.0)))


@nb.njit(inline="always", **_JIT)
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@nb.njit(**_JIT)
def _delta(dense, N, T, E, nu, f, r, TL):
    """``PublishedModel.delta``; returns (δ [m], error flag)."""
    G = E / (2.0 * (1.0 + nu))
    if dense:
        x = _minimum(_ratio(0.5 * (T - TL), N, f), 1.0)
        scale = 3.0 * (2.0 - nu) * f * N / (8.0 * G * _maximum(_hertz_radius(N, E, nu, r), 1e-300))
        return 2.0 * scale * _one_minus_pow(x, 2.0 / 3.0), False
    # md_first_loading(N, clip(T, −fN, fN))
    Tc = _clip(T, -f * N, f * N)
    fN = f * N
    if fN > 0.0:
        x = abs(Tc) / fN
    else:
        x = 0.0 if Tc == 0.0 else np.inf
    if x > 1.0:
        return 0.0, True
    a = _hertz_radius(N, E, nu, r)
    scale = 3.0 * (2.0 - nu) * f * N / (8.0 * G * a) if a > 0.0 else 0.0
    return _sign(Tc) * scale * _one_minus_pow(x, 2.0 / 3.0), False


@nb.njit(inline="always", **_JIT)
def _ratio(num, N, f):
    """``PublishedModel._ratio``."""
    if N > 0.0:
        if f > 0.0:
            return num / (f * N)
        return 0.0 if num == 0.0 else np.inf
    return 0.0 if (N == 0.0 and num == 0.0) else np.inf


@nb.njit(inline="always", **_JIT)
def _forces(co, s1, s3, r):
    """``PublishedModel.forces``: N = r² (n1 σ1 + n3 σ3), T = r² (t1 σ1 + t3 σ3) [N]."""
    r2 = r * r
    return r2 * (co[0] * s1 + co[1] * s3), r2 * (co[2] * s1 + co[3] * s3)


@nb.njit(**_JIT)
def _strain3(dense, co, s1, s3, E, nu, f, r, TL, alpha0, delta0, eps03, extra):
    """ε3 of ``PublishedModel._strain`` at the stresses (s1, s3); returns (ε3, error flag)."""
    N, T = _forces(co, s1, s3, r)
    da = _hertz_approach(N, E, nu, r) - alpha0
    dl, bad = _delta(dense, N, T, E, nu, f, r, TL)
    dd = dl - delta0 + extra
    return (co[6] * da + co[7] * dd) / r + eps03, bad


@nb.njit(**_JIT)
def _solve_oned(dense, co, mask, s1, mat, st, ok):
    """``PublishedModel._solve_oned`` for the sets in ``mask`` together; ok[p] = 1 where the
    set was carried.  Returns OK or an error code."""
    E, nu, f, r = mat
    eps, s, slide, status, TL, alpha0, delta0 = st
    P = mask.shape[0]
    for p in range(P):
        if mask[p] and s1[p] < s[p, 0] * (1 - 1e-12):
            return NOT_MONOTONE
    lo = np.zeros(P)
    a = np.zeros(P)
    b = np.zeros(P)
    fa = np.zeros(P)
    fb = np.zeros(P)
    side = np.zeros(P)
    b_prev = np.full(P, np.inf)
    elastic = np.zeros(P, dtype=np.bool_)
    for p in range(P):
        if not mask[p]:
            continue
        fp = f[p]
        s3_lim = (co[2] - fp * co[0]) * s1[p] / (fp * co[1] - co[3])
        if dense:
            alt = (2 * fp * co[0] * s1[p] - co[2] * s1[p] + TL[p] / (r[p] * r[p])) / (co[3] - 2 * fp * co[1])
            s3_lim = _maximum(s3_lim, alt)
        lo[p] = _maximum(s3_lim, 0.0) * (1 + 1e-12)
        glo, e1 = _strain3(dense, co, s1[p], lo[p], E[p], nu[p], fp, r[p], TL[p], alpha0[p], delta0[p], 0.0, 0.0)
        ghi, e2 = _strain3(dense, co, s1[p], s1[p], E[p], nu[p], fp, r[p], TL[p], alpha0[p], delta0[p], 0.0, 0.0)
        if e1 or e2:
            return BEYOND_LIMIT
        elastic[p] = glo <= 0.0 and ghi >= 0.0
        a[p] = lo[p]
        b[p] = s1[p]
        fa[p] = glo
        fb[p] = ghi
    # Illinois iteration, every set of the mask in lockstep until the last converged set
    for _ in range(100):
        all_done = True
        for p in range(P):
            if not (mask[p] and elastic[p]):
                continue
            ap = a[p]
            bp = b[p]
            fap = fa[p]
            fbp = fb[p]
            if fbp != fap:
                c = (ap * fbp - bp * fap) / (fbp - fap)
            else:
                c = 0.5 * (ap + bp)
            if not np.isfinite(c):
                c = 0.5 * (ap + bp)
            c = _clip(c, _minimum(ap, bp), _maximum(ap, bp))
            fc, err = _strain3(dense, co, s1[p], c, E[p], nu[p], f[p], r[p], TL[p], alpha0[p], delta0[p], 0.0, 0.0)
            if err:
                return BEYOND_LIMIT
            left = _sign(fc) * _sign(fbp) < 0
            if left:
                a[p] = bp
                fa[p] = fbp
            elif side[p] == -1:
                fa[p] = 0.5 * fap
            b[p] = c
            fb[p] = fc
            side[p] = 0.0 if left else -1.0
            done = (abs(c - a[p]) <= 1e-14 * abs(c)) or fc == 0 or (abs(c - b_prev[p]) <= 1e-15 * abs(c))
            b_prev[p] = c
            if not done:
                all_done = False
        if all_done:
            break
    for p in range(P):
        ok[p] = 0
        if not mask[p]:
            continue
        fp = f[p]
        rp = r[p]
        s3 = b[p] if elastic[p] else lo[p]
        N, T = _forces(co, s1[p], s3, rp)
        da = _hertz_approach(N, E[p], nu[p], rp) - alpha0[p]
        dl, err = _delta(dense, N, T, E[p], nu[p], fp, rp, TL[p])
        if err:
            return BEYOND_LIMIT
        dd = dl - delta0[p]
        sl = 0.0
        if not elastic[p]:
            # Eq 3.5: the slide S that keeps ε3 = 0 on the sliding branch
            sl = -(co[6] * da + co[7] * dd) / co[7]
        e1 = (co[4] * da + co[5] * (dd + sl)) / rp + 0.0
        if not elastic[p]:
            slide[p] = sl
        if np.isfinite(e1) and s1[p] > 0 and N > 0:
            ok[p] = 1
            eps[p, 0] = e1
            eps[p, 1] = 0.0
            s[p, 0] = s1[p]
            s[p, 1] = s3
            status[p] = SLIDING if not elastic[p] else SLIPPING
    return OK


@nb.njit(inline="always", **_JIT)
def _branch(dense, N, T, f, TL):
    """``PublishedModel._branch``."""
    if dense:
        return _ratio(0.5 * (T - TL), N, f)
    return _ratio(abs(T), N, f)


@nb.njit(**_JIT)
def _solve_stress(dense, co, mask, s1, s3, mat, st, ok):
    """``PublishedModel.solve_stress`` for the sets in ``mask`` (closed form, set by set: no
    coupling between sets).  Returns OK or an error code."""
    E, nu, f, r = mat
    eps, s, slide, status, TL, alpha0, delta0 = st
    P = mask.shape[0]
    for p in range(P):
        if not mask[p]:
            continue
        Nn, Tn = _forces(co, s[p, 0], s[p, 1], r[p])
        b_now = _branch(dense, Nn, Tn, f[p], TL[p])
        N, T = _forces(co, s1[p], s3[p], r[p])
        if np.isfinite(b_now) and _branch(dense, N, T, f[p], TL[p]) < b_now - 1e-12:
            return NOT_MONOTONE
    for p in range(P):
        ok[p] = 0
        N, T = _forces(co, s1[p], s3[p], r[p])
        x = _branch(dense, N, T, f[p], TL[p])
        if dense:
            x = _maximum(x, _ratio(T, N, f[p]))
        if not (mask[p] and x <= 1.0):
            continue
        da = _hertz_approach(N, E[p], nu[p], r[p]) - alpha0[p]
        dl, err = _delta(dense, N, T, E[p], nu[p], f[p], r[p], TL[p])
        if err:
            return BEYOND_LIMIT
        dd = dl - delta0[p] + 0.0
        ok[p] = 1
        eps[p, 0] = (co[4] * da + co[5] * dd) / r[p] + 0.0
        eps[p, 1] = (co[6] * da + co[7] * dd) / r[p] + 0.0
        s[p, 0] = s1[p]
        s[p, 1] = s3[p]
        status[p] = SLIDING if x >= 1.0 else SLIPPING
    return OK


@nb.njit(**_JIT)
def _solve(dense, oned, co, mask, t1, t3, mat, st, ok):
    if oned:
        return _solve_oned(dense, co, mask, t1, mat, st, ok)
    return _solve_stress(dense, co, mask, t1, t3, mat, st, ok)


@nb.njit(**_JIT)
def _snapshot(st, snap):
    """``PublishedModel.snapshot`` into the buffers ``snap``."""
    snap[0][:] = st[0]
    snap[1][:] = st[1]
    snap[2][:] = st[2]
    snap[3][:] = st[3]


@nb.njit(**_JIT)
def _restore(st, snap, mask):
    eps, s, slide, status, TL, alpha0, delta0 = st
    s_eps, s_s, s_slide, s_status = snap
    for p in range(mask.shape[0]):
        if mask[p]:
            eps[p, 0] = s_eps[p, 0]
            eps[p, 1] = s_eps[p, 1]
            s[p, 0] = s_s[p, 0]
            s[p, 1] = s_s[p, 1]
            slide[p] = s_slide[p]
            status[p] = s_status[p]


@nb.njit(inline="always", **_JIT)
def _midpoints(lo, hi, mid):
    for p in range(lo.shape[0]):
        mid[0, p] = 0.5 * (lo[p, 0] + hi[p, 0])
        mid[1, p] = 0.5 * (lo[p, 1] + hi[p, 1])


@nb.njit(inline="always", **_JIT)
def _narrow(lo, hi, mid, carried, mask):
    """One halving: the sets in ``mask`` keep the half below the midpoint if it was
    ``carried`` there, else the half above."""
    for p in range(lo.shape[0]):
        if carried[p]:
            lo[p, 0] = mid[0, p]
            lo[p, 1] = mid[1, p]
        elif mask[p]:
            hi[p, 0] = mid[0, p]
            hi[p, 1] = mid[1, p]


@nb.njit(**_JIT)
def path(dense, oned, co, mat, st, targets, alive, last, nbisect, out_f, out_i, ev_i, ev_f):
    """A driver curve on the published model, all sets at once (``oned``: one-dimensional
    compression, σ3 solved; else the stress path of the targets).

    co: the array's 8 coefficients (``PublishedModel.COEFFS``); mat = (E, nu, f, r) (P,);
    st = (eps (P, 2), s (P, 2), slide, status, TL, alpha0, delta0) after ``hydrostatic``
    (updated); targets (K, P, 2) (σ1, σ3) [Pa]; alive (P,) and last (P, 2) as in the
    reference driver.
    Outputs as ``_path_kernels.drive`` (ε absolute; the published strains start at zero).
    Returns (code, events written)."""
    eps, s, slide, status, TL, alpha0, delta0 = st
    K = targets.shape[0]
    P = alive.shape[0]
    was_sliding = np.zeros(P, dtype=np.bool_)
    ok = np.zeros(P, dtype=np.int64)
    okm = np.zeros(P, dtype=np.int64)
    snap = (eps.copy(), s.copy(), slide.copy(), status.copy())
    snap_m = (eps.copy(), s.copy(), slide.copy(), status.copy())
    act = np.zeros(P, dtype=np.bool_)
    onset = np.zeros(P, dtype=np.bool_)
    below = np.zeros(P, dtype=np.bool_)
    newly = np.zeros(P, dtype=np.bool_)
    lo = np.zeros((P, 2))
    hi = np.zeros((P, 2))
    mid = np.zeros((2, P))
    n_ev = 0
    for k in range(K):
        tgt = targets[k]
        act[:] = alive
        _snapshot(st, snap)
        code = _solve(dense, oned, co, act, tgt[:, 0], tgt[:, 1], mat, st, ok)
        if code != OK:
            return code, n_ev
        any_onset = False
        for p in range(P):
            onset[p] = act[p] and ok[p] == 1 and status[p] == SLIDING and not was_sliding[p]
            any_onset = any_onset or onset[p]
        if any_onset:
            # locate the sliding onset between the last point and this one by halving
            _restore(st, snap, onset)
            lo[:] = last
            hi[:] = tgt
            for _ in range(nbisect):
                _midpoints(lo, hi, mid)
                _snapshot(st, snap_m)
                code = _solve(dense, oned, co, onset, mid[0], mid[1], mat, st, okm)
                if code != OK:
                    return code, n_ev
                for p in range(P):
                    below[p] = onset[p] and okm[p] == 1 and status[p] != SLIDING
                    newly[p] = onset[p] and not below[p]  # (scratch: put back)
                _restore(st, snap_m, newly)
                _narrow(lo, hi, mid, below, onset)
            code = _solve(dense, oned, co, onset, hi[:, 0].copy(), hi[:, 1].copy(), mat, st, okm)
            if code != OK:
                return code, n_ev
            for p in range(P):
                if onset[p]:
                    n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, s[p, 0], s[p, 1], 0)
                    was_sliding[p] = True
            code = _solve(dense, oned, co, onset, tgt[:, 0], tgt[:, 1], mat, st, okm)
            if code != OK:
                return code, n_ev
            for p in range(P):
                if onset[p]:
                    ok[p] = okm[p]
        any_new = False
        for p in range(P):
            newly[p] = act[p] and ok[p] == 0
            any_new = any_new or newly[p]
        if any_new:
            # locate the collapse between the last carried point and this one by halving
            lo[:] = last
            hi[:] = tgt
            for _ in range(nbisect):
                _midpoints(lo, hi, mid)
                code = _solve(dense, oned, co, newly, mid[0], mid[1], mat, st, okm)
                if code != OK:
                    return code, n_ev
                for p in range(P):
                    below[p] = newly[p] and okm[p] == 1
                _narrow(lo, hi, mid, below, newly)
            for p in range(P):
                if newly[p]:
                    if not was_sliding[p]:
                        n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, s[p, 0], s[p, 1], 0)
                        was_sliding[p] = True
                    n_ev = _event(ev_i, ev_f, n_ev, p, EV_COLLAPSE, k, s[p, 0], s[p, 1], 0)
                    alive[p] = False
        for p in range(P):
            if alive[p]:
                if status[p] == SLIDING and not was_sliding[p]:
                    n_ev = _event(ev_i, ev_f, n_ev, p, EV_ONSET, k, s[p, 0], s[p, 1], 0)
                    was_sliding[p] = True
                out_f[0, p, k] = s[p, 0]
                out_f[1, p, k] = s[p, 1]
                out_i[0, p, k] = status[p]
                out_i[1, p, k] = 0
                last[p, 0] = s[p, 0]
                last[p, 1] = s[p, 1]
            else:
                out_f[0, p, k] = tgt[p, 0]
                if oned:
                    out_f[1, p, k] = s[p, 1] if k == 0 else out_f[1, p, k - 1]
                else:
                    out_f[1, p, k] = tgt[p, 1]
                out_i[0, p, k] = FAILED
                out_i[1, p, k] = 1
            out_f[2, p, k] = eps[p, 0]
            out_f[3, p, k] = eps[p, 1]
    return OK, n_ev
