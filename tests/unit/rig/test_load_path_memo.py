"""The load path on a snapshot (``CellSpecimen.solve_levels_restored``) answered from the last
cycle's when the specimen's state repeats bit for bit: the same strains and the same state as
solving it again, and a solve whenever anything it depends on differs."""

import numpy as np

from virtual_lab.rig.cell_specimen import CellSpecimen
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI, IN = 6894.757293168, 0.0254


def _specimen():
    model = make_model("fcc", "consistent", Material(10e6 * PSI, 0.2, 0.5, 0.1 * IN))
    sp = CellSpecimen(model, 6 * IN, 12 * IN)
    sp.confine(20 * PSI)
    return sp


def _state(sp):
    st, eps = sp.snapshot()
    return {k: v.copy() for k, v in vars(st).items() if isinstance(v, np.ndarray)} | {"eps": eps.copy()}


def _same_state(a, b):
    return a.keys() == b.keys() and all(a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes() for k in a)


def test_remembered_path_is_the_solved_path():
    sp, ref = _specimen(), _specimen()
    levels = np.linspace(0.0, 1500.0, 24)[1:]
    for cycle in range(4):
        for s in (sp, ref):  # a pulse to 1200 N and back: the state at rest repeats after shakedown
            s.solve_deviator(1200.0)
            s.solve_deviator(0.0)
        before = _state(sp)
        strains, n = sp.solve_levels_restored(levels)
        snap = ref.snapshot()
        ref_strains, ref_n = ref.solve_levels(levels)
        ref.restore(snap)
        assert n == ref_n and strains.tobytes() == ref_strains.tobytes()
        assert _same_state(_state(sp), before) and _same_state(_state(sp), _state(ref))
    assert "_path_memo" in vars(sp)
    # the memo answers only the same forces from the same state
    calls = []
    solve = sp.solve_levels
    sp.solve_levels = lambda f: calls.append(1) or solve(f)
    sp.solve_levels_restored(levels)
    assert not calls
    sp.solve_levels_restored(levels * (1 + 2**-52))
    sp.pore_shift = -1.0
    sp.solve_levels_restored(levels)
    sp.pore_shift = 0.0
    sp.model.state.T[0] = np.nextafter(sp.model.state.T[0], 1.0)
    sp.solve_levels_restored(levels)
    assert len(calls) == 3
