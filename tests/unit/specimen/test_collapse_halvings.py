"""The drivers' halvings locating a collapse follow the model's ``collapse_halvings``
(specimen/drivers.py ``_halvings``; the DEM specimen's random packings use 4: each halving is a
servo solve, a failing one the servo's whole budget)."""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.models import ELASTIC

LIMIT = 13.3  # the stub's strength: no equilibrium at σ1 − σ3 > LIMIT [Pa]


class Stub:
    """A linear specimen with a strength: the reference driver's interface, counting solves."""

    P = 1

    def __init__(self, halvings=None):
        if halvings is not None:
            self.collapse_halvings = halvings
        self.eps = np.zeros((1, 2))
        self._s = np.zeros((1, 2))
        self.solves = 0

    def hydrostatic(self, p):
        self._s[:] = p
        self.eps[:] = 1e-3 * np.asarray(p, float)[:, None]
        return np.ones(1, bool)

    def solve_stress(self, s1, s3, active=None):
        self.solves += 1
        ok = (np.asarray(s1) - np.asarray(s3)) <= LIMIT
        if ok.all():
            self._s[:, 0], self._s[:, 1] = s1, s3
            self.eps[:, 0] = 1e-3 * self._s[:, 0]
            self.eps[:, 1] = 1e-3 * self._s[:, 1]
        return np.atleast_1d(ok)

    def stress(self):
        return self._s.copy()

    def status(self):
        return np.full(1, ELASTIC)

    def open_contacts(self):
        return np.zeros(1, int)


@pytest.mark.parametrize("halvings", [None, 4, 0])
def test_collapse_located_to_the_step_over_two_to_the_halvings(halvings):
    model = Stub(halvings)
    curve = drivers.run_test(model, "triaxial", 10.0, np.array([4.0, 8.0, 12.0, 16.0]))
    n = drivers._BISECT if halvings is None else halvings
    (collapse,) = [e for e in curve.events[0] if e.kind == "collapse"]
    # the last carried stress below the strength, at most one step / 2^n under it
    assert LIMIT - 4.0 / 2**n <= collapse.values["dsigma1"] <= LIMIT
    assert model.solves == 4 + n  # the four requested points and one solve per halving
    assert curve.state_names()[-1] == "failed"


@pytest.mark.parametrize("bad", [-1, 61, 2.5, True])
def test_bad_collapse_halvings_refused(bad):
    with pytest.raises(InputError, match="collapse_halvings"):
        drivers.run_test(Stub(bad), "triaxial", 10.0, np.array([4.0]))
