"""The main job (``virtual-lab demo``): a set of the report's stress-strain curves.

Until the virtual rig exists, the main job computes two families of the parametric study of
report 99-1 (Chapter IV "The Parametric Study", Chapter V), each for the four confining
pressures of the factorials, σ3 = 5, 10, 20 and 30 psi, and for both formulations
(``published``: the report's equations; ``consistent``: Love–Weber stresses and affine
kinematics with full contact history):

* the loose planar array under one-dimensional compression, the box F = 0.15, ν = 0.20,
  E = 10 × 10⁶ psi of Figure 4.11 (compare Figures 5.1–5.5);
* the loose three-dimensional array under triaxial compression, the box F = 0.2, ν = 0.2,
  E = 10 × 10⁶ psi of Figure 4.13 (compare Figures 5.11–5.16); its curves end where the array
  collapses (sliding, Chapter V "Failure of Three Dimensional Loose Array").

It prints the curves as tables (Δσ1 [psi] against ε1 [%], increments from the hydrostatic
state, compression positive) with the events (sliding onset, collapse), and writes into the
output directory ``curves.png`` (matplotlib, Agg) and ``curves.csv`` (every computed point,
units in the header), each atomically (temporary file, then ``os.replace``).

The sphere radius is 0.1 in; the strains of these arrays do not depend on it.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import units
from ..fileio import atomic_path, check_output_folder, write_bytes

_PSI = units.factor("stress", "us")  # [Pa per psi]
_IN = units.factor("length", "us")  # [m per in]
FORMULATIONS = ("published", "consistent")
DEFAULT_OUT = "out/demo"
FILES = ("curves.png", "curves.csv")  # what --out receives


#: the commands' descriptions (argparse reflows them)
DEMO_DESCRIPTION = """\
The main job until the virtual rig exists: stress-strain curves of the report's parametric study
(loose planar array under one-dimensional compression, Fig 4.11 box F = 0.15, nu = 0.20, E =
10e6 psi; loose 3D array under triaxial compression, Fig 4.13 box F = 0.2, nu = 0.2, E = 10e6
psi), sigma3 = 5, 10, 20, 30 psi, both formulations. Prints them as tables (psi, %) and writes
curves.png and curves.csv to --out."""


@dataclass(frozen=True)
class Family:
    """One family of curves: an array, a test, one box of a factorial, four confining pressures.

    E [Pa], nu [-], f [-], r [m]; sigma3 [Pa] (one curve each); dsigma1 [Pa] the computed
    increments of σ1; ``table_every`` prints every n-th of them.
    """

    title: str
    array: str
    test: str
    E: float
    nu: float
    f: float
    r: float
    sigma3: tuple[float, ...]
    dsigma1: tuple[float, ...]
    table_every: int
    source: str


_SIGMA3 = tuple(s * _PSI for s in (5.0, 10.0, 20.0, 30.0))

FAMILIES = (
    Family("Loose planar array, one-dimensional compression", "loose-planar", "one-dimensional",
           E=10e6 * _PSI, nu=0.20, f=0.15, r=0.1 * _IN, sigma3=_SIGMA3,
           dsigma1=tuple(k * _PSI for k in range(1, 61)), table_every=5,
           source="report 99-1 Fig 4.11 box F = 0.15, nu = 0.20, E = 10e6 psi"),
    Family("Loose 3D array, triaxial compression", "loose-3d", "triaxial",
           E=10e6 * _PSI, nu=0.2, f=0.2, r=0.1 * _IN, sigma3=_SIGMA3,
           dsigma1=tuple(0.25 * k * _PSI for k in range(1, 81)), table_every=4,
           source="report 99-1 Fig 4.13 box F = 0.2, nu = 0.2, E = 10e6 psi"),
)


def compute(family: Family) -> dict:
    """Curves of a family per formulation: ``{formulation: StressStrainCurve}`` (one parameter
    set per σ3)."""
    from .. import Specimen

    P = len(family.sigma3)
    sets = {"modulus": np.full(P, family.E), "poisson": np.full(P, family.nu), "friction": np.full(P, family.f),
            "radius": np.full(P, family.r)}
    return {form: Specimen(family.array, form, **sets).curve(family.test, np.asarray(family.sigma3),
                                                             np.asarray(family.dsigma1))
            for form in FORMULATIONS}


def _pct(eps):
    return None if eps is None else 100.0 * eps


def write_table(out, family: Family, curves: dict) -> None:
    """Δσ1 [psi] against ε1 [%] for each (formulation, σ3), then the events."""
    s3 = [s / _PSI for s in family.sigma3]
    out.write(f"{family.title} ({family.source}, r = {family.r / _IN:g} in)\n")
    out.write("eps1 [%], increment from the hydrostatic state, compression positive; '-': collapsed\n")
    width = 9
    group = width * len(s3) + 2 * (len(s3) - 1)
    out.write(" " * 13 + "".join(f"  {form:^{group}}" for form in curves) + "\n")
    out.write(f"{'sigma3 [psi]':>13}" + "".join("".join(f"  {s:>{width}g}" for s in s3) for _ in curves) + "\n")
    out.write(f"{'dsigma1 [psi]':>13}\n")
    rows = {form: [c[p].rows() for p in range(len(s3))] for form, c in curves.items()}
    for k in range(family.table_every - 1, len(family.dsigma1), family.table_every):
        cells = []
        for form in curves:
            for p in range(len(s3)):
                e = _pct(rows[form][p][k]["eps1"])
                cells.append(f"{'-' if e is None else format(e, '.4g'):>{width}}")
        out.write(f"{family.dsigma1[k] / _PSI:>13g}" + "".join(f"  {c}" for c in cells) + "\n")
    out.write("events:\n")
    for form, c in curves.items():
        for p, s in enumerate(s3):
            found = [f"{e.kind} at dsigma1 = {e.values['dsigma1'] / _PSI:.4g} psi" for e in c[p].events
                     if "dsigma1" in e.values]
            out.write(f"  {form:>10}, sigma3 = {s:g} psi: {'; '.join(found) or 'none'}\n")
    out.write("\n")


def csv_text(results: list[tuple[Family, dict]]) -> str:
    """Every computed point, long format, units in the header."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["array", "test", "formulation", "E [psi]", "nu", "f", "r [in]", "sigma3_0 [psi]",
                "dsigma1 [psi]", "sigma1 [psi]", "sigma3 [psi]", "eps1 [in/in]", "eps3 [in/in]", "state"])
    for family, curves in results:
        for form, c in curves.items():
            for p, s3 in enumerate(family.sigma3):
                for r in c[p].rows():
                    w.writerow([family.array, family.test, form, family.E / _PSI, family.nu, family.f,
                                family.r / _IN, s3 / _PSI, r["dsigma1"] / _PSI, r["sigma1"] / _PSI,
                                r["sigma3"] / _PSI, "" if r["eps1"] is None else r["eps1"],
                                "" if r["eps3"] is None else r["eps3"], r["state"]])
    return buf.getvalue()


def plot(results: list[tuple[Family, dict]]):
    """One panel per family: Δσ1 [psi] against ε1 [%]; colour σ3, line style formulation."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0 * len(results), 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    styles = {"published": "-", "consistent": "--"}
    for ax, (family, curves) in zip(fig.subplots(1, len(results), squeeze=False)[0], results):
        for form, c in curves.items():
            for p, s3 in enumerate(family.sigma3):
                ok = ~np.ma.getmaskarray(c[p].eps1)
                x = np.concatenate([[0.0], 100.0 * np.asarray(c[p].eps1[ok])])
                y = np.concatenate([[0.0], np.asarray(c.dsigma1)[ok] / _PSI])
                ax.plot(x, y, styles[form], color=f"C{p}", label=f"σ3 = {s3 / _PSI:g} psi, {form}")
        ax.set_title(f"{family.title}\n{family.source}", fontsize=9)
        ax.set_xlabel("axial strain ε1 [%]")
        ax.set_ylabel("stress increment Δσ1 [psi]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def run_demo(out_dir, out=None, overwrite: bool = False) -> list[Path]:
    """Compute, print and write the main job's curves; returns the files written."""
    out = out or sys.stdout
    out_dir = check_output_folder(out_dir, "--out", names=FILES, overwrite=overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for family in FAMILIES:
        curves = compute(family)
        write_table(out, family, curves)
        results.append((family, curves))
    fig = plot(results)
    written = [out_dir / name for name in FILES]
    with atomic_path(written[0]) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    write_bytes(written[1], csv_text(results).encode())
    for path in written:
        out.write(f"wrote {path}\n")
    return written


def _handler(args) -> int:
    run_demo(args.out, overwrite=args.overwrite)
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "demo", help="the main job: a set of the report's stress-strain curves, table and plot",
        description=DEMO_DESCRIPTION)
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                   help=f"directory for curves.png and curves.csv (default {DEFAULT_OUT})")
    p.add_argument("--overwrite", action="store_true", help="replace existing curves.png and curves.csv instead of "
                   "refusing")
    p.set_defaults(handler=_handler)
    return p
