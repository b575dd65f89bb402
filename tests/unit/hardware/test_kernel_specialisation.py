"""Each compiled hardware kernel is called with one set of argument types, whatever the caller holds.

numba compiles (and caches, and loads in every process) one specialisation per set of argument
types, and an array's writability is part of its type: the rig's time grid is read-only, a
caller's array usually is not.  Each kernel below was compiled twice in a run or in the tests
(issue 11); its Python wrapper now passes the arrays in one form.  The kernels are wrapped to
record ``numba.typeof`` of what they are given, so the test does not depend on what other tests
compiled before it (a kernel's ``signatures`` is process-wide).
"""

import numba
import numpy as np
import pytest

from virtual_lab.hardware import bridge, hydraulics, recurrence, timer
from virtual_lab.hardware.deflection import DeflectionTransducer
from virtual_lab.hardware.hydraulics import HydraulicParams, LoadPath, RamHydraulics
from virtual_lab.hardware.load_cell import LoadCell
from virtual_lab.hardware.timer import SolenoidValve
from virtual_lab.hardware.validation import read_only


@pytest.fixture
def seen(monkeypatch):
    """kernel name -> set of argument type tuples it was called with (through its module)."""
    types: dict[str, set] = {}

    def spy(module, name):
        kernel = getattr(module, name)

        def call(*args):
            types.setdefault(name, set()).add(tuple(numba.typeof(a) for a in args))
            return kernel(*args)

        monkeypatch.setattr(module, name, call)

    for module, name in ((bridge, "_linear_bridge_ratio"), (timer, "_limit"), (hydraulics, "_trapezoid"),
                         (hydraulics, "_trapezoid_on_schedule"), (recurrence, "_filter")):
        spy(module, name)
    return types


def _both(x):
    """x writeable and read-only."""
    x = np.array(x, dtype=float)
    ro = x.copy()
    ro.flags.writeable = False
    return x, ro


def test_bridge_kernel_one_specialisation(seen):
    for transducer, x in ((LoadCell(), np.linspace(0.0, 2000.0, 7)), (DeflectionTransducer(), np.linspace(0, 1e-4, 7))):
        a, b = (transducer.ratio(v) for v in _both(x))
        np.testing.assert_array_equal(a, b)
    assert len(seen["_linear_bridge_ratio"]) == 1, seen


def test_valve_and_trapezoid_one_specialisation(seen):
    s = SolenoidValve().schedule([0.02], [0.08], 0.1)
    x = np.linspace(0.0, 6e-4, 25)
    path = LoadPath(x, 4e7 * x + 2e10 * x**2)
    ram = RamHydraulics(HydraulicParams()).with_solver("trapezoid")
    drives = [ram.drive(t, opening, path) for t in _both(np.arange(200) / 2000.0) for opening in (s, s(t))]
    for d in drives[1:]:
        np.testing.assert_array_equal(drives[0].displacement, d.displacement)
    for t in _both(np.arange(200) / 2000.0):
        s.limit(t, side="left")
    assert len(seen["_limit"]) == 1 and len(seen["_trapezoid"]) == 1, seen
    assert len(seen["_trapezoid_on_schedule"]) == 1, seen


def test_filter_one_specialisation(seen):
    x = np.random.default_rng(0).normal(size=50)
    outs = []
    for b, a in zip(_both([0.2, 0.3]), _both([1.0, -0.5])):
        for xx in _both(x):
            outs.append(recurrence.lfilter(b, a, xx, [0.1])[0])
            outs.append(recurrence.lfilter(b[:1], a, xx, [0.1])[0])  # the general path (padded coefficients)
    np.testing.assert_array_equal(outs[0], outs[2])
    assert len(seen["_filter"]) == 1, seen


def test_read_only_views_without_copying():
    x = np.arange(4.0)
    v = read_only(x)
    assert not v.flags.writeable and v.base is x and x.flags.writeable
    assert read_only(v) is v
    assert read_only([1, 2]).dtype == np.float64
