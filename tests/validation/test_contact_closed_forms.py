"""The contact law against closed forms (Hertz; Mindlin & Deresiewicz 1953).

Sources: report 99-1 Eq 2.1–2.4; Mindlin & Deresiewicz (1953) J. Appl. Mech. 20:327 (the
unloading and reloading branches, Eq 41–42, and the oblique-loading cases); Johnson (1985)
Contact Mechanics §7.3 (Eq 7.55 loops, Eq 7.59 energy per cycle).

Tolerances: the history kernel integrates a piecewise-linear field exactly, so at constant
N it must agree with the closed forms to rounding (1e-12 relative leaves ~4 decades for the
accumulation of ~10 operations per breakpoint).
"""

import numpy as np
import pytest

from virtual_lab.constants import INCH, POUND_FORCE
from virtual_lab.specimen.contact import (
    Material,
    MindlinDeresiewicz,
    NoSlip,
    contact_path,
    hertz_approach,
    hertz_radius,
    md_energy_per_cycle,
    md_first_loading,
    md_reloading,
    md_stick_radius,
    md_unloading,
    noslip_proportional_delta,
)

PSI = 6894.757293168

# quartz-like spheres of the report's range (Table IV.1): E = 10e6 psi, ν = 0.2, f = 0.3
MAT = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * INCH)
N0 = 2.0 * POUND_FORCE


def test_hertz_against_eq_2_1_and_2_2():
    # Eq 2.1 / 2.2 evaluated by hand for the material above
    E, nu, r = 10e6 * PSI, 0.2, 0.1 * INCH
    a = (3 * (1 - nu**2) * N0 * r / (4 * E)) ** (1 / 3)
    alpha = 2 * (3 * (1 - nu**2) * N0 / (4 * E)) ** (2 / 3) * r ** (-1 / 3)
    assert hertz_radius(N0, MAT) == pytest.approx(a, rel=1e-14)
    assert hertz_approach(N0, MAT) == pytest.approx(alpha, rel=1e-14)
    assert alpha == pytest.approx(2 * a * a / r, rel=1e-14)
    res = contact_path(MAT, [N0], [0.0])
    assert res["alpha"][0] == pytest.approx(alpha, rel=1e-13)
    assert res["state"] == ["stick"]


def test_first_loading_eq_2_4_and_stick_radius_eq_2_3():
    T = np.linspace(0, 0.999, 60) * MAT.f * N0
    res = contact_path(MAT, np.full(T.size, N0), T)
    np.testing.assert_allclose(res["delta"], md_first_loading(N0, T, MAT), rtol=1e-12, atol=0)
    np.testing.assert_allclose(res["stick_radius"][1:], md_stick_radius(N0, T[1:], MAT), rtol=1e-12)


@pytest.mark.parametrize("x", [0.05, 0.3, 0.7, 0.98])
def test_unloading_reloading_masing_branches(x):
    Ts = x * MAT.f * N0
    up = np.linspace(0, Ts, 15)
    down = np.linspace(Ts, -Ts, 31)[1:]
    back = np.linspace(-Ts, Ts, 31)[1:]
    path = np.concatenate([up, down, back])
    res = contact_path(MAT, np.full(path.size, N0), path)
    d_down = res["delta"][15:45]
    d_back = res["delta"][45:]
    np.testing.assert_allclose(d_down, md_unloading(N0, Ts, down, MAT), rtol=1e-11, atol=1e-13 * abs(res["delta"][14]))
    np.testing.assert_allclose(d_back, md_reloading(N0, Ts, back, MAT), rtol=1e-11, atol=1e-13 * abs(res["delta"][14]))
    # Masing symmetry: the reloading branch is the unloading branch turned through 180°
    # (back[k] = −down[k], so δ_back[k] must be −δ_down[k])
    np.testing.assert_allclose(back, -down, rtol=1e-15)
    np.testing.assert_allclose(d_back, -d_down, rtol=1e-11)
    # the loop closes: back at +T* the displacement is δ*(first loading)
    assert d_back[-1] == pytest.approx(res["delta"][14], rel=1e-12)


@pytest.mark.parametrize("x", [0.01, 0.2, 0.5, 0.9, 0.999])
def test_energy_per_cycle_against_closed_form(x):
    # DESIGN.md "Physics notes" / Johnson (1985) Eq 7.59; the kernel's dissipation is the
    # exact friction work of the slipping springs at constant N.
    Ts = x * MAT.f * N0
    path = np.concatenate([np.linspace(0, Ts, 5), np.linspace(Ts, -Ts, 9)[1:], np.linspace(-Ts, Ts, 9)[1:]])
    res = contact_path(MAT, np.full(path.size, N0), path)
    W = res["dissipated"][-1] - res["dissipated"][4]
    assert W == pytest.approx(md_energy_per_cycle(N0, Ts, MAT), rel=1e-10)


def test_energy_balance_work_in_equals_stored_plus_dissipated():
    # Conservation: ∫T dδ = ΔE_stored + W (trapezoidal work over a fine path: error O(h²),
    # 4000 steps give ~1e-7 relative; tolerance 1e-5).
    law = MindlinDeresiewicz(MAT)
    st = law.new_state(1)
    fN = MAT.f * N0
    T = np.concatenate([np.linspace(0, 0.8, 1000), np.linspace(0.8, -0.5, 1500), np.linspace(-0.5, 0.6, 1500)]) * fN
    N = N0 * (1 + 0.3 * np.sin(np.linspace(0, 3, T.size)))
    work = 0.0
    prev_T, prev_d = 0.0, 0.0
    law.step_force(st, N[0], 0.0)
    for Nk, Tk in zip(N, T):
        law.step_force(st, Nk, Tk)
        work += 0.5 * (prev_T + st.T[0]) * (st.delta[0] - prev_d)
        prev_T, prev_d = st.T[0], st.delta[0]
    stored = law.stored_energy(st)[0]
    assert work == pytest.approx(stored + st.dissipated[0], rel=1e-5)
    assert st.dissipated[0] > 0


def test_nested_loop_wiped_out_when_turning_point_regained():
    # Masing memory rule (Mindlin & Deresiewicz 1953 §7; Johnson Fig 7.9): a reloading that
    # passes an earlier turning point continues on the curve that turning point interrupted.
    fN = MAT.f * N0
    path = np.array([0.0, 0.6, 0.1, 0.4, 0.3, 0.7]) * fN
    res = contact_path(MAT, np.full(path.size, N0), path)
    assert res["delta"][-1] == pytest.approx(md_first_loading(N0, 0.7 * fN, MAT), rel=1e-12)
    # inner loop 0.4 → 0.3 → 0.4 returns to the same point (closed inner loop)
    res2 = contact_path(MAT, np.full(7, N0), np.array([0.0, 0.6, 0.1, 0.4, 0.3, 0.4, 0.5]) * fN)
    assert res2["delta"][5] == pytest.approx(res2["delta"][3], rel=1e-12)
    # between 0.4 and 0.6 it follows the reloading branch from 0.1 (the 0.4 turning point wiped out)
    d01 = md_first_loading(N0, 0.6 * fN, MAT) - 2 * md_first_loading(N0, 0.25 * fN, MAT)
    expected = d01 + 2 * md_first_loading(N0, 0.2 * fN, MAT)
    assert res2["delta"][6] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("lam", [0.1, 0.29, 0.3])
def test_proportional_loading_no_slip_result(lam):
    # Mindlin & Deresiewicz (1953): T = λN from zero with λ ≤ f produces no slip and
    # δ = 3(2 − ν) T / (8 G a).  The exact law reproduces it to rounding (the field
    # w = c (d − y) is representable exactly); the incremental no-slip law integrates
    # dT = 2 G_p a dδ with the mid-step radius: second order, error ≈ 1e-6 at 200 steps.
    N = np.linspace(0, N0, 201)[1:]
    T = lam * N
    exact = noslip_proportional_delta(N, T, MAT)
    res = contact_path(MAT, N, T)
    np.testing.assert_allclose(res["delta"], exact, rtol=1e-12)
    if lam < MAT.f:
        assert set(res["state"]) == {"stick"}
        np.testing.assert_allclose(res["stick_radius"], hertz_radius(N, MAT), rtol=1e-12)
    res_ns = contact_path(MAT, N, T, tangential="no-slip")
    # from zero the first step uses a_mid = a/2: the O(h) start error decays as 1/k
    np.testing.assert_allclose(res_ns["delta"][-1], exact[-1], rtol=2e-2)
    law = NoSlip(MAT)
    st = law.new_state(1)
    for Nk, Tk in zip(np.linspace(N0 / 2, N0, 200), lam * np.linspace(N0 / 2, N0, 200)):
        if st.alpha[0] == 0:
            # start the incremental law on the exact state at N0/2
            law.step_force(st, Nk, 0.0)
            st.T[0] = Tk
            st.delta[0] = noslip_proportional_delta(Nk, Tk, MAT)
            continue
        law.step_force(st, Nk, Tk)
    assert st.delta[0] == pytest.approx(noslip_proportional_delta(N0, lam * N0, MAT), rel=1e-5)


def test_no_new_slip_while_dT_below_f_dN_and_slip_when_N_falls():
    # Mindlin & Deresiewicz (1953) §5: increasing N with |dT| < f dN causes no slip; the
    # tangential stiffness of the new annulus is the no-slip one.
    fN = MAT.f * N0
    res = contact_path(MAT, [N0, N0, 1.5 * N0], [0.0, 0.5 * fN, 0.5 * fN + 0.2 * MAT.f * 0.5 * N0])
    assert res["state"][2] == "stick"
    assert res["stick_radius"][2] == pytest.approx(hertz_radius(1.5 * N0, MAT), rel=1e-13)
    # decreasing N at constant T makes the annulus slip (the bound f p(x) falls)
    res = contact_path(MAT, [N0, N0, 0.8 * N0], [0.0, 0.5 * fN, 0.5 * fN])
    assert res["state"][2] == "slip"
    assert res["dissipated"][2] > res["dissipated"][1]


def test_gross_sliding_and_counter_sliding_carry_the_slide():
    # Eq 3.5: beyond full slip δ = δ_elastic + S.  Displacement control drives through
    # sliding; reversing gives the Masing unloading from T* = fN, then counter-sliding.
    law = MindlinDeresiewicz(MAT)
    st = law.new_state(1)
    alpha = hertz_approach(N0, MAT)
    d_full = md_first_loading(N0, MAT.f * N0, MAT)  # = 3(2−ν) fN / 8Ga
    law.step_displacement(st, alpha, 0.0)
    law.step_displacement(st, alpha, 3.0 * d_full)
    assert st.T[0] == pytest.approx(MAT.f * N0, rel=1e-13)
    assert st.state_names == ["sliding"]
    assert st.slide[0] == pytest.approx(2.0 * d_full, rel=1e-12)
    # reverse by half the full unloading range: on the Masing branch from T* = fN
    law.step_displacement(st, alpha, 3.0 * d_full - d_full)
    # Masing: δ − δ* = −2 δ1((fN − T)/2) = −d_full  ⇒  (fN − T)/2fN = 1 − 2^{-3/2}
    u = 1.0 - 0.5**1.5
    assert st.T[0] == pytest.approx(MAT.f * N0 * (1.0 - 2.0 * u), rel=1e-12)
    assert st.state_names == ["slip"]
    # counter-sliding: far back
    law.step_displacement(st, alpha, -4.0 * d_full)
    assert st.T[0] == pytest.approx(-MAT.f * N0, rel=1e-13)
    # slide: +2 d_full, then back: the elastic range spans 2 d_full, so slide = 2 − (3 + 4 − 2) = −3
    assert st.slide[0] == pytest.approx(-3.0 * d_full, rel=1e-10)
    assert st.dissipated[0] > 0


def test_contact_opening_resets_the_memory():
    fN = MAT.f * N0
    res = contact_path(MAT, [N0, N0, 0.0, N0, N0], [0.0, 0.5 * fN, 0.0, 0.0, 0.3 * fN])
    assert res["state"][2] == "open"
    assert res["T"][2] == 0.0 and res["alpha"][2] == 0.0
    # after re-closing the contact behaves as a virgin one (relative to its δ at closing)
    assert res["delta"][4] - res["delta"][3] == pytest.approx(md_first_loading(N0, 0.3 * fN, MAT), rel=1e-12)
