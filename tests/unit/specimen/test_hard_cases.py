"""Hard cases of the contact law and the drivers (issue 2 §8), and property tests.

Closed forms as in tests/validation/test_contact_closed_forms.py; tolerances are stated
case by case from the conditioning of the closed form itself.
"""

import runpy
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from virtual_lab.constants import INCH
from virtual_lab.errors import InputError
from virtual_lab.specimen.contact import (
    Material,
    MindlinDeresiewicz,
    contact_path,
    hertz_approach,
    md_first_loading,
)
from virtual_lab.specimen.drivers import one_dimensional, triaxial
from virtual_lab.specimen.models import ConsistentModel, PublishedModel

# the spheres and the normal force of the closed-form validation, one definition for both files
_CLOSED_FORMS = runpy.run_path(str(Path(__file__).parents[2] / "validation" / "test_contact_closed_forms.py"))
PSI, MAT, N0 = _CLOSED_FORMS["PSI"], _CLOSED_FORMS["MAT"], _CLOSED_FORMS["N0"]


def test_T_just_below_and_exactly_at_the_friction_limit():
    fN = MAT.f * N0
    x = 1 - 1e-15
    res = contact_path(MAT, [N0, N0], [0.0, x * fN])
    # δ = D[1 − (1 − x)^{2/3}]: 1 − x is known to ~1 ulp of 1 (≈ 10 % of 1e-15), so the
    # closed form itself is uncertain by ~1e-11 relative; the kernel's root is within 1e-9.
    assert np.isfinite(res["delta"]).all()
    assert res["delta"][1] == pytest.approx(md_first_loading(N0, x * fN, MAT), rel=1e-9)
    assert res["state"][1] == "slip"
    res = contact_path(MAT, [N0, N0], [0.0, fN])
    assert res["state"][1] == "sliding"
    assert res["delta"][1] == pytest.approx(md_first_loading(N0, fN, MAT), rel=1e-12)
    assert res["stick_radius"][1] == 0.0
    # beyond the limit under force control: the contact stays at sliding onset, T = fN
    res = contact_path(MAT, [N0, N0], [0.0, 1.5 * fN])
    assert res["T"][1] == pytest.approx(fN, rel=1e-14)
    assert res["state"][1] == "sliding"


@pytest.mark.parametrize("N", [1e-12 * PSI * (0.1 * INCH) ** 2, 1e-9, 1e3])
def test_tiny_and_large_normal_forces(N):
    fN = MAT.f * N
    T = np.array([0.0, 0.5, -0.3, 0.7]) * fN
    res = contact_path(MAT, np.full(4, N), T)
    assert np.isfinite(res["delta"]).all() and np.isfinite(res["alpha"]).all()
    assert res["delta"][1] == pytest.approx(md_first_loading(N, 0.5 * fN, MAT), rel=1e-11)


def test_reversals_of_relative_amplitude_1e_12():
    # a reversal of ΔT from T* moves δ by −2 δ1(ΔT/2) ≈ −ΔT (2 − ν)/(4 G a) (the initial
    # no-slip compliance); with ΔT/fN = 1e-12 the difference of two δ ≈ 1e-4 m... is
    # resolved to ~1e-4 relative (δ itself carries 1e-16 relative rounding: 1e-16/1e-12).
    fN = MAT.f * N0
    Ts = 0.5 * fN
    eps = 1e-12 * fN
    res = contact_path(MAT, np.full(4, N0), [0.0, Ts, Ts - eps, Ts])
    G = MAT.G
    a = (3 * (1 - MAT.nu**2) * N0 * MAT.r / (4 * MAT.E)) ** (1 / 3)
    expected = -eps * (2 - MAT.nu) / (4 * G * a)
    assert res["delta"][2] - res["delta"][1] == pytest.approx(expected, rel=1e-3)
    assert res["delta"][3] - res["delta"][1] == pytest.approx(0.0, abs=1e-3 * abs(expected))


def test_a_million_alternating_tiny_reversals_bounded_memory():
    # 1e6 reversals of random small amplitude about 0.5 fN: the turning-point memory holds
    # only the surviving (decreasing) amplitudes; it must stay small and the response finite.
    rng = np.random.default_rng(1)
    n = 1_000_000
    fN = MAT.f * N0
    amp = rng.uniform(0, 1e-6, n) * fN
    T = 0.5 * fN + amp * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    res = contact_path(MAT, np.full(n, N0), T)
    assert np.isfinite(res["delta"]).all()
    assert res["max_breakpoints"] < 64
    assert np.all(np.diff(res["dissipated"]) >= 0)


@pytest.mark.parametrize("E_psi", [1e3, 1e6, 1e9])
@pytest.mark.parametrize("nu", [0.0, 0.25, 0.499])
@pytest.mark.parametrize("f", [0.0, 0.3, 10.0])
def test_parameter_extremes_are_finite_and_exact(E_psi, nu, f):
    mat = Material(E=E_psi * PSI, nu=nu, f=f, r=0.1 * INCH)
    N = np.full(5, N0)
    T = np.array([0, 0.2, 0.4, -0.1, 0.3]) * max(f, 1e-300) * N0
    res = contact_path(mat, N, T)
    for k in ("delta", "alpha", "dissipated", "stick_radius"):
        assert np.isfinite(res[k]).all(), k
    if f > 0:
        assert res["delta"][2] == pytest.approx(md_first_loading(N0, T[2], mat), rel=1e-11)
    else:
        # frictionless: no tangential stiffness, T carried is zero
        assert np.all(res["T"] == 0)


def test_sliding_onset_exactly_on_an_increment():
    # loose planar, published: T = fN exactly when σ1 = σ3 (1 + f)/(1 − f) = 15 kPa for
    # σ3 = 10 kPa, f = 0.2.  Values chosen so that T and fN round to the same double
    # (r = 0.5 m scales exactly; 0.2 × 50000 rounds to 10000).
    mat = Material(E=7e10, nu=0.2, f=0.2, r=0.5)
    c = triaxial(PublishedModel("loose-planar", mat), 10000.0, np.array([2000.0, 5000.0, 6000.0]))
    assert c.state_names() == ["slipping", "sliding", "failed"]
    assert np.isfinite(c.eps1[0, 1])
    kinds = [e.kind for e in c.events[0]]
    assert "sliding_onset" in kinds and "collapse" in kinds


@pytest.mark.parametrize("formulation", ["published", "consistent"])
def test_one_dimensional_compression_starting_at_the_sliding_limit(formulation):
    # f → 0: the loose planar array slides from the first increment; with ε3 = 0 the sliding
    # branch holds T = fN, i.e. σ3/σ1 = (1 − f)/(1 + f) (Eq 3.3–3.4).
    f = 1e-4
    mat = Material(E=10e6 * PSI, nu=0.2, f=f, r=0.1 * INCH)
    model = (PublishedModel if formulation == "published" else ConsistentModel)("loose-planar", mat)
    c = one_dimensional(model, 5 * PSI, np.array([1.0, 5.0, 20.0]) * PSI)
    assert np.isfinite(c.eps1[0]).all() and not np.ma.getmaskarray(c.eps1).any()
    assert c.state_names()[-1] == "sliding"
    np.testing.assert_allclose(c.sigma3[0, 1:] / c.sigma1[0, 1:], (1 - f) / (1 + f), rtol=1e-6)
    assert any(e.kind == "sliding_onset" for e in c.events[0])


def test_closed_contact_cycle_repeated_1e5_times_does_not_drift():
    # A closed (N, T) cycle — what a contact of a triaxial specimen sees per load pulse —
    # repeated 1e5 times: after the first cycle (shakedown) the state repeats exactly.
    fN = MAT.f * N0
    one = np.stack([N0 * np.array([1.0, 1.3, 1.6, 1.3]), fN * np.array([0.0, 0.4, 0.8, 0.4])], axis=1)
    path = np.tile(one, (100_000, 1))
    res = contact_path(MAT, path[:, 0], path[:, 1])
    d = res["delta"][::4]
    assert np.isfinite(d).all()
    assert abs(d[-1] - d[2]) <= 1e-12 * abs(d).max()
    # energy per cycle settles to a constant (Masing loop), never negative
    W = np.diff(res["dissipated"][::4])
    assert np.all(W >= 0)
    assert W[-1] == pytest.approx(W[10], rel=1e-9)


def test_lattice_stress_cycle_shakes_down():
    mat = MAT
    model = ConsistentModel("loose-3d", mat)
    model.hydrostatic(10 * PSI)
    e = []
    for _ in range(200):
        assert model.solve_stress(14 * PSI, 10 * PSI).all()
        e.append(model.eps[0].copy())
        assert model.solve_stress(10.5 * PSI, 10 * PSI).all()
    e = np.array(e)
    assert np.all(np.isfinite(e))
    assert np.abs(e[-1] - e[5]).max() <= 1e-9 * np.abs(e).max()


# ----------------------------------------------------------------------- property tests
forces = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)
#: below about 1e-230 N0 (1e-229 N) the tangential force of a contact is lost to underflow (the
#: products of its approach, contact radius and tangential displacement leave the doubles) and
#: contact_path refuses the path with an InputError naming N (test_forces_below_the_doubles_refused);
#: the property tests draw normal forces that are 0 or at least TINY x N0 (hypothesis found
#: N = 8.4e-278 N0, T = 0.5 f N, returned T = 0, refused: 2026-12-25, a fresh clone's CI)
TINY = 1e-200
normal_forces = st.floats(0.0, 3.0).map(lambda x: 0.0 if x < TINY else x)


def test_forces_below_the_doubles_refused():
    with pytest.raises(InputError, match="N = 7.48"):
        contact_path(MAT, np.array([8.411146415632624e-278 * N0]), np.array([0.5 * MAT.f * 8.411146415632624e-278 * N0]))
    # and at the lower end of the property tests' domain the mechanics are still carried
    res = contact_path(MAT, np.array([TINY * N0, 2 * TINY * N0]), np.array([0.5, -0.4]) * MAT.f * TINY * N0)
    assert np.all(np.isfinite(res["T"])) and res["T"][0] == pytest.approx(0.5 * MAT.f * TINY * N0, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(normal_forces, forces), min_size=1, max_size=40))
def test_dissipation_never_negative_and_outputs_finite(path):
    N = np.array([p[0] for p in path]) * N0
    T = np.array([p[1] for p in path]) * MAT.f * N
    res = contact_path(MAT, N, T)
    assert np.all(np.diff(np.r_[0.0, res["dissipated"]]) >= -1e-30)
    for k in ("delta", "alpha", "dissipated", "stick_radius", "T"):
        assert np.isfinite(res[k]).all()
    assert np.all(np.abs(res["T"]) <= MAT.f * np.maximum(N, 0) * (1 + 1e-12) + 1e-300)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.001, 1.0), min_size=2, max_size=20, unique=True))
def test_monotone_loading_gives_monotone_strain(fracs):
    fr = np.sort(np.array(fracs))
    mat = Material(E=5e6 * PSI, nu=0.2, f=0.3, r=0.1 * INCH)
    c = triaxial(ConsistentModel("loose-3d", mat), 10 * PSI, fr * 8 * PSI)
    e = c.eps1[0].compressed()
    assert np.all(np.isfinite(e))
    # strictly increasing wherever the stress step is above the solver's resolution
    # (equilibrium to 1e-12 of the stress ⇒ strains to ~1e-11 relative); never decreasing
    # by more than that resolution
    de = np.diff(e)
    ds = np.diff(fr[: e.size])
    assert np.all(de[ds > 1e-9] > 0)
    assert np.all(de >= -1e-10 * np.abs(e).max())


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.2, 2.0), st.floats(-1.0, 1.0)), min_size=1, max_size=30))
def test_displacement_control_dissipation_and_force_bound(path):
    law = MindlinDeresiewicz(MAT)
    s = law.new_state(1)
    d_full = md_first_loading(N0, MAT.f * N0, MAT)
    last = 0.0
    for n, x in path:
        law.step_displacement(s, hertz_approach(n * N0, MAT), 2 * x * d_full)
        assert s.dissipated[0] >= last - 1e-30
        last = s.dissipated[0]
        assert abs(s.T[0]) <= MAT.f * s.N[0] * (1 + 1e-12)
        assert np.isfinite(s.delta[0]) and np.isfinite(s.slide[0])


@pytest.mark.parametrize("formulation", ["published", "consistent"])
@pytest.mark.parametrize("array", ["loose-planar", "dense-planar", "loose-3d"])
@pytest.mark.parametrize("E_psi, nu, f", [(1e3, 0.0, 0.3), (1e9, 0.499, 0.3), (5e6, 0.2, 0.0), (5e6, 0.2, 10.0)])
def test_arrays_at_parameter_extremes_never_return_nan(formulation, array, E_psi, nu, f):
    mat = Material(E=E_psi * PSI, nu=nu, f=f, r=0.1 * INCH)
    for run in (triaxial, one_dimensional):
        c = run((PublishedModel if formulation == "published" else ConsistentModel)(array, mat), 10 * PSI,
                np.array([0.5, 2.0, 8.0]) * PSI)
        assert np.all(np.isfinite(c.eps1.filled(0.0))) and np.all(np.isfinite(c.sigma3))
        assert np.all(np.isfinite(c.sigma1))
        # a failed row has masked strains; every other row finite and carrying the stress
        ok = ~np.ma.getmaskarray(c.eps1)[0]
        assert np.all(np.isfinite(c.eps1[0].compressed()))
        if f == 10.0 and run is triaxial and array != "dense-planar":
            assert ok.all()  # friction 10 never slides at these stresses


@pytest.mark.parametrize("formulation", ["published", "consistent"])
def test_confining_pressure_down_to_1e_12_psi(formulation):
    # N ∝ σ: at σ3 = 1e-12 psi the contact forces are ~1e-17 N; Hertz scaling makes the
    # strain ∝ σ^{2/3}, so the solve must converge relative to the stress itself.
    mat = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * INCH)
    s3 = 1e-12 * PSI
    c = triaxial((PublishedModel if formulation == "published" else ConsistentModel)("loose-3d", mat), s3,
                 np.array([0.1, 0.2]) * s3)
    assert not np.ma.getmaskarray(c.eps1).any()
    e = c.eps1[0]
    assert np.all(e > 0) and np.all(np.isfinite(e))
    # same stress ratio at 1 psi: strains scale exactly as σ^{2/3} (Hertz, no length scale)
    c1 = triaxial((PublishedModel if formulation == "published" else ConsistentModel)("loose-3d", mat), PSI,
                  np.array([0.1, 0.2]) * PSI)
    np.testing.assert_allclose(e, c1.eps1[0] * 1e-8, rtol=1e-6)


# ----------------------------------------------------------------------- overflow is refused (issue 13 item 12)
def _refusal(E, r, N, T):
    from virtual_lab.errors import InputError

    with pytest.raises(InputError) as info:
        contact_path(Material(E=E, nu=0.2, f=0.3, r=r), N, T)
    return info.value


def test_a_modulus_that_overflows_the_contact_is_refused_with_its_range():
    """E = 1e-300 psi on 10 lb gave an approach of 1.6e201 in, a dissipated energy of inf and a
    tangential force of 3 lb where 2 were asked.  The least modulus that keeps the approach below
    the radius is the inverse of Eq 2.2 at alpha = r: E* = 3 N / (4 sqrt(R*) r^1.5)."""
    N, r = 10 * 4.4482216152605, 0.1 * INCH
    exc = _refusal(1e-300 * 6894.757, r, [N, N], [0.0, 2 * 4.4482216152605])
    assert exc.field == "modulus"
    e_min = 3 * N / (4 * np.sqrt(r / 2) * r**1.5) * 2 * (1 - 0.2**2)
    assert f"E >= {e_min:.6g} Pa" in exc.allowed
    # at that modulus the contact is accepted and every output is finite
    res = contact_path(Material(E=e_min * (1 + 1e-9), nu=0.2, f=0.3, r=r), [N, N], [0.0, 2 * 4.4482216152605])
    assert np.all(np.isfinite(res["dissipated"])) and res["alpha"][0] <= r


def test_a_radius_or_forces_no_modulus_can_carry_are_refused():
    assert _refusal(6.9e10, 2.54e-302, [44.5], [0.0]).field == "radius"
    assert _refusal(1e-300, 1e-300, [44.5], [0.0]).field == "radius"  # r >= 1e150 m would do
    assert _refusal(5e-324, 1e-300, [1e308], [0.0]).field == "N"  # no finite modulus or radius would


def test_overflow_beyond_the_hertz_check_is_refused_not_printed():
    """E = r = 1e300 and N = 1e300 pass the approach check, but the closed forms overflow: the
    contact came out open, carrying nothing, with no error."""
    exc = _refusal(1e300, 1e300, [1e300, 1e300], [0.0, 2e299])
    assert exc.field == "N" and "floating point" in exc.allowed
