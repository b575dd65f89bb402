"""The published formulation's driver curves in one compiled call (``_published_kernels.path``)
against the per-point driver (``PublishedModel`` with ``reference = True``): the same doubles,
events included.

Why bit for bit: ``solve_stress`` is a closed form set by set, and ``PublishedModel._solve_oned``
iterates all the sets it is given in lockstep
until the last has converged, so the compiled path passes the same sets together (those alive
at a level; those whose sliding onset or collapse is located at it) and writes every numpy
expression out in the same order with the same elementary functions (cbrt, expm1, log1p are the
C library's in both).  The factorial protocol's run file holds these curves, and the regression
check compares run files bit for bit (tests/regression/compare_runs.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen import drivers
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model
from virtual_lab.studies.factorial import FACTORIALS, SIGMA3, TABLE_V3

PSI = 6894.757293168


def _grid(F, nu, E_psi, s3_psi):
    g = np.meshgrid(np.array(F), np.array(nu), np.array(E_psi) * PSI, np.array(s3_psi) * PSI, indexing="ij")
    return Material(E=g[2].ravel(), nu=g[1].ravel(), f=g[0].ravel(), r=0.00254), g[3].ravel()


def _factorial(name):
    array, test, F, nu, E, to = FACTORIALS[name]
    return array, test, _grid(F, nu, E, SIGMA3), np.linspace(to / 50, to, 50)


CASES = {
    # every grid of the factorial study (Figure 4.11: 480 sets, one-dimensional; 4.12 and 4.13
    # triaxial through sliding to collapse), a dense planar one-dimensional grid, Table V.3
    **{name: _factorial(name) for name in FACTORIALS},
    "dense planar": ("dense-planar", "one-dimensional", _grid((0.2, 0.35, 0.5), (0.2, 0.49), (5e6, 13e6), SIGMA3),
                     np.linspace(1, 50, 25)),
    "Table V.3": ("loose-3d", "one-dimensional", _grid((0.2,), (0.2,), (5e6,), (5.0,)), np.array([row[0] for row in TABLE_V3])),
    "proportional": ("loose-planar", "proportional", _grid((0.1, 0.3), (0.2,), (8e6,), SIGMA3), np.linspace(0.5, 40, 30)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_published_path_equals_the_per_point_driver(case):
    array, test, (mat, s3), d = CASES[case]
    new, ref = make_model(array, "published", mat), make_model(array, "published", mat)
    ref.reference = True
    a = drivers.run_test(new, test, s3, d * PSI, ratio=0.3)
    b = drivers.run_test(ref, test, s3, d * PSI, ratio=0.3)
    for name in ("sigma1", "sigma3", "state"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("eps1", "eps3"):
        np.testing.assert_array_equal(np.ma.getmaskarray(getattr(a, name)), np.ma.getmaskarray(getattr(b, name)))
        np.testing.assert_array_equal(getattr(a, name).filled(np.nan), getattr(b, name).filled(np.nan))
    assert [[(e.kind, e.step, e.values, e.detail) for e in ev] for ev in a.events] == \
           [[(e.kind, e.step, e.values, e.detail) for e in ev] for ev in b.events]
    for name in ("eps", "s", "slide", "_status"):
        np.testing.assert_array_equal(getattr(new, name), getattr(ref, name))
    if case == "Figure 4.11":
        assert sum(len(ev) for ev in a.events) == mat.E.size  # every set's sliding onset was located


@pytest.mark.parametrize("run", [drivers.one_dimensional, drivers.triaxial])
def test_unloading_is_refused_as_before(run):
    mat = Material(10e6 * PSI, 0.2, 0.2, 0.00254)
    for reference in (False, True):
        model = make_model("loose-3d", "published", mat)
        model.reference = reference
        with pytest.raises(InputError, match="monotone loading"):
            run(model, 10 * PSI, np.array([5.0, 3.0]) * PSI)
