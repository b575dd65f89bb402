"""Records digitised by other people and programs reduce right (issue 13, items 1-3, 5, 14).

Each case is a small digitised record the test writes (digitised_builders): traces read off the
paper to 0.01 in at the sample times a person chooses, a calibration sheet, per-cycle files.
The reading-resolution bound is docs/reduction.md step 11 (uniform quantisation, Doebelin 1990
ch. 3); the reading grid is found by the lattice hypothesis of ``signals.reading_grid``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import digitised_builders as dig

from virtual_lab.records import CycleRecord, Record
from virtual_lab.reduction import reduce_record, signals
from virtual_lab.reduction.output import load_record

Q = dig.Q_IN * dig.IN  # [m of paper]
BOUND_COLUMNS = ["load reading step [m]", "deflection reading step [m]", "load pulse steps [-]",
                 "deflection pulse steps [-]", "deviator cyclic resolution [-]", "resilient strain resolution [-]",
                 "resilient modulus resolution [-]"]


def _low_resolution(red) -> list[bool]:
    return [any(f.startswith("low_resolution") for f in flags) for flags in red.cycles["flags"]]


# --------------------------------------------------------------------------- item 1: the grid
def test_hand_read_record_gets_the_bound_of_its_reading_resolution(tmp_path):
    """Read at the 0.01-s timing lines (200 samples a cycle) to 0.01 in: a 0.1-s pulse skips
    levels, so a gap of one step is rare.  Before the fix the deflection step came out 0, its
    bound 0 and a low_resolution flag went missing; found from the lattice, the step and every
    bound are those of the declared resolution (to the rounding of the refined step, 1e-12)."""
    sheet = dig.write_record(tmp_path / "found", dig.hand_read_cycles([4, 6, 10, 16]))
    rec = load_record(str(sheet))
    found = reduce_record(rec)
    declared = reduce_record(rec, reading_resolution=Q)  # as --reading-resolution "0.01 in"
    np.testing.assert_allclose(found.cycles["deflection reading step [m]"], Q, rtol=1e-12)
    bounds = found.cycles["resilient modulus resolution [-]"].to_numpy()
    assert np.all((bounds > 0.02) & (bounds < 0.085)), bounds  # the 2-8.5 %
    assert _low_resolution(found) == [True, True, False, False]  # tolerance 5 %
    # declared on the sheet, per channel: the same again
    on_sheet = reduce_record(load_record(str(dig.write_record(tmp_path / "sheet", dig.hand_read_cycles([4, 6, 10, 16]),
                                                             sheet=dig.sheet_text(resolution_in=0.01)))))
    for other in (declared, on_sheet):
        for col in BOUND_COLUMNS:
            np.testing.assert_allclose(found.cycles[col], other.cycles[col], rtol=1e-12, err_msg=col)
        assert _low_resolution(found) == _low_resolution(other)


def test_reading_grid_is_a_tested_hypothesis():
    rng = np.random.default_rng(13)
    # a read pulse: levels skipped, a zero line off the lattice of the paper, one mistyped value
    x = 0.0317 + Q * np.r_[np.zeros(150, int), np.cumsum(rng.integers(2, 7, 12)), np.zeros(30, int)]
    assert signals.reading_grid(x).step == pytest.approx(Q, rel=1e-12)
    x[160] += 0.37 * Q
    grid = signals.reading_grid(x)
    assert grid.step == pytest.approx(Q, rel=1e-12) and grid.off == 1
    # continuous: no lattice explains the readings (their residuals are uniform), the step is 0
    assert signals.reading_grid(0.03 + 1e-3 * rng.standard_normal(300)).step == 0.0
    smooth = 0.03 + 0.01 * np.sin(np.linspace(0, 3, 200))
    smooth[:120] = 0.03  # a continuous trace resting on one exact value is still continuous
    assert signals.reading_grid(smooth).step == 0.0
    # visibly quantised with too few levels to test (a pulse of two steps): never 0
    two_steps = 0.05 + Q * np.r_[np.zeros(180, int), [1, 2, 2, 2, 1], np.zeros(15, int)]
    assert signals.reading_grid(two_steps).step == pytest.approx(Q, rel=1e-12)
    # a pitch tested as a hypothesis (the channel's grid from its other cycles)
    coarse = 0.03 + Q * np.array([0, 0, 2, 4, 6, 8, 6, 2, 0, 0])
    assert signals.reading_grid(coarse, pitch=Q).step == pytest.approx(Q, rel=1e-12)
    assert signals.reading_grid(coarse + 0.3 * Q * (np.arange(10) % 2), pitch=Q).step == 0.0


# --------------------------------------------------------------------------- item 2: sampling
def _sampled(tmp_path, name, read: bool, deviators=(10, 16), **times):
    cycles = []
    for i, dev in enumerate(deviators):
        t = dig.uniform_times(0.001) if not times else dig.dense_on_pulse_times(**times)
        xl, xd = dig.paper_traces(t, dev, delayed_fraction=0.1)
        if read:
            xl, xd = dig.read_off(xl), dig.read_off(xd)
        cycles.append((i + 1, i + 1, t, xl, xd))
    return reduce_record(load_record(str(dig.write_record(tmp_path / name, cycles, digits=2 if read else 8))))


@pytest.mark.parametrize("read", [False, True])
def test_dense_reading_on_the_pulse_reduces_like_uniform_sampling(tmp_path, read):
    """Read every 20 ms at rest and every 1 ms on the pulse and its delayed recovery: statistics
    over samples counted the densely read tail 20 times over (M_r +3 % before the fix); over
    time they match a record read uniformly every 1 ms.  Exact traces: within 1e-3 (the 20-ms
    samples of the rest resolve the recovery's exp(-t/0.15 s) tail to ~1e-4 of the resilient
    strain); read to 0.01 in: within the two records' resolution bounds."""
    uniform = _sampled(tmp_path, "uniform", read)
    dense = _sampled(tmp_path, "dense", read, dense=(dig.T_FOOT - 0.002, dig.T_FOOT + 0.35))
    assert dense.cycles["reduced"].all() and not any(dense.cycles["flags"].map(len))
    m_u, m_d = uniform.cycles["resilient modulus [Pa]"], dense.cycles["resilient modulus [Pa]"]
    tol = 1e-3 if not read else (uniform.cycles["resilient modulus resolution [-]"]
                                 + dense.cycles["resilient modulus resolution [-]"]).to_numpy()
    assert np.all(np.abs(m_d / m_u - 1) <= tol)
    assert np.all(dense.cycles["secant modulus [Pa]"] < m_d)  # a permanent set: secant below resilient


def test_very_dense_pulse_is_reduced_not_refused(tmp_path):
    """0.25-ms samples on the pulse only: 400 of the cycle's 500 samples are on it.  Before the
    fix the settling time counted in median intervals (200 samples) ate the whole rest after the
    pulse (no_rest); now the settling time is counted after the pulse's own end."""
    t = dig.dense_on_pulse_times(pulse_dt=0.00025, dense=(dig.T_FOOT - 0.002, dig.T_FOOT + 0.102))
    xl, xd = dig.paper_traces(t, 10)
    red = reduce_record(load_record(str(dig.write_record(tmp_path / "d", [(1, 1, t, dig.read_off(xl), dig.read_off(xd))]))))
    ref = reduce_record(load_record(str(dig.write_record(tmp_path / "u", dig.hand_read_cycles([10], dt=0.001)))))
    assert red.cycles["reduced"].all(), red.cycles["flags"].iloc[0]
    assert red.cycles["resilient modulus [Pa]"].iloc[0] == pytest.approx(ref.cycles["resilient modulus [Pa]"].iloc[0],
                                                                         rel=ref.cycles["resilient modulus resolution [-]"].iloc[0])


# --------------------------------------------------------------------------- item 14: damage stays put
def _replace_trace(rec: Record, i: int, channel: str, trace) -> Record:
    c = rec.cycles[i]
    cycles = list(rec.cycles)
    cycles[i] = CycleRecord(repetition=c.repetition, time=c.time, traces={**c.traces, channel: trace},
                            timing_lines=c.timing_lines, flags=c.flags, label=c.label)
    return Record(start=rec.start, channels=rec.channels, cycles=cycles, readings=rec.readings, stop=rec.stop)


def _same_rows(a: pd.DataFrame, b_: pd.DataFrame) -> None:
    for col in a.columns:
        if col == "flags":
            assert a[col].tolist() == b_[col].tolist()
        else:
            assert a[col].equals(b_[col]), col


@pytest.mark.parametrize("damage", ["1e300", "integers"])
def test_one_bad_cycle_moves_nothing_elsewhere(tmp_path, damage):
    """A 1e300 in one cycle, or one cycle's trace stored as integers (mils read as metres): that
    cycle is flagged bad_units; the other cycles' rows are bit for bit what they were.  Before
    the fix the step was pooled over the whole record, damage included: the healthy cycles' step
    became 0, their bounds moved and a low_resolution flag went."""
    rec = load_record(str(dig.write_record(tmp_path, dig.hand_read_cycles([4, 6, 10, 16]))))
    before = reduce_record(rec)
    x = np.array(rec.cycles[2].traces["load"])
    if damage == "1e300":
        x[37] = 1e300
    else:
        x = np.rint(x / dig.IN * 1000).astype(np.int64)  # mils, stored as integers, read as metres
    after = reduce_record(_replace_trace(rec, 2, "load", x))
    assert not after.cycles["reduced"].iloc[2]
    assert after.cycles["flags"].iloc[2][-1].startswith("bad_units:load: cycle 2")
    keep = [0, 1, 3]
    _same_rows(before.cycles.iloc[keep].reset_index(drop=True), after.cycles.iloc[keep].reset_index(drop=True))
    assert _low_resolution(after)[:2] == [True, True]


def test_nan_dial_reading_says_where_the_height_came_from(tmp_path):
    """A dial not read (NaN) at a recorded repetition: the cycle takes its height from the dial
    readings around it and its volume from the reading; its row says so (before: 'interpolated')."""
    readings = ("repetition,label,burette_water_cm3,dial_height_in\n"
                "1,,0.0,8.0\n325,,1.0,7.99\n650,,2.0,\n975,,3.0,7.97\n1300,,4.0,7.96\n")
    rec = load_record(str(dig.write_record(tmp_path, dig.hand_read_cycles([4, 6, 10, 16]), readings=readings)))
    red = reduce_record(rec)
    how = red.cycles["state from"].tolist()
    assert how[0] == "reading" and how[2] == "reading" and how[3] == "reading"
    assert how[1] == ("reading at repetition 650 without a dial value: height interpolated between the dial "
                      "reading at repetition 325 and the dial reading at repetition 975, volume from the reading")
    assert red.cycles["height [m]"].iloc[1] == pytest.approx(7.98 * dig.IN, rel=1e-12)


# --------------------------------------------------------------------------- items 3, 5: what a cycle is
def test_out_of_order_files_get_their_own_sigma3_by_id(tmp_path):
    """cycle_8.csv ... cycle_11.csv, a σ3 list per cycle in id order: before the fix a folder
    listed by name reduced 10, 11, 8, 9 and gave each cycle another cycle's σ3."""
    cycles = [(cid, 100 * cid, *c[2:]) for cid, c in zip((8, 9, 10, 11), dig.hand_read_cycles([4, 6, 10, 16]))]
    sheet = dig.write_record(tmp_path, cycles, per_cycle=True)
    rec = load_record(str(sheet))
    sigma3 = [30 * dig.PSI, 25 * dig.PSI, 20 * dig.PSI, 15 * dig.PSI]
    red = reduce_record(rec, sigma3=sigma3)
    assert red.cycles["repetition"].tolist() == [800, 900, 1000, 1100]
    assert red.cycles["sigma3 [Pa]"].tolist() == sigma3
    assert not any(f for c in rec.cycles for f in c.flags)  # the folder is read in natural order


def test_digitised_t307_and_stepdown_reduce_to_sequences_and_levels(tmp_path):
    """Per-cycle label and confining-pressure columns: a digitised T 307 test fills the
    sequences table as the synthetic records do (labels "sequence N"), and a step-down its
    σ3 levels."""
    base = dig.hand_read_cycles([6, 10, 16] * 2)
    seqs = [1, 1, 1, 2, 2, 2]
    s3 = {1: 6.0, 2: 3.0}
    extras = [f",sequence {n},{s3[n]}" for n in seqs]
    sheet = dig.write_record(tmp_path, base, sheet=dig.sheet_text(sigma3_psi=None), extra_header=",label,confining_pressure_psi",
                           extras=extras)
    red = reduce_record(load_record(str(sheet)), last_cycles=3)
    seq = red.sequences
    assert seq["sequence"].tolist() == [1, 2]
    np.testing.assert_allclose(seq["sigma3 [Pa]"], [6 * dig.PSI, 3 * dig.PSI], rtol=1e-15)
    np.testing.assert_allclose(seq["resilient modulus [Pa]"],
                               [red.cycles["resilient modulus [Pa]"].iloc[k:k + 3].mean() for k in (0, 3)], rtol=1e-12)
    assert len(red.levels) == 2
    assert math.isclose(sorted(red.levels["sigma3 [Pa]"])[0], 3 * dig.PSI, rel_tol=1e-12)


def test_readings_with_labels_match_labelled_cycles(tmp_path):
    """T 307 repeats repetition numbers across sequences: the cycle's label picks its reading."""
    base = [(i + 1, 100, *c[2:]) for i, c in enumerate(dig.hand_read_cycles([6, 10]))]
    readings = "repetition,label,burette_water_cm3,dial_height_in\n100,sequence 1,1.0,7.99\n100,sequence 2,2.0,7.95\n"
    sheet = dig.write_record(tmp_path, base, extra_header=",label", extras=[",sequence 1", ",sequence 2"],
                           readings=readings)
    red = reduce_record(load_record(str(sheet)))
    np.testing.assert_allclose(red.cycles["height [m]"], [7.99 * dig.IN, 7.95 * dig.IN], rtol=1e-15)
    assert red.cycles["state from"].tolist() == ["reading", "reading"]


def test_a_digitised_cycle_is_named_alike_on_import_and_reduction(tmp_path):
    """Import flags and reduction flags of one cycle name it by the same number (its index in the
    record), the import flag adding the file's cycle id."""
    cycles = dig.hand_read_cycles([6, 10, 16])
    t, xl, xd = cycles[1][2:]
    xl = xl.copy()
    xl[5] = np.nan
    cycles[1] = (cycles[1][0], cycles[1][1], t, xl, xd)
    path = dig.write_record(tmp_path, cycles)
    text = path.parent.joinpath("rec_traces.csv").read_text().replace(",nan,", ",,")
    path.parent.joinpath("rec_traces.csv").write_text(text)
    red = reduce_record(load_record(str(path)))
    flags = red.cycles["flags"].iloc[1]
    assert flags[0].startswith("bad_data:load: cycle 1 (cycle id 2 in the traces file, repetition 650)")
    assert all(" cycle 1 (" in f for f in flags)
