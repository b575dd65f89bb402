"""The interpolation-table surrogate of the DEM specimen (specimen.dem.table; no LAMMPS needed).

Closed forms it must reproduce (module docstring of specimen.dem.table):

* a Hertzian effective medium: isotropic secant elasticity whose modulus rises as the cube root of
  the mean stress, E(p) = E0 (p/p0)^(1/3) (Hertz contacts at constant coordination: Goddard 1990,
  Proc. R. Soc. Lond. A 430, 105; Makse et al. 1999, PRL 83, 5070), so the strains are homogeneous
  of degree 2/3 in the stresses.  Calibrated as a protocol calibrates (the same deviators at
  σ3 = 10 and 30 psi, the even ones tabulated), the table must give the held-out deviators and
  the held-out σ3 = 20 psi to 2e-3 of the largest strain — the PCHIP's own error in Δσ1 on three
  knots (measured 8.6e-4 for eps1, 1.35e-3 for eps3; the DEM's servo tolerance is 1e-4) — and the hydrostatic strains
  to round-off;
* a modulus that is a power law in σ3 of any exponent (here 0.45) and linear in Δσ1: exact (to
  round-off) between the levels, where the higher level's curve does not reach the stress ratio
  too (the table then interpolates at the same Δσ1).
"""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.dem.hybrid import DemWithSurrogate, calibrate, calibration_levels
from virtual_lab.specimen.dem.surrogate import errors
from virtual_lab.specimen.dem.table import TableFit, TableSurrogate, fit_table
from virtual_lab.specimen.models import ELASTIC, FAILED

PSI = 6894.757293168
E0, P0, NU = 150e3 * PSI, 20 * PSI, 0.15


def hertz_strains(s1, s3):
    """Total strains (ε1, ε3) of the Hertzian effective medium from the stress-free state."""
    s1, s3 = np.asarray(s1, float), np.asarray(s3, float)
    E = E0 * (((s1 + 2 * s3) / 3) / P0) ** (1 / 3)
    return (s1 - 2 * NU * s3) / E, (s3 - NU * (s1 + s3)) / E


def hertz_samples(sigma3s, dsigma1):
    out = []
    for s3 in sigma3s:
        h1, h3 = hertz_strains(s3, s3)
        for d in dsigma1:
            e1, e3 = hertz_strains(s3 + d, s3)
            out.append((s3, d, float(e1 - h1), float(e3 - h3)))
    return out


def hydro(sigma3s):
    return {s3: tuple(float(e) for e in hertz_strains(s3, s3)) for s3 in sigma3s}


D = calibration_levels(20 * PSI, 3)  # the shipped scene's deviators: 3.33 ... 20 psi
LEVELS = (10 * PSI, 30 * PSI)


def test_table_reproduces_a_hertzian_medium_at_held_out_stresses():
    table = fit_table(hertz_samples(LEVELS, D[1::2]), hydro(LEVELS))
    held = hertz_samples(LEVELS, D[0::2]) + hertz_samples([20 * PSI], D)
    err = errors(table, held)
    assert err["eps1_max"] < 2e-3 and err["eps3_max"] < 2e-3
    # the fitted points themselves are knots: reproduced to round-off
    fitted = errors(table, hertz_samples(LEVELS, D[1::2]))
    assert fitted["eps1_max"] < 1e-12 and fitted["eps3_max"] < 1e-12
    # the hydrostatic strain H ∝ σ3^(2/3) of a Hertzian medium: exact at any σ3 in the range
    model = table.model()
    for s3 in (10 * PSI, 14 * PSI, 20 * PSI, 30 * PSI):
        assert model.hydrostatic(s3)[0]
        np.testing.assert_allclose(model.eps[0], hertz_strains(s3, s3), rtol=1e-12)
    # total strains under a deviator: the hydrostatic part plus the increment
    assert model.solve_stress(36 * PSI, 20 * PSI)[0]
    np.testing.assert_allclose(model.eps[0], hertz_strains(36 * PSI, 20 * PSI), rtol=2e-3)


def test_a_power_law_modulus_is_exact_between_levels():
    def samples(sigma3s, ds):
        return [(s3, d, d / (4e8 * (s3 / P0) ** 0.45), -0.2 * d / (4e8 * (s3 / P0) ** 0.45)) for s3 in sigma3s for d in ds]

    table = fit_table(samples(LEVELS, D[1::2]))
    held = samples([10 * PSI, 13 * PSI, 20 * PSI, 27 * PSI, 30 * PSI], D)  # at 20 psi: Δσ1/σ3 up to 1 > 30 psi's 2/3
    err = errors(table, held)
    assert err["eps1_max"] < 1e-12 and err["eps3_max"] < 1e-12


def test_monotone_and_elastic():
    model = fit_table(hertz_samples(LEVELS, D[1::2]), hydro(LEVELS)).model()
    model.hydrostatic(20 * PSI)
    up = np.array(drivers.triaxial(model, 20 * PSI, np.linspace(0.1, 20, 200) * PSI).eps1[0])
    assert np.all(np.diff(up) > 0)
    e3 = np.array(drivers.triaxial(model, 20 * PSI, np.linspace(0.1, 20, 200) * PSI).eps3[0])
    assert np.all(np.diff(e3) < 0)  # lateral extension grows with the deviator (compression positive)
    # unloading retraces loading exactly (a secant law)
    model.hydrostatic(20 * PSI)
    model.solve_stress(40 * PSI, 20 * PSI)
    loaded = model.eps.copy()
    model.solve_stress(25 * PSI, 20 * PSI)
    model.solve_stress(40 * PSI, 20 * PSI)
    np.testing.assert_array_equal(model.eps, loaded)


def test_outside_the_table_extends_with_an_event_then_refuses():
    table = fit_table(hertz_samples(LEVELS, D[1::2]), hydro(LEVELS))
    model = table.model()
    assert model.solve_stress(30 * PSI, 20 * PSI)[0] and not model.events  # inside
    # 10 % beyond the largest deviator at the top level: continued linearly, reported once
    assert model.solve_stress(30 * PSI + 22 * PSI, 30 * PSI)[0]
    assert [e.kind for e in model.events] == ["surrogate_extrapolated"]
    assert model.events[0].values["excursion"] == pytest.approx(0.1, rel=1e-9)
    # beyond every curve (at 10 psi, whose curve reaches the largest stress ratio): its end tangent
    tangent = model.table._levels[0]._slope1[0]
    e_top, _ = table.evaluate(10 * PSI, 20 * PSI)
    e_out, ex = table.evaluate(10 * PSI, 22 * PSI)
    assert e_out[0] == pytest.approx(e_top[0] + tangent * 2 * PSI, rel=1e-12) and ex == pytest.approx(0.1)
    # continuous across the end of the 30-psi curve (beyond it: its ratio to the 10-psi curve held)
    a, _ = table.evaluate(30 * PSI, 20 * PSI * (1 - 1e-9))
    b, _ = table.evaluate(30 * PSI, 20 * PSI * (1 + 1e-9))
    np.testing.assert_allclose(a, b, rtol=1e-8)
    assert model.solve_stress(30 * PSI + 21 * PSI, 30 * PSI)[0] and len(model.events) == 1  # no new largest
    assert model.extrapolated == 2
    # beyond the reach (25 %): refused, the state kept, no NaN
    before = model.eps.copy()
    assert not model.solve_stress(30 * PSI + 30 * PSI, 30 * PSI)[0]
    assert model.status()[0] == FAILED and model.events[-1].kind == "surrogate_refused"
    np.testing.assert_array_equal(model.eps, before)
    # σ3 outside the levels: 5 % below is extended, a factor 3 below (the seating 3 psi) refused
    assert model.solve_stress(9.5 * PSI + 5 * PSI, 9.5 * PSI)[0] and model.status()[0] == ELASTIC
    assert not model.solve_stress(3 * PSI, 3 * PSI)[0]
    assert not model.solve_stress(0.0, 0.0)[0] and np.all(np.isfinite(model.eps))
    assert not model.solve_stress(1e300, 1e-300)[0] and np.all(np.isfinite(model.eps))
    e, ex = table.evaluate(1e-300, 1e300)
    assert ex == math.inf and np.all(np.isfinite(e))
    # the strict policy refuses any point outside
    strict = fit_table(hertz_samples(LEVELS, D[1::2]), hydro(LEVELS), outside="refuse").model()
    assert strict.solve_stress(30 * PSI + 20 * PSI, 30 * PSI)[0]
    assert not strict.solve_stress(30 * PSI + 20.2 * PSI, 30 * PSI)[0]
    assert not strict.solve_stress(19 * PSI, 20 * PSI)[0]  # an extension deviator is outside too


def test_serialised_table_predicts_the_same():
    table = fit_table(hertz_samples(LEVELS, D[1::2]), hydro(LEVELS), outside="refuse", reach=0.1)
    again = TableFit.from_dict(table.to_dict())
    pts = hertz_samples([12 * PSI, 20 * PSI, 29 * PSI], D)
    s3, d1 = np.array(pts)[:, 0], np.array(pts)[:, 1]
    for a, b in zip(table.predict(s3, d1), again.predict(s3, d1)):
        np.testing.assert_array_equal(a, b)
    assert again.outside == "refuse" and again.reach == 0.1 and again.samples == 6


class StandIn(TableSurrogate):
    """A Hertzian medium in the DEM specimen's place: every solve logged as a servo point."""

    def __init__(self):
        super().__init__(fit_table([(1.0, 1.0, 0.0, 0.0)]))
        self.reports = []

    def _commit(self, s1, s3):
        self.reports.append({"steps": 1, "converged": True})
        self.eps[0] = hertz_strains(s1, s3)
        self.s[0] = (s1, s3)
        return True


def test_calibrated_table_on_the_stand_in_and_its_switches():
    cal = calibrate(StandIn(), list(LEVELS), 20 * PSI, held_out_sigma3=[20 * PSI], surrogate="table")
    assert cal.kind == "table" and cal.held_out["eps1_max"] < 2e-3
    assert dict(cal.alternatives)["hypothesis"]["eps1_max"] > cal.held_out["eps1_max"]
    # the hydrostatic strains the calibration saw are the table's
    np.testing.assert_allclose([h[1:] for h in cal.hydrostatic], [hertz_strains(s, s) for s in (10 * PSI, 20 * PSI, 30 * PSI)],
                               rtol=1e-12)
    rec = cal.to_dict()
    assert rec["surrogate"] == "table" and rec["constants"]["kind"] == "table"
    model = DemWithSurrogate(StandIn(), cal)
    assert model.hydrostatic(3 * PSI)[0]  # below the table: only the DEM is loaded there
    model.solve_stress(20 * PSI, 20 * PSI)
    assert model.use_surrogate(True)
    model.solve_stress(35 * PSI, 20 * PSI)
    assert not model.drain_events()
    assert not model.solve_stress(60 * PSI, 20 * PSI)[0]  # Δσ1/top = 2: refused, and the rig told
    assert [e.kind for e in model.drain_events()] == ["surrogate_refused"] and not model.drain_events()


@pytest.mark.parametrize("kw, field", [({"outside": "clamp"}, "surrogate.outside"), ({"reach": -0.1}, "surrogate.reach"),
                                       ({"reach": math.nan}, "surrogate.reach"), ({"exponent": 1.0}, "surrogate.exponent")])
def test_bad_options(kw, field):
    with pytest.raises(InputError, match=field):
        fit_table(hertz_samples(LEVELS, D[1::2]), **kw)


@pytest.mark.parametrize("samples", [[], [(10 * PSI, 1 * PSI, math.nan, 0.0)], [(0.0, 1 * PSI, 1e-5, 0.0)],
                                     [(10 * PSI, 1 * PSI, 1e-5, 0.0), (10 * PSI, 1 * PSI, 2e-5, 0.0)],
                                     [(10 * PSI, -1 * PSI, 1e-5, 0.0)]])
def test_bad_samples(samples):
    with pytest.raises(InputError, match="samples"):
        fit_table(samples)


def test_bad_surrogate_name():
    with pytest.raises(InputError, match="surrogate.*table, hypothesis"):
        calibrate(StandIn(), list(LEVELS), 20 * PSI, surrogate="spline")
    from virtual_lab.specimen.factory import make_specimen

    with pytest.raises(InputError, match="outside"):
        make_specimen("dem", packing="nowhere.npz", surrogate={"sigma3": LEVELS, "deviator": 1.0, "outside": "clamp"})


def test_auto_chooses_the_table_on_a_hertzian_medium():
    # the table's selection error is the PCHIP's (8.6e-4 / 1.35e-3), Eq 1.1's 4.8 % / 7.1 % (its
    # modulus is linear in the stresses, the medium's ∝ p^(1/3)); the test error is the table's own
    cal = calibrate(StandIn(), list(LEVELS), 20 * PSI, held_out_sigma3=[20 * PSI])
    sel = dict(cal.selection_errors)
    assert cal.kind == "table" and max(sel["table"]["eps1_max"], sel["table"]["eps3_max"]) < 2e-3
    assert min(sel["hypothesis"]["eps1_max"], sel["hypothesis"]["eps3_max"]) > 10 * sel["table"]["eps3_max"]
    assert cal.held_out == errors(cal.fit, cal.held) and cal.held_out["eps3_max"] < 2e-3
