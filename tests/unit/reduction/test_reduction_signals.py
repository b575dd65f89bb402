"""Rest level, pulse and shunt-step detection on hand-made traces (closed forms)."""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.reduction import signals

T = np.arange(200) * 0.01  # a 2-s window read at 0.01-s timing lines


def trapezoid(t, start=0.1, rise=0.03, hold=0.14, fall=0.03):
    return np.clip((t - start) / rise, 0, 1) - np.clip((t - start - rise - hold) / fall, 0, 1)


def test_robust_noise_of_gaussian_scatter_and_of_a_flat_trace():
    rng = np.random.default_rng(1)
    x = 0.5 + rng.normal(0, 1e-3, 20000)
    assert signals.robust_noise(x) == pytest.approx(1e-3, rel=0.03)
    assert signals.robust_noise(np.full(50, 3.0)) == 0.0
    # a few pulse edges do not move it
    y = x.copy()
    y[5000:5200] += 1.0
    assert signals.robust_noise(y) == pytest.approx(1e-3, rel=0.03)


def test_runs_and_merging():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    s, e = signals.runs(m)
    assert s.tolist() == [1, 5, 7] and e.tolist() == [3, 6, 10]
    s2, e2 = signals.merge_runs(s, e, gap=1)
    assert s2.tolist() == [1, 5] and e2.tolist() == [3, 10]


def test_trapezoid_pulse_foot_peak_end():
    """Rise 0.10→0.13 s, hold to 0.27 s, fall to 0.30 s: foot at 0.10, end at 0.30, peak on the hold."""
    x = 0.0254 + 0.02 * trapezoid(T)
    p = signals.detect_pulse(x)
    assert T[p.foot] == pytest.approx(0.10)
    assert T[p.end] == pytest.approx(0.30)
    assert 0.13 - 1e-9 <= T[p.peak] <= 0.27 + 1e-9
    assert p.baseline == pytest.approx(0.0254)
    assert p.height == pytest.approx(0.02)
    assert p.others == () and p.shunt is None


def test_pulse_is_found_wherever_it_starts():
    for start in (0.05, 0.237, 0.9):
        p = signals.detect_pulse(trapezoid(T, start))
        assert T[p.foot] == pytest.approx(np.floor(start / 0.01 + 1e-9) * 0.01)


def test_shunt_step_larger_than_the_pulse_is_told_apart_by_its_calibrated_height():
    shunt = 0.0566
    x = 0.0254 + 0.02 * trapezoid(T) + np.where((T >= 0.7) & (T < 0.8), shunt, 0.0)
    p = signals.detect_pulse(x, expected_step=shunt)
    assert T[p.foot] == pytest.approx(0.10)
    assert p.shunt is not None and T[p.shunt[0]] == pytest.approx(0.70)
    # without the calibration, the larger-area excursion (the 0.1 s shunt step) would win:
    # the calibrated step height is what tells them apart
    q = signals.detect_pulse(x)
    assert T[q.foot] == pytest.approx(0.69)


def test_pulse_with_the_height_of_the_shunt_step_is_still_found():
    shunt = 0.02
    x = 0.02 * trapezoid(T) + np.where((T >= 0.7) & (T < 0.8), shunt, 0.0)
    p = signals.detect_pulse(x, expected_step=shunt)
    assert T[p.foot] == pytest.approx(0.10)  # the larger excursion
    assert p.ambiguous and p.shunt is not None and T[p.shunt[0]] == pytest.approx(0.70)


def test_noisy_quantised_trace():
    rng = np.random.default_rng(2)
    q = 0.000254
    x = 0.0254 + 0.02 * trapezoid(T) + rng.normal(0, 0.0000762, T.size)
    x = 0.0254 + q * np.round((x - 0.0254) / q)
    p = signals.detect_pulse(x)
    assert abs(T[p.foot] - 0.10) <= 0.011 and abs(T[p.end] - 0.30) <= 0.011


@pytest.mark.parametrize("trace, why", [
    (np.full(200, 0.03), "never rises"),
    (0.03 - 0.01 * trapezoid(T), "reversed polarity"),
    (0.03 + 0.01 * trapezoid(T, start=-0.05), "first sample"),
    (0.03 + 0.01 * np.clip((T - 1.9) / 0.03, 0, 1), "last sample"),
    (np.full(3, 0.03), "readable samples"),
])
def test_no_pulse_says_why(trace, why):
    with pytest.raises(signals.PulseNotFound, match=why):
        signals.detect_pulse(trace)


def test_only_the_shunt_step_is_no_pulse():
    x = np.where((T >= 0.7) & (T < 0.8), 0.05, 0.0)
    with pytest.raises(signals.PulseNotFound, match="shunt"):
        signals.detect_pulse(x, expected_step=0.05)


def test_unreadable_samples_in_the_pulse():
    x = trapezoid(T)
    x[15] = np.nan
    with pytest.raises(signals.PulseNotFound, match="unreadable"):
        signals.detect_pulse(x)
    y = trapezoid(T)
    y[150] = np.nan  # at rest: ignored
    assert T[signals.detect_pulse(y).foot] == pytest.approx(0.10)


def test_search_window_restricts_the_pulse():
    x = trapezoid(T, 0.1) + 0.5 * trapezoid(T, 1.2)
    p = signals.detect_pulse(x, search=T > 1.0)
    assert T[p.foot] == pytest.approx(1.2)


def test_detect_step_measures_height_and_ratio():
    base = 0.1016 + np.where(T > 0.4, 1e-4, 0.0)  # a permanent offset after the pulse
    x = base + np.where((T >= 0.7) & (T < 0.8), 0.017 * 1.003, 0.0)
    allowed = T > 0.35
    st = signals.detect_step(x, 0.017, allowed, settle=2)
    assert st.step == pytest.approx(0.017 * 1.003, rel=1e-12)
    assert st.ratio == pytest.approx(1.003, rel=1e-12)
    assert (T[st.start], T[st.stop]) == pytest.approx((0.70, 0.80))
    assert signals.detect_step(x, 0.05, allowed) is None  # nothing near 0.05


def test_quiet_mask_widens_ranges():
    q = signals.quiet_mask(10, [(3, 5)], settle=2)
    assert q.tolist() == [True, True, False, False, False, False, False, True, True, True]


def test_small_pulse_next_to_a_large_shunt_step_in_a_quantised_trace():
    # AASHTO sequence 1 on the 1966 rig: a 0.11-in load pulse, a 2.23-in shunt step, readings to
    # 0.01 in with one-step blips at rest. The blips must not merge into the step (which would
    # hide it and make it the "pulse"): regression of a bug found on aashto_t307_base.
    from virtual_lab.reduction.signals import detect_pulse

    q = 0.01
    x = np.zeros(100)
    x[10:21] = np.r_[0.02, 0.05, 0.08, 0.10, 0.11, 0.11, 0.10, 0.08, 0.05, 0.02, 0.01]
    x[[42, 44, 46, 49, 50]] = q  # reading blips at rest
    x[53:70] = 2.23
    p = detect_pulse(x, expected_step=2.2267)
    assert 8 <= p.foot <= 11 and 12 <= p.peak <= 16 and p.end <= 22
    assert p.shunt is not None and p.shunt[0] >= 50
