"""Permanent strain against load cycles (specimen.dem.permanent; no LAMMPS needed).

* Laws with known constants are recovered from their own values (to 1e-6) and predict later
  cycles to round-off.
* The DEM's own cycles: a random packing of 500 uniform spheres (seed 1, made at 30 psi as in
  docs/dem.md, servo 1e-4) cycled 30 times between Δσ1 = 1 psi and 0 at σ3 = 30 psi
  (tests/benchmarks/dem_permanent_cycles.py run random 30 1 30 --tol 1e-4): Tseng–Lytton fitted
  on cycles 1–10 predicts 11–30 to 2.1 % of the largest (asserted 3 %; the fit itself is
  ill-conditioned — another (ε0, ρ, β) of a 7 times larger residual gives 1.0 %), the power law
  only to 14.4 % (asserted > 10 %): the increments fall faster than a power law's.
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.dem.permanent import fit_permanent, power_law, tseng_lytton

#: permanent eps1 after cycles 1..30 (the DEM run of the module docstring)
DEM_500 = [1.8709e-05, 2.3624e-05, 2.6552e-05, 2.8657e-05, 3.0444e-05, 3.1878e-05, 3.2938e-05, 3.3854e-05,
           3.4635e-05, 3.5358e-05, 3.5964e-05, 3.6525e-05, 3.7076e-05, 3.7596e-05, 3.8111e-05, 3.8569e-05,
           3.8989e-05, 3.9369e-05, 3.9713e-05, 4.0026e-05, 4.0302e-05, 4.0556e-05, 4.0788e-05, 4.1003e-05,
           4.1202e-05, 4.1416e-05, 4.1583e-05, 4.1740e-05, 4.1886e-05, 4.2024e-05]
N = np.arange(1, 31)


def test_known_laws_are_recovered():
    e = tseng_lytton(N, 6e-5, 1.6, 0.36)
    fit = fit_permanent(N, e, 10)
    assert fit.params == pytest.approx((6e-5, 1.6, 0.36), rel=1e-6)
    assert fit.held_out["cycles"] == 20 and fit.held_out["max"] < 1e-9
    p = fit_permanent(N, power_law(N, 2e-5, 0.25), 10, form="power")
    assert p.params == pytest.approx((2e-5, 0.25), rel=1e-6) and p.held_out["max"] < 1e-9


def test_dem_cycles_saturate_as_tseng_lytton_not_as_a_power_law():
    tl = fit_permanent(N, DEM_500, 10)
    pw = fit_permanent(N, DEM_500, 10, form="power")
    assert tl.held_out["max"] < 0.03 < 0.10 < pw.held_out["max"]
    assert tl.to_dict()["held_out_error"]["cycles"] == 20 and tl.to_dict()["form"] == "tseng-lytton"


@pytest.mark.parametrize("args, field", [((N, DEM_500, 2), "fit_cycles"), ((N, DEM_500, 31), "fit_cycles"),
                                         ((N, DEM_500[:5], 3), "permanent"), ((N[::-1], DEM_500, 3), "cycles"),
                                         ((N, [np.nan] * 30, 3), "permanent")])
def test_bad_input(args, field):
    with pytest.raises(InputError, match=field):
        fit_permanent(*args)
    with pytest.raises(InputError, match="form"):
        fit_permanent(N, DEM_500, 10, form="exponential")
