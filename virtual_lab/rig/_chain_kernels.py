"""Compiled passes of the rig's chains: the loading chain after the hydraulics, the balance
unit's signal (issue 11 item 3).

A recorded cycle turns the ram's force and motion into the specimen's history, and each
transducer's output into a galvanometer's input, with a few dozen numpy operations on
4000-sample arrays, each paying a call; the passes here do the same operations, element by
element and in the same order, in one compiled call each:

* :func:`deviator_force`: the seating load added to the ram force, the force on the specimen
  through the cell (``TriaxialCell.force_on_specimen``: F + W − p A_p + F_f(v)), both clipped
  at zero as ``loading.py`` clips them; :func:`velocity_and_forces` the same after the ram's
  velocity (``grid.gradient``'s compiled pass), one kernel for the two that a cycle always calls
  together (one cache load per process, one call per cycle);
* :func:`strains_along`: ``loading._strains_along`` (PCHIP in the force through the solved
  levels, in the running maximum up to the peak and the running minimum after it);
* :func:`history_tail`: σ1, the cell's deflection (``TriaxialCell.compliance_history``: static
  part, bedding recurrence) from its first sample, and the head movement;
* :func:`channel_signal`: ``BridgeBalanceUnit.output`` then ``add_calibration_step`` (the
  signal V (r − b)/A with the shunt-calibration step V dr_cal/A added in its window).

IEEE arithmetic is exactly rounded, so the same operations on the same doubles give the same
doubles (numba without ``fastmath``).  Where numpy's result depends on its operand order —
``np.maximum``/``np.minimum`` give their second operand when the two compare equal (+0 and −0),
``np.clip`` keeps the value unless it lies strictly outside, ``np.sign(−0)`` is +0 — the
helpers below follow numpy (``tests/unit/rig/test_chain_kernels.py`` compares every pass
with the numpy code bit for bit, signed zeros included).  Inputs the passes do not cover
(non-finite values, unsorted levels) are left to the numpy code, which raises its errors.
"""

from __future__ import annotations

from .._numba import nb
import numpy as np

from ..hardware.recurrence import _filter
from .grid import _nonuniform
from ._pchip import evaluate, slopes


@nb.njit(cache=True, inline="always")
def _maximum(a, b):
    """np.maximum(a, b): a if a > b (or a is NaN), else b (the second of two equal zeros)."""
    return a if (a > b or a != a) else b


@nb.njit(cache=True, inline="always")
def _minimum(a, b):
    """np.minimum(a, b): a if a < b (or a is NaN), else b."""
    return a if (a < b or a != a) else b


@nb.njit(cache=True, inline="always")
def _clip(x, lo, hi):
    """np.clip(x, lo, hi) for scalar bounds: x unless strictly outside [lo, hi]."""
    m = lo if x < lo else x
    return hi if m > hi else m


@nb.njit(cache=True)
def deviator_force(ram_force, contact, v, W, uplift, fc, band, sign_law):
    """(F_ram, F_dev) [N]: F_ram = max(ram_force, 0) + contact, F_dev = max(((F_ram + W) −
    uplift) + (−fc) s(v), 0) with s = sign(v) (``sign_law``) or clip(v / band, −1, 1) — the
    operations of ``LoadingChain.run`` and ``TriaxialCell.force_on_specimen`` in their order.
    Returns empty arrays if an input is not finite (the numpy path then raises its error)."""
    n = ram_force.size
    F_ram = np.empty(n)
    F_dev = np.empty(n)
    mfc = -fc
    for i in range(n):
        F = _maximum(ram_force[i], 0.0) + contact
        vi = v[i]
        if not (np.isfinite(F) and np.isfinite(vi)):
            return np.empty(0), np.empty(0)
        if sign_law:
            s = 1.0 if vi > 0.0 else (-1.0 if vi < 0.0 else 0.0)
        else:
            s = _clip(vi / band, -1.0, 1.0)
        F_ram[i] = F
        F_dev[i] = _maximum(((F + W) - uplift) + mfc * s, 0.0)
    return F_ram, F_dev


@nb.njit(cache=True)
def velocity_and_forces(x, dx, a, b, c, ram_force, contact, W, uplift, fc, band, sign_law):
    """(v, F_ram, F_dev): the ram's velocity ``numpy.gradient(x, t)`` on the grid's non-uniform
    coefficients (dx, a, b, c of ``grid._coefficients``; :func:`grid._nonuniform`), then
    :func:`deviator_force` on it: the two passes called in one (the same doubles).  F_ram and
    F_dev empty where :func:`deviator_force` returns them so (a non-finite input)."""
    v = _nonuniform(x, dx, a, b, c)
    F_ram, F_dev = deviator_force(ram_force, contact, v, W, uplift, fc, band, sign_law)
    return v, F_ram, F_dev


@nb.njit(cache=True)
def _unique_sorted(lv):
    """Indices np.unique(lv, return_index=True) keeps for a non-decreasing lv (the first of each
    run of equal values: its stable sort leaves a sorted array as it is); None if lv is not
    non-decreasing or holds a NaN."""
    keep = np.empty(lv.size, np.int64)
    keep[0] = 0
    m = 1
    for i in range(1, lv.size):
        if not (lv[i] >= lv[i - 1]):
            return keep[:0]
        if lv[i] != lv[i - 1]:
            keep[m] = i
            m += 1
    return keep[:m]


@nb.njit(cache=True)
def _branch(Fq, lv, e, eps1, eps3, start):
    """One branch of :func:`strains_along`: ε1, ε3 at the forces Fq written from ``start`` on,
    PCHIP through (lv, e) after np.unique.  False if lv is not covered (unsorted)."""
    if lv.size == 0:
        return False
    idx = _unique_sorted(lv)
    if idx.size == 0:
        return False
    x = np.empty(idx.size)
    for k in range(idx.size):
        x[k] = lv[idx[k]]
    xq = np.empty(Fq.size)
    for i in range(Fq.size):
        xq[i] = _clip(Fq[i], x[0], x[x.size - 1])
    for j in range(2):
        out = eps1 if j == 0 else eps3
        if idx.size > 1:
            y = np.empty(idx.size)
            for k in range(idx.size):
                y[k] = e[idx[k], j]
            val = evaluate(x, y, slopes(x, y), xq)
            for i in range(Fq.size):
                out[start + i] = val[i]
        else:
            for i in range(Fq.size):
                out[start + i] = e[idx[0], j]
    return True


@nb.njit(cache=True)
def strains_along(F_dev, i_pk, F_pk, lev_up, lev_dn, e_up, dn):
    """``loading._strains_along``: (ε1, ε3, covered) at every sample; ``covered`` False where
    the levels are not sorted or the peak is the first sample (where the numpy code takes the
    unloading branch as a loading one: it then runs)."""
    n_t = F_dev.size
    eps1 = np.empty(n_t)
    eps3 = np.empty(n_t)
    if i_pk == 0:
        return eps1, eps3, False
    # loading branch: samples 0 … i_pk in the running maximum, levels lev_up, strains e_up
    Fq = np.empty(i_pk + 1)
    acc = F_dev[0]
    Fq[0] = acc
    for i in range(1, i_pk + 1):
        acc = _maximum(acc, F_dev[i])
        Fq[i] = acc
    if not _branch(Fq, lev_up, e_up, eps1, eps3, 0):
        return eps1, eps3, False
    # unloading branch: samples i_pk … in the running minimum, levels (F_pk, lev_dn) reversed,
    # strains (e_up[-1], dn) reversed
    m = n_t - i_pk
    Fq = np.empty(m)
    acc = F_dev[i_pk]
    Fq[0] = acc
    for i in range(1, m):
        acc = _minimum(acc, F_dev[i_pk + i])
        Fq[i] = acc
    L = lev_dn.size + 1
    lv = np.empty(L)
    e = np.empty((L, 2))
    for k in range(L):
        r = L - 1 - k  # row r of (F_pk, lev_dn) and of (e_up[-1], dn)
        if r == 0:
            lv[k] = F_pk
            e[k, 0] = e_up[e_up.shape[0] - 1, 0]
            e[k, 1] = e_up[e_up.shape[0] - 1, 1]
        else:
            lv[k] = lev_dn[r - 1]
            e[k, 0] = dn[r - 1, 0]
            e[k, 1] = dn[r - 1, 1]
    ok = _branch(Fq, lv, e, eps1, eps3, i_pk)
    return eps1, eps3, ok


@nb.njit(cache=True)
def history_tail(F, eps1, sigma3, area, height0, Cf, seat, F_seat, Cb, tau, h, decay, uniform):
    """(σ1, cell deflection, head movement) at every sample: σ3 + F/A; ``compliance_history``
    (δ_s(F) − C_b F + δ_b, the bedding δ_b by its recurrence, lfilter's loop where the steps
    are uniform) minus its first sample; (ε1 − ε1[0]) H0 plus that deflection."""
    n = F.size
    u = np.empty(n - 1)
    for j in range(n - 1):
        r = (F[j + 1] - F[j]) / h[j]
        u[j] = Cb * (F[j + 1] - r * tau) - decay[j] * Cb * (F[j] - r * tau)
    db = np.empty(n)
    db[0] = Cb * F[0]
    if uniform:
        y = _filter(np.array([1.0, 0.0]), np.array([1.0, -decay[0]]), u, np.array([decay[0] * db[0]]))
        for j in range(n - 1):
            db[j + 1] = y[j]
    else:
        for j in range(n - 1):
            db[j + 1] = decay[j] * db[j] + u[j]
    s1 = np.empty(n)
    u_c = np.empty(n)
    head = np.empty(n)
    for i in range(n):
        Fp = _maximum(F[i], 0.0)
        u_c[i] = ((Cf * F[i] + seat * Fp / (Fp + F_seat)) - Cb * F[i]) + db[i]
    c0 = u_c[0]
    e0 = eps1[0]
    for i in range(n):
        s1[i] = sigma3 + F[i] / area
        u_c[i] = u_c[i] - c0
        head[i] = (eps1[i] - e0) * height0 + u_c[i]
    return s1, u_c, head


@nb.njit(cache=True)
def channel_signal(r, v, b, attenuation, cal_ratio, t, t0, t1):
    """``BridgeBalanceUnit.output`` then ``add_calibration_step``: u = v (r − b) / A at every
    sample, plus the step v dr_cal / A where t0 <= t < t1 [V].  An empty array if r or v is not
    finite, v not positive or u not finite (the numpy path then raises its error)."""
    n = r.size
    out = np.empty(n)
    for i in range(n):
        ri = r[i]
        vi = v[i]
        if not (np.isfinite(ri) and np.isfinite(vi) and vi > 0.0):
            return np.empty(0)
        u = vi * (ri - b) / attenuation
        if not np.isfinite(u):
            return np.empty(0)
        if t[i] >= t0 and t[i] < t1:
            u = u + vi * cal_ratio / attenuation
        out[i] = u
    return out
