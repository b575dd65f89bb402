"""``virtual-lab reduce``: formats, --against-truth, --out (atomic), --compliance, errors."""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys

import numpy as np
import pytest
from reduction_builders import PSI, make_record

from virtual_lab.errors import InputError
from virtual_lab.records import export_digitised, write_record
from virtual_lab.cli import reduction as cli


def run(argv):
    parser = argparse.ArgumentParser(prog="virtual-lab")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.add_parser(sub)
    args = parser.parse_args(["reduce", *argv])
    out = io.StringIO()
    assert args.handler(args, out=out) == 0
    return out.getvalue()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("records")
    labels = [f"sequence {k}" for k in (0, 1, 2) for _ in range(6)]
    seq = make_record(18, labels=labels, sigma3=np.repeat([103.4e3, 20.7e3, 34.5e3], 6),
                      deviator=np.repeat([93.1e3, 18.6e3, 31.0e3], 6), perm=0.0)
    out = {"syn": write_record(make_record(4), d / "syn.h5"), "seq": write_record(seq, d / "seq.h5")}
    dig = export_digitised(make_record(2, flat_metadata=True), d / "dig", stem="t14")
    out["dig"] = dig.sheet
    return out


def test_json_has_units_cycles_and_sequences(files):
    doc = json.loads(run([str(files["seq"]), "--format", "json"]))
    assert doc["units"]["sigma3"] == "Pa" and doc["units"]["resilient_strain"] == "-"
    assert len(doc["cycles"]) == 18
    need = {"repetition", "sigma3", "deviator_peak", "resilient_strain", "resilient_modulus", "permanent_strain",
            "flags"}
    assert need <= set(doc["cycles"][0])
    assert [s["sequence"] for s in doc["sequences"]] == [0, 1, 2]
    assert {"sequence", "sigma3", "deviator_cyclic", "resilient_modulus"} <= set(doc["sequences"][1])
    assert doc["sequences"][1]["deviator_cyclic"] == pytest.approx(18.6e3, rel=1e-9)
    assert doc["fits"]["universal"]["k1 [-]"] > 0


def test_against_truth_adds_truth_and_relative_errors(files):
    doc = json.loads(run([str(files["syn"]), "--format", "json", "--against-truth"]))
    c = doc["cycles"][0]
    assert set(c["truth"]) == set(c["relative_error"])
    assert abs(c["relative_error"]["resilient_modulus"]) < 1e-9
    assert c["truth"]["deviator_peak"] == pytest.approx(c["deviator_peak"], rel=1e-9)
    assert max(v for v in doc["truth_summary"]["max_abs_relative_error"].values() if v is not None) < 1e-9
    with pytest.raises(InputError, match="against-truth"):
        run([str(files["dig"]), "--against-truth"])


def test_table_and_csv_in_us_and_si_units(files):
    text = run([str(files["syn"])])
    assert "sigma3 [psi]" in text and "resilient modulus [ksi]" in text and "  20  " in text
    csv_text = run([str(files["syn"]), "--format", "csv", "--units", "si"])
    head, first = csv_text.splitlines()[:2]
    assert "sigma3 [kPa]" in head
    assert float(first.split(",")[3]) == pytest.approx(20 * PSI / 1e3)


def test_digitised_record_from_its_calibration_sheet(files):
    doc = json.loads(run([str(files["dig"]), "--format", "json"]))
    assert all(c["reduced"] for c in doc["cycles"])


def test_out_writes_everything_at_once(files, tmp_path):
    # reduce --out writes the run's report (the same code as run): the page, and the machine
    # tables (SI) with reduction.json under reduction/
    out = tmp_path / "out"
    text = run([str(files["seq"]), "--out", str(out), "--against-truth"])
    assert (out / "index.html").read_text(encoding="utf-8").lstrip().lower().startswith("<!doctype html")
    machine = {p.name for p in (out / "reduction").iterdir()}
    assert {"cycles.csv", "curves.csv", "history.csv", "levels.csv", "sequences.csv", "reduction.json", "truth.csv",
            "truth_curves.csv"} <= machine
    assert "wrote" in text and "index.html" in text
    doc = json.loads((out / "reduction" / "reduction.json").read_text())
    assert len(doc["cycles"]) == len(json.loads(run([str(files["seq"]), "--format", "json"]))["cycles"])


def test_out_writes_nothing_half(files, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "cycles.csv").write_text("old\n")
    calls = {"n": 0}
    from virtual_lab.reduction import output

    real = output.os.fsync

    def failing_fsync(fd):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(28, "No space left on device")
        real(fd)

    monkeypatch.setattr(output.os, "fsync", failing_fsync)
    with pytest.raises(InputError, match="--out"):
        run([str(files["syn"]), "--out", str(out)])
    assert sorted(p.name for p in out.iterdir()) == ["cycles.csv"]  # no temporaries, old file untouched (and no page)
    assert (out / "cycles.csv").read_text() == "old\n"


def test_compliance_file_option(files, tmp_path):
    p = tmp_path / "cal.csv"
    F = [0.0, 1000.0, 2000.0, 4000.0]
    p.write_text("force_N,deflection_m\n" + "".join(f"{f!r},{1e-8 * f!r}\n" for f in F))
    a = json.loads(run([str(files["syn"]), "--format", "json", "--compliance", str(p)]))
    assert a["compliance"]["model"] == "table"
    assert abs(a["cycles"][0]["resilient_modulus"] / json.loads(run([str(files["syn"]), "--format", "json"]))
               ["cycles"][0]["resilient_modulus"] - 1) < 1e-9  # the record's own line is the same 1e-8 m/N


def test_errors_are_one_line_and_exit_2(tmp_path, files):
    cut = tmp_path / "cut.h5"
    cut.write_bytes(files["syn"].read_bytes()[:3000])
    for argv in ([str(tmp_path / "missing.h5")], [str(cut)], [str(files["syn"]), "--format", "xml"]):
        done = subprocess.run([sys.executable, "-W", "error", "-m", "virtual_lab.cli.reduction", *argv],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("virtual-lab"), done.stderr
    assert cli.main([str(tmp_path / "missing.h5")]) == 2


def test_compliance_from_a_cylinder_calibration_record(files, tmp_path):
    """A concrete cylinder (Eq 1.1 with K2 = 30 GPa) at four loads in the same cell: the
    compliance fitted from it gives the moduli the record's own 1e-8 m/N line gives."""
    cyl = make_record(4, K2=30e9, K3=0.0, deviator=np.array([5, 10, 20, 40]) * PSI, perm=0.0,
                      metadata={"cylinder modulus [Pa]": 30e9})
    path = write_record(cyl, tmp_path / "cylinder.h5")
    a = json.loads(run([str(files["syn"]), "--format", "json", "--compliance", str(path)]))
    b = json.loads(run([str(files["syn"]), "--format", "json"]))
    assert a["compliance"]["model"] == "seating"
    assert a["compliance"]["compliance [m/N]"] == pytest.approx(1e-8, rel=1e-3)
    for ca, cb in zip(a["cycles"], b["cycles"]):
        assert ca["resilient_modulus"] == pytest.approx(cb["resilient_modulus"], rel=1e-4)


def test_reduce_record_file_for_a_run_report(files, tmp_path):
    from virtual_lab.reduction import reduce_record_file

    written = reduce_record_file(files["syn"], tmp_path / "report")
    names = {p.name for p in written}
    assert {"cycles.csv", "reduction.json", "truth.csv", "stress_strain.png"} <= names
    assert all(p.parent == tmp_path / "report" / "reduction" for p in written)
    import dataclasses

    from virtual_lab.records import read_record

    rec = read_record(files["syn"])
    bare = dataclasses.replace(rec, start=dataclasses.replace(rec.start, metadata={}))
    path = write_record(bare, tmp_path / "bare.h5")
    written = reduce_record_file(path, tmp_path / "report2")
    assert [p.name for p in written] == ["reduction_error.txt"]
    assert "cell" in written[0].read_text()
