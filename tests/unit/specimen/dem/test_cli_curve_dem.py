"""``virtual-lab curve --array dem``: the arrays' JSON contract on a DEM packing (issue 14,
item 5), its bad input (one line, exit status 2) and a missing LAMMPS.

The physics check: the 48-sphere loose-3d lattice (E = 10e6 psi, ν = 0.2, f = 0.2, σ3 =
30 psi, Δσ1 = 2 psi, servo tolerances 1e-6) against ``curve --array loose-3d --formulation
consistent --tangential no-slip``; docs/dem.md measures ε1 0.030 % below the array model (its
linearised kinematics at a contact strain of 4.2e-4), so 1e-3 relative is the tolerance.
"""

import json
import sys

import pytest

from virtual_lab.cli import main
from virtual_lab.specimen.dem.packing import lattice_packing, save_packing

PSI = 6894.757293168
MATERIAL = ["--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2"]
CURVE = ["curve", "--array", "dem", "--test", "triaxial", "--sigma3", "30", "--dsigma1", "2"]


@pytest.fixture
def lattice_file(tmp_path):
    pk = lattice_packing("loose-3d", 0.00254, cells=2)
    pk.metadata["material"] = {"modulus": 10e6 * PSI, "poisson": 0.2, "friction": 0.2}
    return save_packing(pk, tmp_path / "lattice.npz")


def run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_dem_curve_has_the_arrays_contract(lattice_file, capsys):
    pytest.importorskip("lammps")
    rc, out, err = run([*CURVE, "--packing", lattice_file, "--stress-tol", "1e-6", "--force-tol", "1e-6",
                        "--format", "json"], capsys)
    assert rc == 0, err
    dem = json.loads(out)
    rc, out, err = run(["curve", "--array", "loose-3d", "--formulation", "consistent", "--tangential", "no-slip",
                        "--test", "triaxial", "--sigma3", "30", "--dsigma1", "2", *MATERIAL, "--format", "json"], capsys)
    assert rc == 0, err
    array = json.loads(out)
    assert set(array) <= set(dem)  # the same keys, and the DEM's own (packing, ranks, servo)
    assert set(dem["rows"][0]) == set(array["rows"][0]) and dem["units"] == array["units"]
    assert dem["array"] == "dem" and dem["ranks"] == 1 and dem["servo"][-1]["converged"]
    assert dem["rows"][0]["dsigma1"] == pytest.approx(2.0)  # psi
    assert dem["rows"][0]["eps1"] == pytest.approx(array["rows"][0]["eps1"], rel=1e-3)


def test_dem_curve_is_packing_curve(lattice_file, capsys):
    """One code path: ``packing curve`` gives the same rows."""
    pytest.importorskip("lammps")
    rc, out, _ = run([*CURVE, "--packing", lattice_file, "--format", "json"], capsys)
    assert rc == 0
    rc, out2, _ = run(["packing", "curve", lattice_file, "--test", "triaxial", "--sigma3", "30", "--dsigma1", "2",
                       "--format", "json"], capsys)
    assert rc == 0
    assert json.loads(out)["rows"] == json.loads(out2)["rows"]


@pytest.mark.parametrize("extra, word", [
    (["--particles", "0", "--psd", "uniform", "--seed", "1", *MATERIAL], "--particles"),
    (["--particles", "100", "--psd", "gravel", "--seed", "1", *MATERIAL], "--psd"),
    (["--particles", "100", "--psd", "uniform", *MATERIAL], "--seed"),
    (["--particles", "100", "--psd", "uniform", "--seed", "1"], "--modulus"),
    ([], "--packing"),
    (["--packing", "PACKING", "--modulus", "10e6"], "--modulus"),
    (["--packing", "PACKING", "--formulation", "consistent"], "--formulation"),
    (["--packing", "PACKING", "--ranks", "0"], "--ranks"),
])
def test_bad_dem_input_is_one_line_and_status_2(extra, word, lattice_file, capsys):
    rc, _, err = run([*CURVE, *[lattice_file if a == "PACKING" else a for a in extra]], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and word in err, err


def test_a_file_that_is_not_a_packing(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a packing")
    rc, _, err = run([*CURVE, "--packing", str(bad)], capsys)
    assert rc == 2 and err.count("\n") == 1 and "--packing" in err and "packing file" in err


@pytest.mark.parametrize("extra, word", [(["--psd", "uniform"], "--psd"), (["--ranks", "2"], "--ranks"),
                                         ([], "--formulation")])
def test_dem_options_are_refused_with_an_array(extra, word, capsys):
    formulation = [] if word == "--formulation" else ["--formulation", "consistent"]
    rc, _, err = run(["curve", "--array", "fcc", *formulation, "--test", "triaxial", "--sigma3", "30", "--dsigma1", "2",
                      *MATERIAL, *extra], capsys)
    assert rc == 2 and err.count("\n") == 1 and word in err, err


def test_missing_lammps_names_the_extra(lattice_file, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "lammps", None)  # import lammps raises ImportError
    rc, _, err = run([*CURVE, "--packing", lattice_file], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and "pip install 'virtual_lab[dem]'" in err
