"""virtual_lab.Rig, run_protocol, read_record and reduce against the code they wrap.

The wrappers add argument handling only (file paths, Specimen objects, quantities with units,
keyword options), so their results must equal the wrapped functions' bit for bit: records are
compared with CycleRecord equality (every array bit for bit), reductions with DataFrame
equality.
"""

import numpy as np
import pytest

import virtual_lab as vl
from virtual_lab.errors import InputError
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168  # [Pa]
STEPS = ['specimen array=fcc formulation=consistent modulus="10e6 psi" poisson=0.2 friction=0.5',
         'seat sigma3="3 psi" air_release=yes', 'confine sigma3="30 psi"',
         'load deviator="20 psi" on="0.2 s" off="1.8 s" cycles=5 read=1,5 record=1,5']
SHORT = "".join(step + "\n" for step in STEPS)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A short protocol replayed on the 1966 rig through the API (5 cycles, 2 recorded)."""
    folder = tmp_path_factory.mktemp("api_run")
    (folder / "short.protocol").write_text(SHORT)
    summary = vl.run_protocol(folder / "short.protocol", rig="rigs/tti-1966.toml", out=folder / "short.h5", seed=3)
    return folder, summary


def _fcc():
    return vl.Specimen("fcc", modulus="10e6 psi", poisson=0.2, friction=0.5)


def test_rig_from_file_with_a_specimen_equals_the_rig_package():
    from virtual_lab.rig.rig import Rig as InstrumentRig
    from virtual_lab.rig.rigfile import load_rig
    from virtual_lab.api.paths import PROJECT_ROOT

    specimen = _fcc()
    rig = vl.Rig.from_file("rigs/ideal.toml", specimen, sigma3="30 psi", seed=2)
    assert isinstance(rig, InstrumentRig)
    assert rig.specimen is not specimen.model  # the rig has its own copy of the model
    model = make_model("fcc", "consistent", Material(specimen.parameters["modulus"], 0.2, 0.5, 0.00254))
    s3 = vl.units.to_si("30 psi", "stress", "sigma3")
    ref = InstrumentRig(load_rig(PROJECT_ROOT / "rigs" / "ideal.toml"), model, s3, seed=2)
    a, b = rig.record_cycle(20 * PSI), ref.record_cycle(20 * PSI)
    assert a.cycle == b.cycle and a.strain == b.strain and a.peak_deviator == b.peak_deviator
    # curves computed on the specimen afterwards do not disturb the rig
    specimen.triaxial("30 psi", ["10 psi"])
    assert rig.record_cycle(20 * PSI).cycle == ref.record_cycle(20 * PSI).cycle


def test_rig_accepts_a_model_a_spec_and_refuses_unknown_keywords():
    from virtual_lab.rig.rigfile import load_rig
    from virtual_lab.api.paths import PROJECT_ROOT

    spec = load_rig(PROJECT_ROOT / "rigs" / "ideal.toml")
    model = _fcc().new_model()
    rig = vl.Rig(spec, model, 30 * PSI)
    assert rig.specimen is model and rig.spec is spec
    with pytest.raises(InputError) as err:
        vl.Rig(spec, _fcc(), 30 * PSI, sede=1)
    assert err.value.field == "sede"
    with pytest.raises(InputError) as err:
        vl.Rig.from_file("rigs/no-such-rig.toml", _fcc(), 30 * PSI)
    assert err.value.field == "rig"
    with pytest.raises(InputError) as err:
        vl.Rig(spec, "fcc", 30 * PSI)
    assert err.value.field == "specimen"
    with pytest.raises(InputError) as err:
        vl.Rig(spec, _fcc(), "psi")
    assert err.value.field == "sigma3"


def test_run_protocol_equals_the_engine(run_file, tmp_path):
    from virtual_lab.api.paths import PROJECT_ROOT
    from virtual_lab.protocols.engine import run_protocol
    from virtual_lab.protocols.parser import parse_protocol
    from virtual_lab.rig.rigfile import load_rig

    folder, summary = run_file
    assert summary.exit_status == "success" and summary.recorded == 2 and summary.repetitions == 5
    proto = parse_protocol(SHORT, str(folder / "short.protocol"))
    ref = run_protocol(proto, load_rig(PROJECT_ROOT / "rigs" / "tti-1966.toml"), tmp_path / "ref.h5", seed=3)
    assert summary.rows == ref.rows and summary.events == ref.events
    ours, theirs = vl.read_record(folder / "short.h5"), vl.read_record(tmp_path / "ref.h5")
    assert ours.cycles == theirs.cycles and ours.readings == theirs.readings


def test_run_protocol_errors_name_the_api_parameters(run_file, tmp_path):
    folder, _ = run_file
    with pytest.raises(InputError) as err:  # the engine refuses an existing file as "--out"
        vl.run_protocol(folder / "short.protocol", out=folder / "short.h5")
    assert err.value.field == "out"
    with pytest.raises(InputError) as err:
        vl.run_protocol(folder / "short.protocol", out=tmp_path / "a.h5", fidelity="half")
    assert err.value.field == "fidelity"
    with pytest.raises(InputError) as err:
        vl.run_protocol(tmp_path / "missing.protocol", out=tmp_path / "b.h5")
    assert err.value.field == "protocol"
    with pytest.raises(InputError) as err:
        vl.run_protocol(folder / "short.protocol", rig=3.0, out=tmp_path / "c.h5")
    assert err.value.field == "rig"


def test_run_protocol_overwrite_and_report(run_file, tmp_path, monkeypatch):
    import virtual_lab.report as report_module

    calls = []  # the report writer is the report package's: check the wiring only
    monkeypatch.setattr(report_module, "write_report", lambda *args: calls.append(args) or [])
    folder, _ = run_file
    out = tmp_path / "again.h5"
    out.write_bytes(b"old")
    summary = vl.run_protocol(folder / "short.protocol", out=out, seed=3, overwrite=True, report=tmp_path / "report")
    assert summary.exit_status == "success" and vl.read_record(out).cycles
    assert calls == [(out, tmp_path / "report")]
    vl.run_protocol(folder / "short.protocol", out=tmp_path / "none.h5", seed=3)
    assert len(calls) == 1  # report=None writes none

def test_read_record_and_reduce_equal_the_pipeline(run_file):
    from virtual_lab.records import read_record
    from virtual_lab.reduction.config import ReductionConfig
    from virtual_lab.reduction.pipeline import reduce_record

    folder, _ = run_file
    path = folder / "short.h5"
    record = vl.read_record(path)
    assert record.cycles == read_record(path).cycles
    ref = reduce_record(record, ReductionConfig())
    for got in (vl.reduce(record), vl.reduce(path), vl.reduce(str(path))):
        assert got.cycles.equals(ref.cycles) and got.curves.equals(ref.curves)
    # options as keywords, with units or SI: the same configuration, the same reduction
    s3 = vl.units.registry().Quantity(30, "psi").to("Pa").magnitude  # what pint makes of "30 psi"
    si = reduce_record(record, ReductionConfig(sigma3=s3, settle=0.05, rest_ram_force=2.0))
    texts = vl.reduce(record, sigma3="30 psi", settle="50 ms", rest_ram_force="2 N")
    assert (texts.config.sigma3, texts.config.settle, texts.config.rest_ram_force) == (s3, 0.05, 2.0)
    assert texts.cycles.equals(si.cycles)
    windows = vl.reduce(record, pulse_window=("0 ms", "400 ms"), sigma3={"load line 4": "30 psi"})
    assert windows.config.pulse_window == (0.0, 0.4)
    assert windows.config.sigma3 == {"load line 4": s3}

def test_reduce_refuses_unknown_and_bad_options(run_file):
    folder, _ = run_file
    path = folder / "short.h5"
    with pytest.raises(InputError) as err:
        vl.reduce(path, shunt_tolerence=0.1)
    assert err.value.field == "shunt_tolerence"
    with pytest.raises(InputError) as err:
        vl.reduce(path, shunt="sometimes")
    assert err.value.field == "shunt"
    with pytest.raises(InputError) as err:
        vl.reduce(path, settle="50 psi")
    assert err.value.field == "settle"
    with pytest.raises(InputError) as err:
        vl.reduce(path, config="defaults")
    assert err.value.field == "config"
    with pytest.raises(InputError) as err:
        vl.read_record(3)
    assert err.value.field == "path"


def test_record_paths_are_not_looked_for_in_the_checkout(tmp_path, monkeypatch):
    from virtual_lab.records import RecordError

    monkeypatch.chdir(tmp_path)  # rigs/ideal.toml exists in the checkout, not here
    with pytest.raises(RecordError, match="no such file"):
        vl.read_record("rigs/ideal.toml")
