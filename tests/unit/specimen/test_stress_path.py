"""``ConsistentModel.solve_stress_path``: the compiled sequence of stress-controlled steps is the
same computation as that many ``solve_stress`` calls (an independent method: the Python loop
over the same compiled single-step solve, committed by ``MindlinDeresiewicz.step_displacement``).

Tolerance: both solve each level's equilibrium to 1e-12 of the stress (Newton, forward-difference
Jacobian); their initial guesses are the same Hertzian scaling, so the converged strains agree to
a few 1e-12 of their size, and the history (N, T, breakpoints) follows from the same strains.
"""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.errors import InputError
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
IN = 0.0254
RTOL = 1e-10  # a hundred times the solver's tolerance: accumulated over ~100 levels


def model(array="fcc", P=1, f=0.5, tangential="mindlin-deresiewicz", p=20 * PSI):
    E = np.full(P, 10e6 * PSI)
    fr = np.linspace(0.3, 0.6, P) if P > 1 else np.array([f])
    m = make_model(array, "consistent", Material(E, 0.2, fr, 0.1 * IN), tangential=tangential)
    assert np.all(m.hydrostatic(p))
    return m


def sequential(m, s1, s3):
    out = []
    for a, b in zip(s1, s3):
        ok = m.solve_stress(a, b)
        if not np.all(ok):
            break
        out.append(m.eps.copy())
    return np.array(out).reshape(len(out), m.P, 2)


def load_unload_reload():
    amp = np.r_[np.linspace(0, 10, 25), np.linspace(10, 0, 25)[1:], np.linspace(0, 7, 20)[1:],
                np.linspace(7, 2, 10)[1:], np.linspace(2, 9, 15)[1:]]
    return 20 * PSI + amp * PSI, np.full(amp.size, 20 * PSI)


@pytest.mark.parametrize("P", [1, 3])
@pytest.mark.parametrize("tangential", ["mindlin-deresiewicz", "no-slip"])
def test_path_equals_sequential_solves(P, tangential):
    s1, s3 = load_unload_reload()
    a, b = model(P=P, tangential=tangential), model(P=P, tangential=tangential)
    ea = sequential(a, s1, s3)
    eb, n = b.solve_stress_path(s1, s3)
    assert n == s1.size == len(ea)
    np.testing.assert_allclose(eb, ea, rtol=RTOL, atol=RTOL * np.abs(ea).max())
    np.testing.assert_allclose(b.eps, a.eps, rtol=RTOL)
    np.testing.assert_allclose(b.state.N, a.state.N, rtol=RTOL)
    np.testing.assert_allclose(b.state.T, a.state.T, rtol=RTOL, atol=RTOL * np.abs(a.state.N).max())
    np.testing.assert_allclose(b.stress(), a.stress(), rtol=1e-9)
    # the next step from either state is the same (the history carried over)
    assert a.solve_stress(25 * PSI, 20 * PSI).all() and b.solve_stress(25 * PSI, 20 * PSI).all()
    np.testing.assert_allclose(b.eps, a.eps, rtol=RTOL)


def test_breakpoint_memory_grows_inside_a_path():
    """Reversals of decreasing amplitude nest loops: each leaves two breakpoints of memory, more
    than the state's initial capacity (16); the path grows the state and retries the level."""
    amps = []
    for k in range(12):
        hi, lo = 10 - 0.4 * k, 0.4 * k
        amps += list(np.linspace(lo, hi, 6)) + list(np.linspace(hi, lo + 0.4, 6))
    s1 = 20 * PSI + np.array(amps) * PSI
    s3 = np.full(s1.size, 20 * PSI)
    a, b = model(), model()
    cap0 = b.state.ys.shape[1]
    ea = sequential(a, s1, s3)
    eb, n = b.solve_stress_path(s1, s3)
    assert n == s1.size
    assert b.state.ys.shape[1] > cap0 and int(b.state.nbk.max()) > cap0
    np.testing.assert_array_equal(b.state.nbk, a.state.nbk)
    np.testing.assert_allclose(eb, ea, rtol=RTOL, atol=RTOL * np.abs(ea).max())


def test_path_stops_before_the_first_level_without_equilibrium():
    """A deviator rising past the collapse of the loose 3D array: the path commits exactly the
    levels the sequential solves commit, and stops."""
    s1 = 5 * PSI + np.linspace(0, 40, 81) * PSI
    s3 = np.full(s1.size, 5 * PSI)
    a, b = model("loose-3d", f=0.2, p=5 * PSI), model("loose-3d", f=0.2, p=5 * PSI)
    ea = sequential(a, s1, s3)
    eb, n = b.solve_stress_path(s1, s3)
    assert 0 < n < s1.size and n == len(ea)
    np.testing.assert_allclose(eb, ea, rtol=RTOL, atol=RTOL * np.abs(ea).max())
    np.testing.assert_allclose(b.eps, a.eps, rtol=RTOL)


def test_path_refuses_non_finite_stresses():
    with pytest.raises(InputError, match="stress path"):
        model().solve_stress_path(np.array([20 * PSI, np.nan]), np.full(2, 20 * PSI))
