"""The stages of one cycle: each stage that cannot go on flags the cycle with its own reason, in
one place (``run_stages``), and the record's other cycles still reduce to the same numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from reduction_builders import make_record

from virtual_lab.errors import InputError
from virtual_lab.records import CellCalibration, CellCompliance, make_flag, parse_flag
from virtual_lab.reduction import (
    FATAL_KINDS, CycleNotReduced, ReductionConfig, reduce_cycle, reduce_file, reduce_record, run_stages,
)
from virtual_lab.reduction import stages
from virtual_lab.reduction.cycle_state import CycleSetup, CycleState
from virtual_lab.reduction.inputs import record_channels
from virtual_lab.reduction.result import PLOTS, TABLES

SPOILED = 2  # the cycle each case spoils (of 4)


def _with_cycle(rec, i, **changes):
    cycles = list(rec.cycles)
    cycles[i] = dataclasses.replace(cycles[i], **changes)
    return dataclasses.replace(rec, cycles=cycles)


def _traces(rec, i, load=None, deflection=None):
    """Cycle ``i`` with its traces changed by functions of (time, trace) (None: kept); a trace made
    partly unreadable carries the ``bad_data`` flag a record requires."""
    c = rec.cycles[i]
    traces = dict(c.traces)
    flags = list(c.flags)
    for name, change in (("load", load), ("deflection", deflection)):
        if change is not None:
            traces[name] = change(c.time, traces[name].copy())
            if not np.all(np.isfinite(traces[name])):
                flags.append(BAD_DATA(name))
    return _with_cycle(rec, i, traces=traces, flags=flags)


def BAD_DATA(channel):
    return make_flag("bad_data", channel, "unreadable stretch")


def _nan_in_pulse(t, x):
    x[(t - t[0] > 0.15) & (t - t[0] < 0.2)] = np.nan
    return x


def _nan_at_rest(t, x):
    """Every sample after the pulse (0.1 to 0.3 s) and its settling time (0.05 s) unreadable."""
    x[t - t[0] > 0.345] = np.nan
    return x


def _flat(t, x):
    return np.full_like(x, float(np.median(x)))


def _inches(t, x):
    return x / 0.0254 * 100.0  # hundredths of an inch read as metres


SPOILERS = {
    # stage: (how the record is spoiled, expected reason, channel)
    "check_record_flags": (lambda rec: _with_cycle(rec, SPOILED, flags=[
        make_flag("trace_off_paper", "deflection", "galvanometer lamp out")]), "not_reduced", "deflection"),
    "check_traces (missing trace)": (lambda rec: _with_cycle(rec, SPOILED, traces={
        "load": rec.cycles[SPOILED].traces["load"]}, flags=[BAD_DATA("deflection")]), "missing_channel", "deflection"),
    "check_traces (units)": (lambda rec: _traces(rec, SPOILED, load=_inches), "bad_units", "load"),
    "check_traces (off the paper)": (lambda rec: _traces(rec, SPOILED, deflection=lambda t, x: x - 1.0),
                                     "trace_off_paper", "deflection"),
    "find_pulse (no pulse)": (lambda rec: _traces(rec, SPOILED, load=_flat), "no_pulse", "load"),
    "find_pulse (unreadable pulse)": (lambda rec: _traces(rec, SPOILED, deflection=_nan_in_pulse), "bad_data",
                                      "deflection"),
    "find_rest": (lambda rec: _traces(rec, SPOILED, deflection=_nan_at_rest), "no_rest", "deflection"),
}


@pytest.fixture(scope="module")
def clean():
    rec = make_record(4)
    return rec, reduce_record(rec)


@pytest.mark.parametrize("case", sorted(SPOILERS))
def test_a_failing_stage_flags_its_cycle_and_the_others_reduce_alike(clean, case):
    rec, base = clean
    spoil, reason, channel = SPOILERS[case]
    red = reduce_record(spoil(rec))
    cycles = red.cycles
    assert list(cycles["reduced"]) == [i != SPOILED for i in range(4)]
    flags = cycles.loc[SPOILED, "flags"]
    own = list(spoil(rec).cycles[SPOILED].flags)
    assert flags[:len(own)] == own  # the record's flags, then the reduction's: warnings, one fatal last
    added = [parse_flag(f) for f in flags[len(own):]]
    assert [k for k, _, _ in added[:-1] if k in FATAL_KINDS] == [], flags
    kind, ch, detail = added[-1]
    assert (kind, ch) == (reason, channel) and kind in FATAL_KINDS
    assert detail.startswith(f"cycle {SPOILED} (repetition")
    assert cycles.loc[SPOILED, ["resilient modulus [Pa]", "deviator peak [Pa]"]].isna().all()
    # the other cycles: the same numbers, bit for bit
    others = [i for i in range(4) if i != SPOILED]
    numeric = [c for c in cycles.columns if c not in ("flags", "label", "state from")]
    pd.testing.assert_frame_equal(cycles.loc[others, numeric], base.cycles.loc[others, numeric])
    assert red.notes[-1] == "1 of 4 cycles not reduced (see their flags)"


def test_unknown_sigma3_of_one_cycle_is_its_flag(clean):
    rec, base = clean
    labels = {c.label: 20e3 for c in rec.cycles}
    rec = _with_cycle(rec, SPOILED, label="not on the sheet")
    red = reduce_record(rec, ReductionConfig(sigma3=labels))
    assert list(red.cycles["reduced"]) == [True, True, False, True]
    assert parse_flag(red.cycles.loc[SPOILED, "flags"][-1])[:2] == ("no_confining_pressure", "sigma3")


def _cycle_and_setup(rec):
    load, deflection = record_channels(rec, ReductionConfig())
    setup = CycleSetup(load, deflection, CellCalibration.none(), CellCompliance.none(), ReductionConfig())
    c = rec.cycles[0]
    cycle = CycleState(c.time, c.traces["load"], c.traces["deflection"], 20e3, 0.018, 0.3, "cycle 0 (repetition 1)")
    return cycle, setup


def test_run_stages_is_the_one_place_a_cycle_is_caught(clean):
    rec, _ = clean
    cycle, setup = _cycle_and_setup(rec)
    ran = []

    def warn(c, s):
        ran.append("warn")
        c.warn("shunt_mismatch", "load", "a warning before the failure")

    def fail(c, s):
        ran.append("fail")
        raise CycleNotReduced("no_rest", "load", "made up")

    def never(c, s):
        ran.append("never")

    out = run_stages(cycle, setup, (warn, fail, never))
    assert ran == ["warn", "fail"] and not out.reduced and out.values == {} and out.curve is None
    assert [parse_flag(f)[:2] for f in out.flags] == [("shunt_mismatch", "load"), ("no_rest", "load")]
    assert out.flags[-1] == "no_rest:load: cycle 0 (repetition 1): made up"

    def bug(c, s):
        raise ZeroDivisionError("a programming error is not a flag")

    with pytest.raises(ZeroDivisionError):
        run_stages(cycle, setup, (bug,))


def test_not_reduced_takes_only_fatal_reasons():
    with pytest.raises(ValueError, match="fatal"):
        CycleNotReduced("shunt_mismatch", "load", "a warning is not a reason to stop")
    assert CycleNotReduced("no_pulse", "load", "flat").reason == "no_pulse"


def test_the_stages_fill_the_cycle_in_order(clean):
    rec, base = clean
    cycle, setup = _cycle_and_setup(rec)
    assert [s.__name__ for s in stages.STAGES] == [
        "check_record_flags", "check_traces", "sampling", "correct_delay", "find_pulse", "measure_shunt",
        "find_rest", "scale_traces", "correct_piston", "correct_compliance", "axial_strain", "deviator_stress",
        "moduli", "resolution", "collect"]
    produced = {"check_traces": "x_load", "find_pulse": "pulse", "find_rest": "load_windows",
                "scale_traces": "ram_force", "correct_piston": "deviator_force", "correct_compliance": "cell_deflection",
                "axial_strain": "strain", "deviator_stress": "deviator", "moduli": "branch", "resolution": "bound",
                "collect": "curve"}
    for stage in stages.STAGES:
        attr = produced.get(stage.__name__)
        if attr is not None:
            assert getattr(cycle, attr) is None, (stage.__name__, attr)
        stage(cycle, setup)
        if attr is not None:
            assert getattr(cycle, attr) is not None, (stage.__name__, attr)
    assert cycle.values["resilient modulus [Pa]"] > 0


def test_the_keyword_form_is_the_same_reduction(clean):
    rec, _ = clean
    cycle, setup = _cycle_and_setup(rec)
    a = run_stages(cycle, setup)
    c = rec.cycles[0]
    b = reduce_cycle(c.time, c.traces["load"], c.traces["deflection"], load=setup.load, deflection=setup.deflection,
                     sigma3=20e3, cell=setup.cell, compliance=setup.compliance, area=0.018, strain_height=0.3,
                     config=setup.config, where="cycle 0 (repetition 1)")
    assert a.reduced and b.reduced and a.values == b.values and a.flags == b.flags
    assert all(np.array_equal(a.curve[k], b.curve[k]) for k in a.curve)


# --------------------------------------------------------------------------- the result and its options

def test_options_are_config_fields(clean, tmp_path):
    rec, base = clean
    a = reduce_record(rec, shunt="rescale", galvanometer_delay="correct")
    b = reduce_record(rec, ReductionConfig(shunt="rescale", galvanometer_delay="correct"))
    pd.testing.assert_frame_equal(a.cycles, b.cycles)
    # options replace the config's fields
    c = reduce_record(rec, ReductionConfig(shunt="ignore"), shunt="rescale")
    assert c.config.shunt == "rescale"
    with pytest.raises(InputError) as info:
        reduce_record(rec, shunts="rescale")
    assert info.value.field == "shunts"
    with pytest.raises(InputError) as info:
        reduce_record(rec, shunt="sometimes")
    assert info.value.field == "config.shunt"
    with pytest.raises(InputError):
        reduce_record(rec, {"shunt": "rescale"})
    from virtual_lab.records import write_record

    path = write_record(rec, tmp_path / "run.h5")
    pd.testing.assert_frame_equal(reduce_file(path, shunt="rescale").cycles, reduce_record(rec, shunt="rescale").cycles)


def test_to_pandas_gives_the_tables_by_name(clean):
    _, red = clean
    tables = red.to_pandas()
    assert tuple(tables) == TABLES == ("cycles", "curves", "history", "levels", "sequences")
    assert all(tables[name] is getattr(red, name) for name in TABLES)


def test_plot_gives_a_figure_of_each_kind(clean):
    from matplotlib.figure import Figure

    _, red = clean
    for kind in PLOTS:
        fig = red.plot(kind)
        assert isinstance(fig, Figure) and fig.axes
    assert red.plot().axes[0].get_xlabel() == "axial strain [%]"  # the stress-strain curves by default
    assert set(red.figures()) == {f"{k}.png" for k in PLOTS}
    with pytest.raises(InputError) as info:
        red.plot("mohr_circles")
    assert info.value.field == "kind"
