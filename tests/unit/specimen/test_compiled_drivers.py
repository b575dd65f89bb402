"""The drivers' whole compiled path (``drivers._compiled_path`` → ``_path_kernels.drive``)
against the per-point driver it replaces (``drivers._path_driver_reference`` on a model with
``reference = True``: one Python-level solve per point and per bisection halving, every contact).

Tolerances.  Mindlin–Deresiewicz: bit for bit.  Both paths run the same Newton iterations from
the same Hertzian guesses on the same numbers (the family reduction is exact, see
test_families.py), and the compiled path repeats the reference's bisections halving for halving,
so every curve value, state and event value is the same double.  No-slip: the reference solves
with the Python Newton iteration (chord steps, a tangent predictor), the compiled path with the
compiled one; each stops at equilibrium to 1e-12 of the stress, so the strains differ by a few
1e-12 of themselves per level, carried over some 40 levels: 1e-9 relative bounds it with room.
The no-slip law on a statically determinate lattice follows the stress path in closed form
instead (test_noslip_closed_form.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from virtual_lab.specimen import _path_kernels as PK
from virtual_lab.specimen import _published_kernels as PUB
from virtual_lab.specimen import drivers, models
from virtual_lab.specimen.contact import Material
from virtual_lab.errors import InputError
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
IN = 0.0254
FRICTION = np.array([0.2, 0.35, 0.5])


def _cycle():
    amp = np.r_[np.linspace(0, 10, 12), np.linspace(10, 0, 12)[1:], np.linspace(0, 14, 12)[1:]]
    return np.stack([20 * PSI + amp * PSI, np.full(amp.size, 20 * PSI)], axis=1)


RUNS = {
    # name: (driver, σ3₀ [Pa], increments or points, friction): to collapse, sliding in
    # one-dimensional compression, a proportional path, load-unload-reload
    "triaxial": (lambda m, s3, d: drivers.triaxial(m, s3, d), 10 * PSI, np.linspace(0.5, 60, 40) * PSI, FRICTION),
    "one-dimensional": (lambda m, s3, d: drivers.one_dimensional(m, s3, d), 10 * PSI, np.linspace(1, 100, 30) * PSI, FRICTION),
    "proportional": (lambda m, s3, d: drivers.proportional(m, s3, d, 0.3), 10 * PSI, np.linspace(1, 40, 30) * PSI, FRICTION),
    "stress-path": (lambda m, s3, d: drivers.stress_path(m, s3, d), 20 * PSI, _cycle(), np.array([0.3])),
}


def _pair(array, tangential, friction):
    mat = Material(10e6 * PSI, 0.2, friction, 0.1 * IN)
    new, ref = make_model(array, "consistent", mat, tangential), make_model(array, "consistent", mat, tangential)
    ref.reference = True
    return new, ref


def _compare(a, b, rtol):
    assert a.test == b.test
    np.testing.assert_array_equal(np.ma.getmaskarray(a.eps1), np.ma.getmaskarray(b.eps1))
    np.testing.assert_array_equal(a.state, b.state)
    for name in ("eps1", "eps3"):
        x, y = getattr(a, name).filled(0.0), getattr(b, name).filled(0.0)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * np.abs(y).max())
    for name in ("sigma1", "sigma3"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=0)
    for ea, eb in zip(a.events, b.events):
        assert [(e.kind, e.step, e.detail) for e in ea] == [(e.kind, e.step, e.detail) for e in eb]
        for x, y in zip(ea, eb):
            assert set(x.values) == set(y.values)
            for key in y.values:
                assert x.values[key] == pytest.approx(y.values[key], rel=rtol, abs=0), key
    assert len(a.events) == len(b.events)


@pytest.mark.parametrize("run", sorted(RUNS))
@pytest.mark.parametrize("array", ["loose-planar", "dense-planar", "loose-3d", "fcc"])
def test_compiled_path_equals_the_per_point_driver_md(array, run):
    driver, s3, d, friction = RUNS[run]
    new, ref = _pair(array, "mindlin-deresiewicz", friction)
    a, b = driver(new, s3, d), driver(ref, s3, d)
    _compare(a, b, rtol=0.0)
    np.testing.assert_array_equal(new.eps, ref.eps)  # the state left behind, too


#: a stress path of the loose 3D array other than one-dimensional compression runs in closed
#: form (test_noslip_closed_form.py): only its one-dimensional run takes the compiled path
NOSLIP_CASES = [(array, run) for array in ("dense-planar", "fcc", "loose-3d")
                for run in ("triaxial", "one-dimensional", "stress-path")
                if array != "loose-3d" or run == "one-dimensional"]


@pytest.mark.parametrize("array, run", NOSLIP_CASES, ids=[f"{a}-{r}" for a, r in NOSLIP_CASES])
def test_compiled_path_equals_the_per_point_driver_no_slip(array, run):
    driver, s3, d, friction = RUNS[run]
    new, ref = _pair(array, "no-slip", friction)
    assert not drivers.closed_form_noslip(new, oned=run == "one-dimensional")
    _compare(driver(new, s3, d), driver(ref, s3, d), rtol=1e-9)


def test_events_that_need_the_bisection_are_there():
    """The comparison above is not vacuous: it passes through sliding onsets, collapses and
    contacts opening, each located between requested points."""
    driver, s3, d, friction = RUNS["triaxial"]
    kinds = set()
    for array in ("loose-3d", "fcc", "dense-planar"):
        new, _ = _pair(array, "mindlin-deresiewicz", friction)
        kinds |= {e.kind for ev in driver(new, s3, d).events for e in ev}
    # friction 2: the fcc array's horizontal contacts open under a large deviator (ε3 < 0)
    new, ref = _pair("fcc", "mindlin-deresiewicz", np.array([2.0]))
    d = np.linspace(10, 2000, 40) * PSI
    c = drivers.triaxial(new, 10 * PSI, d)
    _compare(c, drivers.triaxial(ref, 10 * PSI, d), rtol=0.0)
    kinds |= {e.kind for ev in c.events for e in ev}
    assert {"sliding_onset", "collapse", "contact_opening"} <= kinds


def test_breakpoint_memory_grows_inside_the_compiled_path():
    """Reversals of decreasing amplitude nest loops (two breakpoints each), beyond the state's
    initial capacity: the compiled path grows the state and runs the level again."""
    amps = []
    for k in range(12):
        hi, lo = 10 - 0.4 * k, 0.4 * k
        amps += list(np.linspace(lo, hi, 6)) + list(np.linspace(hi, lo + 0.4, 6))
    pts = np.stack([20 * PSI + np.array(amps) * PSI, np.full(len(amps), 20 * PSI)], axis=1)
    new, ref = _pair("fcc", "mindlin-deresiewicz", np.array([0.5, 0.6]))
    cap0 = new.state.ys.shape[1]
    a, b = drivers.stress_path(new, 20 * PSI, pts), drivers.stress_path(ref, 20 * PSI, pts)
    assert new.state.ys.shape[1] > cap0 and int(new.state.nbk.max()) > cap0
    _compare(a, b, rtol=0.0)


def test_frictionless_array_collapses_at_the_first_point():
    """A frictionless loose array carries no deviator: the first point already fails, the
    bisection finds nothing carried above the hydrostatic state, as before."""
    new, ref = _pair("loose-3d", "mindlin-deresiewicz", np.array([0.0, 0.3]))
    a, b = drivers.triaxial(new, 10 * PSI, [1 * PSI, 2 * PSI]), drivers.triaxial(ref, 10 * PSI, [1 * PSI, 2 * PSI])
    _compare(a, b, rtol=0.0)
    assert a.state_names(0) == ["failed", "failed"] and [e.kind for e in a.events[0]] == ["sliding_onset", "collapse"]
    assert a.events[0][1].values["sigma1"] == pytest.approx(10 * PSI, rel=1e-12)
    assert a.state_names(1) == ["slipping", "slipping"]


def test_one_specialisation_of_each_path_kernel():
    """One set, several sets, per-set targets, both formulations: the path kernels see the same
    argument types (a second specialisation is another compile of the biggest kernels)."""
    for array, formulation in (("fcc", "consistent"), ("loose-planar", "published")):
        for friction in (np.array([0.3]), FRICTION):
            model = make_model(array, formulation, Material(10e6 * PSI, 0.2, friction, 0.1 * IN))
            drivers.triaxial(model, 10 * PSI, np.linspace(1, 4, 3) * PSI)
            model = make_model(array, formulation, Material(10e6 * PSI, 0.2, friction, 0.1 * IN))
            drivers.triaxial(model, np.full(friction.size, 10 * PSI), np.linspace(1, 4, 3) * PSI)
    assert len(PK.drive.signatures) == 1 and len(PUB.path.signatures) == 1, (PK.drive.signatures, PUB.path.signatures)


def test_kernels_speak_the_models_status_codes():
    codes = (models.ELASTIC, models.SLIPPING, models.SLIDING, models.FAILED)
    assert codes == (PK.SET_ELASTIC, PK.SET_SLIPPING, PK.SET_SLIDING, PK.SET_FAILED)
    assert (PUB.SLIPPING, PUB.SLIDING, PUB.FAILED) == codes[1:]
    assert (PUB.EV_ONSET, PUB.EV_COLLAPSE) == (PK.EV_ONSET, PK.EV_COLLAPSE)


def _grow_path():
    amps = []
    for k in range(12):
        hi, lo = 10 - 0.4 * k, 0.4 * k
        amps += list(np.linspace(lo, hi, 6)) + list(np.linspace(hi, lo + 0.4, 6))
    return np.stack([20 * PSI + np.array(amps) * PSI, np.full(len(amps), 20 * PSI)], axis=1)


THREAD_CASES = [(array, run) for array in ("loose-planar", "loose-3d", "fcc") for run in sorted(RUNS)] + [("fcc", "grow")]


@pytest.mark.parametrize("array, run", THREAD_CASES, ids=[f"{a}-{r}" for a, r in THREAD_CASES])
def test_sets_shared_among_threads_give_the_same_curves(array, run, monkeypatch):
    """The compiled path cut into blocks of sets run by several threads (drivers._compiled_path,
    ``threads``) gives every double, state and event of one thread, in the same order, and leaves
    the same state behind: each set's work touches only its own contacts and rows.  Eleven sets
    of different friction (some collapse, some slide early) in blocks of one set (3 threads x
    drivers.BLOCKS_PER_THREAD blocks, the empty ones skipped) taken by 3 threads in turn; the "grow" case runs out of breakpoint memory in several blocks
    in the same pass."""
    friction = np.linspace(0.15, 0.9, 11)
    if run == "grow":
        path, s3 = _grow_path(), 20 * PSI
        call = lambda m, threads: drivers._compiled_path(m, s3, path, "stress-path", threads=threads)  # noqa: E731
    else:
        driver, s3, d, _ = RUNS[run]
        call = None
    results, states = [], []
    for threads in (1, 3):
        mat = Material(10e6 * PSI, 0.2, friction, 0.1 * IN)
        m = make_model(array, "consistent", mat, "mindlin-deresiewicz")
        cap0 = m.state.ys.shape[1]
        if call is None:
            monkeypatch.setattr(drivers, "threads_for", lambda units, n=threads: n)
            results.append(driver(m, s3, d))
        else:
            results.append(call(m, threads))
            assert m.state.ys.shape[1] > cap0  # the memory grew
        states.append((m.eps.copy(), m.state.ys.copy(), m.state.nbk.copy(), m.state.T.copy()))
    a, b = results
    _compare(a, b, rtol=0.0)
    assert [[(e.kind, e.step, e.values) for e in ev] for ev in a.events] == \
        [[(e.kind, e.step, e.values) for e in ev] for ev in b.events]
    for x, y in zip(*states):
        np.testing.assert_array_equal(x, y)
    assert any(a.events)  # not vacuous: events are located in the blocks


def test_thread_count_from_the_environment(monkeypatch):
    monkeypatch.setenv(drivers.THREADS_VARIABLE, "3")
    assert drivers.available_threads() == 3
    assert drivers.threads_for(drivers.THREADED_WORK - 1) == 1
    assert drivers.threads_for(drivers.THREADED_WORK) == 3
    small = make_model("loose-planar", "consistent", Material(10e6 * PSI, 0.2, 0.3, 0.1 * IN), "mindlin-deresiewicz")
    for bad in ("0", "-2", "two", "1.5"):
        monkeypatch.setenv(drivers.THREADS_VARIABLE, bad)
        with pytest.raises(InputError, match=drivers.THREADS_VARIABLE):
            drivers.available_threads()
        with pytest.raises(InputError, match=drivers.THREADS_VARIABLE):  # refused for a one-set curve too
            drivers.triaxial(small, 10 * PSI, [1 * PSI])
    monkeypatch.delenv(drivers.THREADS_VARIABLE)
    assert drivers.available_threads() >= 1


def test_an_exception_in_a_thread_is_raised_in_the_caller():
    seen = []

    def fn(item):
        seen.append(item)
        if item == 2:
            raise ValueError("block 2")

    with pytest.raises(ValueError, match="block 2"):
        drivers._in_threads(fn, list(range(6)), 3)
    assert 2 in seen


def test_an_interrupt_returns_only_once_every_thread_has_stopped():
    """A Ctrl-C (or any exception) in the calling thread's block: no further block is taken, and
    the exception reaches the caller only after the other threads' blocks have finished (none
    still writes into the model's arrays)."""
    import threading
    import time

    done, taken = [], []
    inside = threading.Event()

    def fn(item):
        taken.append(item)
        if threading.current_thread() is threading.main_thread():
            assert inside.wait(30)  # the other thread is inside its block now
            raise KeyboardInterrupt
        inside.set()
        time.sleep(0.3)
        done.append(item)

    with pytest.raises(KeyboardInterrupt):
        drivers._in_threads(fn, list(range(8)), 2)
    assert len(done) == 1 and len(taken) == 2  # the other block finished; no block after it
