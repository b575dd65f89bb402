"""Compiled kernels of the tangential contact laws (numba).

The Mindlin–Deresiewicz law with complete load history is implemented exactly, by the
method of dimensionality reduction (Popov & Heß 2015, ch. 5; Jäger 1997; Ciavarella 1998):
the contact of two identical elastic spheres is equivalent to a row of independent springs
along the contact radius x ∈ [0, a], each with a normal stiffness E* dx and a tangential
stiffness G_p dx (G_p = 2G/(2−ν) for identical spheres, Popov's "G*"), sitting on the
equivalent profile g(x) = x²/R* (R* = r/2), each obeying Coulomb's law on its own.
For similar materials this reproduces Cattaneo–Mindlin and every Mindlin–Deresiewicz (1953)
loading case exactly, for arbitrary histories of N and T.

We write the springs' state in the depth coordinate y = x²/R* ∈ [0, d] (d = Hertz approach):
the normal spring displacement is d − y, the friction bound on the tangential spring
displacement w(y) is |w| ≤ λ (d − y) with λ = f E*/G_p, and w(d) = 0.  Under any history
w(y) is piecewise linear in y with slopes in [−λ, λ], so the whole history is a short list
of breakpoints (ys, ws): this *is* the turning-point memory, and nested loops are wiped out
when a new slip zone runs over older breakpoints.  A step that moves (d, δ) linearly from
(d_old, δ_old) to (d_new, δ_old + Δ) is exact: every spring's trial value and bound are
linear in the step parameter, so clipping the trial w_old + Δ (plus the annulus entering
contact) to ±λ(d_new − y) at the end of the step equals integrating the path.

Integrals use s = √y (x = √R* s):  T = 2 G_p √R* ∫ w ds,  N = 2 E* √R* ∫ (d − s²) ds.
"""

from __future__ import annotations

import math

from .._numba import nb
import numpy as np

# Slip state codes of the last step of a contact.
STICK = 0  # no spring slipped in the step
SLIP = 1  # an annulus slipped (partial slip)
SLIDING = 2  # every spring slipped: gross sliding
OPEN = 3  # contact open (N <= 0)

_GL_X = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GL_W = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])


@nb.njit(cache=True, inline="always")
def _int_linear(s0, s1, v0, v1):
    """∫_{s0}^{s1} v ds where v is linear in y = s² between v0 (at s0) and v1 (at s1)."""
    ssum = s0 + s1
    if ssum <= 0.0:
        return 0.0
    return (s1 - s0) * (v0 * (2.0 * s1 + s0) + v1 * (s1 + 2.0 * s0)) / (3.0 * ssum)


@nb.njit(cache=True, inline="always")
def _int_sq(s0, s1, v0, v1):
    """∫_{s0}^{s1} v² ds, v linear in y = s² (3-point Gauss–Legendre: exact, degree 4 in s)."""
    if s1 <= s0:
        return 0.0
    y0 = s0 * s0
    y1 = s1 * s1
    dy = y1 - y0
    h = 0.5 * (s1 - s0)
    m = 0.5 * (s1 + s0)
    acc = 0.0
    for k in range(3):
        s = m + h * _GL_X[k]
        t = (s * s - y0) / dy if dy > 0.0 else 0.0
        v = v0 + (v1 - v0) * t
        acc += _GL_W[k] * v * v
    return acc * h


@nb.njit(cache=True, inline="always")
def _int_bound_times_excess(s0, s1, e0, e1, dnew):
    """∫_{s0}^{s1} (dnew − s²) · e ds, e linear in y between e0 and e1 (exact by Gauss–Legendre)."""
    if s1 <= s0:
        return 0.0
    y0 = s0 * s0
    y1 = s1 * s1
    dy = y1 - y0
    h = 0.5 * (s1 - s0)
    m = 0.5 * (s1 + s0)
    acc = 0.0
    for k in range(3):
        s = m + h * _GL_X[k]
        y = s * s
        t = (y - y0) / dy if dy > 0.0 else 0.0
        e = e0 + (e1 - e0) * t
        acc += _GL_W[k] * (dnew - y) * e
    return acc * h


@nb.njit(cache=True)
def _clip_step(ys, ws, nbk, d_old, d_new, delta_step, lam, out_y, out_w, want_out):
    """Clip the trial field of a linear step; return integrals and the new breakpoints.

    Returns (I_w, I_diss, nout, ys_c, n_slipped_total):
      I_w     = ∫ w_new ds                       (T = 2 G_p √R* I_w)
      I_diss  = ∫ (d_new − s²) |trial − w_new| ds (W = 2 f E* √R* I_diss; 0 unless want_out)
      nout    = number of new breakpoints written to out_y/out_w (if want_out)
      ys_c    = smallest y that slipped in this step (d_new if none)
      full    = 1 if every spring slipped
    """
    d_m = d_old if d_old < d_new else d_new
    I_w = 0.0
    I_diss = 0.0
    ys_c = d_new
    all_slipped = True
    nout = 0
    # Build the list of trial segments: old segments truncated to [0, d_m], then the annulus.
    nseg_old = nbk - 1
    grow = d_new > d_old
    total = nseg_old + (1 if grow else 0)
    if d_new <= 0.0:
        return 0.0, 0.0, 0, 0.0, 1
    last_y = -1.0  # the previous sub-segment's end and its square root (shared boundary)
    last_s = 0.0
    for j in range(total):
        if j < nseg_old:
            y0 = ys[j]
            y1 = ys[j + 1]
            if y0 >= d_m:
                break
            v0 = ws[j] + delta_step
            v1 = ws[j + 1] + delta_step
            if y1 > d_m:
                # truncate (only when the contact shrinks: springs beyond d_new leave contact)
                t = (d_m - y0) / (y1 - y0)
                v1 = v0 + (ws[j + 1] + delta_step - v0) * t
                y1 = d_m
        else:
            y0 = d_old
            y1 = d_new
            v0 = delta_step
            v1 = 0.0
        if y1 <= y0:
            continue
        # Up to two crossings with the bounds ±lam (d_new − y) split the segment.
        gu0 = v0 - lam * (d_new - y0)  # > 0 : above the upper bound
        gu1 = v1 - lam * (d_new - y1)
        gl0 = v0 + lam * (d_new - y0)  # < 0 : below the lower bound
        gl1 = v1 + lam * (d_new - y1)
        c1 = y1
        c2 = y1
        if (gu0 > 0.0) != (gu1 > 0.0) and gu0 != gu1:
            c1 = y0 + (y1 - y0) * gu0 / (gu0 - gu1)
        if (gl0 < 0.0) != (gl1 < 0.0) and gl0 != gl1:
            c2 = y0 + (y1 - y0) * gl0 / (gl0 - gl1)
        if c2 < c1:
            c1, c2 = c2, c1
        if c1 < y0:
            c1 = y0
        if c2 > y1:
            c2 = y1
        for k in range(3):
            if k == 0:
                a_y = y0
                b_y = c1
            elif k == 1:
                a_y = c1
                b_y = c2
            else:
                a_y = c2
                b_y = y1
            if b_y <= a_y:
                continue
            # trial values at the sub-segment ends (linear interpolation in y)
            ta = v0 + (v1 - v0) * (a_y - y0) / (y1 - y0)
            tb = v0 + (v1 - v0) * (b_y - y0) / (y1 - y0)
            ym = 0.5 * (a_y + b_y)
            tm = 0.5 * (ta + tb)
            bm = lam * (d_new - ym)
            sa = last_s if a_y == last_y else math.sqrt(a_y)
            sb = math.sqrt(b_y)
            last_y = b_y
            last_s = sb
            if tm > bm:
                wa = lam * (d_new - a_y)
                wb = lam * (d_new - b_y)
                slipped = True
            elif tm < -bm:
                wa = -lam * (d_new - a_y)
                wb = -lam * (d_new - b_y)
                slipped = True
            else:
                wa = ta
                wb = tb
                slipped = False
            I_w += _int_linear(sa, sb, wa, wb)
            if slipped:
                if want_out:  # (a trial step needs only I_w)
                    I_diss += _int_bound_times_excess(sa, sb, abs(ta - wa), abs(tb - wb), d_new)
                if a_y < ys_c:
                    ys_c = a_y
            else:
                all_slipped = False
            if want_out:
                if nout == 0:
                    out_y[0] = a_y
                    out_w[0] = wa
                    nout = 1
                if nout >= out_y.shape[0]:
                    return I_w, I_diss, -1, ys_c, 0
                out_y[nout] = b_y
                out_w[nout] = wb
                nout += 1
    full = 1 if all_slipped else 0
    if want_out:
        if nout == 0:
            out_y[0] = 0.0
            out_w[0] = 0.0
            out_y[1] = d_new
            out_w[1] = 0.0
            nout = 2
        out_w[nout - 1] = 0.0  # w(d) = 0 exactly
        out_y[nout - 1] = d_new
    return I_w, I_diss, nout, ys_c, full


@nb.njit(cache=True)
def _simplify(ys, ws, n, lam, d):
    """Drop breakpoints that are collinear with their neighbours or closer than rounding."""
    if n <= 2:
        return n
    tol_y = 1e-15 * d
    tol_w = 1e-13 * lam * d
    m = 1
    for j in range(1, n - 1):
        y0 = ys[m - 1]
        w0 = ws[m - 1]
        y1 = ys[j]
        w1 = ws[j]
        y2 = ys[j + 1]
        w2 = ws[j + 1]
        if y1 - y0 <= tol_y:
            continue
        if y2 > y0:
            wi = w0 + (w2 - w0) * (y1 - y0) / (y2 - y0)
            if abs(wi - w1) <= tol_w:
                continue
        ys[m] = y1
        ws[m] = w1
        m += 1
    ys[m] = ys[n - 1]
    ws[m] = ws[n - 1]
    return m + 1


@nb.njit(cache=True)
def _approach_from_force(N, estar, rstar):
    """Hertz: N = (4/3) E* √R* d^{3/2}  →  d."""
    if N <= 0.0:
        return 0.0
    return math.pow(0.75 * N / (estar * math.sqrt(rstar)), 2.0 / 3.0)


@nb.njit(cache=True)
def _force_from_approach(d, estar, rstar):
    if d <= 0.0:
        return 0.0
    return (4.0 / 3.0) * estar * math.sqrt(rstar) * d * math.sqrt(d)


@nb.njit(cache=True)
def _brent(ys, ws, nbk, d_old, d_new, lam, target, lo, hi, flo, fhi):
    """Brent's zero of I_w(Δ) − target on [lo, hi] (f(lo) < 0 < f(hi)); I_w is monotone in Δ."""
    dummy_y = np.empty(1)
    dummy_w = np.empty(1)
    a = lo
    b = hi
    fa = flo
    fb = fhi
    c = a
    fc = fa
    dd = b - a
    e = dd
    for _ in range(200):
        if (fb > 0.0) == (fc > 0.0):
            c = a
            fc = fa
            dd = b - a
            e = dd
        if abs(fc) < abs(fb):
            a = b
            b = c
            c = a
            fa = fb
            fb = fc
            fc = fa
        tol = 2.0 * 2.220446049250313e-16 * abs(b) + 1e-300
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) < tol or abs(fa) <= abs(fb):
            dd = m
            e = m
        else:
            s = fb / fa
            if a == c:
                p = 2.0 * m * s
                q = 1.0 - s
            else:
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e = dd
                dd = p / q
            else:
                dd = m
                e = m
        a = b
        fa = fb
        if abs(dd) > tol:
            b += dd
        else:
            b += tol if m > 0 else -tol
        Iw, _, _, _, _ = _clip_step(ys, ws, nbk, d_old, d_new, b, lam, dummy_y, dummy_w, False)
        fb = Iw - target
    return b


@nb.njit(cache=True)
def _solve_const_d(ys, ws, nbk, d, lam, tgt):
    """Exact Δ for a step at constant approach d carrying ∫ w ds = tgt (closed form).

    The slip zone grows inward from the edge; with s_c = √y_c the stick-zone edge and the
    old field w = p + q y on the segment holding it, d(∫w ds)/ds_c = ∓2(λ ± q) s_c², so
    s_c³ follows from the integral at the segment's end without iteration (the
    generalised Cattaneo–Mindlin relation c³ ∝ fN − T).
    """
    I = 0.0
    for j in range(nbk - 1):
        I += _int_linear(math.sqrt(ys[j]), math.sqrt(ys[j + 1]), ws[j], ws[j + 1])
    if tgt == I:
        return 0.0
    up = tgt > I
    j = nbk - 2
    Ij = I
    while j >= 0:
        y0 = ys[j]
        y1 = ys[j + 1]
        q = (ws[j + 1] - ws[j]) / (y1 - y0) if y1 > y0 else 0.0
        s0 = math.sqrt(y0)
        s1 = math.sqrt(y1)
        k = (lam + q) if up else (lam - q)
        I_lo = Ij + (2.0 / 3.0) * k * (s1 * s1 * s1 - s0 * s0 * s0) * (1.0 if up else -1.0)
        if (up and I_lo >= tgt) or ((not up) and I_lo <= tgt) or j == 0:
            # the stick edge lies in this segment: I(s) = I_lo ∓ (2/3) k (s³ − s0³)
            if k > 0.0:
                s3 = s0 * s0 * s0 + (I_lo - tgt) * 1.5 / k * (1.0 if up else -1.0)
            else:
                s3 = s0 * s0 * s0
            if s3 < 0.0:
                s3 = 0.0
            smax3 = s1 * s1 * s1
            if s3 > smax3:
                s3 = smax3
            sc = math.pow(s3, 1.0 / 3.0)
            yc = sc * sc
            if yc < y0:
                yc = y0
            if yc > y1:
                yc = y1
            w_c = ws[j] + q * (yc - y0)
            if up:
                return lam * (d - yc) - w_c
            return -lam * (d - yc) - w_c
        Ij = I_lo
        j -= 1
    return 0.0


@nb.njit(cache=True)
def _walk_slip_edge(sgn, I_edge, tgt, m, buf_ys, buf_w, lam, d_new, full_slip):
    """The stick edge of a force step on the upward (sgn = 1) or downward (sgn = −1) slip
    branch of ``_solve_force``: from the edge of the old contact (I = I_edge) inward, segment
    by segment, I changes by sgn (2/3)(λ + sgn q)(s1³ − s0³); in the segment holding tgt,
    s_c³ follows in closed form, and Δ = sgn λ (d_new − y_c) − w_old(y_c).  ``full_slip``
    (the Δ of gross sliding) if tgt lies beyond the last segment."""
    I_out = I_edge
    for j in range(m, 0, -1):
        y0 = buf_ys[2 * j - 2]
        s0 = buf_ys[2 * j - 1]
        y1 = buf_ys[2 * j]
        s1 = buf_ys[2 * j + 1]
        w0 = buf_w[j - 1]
        q = (buf_w[j] - w0) / (y1 - y0)
        k = lam + sgn * q
        c0 = s0 * s0 * s0
        c1 = s1 * s1 * s1
        I_in = I_out + sgn * ((2.0 / 3.0) * k * (c1 - c0))
        if sgn * (I_in - tgt) >= 0.0:
            sc3 = c1 - sgn * (tgt - I_out) * 1.5 / k if k > 0.0 else c1
            sc3 = min(max(sc3, c0), c1)
            sc = np.cbrt(sc3)
            yc = min(max(sc * sc, y0), y1)
            return sgn * lam * (d_new - yc) - (w0 + q * (yc - y0))
        I_out = I_in
    return full_slip


@nb.njit(cache=True)
def _solve_force(ys, ws, nbk, d_old, d_new, lam, tgt, lo, hi, buf_ys, buf_w):
    """Exact Δ of a linear step (d_old → d_new) whose clipped field carries ∫ w ds = tgt, in
    closed form (force control; ``lo``/``hi`` are the Δ of full slip down/up).

    The trial field is w_old + Δ on the old contact [0, min(d_old, d_new)] and Δ (d_new − y)/
    (d_new − d_old) on an annulus entering contact.  Since w_old has slopes in [−λ, λ], the
    springs slip upward exactly where Δ > h(y) = λ(d_new − y) − w_old(y) (h non-increasing:
    an outer zone (y_c, d_new]) or downward where Δ < −λ(d_new − y) − w_old(y); the annulus
    sticks as a whole while |Δ| <= λ(d_new − d_old).  With s = √y and w_old = p + q y on the
    segment holding the stick edge, I = K ∓ (2/3)(λ ± q) s_c³: s_c³ follows from I at the
    segment's end without iteration (the generalised Cattaneo–Mindlin c³ ∝ fN − T; at
    constant d this is ``_solve_const_d``), and between the two slip branches of a growing
    contact I is linear in Δ.  buf_ys (>= 2 nbk) and buf_w (>= nbk) are scratch."""
    d_m = d_old if d_old < d_new else d_new
    # the old field truncated to [0, d_m]: points j = 0..m as (y, s) in buf_ys, w in buf_w
    m = 0
    buf_ys[0] = 0.0
    buf_ys[1] = 0.0
    buf_w[0] = ws[0] if nbk > 1 else 0.0
    W = 0.0
    for j in range(nbk - 1):
        y0 = ys[j]
        y1 = ys[j + 1]
        if y0 >= d_m:
            break
        w0 = ws[j]
        w1 = ws[j + 1]
        if y1 > d_m:
            w1 = w0 + (w1 - w0) * ((d_m - y0) / (y1 - y0))
            y1 = d_m
        if y1 <= y0:
            continue
        s1 = math.sqrt(y1)
        W += _int_linear(buf_ys[2 * m + 1], s1, buf_w[m], w1)
        m += 1
        buf_ys[2 * m] = y1
        buf_ys[2 * m + 1] = s1
        buf_w[m] = w1
    a = buf_ys[2 * m + 1]
    w_top = buf_w[m] if m > 0 else 0.0
    b = math.sqrt(d_new)
    gap = d_new - buf_ys[2 * m]
    bma = gap / (b + a) if b + a > 0.0 else 0.0  # b − a without cancellation
    bound = bma * bma * (2.0 * b + a) / 3.0  # ∫_a^b (d_new − s²) ds
    I_top = W + (lam * gap - w_top) * a + lam * bound
    I_bot = W + (-lam * gap - w_top) * a - lam * bound
    if tgt >= I_top:
        return _walk_slip_edge(1.0, I_top, tgt, m, buf_ys, buf_w, lam, d_new, hi)
    if tgt <= I_bot:
        return _walk_slip_edge(-1.0, I_bot, tgt, m, buf_ys, buf_w, lam, d_new, lo)
    # a growing contact between the slip branches: everything sticks, I is linear in Δ
    return (tgt - W) / (a + bma * (2.0 * b + a) / (3.0 * (b + a)))


@nb.njit(cache=True)
def _solve_force_bracketing(ys, ws, nbk, d_old, d_new, lam, tgt, lo, hi, work_y, work_w):
    """The force-control solve before ``_solve_force``: the full-slip ends by two trial
    steps, then ``_solve_const_d`` at constant d or Brent's method (kept as its reference)."""
    Ilo, _, _, _, _ = _clip_step(ys, ws, nbk, d_old, d_new, lo, lam, work_y, work_w, False)
    Ihi, _, _, _, _ = _clip_step(ys, ws, nbk, d_old, d_new, hi, lam, work_y, work_w, False)
    if Ilo - tgt >= 0.0:
        return lo
    if Ihi - tgt <= 0.0:
        return hi
    if d_new == d_old and nbk > 1:
        return _solve_const_d(ys, ws, nbk, d_new, lam, tgt)
    return _brent(ys, ws, nbk, d_old, d_new, lam, tgt, lo, hi, Ilo - tgt, Ihi - tgt)


@nb.njit(cache=True)
def md_step_one(
    i, ys, ws, nbk, d, delta, slide, diss, T, N, state, stick_y,
    estar, gp, rstar, fric, d_new, x, force_mode, work_y, work_w, N_force, bracketing=False,
):
    """One linear step of contact i (see ``md_step``): to the approach ``d_new`` [m] and the
    tangential force ``x`` [N] (force mode, normal force ``N_force`` [N]) or the tangential
    displacement ``x`` [m].  ``bracketing``: solve a force step by the bracketing method of
    before (``_solve_force_bracketing``, the reference) instead of in closed form.  Returns
    True if the contact's breakpoint capacity ran out (its state is then left as it was)."""
    lam = fric[i] * estar[i] / gp[i]
    pref = 2.0 * gp[i] * math.sqrt(rstar[i])
    nb_i = nbk[i]
    if d_new <= 0.0:
        # contact opens: every spring leaves contact, the tangential field is reset
        nbk[i] = 1
        ys[i, 0] = 0.0
        ws[i, 0] = 0.0
        d[i] = 0.0
        N[i] = 0.0
        T[i] = 0.0
        state[i] = OPEN
        stick_y[i] = 0.0
        if not force_mode:
            delta[i] = x
        return False
    Nn = N_force if force_mode else _force_from_approach(d_new, estar[i], rstar[i])
    w0 = ws[i, 0] if nb_i > 1 else 0.0
    if nb_i <= 1:
        # a contact closing again starts with no tangential memory
        nb_i = 1
    if force_mode:
        target = x
        fN = fric[i] * Nn
        hi = lam * d_new - w0
        lo = -lam * d_new - w0
        if fric[i] == 0.0:
            step = 0.0
            # frictionless: no tangential stiffness, any T != 0 slides
        elif target >= fN:
            step = hi
        elif target <= -fN:
            step = lo
        else:
            if bracketing:
                step = _solve_force_bracketing(ys[i], ws[i], nb_i, d[i], d_new, lam, target / pref, lo, hi, work_y, work_w)
            else:
                step = _solve_force(ys[i], ws[i], nb_i, d[i], d_new, lam, target / pref, lo, hi, work_y, work_w)
    else:
        step = x - delta[i]
    Iw, Id, nout, ysc, full = _clip_step(ys[i], ws[i], nb_i, d[i], d_new, step, lam, work_y, work_w, True)
    if nout < 0:
        return True
    nout = _simplify(work_y, work_w, nout, lam, d_new)
    if nout > ys.shape[1]:
        return True
    for k in range(nout):
        ys[i, k] = work_y[k]
        ws[i, k] = work_w[k]
    nbk[i] = nout
    Tn = pref * Iw
    if force_mode and fric[i] > 0.0 and (x >= fric[i] * Nn or x <= -fric[i] * Nn):
        full = 1
    if full == 1 and fric[i] > 0.0:
        # gross sliding: the whole contact moves; the part of the step beyond what the
        # elastic field absorbed is slide displacement (Eq 3.5: δ = δ_elastic + S)
        fN = fric[i] * Nn
        Tn = fN if step > 0 else -fN
        state[i] = SLIDING
    elif ysc < d_new:
        state[i] = SLIP
    else:
        state[i] = STICK
    if fric[i] == 0.0:
        Tn = 0.0
    if full == 1:
        # slide displacement: trial excess at y = 0 (uniform over the contact when sliding)
        slide[i] += step - (work_w[0] - w0) if fric[i] > 0.0 else step
    diss[i] += 2.0 * fric[i] * estar[i] * math.sqrt(rstar[i]) * Id
    delta[i] += step
    d[i] = d_new
    N[i] = Nn
    T[i] = Tn
    stick_y[i] = 0.0 if full == 1 else ysc
    return False


@nb.njit(cache=True)
def md_step(
    ys, ws, nbk, d, delta, slide, diss, T, N, state, stick_y,
    estar, gp, rstar, fric, d_new_arr, x_arr, force_mode, work_y, work_w, N_new_arr,
):
    """Advance every contact i by one linear step of the Mindlin–Deresiewicz law.

    Arrays (length n): nbk (breakpoint count), d (approach) [m], delta (tangential
    displacement) [m], slide [m], diss (energy dissipated) [J], T, N [N], state (slip code),
    stick_y (depth y of the stick-zone edge after the step) [m]; ys, ws: (n, cap) breakpoints.
    Material (length n): estar, gp [Pa], rstar [m], fric [-].
    d_new_arr: new approach [m].  x_arr: new tangential force [N] (force_mode) or the new
    tangential displacement [m] (displacement mode).
    Returns the index of the first contact whose breakpoint capacity ran out, or −1.
    A contact asked for |T| > f N in force mode is left at gross sliding onset (|T| = f N).
    N_new_arr: in force mode the new normal force itself [N] (used for the friction limit
    so that T = f N is recognised exactly, not through the rounding of N(d(N))).
    """
    n = d.shape[0]
    for i in range(n):
        if md_step_one(i, ys, ws, nbk, d, delta, slide, diss, T, N, state, stick_y, estar, gp, rstar, fric,
                       d_new_arr[i], x_arr[i], force_mode, work_y, work_w, N_new_arr[i]):
            return i
    return -1


@nb.njit(cache=True)
def md_evaluate(ys, ws, nbk, d, estar, gp, rstar, fric, d_new_arr, step_arr, T_out):
    """Tangential force after a trial linear step, without changing any state."""
    n = d.shape[0]
    dummy_y = np.empty(1)
    dummy_w = np.empty(1)
    for i in range(n):
        if d_new_arr[i] <= 0.0:
            T_out[i] = 0.0
            continue
        lam = fric[i] * estar[i] / gp[i]
        Iw, _, _, _, full = _clip_step(ys[i], ws[i], nbk[i], d[i], d_new_arr[i], step_arr[i], lam, dummy_y, dummy_w, False)
        if fric[i] == 0.0:
            T_out[i] = 0.0
        else:
            T_out[i] = 2.0 * gp[i] * math.sqrt(rstar[i]) * Iw


@nb.njit(cache=True)
def md_stored_energy(ys, ws, nbk, gp, rstar, E_out):
    """Elastic energy stored in the tangential springs: G_p √R* ∫ w² ds [J]."""
    n = nbk.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(nbk[i] - 1):
            acc += _int_sq(math.sqrt(ys[i, j]), math.sqrt(ys[i, j + 1]), ws[i, j], ws[i, j + 1])
        E_out[i] = gp[i] * math.sqrt(rstar[i]) * acc


@nb.njit(cache=True)
def md_path(N_path, T_path, estar, gp, rstar, fric, cap, bracketing=False):
    """One contact driven along a path of (N, T) points; returns per-point arrays
    (``bracketing``: force steps by the reference solve, see ``md_step_one``).

    Used by the contact explorer and the million-step benchmark: the whole loop is compiled.
    Output columns: approach d, delta, stick radius, state, dissipated energy, T actually
    carried, slide.  Also returns the index where the breakpoint capacity ran out (−1 if
    never) and the largest number of breakpoints held (the memory actually used).
    """
    m = N_path.shape[0]
    out = np.empty((m, 7))
    ys = np.zeros((1, cap))
    ws = np.zeros((1, cap))
    nbk = np.ones(1, dtype=np.int64)
    d = np.zeros(1)
    delta = np.zeros(1)
    slide = np.zeros(1)
    diss = np.zeros(1)
    T = np.zeros(1)
    N = np.zeros(1)
    st = np.zeros(1, dtype=np.int64)
    sy = np.zeros(1)
    e1 = np.array([estar])
    g1 = np.array([gp])
    r1 = np.array([rstar])
    f1 = np.array([fric])
    work_y = np.empty(2 * cap + 8)
    work_w = np.empty(2 * cap + 8)
    maxnb = 1
    for k in range(m):
        if md_step_one(0, ys, ws, nbk, d, delta, slide, diss, T, N, st, sy, e1, g1, r1, f1,
                       _approach_from_force(N_path[k], estar, rstar), T_path[k], True, work_y, work_w, N_path[k],
                       bracketing):
            return out, k, maxnb  # capacity exhausted: the caller retries with a larger capacity
        if nbk[0] > maxnb:
            maxnb = nbk[0]
        out[k, 0] = d[0]
        out[k, 1] = delta[0]
        out[k, 2] = math.sqrt(rstar * sy[0])
        out[k, 3] = st[0]
        out[k, 4] = diss[0]
        out[k, 5] = T[0]
        out[k, 6] = slide[0]
    return out, -1, maxnb


@nb.njit(cache=True)
def noslip_step_one(i, d, delta, slide, diss, T, N, state, estar, gp, rstar, fric, d_new, x, force_mode):
    """One step of contact i of the no-slip law (see ``noslip_step``)."""
    if d_new <= 0.0:
        d[i] = 0.0
        N[i] = 0.0
        T[i] = 0.0
        state[i] = OPEN
        if not force_mode:
            delta[i] = x
        return
    Nn = _force_from_approach(d_new, estar[i], rstar[i])
    a_mid = 0.5 * (math.sqrt(rstar[i] * d[i]) + math.sqrt(rstar[i] * d_new))
    kt = 2.0 * gp[i] * a_mid
    fN = fric[i] * Nn
    T_old = T[i] if d[i] > 0.0 else 0.0
    if force_mode:
        tgt = x
        state[i] = STICK
        if tgt >= fN:
            tgt = fN
            state[i] = SLIDING
        elif tgt <= -fN:
            tgt = -fN
            state[i] = SLIDING
        step = (tgt - T_old) / kt
        Tn = tgt
    else:
        step = x - delta[i]
        Tt = T_old + kt * step
        if Tt > fN:
            Tn = fN
            ds = (Tt - fN) / kt
            slide[i] += ds
            diss[i] += fN * ds
            state[i] = SLIDING
        elif Tt < -fN:
            Tn = -fN
            ds = (Tt + fN) / kt
            slide[i] += ds
            diss[i] += -fN * ds
            state[i] = SLIDING
        else:
            Tn = Tt
            state[i] = STICK
    delta[i] += step
    d[i] = d_new
    N[i] = Nn
    T[i] = Tn


@nb.njit(cache=True)
def noslip_step(d, delta, slide, diss, T, N, state, estar, gp, rstar, fric, d_new_arr, x_arr, force_mode):
    """Incremental no-slip Mindlin law capped by Coulomb (the DEM-code law).

    dT = k_t dδ with k_t = 8 G*_M a = 2 G_p a, a evaluated at the mean of the old and new
    contact radii (second-order accurate along smooth paths); |T| ≤ f N, the excess
    displacement is slide.
    """
    for i in range(d.shape[0]):
        noslip_step_one(i, d, delta, slide, diss, T, N, state, estar, gp, rstar, fric, d_new_arr[i], x_arr[i], force_mode)
