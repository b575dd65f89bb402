"""virtual_lab.hardware.recurrence.lfilter against scipy.signal.lfilter, bit for bit.

The rig runs its recursive filters (galvanometer, bridge-balance drift, cell bedding creep)
through the compiled copy so that a run need not import scipy.signal; the copy must give the
same doubles, or every run file would change.  Exact equality (NaN equal to NaN), no tolerance:
random first- to third-order filters with and without initial conditions, a[0] = 1 and not,
signals over ten decades, and the galvanometer's own exact discretisations on long signals.
"""

import numpy as np
import pytest

scipy_signal = pytest.importorskip("scipy.signal")

from virtual_lab.errors import InputError  # noqa: E402
from virtual_lab.hardware.galvanometer import discretise  # noqa: E402
from virtual_lab.hardware.recurrence import lfilter  # noqa: E402


def _equal(p, q) -> bool:
    return np.array_equal(p, q, equal_nan=True)


def test_random_filters_give_scipys_doubles():
    rng = np.random.default_rng(20261217)
    for trial in range(600):
        b = rng.normal(size=rng.integers(1, 4))
        a = rng.normal(size=rng.integers(2, 4))
        if trial % 2:
            a[0] = 1.0
        x = rng.normal(size=rng.integers(1, 200)) * 10.0 ** rng.uniform(-5, 5)
        zi = rng.normal(size=max(a.size, b.size) - 1)
        with np.errstate(all="ignore"):  # a few random filters are unstable: inf and NaN alike
            y_ref, zf_ref = scipy_signal.lfilter(b, a, x, zi=zi)
            y, zf = lfilter(b, a, x, zi=zi)
            assert _equal(y, y_ref) and _equal(zf, zf_ref), (trial, b, a)
            assert _equal(lfilter(b, a, x), scipy_signal.lfilter(b, a, x)), (trial, b, a)


@pytest.mark.parametrize("frequency, damping, dt", [(1650.0, 0.64, 1e-4), (100.0, 0.6, 5e-4), (3300.0, 0.7, 2e-5)])
def test_galvanometer_discretisations_give_scipys_doubles(frequency, damping, dt):
    disc = discretise(frequency, damping, dt)
    rng = np.random.default_rng(7)
    u = 1.0 + np.cumsum(rng.normal(size=20_000)) * 1e-3
    zi = disc.initial_conditions(np.array([1.0, 0.0]), u[0])
    y_ref, zf_ref = scipy_signal.lfilter(disc.b, disc.a, u, zi=zi)
    y, zf = lfilter(disc.b, disc.a, u, zi=zi)
    assert np.array_equal(y, y_ref) and np.array_equal(zf, zf_ref)


def test_first_order_drift_filter_gives_scipys_doubles():
    drive = np.random.default_rng(3).normal(size=5000)
    assert np.array_equal(lfilter([1.0], [1.0, -0.999], drive), scipy_signal.lfilter([1.0], [1.0, -0.999], drive))


def test_the_input_is_not_modified_and_shapes_are_checked():
    x = np.arange(5.0)
    zi = np.array([0.5])
    lfilter([1.0], [1.0, -0.5], x, zi=zi)
    assert np.array_equal(x, np.arange(5.0)) and zi[0] == 0.5
    with pytest.raises(InputError, match="zi"):
        lfilter([1.0], [1.0, -0.5], x, zi=[1.0, 2.0])
    with pytest.raises(InputError, match="lfilter"):
        lfilter([1.0], [1.0], x)  # not recursive: not what the rig uses
    with pytest.raises(InputError, match="lfilter"):
        lfilter([1.0], [0.0, 1.0], x)
