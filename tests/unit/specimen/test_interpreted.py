"""The kernels interpreted (``virtual_lab._numba``: a small job in a process without numba) give
the same doubles as compiled: every curve value, state, event and the model's state after it.

Why exact: the interpreted kernels are the same Python functions numba compiles, run on IEEE
doubles in the same order of operations; what could differ is listed in ``virtual_lab._numba``
(powers, the C library's cbrt/expm1/log1p against numpy's SIMD ones, numpy scalars) and each is
made the same on both sides.  A property test over random materials, confining pressures,
arrays, formulations, tangential laws and tests, with stress ranges that reach sliding onset
and collapse; derandomised (the same examples every run) and bounded to keep it to seconds.
``virtual-lab curve`` in a fresh process (interpreted, no numba) against the same command compiled:
tests/unit/test_cli_imports.py.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from virtual_lab import _numba
from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
ARRAYS = ("loose-planar", "dense-planar", "loose-3d")
FORMULATIONS = ("consistent", "published")
LAWS = ("mindlin-deresiewicz", "no-slip")
TESTS = ("triaxial", "one-dimensional", "proportional")


def _bits(a) -> bytes:
    return np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes()


def _run(mode, array, formulation, law, mat, test, sigma3, d, ratio):
    """(curve, model) in ``mode``, or the InputError's message."""
    with _numba.jit_mode(mode):
        model = make_model(array, formulation, mat, law)
        try:
            return drivers.run_test(model, test, sigma3, d, ratio), model
        except InputError as exc:
            return str(exc), model


def _model_state(model):
    if hasattr(model, "state") and hasattr(model.state, "ys"):
        st_ = model.state
        arrays = (model.eps, st_.ys, st_.ws, st_.nbk, st_.alpha, st_.delta, st_.slide, st_.dissipated, st_.T, st_.N,
                  st_.state, st_.stick_depth)
    else:
        arrays = (model.eps, model.s, model.slide, model._status, model.TL, model.alpha0, model.delta0)
    return [np.asarray(a).tobytes() for a in arrays]


def _events(curve):
    return [[(e.kind, e.step, sorted((k, float(v).hex()) for k, v in e.values.items()), e.detail) for e in ev]
            for ev in curve.events]


def assert_same(a, b):
    (ca, ma), (cb, mb) = a, b
    if isinstance(ca, str) or isinstance(cb, str):
        assert ca == cb
        return
    np.testing.assert_array_equal(ca.state, cb.state)
    np.testing.assert_array_equal(np.ma.getmaskarray(ca.eps1), np.ma.getmaskarray(cb.eps1))
    for name in ("sigma1", "sigma3", "dsigma1"):
        assert _bits(getattr(ca, name)) == _bits(getattr(cb, name)), name
    for name in ("eps1", "eps3"):
        assert _bits(getattr(ca, name).filled(0.0)) == _bits(getattr(cb, name).filled(0.0)), name
    assert _events(ca) == _events(cb)
    assert _model_state(ma) == _model_state(mb)


@settings(max_examples=30, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(array=st.sampled_from(ARRAYS), formulation=st.sampled_from(FORMULATIONS), law=st.sampled_from(LAWS),
       test=st.sampled_from(TESTS),
       E=st.floats(1e9, 3e11), nu=st.floats(0.0, 0.49), f=st.lists(st.floats(0.0, 0.9), min_size=1, max_size=2),
       r=st.floats(1e-4, 1e-2), sigma3=st.floats(0.5 * PSI, 40 * PSI), top=st.floats(0.05, 6.0),
       points=st.integers(2, 8), ratio=st.floats(0.0, 1.0))
def test_interpreted_curves_are_the_compiled_ones(array, formulation, law, test, E, nu, f, r, sigma3, top, points,
                                                 ratio):
    law = law if formulation == "consistent" else "mindlin-deresiewicz"  # the report's Eq 2.4 only
    mat = Material(E, nu, np.array(f), r)
    d = np.linspace(top / points, top, points) * sigma3  # to top x sigma3: sliding onset and collapse
    args = (array, formulation, law, mat, test, sigma3, d, ratio if test == "proportional" else None)
    assert_same(_run("never", *args), _run("always", *args))


def test_the_examples_reach_sliding_and_collapse():
    """The property test's range of stresses reaches both events (so it compares them)."""
    mat = Material(7e10, 0.2, np.array([0.2, 0.5]), 2.54e-3)
    args = ("loose-3d", "consistent", "mindlin-deresiewicz", mat, "triaxial", 10 * PSI,
            np.linspace(0.5, 6.0, 9) * 10 * PSI, None)
    a, ran_a = _python_frames(_run, "never", *args)
    kinds = {e.kind for ev in a[0].events for e in ev}
    assert {"sliding_onset", "collapse"} <= kinds, kinds
    b, ran_b = _python_frames(_run, "always", *args)
    assert_same(a, b)
    # the check compares two different runs: the kernels ran as Python functions in one only
    assert {"_kernels.py", "_path_kernels.py", "_libm.py"} <= ran_a and not ran_b & {"_kernels.py", "_path_kernels.py"}


def _python_frames(f, *args):
    """f(*args) and the file names of the Python functions it ran (called from Python)."""
    seen = set()

    def profile(frame, event, arg):
        # (numba's dispatcher reports a compiled call to a profiler as a frame without a caller)
        if event == "call" and frame.f_back is not None:
            seen.add(frame.f_code.co_filename.rsplit("/", 1)[-1])

    sys.setprofile(profile)
    try:
        out = f(*args)
    finally:
        sys.setprofile(None)
    return out, seen


def test_the_work_estimate_chooses_interpreted_only_for_small_jobs_without_numba(monkeypatch):
    mat = Material(7e10, 0.2, np.array([0.3, 0.4]), 2.54e-3)
    assert drivers.work(make_model("loose-3d", "consistent", mat), 100) == 200  # 2 sets, one family
    assert drivers.work(make_model("fcc", "consistent", mat), 100) == 600  # three (sign) classes
    assert drivers.work(make_model("loose-3d", "published", mat), 100) == 200
    assert "numba" in sys.modules  # the suite (tests/conftest.py)
    assert not _numba.runs_interpreted(1)  # numba imported: compiled
    with _numba.jit_mode("never"):
        assert _numba.runs_interpreted(10 ** 9)
    monkeypatch.delitem(sys.modules, "numba")
    monkeypatch.setattr(_numba, "_SPENT", [0.0])
    assert _numba.runs_interpreted(_numba.INTERPRETED_WORK)
    assert not _numba.runs_interpreted(_numba.INTERPRETED_WORK + 1)
    # small jobs count together: once they reach the limit, the next one is compiled
    with _numba.job(_numba.INTERPRETED_WORK - 10) as interpreted:
        assert interpreted and _numba.interpreted_now()
    assert not _numba.interpreted_now()
    assert _numba.runs_interpreted(10) and not _numba.runs_interpreted(11)
    with _numba.jit_mode("always"):
        assert not _numba.runs_interpreted(1)


@pytest.mark.parametrize("value", ["sometimes", "0"])
def test_a_bad_mode_names_the_variable_the_value_and_the_choices(monkeypatch, value):
    monkeypatch.setenv(_numba.JIT_VARIABLE, value)
    with pytest.raises(InputError, match=f"VIRTUAL_LAB_JIT = '{value}' is invalid: allowed one of auto, always, never"):
        _numba.current_mode()
    with pytest.raises(InputError, match="jit mode"):
        with _numba.jit_mode("fast"):
            pass


def test_lazy_kernels_forward_to_their_dispatchers():
    """A reference taken before numba was imported (a lazy kernel) calls and inspects the
    dispatcher; the module's own name is the dispatcher (no layer on the compiled calls)."""
    from virtual_lab.specimen import _libm

    _numba.materialise()
    lazy = [k for k in _numba._REGISTRY if k.__qualname__ == "_cbrt" and k.__module__ == _libm.__name__][0]
    assert type(_libm._cbrt) is not _numba.LazyKernel and lazy.compiled() is _libm._cbrt
    out = np.empty(1)
    lazy(np.array([27.0]), out)
    # a kernel defined after that is a plain dispatcher, which an interpreted job still runs as Python
    @_numba.nb.njit(cache=False)
    def late(x):
        return math.pow(x, 2.0 / 3.0)

    assert type(late) is not _numba.LazyKernel
    with _numba.jit_mode("never"), _numba.job(1):
        assert type(_numba.called(late)) is _numba.LazyKernel and _numba.called(late)(-8.0) != _numba.called(late)(-8.0)
    assert out[0] == math.cbrt(27.0) and lazy.py_func is _libm._cbrt.py_func and lazy.signatures == _libm._cbrt.signatures


def test_the_kernels_use_only_what_both_sides_compute_alike():
    """What the interpreted kernels may call (``virtual_lab._numba``): numpy's array constructors
    and exact operations, the C library's functions through math (or the numpy names that the
    interpreted mode maps to math), and no ``**`` (numba multiplies for an integer exponent,
    CPython calls pow; a negative base to a fractional power is complex in CPython)."""
    import ast
    from pathlib import Path

    import virtual_lab.specimen as spec

    allowed_np = {"array", "empty", "zeros", "ones", "full", "int64", "bool_", "inf", "isfinite", "cbrt", "expm1",
                  "log1p"}
    allowed_math = {"sqrt", "pow", "isfinite"}
    kernels = 0
    for name in ("_kernels", "_path_kernels", "_published_kernels", "_libm"):
        tree = ast.parse((Path(spec.__file__).parent / f"{name}.py").read_text())
        for fn in tree.body:
            if not (isinstance(fn, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in fn.decorator_list)):
                continue
            kernels += 1
            for node in ast.walk(fn):
                assert not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow)), (name, fn.name)
                if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                    if node.value.id == "np":
                        assert node.attr in allowed_np, (name, fn.name, node.attr)
                    elif node.value.id == "math":
                        assert node.attr in allowed_math, (name, fn.name, node.attr)
    assert kernels > 50  # the check sees the kernels


@pytest.mark.parametrize("array", ["loose-3d", "fcc"])
def test_an_unload_reload_stress_path_is_the_compiled_one(array):
    """Arbitrary stress paths go through the same driver: load, unload, reload past the first peak."""
    amp = np.r_[np.linspace(0, 8, 6), np.linspace(8, 1, 5)[1:], np.linspace(1, 12, 6)[1:]]
    pts = np.stack([20 * PSI + amp * PSI, np.full(amp.size, 20 * PSI)], axis=1)
    mat = Material(7e10, 0.2, np.array([0.3, 0.5]), 2.54e-3)

    def run(mode):
        with _numba.jit_mode(mode):
            model = make_model(array, "consistent", mat)
            return drivers.stress_path(model, 20 * PSI, pts), model

    assert_same(run("never"), run("always"))


@pytest.mark.parametrize("law", LAWS)
def test_a_contact_path_is_the_compiled_one(law):
    """``contact_path`` (``virtual-lab contact``, ``virtual_lab.contact``) runs in a job too:
    loading, unloading, reversals, sliding and opening, both laws."""
    from virtual_lab.specimen.contact import contact_path

    k = np.arange(60)
    N = np.r_[80 + 60 * np.sin(k / 6.0) + k, np.linspace(140, -5, 8)]
    T = np.r_[40 * np.sin(k / 4.0), np.zeros(8)]
    mat = Material(7e10, 0.2, 0.3, 2.54e-3)
    with _numba.jit_mode("never"):
        a = contact_path(mat, N, T, law)
    with _numba.jit_mode("always"):
        b = contact_path(mat, N, T, law)
    assert a.keys() == b.keys()
    for key in a:
        assert np.asarray(a[key]).tobytes() == np.asarray(b[key]).tobytes(), key
    assert {"sliding", "open"} <= set(a["state"]), set(a["state"])
