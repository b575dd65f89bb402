"""speed-error study: a tiny scene runs and writes its diagram; the Pareto front and the knob
plumbing are right; bad input is refused."""

import numpy as np
import pandas as pd
import pytest

from virtual_lab.rig.rigfile import load_rig, parse_rig_text
from virtual_lab.studies import speed_error as SE

# four pulses, two recorded; a cheap reference (the default at 20 kHz, 96 points, every cycle simulated)
SCENE = SE.SCENE_PROTOCOL.replace("cycles=20 read=3,6,10,15,20 record=3,6,10,15,20", "cycles=4 read=2,4 record=2,4")
REF = {**SE.DEFAULTS, "internal_rate": 20_000.0, "specimen_points": 96, "cycle_jumping": "full"}
CHECK = {**SE.DEFAULTS, "specimen_points": 64}
KNOBS = {"internal_rate": (5_000.0, 10_000.0), "galvanometer": ("full", "static"), "cycle_jumping": ("auto", "full")}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("se") / "study"
    files = SE.run(out, executor="serial", knobs=KNOBS, repeats=1, protocol_text=SCENE, reference=REF,
                   reference_check=CHECK)
    return out, files


def test_tiny_run_writes_the_diagram(tiny):
    out, files = tiny
    assert files == ["speed_error.csv", "speed_error.png", "summary.md", "timings.md"]
    df = pd.read_csv(out / "speed_error.csv")
    # one point per setting that differs from the default
    rates = {f"internal_rate={r}" for r in KNOBS["internal_rate"] if r != SE.DEFAULTS["internal_rate"]}
    assert {"reference", "reference check", "default", "galvanometer=static", "cycle_jumping=full"} | rates \
        == set(df["point"])
    ref = df[df["point"] == "reference"].iloc[0]
    assert ref["error [-]"] == 0.0
    assert (df["wall time [s]"] > 0).all()
    text = (out / "summary.md").read_text()
    assert "on the front" in text.lower() or "not on the front" in text.lower()


def test_errors_follow_the_physics(tiny):
    df = pd.read_csv(tiny[0] / "speed_error.csv").set_index("point")
    # 40/100-Hz galvanometers under a 60-ms rise are not static: percent errors on the curve
    assert df.loc["galvanometer=static", "curve error [-]"] > 0.05
    # jumping shaken-down cycles is exact to the reduction (the contact state is periodic)
    assert df.loc["cycle_jumping=full", "modulus error [-]"] == pytest.approx(df.loc["default", "modulus error [-]"],
                                                                              rel=0.05, abs=1e-6)
    assert df.loc["default", "error [-]"] < 0.01


def test_pareto_front():
    t = np.array([1.0, 2.0, 3.0, 2.5, 1.0])
    e = np.array([1e-2, 1e-3, 1e-4, 1e-2, 2e-2])
    assert SE.pareto_front(t, e).tolist() == [True, True, True, False, False]


def test_margins_of_the_default():
    cand = pd.DataFrame({"point": ["a", "default", "b", "c"], "wall time [s]": [1.0, 2.0, 2.2, 4.0],
                         "e [-]": [3e-3, 1e-3, 5e-4, 1e-4]})
    mg = SE.margins(cand, "e [-]")
    # the only faster point has 3x the error; the fastest more accurate point takes 1.1x the time
    assert mg["error"] == pytest.approx(3.0) and mg["error_point"] == "a"
    assert mg["time"] == pytest.approx(1.1) and mg["time_point"] == "b"
    dominated = cand.assign(**{"wall time [s]": [1.0, 2.0, 1.9, 4.0]})
    assert SE.margins(dominated, "e [-]")["time"] < 1 and not SE.front_status(dominated, "e [-]")["on"]


def test_rig_spec_sets_the_knobs():
    """The knobs reach the rig through RigSpec.replace (no editing of the rig text): the spec of a
    point has the knob values, the reader ideal, every other component full, and reads back from
    its own text."""
    base = load_rig(SE.RIG_FILE)
    spec = SE.rig_spec_for(base, {**SE.DEFAULTS, "internal_rate": 5000.0, "specimen_points": 24,
                                  "hydraulic_solver": "radau", "galvanometer": "static"})
    assert spec.params["rig"].internal_rate == 5000.0 and spec.params["rig"].specimen_points == 24
    assert spec.params["rig"].hydraulic_solver == "radau"
    assert spec.fidelity["galvanometer"] == "static" and spec.fidelity["reader"] == "ideal"
    assert {v for k, v in spec.fidelity.items() if k not in ("galvanometer", "reader")} == {"full"}
    for table in ("balance.load", "balance.deflection"):  # the drift as the rig file has it, or off
        assert spec.params[table].drift_rms == base.params[table].drift_rms > 0
    off = SE.rig_spec_for(base, SE.DEFAULTS, drift=False)
    assert off.params["balance.load"].drift_rms == 0.0 == off.params["balance.deflection"].drift_rms
    assert parse_rig_text(spec.text) == spec  # the run file's rig text is the point's rig
    # the default point is the rig file itself, but for the reader
    default = SE.rig_spec_for(base, SE.DEFAULTS)
    assert default.params == base.params and default.fidelity == base.with_fidelity(reader="ideal").fidelity


def test_radau_rtol_knob_is_the_rig_files_hydraulic_rtol():
    """The radau_rtol knob is the rig spec's [rig] hydraulic_rtol, nothing patched."""
    from virtual_lab.hardware import hydraulics as H

    original = H.RamHydraulics.simulate
    spec = SE.rig_spec_for(load_rig(SE.RIG_FILE), {**SE.DEFAULTS, "hydraulic_solver": "radau", "radau_rtol": 1e-9})
    assert spec.params["rig"].hydraulic_rtol == 1e-9 and spec.params["rig"].hydraulic_solver == "radau"
    assert not hasattr(SE, "hydraulics_rtol")
    assert H.RamHydraulics.simulate is original


def test_defaults_are_the_rig_files():
    """The study's default point is the shipped rig file's setting of every rig knob."""
    spec = load_rig(SE.RIG_FILE)
    rig = spec.params["rig"]
    assert (rig.internal_rate, rig.specimen_points, rig.hydraulic_solver, rig.hydraulic_rtol) == (
        SE.DEFAULTS["internal_rate"], SE.DEFAULTS["specimen_points"], SE.DEFAULTS["hydraulic_solver"],
        SE.DEFAULTS["radau_rtol"])
    assert spec.fidelity["galvanometer"] == SE.DEFAULTS["galvanometer"]


def test_dem_knobs_place_the_default_on_the_front(tmp_path):
    """The DEM part, reduced: the default tolerance (1e-4) against 1e-3 and a 1e-6 reference on
    the 32-sphere packing.  The looser tolerance must be farther from the reference (the servo
    lets a stress error of its tolerance through, and the strains follow it)."""
    pytest.importorskip("lammps")
    from virtual_lab.studies import speed_error_dem as SED

    out = tmp_path / "dem"
    files = SED.run(out, executor="processes", workers=2, knobs={"tolerance": (1e-3,)},
                    reference={"particles": 32, "tolerance": 1e-6})  # three runs on the two cores
    assert files == ["dem_speed_error.csv", "dem_speed_error.png", "summary.md"]
    df = pd.read_csv(out / "dem_speed_error.csv").set_index("point")
    assert set(df.index) == {"reference", "default", "tolerance=0.001"}
    assert df.loc["reference", "error [-]"] == 0.0
    assert df.loc["tolerance=0.001", "error [-]"] > df.loc["default", "error [-]"] > 0
    assert bool(df.loc["default", "pareto (cpu)"])
    assert SED.DEFAULTS == {"particles": 32, "tolerance": 1e-4}
