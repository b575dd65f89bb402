"""Digitised records written by other programs (issue 13, items 3-6): a byte-order mark, per-cycle
files out of order, per-cycle labels and confining pressures, a declared reading resolution."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.records import export_digitised, import_digitised, read_calibration_sheet, read_record, write_record

IN = 0.0254
PSI = 4.4482216152605 / IN**2
BOM = "\ufeff"

SHEET = textwrap.dedent("""\
    [record]
    title = "digitised"

    [specimen]
    "height [in]" = 8.0
    "diameter [in]" = 4.0

    [channels.load]
    quantity = "force"
    "sensitivity [in/lb]" = 0.002

    [channels.deflection]
    quantity = "displacement"
    "sensitivity [in/in]" = 25.0
    """)


#: the sheet with a declared reading resolution on the load channel
SHEET_RES = SHEET.replace('"sensitivity [in/lb]" = 0.002', '"sensitivity [in/lb]" = 0.002\n"reading resolution [in]" = 0.01')


def cycle_csv(cid: int, rep: int, extra_header: str = "", extra: str = "") -> str:
    """One cycle of four samples, its id also in its load readings (so a moved cycle shows)."""
    rows = [f"{cid},{rep}{extra},{t:.2f},{0.1 + 0.01 * k + 0.001 * cid:.3f},0.2" for k, t in enumerate((0, .01, .02, .03))]
    return f"cycle,repetition{extra_header},time_s,load_in,deflection_in\n" + "\n".join(rows) + "\n"


def write(path, text: str, bom: bool = False):
    path.write_bytes(((BOM if bom else "") + text).encode("utf-8"))
    return path


# --------------------------------------------------------------------------- item 4: the BOM
def test_byte_order_mark_is_accepted_in_every_file(tmp_path):
    """Excel's "CSV UTF-8" and Notepad start a file with U+FEFF; before the fix the header read
    '\\ufeffcycle' and the sheet did not parse."""
    plain, marked = tmp_path / "plain", tmp_path / "marked"
    for folder, bom in ((plain, False), (marked, True)):
        folder.mkdir()
        write(folder / "sheet.toml", SHEET, bom)
        write(folder / "traces.csv", cycle_csv(1, 10) + cycle_csv(2, 20).split("\n", 1)[1], bom)
        write(folder / "lines.csv", "cycle,timing_line_s\n1,0.0\n1,0.01\n", bom)
        write(folder / "readings.csv", "repetition,label,dial_height_in\n10,,7.99\n", bom)
    records = [import_digitised(f / "traces.csv", f / "sheet.toml", timing_lines=f / "lines.csv",
                                readings=f / "readings.csv") for f in (plain, marked)]
    assert records[1].cycles == records[0].cycles
    assert records[1].readings == records[0].readings and records[1].channels == records[0].channels
    assert read_calibration_sheet(marked / "sheet.toml") == read_calibration_sheet(plain / "sheet.toml")


# --------------------------------------------------------------------------- item 3: the order
def test_per_cycle_files_are_ordered_by_their_cycle_ids(tmp_path):
    """cycle_8.csv ... cycle_11.csv listed by name give 10, 11, 8, 9: before the fix they were
    reduced in that order without a word."""
    paths = [write(tmp_path / f"cycle_{cid}.csv", cycle_csv(cid, 100 * cid)) for cid in (8, 9, 10, 11)]
    sheet = write(tmp_path / "sheet.toml", SHEET)
    by_name = sorted(paths, key=lambda p: p.name)
    assert [p.name for p in by_name] == ["cycle_10.csv", "cycle_11.csv", "cycle_8.csv", "cycle_9.csv"]
    rec = import_digitised(by_name, sheet)
    assert [c.repetition for c in rec.cycles] == [800, 900, 1000, 1100]
    assert rec.cycles[0].traces["load"][0] == pytest.approx((0.1 + 0.008) * IN, rel=1e-12)
    moved = [c.flags_for("cycle") for c in rec.cycles]
    assert all(len(f) == 1 and f[0].startswith("import_order:cycle: cycle ") for f in moved)
    assert "cycle id 8 in the traces file" in moved[0][0] and "given as cycle 2 (cycle_8.csv line 2)" in moved[0][0]
    # given in id order: no flag
    in_order = import_digitised(paths, sheet)
    assert not any(c.flags for c in in_order.cycles)
    assert [c.repetition for c in in_order.cycles] == [800, 900, 1000, 1100]


def test_sigma3_column_follows_its_cycle(tmp_path):
    """A confining pressure per cycle in the traces travels with the cycle's id, whatever the order
    of the files; the sheet may not give a second one."""
    paths = [write(tmp_path / f"cycle_{cid}.csv", cycle_csv(cid, cid, ",label,confining_pressure_psi",
                                                            f",stepdown {s} psi,{s}"))
             for cid, s in ((10, 20), (11, 15), (8, 30), (9, 25))]
    sheet = write(tmp_path / "sheet.toml", SHEET)
    rec = import_digitised(paths, sheet)
    assert [c.label for c in rec.cycles] == ["stepdown 30 psi", "stepdown 25 psi", "stepdown 20 psi",
                                             "stepdown 15 psi"]
    assert rec.start.metadata["confining pressure [Pa]"] == pytest.approx([30 * PSI, 25 * PSI, 20 * PSI, 15 * PSI],
                                                                           rel=1e-15)
    two = write(tmp_path / "two.toml", SHEET.replace('title = "digitised"', '"confining pressure [psi]" = 30'))
    with pytest.raises(InputError, match="confining pressure"):
        import_digitised(paths, two)
    changing = write(tmp_path / "changing.csv", cycle_csv(1, 1, ",label", ",a").replace("1,1,a,0.03", "1,1,b,0.03"))
    with pytest.raises(InputError, match="changing.csv: cycle 1, column 'label'"):
        import_digitised(changing, sheet)


def test_labels_sigma3_and_resolution_survive_export_and_hdf5(tmp_path):
    paths = [write(tmp_path / f"c{cid}.csv", cycle_csv(cid, 5, ",label,sigma3_kPa", f",sequence {cid},{41.4 * cid}"))
             for cid in (2, 1)]
    rec = import_digitised(paths, write(tmp_path / "sheet.toml", SHEET_RES))
    assert rec.channels["load"].calibration.reading_resolution == pytest.approx(0.01 * IN, rel=1e-15)
    assert rec.channels["deflection"].calibration.reading_resolution is None
    again = export_digitised(rec, tmp_path / "out", per_cycle=True).load()
    assert again.cycles[0].label == "sequence 1" and again.cycles == [
        c.__class__(repetition=c.repetition, time=c.time, traces=c.traces, label=c.label) for c in rec.cycles]
    assert again.start.metadata["confining pressure [Pa]"] == rec.start.metadata["confining pressure [Pa]"]
    assert again.channels == rec.channels
    write_record(rec, tmp_path / "r.h5")
    assert read_record(tmp_path / "r.h5").channels == rec.channels


def test_reading_resolution_is_checked(tmp_path):
    bad = write(tmp_path / "bad.toml", SHEET_RES.replace('"reading resolution [in]" = 0.01',
                                                     '"reading resolution [in]" = -0.01'))
    with pytest.raises(InputError, match="channels.load.reading_resolution"):
        read_calibration_sheet(bad)
    wrong = write(tmp_path / "wrong.toml", SHEET_RES.replace('"reading resolution [in]"', '"reading resolution [lb]"'))
    with pytest.raises(InputError, match="reading_resolution units"):
        read_calibration_sheet(wrong)
    assert np.isfinite(read_calibration_sheet(write(tmp_path / "ok.toml", SHEET_RES)).channels["load"]
                       .calibration.reading_resolution)
