"""The operator's data sheet: round trips through metadata and files, the keys of records written
before it, validation naming the field, and the report's soil constants."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from records_builders import make_record

from virtual_lab.errors import InputError
from virtual_lab.records import (
    CALICHE_GRAVEL, SHEET_KEY, CellCalibration, CellCompliance, OperatorSheet, SoilData, Start, operator_sheet,
    read_record, write_record,
)

IN = 0.0254
LBF = 4.4482216152605
PSI = LBF / IN**2

SEATING = CellCompliance("seating", compliance=1.2e-9, seating=2.5e-5, seating_force=40.0, rms=3e-7,
                         source="static calibration (concrete cylinder)")
CELL = CellCalibration(piston_area=math.pi * IN**2 / 4, head_weight=5.6 * LBF, friction=0.45 * LBF,
                       friction_per_pressure=1e-6, friction_velocity_band=2e-5, source="rig file, nominal values")


def full_sheet(**changes) -> OperatorSheet:
    sheet = OperatorSheet(cell=CELL, compliance=SEATING, confining={"sigma3 30 psi": 30 * PSI, "step 5": 5 * PSI},
                          specific_gravity=2.653, water_content=0.068, dry_mass=3.21, cylinder_modulus=30e9,
                          source="protocol engine")
    return dataclasses.replace(sheet, **changes)


SHEETS = {
    "full": full_sheet(),
    "empty": OperatorSheet(),
    "sigma3 number, linear compliance": full_sheet(confining=206842.7, compliance=CellCompliance.linear(1e-8, "x")),
    "sigma3 per cycle, table compliance": full_sheet(
        confining=(1e5, 2e5, 3e5), compliance=CellCompliance.table([0.0, 100.0, 250.0], [0.0, 1e-6, 2.2e-6], "t")),
    "ideal cell": OperatorSheet(cell=CellCalibration.none(), compliance=CellCompliance.none(), confining=0.0),
}


# --------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("name", sorted(SHEETS))
def test_to_metadata_then_from_metadata_gives_the_sheet_back(name):
    sheet = SHEETS[name]
    md = sheet.to_metadata()
    assert list(md) == [SHEET_KEY]
    # what goes into Start.metadata is JSON (no NaN) and survives the JSON of a record file
    text = json.dumps(md, allow_nan=False)
    Start(metadata=md)
    assert OperatorSheet.from_metadata(json.loads(text)) == sheet
    assert OperatorSheet.from_metadata(md) == sheet


def test_units_are_in_the_keys_of_the_metadata():
    block = full_sheet().to_metadata()[SHEET_KEY]
    assert block["specific gravity [-]"] == 2.653 and block["water content [-]"] == 0.068
    assert block["dry mass [kg]"] == 3.21 and block["cylinder modulus [Pa]"] == 30e9
    assert block["confining pressure [Pa]"] == {"sigma3 30 psi": 30 * PSI, "step 5": 5 * PSI}
    assert block["cell"]["piston area [m^2]"] == CELL.piston_area
    assert block["cell compliance"]["fit rms [m]"] == 3e-7
    assert "dry mass [kg]" not in OperatorSheet(source="x").to_metadata()[SHEET_KEY]  # not given: left out


def test_the_sheet_survives_a_record_file_and_operator_sheet_reads_it(tmp_path):
    rec = make_record()
    sheet = full_sheet(dry_mass=rec.start.specimen.dry_mass)
    rec = dataclasses.replace(rec, start=dataclasses.replace(rec.start, metadata={**rec.start.metadata,
                                                                                  **sheet.to_metadata()}))
    back = read_record(write_record(rec, tmp_path / "run.h5"))
    assert operator_sheet(back) == sheet


# --------------------------------------------------------------------------- records written before the sheet

def engine_metadata_before_the_sheet(ideal: bool) -> dict:
    """What ``_with_calibration_metadata`` of the protocol engine wrote before the redesign."""
    if ideal:
        cell = {"piston area [m^2]": 0.0, "source": "ideal cell: no piston corrections"}
        comp = {"model": "none", "source": "ideal cell"}
    else:
        cell = {"piston diameter [m]": 0.0254, "piston head weight [N]": 24.9, "friction force [N]": 2.0,
                "friction per pressure [N/Pa]": 1e-6, "source": "rig file, nominal values"}
        comp = {"model": "seating", "compliance [m/N]": 1.2e-9, "seating [m]": 2.5e-5, "seating force [N]": 40.0,
                "source": "static calibration (concrete cylinder)"}
    return {"protocol": "tti_1966_repetitive", "initial confining pressure [Pa]": 206842.7,
            "confining pressure [Pa]": {"seat": 3 * PSI, "sigma3 30 psi": 30 * PSI},
            "cell": cell, "cell compliance": comp, "water content [-]": 0.068, "specific gravity [-]": 2.653}


def test_engine_keys_before_the_sheet_read_as_the_sheet():
    sheet = OperatorSheet.from_metadata(engine_metadata_before_the_sheet(ideal=False))
    assert sheet.cell == CellCalibration(piston_area=math.pi * 0.0254**2 / 4.0, head_weight=24.9, friction=2.0,
                                         friction_per_pressure=1e-6, source="rig file, nominal values")
    assert sheet.compliance == CellCompliance("seating", compliance=1.2e-9, seating=2.5e-5, seating_force=40.0,
                                              source="static calibration (concrete cylinder)")
    assert sheet.confining == {"seat": 3 * PSI, "sigma3 30 psi": 30 * PSI}
    assert (sheet.specific_gravity, sheet.water_content, sheet.dry_mass) == (2.653, 0.068, None)
    # written again in the new form, it reads back to the same sheet: old and new files reduce alike
    assert OperatorSheet.from_metadata(sheet.to_metadata()) == sheet


def test_ideal_cell_keys_before_the_sheet():
    sheet = OperatorSheet.from_metadata(engine_metadata_before_the_sheet(ideal=True))
    assert sheet.cell.piston_area == 0.0 and sheet.cell.head_weight == 0.0 and sheet.cell.friction == 0.0
    assert sheet.cell.source == "ideal cell: no piston corrections"
    assert sheet.compliance == CellCompliance.none()


def test_flat_keys_of_a_digitised_sheet_in_us_units():
    md = {"cell piston diameter [in]": 1.0, "cell piston head weight [lbf]": 5.6, "cell friction force [lbf]": 0.45,
          "cell compliance [in/lb]": 1e-6, "confining pressure [psi]": 30, "water content [-]": 0.07,
          "operator": "J. Dunlap"}
    sheet = OperatorSheet.from_metadata(md)
    assert sheet.cell.piston_area == math.pi * IN**2 / 4.0
    assert sheet.cell.head_weight == 5.6 * LBF and sheet.cell.friction == 0.45 * LBF
    assert sheet.compliance.model == "linear" and sheet.compliance.compliance == pytest.approx(1e-6 * IN / 0.45359237 / 9.80665)
    assert sheet.confining == 30 * (LBF / IN**2)
    assert sheet.water_content == 0.07 and sheet.specific_gravity is None and sheet.cell is not None


def test_sigma3_key_and_per_cycle_list_before_the_sheet():
    sheet = OperatorSheet.from_metadata({"sigma3 [kPa]": [100, 200.5]})
    assert sheet.confining == (1e5, 200500.0)


def test_the_sheet_table_wins_over_loose_keys():
    md = {**engine_metadata_before_the_sheet(ideal=False), **OperatorSheet(confining=1e5, source="new").to_metadata()}
    sheet = OperatorSheet.from_metadata(md)
    assert sheet == OperatorSheet(confining=1e5, source="new")


def test_no_sheet_at_all_is_an_empty_sheet():
    sheet = OperatorSheet.from_metadata({"operator": "x"})
    assert (sheet.cell, sheet.compliance, sheet.confining, sheet.specific_gravity) == (None, None, None, None)


def test_operator_sheet_takes_the_dry_mass_of_the_specimen_block():
    rec = make_record()  # specimen dry mass 3.2 kg, metadata "confining pressure [Pa]": 206842.7
    sheet = operator_sheet(rec)
    assert sheet.dry_mass == 3.2 and sheet.confining == 206842.7
    agree = dataclasses.replace(rec.start, metadata=OperatorSheet(dry_mass=3.2).to_metadata())
    assert operator_sheet(dataclasses.replace(rec, start=agree)).dry_mass == 3.2
    clash = dataclasses.replace(rec.start, metadata=OperatorSheet(dry_mass=3.3).to_metadata())
    with pytest.raises(InputError, match="dry mass"):
        operator_sheet(dataclasses.replace(rec, start=clash))
    with pytest.raises(InputError, match="record"):
        operator_sheet({"metadata": {}})


def test_calibration_pairs_with_a_law_need_the_reductions_fit():
    md = {"cell compliance": {"model": "seating", "force [N]": [0, 100, 200, 300],
                              "deflection [m]": [0, 1e-6, 1.8e-6, 2.5e-6]}}
    with pytest.raises(InputError) as info:
        OperatorSheet.from_metadata(md)
    assert info.value.field == "metadata.cell compliance.model"
    calls = []

    def fit(force, deflection, model, source):
        calls.append((list(force), list(deflection), model, source))
        return CellCompliance.linear(1e-8, source)

    assert OperatorSheet.from_metadata(md, fit=fit).compliance == CellCompliance.linear(1e-8, "metadata.cell compliance")
    assert calls == [([0, 100, 200, 300], [0, 1e-6, 1.8e-6, 2.5e-6], "seating", "metadata.cell compliance")]
    table = {"cell compliance": {"force [N]": [0, 100], "deflection [mm]": [0, 0.001]}}
    assert OperatorSheet.from_metadata(table).compliance.deflection == (0.0, 1e-6)


# --------------------------------------------------------------------------- bad values name the field

@pytest.mark.parametrize("changes, field", [
    ({"specific_gravity": 0.5}, "sheet.specific_gravity"),
    ({"specific_gravity": 26.53}, "sheet.specific_gravity"),
    ({"water_content": 6.8}, "sheet.water_content"),
    ({"water_content": -0.01}, "sheet.water_content"),
    ({"dry_mass": 0.0}, "sheet.dry_mass"),
    ({"dry_mass": math.nan}, "sheet.dry_mass"),
    ({"cylinder_modulus": -1.0}, "sheet.cylinder_modulus"),
    ({"confining": -1.0}, "sheet.confining"),
    ({"confining": math.inf}, "sheet.confining"),
    ({"confining": (1e5, -2.0)}, "sheet.confining[1]"),
    ({"confining": {"seat": math.nan}}, "sheet.confining.seat"),
    ({"confining": {1: 1e5}}, "sheet.confining"),
    ({"confining": ()}, "sheet.confining"),
    ({"confining": "30 psi"}, "sheet.confining"),
    ({"cell": {"piston area [m^2]": 0.0}}, "sheet.cell"),
    ({"compliance": "none"}, "sheet.compliance"),
    ({"source": None}, "sheet.source"),
])
def test_bad_values_name_the_field(changes, field):
    with pytest.raises(InputError) as info:
        OperatorSheet(**changes)
    assert info.value.field == field


@pytest.mark.parametrize("block, field", [
    ({"water content [-]": -0.1}, "metadata.operator sheet.water content [-]"),
    ({"specific gravity": 2.65}, "metadata.operator sheet.specific gravity"),  # no unit
    ({"dry mass [lb]": 0.0}, "metadata.operator sheet.dry mass [lb]"),
    ({"confining pressure [bar]": 1.0}, "metadata.operator sheet.confining pressure [bar]"),
    ({"confining presure [Pa]": 1.0}, "metadata.operator sheet.confining presure [Pa]"),  # misspelt
    ({"cell": {"piston diametre [in]": 1.0}}, "metadata.operator sheet.cell.piston diametre [in]"),
    ({"cell compliance": {"model": "quadratic"}}, "metadata.operator sheet.cell compliance.model"),
])
def test_bad_metadata_names_the_key(block, field):
    with pytest.raises(InputError) as info:
        OperatorSheet.from_metadata({SHEET_KEY: block})
    assert info.value.field == field


def test_bad_loose_keys_name_the_key():
    with pytest.raises(InputError) as info:
        OperatorSheet.from_metadata({"water content [-]": -0.1})
    assert info.value.field == "metadata.water content [-]"
    with pytest.raises(InputError) as info:
        OperatorSheet.from_metadata({"cell": {"piston diameter [lb]": 1.0}})
    assert info.value.field == "metadata.cell.piston diameter [lb]"
    with pytest.raises(InputError):
        OperatorSheet.from_metadata([("cell", {})])


def test_the_sheet_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        full_sheet().water_content = 0.1


def test_numpy_values_are_stored_as_plain_floats():
    sheet = OperatorSheet(confining=np.array([1e5, 2e5]), water_content=np.float64(0.068))
    assert sheet.confining == (1e5, 2e5) and type(sheet.confining[0]) is float
    assert OperatorSheet(confining=np.float64(1e5)).confining == 1e5


# --------------------------------------------------------------------------- the report's soil

def test_caliche_gravel_is_the_soil_of_report_99_1_chapter_iv():
    # Ch. IV: maximum dry unit weight 135.4 pcf at the optimum water content 6.8 % (Tex-113-E),
    # Gs = 2.653 (Tex-201-F); 1 pcf = 0.45359237 kg / 0.3048^3 m^3 exactly (NIST SP 811)
    assert CALICHE_GRAVEL.dry_density == 135.4 * 0.45359237 / 0.3048**3
    assert CALICHE_GRAVEL.dry_density == pytest.approx(2168.9, abs=0.05)
    assert CALICHE_GRAVEL.water_content == 0.068 and CALICHE_GRAVEL.specific_gravity == 2.653
    assert "Ch. IV" in CALICHE_GRAVEL.source


@pytest.mark.parametrize("changes, field", [
    ({"specific_gravity": 0.9}, "soil.specific_gravity"), ({"water_content": 6.8}, "soil.water_content"),
    ({"dry_density": -1.0}, "soil.dry_density"), ({"dry_density": 21_270.0 * 9.81}, "soil.dry_density"),
])
def test_soil_data_is_validated(changes, field):
    with pytest.raises(InputError) as info:
        dataclasses.replace(CALICHE_GRAVEL, **changes)
    assert info.value.field == field
