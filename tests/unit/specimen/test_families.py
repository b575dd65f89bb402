"""Contact families: a lattice under axisymmetric load solved once per family of equivalent
contacts (``arrays.contact_families``, ``_path_kernels``) equals the solve over every contact.

Why the equality is exact, not merely close: contacts of one family have bit-identical
kinematic coefficients (the same products of the same numbers: the symmetry of the lattice and
of the load makes their m·n and m·t equal), so they receive bit-identical (α, δ) — δ negated
exactly for a contact seen from its other side — and the deterministic contact law gives them
bit-identical forces; the stress still sums every contact in the lattice's own order, i.e. the
same numbers in the same order as the full lattice.  The one step that relies on arithmetic
rather than identity is the mirrored trial force, −T(−w, −Δ) = T(w, Δ), which holds because
every operation of the trial step is odd under round-to-nearest (negation is exact, rounding is
symmetric) — checked directly below.  The brief's tolerance was 1e-12 relative; the tests ask
for bit equality because that is what the argument gives.
"""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.specimen import _kernels as K
from virtual_lab.specimen.arrays import LATTICES, contact_families
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
IN = 0.0254

EXPECTED = {
    # array: (rep, sgn): families per contact and the side each contact is seen from
    "loose-planar": ([0, 0], [1, 1]),  # the two 45° contacts, images under the mirror x → −x
    "dense-planar": ([0, 0, 2], [1, 1, 1]),  # the two 60° contacts; F0 on its own
    "loose-3d": ([0, 0, 0], [1, 1, 1]),  # three up (= three down): the 120° rotation about [111]
    "fcc": ([0, 0, 2, 2, 2, 2], [1, 1, 1, -1, 1, -1]),  # 2 horizontal, 4 inclined (90° rotations, mirrors)
}


@pytest.mark.parametrize("name", sorted(LATTICES))
def test_families_of_the_lattices(name):
    rep, sgn, crep = contact_families(*LATTICES[name].coefficients(np.array([0.00254, 0.1, 3.0])))
    assert rep.tolist() == EXPECTED[name][0]
    assert sgn.tolist() == EXPECTED[name][1]
    # the law steps one contact per family and side: fcc's mirrored inclined contacts step on their own
    assert crep.tolist() == {"fcc": [0, 0, 2, 3, 2, 3]}.get(name, rep.tolist())


def test_sets_that_disagree_get_no_families():
    a1, a3, b1, b3 = (c.copy() for c in LATTICES["fcc"].coefficients(np.array([0.001, 0.002])))
    a1[1, 4] *= 1.0 + 1e-15
    rep, sgn, crep = contact_families(a1, a3, b1, b3)
    assert rep.tolist() == list(range(6)) and crep.tolist() == list(range(6)) and np.all(sgn == 1)


def test_trial_step_is_odd_bit_for_bit():
    """The mirrored contact's trial force is the representative's negated, exactly."""
    rng = np.random.default_rng(3)
    lam = 0.37
    work = np.empty(64)
    for _ in range(300):
        n = int(rng.integers(2, 9))
        d_old = rng.uniform(0.5, 2.0)
        ys = np.sort(np.r_[0.0, rng.uniform(0, d_old, n - 2), d_old])
        ws = np.cumsum(np.r_[0.0, rng.uniform(-lam, lam, n - 1) * np.diff(ys)])
        ws -= ws[-1]  # w(d) = 0, slopes within ±λ
        d_new = d_old * rng.uniform(0.7, 1.3)
        step = rng.uniform(-1.5, 1.5) * lam * d_new
        a = K._clip_step(ys, ws, n, d_old, d_new, step, lam, work, work, False)
        b = K._clip_step(ys, -ws, n, d_old, d_new, -step, lam, work, work, False)
        assert b[0] == -a[0] and b[1:] == a[1:]


def _histories(model, path):
    out = []
    for s1, s3 in path:
        out.append(model.solve_stress(s1, s3).copy())
    return out


def _path(kind):
    if kind == "triaxial":  # load, unload, reload through partial and gross sliding
        amp = np.r_[np.linspace(0, 12, 13), np.linspace(12, 1, 12), np.linspace(1, 16, 16)]
        return [(20 * PSI + a * PSI, 20 * PSI) for a in amp]
    # lateral unloading then reloading at constant σ1
    s3 = np.r_[np.linspace(20, 9, 12), np.linspace(9, 22, 14)]
    return [(24 * PSI, s * PSI) for s in s3]


@pytest.mark.parametrize("name", sorted(LATTICES))
@pytest.mark.parametrize("kind", ["triaxial", "lateral"])
def test_family_solve_equals_the_full_lattice_bit_for_bit(name, kind):
    """Mindlin–Deresiewicz: the family solve against the ``reference`` model, which solves
    contact by contact — the computation of the kernels before the families, operation for
    operation (and the run files of the shipped protocols, which go through these solves, are
    bit for bit those of before: tests/regression/compare_runs.py)."""
    mat = Material(10e6 * PSI, 0.2, np.array([0.25, 0.4, 0.6]), 0.1 * IN)
    fam, full = make_model(name, "consistent", mat), make_model(name, "consistent", mat)
    full.reference = True
    for m in (fam, full):
        assert np.all(m.hydrostatic(20 * PSI))
    oks_fam = _histories(fam, _path(kind))
    oks_full = _histories(full, _path(kind))
    np.testing.assert_array_equal(np.array(oks_fam), np.array(oks_full))
    np.testing.assert_array_equal(fam.eps, full.eps)
    st_f, st_r = fam.state, full.state
    for attr in ("alpha", "delta", "N", "T", "slide", "dissipated", "state", "nbk", "stick_depth"):
        np.testing.assert_array_equal(getattr(st_f, attr), getattr(st_r, attr), err_msg=attr)
    np.testing.assert_array_equal(st_f.ys, st_r.ys)
    np.testing.assert_array_equal(st_f.ws, st_r.ws)
    # the one-dimensional solve and the compiled path too
    e3 = fam.eps[:, 1].copy()
    np.testing.assert_array_equal(fam.solve_oned(30 * PSI, e3), full.solve_oned(30 * PSI, e3))
    np.testing.assert_array_equal(fam.eps, full.eps)
    s1 = np.linspace(30, 36, 7) * PSI
    s3 = np.broadcast_to(fam.stress()[:, 1], (s1.size, fam.P))
    np.testing.assert_array_equal(s3, np.broadcast_to(full.stress()[:, 1], (s1.size, fam.P)))
    ea, na = fam.solve_stress_path(np.broadcast_to(s1[:, None], s3.shape), s3)
    eb, nb = full.solve_stress_path(np.broadcast_to(s1[:, None], s3.shape), s3)
    assert na == nb
    np.testing.assert_array_equal(ea, eb)


@pytest.mark.parametrize("name", sorted(LATTICES))
@pytest.mark.parametrize("tangential", ["mindlin-deresiewicz", "no-slip"])
def test_family_kernels_equal_the_same_kernels_contact_by_contact(name, tangential):
    """The reduction alone, for both laws: the same compiled solves with every contact its own
    family (rep = crep = identity) give the same bits."""
    mat = Material(10e6 * PSI, 0.2, np.array([0.3, 0.5]), 0.1 * IN)
    fam, one = make_model(name, "consistent", mat, tangential), make_model(name, "consistent", mat, tangential)
    C = one.C
    one.families = (np.arange(C), np.ones(C), np.arange(C))
    for m in (fam, one):
        m.hydrostatic(20 * PSI)
    a = _histories(fam, _path("triaxial"))
    b = _histories(one, _path("triaxial"))
    np.testing.assert_array_equal(np.array(a), np.array(b))
    np.testing.assert_array_equal(fam.eps, one.eps)
    np.testing.assert_array_equal(fam.state.T, one.state.T)
    np.testing.assert_array_equal(fam.state.delta, one.state.delta)
