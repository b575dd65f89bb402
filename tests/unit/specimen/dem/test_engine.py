"""The LAMMPS engine: exact restarts, affine cell moves, the cell-length guard.

Material of the report's examples (E = 10e6 psi, ν = 0.2), spheres of r = 0.1 in.
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError

pytest.importorskip("lammps")

from virtual_lab.specimen.dem.engine import LammpsEngine  # noqa: E402
from virtual_lab.specimen.dem.packing import lattice_packing  # noqa: E402

PSI = 6894.757293168
E, NU, R = 10e6 * PSI, 0.2, 0.00254


def lattice_engine():
    pk = lattice_packing("loose-3d", R, cells=2)
    s = 1 - 4e-4  # compressed affinely to about 30 psi
    return LammpsEngine(pk.positions * s, pk.radii, pk.box * s, reference_box=pk.box, modulus=E, poisson=NU,
                        friction=0.2, rotations=False)


def test_restart_puts_back_the_contact_history_exactly():
    # a deviatoric move loads the tangential springs; a state written and read back carries the
    # same stress and continues bit for bit as the state that was never written (before the
    # pair cutoff was given explicitly, read_restart lost 56 of the 144 contacts)
    eng = lattice_engine()
    try:
        eng.move(np.array([-1e-5, -1e-5, 4e-5]), 200)
        eng.run(2000)
        before = eng.measure()
        path = eng.save_state("t")
        eng.move(np.array([0.0, 0.0, 1e-5]), 100)
        eng.run(500)
        straight_on = eng.measure()["stress"]
        eng.load_state(path)
        back = eng.measure()
        assert back["contacts"] == before["contacts"] == 144
        assert np.array_equal(back["stress"], before["stress"])
        eng.move(np.array([0.0, 0.0, 1e-5]), 100)
        eng.run(500)
        assert np.array_equal(eng.measure()["stress"], straight_on)
    finally:
        eng.close()


def test_contacts_across_the_periodic_boundary_see_the_moving_cell():
    # two identical oblique dimers, one inside the cell and one straddling its z boundary, so
    # heavy that they follow the affine field: after a 10-step move both carry the same normal
    # force.  With the box updated at the end of each step (fix deform's order) the straddling
    # one lagged by one step's deformation (0.35 % off after 10 steps of 1e-7 strain).
    d, L = 2 * R, 20 * R
    n = np.array([0.3, 0.4, np.sqrt(0.75)])
    b = (d - 4e-4 * d) * n
    inside, straddling = np.full(3, L / 2), np.array([L / 2 + 0.1 * d, L / 2 + 0.2 * d, 0.0])
    pos = np.mod(np.array([inside - b / 2, inside + b / 2, straddling - b / 2, straddling + b / 2]), L)
    heavy = 1e14
    eng = LammpsEngine(pos, np.full(4, R), np.full(3, L), modulus=E, poisson=NU, friction=0.9, density=heavy,
                       dt_fraction=0.15 * np.sqrt(2650 / heavy), damping=0.0, rotations=False)
    try:
        eng.move(np.array([1e-5, 0.0, 3e-5]), 10)
        N, T = eng.contact_forces()
        assert N.size == 2
        assert N[0] == pytest.approx(N[1], rel=1e-5)
        assert T[0] == pytest.approx(T[1], rel=1e-4)  # 4e-5: a residual of O(1/steps)
    finally:
        eng.close()


def test_a_cell_shorter_than_two_diameters_is_refused():
    # LAMMPS keys a contact's history by the partner's id: a sphere must not touch two images
    # of one sphere
    with pytest.raises(InputError):
        LammpsEngine(np.zeros((1, 3)) + 0.001, [R], [3.9 * R, 10 * R, 10 * R], modulus=E, poisson=NU, friction=0.2)
    with pytest.raises(InputError):
        lattice_packing("loose-3d", R, cells=1)
