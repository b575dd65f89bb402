"""The no-slip law along a stress path of a statically determinate lattice, in closed form.

For the loose arrays (one family of contacts carrying N and T) the two stresses give both
contact forces (Love–Weber), so a straight stress segment is a straight force segment and the
incremental law dT = 2 G_p a(N) dδ integrates exactly: Δδ = ΔT (3/2)(x + y)/(2 G_p c (x² + xy +
y²)), x, y = N^{1/3} at the ends (``_path_kernels.noslip_delta``).  The drivers use it for these
paths (``drivers.closed_form_noslip``); the per-point law it replaces steps straight in strain
with the mid-step contact radius, second order in the step.  So the closed form must be the limit
of sub-stepping: the sub-stepped curve approaches it as m⁻² (m sub-steps per requested
interval), and the Richardson extrapolation of two sub-steppings (error O(m⁻⁴)) meets it to
1e-11 of the strain (at m = 64 the m⁻² error is 7e-10 to 2e-8 of the strain in the cases below,
the Richardson value 1e-14 to 2e-13: what is left is the solver's 1e-12 equilibrium tolerance).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from virtual_lab.specimen import drivers
from virtual_lab.specimen._path_kernels import noslip_delta
from virtual_lab.specimen.contact import Material, hertz_radius, noslip_proportional_delta
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
IN = 0.0254
YADE = Material(10e6 * PSI, 0.2, 0.2, 0.1 * IN)  # the YADE comparison's spheres (issue 11)


def _substepped(array, mat, s30, points, m):
    """ε1, ε3 at the requested points with m straight steps of the per-point law per interval
    (the model's compiled stress path: ``solve_stress`` level after level)."""
    model = make_model(array, "consistent", mat, "no-slip")
    assert np.all(model.hydrostatic(s30))
    e_ref = model.eps.copy()
    prev = np.array([s30, s30])
    fine = []
    for pt in points:
        for j in range(1, m + 1):
            fine.append(prev + (np.asarray(pt) - prev) * j / m)
        prev = np.asarray(pt, float)
    fine = np.array(fine)
    eps, n = model.solve_stress_path(fine[:, 0], fine[:, 1])
    assert n == len(fine)
    return eps[m - 1::m, 0, :] - e_ref[0]


def _closed(array, mat, s30, points):
    model = make_model(array, "consistent", mat, "no-slip")
    assert drivers.closed_form_noslip(model)
    c = drivers.stress_path(model, s30, points)
    assert not np.ma.getmaskarray(c.eps1).any()
    return np.stack([c.eps1[0].filled(), c.eps3[0].filled()], axis=1)


CASES = {
    # the YADE curve: σ3 = 30 psi, Δσ1 = 2 .. 14 psi in 2-psi steps
    "yade": ("loose-3d", 30 * PSI, [(30 * PSI + d * PSI, 30 * PSI) for d in range(2, 16, 2)]),
    # loading, unloading, reloading (sticking throughout: T stays below fN)
    "cycle": ("loose-3d", 20 * PSI, [(20 * PSI + a * PSI, 20 * PSI) for a in (4, 8, 3, 0.5, 6, 9)]),
    # the loose planar array on a proportional path with σ3 rising
    "planar": ("loose-planar", 10 * PSI, [(10 * PSI + a * PSI, 10 * PSI + 0.4 * a * PSI) for a in (2, 5, 9, 12)]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_closed_form_is_the_limit_of_substepping(case):
    array, s30, points = CASES[case]
    closed = _closed(array, YADE, s30, points)
    e32 = _substepped(array, YADE, s30, points, 32)
    e64 = _substepped(array, YADE, s30, points, 64)
    scale = np.abs(closed).max()
    err32 = np.abs(e32 - closed).max() / scale
    err64 = np.abs(e64 - closed).max() / scale
    assert 1e-11 < err64 < err32  # the per-point law really differs, and converges
    assert 3.5 < err32 / err64 < 4.5  # ... as m⁻² (second order)
    richardson = e64 + (e64 - e32) / 3.0
    np.testing.assert_allclose(richardson, closed, rtol=0, atol=1e-11 * scale)


def test_one_step_per_point_differs_by_the_old_discretisation_only():
    """The curve the per-point driver gave for the YADE points (one step per point) differs
    from the closed form by its own discretisation error, and nothing else: 1e-5 of the strain."""
    array, s30, points = CASES["yade"]
    closed = _closed(array, YADE, s30, points)
    model = make_model(array, "consistent", YADE, "no-slip")
    model.reference = True
    c = drivers.stress_path(model, s30, points)
    old = np.stack([c.eps1[0].filled(), c.eps3[0].filled()], axis=1)
    err = np.abs(old - closed).max() / np.abs(closed).max()
    assert 1e-8 < err < 1e-5


def test_collapse_at_the_exact_friction_limit():
    """Loose 3D array: T/N = √2 (σ1 − σ3)/(σ1 + 2σ3) (Love–Weber, DESIGN.md) reaches f at
    σ1* = σ3 (√2 + 2f)/(√2 − f); beyond it the family slides and the array has no equilibrium.
    The closed form locates it exactly (to rounding); the per-point driver bisects to 2^-14 of
    the last interval."""
    s3 = 5 * PSI
    d = np.linspace(0.5, 10, 20) * PSI
    model = make_model("loose-3d", "consistent", YADE, "no-slip")
    c = drivers.triaxial(model, s3, d)
    kinds = [e.kind for e in c.events[0]]
    assert kinds == ["sliding_onset", "collapse"]
    s1_star = s3 * (np.sqrt(2) + 2 * 0.2) / (np.sqrt(2) - 0.2)
    col = c.events[0][1]
    assert col.values["sigma1"] == pytest.approx(s1_star, rel=1e-12)
    assert col.values["sigma3"] == pytest.approx(s3, rel=1e-12)
    k = col.step
    assert s3 + d[k - 1] < s1_star < s3 + d[k]
    assert c.state_names()[k:] == ["failed"] * (d.size - k) and c.state_names()[k - 1] != "failed"
    ref = make_model("loose-3d", "consistent", YADE, "no-slip")
    ref.reference = True
    cr = drivers.triaxial(ref, s3, d)
    assert [(e.kind, e.step) for e in cr.events[0]] == [(e.kind, e.step) for e in c.events[0]]
    assert abs(cr.events[0][1].values["sigma1"] - s1_star) <= (d[1] - d[0]) * 2.0**-13
    np.testing.assert_array_equal(np.ma.getmaskarray(c.eps1), np.ma.getmaskarray(cr.eps1))


@pytest.mark.parametrize("N0, N1", [(0.0, 3.0), (1.0, 1.0), (1.0, 1.0 + 1e-9), (2.0, 0.5), (0.3, 7.0)])
def test_noslip_delta_against_quadrature(N0, N1):
    """Δδ = ∫ dT / (2 G_p a(N)) along the straight segment, a(N) from Hertz (Eq 2.1)."""
    T0, T1 = 0.1 * N0, -0.05 + 0.15 * N1
    mat = Material(10e6 * PSI, 0.2, 0.3, 0.1 * IN)
    gp, estar, rstar = float(mat.gp), float(mat.estar), float(mat.rstar)
    if N1 == N0:
        expected = (T1 - T0) / (2 * gp * float(hertz_radius(N0, mat)))
    else:
        dT_dN = (T1 - T0) / (N1 - N0)
        expected = quad(lambda n: dT_dN / (2 * gp * float(hertz_radius(n, mat))), N0, N1, epsabs=0, epsrel=1e-13)[0]
    assert noslip_delta(T0, T1, N0, N1, gp, estar, rstar) == pytest.approx(expected, rel=1e-11)


def test_noslip_delta_from_zero_is_the_proportional_result():
    """From the unloaded contact along T = λN: δ = 3(2 − ν) T / (8 G a) (Mindlin & Deresiewicz 1953)."""
    mat = Material(10e6 * PSI, 0.2, 0.3, 0.1 * IN)
    for N in (1e-3, 1.0, 40.0):
        got = noslip_delta(0.0, 0.25 * N, 0.0, N, float(mat.gp), float(mat.estar), float(mat.rstar))
        assert got == pytest.approx(float(noslip_proportional_delta(N, 0.25 * N, mat)), rel=1e-14)
