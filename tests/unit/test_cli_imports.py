"""What the command line imports before it is needed (issue 11, item 1: start-up).

Each check runs in a fresh interpreter (subprocess) and reads ``sys.modules`` after the command:
a behaviour test (which libraries a command loads), not a timing test.  Building the parser and
every ``--help`` load none of the heavy libraries; a small ``curve`` or ``contact`` runs the kernels
interpreted and loads none either, a compiled one numba and nothing for tables, files, plots or units; ``run`` loads what the rig, the
run file and the report need, and neither pint (every unit of the shipped rig files and
protocols is in ``virtual_lab.units.PINT_FACTORS``) nor scipy.signal (the rig's filters are
``virtual_lab.hardware.recurrence``), matplotlib, dask or a progress bar it was told not to draw.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("pint", "scipy", "matplotlib", "pandas", "h5py", "dask", "numba", "tqdm")


def loaded_probe(code: str) -> str:
    """``code``, then a line with the heavy top-level packages (and scipy.signal, scipy.linalg,
    scipy.optimize) in sys.modules."""
    return (f"{code}\nimport sys\n"
            f"heavy = {{m.split('.')[0] for m in sys.modules if m.split('.')[0] in {HEAVY!r}}}\n"
            "heavy |= {'scipy.signal', 'scipy.linalg', 'scipy.optimize'} & set(sys.modules)\n"
            "print(' '.join(sorted(heavy)))\n")


def loaded_after(code: str, cwd) -> set[str]:
    """The heavy packages in sys.modules after ``code`` ran (:func:`loaded_probe`)."""
    probe = loaded_probe(code)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=cwd, check=True)
    return set(done.stdout.split("\n")[-2].split())


def cli(argv: list[str]) -> str:
    return ("import contextlib, io\nfrom virtual_lab.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    status = main({argv!r})\n"
            "assert status == 0, status\n")


def test_importing_the_cli_and_building_its_parser_loads_nothing_heavy(tmp_path):
    assert loaded_after("import virtual_lab.cli\nvirtual_lab.cli.build_parser()", tmp_path) == set()


HELPS = [["--help"], ["curve", "--help"], ["run", "--help"], ["reduce", "--help"], ["report", "--help"],
         ["record", "--help"], ["study", "--help"]]


def test_help_loads_nothing_heavy(tmp_path):
    """Every --help in one fresh interpreter, one after the other: modules are never unloaded, so
    nothing heavy at the end means none of them loaded anything heavy."""
    assert loaded_after("".join(cli(argv) for argv in HELPS), tmp_path) == set()


CURVE = ["curve", "--array", "loose-3d", "--formulation", "consistent", "--test", "triaxial", "--modulus", "10e6",
         "--poisson", "0.2", "--friction", "0.2", "--sigma3", "30", "--to", "10", "--steps", "5", "--format", "json"]


def test_a_small_curve_loads_nothing_heavy_and_prints_the_compiled_curve(tmp_path):
    """A small job runs the kernels interpreted, without numba (virtual_lab._numba), and prints
    what the compiled kernels print, character for character (the 100-point curve of issue 11)."""
    argv = CURVE[:-4] + ["--steps", "100", "--format", "json"]
    code = ("import contextlib, io, json\nfrom virtual_lab.cli import main\nout = io.StringIO()\n"
            f"with contextlib.redirect_stdout(out):\n    status = main({argv!r})\n"
            "assert status == 0, status\nprint(json.dumps(out.getvalue()))\n")
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_LAB_JIT"}
    done = subprocess.run([sys.executable, "-c", loaded_probe(code)], capture_output=True, text=True, cwd=tmp_path,
                          check=True, env=env)
    *_, text, heavy = done.stdout.splitlines()
    assert heavy.split() == []
    from virtual_lab._numba import jit_mode
    from virtual_lab.cli import main

    compiled = io.StringIO()
    with jit_mode("always"), contextlib.redirect_stdout(compiled):
        assert main(argv) == 0
    assert json.loads(text) == compiled.getvalue()


def test_a_short_contact_path_loads_nothing_heavy(tmp_path):
    argv = ["contact", "--modulus", "10e6", "--poisson", "0.2", "--friction", "0.3", "--radius", "0.1", "--path",
            "10:0,10:2,10:4,12:-3,12:3.6,5:0", "--format", "json"]
    assert loaded_after(cli(argv), tmp_path) == set()


def test_a_compiled_curve_loads_only_numba(tmp_path):
    loaded = loaded_after("import os\nos.environ['VIRTUAL_LAB_JIT'] = 'always'\n" + cli(CURVE), tmp_path)
    assert "numba" in loaded  # the check sees what is loaded
    # numba imports the scipy package (its dependency check); virtual_lab._numba keeps its CPU
    # target from importing scipy.linalg (the BLAS check); nothing else of scipy
    assert loaded - {"numba", "scipy"} == set(), loaded


@pytest.mark.slow
def test_run_loads_no_unit_registry_plot_library_or_cluster(tmp_path):
    argv = ["run", str(ROOT / "protocols" / "tti_1966_stepdown.protocol"), "--out", str(tmp_path / "run.h5"),
            "--quiet"]
    loaded = loaded_after(cli(argv), tmp_path)
    assert {"h5py", "numba"} <= loaded  # the run file and the specimen: the check sees them
    assert loaded & {"pint", "matplotlib", "dask", "tqdm", "scipy.signal"} == set(), loaded


def test_the_records_rig_and_engine_load_no_pandas(tmp_path):
    # pandas is for the tables (``to_pandas``, the reduction, the report), not for writing a run
    loaded = loaded_after("import virtual_lab.records, virtual_lab.rig.rig, virtual_lab.protocols.engine", tmp_path)
    assert "h5py" in loaded  # the check sees what is loaded
    assert "pandas" not in loaded, loaded
    # nor scipy.linalg: the galvanometer's discretisation is in closed form (issue 11)
    assert loaded & {"scipy.optimize", "scipy.signal", "scipy.linalg"} == set(), loaded


def test_a_records_table_still_loads_pandas(tmp_path):
    code = ("from virtual_lab.records import CycleRecord\nimport numpy as np\n"
            "df = CycleRecord(repetition=1, time=np.array([0.0, 1.0]), traces={'load': np.array([0.0, 1e-3])})"
            ".to_pandas()\nassert list(df.columns) == ['time [s]', 'load trace [m]'], df.columns\n")
    assert "pandas" in loaded_after(code, tmp_path)
