"""DEM packings: the regular lattices as data, PSDs and the packing file (no LAMMPS needed).

The loose-3d lattice is the simple cubic array on its [111] diagonal (DESIGN.md, Physics notes):
every sphere touches six neighbours whose normals stand 35.26° = arcsin(1/√3) above the
horizontal; solid fraction π/6.  The fcc array has twelve contacts, solid fraction π/(3√2).
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.dem.packing import (
    describe, lattice_packing, load_packing, parse_psd, sample_radii, save_packing,
)


def test_loose_3d_lattice_contacts_and_fabric():
    d = describe(lattice_packing("loose-3d", 0.00254, cells=2))
    assert d["particles"] == 48
    assert d["coordination"] == pytest.approx(6.0)
    assert d["solid_fraction"] == pytest.approx(np.pi / 6, rel=1e-12)
    # all normals in the bin holding arcsin(1/sqrt(3)) = 35.26 deg
    edges = d["normal_elevation"]["edges_deg"]
    k = int(np.searchsorted(edges, np.degrees(np.arcsin(1 / np.sqrt(3))))) - 1
    assert d["normal_elevation"]["fraction"][k] == pytest.approx(1.0)
    assert np.allclose(d["fabric"], np.eye(3) / 3, atol=1e-12)


def test_fcc_lattice():
    d = describe(lattice_packing("fcc", 0.001, cells=2))
    assert d["particles"] == 32
    assert d["coordination"] == pytest.approx(12.0)
    assert d["solid_fraction"] == pytest.approx(np.pi / (3 * np.sqrt(2)), rel=1e-12)


def test_psd_counts_follow_mass_fractions():
    psd = parse_psd("0.001:0.5,0.002:0.5")
    counts = psd.counts(900)
    assert counts.sum() == 900
    # equal masses: number ratio (d2/d1)^3 = 8
    assert counts[0] / counts[1] == pytest.approx(8.0, rel=0.01)
    r1 = sample_radii(psd, 900, np.random.default_rng(3))
    r2 = sample_radii(psd, 900, np.random.default_rng(3))
    assert np.array_equal(r1, r2)


@pytest.mark.parametrize("bad", ["nonsense", "", "1:-1", "0:1", "uniform:x"])
def test_bad_psd(bad):
    with pytest.raises(InputError):
        parse_psd(bad)


def test_zero_particles():
    with pytest.raises(InputError):
        sample_radii(parse_psd("uniform"), 0, np.random.default_rng(0))


def test_packing_file_round_trip(tmp_path):
    pk = lattice_packing("loose-3d", 0.00254, cells=2)
    path = save_packing(pk, tmp_path / "p.npz")
    back = load_packing(path)
    assert np.array_equal(back.positions, pk.positions) and back.metadata["lattice"] == "loose-3d"


def test_not_a_packing(tmp_path):
    bad = tmp_path / "x.npz"
    bad.write_text("hello")
    with pytest.raises(InputError):
        load_packing(bad)
    with pytest.raises(InputError):
        load_packing(tmp_path / "missing.npz")
