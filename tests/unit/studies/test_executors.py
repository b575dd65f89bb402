"""Executors give bit-identical results in task order; bad input is refused; a failed study
leaves no partial result files."""

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.studies.executors import run_tasks
from virtual_lab.studies.factorial import curves_task
from virtual_lab.studies.output import StudyOutput

# tiny real tasks: two curves each of the loose planar array in one-dimensional compression
TASKS = [("loose-planar", form, "one-dimensional", [0.1, 0.2], [0.2, 0.3], [5e6, 1e7], [10.0, 20.0], 20.0, 5, f"t{i}")
         for i, form in enumerate(("published", "consistent", "published"))]


def _flat(results):
    return np.array([[r["eps1 [in/in]"], r["sigma3 [psi]"]] for rows in results for r in rows], float)


def test_serial_and_processes_bit_identical():
    a = _flat(run_tasks(curves_task, TASKS, executor="serial"))
    b = _flat(run_tasks(curves_task, TASKS, executor="processes", workers=2))
    assert a.tobytes() == b.tobytes()


@pytest.mark.slow
def test_dask_local_cluster_on_loopback_bit_identical():
    # a LocalCluster on 127.0.0.1 (no network beyond loopback), two worker processes
    a = _flat(run_tasks(curves_task, TASKS, executor="serial"))
    b = _flat(run_tasks(curves_task, TASKS, executor="dask", workers=2))
    assert a.tobytes() == b.tobytes()


@pytest.mark.slow
def test_dask_local_cluster_with_port_8787_taken():
    """distributed's default HTTP port held by another program (another cluster's dashboard)
    made the local cluster warn and move, an error under pytest; the executor asks for a free port."""
    import socket

    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:  # already held by another program: the case itself
        pass
    try:
        b = _flat(run_tasks(curves_task, TASKS[:1], executor="dask", workers=1))
    finally:
        holder.close()
    assert b.tobytes() == _flat(run_tasks(curves_task, TASKS[:1], executor="serial")).tobytes()


def test_unreachable_scheduler_is_a_clear_error(monkeypatch):
    import distributed

    real = distributed.Client

    def client(address, timeout):  # the executor's connect timeout (5 s) cut to 0.5 s: nothing listens on port 9
        assert timeout == "5s"
        return real(address, timeout="0.5s")

    monkeypatch.setattr(distributed, "Client", client)
    with pytest.raises(InputError) as info:
        run_tasks(curves_task, TASKS[:1], executor="dask", scheduler="tcp://127.0.0.1:9")
    assert info.value.field == "--scheduler"


@pytest.mark.parametrize("kwargs, field", [
    ({"executor": "threads"}, "--executor"),
    ({"executor": "serial", "scheduler": "tcp://127.0.0.1:8786"}, "--scheduler"),
    ({"executor": "processes", "workers": 0}, "--workers"),
])
def test_bad_executor_options(kwargs, field):
    with pytest.raises(InputError) as info:
        run_tasks(curves_task, TASKS[:1], **kwargs)
    assert info.value.field == field


def test_empty_sweep_is_refused():
    with pytest.raises(InputError) as info:
        run_tasks(curves_task, [], executor="serial")
    assert info.value.field == "sweep"


def test_failed_study_leaves_no_partial_files(tmp_path):
    out = tmp_path / "study"
    with pytest.raises(RuntimeError):
        with StudyOutput(out) as o:
            o.write_text("a.csv", "x\n")
            raise RuntimeError("boom")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    with StudyOutput(out) as o:
        o.write_text("a.csv", "x\n")
    assert (out / "a.csv").read_text() == "x\n"
    assert [p.name for p in tmp_path.iterdir()] == ["study"]
