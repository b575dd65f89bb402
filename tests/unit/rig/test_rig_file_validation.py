"""Rig-file validation (virtual_lab.rig.rigfile): every fault is an InputError naming the dotted
key path, the value and what is allowed (docs/conventions.md "Errors").

Each case takes the text of rigs/tti-1966.toml and breaks one thing in it.
"""

import re

import pytest
from rig_testing import IDEAL, PSI, tti_text

from virtual_lab.errors import InputError
from virtual_lab.hardware.registry import COMPONENTS
from virtual_lab.rig.rigfile import SCHEMA, load_rig, parse_rig_text

REGULATOR = ('regulator_pressure = { value = 500, unit = "psi", source = "assumed: regulator setting giving '
             '~1000 lb on a 2-in ram (Ch IV: adjustable regulator per station)" }')
PISTON = 'piston_diameter = { value = 1.0, unit = "in"'
RATE = re.search(r'^internal_rate = \{ value = [^,]+, unit = "Hz"', tti_text(), re.M).group(0)
POINTS = re.search(r'^specimen_points = \{ value = [^,]+,', tti_text(), re.M).group(0)
RTOL = re.search(r'^hydraulic_rtol = \{ value = [^}]+\}', tti_text(), re.M).group(0)


def broken(old: str, new: str) -> str:
    text = tti_text()
    assert text.count(old) == 1, f"rigs/tti-1966.toml changed: {old!r} not found once"
    return text.replace(old, new)


def drop_table(name: str) -> str:
    """The text without the table [name] (up to the next table header)."""
    text = tti_text()
    head = f"[{name}]\n"
    assert text.count(head) == 1
    before, after = text.split(head)
    rest = after[after.index("\n["):] if "\n[" in after else "\n"
    return before + rest.lstrip("\n")


def error_of(text: str) -> InputError:
    with pytest.raises(InputError) as info:
        parse_rig_text(text, "tti-1966.toml")
    return info.value


def test_the_shipped_rig_files_are_valid():
    spec = parse_rig_text(tti_text(), "tti-1966.toml")
    assert set(spec.params) == set(SCHEMA)
    assert spec.fidelity == {k: "full" for k in COMPONENTS}
    assert spec.params["hydraulics"].regulator_pressure == pytest.approx(500 * PSI, rel=1e-12)
    assert spec.params["cell"].piston_diameter == pytest.approx(0.0254, rel=1e-12)
    assert spec.text == tti_text()
    assert spec.params["rig"].hydraulic_rtol == 1e-6
    ideal = load_rig(IDEAL)
    assert set(ideal.fidelity.values()) == {"ideal"}
    assert ideal.params["rig"].hydraulic_rtol == 1e-6


CASES = [
    # (id, broken text, field, texts the message must hold)
    ("unknown key",
     broken("[hydraulics]\n", '[hydraulics]\npump_speed = { value = 3, unit = "rpm", source = "assumed" }\n'),
     "hydraulics.pump_speed", ["pump_speed = 3", "regulator_pressure", "ram_area"]),
    ("unknown table",
     tti_text() + '\n[pump]\nspeed = { value = 3, unit = "rpm", source = "assumed" }\n',
     "pump", ["pump", "hydraulics", "galvanometer.load"]),
    ("missing value",
     broken(REGULATOR, 'regulator_pressure = { unit = "psi", source = "assumed" }'),
     "hydraulics.regulator_pressure", ["'unit': 'psi'", "a value (missing)"]),
    ("missing source",
     broken(REGULATOR, 'regulator_pressure = { value = 500, unit = "psi" }'),
     "hydraulics.regulator_pressure.source", ["None", "a non-empty source"]),
    ("empty source",
     broken(REGULATOR, 'regulator_pressure = { value = 500, unit = "psi", source = "  " }'),
     "hydraulics.regulator_pressure.source", ["'  '", "a non-empty source"]),
    ("psi for a length",
     broken(PISTON, 'piston_diameter = { value = 1.0, unit = "psi"'),
     "cell.piston_diameter.unit", ["'psi'", "convertible to 'm'"]),
    ("length for a pressure",
     broken(REGULATOR, 'regulator_pressure = { value = 500, unit = "in", source = "assumed" }'),
     "hydraulics.regulator_pressure.unit", ["'in'", "convertible to 'Pa'"]),
    ("number without a unit",
     broken(REGULATOR, 'regulator_pressure = { value = 500, source = "assumed" }'),
     "hydraulics.regulator_pressure.unit", ["None", "convertible to 'Pa'"]),
    ("out of range (rig)",
     broken(RATE, 'internal_rate = { value = 50, unit = "Hz"'),
     "rig.internal_rate", ["'50 Hz'", "[100.0, 1000000.0] Hz"]),
    ("out of range (Radau rtol)",
     broken(RTOL, 'hydraulic_rtol = { value = 0.1, unit = "", source = "assumed" }'),
     "rig.hydraulic_rtol", ["'0.1'", "[1e-13, 0.01]", "dimensionless"]),
    ("zero Radau rtol",
     broken(RTOL, 'hydraulic_rtol = { value = 0.0, unit = "", source = "assumed" }'),
     "rig.hydraulic_rtol", ["'0.0'", "[1e-13, 0.01]"]),
    ("Radau rtol with a unit",
     broken(RTOL, 'hydraulic_rtol = { value = 1e-6, unit = "s", source = "assumed" }'),
     "rig.hydraulic_rtol.unit", ["'s'", "convertible to 'dimensionless'"]),
    ("Radau rtol as a name",
     broken(RTOL, 'hydraulic_rtol = { value = "tight", source = "assumed" }'),
     "rig.hydraulic_rtol.value", ["'tight'", "a number"]),
    ("missing Radau rtol", broken(RTOL + "\n", ""),
     "rig.hydraulic_rtol", ["None", "every parameter of the rig is given"]),
    ("non-finite value",
     broken(REGULATOR, 'regulator_pressure = { value = nan, unit = "psi", source = "assumed" }'),
     "hydraulics.regulator_pressure.value", ["nan", "a finite number"]),
    ("missing table", drop_table("burette"), "burette", ["None", "a table"]),
    ("missing parameter", broken(REGULATOR + "\n", ""),
     "hydraulics.regulator_pressure", ["None", "every parameter of the rig is given"]),
    ("bad fidelity",
     broken('[fidelity]\ngalvanometer = "full"', '[fidelity]\ngalvanometer = "fast"'),
     "fidelity.galvanometer", ["'fast'", "full, static, ideal"]),
]


@pytest.mark.parametrize("text, field, parts", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_broken_rig_file(text, field, parts):
    err = error_of(text)
    assert err.field == field
    message = str(err)
    assert message.startswith(f"{field} = ")
    for part in parts:
        assert part in message


def test_out_of_range_value_is_named_in_si_with_its_range():
    """The value is shown as written (-5 psi); the range is the parameter's SI range [0, 1e8] Pa."""
    err = error_of(broken(REGULATOR, 'regulator_pressure = { value = -5, unit = "psi", source = "assumed" }'))
    assert err.field == "hydraulics.regulator_pressure"
    assert err.value == "-5 psi"
    assert "'-5 psi'" in str(err)
    assert "[0.0, 100000000.0] Pa" in str(err)


def test_fidelity_override_is_validated():
    spec = parse_rig_text(tti_text(), "tti-1966.toml")
    assert spec.with_fidelity(galvanometer="static").fidelity["galvanometer"] == "static"
    assert spec.fidelity["galvanometer"] == "full"  # a copy: the spec itself is unchanged
    with pytest.raises(InputError) as info:
        spec.with_fidelity(galvanometer="quick")
    assert info.value.field == "fidelity.galvanometer"
    with pytest.raises(InputError) as info:
        spec.with_fidelity(pump="full")
    assert info.value.field == "fidelity.pump"


def test_unreadable_rig_file_names_the_option(tmp_path):
    with pytest.raises(InputError) as info:
        load_rig(tmp_path / "missing.toml")
    assert info.value.field == "--rig"


# ----------------------------------------------------------------------------- fixed bugs (regression tests)
def test_boolean_for_a_number_is_refused():
    text = broken('ram_area = { value = 3.1416, unit = "in**2"', 'ram_area = { value = true')
    err = error_of(text)
    assert err.field.startswith("hydraulics.ram_area")


def test_non_integer_for_an_integer_is_refused():
    text = broken(POINTS, 'specimen_points = { value = 48.5,')
    err = error_of(text)
    assert err.field.startswith("rig.specimen_points")


@pytest.mark.parametrize("stray, byte", [("# Latin-1 caf\xe9\n".encode("latin-1"), "0xe9"), (b"# \xff\n", "0xff"),
                                         (b"# a NUL \x00 byte\n", "0x00")])
def test_a_stray_byte_is_named_with_its_line(tmp_path, stray, byte):
    """Issue 13 item 8: a byte that is not UTF-8 (or a NUL) in a comment is an InputError naming
    file:line and the byte, not a UnicodeDecodeError traceback."""
    text = tti_text().encode("utf-8")
    path = tmp_path / "stray.toml"
    path.write_bytes(text + stray)
    with pytest.raises(InputError) as info:
        load_rig(path)
    line = text.count(b"\n") + 1
    assert info.value.field == f"{path}:{line}"
    assert byte in str(info.value) and "\n" not in str(info.value)
