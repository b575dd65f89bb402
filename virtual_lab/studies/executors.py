"""Executors for study sweeps: serial, local processes, or a Dask distributed cluster.

Every study is a list of independent tasks ``fn(*args)`` whose arguments carry everything
they need, seeds included; results come back in task order, so every executor gives
bit-identical results.  ``fn`` must be a module-level function (picklable).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence

from ..errors import InputError

EXECUTORS = ("serial", "processes", "dask")


def _progress(total, desc, quiet):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="task", dynamic_ncols=True, leave=False)


def run_tasks(fn: Callable, tasks: Sequence[tuple], *, executor: str = "processes", scheduler: str | None = None,
              workers: int | None = None, desc: str = "", quiet: bool = True) -> list[Any]:
    """Run ``fn(*t)`` for every task; results in task order."""
    if executor not in EXECUTORS:
        raise InputError("--executor", executor, "one of " + ", ".join(EXECUTORS))
    if scheduler is not None and executor != "dask":
        raise InputError("--scheduler", scheduler, "only with --executor dask")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError("--workers", workers, "an integer >= 1")
    tasks = list(tasks)
    if not tasks:
        raise InputError("sweep", "empty", "at least one task")
    bar = _progress(len(tasks), desc, quiet)
    try:
        if executor == "serial":
            out = []
            for t in tasks:
                out.append(fn(*t))
                if bar is not None:
                    bar.update(1)
            return out
        if executor == "processes":
            n = workers or min(os.cpu_count() or 1, len(tasks))
            if n == 1:
                return run_tasks(fn, tasks, executor="serial", desc=desc, quiet=True)
            from concurrent.futures import ProcessPoolExecutor  # multiprocessing: not for --help

            with ProcessPoolExecutor(max_workers=n) as pool:
                futs = [pool.submit(fn, *t) for t in tasks]
                out = []
                for f in futs:  # in task order
                    out.append(f.result())
                    if bar is not None:
                        bar.update(1)
            return out
        return _run_dask(fn, tasks, scheduler, workers, bar)
    finally:
        if bar is not None:
            bar.close()


def _run_dask(fn, tasks, scheduler, workers, bar):
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a dependency of the package
        raise InputError("--executor", "dask", "the dask[distributed] package installed") from None
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout="5s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError("--scheduler", scheduler, f"a reachable Dask scheduler address ({type(exc).__name__})") from None
        else:
            # no dashboard; the scheduler's HTTP server (health checks) on a free loopback port, not
            # on 8787, which another program may hold (distributed then warns and moves)
            cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None, silence_logs=50,
                                   scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
            client = Client(cluster)
        try:
            futs = [client.submit(fn, *t, pure=False) for t in tasks]
            out = []
            for f in futs:
                out.append(f.result())
                if bar is not None:
                    bar.update(1)
            return out
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
