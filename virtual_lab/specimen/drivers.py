"""Loading drivers: triaxial, one-dimensional compression, proportional, arbitrary paths.

Every driver starts from the hydrostatic state σ1 = σ3 = σ3₀ (reached by one proportional
step from the stress-free state) and reports strains as increments from that state,
compression positive.  Stresses in Pa, strains dimensionless, vectorised over the model's
P parameter sets.  Physical events (sliding onset, contacts opening, collapse) are reported
with the stresses where they happened; a requested point beyond collapse is a row with
state ``failed`` and masked strains — never NaN.
"""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass, field

import numpy as np

from .._numba import job
from ..errors import InputError
from ..events import Event
from . import _path_kernels as PK
from . import _published_kernels as PUB
from .models import FAILED, SLIDING, STATUS_NAMES, ConsistentModel, PublishedModel
from .names import TESTS  # (also drivers.TESTS)

_BISECT = 14  # halvings used to locate a collapse between two requested points


def _halvings(model) -> int:
    """Halvings locating a sliding onset or a collapse: the model's ``collapse_halvings`` if it
    has one (the DEM specimen's random packings: each halving is a servo solve, a failing one its
    whole budget), else :data:`_BISECT`."""
    n = getattr(model, "collapse_halvings", _BISECT)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 0 <= n <= 60:
        raise InputError("collapse_halvings", n, "an integer in [0, 60]")
    return int(n)


@dataclass
class Curve:
    """Result of a driver: requested points × parameter sets.

    ``dsigma1`` (S,) [Pa]; ``sigma1``, ``sigma3`` (P, S) [Pa] (the stresses actually carried;
    for failed rows the requested ones); ``eps1``, ``eps3`` masked (P, S) [-] increments from the
    hydrostatic state; ``state`` (P, S) status codes; ``events`` per set.
    """

    test: str
    dsigma1: np.ndarray
    sigma1: np.ndarray
    sigma3: np.ndarray
    eps1: np.ma.MaskedArray
    eps3: np.ma.MaskedArray
    state: np.ndarray
    events: list[list[Event]] = field(default_factory=list)

    @property
    def P(self):
        return self.sigma1.shape[0]

    def state_names(self, p=0):
        return [STATUS_NAMES[int(s)] for s in self.state[p]]

    def rows(self, p=0):
        out = []
        for k in range(self.dsigma1.size):
            failed = bool(np.ma.getmaskarray(self.eps1)[p, k])
            out.append({
                "dsigma1": float(self.dsigma1[k]),
                "sigma1": float(self.sigma1[p, k]),
                "sigma3": float(self.sigma3[p, k]),
                "eps1": None if failed else float(self.eps1[p, k]),
                "eps3": None if failed else float(self.eps3[p, k]),
                "state": STATUS_NAMES[int(self.state[p, k])],
            })
        return out

    def to_pandas(self, p=0):
        import pandas as pd

        rows = self.rows(p)
        return pd.DataFrame({
            "dsigma1 [Pa]": [r["dsigma1"] for r in rows],
            "sigma1 [Pa]": [r["sigma1"] for r in rows],
            "sigma3 [Pa]": [r["sigma3"] for r in rows],
            "eps1 [-]": [r["eps1"] for r in rows],
            "eps3 [-]": [r["eps3"] for r in rows],
            "state": [r["state"] for r in rows],
        })


def _check_stress(name, v):
    v = np.asarray(v, float)
    if not np.all(np.isfinite(v)):
        raise InputError(name, v, "finite stresses")
    return v


def _path_driver_reference(model, sigma30, targets, test, oned=False):
    """Run a list of target points, one solve per point from Python (the per-point driver).
    targets: (S, 2) absolute (σ1, σ3) [Pa]; for oned, σ3 is solved and the column is ignored."""
    P = model.P
    S = targets.shape[0]
    s30 = np.broadcast_to(_check_stress("sigma3", sigma30), (P,)).astype(float)
    if np.any(s30 < 0):
        raise InputError("sigma3", float(np.min(s30)), "a confining pressure >= 0")
    alive = model.hydrostatic(s30).copy()
    events = [[] for _ in range(P)]
    for p in np.flatnonzero(~alive):
        events[p].append(Event("collapse", step=0, values={"sigma1": s30[p], "sigma3": s30[p]},
                               detail="no equilibrium at the hydrostatic state (|T| > fN)"))
    eps_ref = model.eps.copy()
    s1 = np.empty((P, S))
    s3 = np.empty((P, S))
    e1 = np.zeros((P, S))
    e3 = np.zeros((P, S))
    mask = np.zeros((P, S), bool)
    state = np.full((P, S), FAILED)
    prev_open = model.open_contacts()
    was_sliding = np.zeros(P, bool)
    last = np.stack([s30, s30], axis=1)
    halvings = _halvings(model)

    def solve(t, active):
        if oned:
            return model.solve_oned(t[:, 0], eps_ref[:, 1], active=active)
        return model.solve_stress(t[:, 0], t[:, 1], active=active)

    for k in range(S):
        tgt = np.broadcast_to(targets[k], (P, 2))
        act = alive.copy()
        snap = model.snapshot() if hasattr(model, "snapshot") else None
        ok = solve(tgt, act)
        onset = act & ok & (model.status() == SLIDING) & ~was_sliding
        if snap is not None and np.any(onset):
            # locate the sliding onset between the last point and this one: re-solve from
            # the snapshot by halving, then go on to the requested point
            model.restore(snap, onset)
            lo = last.copy()
            hi = np.array(tgt, dtype=float).copy()
            for _ in range(halvings):
                mid = 0.5 * (lo + hi)
                snap_m = model.snapshot()
                okm = solve(mid, onset)
                below = onset & okm & (model.status() != SLIDING)
                model.restore(snap_m, onset & ~below)
                lo = np.where(below[:, None], mid, lo)
                hi = np.where((onset & ~below)[:, None], mid, hi)
            solve(hi, onset)
            s_on = model.stress()
            for p in np.flatnonzero(onset):
                events[p].append(Event("sliding_onset", step=k, values={
                    "sigma1": float(s_on[p, 0]), "sigma3": float(s_on[p, 1]),
                    "dsigma1": float(s_on[p, 0] - s30[p])}))
                was_sliding[p] = True
            ok2 = solve(tgt, onset)
            ok = np.where(onset, ok2, ok)
        newly = act & ~ok
        if np.any(newly):
            # locate the collapse between the last carried point and this one by halving
            lo = last.copy()
            hi = np.array(tgt, dtype=float).copy()
            for _ in range(halvings):
                mid = 0.5 * (lo + hi)
                if oned:
                    okm = model.solve_oned(mid[:, 0], eps_ref[:, 1], active=newly)
                else:
                    okm = model.solve_stress(mid[:, 0], mid[:, 1], active=newly)
                lo = np.where((newly & okm)[:, None], mid, lo)
                hi = np.where((newly & ~okm)[:, None], mid, hi)
            stress_now = model.stress()
            for p in np.flatnonzero(newly):
                vals = {"sigma1": float(stress_now[p, 0]), "sigma3": float(stress_now[p, 1]),
                        "dsigma1": float(stress_now[p, 0] - s30[p])}
                if not was_sliding[p]:
                    events[p].append(Event("sliding_onset", step=k, values=dict(vals)))
                    was_sliding[p] = True
                events[p].append(Event("collapse", step=k, values=vals,
                    detail="no equilibrium beyond this stress: the array becomes a mechanism (friction fully mobilised)"))
            alive &= ~newly
        stress = model.stress()
        status = model.status()
        opened = model.open_contacts()
        for p in np.flatnonzero(alive):
            if status[p] == SLIDING and not was_sliding[p]:
                events[p].append(Event("sliding_onset", step=k, values={
                    "sigma1": float(stress[p, 0]), "sigma3": float(stress[p, 1]),
                    "dsigma1": float(stress[p, 0] - s30[p])}))
                was_sliding[p] = True
            if opened[p] > prev_open[p]:
                events[p].append(Event("contact_opening", step=k, values={
                    "sigma1": float(stress[p, 0]), "sigma3": float(stress[p, 1]),
                    "contacts": int(opened[p] - prev_open[p])}))
        prev_open = opened
        s1[:, k] = np.where(alive, stress[:, 0], tgt[:, 0])
        s3[:, k] = np.where(alive, stress[:, 1], np.nan if oned else tgt[:, 1])
        if oned:
            s3[~alive, k] = stress[~alive, 1] if k == 0 else s3[~alive, k - 1]
        e1[:, k] = model.eps[:, 0] - eps_ref[:, 0]
        e3[:, k] = model.eps[:, 1] - eps_ref[:, 1]
        mask[:, k] = ~alive
        state[:, k] = np.where(alive, status, FAILED)
        last = np.where(alive[:, None], stress, last)
    e1 = np.where(mask, 0.0, e1)
    e3 = np.where(mask, 0.0, e3)
    s3 = np.where(np.isfinite(s3), s3, 0.0)
    if not (np.all(np.isfinite(e1)) and np.all(np.isfinite(e3)) and np.all(np.isfinite(s1))):
        raise FloatingPointError("non-finite strain in a driver (a bug: please report)")
    return Curve(test, np.zeros(S), s1, s3,
                 np.ma.array(e1, mask=mask), np.ma.array(e3, mask=mask), state, events)


def _increments(dsigma1):
    d = _check_stress("dsigma1", np.atleast_1d(np.asarray(dsigma1, float)))
    if d.ndim != 1 or d.size == 0:
        raise InputError("dsigma1", dsigma1, "a non-empty list of stress increments")
    return d


def _targets(sigma3, d, slope):
    """Absolute targets (S, 2) or (S, P, 2) for σ3₀ scalar or per set."""
    s3 = np.asarray(sigma3, float)
    if s3.ndim == 0:
        return np.stack([s3 + d, s3 + slope * d], axis=1)
    return np.stack([s3[None, :] + d[:, None], s3[None, :] + slope * d[:, None]], axis=2)


def triaxial(model, sigma3, dsigma1) -> Curve:
    """σ3 constant, σ1 = σ3 + Δσ1 for each requested Δσ1 [Pa] (any order: unloading too)."""
    d = _increments(dsigma1)
    c = _path_driver(model, sigma3, _targets(sigma3, d, 0.0), "triaxial")
    c.dsigma1 = d
    return c


def one_dimensional(model, sigma3, dsigma1) -> Curve:
    """ε3 held at its hydrostatic value; σ1 = σ3₀ + Δσ1, σ3 solved at each increment."""
    d = _increments(dsigma1)
    c = _path_driver(model, sigma3, _targets(sigma3, d, 0.0), "one-dimensional", oned=True)
    c.dsigma1 = d
    return c


def proportional(model, sigma3, dsigma1, ratio) -> Curve:
    """Stress path of slope m = Δσ3/Δσ1 from the hydrostatic state (Eq 2.5); from σ3₀ = 0 it
    is σ3/σ1 = m exactly; m = 1 is hydrostatic compression."""
    m = float(ratio)
    if not np.isfinite(m) or m < 0 or m > 1e3:
        raise InputError("ratio", ratio, "0 <= m <= 1000")
    d = _increments(dsigma1)
    c = _path_driver(model, sigma3, _targets(sigma3, d, m), "proportional")
    c.dsigma1 = d
    return c


def stress_path(model, sigma3, points) -> Curve:
    """Arbitrary path of absolute (σ1, σ3) points [Pa] from the hydrostatic state σ3₀
    (unloading and reloading included: the report's Recommendation 6)."""
    pts = _check_stress("path", np.asarray(points, float))
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise InputError("path", points, "a non-empty list of (sigma1, sigma3) pairs")
    c = _path_driver(model, float(sigma3), pts, "stress-path")
    c.dsigma1 = pts[:, 0] - float(sigma3)
    return c


def run_test(model, test, sigma3, dsigma1, ratio=None) -> Curve:
    if test == "triaxial":
        return triaxial(model, sigma3, dsigma1)
    if test == "one-dimensional":
        return one_dimensional(model, sigma3, dsigma1)
    if test == "proportional":
        if ratio is None:
            raise InputError("ratio", None, "a ratio m = Δσ3/Δσ1 for --test proportional")
        return proportional(model, sigma3, dsigma1, ratio)
    raise InputError("test", test, "one of " + ", ".join(TESTS))


# ============================================================================ whole compiled paths
_COLLAPSE_DETAIL = "no equilibrium beyond this stress: the array becomes a mechanism (friction fully mobilised)"


def _path_driver(model, sigma30, targets, test, oned=False):
    """Every driver's path: one compiled call for the consistent model (:func:`_compiled_path`)
    and for the published one (:func:`_published_path`); the per-point driver
    (:func:`_path_driver_reference`) for every other model, and for a model with
    ``reference = True``."""
    if isinstance(model, ConsistentModel) and not model.reference:
        units = work(model, targets.shape[0])
        threads = threads_for(units)  # (reads VIRTUAL_LAB_THREADS, so a bad value is refused at any size)
        with job(units) as interpreted:
            return _compiled_path(model, sigma30, targets, test, oned, threads=1 if interpreted else threads)
    if isinstance(model, PublishedModel) and not getattr(model, "reference", False):
        with job(work(model, targets.shape[0])):
            return _published_path(model, sigma30, targets, test, oned)
    return _path_driver_reference(model, sigma30, targets, test, oned)


def work(model, points: int) -> int:
    """The work of a curve of ``points`` requested points on ``model``, in the units of
    ``virtual_lab._numba.INTERPRETED_WORK``: points x parameter sets x contact families (the
    consistent model's trial steps and commits run once per family; the published model has one),
    which the interpreted kernels' CPU time roughly follows (10 to 430 us a unit: docs/performance.md,
    "Start-up", third pass).  Small curves run interpreted in a process without numba."""
    families = np.unique(model.families[2]).size if isinstance(model, ConsistentModel) else 1
    return int(points) * int(model.P) * int(families)


def closed_form_noslip(model, oned=False) -> bool:
    """Whether a stress path of ``model`` is integrated in closed form (``_path_kernels``
    ``_noslip_closed``): the no-slip law on a statically determinate lattice — one contact
    family carrying N and T, so the two stresses give both forces and a straight stress
    segment is a straight force segment — under a stress path (not one-dimensional
    compression, whose σ3 is an unknown)."""
    if oned or model._law_code != PK.NOSLIP:
        return False
    rep = model.families[0]
    a1, a3, b1, b3 = model.coef
    det = a1[:, 0] * b3[:, 0] - a3[:, 0] * b1[:, 0]
    return bool(np.all(rep == 0) and np.all(np.isfinite(det)) and np.all(det != 0))


def _kernel_targets(targets, S, P):
    """The (S, P, 2) targets of a compiled path as a C-contiguous writable copy.  A broadcast view
    is read-only where it needs no broadcasting (one set, or per-set targets) and a copy elsewhere:
    numba would compile each path kernel for both (about 10 s of CPU each on a fresh clone)."""
    return np.array(np.broadcast_to(targets.reshape(S, -1, 2), (S, P, 2)), dtype=float, order="C")


#: the least work (:func:`work` units) of a compiled consistent path that is shared among threads:
#: below it a thread's start (about 0.1 ms) costs more than it saves
THREADED_WORK = 200
#: blocks of sets per thread: the threads take them in turn, so that sets of unequal work (a
#: collapse, an early onset) even out
BLOCKS_PER_THREAD = 8
#: environment variable: the most threads a compiled consistent path uses (default: the CPUs
#: this process may run on)
THREADS_VARIABLE = "VIRTUAL_LAB_THREADS"


def available_threads() -> int:
    """``VIRTUAL_LAB_THREADS`` if set (an integer >= 1), else the CPUs this process may run on."""
    raw = os.environ.get(THREADS_VARIABLE, "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            n = 0
        if n < 1:
            raise InputError(THREADS_VARIABLE, os.environ.get(THREADS_VARIABLE), "an integer >= 1")
        return n
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_for(units: float) -> int:
    """Threads for a compiled consistent path of ``units`` of work (1 below :data:`THREADED_WORK`)."""
    n = available_threads()
    return 1 if units < THREADED_WORK else n


def _compiled_path(model, sigma30, targets, test, oned=False, threads=1):
    """:func:`_path_driver_reference` as one compiled call (``_path_kernels.drive``): the same
    levels, sliding-onset and collapse bisections and events, per parameter set; the no-slip
    law on a statically determinate lattice follows the stress path in closed form
    (:func:`closed_form_noslip`).

    With ``threads`` > 1 and several parameter sets, the sets are cut into contiguous blocks
    that the threads take in turn (the kernel releases the GIL; each set only touches its own
    contacts and rows), each block with its own event arrays, joined in block order: the same
    doubles and the same events in the same order as one call (a set's work does not depend on
    the others'; ``tests/unit/specimen/test_compiled_drivers.py``)."""
    P = model.P
    S = targets.shape[0]
    s30, alive, events, eps_ref = _start(model, sigma30)
    tg = _kernel_targets(targets, S, P)
    was_sliding = np.zeros(P, np.bool_)
    prev_open = np.ascontiguousarray(model.open_contacts(), dtype=np.int64)
    last = np.stack([s30, s30], axis=1)
    out_f = np.zeros((4, P, S))
    out_i = np.zeros((2, P, S), dtype=np.int64)
    closed = closed_form_noslip(model, oned)
    e3ref = np.ascontiguousarray(eps_ref[:, 1])
    threads = max(1, min(int(threads), P))
    edges = np.linspace(0, P, (BLOCKS_PER_THREAD * threads if threads > 1 else 1) + 1).round().astype(int)
    blocks = []  # [start_p, start_k, end_p, ev_i, ev_f, n_ev] per block of sets
    for lo, hi in zip(edges[:-1].tolist(), edges[1:].tolist()):
        if hi > lo:
            cap = (hi - lo) * (S + 2)  # at most one onset, one collapse and one opening per level and set
            blocks.append([lo, 0, hi, np.zeros((cap, 4), dtype=np.int64), np.zeros((cap, 2)), 0])
    pending = list(range(len(blocks)))
    while True:
        state, mat, lat = model._kernel_args()

        def run(b):
            blk = blocks[b]
            blk[0], blk[1], blk[5] = PK.drive(model._law_code, oned, closed, state, mat, lat, model.dim, model.C, tg,
                                              model.eps, e3ref, alive, was_sliding, prev_open, last, out_f, out_i,
                                              blk[3], blk[4], blk[5], blk[0], blk[1], blk[2], 1e-12, 60, _BISECT)

        _in_threads(run, pending, threads)
        pending = [b for b in pending if blocks[b][0] >= 0]
        if not pending:
            break
        model.state.grow()  # the breakpoint memory ran out: those levels are run again with room
    ev_i = np.concatenate([blk[3][:blk[5]] for blk in blocks])
    ev_f = np.concatenate([blk[4][:blk[5]] for blk in blocks])
    return _curve(test, s30, out_f, out_i, ev_i, ev_f, eps_ref, events)


def _in_threads(fn, items: list, threads: int) -> None:
    """``fn(item)`` for every item, by ``threads`` threads taking the items in turn (this one
    among them).  The first exception (a Ctrl-C in this thread too) stops the taking of items and
    is raised once every thread has stopped, so that no thread still writes into the caller's
    arrays when the caller sees it."""
    if threads <= 1 or len(items) <= 1:
        for item in items:
            fn(item)
        return
    queue = iter(list(items))
    lock = threading.Lock()
    errors: list[BaseException] = []
    stop = threading.Event()

    def worker():
        while not stop.is_set():
            with lock:
                item = next(queue, None)
            if item is None:
                return
            try:
                fn(item)
            except BaseException as exc:  # noqa: BLE001 - raised in the calling thread below
                errors.append(exc)
                stop.set()
                return

    others = [threading.Thread(target=worker, daemon=True) for _ in range(min(threads, len(items)) - 1)]
    for t in others:
        t.start()
    try:
        worker()
    finally:
        if errors or sys.exc_info()[0] is not None:
            stop.set()
        for t in others:
            t.join()
    if errors:
        raise errors[0]


def _start(model, sigma30):
    """The hydrostatic start of every driver: (σ3₀ per set, alive, events, strains there)."""
    s30 = np.broadcast_to(_check_stress("sigma3", sigma30), (model.P,)).astype(float)
    if np.any(s30 < 0):
        raise InputError("sigma3", float(np.min(s30)), "a confining pressure >= 0")
    alive = np.ascontiguousarray(model.hydrostatic(s30), dtype=np.bool_).copy()
    events = [[] for _ in range(model.P)]
    for p in np.flatnonzero(~alive):
        events[p].append(Event("collapse", step=0, values={"sigma1": s30[p], "sigma3": s30[p]},
                               detail="no equilibrium at the hydrostatic state (|T| > fN)"))
    return s30, alive, events, model.eps.copy()


def _curve(test, s30, out_f, out_i, ev_i, ev_f, eps_ref, events):
    """The :class:`Curve` of a compiled path from its outputs (see ``_path_kernels.drive``)."""
    for (p, kind, k, count), (e_s1, e_s3) in zip(ev_i.tolist(), ev_f.tolist()):
        if kind == PK.EV_OPENING:
            events[p].append(Event("contact_opening", step=k, values={"sigma1": e_s1, "sigma3": e_s3, "contacts": count}))
            continue
        vals = {"sigma1": e_s1, "sigma3": e_s3, "dsigma1": float(e_s1 - s30[p])}
        if kind == PK.EV_ONSET:
            events[p].append(Event("sliding_onset", step=k, values=vals))
        else:
            events[p].append(Event("collapse", step=k, values=vals, detail=_COLLAPSE_DETAIL))
    mask = out_i[1].astype(bool)
    e1 = np.where(mask, 0.0, out_f[2] - eps_ref[:, :1])
    e3 = np.where(mask, 0.0, out_f[3] - eps_ref[:, 1:])
    s1, s3 = out_f[0], np.where(np.isfinite(out_f[1]), out_f[1], 0.0)
    if not (np.all(np.isfinite(e1)) and np.all(np.isfinite(e3)) and np.all(np.isfinite(s1))):
        raise FloatingPointError("non-finite strain in a driver (a bug: please report)")
    return Curve(test, np.zeros(out_f.shape[2]), s1, s3, np.ma.array(e1, mask=mask), np.ma.array(e3, mask=mask),
                 out_i[0], events)


def _published_path(model, sigma30, targets, test, oned=False):
    """:func:`_path_driver_reference` on the published model as one compiled call
    (``_published_kernels.path``): the same doubles."""
    P, S = model.P, targets.shape[0]
    s30, alive, events, eps_ref = _start(model, sigma30)
    tg = _kernel_targets(targets, S, P)
    m = model.mat
    mat = tuple(np.ascontiguousarray(np.broadcast_to(a, (P,)), dtype=float) for a in (m.E, m.nu, m.f, m.r))
    model._status = np.ascontiguousarray(model._status, dtype=np.int64)
    state = (model.eps, model.s, model.slide, model._status, model.TL, model.alpha0, model.delta0)
    out_f = np.zeros((4, P, S))
    out_i = np.zeros((2, P, S), dtype=np.int64)
    ev_i, ev_f = np.zeros((2 * P, 4), dtype=np.int64), np.zeros((2 * P, 2))  # one onset, one collapse per set
    code, n_ev = PUB.path(model.array == "dense-planar", oned, np.array(model.c, float), mat, state, tg, alive,
                          np.stack([s30, s30], axis=1), _BISECT, out_f, out_i, ev_i, ev_f)
    if code == PUB.NOT_MONOTONE:
        raise InputError("formulation", "published",
                         "monotone loading from the hydrostatic state (use --formulation consistent for unloading and reloading)")
    if code == PUB.BEYOND_LIMIT:
        raise InputError("T", "|T| > f N", "|T| <= f N (beyond it the contact slides)")
    return _curve(test, s30, out_f, out_i, ev_i[:n_ev], ev_f[:n_ev], eps_ref, events)
