"""The rig's time grid and its derivative: ``gradient`` is numpy.gradient bit for bit (its
coefficients computed once per grid), on grids whose steps differ in the last bit (arange/rate
at 2 kHz) and on exactly uniform ones (rate 1024 Hz)."""

import numpy as np

from virtual_lab.rig.grid import gradient, time_grid


def test_time_grid_is_shared_and_read_only():
    t = time_grid(4000, 2000.0)
    assert t is time_grid(4000, 2000.0) and not t.flags.writeable
    assert t.tobytes() == (np.arange(4000) / 2000.0).tobytes()


def test_gradient_is_numpys():
    rng = np.random.default_rng(1)
    for n, rate in ((4000, 2000.0), (20000, 10000.0), (10, 3.0), (4096, 1024.0)):
        t = time_grid(n, rate)
        for _ in range(4):
            f = rng.normal(size=n) * 10.0 ** rng.uniform(-9, 3)
            assert gradient(f, t).tobytes() == np.gradient(f, t).tobytes()
    t = np.arange(7.0) ** 1.5  # a writeable, non-uniform grid: not remembered, the same answer
    f = rng.normal(size=7)
    assert gradient(f, t).tobytes() == np.gradient(f, t).tobytes()
