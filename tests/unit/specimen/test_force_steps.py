"""Force-controlled steps of the Mindlin–Deresiewicz law solved in closed form
(``_kernels._solve_force``) against the bracketing solve they replace
(``_kernels._solve_force_bracketing``: Brent's method on the clipped field, or the constant-N
closed form), along random histories of N and T with reversals, N rising and falling.

Tolerance: Brent stops within 2 ulp of the step Δ; the closed form inverts I = K ∓ (2/3)(λ ± q)
s_c³ for the stick edge.  Both carry the requested T to rounding; Δ itself is ill-conditioned
only as the contact nears gross sliding (dΔ/dT ∝ 1/s_c, the (1 − T/fN)^{-1/3} compliance), so
the difference is measured on the displacement scale of the step, λ d (the full-slip range):
1e-13 of it (7e-15 observed: both are exact to rounding).
"""

from __future__ import annotations

import numpy as np

from virtual_lab.specimen import _kernels as K
from virtual_lab.specimen.contact import Material, contact_path, md_first_loading

PSI = 6894.757293168
IN = 0.0254
LBF = 4.4482216152605
MAT = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)


def test_closed_form_force_step_equals_the_bracketing_solve():
    estar, gp, rstar, f = (float(x) for x in (MAT.estar, MAT.gp, MAT.rstar, MAT.f))
    lam = f * estar / gp
    pref = 2 * gp * np.sqrt(rstar)
    rng = np.random.default_rng(11)
    cap = 64
    worst, steps, branches = 0.0, 0, set()
    for _ in range(150):
        n = 40
        N = 2 * LBF * (1 + 0.6 * rng.uniform(-1, 1, n))
        N[rng.random(n) < 0.2] = N[max(0, int(rng.integers(0, n)) - 1)]  # some steps at constant N
        T = f * N * rng.uniform(-1, 1, n)
        ys, ws = np.zeros((1, cap)), np.zeros((1, cap))
        nbk = np.ones(1, np.int64)
        d, delta, slide, diss, Tc, Nc, stick = (np.zeros(1) for _ in range(7))
        code = np.zeros(1, np.int64)
        work_y, work_w = np.empty(2 * cap + 8), np.empty(2 * cap + 8)
        for k in range(n):
            d_new = K._approach_from_force(N[k], estar, rstar)
            w0 = ws[0, 0] if nbk[0] > 1 else 0.0
            hi, lo = lam * d_new - w0, -lam * d_new - w0
            if abs(T[k]) < f * N[k]:
                a = K._solve_force(ys[0], ws[0], nbk[0], d[0], d_new, lam, T[k] / pref, lo, hi, work_y, work_w)
                b = K._solve_force_bracketing(ys[0], ws[0], nbk[0], d[0], d_new, lam, T[k] / pref, lo, hi, work_y, work_w)
                worst = max(worst, abs(a - b) / (lam * d_new))
                steps += 1
                branches.add((d_new > d[0], d_new < d[0], T[k] > Tc[0]))
            K.md_step_one(0, ys, ws, nbk, d, delta, slide, diss, Tc, Nc, code, stick, np.array([estar]), np.array([gp]),
                          np.array([rstar]), np.array([f]), d_new, T[k], True, work_y, work_w, N[k])
            # the force asked for is the force carried
            assert abs(Tc[0] - np.clip(T[k], -f * N[k], f * N[k])) <= 1e-12 * f * N[k]
    assert steps > 4000 and len(branches) >= 6  # growing, shrinking, constant; up and down
    assert worst < 1e-13


def test_first_loading_under_rising_N_is_still_exact():
    """T = λN from zero with λ < f never slips (Mindlin & Deresiewicz 1953): the closed-form step
    gives δ = 3(2 − ν)T/8Ga at every point — a growing contact between its slip branches."""
    N = np.linspace(0.1, 1.0, 30) * 2 * LBF
    res = contact_path(MAT, N, 0.2 * N)
    assert set(res["state"]) == {"stick"}
    a = (3 * (1 - 0.2**2) * N * MAT.r / (4 * MAT.E)) ** (1 / 3)
    np.testing.assert_allclose(res["delta"], 3 * (2 - 0.2) * 0.2 * N / (8 * MAT.G * a), rtol=1e-12)
    # and then, at constant N, the Cattaneo–Mindlin curve (Eq 2.4)
    T = np.linspace(0.1, 0.9, 5) * MAT.f * 2 * LBF
    res = contact_path(MAT, np.full(6, 2 * LBF), np.r_[0.0, T])
    np.testing.assert_allclose(res["delta"][1:], md_first_loading(2 * LBF, T, MAT), rtol=1e-12)
