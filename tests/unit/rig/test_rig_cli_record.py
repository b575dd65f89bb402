"""The ``record`` command's code path (virtual_lab.cli.rig): what it writes reads back equal.

``main(["record", ...])`` runs ``record_run``, which writes with RecordWriter and returns the
record it wrote; the test captures that record and compares it with ``read_record`` of the
file (docs/records.md: write -> read is an identity, arrays bit for bit).
"""

import numpy as np
import pytest
from rig_testing import IDEAL, PSI, fast_tti_text, specimen

import virtual_lab.cli.rig as rig_cli
from virtual_lab.cli import main
from virtual_lab.records import read_record
from virtual_lab.rig.rig import Rig

SPECIMEN = ["--array", "fcc", "--formulation", "consistent", "--modulus", "10e6", "--poisson", "0.2",
            "--friction", "0.5"]


@pytest.fixture
def captured(monkeypatch):
    """The RecordRun objects that record_run returns while main runs."""
    runs = []
    real = rig_cli.record_run

    def spy(*args, **kwargs):
        run = real(*args, **kwargs)
        runs.append(run)
        return run

    monkeypatch.setattr(rig_cli, "record_run", spy)
    return runs


def test_two_cycle_record_round_trip(tmp_path, captured, capsys):
    rig_file = tmp_path / "tti-1966-fast.toml"
    rig_file.write_text(fast_tti_text(), encoding="utf-8")
    out = tmp_path / "run.h5"
    argv = ["record", "--rig", str(rig_file), *SPECIMEN, "--sigma3", "20", "--deviator", "10",
            "--cycles", "2", "--seed", "11", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    assert len(captured) == 1
    written = captured[0].record
    back = read_record(out)
    assert back == written  # every field; arrays bit for bit

    # what the start block holds
    start = back.start
    assert start.source == "synthetic"
    assert start.rig_text == fast_tti_text()
    assert set(start.software_versions) == {"virtual_lab", "numpy", "scipy", "h5py"}
    assert start.seed == 11
    assert start.fidelity == {k: "full" for k in start.fidelity} and "galvanometer" in start.fidelity
    md = start.metadata
    assert md["confining pressure [Pa]"] == pytest.approx(20 * PSI, rel=1e-12)
    assert md["deviator [Pa]"] == pytest.approx(10 * PSI, rel=1e-12)
    assert md["specimen options"]["modulus [Pa]"] == pytest.approx(10e6 * PSI, rel=1e-12)
    assert md["specimen options"]["array"] == "fcc"
    # the operator's data sheet the reduction reads: the rig's, with the record's sigma3
    from virtual_lab.records import OperatorSheet, operator_sheet

    sheet = operator_sheet(back)
    assert sheet == OperatorSheet.from_metadata(md)
    assert sheet.confining == pytest.approx(20 * PSI, rel=1e-12)
    assert sheet.cell.head_weight > 0 and sheet.compliance.model == "seating"
    assert sheet.dry_mass == start.specimen.dry_mass
    assert start.specimen is not None and start.specimen.height == pytest.approx(12 * 0.0254)
    # channels, cycles, truth, readings, stop
    assert list(back.channels) == ["load", "deflection"]
    assert [c.repetition for c in back.cycles] == [1, 2]
    assert sorted(back.truth.cycles) == [0, 1]
    assert [r.repetition for r in back.readings] == [1, 2]
    assert back.stop.exit_status == "success"
    # the per-cycle summary lines: repetition, peak deviator [psi], eps1, flags
    rows = [line.split() for line in printed if line.strip()[:1].isdigit()]
    assert [r[0] for r in rows] == ["1", "2"]
    assert all(float(r[1]) == pytest.approx(10.0, rel=0.01) for r in rows)


class _Escalating(Rig):
    """A rig whose second cycle asks three times the deviator: the specimen fails there."""

    def record_cycle(self, deviator, record=True):
        return super().record_cycle(deviator if self.repetition == 0 else 3 * deviator, record)


def test_failure_closes_the_record_as_failed_and_keeps_earlier_cycles(tmp_path, ideal_spec):
    """Loose 3D array, f = 0.2, sigma3 = 20 psi: carries 5 psi of deviator, collapses under
    15 psi (sliding, report 99-1 Ch V "Failure of Three Dimensional Loose Array")."""
    rig = _Escalating(ideal_spec, specimen(array="loose-3d", friction=0.2), 20 * PSI, seed=0)
    out = tmp_path / "fail.h5"
    seen = []
    run = rig_cli.record_run(rig, 5 * PSI, 4, out, start_metadata={"deviator [Pa]": 5 * PSI},
                             on_cycle=seen.append)
    assert [r.failed for r in seen] == [False, True]  # stopped at the failure
    back = read_record(out)
    assert back == run.record
    assert len(back.cycles) == 1 and back.cycles[0].repetition == 1
    assert back.stop.exit_status == "failed"
    assert "specimen_failure" in back.stop.reason and "repetition 2" in back.stop.reason
    assert [e.kind for e in back.events] == ["specimen_failure"]
    assert np.all(np.isfinite(back.cycles[0].traces["load"]))


def test_record_command_refuses_bad_input(tmp_path, capsys):
    base = ["record", "--rig", str(IDEAL), *SPECIMEN, "--sigma3", "20", "--deviator", "10",
            "--out", str(tmp_path / "x.h5")]
    for extra, option in ((["--cycles", "0"], "--cycles"), (["--cycles", "1", "--seed", "-3"], "--seed"),
                          (["--cycles", "1", "--deviator", "-1"], "--deviator")):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"error: {option} = " in err
    assert not (tmp_path / "x.h5").exists()


CURVE_SPECIMEN = ["--array", "loose-3d", "--formulation", "consistent", "--modulus", "10e6", "--poisson", "0.2",
                  "--friction", "0.2"]


@pytest.mark.parametrize("rig_file", [IDEAL, IDEAL.with_name("tti-1966.toml")], ids=["ideal", "tti-1966"])
def test_record_then_reduce_needs_no_option(rig_file, tmp_path, capsys):
    """``virtual-lab record ... && virtual-lab reduce`` (issue 10, item 4): the record carries the
    rig's operator sheet, so every cycle reduces with no further option, on both shipped rigs."""
    import json

    out = tmp_path / "a.h5"
    assert main(["record", "--rig", str(rig_file), *CURVE_SPECIMEN, "--sigma3", "30", "--deviator", "10",
                 "--cycles", "3", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["reduce", str(out), "--format", "json"]) == 0
    cycles = json.loads(capsys.readouterr().out)["cycles"]
    assert [c["reduced"] for c in cycles] == [True, True, True]
    if rig_file != IDEAL:
        return
    # on the ideal rig the reduced peak strain of the first cycle (from the hydrostatic state) is the
    # specimen's own curve at the peak deviator: virtual-lab curve, same specimen, dsigma1 = 10 psi.
    # Why 1e-9: the ideal chain is exactly linear and read at every sample, and the rig's strain at
    # the pulse's flat top is the specimen's solved level itself; what is left is rounding (~1e-16).
    assert main(["curve", *CURVE_SPECIMEN, "--test", "triaxial", "--sigma3", "30", "--dsigma1", "10",
                 "--format", "json"]) == 0
    curve = json.loads(capsys.readouterr().out)
    assert cycles[0]["strain_peak"] == pytest.approx(curve["rows"][0]["eps1"], rel=1e-9)
    assert cycles[0]["sigma3"] == pytest.approx(30 * PSI, rel=1e-12)
