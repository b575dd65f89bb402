"""CPU time of every test of the suite: a pytest plugin (not a test; tests/benchmarks is not collected).

    NUMBA_CACHE_DIR=$(mktemp -d) CPUTIME_OUT=cold.txt PYTHONPATH=$PWD:tests/benchmarks \
        python -m pytest -p suite_cputime -q -p no:cacheprovider

writes, most expensive first, each test's CPU [s] (getrusage of the process and its reaped children
around the test), wall [s] and bytes written by the pytest process [MB] (docs/performance.md
"Test suite").
"""

import os
import resource
import time

import pytest

_rows = {}


def _wbytes():
    try:
        with open("/proc/self/io") as f:
            return int(next(line for line in f if line.startswith("wchar")).split()[1])
    except (OSError, StopIteration):
        return 0


def _cpu():
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    c0, w0, b0 = _cpu(), time.perf_counter(), _wbytes()
    yield
    _rows[item.nodeid] = (_cpu() - c0, time.perf_counter() - w0, _wbytes() - b0)


def pytest_sessionfinish(session, exitstatus):
    out = os.environ.get("CPUTIME_OUT")
    if not out:
        return
    rows = sorted(_rows.items(), key=lambda kv: -kv[1][0])
    tot_c = sum(v[0] for v in _rows.values()); tot_w = sum(v[1] for v in _rows.values())
    with open(out, "w") as f:
        f.write(f"tests {len(rows)} cpu {tot_c:.1f} s wall {tot_w:.1f} s\n")
        for k, (c, w, b) in rows:
            f.write(f"{c:8.2f} {w:8.2f} {b / 1e6:9.1f} {k}\n")
