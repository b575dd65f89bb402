"""instrument-error study: the fast instrument chain is the rig's own recorded cycle; the Monte
Carlo is bit-identical on every executor; the one-at-a-time signs follow the physics; bad input
is refused.  Tiny configurations (a handful of samples, two replicates, a few parameters)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.deflection import DeflectionTransducer
from virtual_lab.hardware.load_cell import LoadCell
from virtual_lab.rig.rigfile import parse_rig_text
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


def test_fast_chain_at_nominal_is_the_rig_cycle_bit_for_bit(base):
    nominal = parse_rig_text(base.spec_text).params
    cyc, reading, tv = IE.instrument_cycle(base, nominal, {}, base.seed, nominal)
    assert cyc == base.cycle  # every trace, time and flag, bit for bit
    assert reading == base.reading
    # and the truth on the library's definitions (compare_with_truth of the rig's own record)
    from virtual_lab.records import Record, Start, Stop, Truth
    from virtual_lab.reduction import compare_with_truth, reduce_record

    rec = Record(Start(source="synthetic", metadata=base.metadata, specimen=base.specimen), base.channels,
                 [base.cycle], [base.reading], [], Stop("success"), Truth({0: base.truth}))
    cmp = compare_with_truth(rec, reduce_record(rec))
    assert tv["resilient modulus [Pa]"] == pytest.approx(cmp.cycles["truth resilient modulus [Pa]"].iloc[0], rel=1e-12)


def test_bridge_shortcuts_match_the_hardware_modules(base):
    nominal = parse_rig_text(base.spec_text).params
    br = IE.Bridges(base, nominal)
    for R in (0.0, 0.3, 1.0):
        exact = LoadCell(dataclasses.replace(nominal["load_cell"], lead_resistance=R)).ratio(base.ram_force)
        np.testing.assert_allclose(br.load_ratio(R), exact, rtol=1e-13, atol=1e-300)
        dp = dataclasses.replace(nominal["deflection"], lead_resistance=R)
        exact_d = DeflectionTransducer(dp).ratio(base.head)
        np.testing.assert_allclose(br.defl_sensitivity(dp) * base.head, exact_d, rtol=1e-13, atol=1e-300)


def test_run_writes_its_files(serial_run):
    out, files = serial_run
    assert set(files) == {"parameters.csv", "parameters.md", "oat.csv", "error_budget.csv", "error_budget.md",
                          "mc_samples.csv", "tornado.png", "mc_histogram.png", "summary.md"}
    assert all((out / f).stat().st_size > 0 for f in files)
    mc = pd.read_csv(out / "mc_samples.csv")
    assert len(mc) == 6 and mc["modulus error [-]"].notna().all()
    budget = pd.read_csv(out / "error_budget.csv")
    assert list(budget["parameter"][:len(PARAMS)]) == PARAMS


def test_monte_carlo_bit_identical_serial_and_processes(serial_run, tmp_path):
    out = tmp_path / "processes"
    IE.run(out, executor="processes", workers=2, **TINY)
    for f in ("mc_samples.csv", "oat.csv", "error_budget.csv"):
        assert (out / f).read_bytes() == (serial_run[0] / f).read_bytes(), f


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


@pytest.mark.parametrize("kwargs, field", [
    ({"samples": 0}, "--samples"),
    ({"parameters": ["sunspots"]}, "parameters"),
    ({"parameters": []}, "parameters"),
    ({"replicates": 0}, "replicates"),
    ({"seed": -2}, "--seed"),
])
def test_bad_input_is_refused_and_nothing_written(tmp_path, kwargs, field):
    out = tmp_path / "o"
    with pytest.raises(InputError) as info:
        IE.run(out, executor="serial", **kwargs)
    assert info.value.field == field
    assert not out.exists()
