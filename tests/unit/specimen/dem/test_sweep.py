"""A sweep over DEM packings on the study executors: one LAMMPS instance per task.

Two tiny loose-3d lattices (48 spheres, two radii) on a local Dask cluster of two worker
processes give the same curves, bit for bit, as the same tasks run one after the other in this
process: each task builds its own LAMMPS instance from its packing file, and LAMMPS on one rank
is deterministic.  The two lattices differ only in scale, and Hertz–Mindlin strains at a given
stress do not depend on the sphere size (α/r ∝ (p r² / E* √r)^{2/3} / r), so their strains agree
within the servo's criterion: a stress error of 1e-6 of σ1 = 32 psi is 1.6e-5 of the 2-psi
increment, hence rel 1e-4.
"""

import functools

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.dem.parallel import sweep

pytest.importorskip("lammps")
pytest.importorskip("distributed")

from virtual_lab.specimen.dem.packing import lattice_packing, save_packing  # noqa: E402
from virtual_lab.specimen.dem.servo import ServoSettings  # noqa: E402
from virtual_lab.studies.executors import run_tasks  # noqa: E402

PSI = 6894.757293168


def _lattice(tmp_path, radius, name):
    pk = lattice_packing("loose-3d", radius, cells=2)
    pk.metadata["material"] = {"modulus": 10e6 * PSI, "poisson": 0.2, "friction": 0.2}
    return save_packing(pk, tmp_path / name)


def test_dask_sweep_equals_serial(tmp_path):
    files = [_lattice(tmp_path, 0.00254, "a.npz"), _lattice(tmp_path, 0.00127, "b.npz")]
    servo = ServoSettings(stress_tol=1e-6, force_tol=1e-6)
    here = sweep(files, "triaxial", 30 * PSI, [2 * PSI], servo=servo)
    dask = sweep(files, "triaxial", 30 * PSI, [2 * PSI], servo=servo,
                 runner=functools.partial(run_tasks, executor="dask", workers=2))
    assert [r["packing"] for r in dask] == [str(f) for f in files]
    for a, b in zip(here, dask):
        assert a["rows"] == b["rows"]
        assert all(r["converged"] for r in b["servo"])
    # same lattice, half the size: the same strains (Hertz scales out of the strains)
    e = [r["rows"][0]["eps1"] for r in dask]
    assert e[1] == pytest.approx(e[0], rel=1e-4) and e[0] > 0


def test_sweep_needs_packing_files(tmp_path):
    with pytest.raises(InputError):
        sweep([], "triaxial", 30 * PSI, [2 * PSI])
    with pytest.raises(InputError):
        sweep([tmp_path / "missing.npz"], "triaxial", 30 * PSI, [2 * PSI])
