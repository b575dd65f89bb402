"""The rig's operator data sheet (Rig.operator_sheet): what the reduction reads of a record."""

import math

import pytest
from rig_testing import PSI, SIGMA3, make_rig

from virtual_lab.records import CALICHE_GRAVEL, OperatorSheet


def test_sheet_of_the_realistic_rig_holds_the_rig_file_nominal_values(fast_spec):
    rig = make_rig(fast_spec)
    cell = fast_spec.params["cell"]
    sheet = rig.operator_sheet()
    assert sheet.cell.piston_area == pytest.approx(math.pi / 4 * cell.piston_diameter**2, rel=1e-15)
    assert (sheet.cell.head_weight, sheet.cell.friction) == (cell.piston_head_weight, cell.friction_force)
    assert sheet.compliance.model == "seating"
    assert (sheet.compliance.compliance, sheet.compliance.seating, sheet.compliance.seating_force) == (
        cell.frame_compliance, cell.seating_deflection, cell.seating_force)
    assert sheet.confining == SIGMA3  # None: the rig's present confining pressure
    assert (sheet.specific_gravity, sheet.water_content) == (CALICHE_GRAVEL.specific_gravity,
                                                              CALICHE_GRAVEL.water_content)
    assert sheet.dry_mass == rig.specimen_block().dry_mass == CALICHE_GRAVEL.dry_density * rig.volume0
    assert OperatorSheet.from_metadata(sheet.to_metadata()) == sheet


def test_sheet_of_an_ideal_cell_has_no_corrections(ideal_spec):
    sheet = make_rig(ideal_spec).operator_sheet({"load line 3": 10 * PSI})
    assert (sheet.cell.piston_area, sheet.cell.head_weight, sheet.cell.friction) == (0.0, 0.0, 0.0)
    assert sheet.compliance.model == "none"
    assert sheet.confining == {"load line 3": 10 * PSI}


def test_sheet_is_the_engines_metadata(fast_spec):
    """The sheet reads what protocols/engine.py writes as loose keys for the same rig (the
    calibration the reduction applied before the sheet existed): equal but for its source."""
    rig = make_rig(fast_spec)
    cell = fast_spec.params["cell"]
    legacy = {"cell": {"piston diameter [m]": cell.piston_diameter, "piston head weight [N]": cell.piston_head_weight,
                       "friction force [N]": cell.friction_force,
                       "friction per pressure [N/Pa]": cell.friction_per_pressure, "source": "rig file, nominal values"},
              "cell compliance": {"model": "seating", "compliance [m/N]": cell.frame_compliance,
                                  "seating [m]": cell.seating_deflection, "seating force [N]": cell.seating_force,
                                  "source": "static calibration (concrete cylinder)"},
              "confining pressure [Pa]": SIGMA3, "water content [-]": 0.068, "specific gravity [-]": 2.653}
    old = OperatorSheet.from_metadata(legacy)
    new = rig.operator_sheet()
    assert new.replace(source=old.source, dry_mass=None) == old
