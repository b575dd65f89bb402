"""The typed rig specification (virtual_lab.rig.rigfile.RigSpec): replace a value as the rig file
would set it, write the spec back as a rig file, refuse what the file refuses."""

import numpy as np
import pytest
from rig_testing import IDEAL, PSI, TTI

from virtual_lab.errors import InputError
from virtual_lab.rig.rigfile import load_rig, parse_rig_text


@pytest.mark.parametrize("path", [TTI, IDEAL], ids=["tti-1966", "ideal"])
def test_to_text_reads_back_to_an_equal_spec(path, tmp_path):
    spec = load_rig(path)
    text = spec.to_text()
    again = parse_rig_text(text, "again.toml")
    assert again == spec  # every value bit for bit, every source, every version
    assert again.params["hydraulics"].regulator_pressure == spec.params["hydraulics"].regulator_pressure
    assert spec.text == path.read_text(encoding="utf-8")  # a spec as read keeps its file's text
    (tmp_path / "written.toml").write_text(text, encoding="utf-8")
    assert load_rig(tmp_path / "written.toml") == spec


def test_replace_returns_a_validated_copy():
    spec = load_rig(TTI)
    faster = spec.replace("rig.internal_rate", 5000.0)
    assert faster.params["rig"].internal_rate == 5000.0
    assert spec.params["rig"].internal_rate == 2000.0  # the spec itself is unchanged
    assert faster.params["hydraulics"] is spec.params["hydraulics"]  # other tables shared, not rebuilt
    assert faster != spec and "RigSpec.replace" in faster.sources["rig.internal_rate"]
    # its text is the changed spec's, which reads back equal
    assert parse_rig_text(faster.text) == faster and "5000.0" in faster.text
    # nested tables, integers, names, a numpy scalar, an optional parameter, a version
    s = (spec.replace("balance.deflection.drift_rms", 0.0).replace("rig.specimen_points", np.int64(24))
         .replace("rig.hydraulic_solver", "radau").replace("cell.friction_force", np.float64(1.5))
         .replace("reader.pitch", 2.54e-4).replace("fidelity.galvanometer", "static"))
    assert s.params["balance.deflection"].drift_rms == 0.0 < s.params["balance.load"].drift_rms
    assert s.params["rig"].specimen_points == 24 and type(s.params["rig"].specimen_points) is int
    assert s.params["rig"].hydraulic_solver == "radau" and s.params["cell"].friction_force == 1.5
    assert s.params["reader"].pitch == 2.54e-4 and s.fidelity["galvanometer"] == "static"
    assert parse_rig_text(s.to_text()) == s
    many = spec.replace_values({"rig.specimen_points": 24, "rig.hydraulic_solver": "radau",
                                "fidelity.galvanometer": "static"})
    assert many.params["rig"] == s.params["rig"].__class__(**{**vars(spec.params["rig"]), "specimen_points": 24,
                                                             "hydraulic_solver": "radau"})
    assert many.fidelity == s.fidelity


@pytest.mark.parametrize("key, value, field, part", [
    ("rig.warp_factor", 9.0, "rig.warp_factor", "rig.internal_rate"),
    ("pump.speed", 3.0, "pump.speed", "hydraulics"),
    ("internal_rate", 5000.0, "key", "table.field"),
    ("rig.internal_rate", 50.0, "rig.internal_rate", "[100.0, 1000000.0] Hz"),
    ("rig.internal_rate", float("nan"), "rig.internal_rate.value", "a finite number"),
    ("rig.internal_rate", "fast", "rig.internal_rate.value", "a number"),
    ("rig.specimen_points", 24.5, "rig.specimen_points.value", "an integer"),
    ("rig.hydraulic_solver", "euler", "rig.hydraulic_solver", "trapezoid"),
    ("hydraulics.regulator_pressure", -5 * PSI, "hydraulics.regulator_pressure", "[0.0, 100000000.0] Pa"),
    ("cell.bedding_compliance", 5e-8, "cell.bedding_compliance", "frame_compliance"),
    ("load_cell.temperature_compensated", 1.0, "load_cell.temperature_compensated", "True or False"),
    ("fidelity.galvanometer", "quick", "fidelity.galvanometer", "full, static, ideal"),
    ("fidelity.pump", "full", "fidelity.pump", "a component among"),
])
def test_replace_refuses_what_the_rig_file_refuses(key, value, field, part):
    with pytest.raises(InputError) as info:
        load_rig(TTI).replace(key, value)
    assert info.value.field == field
    assert part in str(info.value)
