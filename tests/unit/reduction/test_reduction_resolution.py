"""Reading resolution: the grid a trace was read to, what it can do to a cycle, the flag.

The bound (``cycle.resolution_bound``, docs/reduction.md step 11) rests on uniform
quantisation: a reading is within ±q/2 of the trace, a difference of two readings within ±q
(Doebelin, *Measurement Systems*, 4th ed. 1990, ch. 3).  It is checked here against an
independent method: the same cycle reduced from its exact traces and from the traces rounded to
a grid of step q, for every placement of the grid (the offset of the reading's zero line), so
that the errors visit the corners the bound adds up.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from reduction_rig_builders import PSI, budget_fidelity, rig_text, run_rig

from virtual_lab.errors import InputError
from virtual_lab.records import write_record
from virtual_lab.reduction import CellCalibration, CellCompliance, ReductionConfig, compare_with_truth, reduce_record
from virtual_lab.cli import reduction as cli
from virtual_lab.reduction import signals
from virtual_lab.reduction.cycle import reduce_cycle
from virtual_lab.reduction.cycle_state import ChannelCal
from virtual_lab.reduction.resolution import resolution_bound

INCH = 0.0254
Q = 0.01 * INCH  # the 1966 reading resolution [m of paper]
RIGS = Path(__file__).resolve().parents[3] / "rigs"


# --------------------------------------------------------------------------- the reading grid
def test_reading_step_finds_the_grid_of_a_read_trace():
    rng = np.random.default_rng(5)
    x = 0.0254 + Q * rng.integers(-40, 400, 300)  # readings on a grid with an offset zero line
    assert signals.reading_step(x) == pytest.approx(Q, rel=1e-9)
    x[[3, 70]] = np.nan  # unreadable samples are skipped
    assert signals.reading_step(x) == pytest.approx(Q, rel=1e-9)
    # a short trace that skips every other level looks read to 2q; pooled with the channel's
    # other traces (each on its own zero line) the step is q again
    coarse = 0.03 + Q * np.array([0, 0, 2, 4, 6, 8, 6, 2, 0, 0])
    assert signals.reading_step(coarse) == pytest.approx(2 * Q, rel=1e-9)
    assert signals.reading_step([coarse, 0.0317 + Q * np.array([0, 1, 2, 3, 3, 1])]) == pytest.approx(Q, rel=1e-9)
    # one mistyped reading off the grid does not hide the grid of a long trace
    x[10] += 0.37 * Q
    assert signals.reading_step(x) == pytest.approx(Q, rel=1e-9)


def test_reading_step_of_a_continuous_trace_is_zero():
    rng = np.random.default_rng(6)
    assert signals.reading_step(0.03 + 1e-3 * rng.standard_normal(400)) == 0.0
    assert signals.reading_step(np.full(50, 0.03)) == 0.0  # one level: no step to see
    assert signals.reading_step(np.array([0.03, 0.03 + Q, 0.03 + 2.5 * Q])) == 0.0  # off the grid


# --------------------------------------------------------------------------- compliance slope
@pytest.mark.parametrize("comp", [
    CellCompliance.linear(1.2e-8),
    CellCompliance.seating_law(1e-8, 25.4e-6, 200.0),
    CellCompliance.table([0, 100, 300, 800], [0, 3e-6, 6e-6, 1.1e-5]),
])
def test_compliance_slope_is_the_derivative_of_the_law(comp):
    """Central difference with h = 1e-3 N: truncation ~h^2 δ''' ~1e-17 m/N, far below 1e-6 relative."""
    F = np.array([5.0, 50.0, 150.0, 420.0, 1000.0])
    h = 1e-3
    fd = (comp.deflection_at(F + h) - comp.deflection_at(F - h)) / (2 * h)
    np.testing.assert_allclose(comp.slope_at(F), fd, rtol=1e-6)


# --------------------------------------------------------------------------- a hand-made cycle
SL, SD = 8.0e-6, 734.0  # sensitivities of the 1966 rig [m of paper per N, per m]
ZL, ZD = 0.0254, 0.1016
H, A = 0.3048, 0.0182
SEAT = CellCompliance.seating_law(1e-8, 25.4e-6, 200.0, source="test")


def hand_cycle(F_rest=50.0, dF=350.0, k_specimen=5.0e7):
    """One 1-s cycle at 100 Hz: a 0.1-s haversine force pulse on a linear specimen seen through a
    seating cell (the low-stress AASHTO case: the cell takes ~70 % of the head movement)."""
    t = np.arange(100) * 0.01
    hav = np.where((t >= 0.1) & (t <= 0.2), 0.5 * (1 - np.cos(2 * np.pi * (t - 0.1) / 0.1)), 0.0)
    F = F_rest + dF * hav
    head = (F - F_rest) / k_specimen + SEAT.correction(F, F_rest)
    return t, ZL + SL * F, ZD + SD * head


def reduce_hand(t, xL, xD, cell=None, step=None, **cfg):
    """Reduce the hand-made cycle; ``step`` is the channels' reading step (None: found from the
    cycle's own traces), as the pipeline finds it from all a record's traces."""
    config = ReductionConfig(shunt="ignore", **cfg)
    out = reduce_cycle(t, xL, xD, load=ChannelCal("load", SL, ZL, None, resolution=step),
                       deflection=ChannelCal("deflection", SD, ZD, None, resolution=step),
                       sigma3=20e3, cell=cell or CellCalibration.none(), compliance=SEAT, area=A, strain_height=H,
                       config=config)
    assert out.reduced, out.flags
    return out


def read(x, q, offset):
    """Read a trace to step q with the reading grid shifted by ``offset`` (0 <= offset < q)."""
    return q * np.rint((x + offset) / q) - offset


def test_exact_traces_give_the_specimen_modulus_and_zero_bound():
    t, xL, xD = hand_cycle()
    out = reduce_hand(t, xL, xD)
    # M_r = (ΔF/A) / (ΔF/(k H)) = k H / A exactly: q and ε peak at the same sample
    assert out.values["resilient modulus [Pa]"] == pytest.approx(5.0e7 * H / A, rel=1e-12)
    assert out.values["resilient modulus resolution [-]"] == 0.0
    assert not [f for f in out.flags if f.startswith("low_resolution")]


def test_quantised_errors_stay_within_the_bound_and_reach_half_of_it():
    """Over a 12 x 12 grid of offsets of the two readings' zero lines, the modulus error never
    exceeds the bound; and it reaches at least half of it: a difference of two readings of a
    height (m + φ) q errs by −φ q or (1 − φ) q depending on the offset, so some offset gives at
    least q/2 on each difference (docstring), i.e. half the bound to first order."""
    t, xL, xD = hand_cycle()
    exact = reduce_hand(t, xL, xD).values["resilient modulus [Pa]"]
    errors, bounds = [], []
    for uL in np.arange(12) / 12 * Q:
        for uD in np.arange(12) / 12 * Q:
            v = reduce_hand(t, read(xL, Q, uL), read(xD, Q, uD), step=Q).values
            errors.append(abs(v["resilient modulus [Pa]"] / exact - 1))
            bounds.append(v["resilient modulus resolution [-]"])
    errors, bounds = np.array(errors), np.array(bounds)
    assert np.all(errors <= bounds), (errors.max(), bounds[np.argmax(errors - bounds)])
    assert errors.max() >= 0.5 * bounds.min()
    # the cell takes most of the head movement here: the strain term dominates the bound
    assert 0.2 < bounds.min() < 1.0


def test_friction_read_from_a_quantised_velocity_is_in_the_bound():
    """With the velocity friction model (Eq S1) a quantised head trace gives spurious velocities
    q_D/(s_D Δt) = 35 µm/s, beyond the 10-µm/s band: the friction estimate can swing by F_c."""
    t, xL, xD = hand_cycle()
    cell = CellCalibration(friction=2.0, friction_velocity_band=1e-5)
    exact = reduce_hand(t, xL, xD, cell=cell, friction_model="branch").values["resilient modulus [Pa]"]
    worst = 0.0
    for uL in np.arange(6) / 6 * Q:
        for uD in np.arange(6) / 6 * Q:
            v = reduce_hand(t, read(xL, Q, uL), read(xD, Q, uD), cell=cell, step=Q).values
            err = abs(v["resilient modulus [Pa]"] / exact - 1)
            assert err <= v["resilient modulus resolution [-]"]
            worst = max(worst, err)
    b = resolution_bound(load_step=Q, deflection_step=Q, load_sensitivity=SL, deflection_sensitivity=SD,
                         force_peak=400.0, force_rest=50.0, compliance=SEAT, strain_height=H,
                         resilient_strain=350.0 / 5e7 / H, friction=2.0, friction_band=1e-5, dt=0.01)
    assert b.force == pytest.approx(Q / SL + 2.0, rel=1e-12)  # one load step + the whole F_c


def test_low_resolution_flag_names_the_channel_and_the_steps():
    t, xL, xD = hand_cycle()
    out = reduce_hand(t, read(xL, Q, 0.3 * Q), read(xD, Q, 0.6 * Q))
    flags = [f for f in out.flags if f.startswith("low_resolution")]
    assert len(flags) == 1
    # the strain term (compliance-amplified) dominates: the flag names the deflection channel
    assert flags[0].startswith("low_resolution:deflection:") and "reading steps" in flags[0]
    assert out.values["load pulse steps [-]"] == pytest.approx(350 * SL / Q, abs=1.0)
    # a tolerance above the bound: no flag; resolution declared 0: readings taken as exact
    loose = reduce_hand(t, read(xL, Q, 0.3 * Q), read(xD, Q, 0.6 * Q), resolution_tolerance=5.0)
    assert not [f for f in loose.flags if f.startswith("low_resolution")]
    exact = reduce_hand(t, read(xL, Q, 0.3 * Q), read(xD, Q, 0.6 * Q), reading_resolution=0.0)
    assert exact.values["resilient modulus resolution [-]"] == 0.0
    # a declared step overrides the one found: ten times finer, a bound about ten times smaller
    fine = reduce_hand(t, read(xL, Q, 0.3 * Q), read(xD, Q, 0.6 * Q), reading_resolution={"load": Q / 10,
                                                                                          "deflection": Q / 10})
    assert fine.values["resilient modulus resolution [-]"] < 0.15 * out.values["resilient modulus resolution [-]"]


@pytest.mark.parametrize("value", [-1e-4, math.nan, 0.5, "0.01"])
def test_bad_reading_resolution_is_refused(value):
    with pytest.raises(InputError, match="reading_resolution"):
        ReductionConfig(reading_resolution=value)
    with pytest.raises(InputError, match="reading_resolution.load"):
        ReductionConfig(reading_resolution={"load": value})


def test_bad_resolution_tolerance_is_refused():
    with pytest.raises(InputError, match="resolution_tolerance"):
        ReductionConfig(resolution_tolerance=0.0)


# --------------------------------------------------------------------------- through the rig
def test_rig_reader_errors_stay_within_the_bound_at_low_stress():
    """tti-1966 with only the reader on (scatter off: the bound is for the resolution), σ3 = 3 psi,
    the AASHTO sequence-1 deviators: every cycle's modulus error against the truth within its bound."""
    text = rig_text(str(RIGS / "tti-1966.toml"), budget_fidelity(reader="full"), **{"reader.error_sigma": "0.0"})
    rec, rig = run_rig(text, [3 * PSI, 6 * PSI, 9 * PSI], sigma3=3 * PSI)
    red = reduce_record(rec)
    cmp = compare_with_truth(rec, red)
    err = cmp.cycles["relative error resilient modulus [Pa]"].abs().to_numpy()
    bound = red.cycles["resilient modulus resolution [-]"].to_numpy()
    assert np.all(bound > 0)
    assert np.all(err <= bound), (err, bound)
    # the step found from the record's traces is the reader's (pooled over the cycles)
    assert red.cycles["load reading step [m]"].to_numpy() == pytest.approx(Q, rel=1e-9)
    assert red.cycles["deflection reading step [m]"].to_numpy() == pytest.approx(Q, rel=1e-9)


# --------------------------------------------------------------------------- command line
def test_cli_reading_resolution_with_units(tmp_path, capsys):
    text = rig_text(str(RIGS / "tti-1966.toml"), budget_fidelity(reader="full"), **{"reader.error_sigma": "0.0"})
    rec, _ = run_rig(text, [3 * PSI], sigma3=3 * PSI)
    path = write_record(rec, tmp_path / "r.h5")
    assert cli.main([str(path), "--format", "json", "--reading-resolution", "0.254 mm"]) == 0
    c = json.loads(capsys.readouterr().out)["cycles"][0]
    assert c["load_reading_step"] == pytest.approx(Q, rel=1e-12)
    assert any(f.startswith("low_resolution") for f in c["flags"])
    assert cli.main([str(path), "--format", "json", "--resolution-tolerance", "10"]) == 0
    c = json.loads(capsys.readouterr().out)["cycles"][0]
    assert not any(f.startswith("low_resolution") for f in c["flags"])
    for bad in ("0.01", "0.01 furlong", "x in"):
        assert cli.main([str(path), "--reading-resolution", bad]) == 2
        assert "--reading-resolution" in capsys.readouterr().err
