"""The deformation-hypothesis surrogate of the DEM specimen (no LAMMPS needed).

Its incremental triaxial form must be exactly what the drivers give for the
DeformationHypothesis model (report Eq 1.1) with the same constants, and the fit must recover
the constants of samples made by the hypothesis itself.
"""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.dem.surrogate import errors, fit, predict, samples_from_curve

PSI = 6894.757293168
K_TRUE = (0.35, 8000 * PSI, 900.0)  # K1, K2, K3 of the report's magnitude (Figure 1.1)


def hypothesis_samples(sigma3s, dsigma1):
    out = []
    for s3 in sigma3s:
        curve = drivers.triaxial(fit_model(K_TRUE), s3, dsigma1)
        out += samples_from_curve(s3, curve.rows(0))
    return out


def fit_model(K):
    from virtual_lab.specimen.deformation_hypothesis import DeformationHypothesis

    return DeformationHypothesis(*K)


def test_incremental_form_is_the_drivers_hypothesis():
    d = np.array([2.0, 6.0, 14.0]) * PSI
    samples = hypothesis_samples([10 * PSI, 30 * PSI], d)
    s3, d1, e1, e3 = np.asarray(samples).T
    p1, p3 = predict(K_TRUE, s3, d1)
    np.testing.assert_allclose(p1, e1, rtol=1e-12)
    np.testing.assert_allclose(p3, e3, rtol=1e-10, atol=1e-15)


def test_fit_recovers_the_constants_and_predicts_held_out_stresses():
    d = np.array([2.0, 4.0, 8.0, 12.0]) * PSI
    calib = fit(hypothesis_samples([10 * PSI, 40 * PSI], d))
    assert calib.K1 == pytest.approx(K_TRUE[0], rel=1e-6)
    assert calib.K2 == pytest.approx(K_TRUE[1], rel=1e-6)
    assert calib.K3 == pytest.approx(K_TRUE[2], rel=1e-6)
    held = errors(calib, hypothesis_samples([25 * PSI], d))
    assert held["eps1_max"] < 1e-6 and held["eps3_max"] < 1e-6
    # the calibrated model is a specimen model the drivers run
    curve = drivers.triaxial(calib.model(), 25 * PSI, d)
    assert np.all(np.isfinite(curve.eps1))


def test_too_few_samples():
    with pytest.raises(InputError):
        fit([(30 * PSI, 2 * PSI, 1e-5, -1e-6)])
