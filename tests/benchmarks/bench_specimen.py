"""Specimen benchmarks (issue 2 §10, issue 11 item 3).  Prints figures; asserts nothing about time.

Run:  python tests/benchmarks/bench_specimen.py            (about 3 minutes on the 2-core machine)
      python tests/benchmarks/bench_specimen.py --quick    (the issue-11 targets only)
      python tests/benchmarks/bench_specimen.py --threads  (the consistent compiled path on 1 and
                                                            N threads against its work)

"Before" is measured in the same run on the code paths the speed work replaced, kept reachable
as references: ``model.reference = True`` (the per-point driver, one Python-level solve per
point and per bisection halving, over every contact, the Python Newton iteration for the no-slip
law) and ``contact_path(..., reference=True)`` (force steps by the bracketing solve).  "After"
is the default path: whole curves in one compiled call (``drivers._compiled_path``,
``_published_kernels.oned_path``), contact families, the no-slip closed form, closed-form force
steps.  Times are the best of several runs, wall clock, in process (compiled kernels already
loaded); the first call in a fresh process is measured separately.  The machine is shared:
``os.getloadavg()`` is printed with the figures.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

import numba  # noqa: F401  (the compiled paths: with numba imported no job runs interpreted, virtual_lab._numba)
import numpy as np

from virtual_lab.specimen.contact import Material, contact_path
from virtual_lab.specimen.drivers import one_dimensional, stress_path, triaxial
from virtual_lab.specimen.models import make_model

PSI = 6894.757293168
IN = 0.0254
LBF = 4.4482216152605
YADE_SECONDS = 11.4  # YADE 2023.02a, 108 spheres, periodic cell, the 7-point curve (issue 11)


def best_of(fn, repeat=5):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def model(array, formulation, mat, tangential="mindlin-deresiewicz", reference=False):
    m = make_model(array, formulation, mat, tangential)
    m.reference = reference
    return m


def peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def fmt_ms(t):
    return f"{1e3 * t:9.3f} ms"


def row(name, before, after, target=None, unit="ms"):
    scale = 1e3 if unit == "ms" else 1.0
    tgt = "" if target is None else f"  target <= {target * scale:g} {unit}: {'met' if after <= target else 'NOT met'}"
    print(f"  {name:58s} before {before * scale:10.3f} {unit}   after {after * scale:9.3f} {unit}   "
          f"{before / after:8.0f}x{tgt}")


# ----------------------------------------------------------------------------- issue-11 targets
MAT_CURVE = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
D100 = np.linspace(0.1, 10.0, 100) * PSI  # --to 10 --steps 100 (collapse at 8.1 psi for f = 0.3)
D100_CARRIED = np.linspace(0.08, 8.0, 100) * PSI  # the same curve stopped short of the collapse
YADE_MAT = Material(E=10e6 * PSI, nu=0.2, f=0.2, r=0.1 * IN)
YADE_D = np.arange(2.0, 15.0, 2.0) * PSI


def fig411():
    """The Figure 4.11 factorial of the factorial study: F × ν × E × σ3 = 4 × 5 × 6 × 4 = 480
    curves of 50 increments, loose planar array, one-dimensional compression to 50 psi."""
    from virtual_lab.studies.factorial import FACTORIALS, SIGMA3

    array, test, F, nu, E, to = FACTORIALS["Figure 4.11"]
    g = np.meshgrid(np.array(F), np.array(nu), np.array(E) * PSI, np.array(SIGMA3) * PSI, indexing="ij")
    mat = Material(E=g[2].ravel(), nu=g[1].ravel(), f=g[0].ravel(), r=0.00254)
    return array, mat, g[3].ravel(), np.linspace(to / 50, to, 50) * PSI


def contact_paths(n):
    N0 = 2 * LBF
    k = np.arange(n)
    T = 0.3 * N0 * 0.6 * np.sin(2 * np.pi * k / 50.0)  # cycles of 50 steps
    return np.full(n, N0), N0 * (1 + 0.5 * np.sin(2 * np.pi * k / 50.0 + 1.0)), T


def targets():
    print(f"issue 11 item 3 targets (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    for tang, target in (("mindlin-deresiewicz", 2e-3), ("no-slip", 5e-3)):
        rep = 1 if tang == "no-slip" else 3
        tb, _ = best_of(lambda: triaxial(model("loose-3d", "consistent", MAT_CURVE, tang, True), 10 * PSI, D100), rep)
        ta, _ = best_of(lambda: triaxial(model("loose-3d", "consistent", MAT_CURVE, tang), 10 * PSI, D100), 20)
        row(f"100-point loose-3d triaxial, {tang}, to collapse", tb, ta, target)
        tb, _ = best_of(lambda: triaxial(model("loose-3d", "consistent", MAT_CURVE, tang, True), 10 * PSI, D100_CARRIED), rep)
        ta, _ = best_of(lambda: triaxial(model("loose-3d", "consistent", MAT_CURVE, tang), 10 * PSI, D100_CARRIED), 20)
        row(f"100-point loose-3d triaxial, {tang}, no event", tb, ta, target)
    print("  (E = 10e6 psi, nu = 0.2, f = 0.3, r = 0.1 in, sigma3 = 10 psi, dsigma1 = 0.1 .. 10 psi; the model is built in the timing)")
    tb, cb = best_of(lambda: triaxial(model("loose-3d", "consistent", YADE_MAT, "no-slip", True), 30 * PSI, YADE_D), 3)
    ta, ca = best_of(lambda: triaxial(model("loose-3d", "consistent", YADE_MAT, "no-slip"), 30 * PSI, YADE_D), 50)
    row("YADE 7-point curve (no-slip, sigma3 30 psi, 2..14 psi)", tb, ta)
    diff = float(np.abs(ca.eps1 - cb.eps1).max() / np.abs(cb.eps1).max())
    print(f"  {'':58s} YADE 2023.02a {YADE_SECONDS} s: {YADE_SECONDS / tb:,.0f}x before, {YADE_SECONDS / ta:,.0f}x after "
          f"(target >= 10,000x: {'met' if YADE_SECONDS / ta >= 1e4 else 'NOT met'}); closed form - per-point = {diff:.1e} of eps1")
    array, mat, s3, d = fig411()
    for form in ("published", "consistent"):
        tb, cb = best_of(lambda: one_dimensional(model(array, form, mat, reference=True), s3, d), 1)
        ta, ca = best_of(lambda: one_dimensional(model(array, form, mat), s3, d), 5)
        same = bool(np.array_equal(ca.eps1.filled(0), cb.eps1.filled(0)) and np.array_equal(ca.sigma3, cb.sigma3))
        row(f"Figure 4.11 factorial, 480 x 50, {form}", tb, ta, 0.1, unit="s")
        threads = ""
        if form == "consistent":
            from virtual_lab.specimen import drivers

            n = drivers.threads_for(drivers.work(model(array, form, mat), d.size))
            threads = f"; {n} thread{'s' if n > 1 else ''} ({drivers.THREADS_VARIABLE})"
        print(f"  {'':58s} same curves bit for bit: {same}; CPU time after: "
              f"{cpu_of(lambda: one_dimensional(model(array, form, mat), s3, d)):.3f} s{threads}")
    n = 1_000_000
    Nc, Nv, T = contact_paths(n)
    mat = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
    for label, N in (("constant N", Nc), ("N and T varying", Nv)):
        tb, rb = best_of(lambda: contact_path(mat, N, T, reference=True), 1)
        ta, ra = best_of(lambda: contact_path(mat, N, T), 3)
        row(f"1,000,000-step cyclic contact path, {label}", tb, ta, 1.0 if label != "constant N" else None, unit="s")
        print(f"  {'':58s} breakpoints held: {ra['max_breakpoints']}; delta differs by "
              f"{np.abs(ra['delta'] - rb['delta']).max() / np.abs(rb['delta']).max():.1e} of its range; "
              f"CPU time after: {cpu_of(lambda: contact_path(mat, N, T), 2):.3f} s")
    print(f"  peak resident memory so far: {peak_mib():.0f} MiB")


def cpu_of(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


# ----------------------------------------------------------------------------- first call
FIRST_CALL = r"""
import time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import numpy as np
from virtual_lab.specimen.contact import Material
from virtual_lab.specimen.drivers import triaxial
from virtual_lab.specimen.models import make_model
t2 = time.perf_counter()
mat = Material(10e6 * 6894.757293168, 0.2, 0.3, 0.00254)
d = np.linspace(0.1, 10.0, 100) * 6894.757293168
triaxial(make_model("loose-3d", "consistent", mat), 10 * 6894.757293168, d)
t3 = time.perf_counter()
triaxial(make_model("loose-3d", "consistent", mat), 10 * 6894.757293168, d)
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def first_call():
    print("\nfirst call in a fresh process (numba kernels cached on disk, cache=True), median of 3")
    runs = []
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", FIRST_CALL], capture_output=True, text=True, check=True, env=os.environ)
        runs.append([float(x) for x in out.stdout.split()])
    numba_import, imports, first, second = np.median(np.array(runs), axis=0)
    print(f"  import numba {numba_import:.3f} s; the specimen modules {imports:.3f} s; first 100-point curve {first:.3f} s "
          f"(numba's code generator starts and the cached kernels load); second {1e3 * second:.2f} ms")


# ----------------------------------------------------------------------------- growth
def exponent(sizes, times):
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def growth():
    print("\nhow the cost grows (after; the exponent is the slope of log time against log size)")
    # curve points
    sizes = (25, 100, 400)
    ts = [best_of(lambda: triaxial(model("loose-3d", "consistent", MAT_CURVE), 10 * PSI, np.linspace(8.0 / s, 8.0, s) * PSI), 20)[0]
          for s in sizes]
    print(f"  curve points {sizes}: {', '.join(fmt_ms(t) for t in ts)}  exponent {exponent(sizes, ts):.2f} (loose-3d triaxial to 8 psi)")
    # parameter sets
    array, mat, s3, d = fig411()
    sizes = (30, 120, 480)
    for form in ("consistent", "published"):
        ts = []
        for P in sizes:
            sub = Material(mat.E[:P], mat.nu[:P], mat.f[:P], 0.00254)
            ts.append(best_of(lambda: one_dimensional(model(array, form, sub), s3[:P], d), 3)[0])
        print(f"  parameter sets {sizes}: {', '.join(fmt_ms(t) for t in ts)}  exponent {exponent(sizes, ts):.2f} "
              f"(Figure 4.11 grid, {form})")
    # contacts: the fcc lattice with every contact repeated k = 1, 2, 4 times (C = 6, 12, 24;
    # volume × k, so every contact carries the same forces), solved contact by contact and by
    # families (the repeats fall into the same 2 families as fcc's own contacts)
    from virtual_lab.specimen.arrays import LATTICES, Lattice
    from virtual_lab.specimen.models import ConsistentModel

    fcc = LATTICES["fcc"]
    mat = Material(10e6 * PSI, 0.2, 0.6, 0.1 * IN)
    d = np.linspace(0.2, 20.0, 100) * PSI
    sizes = (1, 2, 4)
    lattices = [Lattice(f"fcc x{k}", 3, np.tile(fcc.normals, (k, 1)), fcc.axis, fcc.volume_factor * k) for k in sizes]
    for fam in (False, True):
        ts = []
        for lat in lattices:
            def run():
                m = ConsistentModel(lat, mat)
                if not fam:
                    m.families = (np.arange(m.C), np.ones(m.C), np.arange(m.C))
                return triaxial(m, 20 * PSI, d)
            ts.append(best_of(run, 20)[0])
        label = "by families (2 of them, 3 sign classes)" if fam else "contact by contact"
        print(f"  contacts (6, 12, 24): {', '.join(fmt_ms(t) for t in ts)}  exponent {exponent([6 * k for k in sizes], ts):.2f} "
              f"({label}; 100-point fcc triaxial, f = 0.6)")
    # contact-path steps
    sizes = (10_000, 100_000, 1_000_000)
    mat = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
    ts = []
    for n in sizes:
        _, Nv, T = contact_paths(n)
        ts.append(best_of(lambda: contact_path(mat, Nv, T), 3)[0])
    print(f"  contact-path steps {sizes}: {', '.join(f'{t:.4f} s' for t in ts)}  exponent {exponent(sizes, ts):.2f}")
    print(f"  peak resident memory so far: {peak_mib():.0f} MiB")


# ----------------------------------------------------------------------------- issue 2 tables
def curves():
    mat = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
    print("\n100-point curves (sigma3 = 10 psi; triaxial to 8 psi, one-dimensional to 100 psi), before -> after [ms]")
    print(f"{'array':14s} {'formulation':12s} {'triaxial':>22s} {'one-dimensional':>24s}")
    for arr in ("loose-planar", "dense-planar", "loose-3d", "fcc"):
        for form in ("published", "consistent"):
            if form == "published" and arr == "fcc":
                continue
            d_tx = np.linspace(0.08, 8.0, 100) * PSI
            d_1d = np.linspace(1.0, 100.0, 100) * PSI
            out = []
            for run, d in ((triaxial, d_tx), (one_dimensional, d_1d)):
                tb, _ = best_of(lambda: run(model(arr, form, mat, reference=True), 10 * PSI, d), 2)
                ta, _ = best_of(lambda: run(model(arr, form, mat), 10 * PSI, d), 5)
                out.append(f"{1e3 * tb:9.2f} -> {1e3 * ta:7.2f}")
            print(f"{arr:14s} {form:12s} {out[0]:>22s} {out[1]:>24s}")


def speed_vs_error():
    # ε1 at Δσ1 = 6 psi (σ3 = 10 psi), loose 3D array, consistent formulation, against the
    # increment count; reference: 2048 increments.  Monotone triaxial loading with the
    # Mindlin–Deresiewicz law is path-exact per straight step (the slip annulus only grows),
    # so its error is rounding; the no-slip law follows the stress path in closed form on this
    # statically determinate array (its per-point form, the reference, shows the O(h^2) error
    # of straight strain steps); one-dimensional compression (σ3 solved each increment).
    mat = Material(E=10e6 * PSI, nu=0.2, f=0.3, r=0.1 * IN)
    target = 6.0 * PSI
    scenarios = {
        "triaxial, M-D": lambda n: triaxial(model("loose-3d", "consistent", mat), 10 * PSI, np.linspace(target / n, target, n)),
        "triaxial, no-slip": lambda n: triaxial(model("loose-3d", "consistent", mat, "no-slip"), 10 * PSI, np.linspace(target / n, target, n)),
        "  per point (ref.)": lambda n: stress_path(model("loose-3d", "consistent", mat, "no-slip", True), 10 * PSI,
                                                   np.stack([10 * PSI + np.linspace(target / n, target, n), np.full(n, 10 * PSI)], 1)),
        "one-dim, M-D": lambda n: one_dimensional(model("loose-3d", "consistent", mat), 10 * PSI, np.linspace(10 * target / n, 10 * target, n)),
    }
    print("\nspeed against error: eps1 at the last point, loose 3D, consistent (reference: 2048 increments, closed form for no-slip)")
    print(f"{'scenario':20s} {'increments':>10s} {'time [ms]':>10s} {'rel. error':>11s}")
    refs = {}
    for name, run in scenarios.items():
        ref_name = "triaxial, no-slip" if "ref." in name else name
        if ref_name not in refs:
            refs[ref_name] = float(run(2048).eps1[0, -1])
        ref = refs[ref_name]
        for n in (1, 4, 16, 64, 256):
            t, c = best_of(lambda: run(n), 3 if "ref." not in name else 1)
            e = float(c.eps1[0, -1])
            print(f"{name:20s} {n:10d} {1e3 * t:10.2f} {abs(e - ref) / abs(ref):11.2e}")
    pub = triaxial(make_model("loose-3d", "published", mat), 10 * PSI, [target])
    con = triaxial(make_model("loose-3d", "consistent", mat), 10 * PSI, [target])
    print(f"(eps1 at dsigma1 = 6 psi: published {float(pub.eps1[0, 0]):.6e}, consistent {float(con.eps1[0, 0]):.6e})")


def threads_table():
    """The consistent compiled path with its parameter sets shared among threads against one
    thread: first sets of the Figure 4.11 grid (loose planar array, one-dimensional compression to
    50 psi) at 10 and 50 increments, best of 5; the work in ``drivers.work`` units, the threads'
    threshold ``drivers.THREADED_WORK`` and what the machine offers."""
    from virtual_lab.specimen import drivers

    array, mat, s3, d = fig411()
    n = drivers.available_threads()
    print(f"\nconsistent compiled path, 1 thread against {n} (load average {os.getloadavg()[0]:.1f}; "
          f"threads from {drivers.THREADED_WORK} work units)")
    chosen = drivers.threads_for
    try:
        for P in (4, 16, 30, 120, 480):
            sub = Material(E=mat.E[:P], nu=mat.nu[:P], f=mat.f[:P], r=mat.r)
            for steps in (10, 50):
                dd = np.linspace(d[-1] / steps, d[-1], steps)
                best = {}
                for k in (1, n):
                    drivers.threads_for = lambda units, k=k: k
                    best[k], _ = best_of(lambda: one_dimensional(model(array, "consistent", sub), s3[:P], dd), 5)
                units = drivers.work(model(array, "consistent", sub), steps)
                used = chosen(units)
                print(f"  {P:4d} sets x {steps:2d} increments = {units:6d} units: 1 thread {fmt_ms(best[1])}, "
                      f"{n} threads {fmt_ms(best[n])}, x{best[1] / best[n]:.2f}; the default uses {used}")
    finally:
        drivers.threads_for = chosen


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the issue-11 targets and the first call only")
    ap.add_argument("--threads", action="store_true", help="only the threads table of the consistent compiled path")
    args = ap.parse_args(argv)
    if args.threads:
        one_dimensional(model("loose-planar", "consistent", MAT_CURVE), 10 * PSI, D100[:3])
        threads_table()
        return
    # load the compiled kernels before timing anything
    triaxial(model("loose-3d", "consistent", MAT_CURVE), 10 * PSI, D100[:3])
    triaxial(model("loose-3d", "consistent", MAT_CURVE, "no-slip"), 10 * PSI, D100[:3])
    one_dimensional(model("loose-planar", "published", MAT_CURVE), 10 * PSI, D100[:3])
    one_dimensional(model("loose-planar", "consistent", MAT_CURVE), 10 * PSI, D100[:3])
    contact_path(MAT_CURVE, [1.0, 2.0], [0.1, 0.2])
    contact_path(MAT_CURVE, [1.0, 2.0], [0.1, 0.2], reference=True)
    targets()
    first_call()
    if not args.quick:
        growth()
        curves()
        speed_vs_error()
    print(f"\npeak resident memory: {peak_mib():.0f} MiB")


if __name__ == "__main__":
    main()
