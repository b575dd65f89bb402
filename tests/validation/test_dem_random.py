"""Random DEM packings: the small-strain bulk modulus against mean stress, and two seeds alike
(issue 14, item 3; the full measurement is tests/benchmarks/dem_random_study.py, docs/dem.md
"Random packings: particle count and modulus against pressure").

Fixtures: tests/validation/data/dem/uniform-100-seed{1,2}.npz, 100 uniform spheres d = 0.2 in,
E = 10e6 psi, ν = 0.2, f = prep f = 0.5, made by ``random_packing`` at σ3 = 30 psi (the study's
``make 100 K``).  Small packings keep the suite fast; their scatter is larger than that of the
study's 500-sphere packings, and the tolerances below are those of 100 spheres.

Theory: Hertzian effective-medium theory (Walton 1987; Digby 1981) gives K ∝ (Z φ)^{2/3} p^{1/3}:
the exponent 1/3 at constant coordination Z, more as Z grows with p; Makse et al. (1999,
Phys. Rev. Lett. 83, 5070) found that this theory describes K(p) of their simulated packings once
the measured Z(p) is put in (it fails for the shear modulus).
"""

from pathlib import Path

import pytest

pytest.importorskip("lammps")

from virtual_lab.specimen.dem.moduli import emt_exponent, power_law, small_strain_moduli  # noqa: E402
from virtual_lab.specimen.factory import make_specimen  # noqa: E402

PSI = 6894.757293168
DATA = Path(__file__).parent / "data" / "dem"


@pytest.fixture(scope="module")
def seed2_moduli():
    model = make_specimen("dem", packing=DATA / "uniform-100-seed2.npz")
    try:
        return [small_strain_moduli(model, p * PSI) for p in (10.0, 30.0, 100.0)]
    finally:
        model.close()


def test_bulk_modulus_power_law_against_effective_medium_theory(seed2_moduli):
    rows = seed2_moduli
    assert all(r is not None for r in rows)
    fit = power_law([r["pressure"] for r in rows], [r["K"] for r in rows])
    # the coordination grows with the pressure (the mechanism of the exponent above 1/3)
    assert rows[-1]["coordination"] > rows[0]["coordination"]
    emt = emt_exponent(10.0, 100.0, rows[0]["coordination"], rows[-1]["coordination"], rows[0]["solid_fraction"],
                       rows[-1]["solid_fraction"])
    # above Hertz at constant Z, below the ~1/2 of low-pressure experiments on glass beads (the
    # three 100-sphere seeds gave 0.367, 0.383, 0.435; this one 0.383)
    assert 1.0 / 3.0 < fit["exponent"] < 0.5
    # effective-medium theory with the measured Z: the three seeds' K exponents are 0.022, 0.025
    # and 0.088 above it (docs/dem.md), their fit standard errors 0.03-0.15 at three pressures;
    # 0.1 holds all three and fails a K(p) that this theory does not describe
    assert abs(fit["exponent"] - emt) < 0.1


def test_two_seeds_alike(seed2_moduli):
    model = make_specimen("dem", packing=DATA / "uniform-100-seed1.npz")
    try:
        one = small_strain_moduli(model, 30.0 * PSI)
    finally:
        model.close()
    two = seed2_moduli[1]
    # two packings of one recipe: same density and coordination within the seed-to-seed scatter
    # of 100 spheres (docs/dem.md: phi 0.559-0.564, Z 4.20-4.32 at 30 psi over three seeds)
    assert abs(one["solid_fraction"] - two["solid_fraction"]) < 0.01
    assert abs(one["coordination"] - two["coordination"]) < 0.3
    # K at 30 psi: 1.34e8 and 1.51e8 Pa here (12 % apart); the three 100-sphere seeds spread by
    # SCATTER_K (sample standard deviation / mean); the difference of two samples has √2 times
    # that standard deviation, and two of them fall within 2√2 of it (95 % for normal scatter)
    mean = 0.5 * (one["K"] + two["K"])
    assert abs(one["K"] - two["K"]) / mean < 2.0 * 2.0**0.5 * SCATTER_K


#: relative sample standard deviation of K at 30 psi over the three 100-sphere seeds
#: (1.345e8, 1.510e8, 1.079e8 Pa; docs/dem.md)
SCATTER_K = 0.166


def test_dense_packing_bulk_modulus_against_pressure():
    """The isostatic dense preparation (overcompressed frictionless to 16 sigma3, unloaded frictionless,
    friction given: Z = 6.1): K at 30 psi and its exponent between 30 and 100 psi, where Z stays
    put, against the six 500- and 2,000-sphere packings of docs/dem.md ("Small-strain moduli of the
    dense packings") and against effective-medium theory with the measured Z.

    Measured there: K(30 psi) = 36,802 psi ± 0.42 % (500 spheres, three seeds) and 37,122 psi
    ± 0.17 % (2,000); the exponent 0.368-0.369 on all six, EMT with their Z and φ 0.336-0.342.
    This 60-sphere packing (fast enough for the suite; 60 and 100 spheres gave K 35,955-36,718 psi
    and exponents 0.365-0.377 over three packings): K within 5 % of 37,000 psi (the small packings
    were up to 2.9 % below), the exponent within 0.02 of 0.369 (2.5 times the small packings' 0.008)
    and between EMT and EMT + 0.06 (the DEM's 0.03 above it, doubled).  A K off by the stiffness
    of the low-Z packings (0.64 times: docs/dem.md) or an exponent of EMT's 1/3 fails."""
    from virtual_lab.specimen.dem.generate import random_packing

    packing = random_packing("uniform", 60, 1, modulus=10e6 * PSI, poisson=0.2, friction=0.5, sigma3=30 * PSI,
                             prep_friction=0.0, method="overcompress")
    model = make_specimen("dem", packing=packing)
    try:
        rows = [small_strain_moduli(model, p * PSI, probe_strain=0.05, force_tol=1e-5, max_relax_steps=50_000)
                for p in (30.0, 100.0)]
    finally:
        model.close()
    assert all(r is not None for r in rows)
    low, high = rows
    assert abs(low["K"] / PSI / 37_000.0 - 1.0) < 0.05
    assert 0.08 < low["nu"] < 0.16 and 0.08 < high["nu"] < 0.16  # elastic states (0.09-0.13 measured)
    assert abs(high["coordination"] - low["coordination"]) < 0.2  # Z stays put: the exponent is Hertz's
    exponent = power_law([30.0, 100.0], [low["K"], high["K"]])["exponent"]
    emt = emt_exponent(30.0, 100.0, low["coordination"], high["coordination"], low["solid_fraction"],
                       high["solid_fraction"])
    assert abs(exponent - 0.369) < 0.02
    assert emt < exponent < emt + 0.06
