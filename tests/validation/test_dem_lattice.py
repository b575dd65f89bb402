"""The DEM specimen on LAMMPS against closed forms and the array model (issue 14, item 3).

The simple cubic array on its [111] diagonal (loose-3d) is a Bravais lattice: every sphere is a
centre of symmetry, so it deforms affinely and all its contacts of one orientation carry the same
forces.  Three references:

* hydrostatic compression: N = p ℓ² with ℓ = 2r(1 − ε) the current branch length (Love–Weber
  for the cubic cell, ℓ³ per sphere; N = 4 p r² at ε → 0, DESIGN.md "Physics notes"), and
  Hertz ε = α / 2r;
* :class:`AffineLattice` below: the same contact laws (Hertz, the incremental no-slip Mindlin
  stiffness 4G a / (2 − ν) with the Coulomb cap: contact.NoSlip) on the exact affine
  kinematics of the lattice (branch vectors F·b₀, stresses in the current volume) — what the DEM
  must give up to its servo tolerance and time integration;
* the project's consistent loose-3d model with ``tangential="no-slip"`` (the issue's criterion:
  ε1 and ε3 within 1 %, the sliding limit within 2 %).  That model linearises the kinematics at
  the stress-free state; at σ3 = 30 psi the contacts are strained by ε ≈ 4.2e-4, which changes
  the small lateral strain (ε3/ε1 ≈ −0.04, a near cancellation of the normal and the tangential
  compliance) by 0.95–0.98 % — the exact-kinematics reference gives that difference alone, so the
  1 % criterion on ε3 holds with little margin by construction, not by accident of the DEM.

Material: E = 10e6 psi, ν = 0.2, f = 0.2, r = 0.1 in, σ3 = 30 psi, Δσ1 = 2 … 14 psi (issue 14).
The servo runs at stress_tol = force_tol = 1e-6 (the lateral strain at Δσ1 = 2 psi is 7.8e-7; a
stress error of 1e-6 · 44 psi moves it by at most 0.06 %).
"""

import numpy as np
import pytest

from virtual_lab.specimen import drivers
from virtual_lab.specimen.factory import make_specimen

pytest.importorskip("lammps")

from virtual_lab.specimen.dem.packing import lattice_packing  # noqa: E402
from virtual_lab.specimen.dem.servo import ServoSettings  # noqa: E402

PSI = 6894.757293168
E, NU, F, R = 10e6 * PSI, 0.2, 0.2, 0.00254
SIGMA3 = 30 * PSI
DSIGMA = np.arange(2.0, 15.0, 2.0) * PSI
TIGHT = ServoSettings(stress_tol=1e-6, force_tol=1e-6)


class AffineLattice:
    """Exact affine kinematics of the loose-3d lattice with contact.NoSlip, integrated with the
    midpoint rule over straight strain paths (cell strains compression positive)."""

    ESTAR = E / (2 * (1 - NU**2))
    RSTAR = R / 2
    KT = 4 * E / (2 * (1 + NU)) / (2 - NU)  # 4G/(2 − ν)

    def __init__(self):
        rot = np.array([[1.0, -1.0, 0.0], [1.0, 1.0, -2.0], [1.0, 1.0, 1.0]])
        rot /= np.linalg.norm(rot, axis=1, keepdims=True)
        self.b0 = 2 * R * rot.T  # the three cube axes in the loading frame (rows)
        self.T = np.zeros((3, 3))
        self.eps = np.zeros(3)

    def _branch(self, eps):
        return self.b0 * (1 - np.asarray(eps))

    def _normal(self, b):
        length = np.linalg.norm(b, axis=1)
        alpha = np.maximum(2 * R - length, 0.0)
        return 4 / 3 * self.ESTAR * np.sqrt(self.RSTAR) * alpha**1.5, np.sqrt(self.RSTAR * alpha), b / length[:, None]

    def _walk(self, eps, substeps=64):
        T = self.T.copy()
        for k in range(substeps):
            ea = self.eps + (eps - self.eps) * k / substeps
            eb = self.eps + (eps - self.eps) * (k + 1) / substeps
            ba, bb = self._branch(ea), self._branch(eb)
            _, a_mid, n_mid = self._normal(0.5 * (ba + bb))
            Nb, _, nb = self._normal(bb)
            mag = np.linalg.norm(T, axis=1)
            T = T - np.sum(T * nb, axis=1)[:, None] * nb
            new = np.linalg.norm(T, axis=1)
            T *= np.where(new > 0, mag / np.where(new > 0, new, 1), 0)[:, None]
            db = bb - ba
            T = T + self.KT * a_mid[:, None] * (db - np.sum(db * n_mid, axis=1)[:, None] * n_mid)
            mag = np.linalg.norm(T, axis=1)
            over = mag > F * Nb
            T[over] *= (F * Nb[over] / mag[over])[:, None]
        return T

    def stress(self, eps, T):
        b = self._branch(eps)
        N, _, n = self._normal(b)
        forces = N[:, None] * n - T
        return np.diag(forces.T @ b) / (np.prod(1 - np.asarray(eps)) * (2 * R) ** 3)

    def solve(self, s1, s3, guess):
        """Commit the (ε1, ε3) whose straight path from the committed state carries (s1, s3)."""
        def residual(x):
            eps = np.array([x[1], x[1], x[0]])
            s = self.stress(eps, self._walk(eps))
            return np.array([s[2] - s1, 0.5 * (s[0] + s[1]) - s3])
        x = np.asarray(guess, float)
        for _ in range(30):
            r = residual(x)
            if np.max(np.abs(r)) < 1e-10 * s1:
                break
            J = np.empty((2, 2))
            for j in range(2):
                h = np.zeros(2)
                h[j] = 1e-9
                J[:, j] = (residual(x + h) - r) / 1e-9
            x = x - np.linalg.solve(J, r)
        eps = np.array([x[1], x[1], x[0]])
        self.T, self.eps = self._walk(eps), eps
        return x


def hydrostatic_strain(p):
    """ε with N = p (2r(1 − ε))² and Hertz N = 4/3 E* √R* (2rε)^{3/2}, by fixed point."""
    eps = 0.0
    for _ in range(60):
        N = p * (2 * R * (1 - eps)) ** 2
        eps = (3 * N / (4 * AffineLattice.ESTAR * np.sqrt(AffineLattice.RSTAR))) ** (2 / 3) / (2 * R)
    return eps


@pytest.fixture(scope="module")
def dem_curve():
    model = make_specimen("dem", packing=lattice_packing("loose-3d", R, cells=2), modulus=E, poisson=NU,
                          friction=F, servo=TIGHT)
    # 16 psi lies past the sliding limit: the driver locates the collapse by halving (a lattice's
    # 14 halvings, as the array model's)
    assert model.collapse_halvings == 14
    curve = drivers.run_test(model, "triaxial", SIGMA3, np.append(DSIGMA, 16 * PSI))
    return model, curve


def test_hydrostatic_lattice_against_the_closed_form():
    model = make_specimen("dem", packing=lattice_packing("loose-3d", R, cells=2), modulus=E, poisson=NU,
                          friction=F, servo=TIGHT)
    assert model.hydrostatic(SIGMA3).all()
    eps = hydrostatic_strain(SIGMA3)
    N, T = model.contact_forces()
    assert N.size == 144  # 48 spheres × 6 contacts / 2
    # all contacts alike, to the servo's stress tolerance (1e-6)
    np.testing.assert_allclose(N, SIGMA3 * (2 * R * (1 - eps)) ** 2, rtol=3e-6)
    # isotropic affine compression loads no tangential spring; the relaxation to an unbalanced
    # force of 1e-6 leaves them at a few 1e-7 of N
    np.testing.assert_allclose(T, 0.0, atol=1e-6 * N.max())
    np.testing.assert_allclose(model.eps[0], [eps, eps], rtol=3e-6)
    # against N = 4 p r² itself the difference is the finite-strain factor (1 − ε)², 2ε = 8.4e-4
    assert np.mean(N) / (4 * SIGMA3 * R**2) - 1 == pytest.approx(-2 * eps, rel=2e-3)


def test_triaxial_lattice_against_exact_affine_kinematics(dem_curve):
    model, curve = dem_curve
    ref = AffineLattice()
    e_h = hydrostatic_strain(SIGMA3)
    ref.eps = np.full(3, e_h)
    guess = np.array([e_h, e_h])
    for k, d in enumerate(DSIGMA):
        x = ref.solve(SIGMA3 + d, SIGMA3, guess)
        guess = x
        # DEM: ε1 to 2e-5, ε3 to 1e-3 (the servo tolerance bounds them at 2e-5 and 6e-4 at the
        # first point; LAMMPS' first-order tangential integration adds path_accuracy = 1e-5)
        assert curve.eps1[0, k] == pytest.approx(x[0] - e_h, rel=2e-5)
        assert curve.eps3[0, k] == pytest.approx(x[1] - e_h, rel=1e-3)


def test_triaxial_lattice_against_the_consistent_model(dem_curve):
    _, curve = dem_curve
    ref = make_specimen(array="loose-3d", formulation="consistent", tangential="no-slip", modulus=E, poisson=NU,
                        friction=F, radius=R)
    arr = drivers.run_test(ref, "triaxial", SIGMA3, np.append(DSIGMA, 16 * PSI))
    n = DSIGMA.size
    np.testing.assert_allclose(curve.eps1[0, :n], arr.eps1[0, :n], rtol=0.01)
    np.testing.assert_allclose(curve.eps3[0, :n], arr.eps3[0, :n], rtol=0.01)
    assert curve.state_names()[:n] == ["elastic"] * n
    limit = {kind: [ev.values["dsigma1"] for ev in events if ev.kind == "collapse"]
             for kind, events in (("dem", curve.events[0]), ("array", arr.events[0]))}
    assert limit["array"][0] / PSI == pytest.approx(14.82, abs=0.01)  # the number
    assert limit["dem"][0] == pytest.approx(limit["array"][0], rel=0.02)
    assert curve.state_names()[-1] == "failed"
