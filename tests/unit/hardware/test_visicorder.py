"""Unit tests of virtual_lab.hardware.visicorder (channels, timing lines, paper edges)."""

import math

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.hardware.galvanometer import Galvanometer, IdealGalvanometer
from virtual_lab.hardware.visicorder import (
    INCH,
    MAX_CHANNELS,
    PAPER_SPEEDS,
    Channel,
    PaperRecord,
    Visicorder,
    VisicorderParams,
)


def _two_channel(**params):
    g = Galvanometer()
    chans = {1: Channel(g, zero_position=2.0 * INCH, name="load"),
             2: Channel(Galvanometer(natural_frequency=500.0), zero_position=6.0 * INCH, name="deflection")}
    return Visicorder(chans, VisicorderParams(**params))


def test_record_positions_are_zero_plus_galvanometer_response():
    v = _two_channel()
    t = np.arange(20001) * 1e-4
    u1 = 2.0 * np.where((t > 0.1) & (t < 0.3), 1.0, 0.0)
    u2 = -1.0 * np.sin(2 * math.pi * 2.0 * t)
    rec = v.record(t, {1: u1, 2: u2})
    assert isinstance(rec, PaperRecord)
    assert rec.channels == (1, 2)
    for n, u in ((1, u1), (2, u2)):
        ch = v.channels[n]
        assert np.array_equal(rec.traces[n], ch.zero_position + ch.galvanometer.respond(t, u))
        assert np.array_equal(rec.deflection(n), rec.traces[n] - ch.zero_position)
    assert np.allclose(rec.along, v.params.paper_speed * t, rtol=0, atol=1e-15)
    assert rec.paper_length == pytest.approx(2.0 * v.params.paper_speed)
    assert rec.events == []
    assert rec.channel_names == {1: "load", 2: "deflection"}


def test_timing_lines_every_hundredth_and_tenth_of_a_second():
    t = np.arange(20001) * 1e-4  # 0 .. 2 s
    rec = _two_channel(timing_line_interval=0.01).record(t, {1: np.zeros_like(t)})
    assert rec.timing_lines.size == 201
    assert np.allclose(rec.timing_lines, 0.01 * np.arange(201), rtol=0, atol=1e-15)
    assert np.array_equal(np.flatnonzero(rec.timing_line_heavy), np.arange(0, 201, 10))
    assert np.allclose(rec.timing_line_positions, rec.paper_speed * rec.timing_lines, rtol=0, atol=1e-15)

    rec = _two_channel(timing_line_interval=0.1).record(t, {1: np.zeros_like(t)})
    assert np.allclose(rec.timing_lines, 0.1 * np.arange(21), rtol=0, atol=1e-15)

    # free-running generator: lines at phase + k interval, only within the record
    t2 = 0.013 + np.arange(1000) * 1e-4  # 0.013 .. 0.1129 s
    rec = _two_channel(timing_line_interval=0.01, timing_line_phase=0.004).record(t2, {1: np.zeros_like(t2)})
    assert np.allclose(rec.timing_lines, 0.004 + 0.01 * np.arange(1, 11), rtol=0, atol=1e-15)


def test_trace_off_paper_event_time_and_clipping():
    width = 8.0 * INCH
    g = IdealGalvanometer(0.01)  # 10 mm/V, static
    v = Visicorder({3: Channel(g, zero_position=0.1)}, VisicorderParams(paper_width=width))
    t = np.arange(3001) * 1e-4
    # a ramp reaching the upper edge at t_up, then back down and below the lower edge
    t_up = 0.01234
    slope = (width - 0.1) / 0.01 / t_up  # [V/s]
    u = np.where(t < 0.1, slope * t, slope * (0.2 - t))
    rec = v.record(t, {3: u})
    pos = rec.traces[3]
    assert np.all(np.isfinite(pos))
    assert pos.max() == width and pos.min() == 0.0
    off = 0.1 + 0.01 * u
    assert np.array_equal(rec.off_paper[3], (off > width) | (off < 0.0))
    assert np.array_equal(pos, np.clip(off, 0.0, width))
    ev = rec.events
    assert [e.kind for e in ev] == ["trace_off_paper", "trace_off_paper"]
    up, low = ev
    assert up.values["channel"] == 3 and up.values["edge"] == "upper"
    assert up.values["position"] == width
    assert up.time == pytest.approx(t_up, abs=1e-12)  # linear crossing: interpolation is exact
    assert up.step == int(np.flatnonzero(off > width)[0])
    assert up.values["peak_position"] == pytest.approx(off.max())
    t_down = 0.2 - t_up  # back down through the upper edge
    assert up.values["end_time"] < t_down <= up.values["end_time"] + 1e-4
    t_low = 0.2 + 0.1 / 0.01 / slope  # below zero when 0.1 + 0.01 u = 0
    assert low.values["edge"] == "lower" and low.values["position"] == 0.0
    assert low.time == pytest.approx(t_low, abs=1e-12)
    assert low.to_dict()["channel"] == 3


def test_off_paper_with_full_dynamics_is_clipped_not_nan():
    v = Visicorder({1: Channel(Galvanometer(damping_ratio=0.1), zero_position=7.9 * INCH)})
    t = np.arange(2000) * 1e-5
    u = np.where(t > 1e-3, 5.0, 0.0)  # overshooting step towards the upper edge
    rec = v.record(t, {1: u})
    assert np.all(np.isfinite(rec.traces[1]))
    assert rec.traces[1].max() == v.params.paper_width
    assert len(rec.events) >= 1 and rec.events[0].time > 1e-3
    assert all(e.values["edge"] == "upper" for e in rec.events)


def test_ideal_fidelity_has_no_edges():
    v = Visicorder({1: Channel(IdealGalvanometer(0.01), zero_position=0.1)})
    t = np.arange(100) * 1e-3
    u = 20.0 * np.ones_like(t)  # 0.2 m beyond the zero: off an 8-in paper
    rec = v.record(t, {1: u}, fidelity="ideal")
    assert rec.events == [] and not rec.off_paper[1].any()
    assert np.allclose(rec.traces[1], 0.3)
    assert rec.fidelity == "ideal"
    assert len(v.record(t, {1: u}).events) == 1


def test_static_fidelity_uses_dc_gain():
    v = _two_channel()
    t = np.arange(1000) * 1e-4
    u = np.sin(40 * t)
    rec = v.record(t, {1: u}, fidelity="static")
    assert np.array_equal(rec.traces[1], v.channels[1].zero_position + v.channels[1].galvanometer.gain * u)


def test_galvanometer_fidelity_is_independent_of_the_papers():
    """``galvanometer_fidelity`` sets the galvanometers' response alone: an ideal (unbounded) paper
    with full galvanometers writes the full dynamic response, unclipped; a full paper with static
    galvanometers writes the DC gain, clipped at the edges."""
    chans = {1: Channel(Galvanometer(), zero_position=2.0 * INCH)}
    t = np.arange(2001) * 1e-4
    u = np.where(t > 0.05, 1.0, 0.0)
    g = chans[1].galvanometer
    dynamic = Visicorder(chans, fidelity="ideal", galvanometer_fidelity="full").record(t, {1: u})
    assert np.array_equal(dynamic.traces[1], 2.0 * INCH + g.respond(t, u, fidelity="full"))
    assert not np.array_equal(dynamic.traces[1], 2.0 * INCH + g.gain * u)  # the step is not written at once
    assert dynamic.fidelity == "ideal"
    big = 1e3 * u  # the spot far beyond the 8-in paper
    unbounded = Visicorder(chans, fidelity="ideal", galvanometer_fidelity="full").record(t, {1: big})
    assert unbounded.events == [] and unbounded.traces[1].max() > VisicorderParams().paper_width
    static = Visicorder(chans, fidelity="full", galvanometer_fidelity="static").record(t, {1: big})
    assert len(static.events) == 1 and static.traces[1].max() == VisicorderParams().paper_width
    assert static.events[0].time == pytest.approx(0.05, abs=1e-4)  # a step at the DC gain: no rise
    # without it the record's fidelity is the galvanometers' too (the documented behaviour)
    same = Visicorder(chans, fidelity="ideal").record(t, {1: u})
    assert np.array_equal(same.traces[1], 2.0 * INCH + g.gain * u)


def test_twenty_five_channels_is_an_input_error():
    chans = {n: Channel() for n in range(1, MAX_CHANNELS + 1)}
    assert len(Visicorder(chans).channels) == 24
    chans[25] = Channel()
    with pytest.raises(InputError) as info:
        Visicorder(chans)
    assert info.value.field == "channels"


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Visicorder({0: Channel()}), "channels[0]"),
        (lambda: Visicorder({25: Channel()}), "channels[25]"),
        (lambda: Visicorder({1: "galvo"}), "channels[1]"),
        (lambda: Visicorder({1: Channel(zero_position=0.3)}), "channels[1].zero_position"),
        (lambda: Channel(zero_position=-0.01), "zero_position"),
        (lambda: Channel(trace_width=0.0), "trace_width"),
        (lambda: Channel(galvanometer="M1000"), "galvanometer"),
        (lambda: VisicorderParams(paper_speed=0.3), "paper_speed"),
        (lambda: VisicorderParams(timing_line_interval=0.05), "timing_line_interval"),
        (lambda: VisicorderParams(timing_line_phase=0.01), "timing_line_phase"),
        (lambda: VisicorderParams(paper_width=0.0), "paper_width"),
        (lambda: Visicorder({1: Channel()}, fidelity="fast"), "fidelity"),
        (lambda: Visicorder({1: Channel()}, galvanometer_fidelity="fast"), "galvanometer_fidelity"),
    ],
)
def test_bad_configuration_names_the_field(make, field):
    with pytest.raises(InputError) as info:
        make()
    assert info.value.field == field


def test_bad_record_inputs_name_the_field():
    v = _two_channel()
    t = np.arange(10) * 1e-3
    with pytest.raises(InputError) as info:
        v.record(t, {5: np.zeros(10)})
    assert info.value.field == "inputs[5]"
    with pytest.raises(InputError) as info:
        v.record(t, {1: np.zeros(11)})
    assert info.value.field == "inputs[1]"
    with pytest.raises(InputError) as info:
        v.record(t, {1: np.full(10, np.inf)})
    assert info.value.field == "inputs[1]"
    with pytest.raises(InputError) as info:
        v.record(t ** 2, {1: np.zeros(10)})
    assert info.value.field == "t"


def test_paper_speed_steps_are_selectable():
    for s in PAPER_SPEEDS:
        assert VisicorderParams(paper_speed=s).paper_speed == s
