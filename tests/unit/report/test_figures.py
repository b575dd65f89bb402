"""The report's figures: the resolution band of a loop, the explanation of a negative start,
the panels chosen for each record."""

from __future__ import annotations

import math

import numpy as np
import pytest

from virtual_lab.records import read_record
from virtual_lab.report import figures
from virtual_lab.report import strip
from virtual_lab.report.writer import gather


@pytest.fixture(scope="module")
def repetitive(runs):
    return gather(runs["repetitive"], "us")


def test_the_band_at_the_peak_is_the_reductions_resolution_bound(repetitive):
    """At the peak of the loading branch the band's strain half-width over the resilient strain
    is the cycle's ``resilient strain resolution`` of the reduction (the same worst-case bound,
    docs/reduction.md step 11), and its stress half-width over the cyclic deviator is the
    ``deviator cyclic resolution``: the band is that bound, point by point.  Same formulas, same
    inputs: equal to rounding (1e-12)."""
    data = repetitive
    red, rec = data.reduction, data.record
    sens = {ch.quantity: ch.calibration.sensitivity for ch in rec.channels.values()}
    checked = 0
    for i, row in red.cycles.iterrows():
        curve = red.curves[red.curves["cycle"] == i]
        t = rec.cycles[i].time
        dq, de = figures.resolution_band(row, curve, red, sens["force"], sens["displacement"], rec.start.specimen.height,
                                    float(np.median(np.diff(t))))
        assert de[-1] / row["resilient strain [-]"] == pytest.approx(row["resilient strain resolution [-]"], rel=1e-12)
        F = row["deviator force peak [N]"] - row["deviator force rest [N]"]
        assert dq[-1] * row["area [m^2]"] / F == pytest.approx(row["deviator cyclic resolution [-]"], rel=1e-12)
        assert np.all(de > 0) and np.all(np.isfinite(de))
        checked += 1
    assert checked == 3


def test_a_continuous_trace_has_no_band(repetitive):
    row = repetitive.reduction.cycles.iloc[0].copy()
    row["load reading step [m]"] = 0.0
    row["deflection reading step [m]"] = 0.0
    curve = repetitive.reduction.curves[repetitive.reduction.curves["cycle"] == 0]
    dq, de = figures.resolution_band(row, curve, repetitive.reduction, 1.0, 1.0, 0.3, 0.01)
    assert not dq.any() and not de.any()


def test_loops_explain_a_negative_start_with_the_cycles_numbers(repetitive):
    """On the realistic rig the first reading after the foot has negative strain: on the fast rise
    the deflection galvanometer (40 Hz) lags more than the load galvanometer (100 Hz), and the
    static compliance correction at the seating end, computed from the force read, exceeds the
    head movement read.  The page says so with that reading's numbers: head movement minus
    correction over the height is the strain shown, and the truth shows the head movement read
    further short of its true value than the force."""
    data = repetitive
    fig, why = figures.loops(data)
    assert len(fig.panels) == 3 and len(why) == 3
    curve = data.reduction.curves[data.reduction.curves["cycle"] == 0]
    eps = curve["axial strain [-]"].to_numpy()
    assert eps[1] < 0  # the record does start below zero: what the sentence explains
    text = why[0]
    assert "static cell-compliance correction" in text and "0.01 s" in text and "true loop" in text
    assert "deflection galvanometer (40 Hz) by 5.1 ms" in text and "load galvanometer (100 Hz) by 2.0 ms" in text
    k = 1
    row = data.reduction.cycles.iloc[0]
    head = curve["head movement [m]"].iloc[k]
    force = curve["deviator force [N]"].iloc[k] - row["deviator force rest [N]"]
    corr = float(data.reduction.compliance.correction(np.asarray([curve["deviator force [N]"].iloc[k]]),
                                                      row["deviator force rest [N]"])[0])
    assert (head - corr) / data.record.start.specimen.height == pytest.approx(eps[k], rel=1e-9)
    assert f"head has moved {data.units.text(head, 'length', 3)} from rest" in text
    assert f"for that force is {data.units.text(corr, 'length', 3)}" in text
    true_force, true_head = figures._truth_at(data, 0, curve["time [s]"].iloc[0], curve["time [s]"].iloc[k])
    assert head / true_head < force / true_force < 1  # the deflection lags more than the force
    assert f"read {head / true_head:.0%} of it" in text and f"read {force / true_force:.0%} of it" in text


def test_correcting_the_galvanometer_delays_removes_the_negative_start(runs):
    """What the page suggests does what it says: advanced by their galvanometers' delays, the
    traces give branches that start at zero (no explanation needed)."""
    from virtual_lab.reduction import ReductionConfig, reduce_record

    rec = read_record(runs["repetitive"])
    red = reduce_record(rec, ReductionConfig(galvanometer_delay="correct"))
    data = gather(runs["repetitive"], "us", red, record=rec)
    _, why = figures.loops(data)
    assert why == ["", "", ""]


def test_no_explanation_when_the_branch_starts_at_zero(runs):
    data = gather(runs["stepdown"], "si")  # the ideal rig: no cell compliance
    fig, why = figures.loops(data)
    assert len(fig.panels) == 3 and why == ["", "", ""]


def test_many_cycles_are_drawn_one_panel_per_label(runs, monkeypatch):
    data = gather(runs["t307"], "us")
    monkeypatch.setattr(figures, "MAX_CYCLE_PANELS", 4)
    fig, _ = figures.loops(data)
    assert [p.title for p in fig.panels] == [f"sequence {k} (2 cycles)" for k in (1, 2, 3)]


def test_the_truth_loop_shares_the_reduced_rest_reference(repetitive):
    """At the first point of the branch the true loop's strain is the comparison's true strain
    there (same reference: the rest level before the pulse)."""
    data = repetitive
    curve = data.reduction.curves[data.reduction.curves["cycle"] == 0]
    q, e = figures._true_loop(data, 0, curve)
    t = data.record.cycles[0].time
    k = int(np.searchsorted(t, curve["time [s]"].iloc[0]))
    tc = data.comparison.curves[data.comparison.curves["cycle"] == 0]
    assert e[k] == pytest.approx(tc["truth axial strain [-]"].iloc[0], abs=1e-15)
    assert q.size == t.size  # loading and unloading: the whole cycle


def test_strips_read_the_paper_from_the_rig_text(runs):
    rec = read_record(runs["repetitive"])
    width, speed = strip.paper_geometry(rec.start.rig_text)
    assert width == pytest.approx(8 * 0.0254, rel=1e-15) and speed == pytest.approx(0.0254, rel=1e-15)
    assert strip.paper_geometry('[visicorder]\npaper_width = { value = 200, unit = "furlong" }\n') == (None, None)
    assert strip.paper_geometry("") == (None, None)
    fig = strip.strips(rec, [0, len(rec.cycles) - 1], "si")
    assert len(fig.panels) == 2 and fig.panels[0].ylabel == "paper position [mm]"
    assert fig.panels[0].ylim == pytest.approx((0.0, 8 * 25.4))
    assert math.isclose(fig.panels[0].top_axis[0](fig.panels[0].xlim[0] + 1.0), 25.4)


@pytest.mark.parametrize("kind, makers", [
    ("repetitive", {"repetitions"}), ("stepdown", {"moduli_sigma3"}), ("t307", {"bulk_stress"}),
    ("factorial", {"factorial_fans"})])
def test_each_figure_draws_for_its_test(runs, kind, makers):
    data = gather(runs[kind], "us")
    for name in makers:
        fig = getattr(figures, name)(data)
        assert fig is not None and fig.panels
        svg = fig.svg("x")
        assert svg.startswith("<svg") and "nan" not in svg.lower().replace("nan-", "")
