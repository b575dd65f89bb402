"""virtual_lab.specimen._libm: the Python-level paths' powers, cube roots, expm1 and log1p are the
C library's, as the compiled kernels' are, whatever SIMD target numpy dispatched to.

Why: on a CPU with AVX-512 numpy computes ``a ** p``, ``np.cbrt``, ``np.expm1`` and ``np.log1p``
on arrays by vectorised approximations that differ from the C library in the last bit for a few
per cent of arguments (seen on this project's machines: 4.9 % of 10⁵ doubles for ``** (2/3)``),
which made the per-point drivers' answers differ by an ulp from the compiled paths'
(tests/unit/specimen/test_compiled_drivers.py, test_published_path.py).  Python's ``math``
module calls the C library on scalars, so it is the independent reference here; equality is
exact because both call the same function on the same double.
"""

import math

import numpy as np
import pytest

from virtual_lab.specimen import _libm

RNG = np.random.default_rng(20261225)
X = np.concatenate([RNG.uniform(1e-6, 1e6, 4000), RNG.uniform(0.0, 1.0, 4000), [0.0, 1.0, 2.0, 1e-300, 1e100]])


@pytest.mark.parametrize("p", [2.0 / 3.0, 1.0 / 3.0, 1.5, 3.0])
def test_power_is_the_c_library_pow(p):
    got = _libm.power(X, p)
    want = np.array([math.pow(v, p) for v in X])
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name, ref, xs", [
    ("cbrt", math.cbrt, np.concatenate([X, -X, [1e300, -1e300]])),
    ("expm1", math.expm1, np.concatenate([RNG.uniform(-40.0, 40.0, 4000), RNG.uniform(-1e-8, 1e-8, 1000)])),
    ("log1p", math.log1p, np.concatenate([RNG.uniform(-0.999999, 10.0, 4000), RNG.uniform(-1e-8, 1e-8, 1000)])),
])
def test_functions_are_the_c_library(name, ref, xs):
    got = getattr(_libm, name)(xs)
    want = np.array([ref(v) for v in xs])
    np.testing.assert_array_equal(got, want)


def test_shapes_and_numbers_as_the_ufuncs():
    a = X[:12].reshape(3, 4)
    assert _libm.cbrt(a).shape == (3, 4)
    assert _libm.power(a.T, 0.5).shape == (4, 3)  # a non-contiguous view
    np.testing.assert_array_equal(_libm.power(a.T, 0.5), np.array([[math.pow(v, 0.5) for v in row] for row in a.T]))
    one = _libm.cbrt(8.0)
    assert isinstance(one, np.floating) and one == 2.0
    assert np.shape(_libm.log1p(np.float64(0.5))) == ()
    # the limits the contact law relies on: log1p(-1) = -inf, expm1(-inf) = -1 (no exception)
    assert _libm.log1p(-1.0) == -np.inf
    assert _libm.expm1(-np.inf) == -1.0


SPECIAL = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -1.0, -2.0, -1e-300, 710.0, 1e308, -0.5])


@pytest.mark.parametrize("name, args", [("cbrt", ()), ("expm1", ()), ("log1p", ()), ("power", (2.0 / 3.0,)),
                                        ("power", (-1.5,)), ("power", (3.0,))])
def test_the_interpreted_kernels_are_the_compiled_ones(name, args):
    """Interpreted (``virtual_lab._numba``: Python's math module, with the C library's NaN and inf
    where math raises) against compiled, bit for bit, special values included."""
    from virtual_lab._numba import jit_mode, job

    xs = np.concatenate([X[::8], -X[::8], SPECIAL])
    with jit_mode("always"):
        compiled = getattr(_libm, name)(xs, *args)
    with jit_mode("never"), job(1):
        interpreted = getattr(_libm, name)(xs, *args)
    # every number bit for bit; a NaN is a NaN (its sign and payload bits are the C library's
    # choice: log1p(-2) is -nan in glibc, math's domain error gives nan)
    nan = np.isnan(compiled)
    assert np.array_equal(nan, np.isnan(interpreted)) and nan.sum() > 0
    assert compiled[~nan].tobytes() == interpreted[~nan].tobytes()
