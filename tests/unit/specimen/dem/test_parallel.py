"""The DEM specimen on 1 and 2 MPI ranks (mpiexec of the MPICH wheel): the same curve, on the
lattice and on a random packing (the 100-sphere fixture of tests/validation/test_dem_random.py).

The loose-3d lattice deforms affinely, so the domain decomposition changes only the order of
the force sums: the strains agree to round-off.  The issue's criterion is 1e-6 relative.
"""

import json

import numpy as np
import pytest

from virtual_lab.cli import main

pytest.importorskip("lammps")

from virtual_lab.specimen.dem.packing import lattice_packing, save_packing  # noqa: E402
from virtual_lab.specimen.dem.parallel import run_curve  # noqa: E402
from virtual_lab.specimen.dem.servo import ServoSettings  # noqa: E402

PSI = 6894.757293168


def test_one_and_two_ranks_agree(tmp_path, capsys):
    pk = lattice_packing("loose-3d", 0.00254, cells=2)
    pk.metadata["material"] = {"modulus": 10e6 * PSI, "poisson": 0.2, "friction": 0.2}
    path = save_packing(pk, tmp_path / "l.npz")
    one = run_curve(path, "triaxial", 30 * PSI, [2 * PSI], ranks=1, servo=ServoSettings(stress_tol=1e-6, force_tol=1e-6))
    rc = main(["packing", "curve", str(path), "--test", "triaxial", "--sigma3", "30", "--dsigma1", "2",
               "--ranks", "2", "--stress-tol", "1e-6", "--force-tol", "1e-6", "--format", "json"])
    assert rc == 0
    two = json.loads(capsys.readouterr().out)
    assert one["ranks"] == 1 and two["ranks"] == 2
    for key in ("eps1", "eps3"):
        assert two["rows"][0][key] == pytest.approx(one["rows"][0][key], rel=1e-6)
    assert all(r["converged"] for r in two["servo"])
    assert np.isclose(two["rows"][0]["dsigma1"], 2.0)  # psi in the command line's output


def test_random_packing_curve_on_one_and_two_ranks():
    # a random packing's trajectory is chaotic in principle (the ranks add the force sums in
    # another order), but below its yield the round-off does not grow: the 500-sphere packing
    # agreed to 8e-12 (docs/dem.md); the criterion is 1e-6 relative on a curve
    from pathlib import Path

    packing = Path(__file__).parents[3] / "validation" / "data" / "dem" / "uniform-100-seed1.npz"
    one = run_curve(packing, "triaxial", 30 * PSI, [1 * PSI, 2 * PSI], ranks=1)
    two = run_curve(packing, "triaxial", 30 * PSI, [1 * PSI, 2 * PSI], ranks=2)
    assert two["ranks"] == 2
    assert [r["converged"] for r in two["servo"]] == [True] * 3
    for a, b in zip(one["rows"], two["rows"]):
        for key in ("eps1", "eps3"):
            assert b[key] == pytest.approx(a[key], rel=1e-6)
