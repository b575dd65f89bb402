"""``virtual-lab packing make|show``: lattices (no LAMMPS needed), bad input, missing LAMMPS."""

import json
import sys

import numpy as np
import pytest

from virtual_lab.cli import main

MATERIAL = ["--modulus", "10e6", "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30"]


def run(argv, capsys):
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_make_and_show_a_lattice(tmp_path, capsys):
    out = tmp_path / "l.npz"
    rc, text, err = run(["packing", "make", "--lattice", "loose-3d", "--cells", "3", *MATERIAL, "--out", str(out)],
                        capsys)
    assert rc == 0, err
    assert "void_ratio" in text and out.exists()
    rc, text, err = run(["packing", "show", str(out), "--format", "json"], capsys)
    assert rc == 0, err
    info = json.loads(text)
    # simple cubic: 6 spheres per cell, 27 cells; e = 6/π − 1; Z = 6; isotropic fabric
    assert info["particles"] == 162 and info["contacts"] == 486
    assert info["void_ratio"] == pytest.approx(6 / np.pi - 1, rel=1e-12)
    assert info["coordination"] == pytest.approx(6.0)
    np.testing.assert_allclose(info["fabric"], np.eye(3) / 3, atol=1e-12)
    assert info["material"]["modulus [psi]"] == pytest.approx(10e6)
    assert info["sigma3 [psi]"] == pytest.approx(30.0)


@pytest.mark.parametrize("argv, word", [
    (["packing", "make", "--particles", "0", "--psd", "uniform", "--seed", "1"], "--particles"),
    (["packing", "make", "--particles", "500", "--psd", "gravel", "--seed", "1"], "--psd"),
    (["packing", "make", "--particles", "500", "--psd", "uniform"], "--seed"),
    (["packing", "make", "--lattice", "fcc", "--cells", "1"], "--cells"),
    (["packing", "make", "--lattice", "fcc", "--seed", "4"], "--seed"),
])
def test_bad_make_input_is_one_line_and_status_2(argv, word, tmp_path, capsys):
    rc, _, err = run([*argv, *MATERIAL, "--out", str(tmp_path / "x.npz")], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and word in err
    assert not (tmp_path / "x.npz").exists()


def test_show_of_a_file_that_is_not_a_packing(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a packing")
    rc, _, err = run(["packing", "show", str(bad)], capsys)
    assert rc == 2 and err.count("\n") == 1 and "FILE" in err


def test_missing_lammps_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "lammps", None)  # import lammps raises ImportError
    rc, _, err = run(["packing", "make", "--particles", "500", "--psd", "uniform", "--seed", "1", *MATERIAL,
                      "--out", str(tmp_path / "r.npz")], capsys)
    assert rc == 2
    assert err.count("\n") == 1 and "pip install 'virtual_lab[dem]'" in err
