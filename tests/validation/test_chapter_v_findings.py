"""The qualitative findings of Chapter V of report 99-1 (Armstrong & Dunlap 1966) as tests.

Each test cites the figure and page it checks.  Page numbers: Chapter V runs from p. 54 to
p. 97 and its figure pages are unnumbered in our copy; the Conclusions are pp. 98–99.  The
parameters are taken from the factorials of Figures 4.11–4.13 (E 5–20 × 10⁶ psi, ν 0.1–0.5,
F 0.05–0.5, σ3 = 5, 10, 20, 30 psi); ν = 0.5 of Figure 4.12 is outside the library's
0 <= ν < 0.5, so 0.45 stands for it.

Where a finding does not hold in a formulation the test is written for the formulation
where it holds; a finding that holds in neither is a strict xfail whose reason gives the
numbers (so that the suite reports it, and fails if the library ever changes behaviour).
"""

import numpy as np
import pytest

from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
R = 1e-3  # sphere radius [m]; strains do not depend on it (every length scales with r)
FORMULATIONS = ("published", "consistent")
ARRAYS = ("loose-planar", "dense-planar", "loose-3d")
SIGMA3 = np.array([5.0, 10.0, 20.0, 30.0]) * PSI  # the factorials' confining pressures
# a friction coefficient and Poisson's ratio from each array's factorial (Figures 4.11–4.13)
TYPICAL = {"loose-planar": (0.1, 0.2), "dense-planar": (0.3, 0.3), "loose-3d": (0.2, 0.2)}


def _run(test, array, formulation, E, nu, f, sigma3, dsigma1):
    model = make_model(array, formulation, Material(E, nu, f, R))
    return drivers.run_test(model, test, sigma3, dsigma1)


def _tangent(curve, dsigma1):
    """Tangent moduli Δσ/Δε1 [Pa] between consecutive points (P, S−1), NaN past failure."""
    e = np.ma.filled(curve.eps1.astype(float), np.nan)
    return np.diff(dsigma1) / np.diff(e, axis=1)


def _collapse(curve, p):
    """Δσ1 [Pa] of the collapse event of set p, or inf if the curve did not fail."""
    for ev in curve.events[p]:
        if ev.kind == "collapse":
            return ev.values["dsigma1"]
    return np.inf


# ---------------------------------------------------------------- secant modulus (σ3, E)
@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("array", ARRAYS)
def test_secant_modulus_rises_with_confining_pressure_triaxial(array, formulation):
    """Principal conclusion 1 (p. 2): "the secant modulus [increases] with increase in
    lateral pressure"; Figures 5.6–5.7 (dense planar, finding D), 5.16 (3D, "the secant
    modulus increased considerably"), Conclusions p. 98 (dense 4), p. 99 (3D 4: the fan)."""
    f, nu = TYPICAL[array]
    E = np.repeat([5e6, 10e6, 20e6], 4) * PSI
    s3 = np.tile(SIGMA3, 3)
    # 1 psi is below the triaxial failure stress of every set (3D published at σ3 = 5 psi,
    # F = 0.2: Δσ1 = 5 × (0.940 + 1.771F)/(0.940 − 0.665F) − 5 = 3.0 psi)
    d = np.array([0.5, 1.0]) * PSI
    c = _run("triaxial", array, formulation, E, nu, f, s3, d)
    assert not np.ma.getmaskarray(c.eps1).any()
    secant = (d[-1] / c.eps1[:, -1]).reshape(3, 4)
    assert np.all(np.diff(secant, axis=1) > 0), secant / PSI


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("array", ARRAYS)
def test_secant_modulus_rises_with_modulus_of_spheres_triaxial(array, formulation):
    """Figure 5.8 (dense planar, finding A: "increasing the modulus of elasticity ...
    increased the secant modulus"), Figure 5.15 (3D: "the tangent modulus increased").

    Stronger than the report's statement: at fixed stresses every contact compliance
    (Hertz α ∝ (N/E)^{2/3}, Mindlin δ ∝ N/Ga ∝ N^{2/3} E^{-2/3}) scales as E^{-2/3}, so the
    secant modulus scales exactly as E^{2/3}.  The consistent formulation solves each step by
    a Newton iteration converged to 1e-12 of the stress: rel 1e-8 leaves room for that only.
    """
    f, nu = TYPICAL[array]
    E = np.array([5e6, 10e6, 20e6]) * PSI
    d = np.array([0.5, 1.0]) * PSI
    c = _run("triaxial", array, formulation, E, nu, f, 10 * PSI, d)
    secant = d[-1] / np.asarray(c.eps1[:, -1])
    assert np.all(np.diff(secant) > 0)
    assert np.allclose(secant / secant[0], (E / E[0]) ** (2.0 / 3.0), rtol=1e-8)


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("array", ("loose-planar", "loose-3d"))
def test_secant_modulus_rises_with_sigma3_and_E_one_dimensional(array, formulation):
    """One-dimensional compression: Figure 5.2 (loose planar, "as E increased there was a
    significant increase in the secant modulus"), Figure 5.5 ("as the confining pressure
    increased the secant modulus increased"), Figures 5.27, 5.28 (3D array)."""
    f, nu = TYPICAL[array]
    E = np.repeat([5e6, 10e6], 4) * PSI
    s3 = np.tile(SIGMA3, 2)
    d = np.array([10.0, 20.0]) * PSI
    c = _run("one-dimensional", array, formulation, E, nu, f, s3, d)
    secant = (d[-1] / c.eps1[:, -1]).reshape(2, 4)
    assert np.all(np.diff(secant, axis=1) > 0)
    assert np.all(secant[1] > secant[0])


# ---------------------------------------------------------------- loose planar: reverse S
LOOSE_1D = [  # (E [psi], ν, F, σ3 [psi]) from Figure 4.11
    (5e6, 0.2, 0.10, 5.0), (13e6, 0.2, 0.10, 5.0), (5e6, 0.1, 0.10, 5.0), (5e6, 0.3, 0.10, 5.0),
    (5e6, 0.2, 0.05, 5.0), (5e6, 0.2, 0.20, 5.0), (9e6, 0.15, 0.15, 20.0), (5e6, 0.2, 0.10, 30.0),
]


def _loose_planar_1d(formulation):
    E, nu, F, s3 = (np.array(v) for v in zip(*LOOSE_1D))
    # 0.05 psi steps to 5 psi (the inflections lie at 0.7-10 psi), then 0.25 psi to 100 psi
    # (the report stopped its one-dimensional curves at 100 psi)
    d = np.r_[np.arange(1, 101) * 0.05, 5.0 + np.arange(1, 381) * 0.25] * PSI
    c = _run("one-dimensional", "loose-planar", formulation, E * PSI, nu, F, s3 * PSI, d)
    return c, d, _tangent(c, d)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_loose_planar_one_dimensional_reverse_s(formulation):
    """Figures 5.1–5.5 and principal conclusion 2 (p. 2): the loose planar array in
    one-dimensional compression gives the reverse-S curve — the tangent modulus first
    decreases (slip spreading over the contacts, curve concave to the strain axis), then
    increases (Hertzian stiffening, concave to the stress axis): an inflection point.

    Asserted per set: the tangent modulus falls monotonically to a minimum strictly inside
    the curve and rises monotonically after it (an inflection, located to one step), and
    the minimum is at least 20 % below the initial and the final tangent moduli (the
    report's curves show a marked S, not a wobble)."""
    c, d, tan = _loose_planar_1d(formulation)
    assert not np.ma.getmaskarray(c.eps1).any()
    for p in range(len(LOOSE_1D)):
        t = tan[p]
        i = int(np.argmin(t))
        assert 5 <= i <= t.size - 5, (LOOSE_1D[p], i)
        assert t[i] < 0.8 * t[0] and t[i] < 0.8 * t[-1], (LOOSE_1D[p], t[0] / PSI, t[i] / PSI, t[-1] / PSI)
        assert np.all(np.diff(t[: i + 1]) < 0) and np.all(np.diff(t[i:]) > 0), LOOSE_1D[p]


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_loose_planar_inflection_moves_with_F_and_nu_not_E(formulation):
    """Chapter V, loose planar findings A–C (Figures 5.2–5.4): "Changing E had no effect on
    the position of the inflection point"; "as μ increased ... the coordinates of the
    inflection point increased"; "as F increased the stress at which inflection occurred
    also increased".  Resolution: the tangent-modulus minimum is located to one 0.05 psi
    step, so "no effect" is asserted as the same step."""
    c, d, tan = _loose_planar_1d(formulation)
    at = d[np.argmin(tan, axis=1)]
    idx = {case: k for k, case in enumerate(LOOSE_1D)}
    base = at[idx[(5e6, 0.2, 0.10, 5.0)]]
    assert at[idx[(13e6, 0.2, 0.10, 5.0)]] == base                                  # E: none
    assert at[idx[(5e6, 0.1, 0.10, 5.0)]] < base < at[idx[(5e6, 0.3, 0.10, 5.0)]]    # ν: rises
    assert at[idx[(5e6, 0.2, 0.05, 5.0)]] < base < at[idx[(5e6, 0.2, 0.20, 5.0)]]    # F: rises


# ---------------------------------------------------------------- dense planar: concave
DENSE = [(F, nu) for F in (0.2, 0.3, 0.4, 0.5) for nu in (0.2, 0.3, 0.4, 0.45)]  # Figure 4.12


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "Conclusions p. 98 (dense planar 2) and Figures 5.6-5.10: 'always concave to the strain "
    "axis'. Neither formulation reproduces it (numbers at the time of writing, E = 5e6 psi, "
    "1 psi steps): published, the tangent modulus RISES monotonically up to the collapse "
    "(F = nu = 0.2, sigma3 = 5 psi: 62.1e3 -> 82.7e3 psi at dsigma1 = 20.6 psi; sigma3 = 30 psi: "
    "110e3 -> 151e3 psi): Hertzian stiffening wins over the reconstructed Eq 3.12; consistent, "
    "it rises 53.0e3 -> 58.1e3 psi with a dip at the sliding onset of the F0 contact (5.4 psi) "
    "and falls only in the last 2 psi before the collapse (48.7e3 psi), and for F = 0.4-0.5 it "
    "rises over the whole curve (sigma3 = 30 psi: 99.9e3 -> 173e3 psi)."))
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_dense_planar_triaxial_concave_to_strain_axis(formulation):
    """Figures 5.6–5.10, Conclusions p. 98 (dense 2): "The stress-strain curves were always
    concave to the strain axis" — the tangent modulus never increases along a triaxial
    curve up to failure.  A rise of 0.5 % between neighbouring 1 psi steps is allowed for
    the finite-difference tangent (smooth to ~0.1 % at this step)."""
    F, nu = (np.array(v) for v in zip(*DENSE))
    d = np.arange(1, 201) * 1.0 * PSI
    for s3 in (5.0, 30.0):
        c = _run("triaxial", "dense-planar", formulation, 5e6 * PSI, nu, F, s3 * PSI, d)
        tan = _tangent(c, d)
        for p in range(len(DENSE)):
            t = tan[p][np.isfinite(tan[p])]
            assert np.all(t[1:] <= 1.005 * t[:-1]), (DENSE[p], s3, t[0] / PSI, t.max() / PSI)


# ---------------------------------------------------------------- 3D: Poisson's ratio
def test_poisson_ratio_has_little_effect_on_3d_triaxial_strain():
    """Figure 5.13 ("when Poisson's ratio was the only parameter varied, there was no
    appreciable effect on the shape or load carrying capacity"), and the 3D summary
    ("Poisson's ratio had no apparent effect on strain").

    Quantified: for ν 0.2 → 0.4 the axial strain at the same stress changes by less than 5 %
    over the whole factorial of Figure 4.13 (E 5–20 × 10⁶ psi, F 0.2, 0.4, σ3 5–30 psi),
    both formulations, up to 95 % of the lowest failure stress.  Why 5 %: a single contact
    feels ν twice as much and in opposite directions — Hertz α ∝ (1 − ν²)^{2/3} falls 8.5 %,
    the Mindlin compliance (2 − ν)(1 + ν)^{2/3}/(1 − ν)^{1/3} rises 8.4 % — so "little" is
    their cancellation to well below either; and the effects the report does call
    appreciable are an order of magnitude larger (E 5 → 10 × 10⁶ psi: −37 %, asserted below
    as > 30 %).  Measured: at most 4.2 % (published), 4.3 % (consistent)."""
    E = np.repeat([5e6, 10e6, 15e6, 20e6], 8) * PSI
    F = np.tile(np.repeat([0.2, 0.4], 4), 4)
    s3 = np.tile(SIGMA3, 8)
    # lowest failure: consistent, F = 0.2, σ3 = 5 psi: Δσ1 = 2.47 psi; 95 % of it
    d = np.linspace(0.05, 0.95, 10) * 2.47 * PSI
    for formulation in FORMULATIONS:
        e = {}
        for nu in (0.2, 0.4):
            c = _run("triaxial", "loose-3d", formulation, E, nu, F, s3, d)
            assert not np.ma.getmaskarray(c.eps1).any()
            e[nu] = np.asarray(c.eps1)
        change = np.abs(e[0.4] / e[0.2] - 1.0)
        assert change.max() < 0.05, (formulation, change.max())
        # contrast: the modulus of the spheres, which the report finds significant
        c5 = _run("triaxial", "loose-3d", formulation, 5e6 * PSI, 0.2, 0.2, 10 * PSI, d)
        c10 = _run("triaxial", "loose-3d", formulation, 10e6 * PSI, 0.2, 0.2, 10 * PSI, d)
        assert np.all(1.0 - np.asarray(c10.eps1) / np.asarray(c5.eps1) > 0.30)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_poisson_ratio_does_not_change_3d_failure_stress(formulation):
    """Figure 5.13: no appreciable effect of ν on the load carrying capacity (the 3D summary:
    "the load carrying capacity ... was affected little by changes in Poisson's ratio").
    In both formulations the contact forces are statics alone, so the collapse stress
    (T = FN) does not depend on ν at all; located by 14 halvings of a 0.25 psi step
    (1.5e-5 psi), asserted to 1e-4 psi."""
    d = np.arange(1, 81) * 0.25 * PSI
    c = _run("triaxial", "loose-3d", formulation, 10e6 * PSI, np.array([0.2, 0.4]), 0.4, 10 * PSI, d)
    fail = [_collapse(c, p) for p in range(2)]
    assert np.isfinite(fail).all()
    assert fail[0] == pytest.approx(fail[1], abs=1e-4 * PSI)


# ---------------------------------------------------------------- friction and failure
@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("array, Fs, top", [
    ("dense-planar", (0.2, 0.3, 0.4, 0.5), 400.0),   # Figures 4.12, 5.9
    ("loose-3d", (0.2, 0.3, 0.4), 40.0),             # Figures 4.13, 5.14
])
def test_friction_raises_the_failure_stress(array, Fs, top, formulation):
    """Figure 5.9 (dense planar: increasing F "did increase the stress at which failure
    occurred"; Conclusions p. 98, dense 3: "markedly"), Figure 5.14 (3D: "the load carrying
    capacity of the array increased").  Triaxial at σ3 = 10 psi to failure: the collapse
    event's Δσ1 rises strictly with F (and at least by 30 % per 0.1 of F: "markedly")."""
    Fs = np.array(Fs)
    d = np.linspace(top / 200, top, 200) * PSI
    c = _run("triaxial", array, formulation, 5e6 * PSI, 0.2, Fs, 10 * PSI, d)
    fail = np.array([_collapse(c, p) for p in range(Fs.size)])
    assert np.isfinite(fail).all(), fail / PSI
    assert np.all(fail[1:] > 1.3 * fail[:-1]), fail / PSI
