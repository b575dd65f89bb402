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
