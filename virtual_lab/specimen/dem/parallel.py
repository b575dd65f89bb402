"""Curves of the DEM specimen on several MPI ranks (issue 14, item 6).

LAMMPS decomposes the cell spatially over its ranks; the Python that drives it must run on every
rank (every quantity the engine returns is a global reduction, so every rank takes the same
decisions).  :func:`run_curve` with ``ranks > 1`` therefore starts ``mpiexec -n ranks python -m
virtual_lab.specimen.dem.parallel JOB`` (``mpiexec`` of the MPICH wheel), each rank runs the
driver on its own share of the cell, and rank 0 writes the result, which the caller reads back.
With ``ranks = 1`` the curve runs in this process.

The result is the ``curve`` JSON contract of the arrays (``rows`` and ``events``, SI) plus the
servo's report of every stress point (``servo``) and the ranks it ran on.

**Sweeps over packings** (:func:`sweep`): one task per packing file, :func:`curve_task`, a
module-level (picklable) function that starts its own LAMMPS instance (or its own ``mpiexec``
with ``ranks > 1``) in whatever process runs it.  The tasks go to a ``runner(fn, tasks)`` that
returns the results in task order: the study executors
(``functools.partial(virtual_lab.studies.executors.run_tasks, executor="dask")``, ``"processes"``
or ``"serial"``) — this package may not import the studies (DESIGN.md, "Packages and their boundaries"), so the caller hands
the executor in; without one the tasks run here, one after the other.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from ...errors import InputError, VirtualLabError
from .engine import WORKDIR_VARIABLE, mpiexec_path
from .servo import ServoSettings

MAX_RANKS = 1024


class ParallelRunFailed(VirtualLabError):
    """The ranks under mpiexec did not produce a result."""


def _curve(job: dict) -> dict:
    """Run the job's curve in this process (every rank of an MPI run calls it)."""
    from ..drivers import run_test
    from ..factory import make_specimen

    settings = None if job.get("servo") is None else ServoSettings(**job["servo"])
    model = make_specimen("dem", packing=job["packing"], modulus=job.get("modulus"), poisson=job.get("poisson"),
                          friction=job.get("friction"), servo=settings)
    try:
        curve = run_test(model, job["test"], job["sigma3"], np.asarray(job["dsigma1"], float), job.get("ratio"))
        return {"test": job["test"], "rows": curve.rows(0), "events": [e.to_dict() for e in curve.events[0]],
                "servo": model.reports, "ranks": int(model.engine.ranks), "rank": int(model.engine.rank)}
    finally:
        model.close()


def run_curve(packing: str, test: str, sigma3: float, dsigma1, *, ranks: int = 1, ratio=None, modulus=None,
              poisson=None, friction=None, servo: ServoSettings | None = None, timeout: float | None = None) -> dict:
    """The curve of the DEM specimen on the packing file ``packing`` (the drivers' ``test``,
    ``sigma3`` [Pa], ``dsigma1`` [Pa] list, ``ratio``), on ``ranks`` MPI ranks (module docstring)."""
    if isinstance(ranks, bool) or not isinstance(ranks, (int, np.integer)) or not 1 <= int(ranks) <= MAX_RANKS:
        raise InputError("ranks", ranks, f"an integer 1 <= N <= {MAX_RANKS}")
    job = {"packing": os.path.abspath(os.fspath(packing)), "test": test, "sigma3": float(sigma3),
           "dsigma1": [float(x) for x in np.atleast_1d(np.asarray(dsigma1, float))], "ratio": ratio,
           "modulus": modulus, "poisson": poisson, "friction": friction,
           "servo": None if servo is None else servo.to_dict()}
    if int(ranks) == 1:
        return _curve(job)
    with tempfile.TemporaryDirectory(prefix="vl-dem-mpi-") as tmp:
        job_file = os.path.join(tmp, "job.json")
        with open(job_file, "w") as fh:
            json.dump(job, fh)
        work = os.path.join(tmp, "work")
        os.makedirs(work)
        env = dict(os.environ, **{WORKDIR_VARIABLE: work})
        cmd = [mpiexec_path(), "-n", str(int(ranks)), sys.executable, "-m", __name__, job_file]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        result_file = job_file + ".result"
        if done.returncode != 0 or not os.path.exists(result_file):
            tail = " | ".join((done.stderr or done.stdout).strip().splitlines()[-3:])
            raise ParallelRunFailed(f"mpiexec -n {ranks} ended with status {done.returncode}: {tail}")
        with open(result_file) as fh:
            return json.load(fh)


def curve_task(packing: str, test: str, sigma3: float, dsigma1, ranks: int = 1, ratio=None,
               servo: dict | None = None) -> dict:
    """One task of a sweep: :func:`run_curve` on one packing file (``servo`` the
    :class:`~.servo.ServoSettings` as a dict, so that the task pickles as plain data); the result
    carries the packing's path."""
    settings = None if servo is None else ServoSettings(**servo)
    out = run_curve(packing, test, sigma3, dsigma1, ranks=ranks, ratio=ratio, servo=settings)
    out["packing"] = os.path.abspath(os.fspath(packing))
    return out


def sweep(packings, test: str, sigma3: float, dsigma1, *, ranks: int = 1, ratio=None,
          servo: ServoSettings | None = None, runner=None) -> list[dict]:
    """The curve of every packing file in ``packings`` (module docstring), in their order;
    ``runner(fn, tasks)`` an executor (default: in this process, one after the other)."""
    files = [os.path.abspath(os.fspath(p)) for p in packings]
    if not files:
        raise InputError("packings", [], "at least one packing file")
    for f in files:
        if not os.path.isfile(f):
            raise InputError("packings", f, "existing packing files")
    settings = None if servo is None else servo.to_dict()
    tasks = [(f, test, float(sigma3), [float(x) for x in np.atleast_1d(np.asarray(dsigma1, float))], int(ranks),
              ratio, settings) for f in files]
    if runner is None:
        return [curve_task(*t) for t in tasks]
    return list(runner(curve_task, tasks))


def _main(job_file: str) -> int:
    with open(job_file) as fh:
        job = json.load(fh)
    result = _curve(job)
    if result["rank"] == 0:
        tmp = job_file + ".result.part"
        with open(tmp, "w") as fh:
            json.dump(result, fh, allow_nan=False)
        os.replace(tmp, job_file + ".result")
    return 0


if __name__ == "__main__":  # pragma: no cover - runs under mpiexec
    sys.exit(_main(sys.argv[1]))
