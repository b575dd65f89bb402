"""Digitised records: CSV traces + TOML calibration sheet -> Record (SI) -> the same files again."""

from __future__ import annotations

import csv
import textwrap

import numpy as np
import pytest
from records_builders import make_record

from virtual_lab.errors import InputError
from virtual_lab.records import (
    FLAG_BAD_DATA, FLAG_MISSING_CHANNEL, DigitisedFiles, Reading, Specimen, export_digitised, import_digitised,
    read_calibration_sheet, read_record, write_record,
)

IN = 0.0254
LBF = 4.4482216152605

SHEET = textwrap.dedent("""\
    # calibration sheet, test 14, 2 May 1966
    format = "virtual_lab.calibration_sheet"
    format_version = 1

    [record]
    title = "Test 14, crushed limestone, sigma3 = 30 psi"
    "confining pressure [psi]" = 30

    [specimen]
    "height [in]" = 8.0
    "diameter [in]" = 4.0
    "dry mass [lb]" = 7.25
    description = "crushed limestone, modified AASHO"

    [channels.load]
    quantity = "force"
    "sensitivity [in/lb]" = 0.0125
    "zero offset [in]" = 0.1
    "shunt value [lb]" = 40.0
    "shunt step [in]" = 0.5
    "excitation [V]" = 6.0
    galvanometer = "CEC 7-315"
    "galvanometer natural frequency [Hz]" = 100
    "galvanometer damping [-]" = 0.64

    [channels.deflection]
    quantity = "displacement"
    "sensitivity [in/in]" = 25.0
    "zero_offset [in]" = -0.2
    "shunt value [in]" = 0.01
    "shunt step [in]" = 0.25
    """)

TRACES = textwrap.dedent("""\
    cycle,repetition,time_s,load_in,deflection_in
    1,325,0.000,0.1,-0.2
    1,325,0.005,0.612,-0.1875
    1,325,0.010,1.2345,-0.1
    1,325,0.015,0.733,-0.155
    2,650,0.000,0.1,-0.2
    2,650,0.005,,-0.19
    2,650,0.010,1.25,-0.0925
    3,1300,0.000,0.1,
    3,1300,0.005,0.7,
    """)

TIMING = "cycle,timing_line_s\n1,0.0\n1,0.01\n2,0.0\n2,0.01\n"
READINGS = "repetition,label,burette_water_cm3,burette_air_cm3,dial_height_in\n1,,12.5,1.5,8.0\n325,first record,13.25,,7.9875\n"


@pytest.fixture
def files(tmp_path):
    (tmp_path / "sheet.toml").write_text(SHEET)
    (tmp_path / "traces.csv").write_text(TRACES)
    (tmp_path / "timing.csv").write_text(TIMING)
    (tmp_path / "readings.csv").write_text(READINGS)
    return DigitisedFiles(traces=[tmp_path / "traces.csv"], sheet=tmp_path / "sheet.toml",
                          timing_lines=tmp_path / "timing.csv", readings=tmp_path / "readings.csv")


def _cells(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_import_converts_to_si(files):
    rec = files.load()
    assert rec.start.source == "digitised" and rec.truth is None and rec.is_complete
    load, defl = rec.channels["load"], rec.channels["deflection"]
    assert load.calibration.sensitivity == 0.0125 * (IN / LBF)
    assert load.calibration.shunt_value == 40.0 * LBF and load.calibration.shunt_step == 0.5 * IN
    assert load.calibration.zero_offset == 0.1 * IN and load.calibration.excitation == 6.0
    assert load.galvanometer.natural_frequency == 100.0 and load.galvanometer.damping == 0.64
    assert defl.calibration.sensitivity == 25.0 and defl.calibration.excitation is None
    assert rec.start.specimen == Specimen(8.0 * IN, 4.0 * IN, 7.25 * 0.45359237, "crushed limestone, modified AASHO")
    assert rec.start.metadata["confining pressure [psi]"] == 30
    assert [c.repetition for c in rec.cycles] == [325, 650, 1300]
    c0 = rec.cycles[0]
    assert c0.time.tolist() == [0.0, 0.005, 0.010, 0.015]
    assert c0.traces["load"][2] == 1.2345 * IN
    assert c0.timing_lines.tolist() == [0.0, 0.01] and rec.cycles[2].timing_lines.size == 0
    assert rec.readings == [Reading(1, 12.5e-6, 1.5e-6, 8.0 * IN, ""),
                            Reading(325, 13.25e-6, None, 7.9875 * IN, "first record")]


def test_blank_cells_are_flagged(files):
    rec = files.load()
    c1, c2 = rec.cycles[1], rec.cycles[2]
    [flag] = c1.flags_for("load")
    # named as the reduction names the cycle (its index in the record), with the file's id beside it
    assert flag.startswith(f"{FLAG_BAD_DATA}:load: cycle 1 (cycle id 2 in the traces file, repetition 650): "
                           f"1 blank load cells")
    assert np.isnan(c1.traces["load"][1])
    assert "deflection" not in c2.traces
    assert c2.flags_for("deflection")[0].startswith(f"{FLAG_MISSING_CHANNEL}:deflection: cycle 2 (cycle id 3 ")


def test_import_export_import_round_trip(files, tmp_path):
    first = files.load()
    out = export_digitised(first, tmp_path / "out", stem="t14")
    second = out.load()
    assert second == first  # every array bit-identical, channels, readings, specimen, metadata
    # the exported text carries the digits that were read
    original = _cells(files.traces[0])
    exported = _cells(out.traces[0])
    assert exported[0] == original[0]
    for a, b in zip(original[1:], exported[1:]):
        assert [float(x) if x else None for x in a] == [float(x) if x else None for x in b]
    assert _cells(out.timing_lines)[1:] == [["1", "0.0"], ["1", "0.01"], ["2", "0.0"], ["2", "0.01"]]
    assert _cells(out.readings)[2] == ["325", "first record", "13.25", "", "7.9875"]
    sheet = out.sheet.read_text()
    assert '"sensitivity [in/lb]" = 0.0125' in sheet and '"shunt value [lb]" = 40.0' in sheet
    assert '"sensitivity [in/in]" = 25.0' in sheet and '"dry mass [lb]" = 7.25' in sheet
    assert read_calibration_sheet(out.sheet).channels == first.channels


def test_per_cycle_files_match_the_long_file(files, tmp_path):
    first = files.load()
    out = export_digitised(first, tmp_path / "split", per_cycle=True)
    assert [p.name for p in out.traces] == ["cycle_000001.csv", "cycle_000002.csv", "cycle_000003.csv"]
    assert out.load() == first


def test_hdf5_of_a_digitised_record(files, tmp_path):
    first = files.load()
    assert read_record(write_record(first, tmp_path / "real.h5")) == first


def test_synthetic_record_exports_within_one_ulp(tmp_path):
    rec = make_record(n_cycles=4)
    back = export_digitised(rec, tmp_path, units={"length": "mm", "force": "kN"}).load()
    for a, b in zip(rec.cycles, back.cycles):
        assert a.time.tobytes() == b.time.tobytes()
        for name, values in a.traces.items():
            ok = np.isfinite(values)
            assert np.array_equal(np.isnan(values), np.isnan(b.traces[name]))
            assert np.all(np.abs(b.traces[name][ok] - values[ok]) <= np.spacing(np.abs(values[ok])))
        assert a.flagged_channels >= b.flagged_channels
    for name, ch in rec.channels.items():
        assert back.channels[name].calibration.sensitivity == pytest.approx(ch.calibration.sensitivity, rel=1e-15)
    # the second round trip is exact
    again = export_digitised(back, tmp_path / "again", units={"length": "mm", "force": "kN"}).load()
    assert again == back


# --------------------------------------------------------------------------- bad sheets

def _sheet_error(tmp_path, text) -> InputError:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_calibration_sheet(path)
    return info.value


@pytest.mark.parametrize("value", ["0.0", "-0.0125", "0"])
def test_zero_or_negative_sensitivity(tmp_path, value):
    err = _sheet_error(tmp_path, SHEET.replace('"sensitivity [in/lb]" = 0.0125', f'"sensitivity [in/lb]" = {value}'))
    assert err.field == "bad.toml: channels.load.sensitivity"
    assert "in/lb" in str(err.value) and "> 0" in str(err)


@pytest.mark.parametrize("old, new, field", [
    ('"sensitivity [in/lb]"', '"sensitivity [in/in]"', "channels.load.sensitivity units"),
    ('"sensitivity [in/lb]"', '"sensitivity [lb/in]"', "channels.load.sensitivity units"),
    ('"sensitivity [in/in]"', '"sensitivity [in/lb]"', "channels.deflection.sensitivity units"),
    ('"shunt value [lb]"', '"shunt value [in]"', "channels.load.shunt_value units"),
    ('"zero offset [in]"', '"zero offset [lb]"', "channels.load.zero_offset units"),
    ('"excitation [V]"', '"excitation [Hz]"', "channels.load.excitation units"),
    ('"excitation [V]"', '"excitation"', "channels.load.excitation"),
    ('"shunt step [in]" = 0.5', '"shunt step [furlong]" = 0.5', "channels.load.shunt_step units"),
    ('"height [in]"', '"height [lb]"', "specimen.height units"),
    # other errors of the sheet
    ('quantity = "force"', 'quantity = "torque"', "channels.load.quantity"),
    ('"shunt step [in]" = 0.5\n', '', "channels.load.shunt_step"),
    ('"excitation [V]" = 6.0', '"excitation [V]" = -6.0', "channels.load.excitation"),
    ('"excitation [V]" = 6.0', '"excitation [V]" = "six"', "channels.load.excitation"),
    ('"excitation [V]" = 6.0', '"bridge [V]" = 6.0', "channels.load.bridge"),
    ('"excitation [V]" = 6.0', '"excitation [V]" = 6.0\n"excitation [mV]" = 6000.0', "channels.load.excitation"),
    ('"galvanometer damping [-]" = 0.64', '"galvanometer damping [-]" = -1', "channels.load.galvanometer_damping"),
    ('format_version = 1', 'format_version = 2', "format_version"),
])
def test_inconsistent_units_and_other_sheet_errors_name_channel_and_field(tmp_path, old, new, field):
    err = _sheet_error(tmp_path, SHEET.replace(old, new, 1))
    assert err.field == f"bad.toml: {field}"


def test_unparsable_sheet(tmp_path):
    err = _sheet_error(tmp_path, "[channels.load\n")
    assert "bad.toml" in err.field and "TOML" in err.allowed


# --------------------------------------------------------------------------- bad traces

@pytest.mark.parametrize("text, match", [
    ("cycle,time_s,load_in,pore_in\n1,0.0,0.1,0.2\n", "column 'pore_in'"),
    ("cycle,time_s,load_in,load_mm\n1,0.0,0.1,0.2\n", "column 'load_mm'"),
    ("cycle,load_in\n1,0.1\n", "header"),
    ("cycle,time_s,load_in\n1,0.0,0.1\n2,0.0,0.1\n1,0.005,0.1\n", "line 4"),
    ("cycle,time_s,load_in\n1,0.0,0.1\n1,0.0,0.2\n", "time_s"),
    ("cycle,time_s,load_in\n1,0.0,abc\n", "column 'load_in', data row 1"),
    ("cycle,time_s,load_in\n1,0.0,nan\n", "column 'load_in', data row 1"),
    ("cycle,time_s,load_in\n1,,0.1\n", "column 'time_s', data row 1"),
    ("cycle,time_s,load_in\n1,0.0\n", "line 2"),
    ("cycle,time_s,load_in\nx,0.0,0.1\n", "column 'cycle'"),
    ("cycle,repetition,time_s,load_in\n1,5,0.0,0.1\n1,6,0.01,0.1\n", "repetition"),
])
def test_bad_trace_files_name_file_and_place(files, tmp_path, text, match):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        import_digitised(bad, files.sheet)
    assert "bad.csv" in str(info.value)


def test_missing_column_flags_every_cycle(files, tmp_path):
    only_load = tmp_path / "load_only.csv"
    only_load.write_text("cycle,time_ms,load_mm\n7,0,2.54\n7,5,5.08\n")
    rec = import_digitised(only_load, files.sheet)
    [cycle] = rec.cycles
    assert cycle.repetition == 7 and cycle.time.tolist() == [0.0, 0.005]
    assert cycle.traces["load"].tolist() == [2.54e-3, 5.08e-3]
    assert cycle.flags_for("deflection")[0].startswith("missing_channel:deflection: cycle 0 (cycle id 7 in the traces file, repetition 7)")


def test_bad_readings_and_timing_lines(files, tmp_path):
    bad = tmp_path / "r.csv"
    bad.write_text("repetition,burette_water_litre\n1,2\n")
    with pytest.raises(InputError, match="column 'burette_water_litre'"):
        import_digitised(files.traces, files.sheet, readings=bad)
    bad.write_text("cycle,timing_line_s\n9,0.0\n")
    with pytest.raises(InputError, match="r.csv: line 2"):
        import_digitised(files.traces, files.sheet, timing_lines=bad)


def test_export_units_are_checked(files, tmp_path):
    with pytest.raises(InputError, match="units.length"):
        export_digitised(files.load(), tmp_path, units={"length": "furlong"})
    with pytest.raises(InputError, match="units.colour"):
        export_digitised(files.load(), tmp_path, units={"colour": "red"})
