"""The compiled PCHIP of the rig against scipy's PchipInterpolator (an independent
implementation of the same interpolant, Fritsch & Carlson 1980): equal to round-off."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from virtual_lab.rig._pchip import pchip


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [2, 3, 5, 25, 97])
def test_pchip_matches_scipy(seed, n):
    rng = np.random.default_rng([seed, n])
    x = np.cumsum(rng.uniform(0.1, 2.0, n))
    kind = seed % 3
    if kind == 0:  # monotone (the rig's branches)
        y = np.cumsum(rng.uniform(0.0, 1.0, n))
    elif kind == 1:  # with flat stretches and reversals
        y = np.round(rng.normal(size=n), 1)
    else:
        y = np.sin(x) * 1e-4
    xq = np.linspace(x[0] - 0.5, x[-1] + 0.5, 1001)
    ref = PchipInterpolator(x, y)(xq)
    np.testing.assert_allclose(pchip(x, y, xq), ref, rtol=1e-12, atol=1e-14 * max(1.0, np.abs(y).max()))


def test_pchip_hits_the_knots_and_stays_monotone():
    x = np.array([0.0, 1.0, 1.5, 4.0, 4.2])
    y = np.array([0.0, 0.1, 3.0, 3.1, 5.0])
    np.testing.assert_allclose(pchip(x, y, x), y, rtol=0, atol=1e-15)
    v = pchip(x, y, np.linspace(0, 4.2, 2000))
    assert np.all(np.diff(v) >= -1e-15)
