"""instrument-error study: the fast instrument chain is the rig's own recorded cycle; the Monte
Carlo is bit-identical on every executor; the one-at-a-time signs follow the physics; bad input
is refused.  Tiny configurations (a handful of samples, two replicates, a few parameters)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from virtual_lab.errors import InputError
from virtual_lab.studies import instrument_error as IE

PARAMS = ["compliance_correction", "galvo_defl_fn", "galvo_delay_correction", "reader_noise", "frame_compliance",
          "piston_friction"]
TINY = dict(samples=6, seed=3, parameters=PARAMS, replicates=2, batch=4)


@pytest.fixture(scope="module")
def base():
    return IE.capture_base()


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ie") / "serial"
    return out, IE.run(out, executor="serial", **TINY)


def test_sample_at_nominal_is_the_rig_cycle_bit_for_bit(base):
    """The study measures the captured load history with the rig's own measurement chain: at
    the nominal rig and the base seed a sample is the rig's recorded cycle, bit for bit."""
    spec, switches = IE.sample_spec(base.spec, (), ())
    assert spec == base.spec and switches == {}
    cyc, reading, tv = IE.sample_cycle(base, spec, base.seed)
    assert cyc == base.cycle  # every trace, time and flag, bit for bit
    assert reading == base.reading
    # ... and that is what Rig.record_cycle records for the same scene and seed
    from virtual_lab.rig.rig import Rig
    from virtual_lab.specimen.factory import make_specimen

    sp = IE.SCENE["specimen"]
    rig = Rig(base.spec, make_specimen(array=sp["array"], formulation=sp["formulation"], modulus=sp["E [Pa]"],
                                       poisson=sp["nu"], friction=sp["f"], radius=sp["r [m]"]),
              IE.SCENE["sigma3 [Pa]"], seed=base.seed)
    rig.advance(IE.SCENE["deviator [Pa]"], IE.SCENE["shakedown cycles"])
    res = rig.record_cycle(IE.SCENE["deviator [Pa]"])
    assert res.cycle == base.cycle and res.reading == base.reading
    # and the truth on the library's definitions (compare_with_truth of the rig's own record)
    from virtual_lab.records import Record, Start, Stop, Truth
    from virtual_lab.reduction import compare_with_truth, reduce_record

    rec = Record(Start(source="synthetic", metadata=base.metadata, specimen=base.specimen), base.channels,
                 [base.cycle], [base.reading], [], Stop("success"), Truth({0: base.truth}))
    cmp = compare_with_truth(rec, reduce_record(rec))
    assert tv["resilient modulus [Pa]"] == pytest.approx(cmp.cycles["truth resilient modulus [Pa]"].iloc[0], rel=1e-12)


def test_sample_spec_sets_the_values_through_the_rig_spec(base):
    names = ("lead_resistance_load", "excitation_drift", "paper_speed", "bridge_nonlinearity", "compliance_correction")
    spec, switches = IE.sample_spec(base.spec, names, (0.8, 7e-4, 2.5 * IE.INCH, 0.0, 0.0))
    assert spec.params["load_cell"].lead_resistance == 0.8
    assert spec.params["balance.load"].drift_rms == 7e-4 == spec.params["balance.deflection"].drift_rms
    assert spec.params["visicorder"].paper_speed == 2.5 * IE.INCH
    # read every 0.01 in along the paper: the nominal 0.01-s timing lines at the nominal 1 in/s
    assert spec.params["reader"].pitch == pytest.approx(0.01 * IE.INCH, rel=1e-12)
    assert spec.fidelity["load_cell"] == "linear" and base.spec.fidelity["load_cell"] == "full"
    assert switches == {"bridge_nonlinearity": 0.0, "compliance_correction": 0.0}
    with pytest.raises(InputError) as info:  # a value the rig file refuses is refused here too
        IE.sample_spec(base.spec, ("lead_resistance_load",), (-1.0,))
    assert info.value.field == "load_cell.lead_resistance"


def test_sample_history_under_another_cell(base):
    """At the nominal cell the sample's history is the captured one; with the frame compliance
    changed only the head movement moves, by the change of the static law (exact: the compliance
    enters linearly); with more friction the force on the specimen drops while the ram pushes."""
    nominal = base.spec.params["cell"]
    assert IE.sample_history(base, nominal) is base.history
    h = base.history
    stiffer = IE.sample_history(base, dataclasses.replace(nominal, frame_compliance=0.9e-8))
    assert stiffer.deviator_force.tobytes() == h.deviator_force.tobytes()
    expected = h.head_movement - 0.1e-8 * (h.deviator_force - h.deviator_force[0])
    np.testing.assert_allclose(stiffer.head_movement, expected, rtol=0, atol=1e-12 * np.ptp(h.head_movement))
    rough = IE.sample_history(base, dataclasses.replace(nominal, friction_force=2 * nominal.friction_force))
    # where the piston moves down beyond the friction's velocity band and the force is not clipped at
    # zero, the extra Coulomb friction takes its whole value off the force on the specimen
    moving = (h.head_velocity > nominal.friction_velocity_band) & (rough.deviator_force > 0)
    assert moving.sum() > 10
    np.testing.assert_allclose(h.deviator_force[moving] - rough.deviator_force[moving], nominal.friction_force,
                               rtol=1e-9)


def test_bedding_lag_is_the_cells(base):
    """The bedding lag per unit compliance, times the cell's C_b, plus its static law is the
    cell's compliance history (TriaxialCell.compliance_history), to rounding."""
    from virtual_lab.hardware.triaxial_cell import TriaxialCell

    h, cell = base.history, base.spec.params["cell"]
    u = TriaxialCell(cell).compliance_history(h.t, h.deviator_force)
    again = TriaxialCell(cell).static_deflection(h.deviator_force) + cell.bedding_compliance * base.bedding_unit
    np.testing.assert_allclose(again, u, rtol=0, atol=1e-12 * np.max(np.abs(u)))


def test_run_writes_its_files(serial_run):
    out, files = serial_run
    assert set(files) == {"parameters.csv", "parameters.md", "oat.csv", "error_budget.csv", "error_budget.md",
                          "mc_samples.csv", "tornado.png", "mc_histogram.png", "summary.md", "timings.md"}
    assert all((out / f).stat().st_size > 0 for f in files)
    mc = pd.read_csv(out / "mc_samples.csv")
    assert len(mc) == 6 and mc["modulus error [-]"].notna().all()
    budget = pd.read_csv(out / "error_budget.csv")
    assert list(budget["parameter"][:len(PARAMS)]) == PARAMS


def test_monte_carlo_bit_identical_serial_and_processes(serial_run, tmp_path):
    """Two runs with the same inputs and seed (on two executors): every file but timings.md, the
    one declared not determined by the inputs, is byte for byte the same (issue 13 item 16:
    summary.md used to carry the timings and the executor)."""
    out = tmp_path / "processes"
    files = IE.run(out, executor="processes", workers=2, **TINY)
    assert files == serial_run[1] and "timings.md" in files
    for f in files:
        if f != "timings.md":
            assert (out / f).read_bytes() == (serial_run[0] / f).read_bytes(), f
    timings = (out / "timings.md").read_text(encoding="utf-8")
    assert "not determined by its inputs" in timings and "executor: processes" in timings
    assert "executor" not in (out / "summary.md").read_text(encoding="utf-8").split("## Run")[1].replace(
        "executor: timings.md", "")


@pytest.mark.slow
def test_monte_carlo_bit_identical_on_dask(serial_run, tmp_path):
    out = tmp_path / "dask"
    IE.run(out, executor="dask", workers=2, **TINY)
    for f in ("mc_samples.csv", "oat.csv"):
        assert (out / f).read_bytes() == (serial_run[0] / f).read_bytes(), f


def test_one_at_a_time_signs_follow_the_physics(serial_run):
    oat = pd.read_csv(serial_run[0] / "oat.csv").set_index(["parameter", "level"])
    # the cell compliance left in the head movement: strain too large, modulus too low (~ half)
    assert oat.loc[("compliance_correction", "low"), "modulus change [%]"] < -20
    # a slower deflection galvanometer lags the load more: at a given deviator the strain is read
    # low on the rise, the secant modulus at half the peak high -> M50/M100 up; a faster one, down
    assert oat.loc[("galvo_defl_fn", "low"), "shape change [%]"] > 0 > oat.loc[("galvo_defl_fn", "high"), "shape change [%]"]
    # correcting the galvanometer delays removes most of that skew
    assert oat.loc[("galvo_delay_correction", "low"), "shape change [%]"] < -10
    # an actual frame compliance above the calibrated one: strain too large, modulus low
    assert oat.loc[("frame_compliance", "high"), "modulus change [%]"] < 0 < oat.loc[("frame_compliance", "low"),
                                                                                     "modulus change [%]"]


def test_samples_are_drawn_before_distributing_and_prefix_stable():
    params = IE.select_parameters(PARAMS)
    a = IE._draws(params, 5, 2, 11)
    b = IE._draws(params, 9, 2, 11)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1][:5]) and np.array_equal(a[2], b[2][:5])
    j = PARAMS.index("reader_noise")
    p = IE.BY_NAME["reader_noise"]
    assert np.all((b[1][:, j] >= p.low) & (b[1][:, j] <= p.high))
    k = PARAMS.index("compliance_correction")  # a switch is not sampled
    assert np.all(b[1][:, k] == 1.0)


def test_first_order_shares_of_a_linear_model():
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(20000, 3))
    y = 2 * X[:, 0] + X[:, 1]
    s = IE.first_order_shares(X, y)
    np.testing.assert_allclose(s, [0.8, 0.2, 0.0], atol=0.01)
