"""The package root stays cheap to import: its public names are loaded on first use (PEP 562).

Each check runs in a fresh interpreter (subprocess), since this test process has long imported
everything.
"""

import subprocess
import sys

import pytest

import virtual_lab

HEAVY = ("numpy", "scipy", "pandas", "matplotlib", "h5py", "pint", "numba", "dask", "tqdm")


def run(code: str, cwd) -> None:
    subprocess.run([sys.executable, "-c", code], check=True, cwd=cwd)


def test_import_virtual_lab_loads_no_dependency(tmp_path):
    run("import sys, virtual_lab\n"
        f"heavy = [m for m in sys.modules if m.split('.')[0] in {HEAVY!r}]\n"
        "assert not heavy, heavy\n"
        "own = sorted(m for m in sys.modules if m.startswith('virtual_lab'))\n"
        "assert own == ['virtual_lab', 'virtual_lab.version'], own\n", tmp_path)


def test_reduce_and_read_record_do_not_load_the_rig(tmp_path):
    run("import sys, virtual_lab\n"
        "virtual_lab.reduce, virtual_lab.read_record, virtual_lab.run_protocol\n"
        "loaded = [m for m in sys.modules if m.startswith(('virtual_lab.rig', 'virtual_lab.hardware', "
        "'virtual_lab.specimen', 'virtual_lab.protocols', 'scipy', 'pandas', 'h5py', 'matplotlib', 'pint'))]\n"
        "assert not loaded, loaded\n", tmp_path)


def test_specimen_loads_no_table_plot_or_unit_library(tmp_path):
    run("import sys, virtual_lab\n"
        "virtual_lab.Specimen\n"
        "loaded = [m for m in sys.modules if m.split('.')[0] in ('pandas', 'matplotlib', 'pint', 'h5py')"
        " or m.startswith(('virtual_lab.rig', 'virtual_lab.reduction', 'virtual_lab.records'))]\n"
        "assert not loaded, loaded\n", tmp_path)


def test_every_public_name_resolves_and_is_listed():
    assert set(virtual_lab.__all__) <= set(dir(virtual_lab))
    for name in virtual_lab.__all__:
        assert getattr(virtual_lab, name) is not None, name
    from virtual_lab.errors import InputError
    from virtual_lab.events import Event
    from virtual_lab.rig.rig import Rig

    assert virtual_lab.InputError is InputError and virtual_lab.Event is Event
    assert issubclass(virtual_lab.Rig, Rig)
    with pytest.raises(AttributeError):
        virtual_lab.no_such_name  # noqa: B018


def test_specimen_package_exports_lazily():
    import virtual_lab.specimen as specimen

    assert {"Specimen", "make_specimen", "SpecimenModel", "StressStrainCurve"} <= set(dir(specimen))
    assert specimen.Specimen is virtual_lab.Specimen
    with pytest.raises(AttributeError):
        specimen.no_such_name  # noqa: B018
