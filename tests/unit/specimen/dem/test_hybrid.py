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
from virtual_lab.specimen.dem.surrogate import errors
from virtual_lab.specimen.dem.table import fit_table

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


# ----------------------------------------------------------------------------- surrogate="auto"
def _named_held():
    """The held-out points of the shipped calibration (10, 30 psi fitted; 20 psi held out whole)."""
    return calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, held_out_sigma3=[20 * PSI], surrogate="table").held


def test_auto_chooses_on_selection_points_and_measures_on_test_points():
    # the "DEM" is Eq 1.1 itself: auto must choose the hypothesis (round-off against the table's
    # 1.8 % on the selection points), and report its error on points the choice did not see
    cal = calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, held_out_sigma3=[20 * PSI])
    assert cal.requested == "auto" and cal.kind == "hypothesis"
    sel, test = set(cal.selection), set(cal.held)
    assert len(sel) == len(test) == 6 and not sel & test and sel | test == set(_named_held())
    # every other held-out point by (sigma3, dsigma1): both sets span all three sigma3
    assert {s[0] for s in sel} == {s[0] for s in test} == {10 * PSI, 20 * PSI, 30 * PSI}
    scores = {k: max(e["eps1_max"], e["eps3_max"]) for k, e in cal.selection_errors}
    assert scores["hypothesis"] < 1e-12 < 1e-3 < scores["table"]
    assert cal.held_out == errors(cal.fit, cal.held) and cal.held_out["points"] == 6
    assert dict(cal.alternatives)["table"] == errors(fit_table(cal.fitted, dict((s, h) for s, *h in cal.hydrostatic)),
                                                     cal.held)


def test_auto_record_holds_both_selection_errors_and_the_test_error():
    cal = calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, held_out_sigma3=[20 * PSI])
    rec = cal.to_dict()
    assert rec["surrogate requested"] == "auto" and rec["surrogate"] == "hypothesis"
    assert set(rec["selection error"]) == {"table", "hypothesis"}
    sel = [tuple(x) for x in rec["selection samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]"]]
    test = [tuple(x) for x in rec["held-out samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]"]]
    assert rec["selection error"]["hypothesis"] == errors(cal.fit, sel)
    assert rec["held_out_error"] == errors(cal.fit, test) and "test points" in rec["error measure"]
    assert "every other held-out point" in rec["selection rule"]


def test_a_named_surrogate_writes_the_record_of_before():
    # surrogate=table|hypothesis: no selection, every held-out point measures the error, and the
    # run file's entries are those written before auto existed (no new keys)
    cal = calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, held_out_sigma3=[20 * PSI], surrogate="hypothesis")
    assert cal.requested is None and not cal.selection and len(cal.held) == 12
    assert set(cal.to_dict()) == {
        "surrogate", "constants", "held_out_error", "other surrogates' held-out error", "sigma3 [Pa]",
        "held_out_sigma3 [Pa]", "dsigma1 [Pa]", "dem_points", "dem_steps",
        "fitted samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]", "held-out samples [sigma3 Pa, dsigma1 Pa, deps1, deps3]",
        "hydrostatic [sigma3 Pa, eps1, eps3]", "hydrostatic held-out error", "model", "error measure"}


def test_selection_sigma3_are_whole_curves_of_their_own():
    dem = StandIn(K_TRUE)
    cal = calibrate(dem, [10 * PSI, 30 * PSI], 20 * PSI, held_out_sigma3=[20 * PSI], selection_sigma3=[15 * PSI])
    assert {s[0] for s in cal.selection} == {15 * PSI} and len(cal.selection) == 6
    assert set(cal.held) == set(_named_held())  # the test points: every held-out point of the named calibration
    assert cal.dem_points == 4 * 6 and cal.selection_sigma3 == (15 * PSI,)
    assert "selection sigma3" in cal.to_dict()["selection rule"]


def test_selection_sigma3_needs_auto():
    with pytest.raises(InputError, match="selection_sigma3"):
        calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI, selection_sigma3=[15 * PSI], surrogate="table")
    from virtual_lab.specimen.factory import make_specimen

    with pytest.raises(InputError, match="selection_sigma3"):  # before LAMMPS starts (no packing is read)
        make_specimen("dem", packing="nowhere.npz", surrogate={"sigma3": (PSI,), "deviator": PSI,
                                                               "surrogate": "hypothesis", "selection_sigma3": (2 * PSI,)})


def test_auto_takes_the_other_when_one_cannot_be_built(monkeypatch):
    from virtual_lab.specimen.dem import hybrid

    def unbuildable(samples):
        raise InputError("samples", "none", "points the hypothesis can be fitted on")

    monkeypatch.setattr(hybrid, "fit", unbuildable)
    cal = calibrate(StandIn(K_TRUE), [10 * PSI, 30 * PSI], 20 * PSI)
    assert cal.kind == "table" and "not built" in dict(cal.selection_errors)["hypothesis"]
    assert hybrid.selection_score(dict(cal.selection_errors)["hypothesis"]) == np.inf


def test_auto_needs_a_selection_and_a_test_point():
    # one pressure, levels=2: two fitted points, too few (the message names all three sets)
    with pytest.raises(InputError, match="one for the selection and one for the test"):
        calibrate(StandIn(K_TRUE), [30 * PSI], 20 * PSI, levels=2)


def test_a_bad_surrogate_names_every_choice():
    from virtual_lab.specimen.factory import make_specimen

    with pytest.raises(InputError) as info:  # refused before LAMMPS starts (no packing is read)
        make_specimen("dem", packing="nowhere.npz", surrogate={"sigma3": (PSI,), "deviator": PSI, "surrogate": "best"})
    text = str(info.value)
    assert info.value.field == "surrogate" and "auto, table, hypothesis" in text and "best" in text and "\n" not in text
