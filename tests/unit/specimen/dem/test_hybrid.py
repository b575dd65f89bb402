"""The DEM specimen's stand-in on unrecorded cycles (specimen.dem.hybrid), without LAMMPS.

A deformation hypothesis with known constants plays the DEM specimen (it has the specimen
interface; ``reports`` is the servo's log the calibration counts): the calibration must recover
its constants and measure a held-out error of round-off size, and a switch between the two
models must keep the strains continuous (the strains accumulated on the surrogate's cycles are
the surrogate's).
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.deformation_hypothesis import DeformationHypothesis
from virtual_lab.specimen.dem.hybrid import DemWithSurrogate, calibrate, calibration_levels

PSI = 6894.757293168
K_TRUE = (0.3, 9000 * PSI, 800.0)


class StandIn(DeformationHypothesis):
    """The hypothesis in the DEM specimen's place: every solve logged as a servo point."""

    def __init__(self, K):
        super().__init__(*K)
        self.reports = []

    def solve_stress(self, s1, s3, active=None):
        self.reports.append({"steps": 1, "converged": True})
        return super().solve_stress(s1, s3, active)


def test_calibration_recovers_the_stand_in_and_measures_its_error():
    cal = calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, levels=3, held_out_sigma3=[20 * PSI],
                    surrogate="hypothesis")
    assert cal.kind == "hypothesis" and cal.fit.K == pytest.approx(K_TRUE, rel=1e-6)
    # fitted: the 2nd, 4th, 6th deviator at 10 and 30 psi; held out: the others and all of 20 psi
    assert len(cal.fitted) == 6 and len(cal.held) == 12
    assert cal.held_out["eps1_max"] < 1e-8 and cal.held_out["eps3_max"] < 1e-8
    assert cal.dem_points == 3 * 6  # six deviators per curve (the stand-in's hydrostatic is closed form)
    np.testing.assert_allclose(cal.dsigma1, 20 * PSI * np.arange(1, 7) / 6)


def test_switching_keeps_the_strains_continuous():
    dem = StandIn(K_TRUE)
    cal = calibrate(dem, [10 * PSI, 30 * PSI], 20 * PSI, surrogate="hypothesis")
    # a surrogate that differs from the "DEM": the strains it adds are its own
    off = type(cal)(type(cal.fit)(0.25, 12000 * PSI, 500.0, 6, (0.0, 0.0)), cal.held_out, cal.sigma3, (),
                    cal.dsigma1, 0, 0)
    model = DemWithSurrogate(dem, off)
    model.hydrostatic(20 * PSI)
    assert model.mode == "dem"
    e0 = model.eps[0].copy()
    assert model.use_surrogate(True) and model.mode == "surrogate"
    np.testing.assert_array_equal(model.eps[0], e0)  # same stresses: the strains are not moved
    model.solve_stress(30 * PSI, 20 * PSI)
    d_sur = model.eps[0] - e0
    ref = DeformationHypothesis(0.25, 12000 * PSI, 500.0)
    ref.hydrostatic(20 * PSI)
    h = ref.eps[0].copy()
    ref.solve_stress(30 * PSI, 20 * PSI)
    np.testing.assert_allclose(d_sur, ref.eps[0] - h, rtol=1e-12)
    model.solve_stress(20 * PSI, 20 * PSI)
    e1 = model.eps[0].copy()
    n = len(dem.reports)
    assert model.use_surrogate(False) and model.mode == "dem"
    assert len(dem.reports) == n + 1  # the DEM brought to the present stresses once
    np.testing.assert_allclose(model.eps[0], e1, rtol=0, atol=1e-18)


def test_snapshot_of_the_other_model_is_refused():
    model = DemWithSurrogate(StandIn(K_TRUE), calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI))
    model.hydrostatic(10 * PSI)
    snap = model.snapshot()
    model.use_surrogate(True)
    with pytest.raises(InputError, match="snapshot"):
        model.restore(snap, np.ones(1, bool))


@pytest.mark.parametrize("deviator, levels", [(0.0, 3), (20 * PSI, 1), (20 * PSI, 2.5), (np.inf, 3)])
def test_bad_calibration_levels(deviator, levels):
    with pytest.raises(InputError):
        calibration_levels(deviator, levels)
