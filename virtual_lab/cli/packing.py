"""``virtual-lab packing make`` and ``virtual-lab packing show``: DEM packings (issue 14).

``make`` writes a packing file (:mod:`virtual_lab.specimen.dem.packing`): a regular lattice
(stress-free, no LAMMPS needed) or a random polydisperse packing compressed from a gas to σ3 on
LAMMPS (:mod:`virtual_lab.specimen.dem.generate`).  ``show`` prints a packing file's
description: particles, void ratio, coordination number, fabric.  ``curve`` runs the DEM
specimen's stress-strain curve on a packing file, on ``--ranks`` MPI ranks
(:mod:`virtual_lab.specimen.dem.parallel`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from .. import units as U
from ..errors import InputError
from ..fileio import check_output_file
from .common import _Options, write_json

KINDS = ("lattice", "random")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("packing", help="make or show a DEM packing file",
                              description="DEM packings for the specimen model 'dem' (LAMMPS).")
    sub = p.add_subparsers(dest="packing_command", required=True, metavar="ACTION")
    from ..specimen.dem.packing import LATTICES, PSD_NAMES

    make = sub.add_parser(
        "make", help="write a packing file",
        description="Write a packing file: a regular lattice at its stress-free state (--lattice), "
                    "or a random packing compressed isotropically from a gas to --sigma3 on LAMMPS "
                    "(--particles, --psd, --seed; needs the 'dem' extra).")
    what = make.add_mutually_exclusive_group(required=True)
    what.add_argument("--lattice", choices=LATTICES, help="a regular array (the array models' lattices)")
    what.add_argument("--particles", type=int, metavar="N", help="a random packing of N spheres")
    make.add_argument("--cells", type=int, default=2, metavar="N",
                      help="lattice cells along each axis, 2 <= N <= 40 (default 2: 48 spheres for loose-3d)")
    make.add_argument("--radius", default="0.1 in", metavar="R", help="lattice sphere radius (in, or m; default 0.1 in)")
    make.add_argument("--psd", metavar="SPEC",
                      help="particle sizes of a random packing: " + ", ".join(PSD_NAMES) +
                           ", 'uniform:D' or 'D1:M1,D2:M2,...' (diameters in in, or m with --units si, "
                           "with mass fractions)")
    make.add_argument("--seed", type=int, metavar="K", help="seed of the random packing (integer >= 0)")
    make.add_argument("--prep-friction", metavar="F", default=None,
                      help="contact friction while the gas is compressed (sets the density: 0 dense, "
                           "high loose); default --friction")
    make.add_argument("--modulus", required=True, metavar="E", help="Young's modulus of the spheres, E > 0 (psi, or Pa)")
    make.add_argument("--poisson", required=True, metavar="NU", help="Poisson's ratio, 0 <= nu < 0.5")
    make.add_argument("--friction", required=True, metavar="F", help="friction coefficient, f >= 0")
    make.add_argument("--sigma3", required=True, metavar="S",
                      help="confining pressure the packing is made for, > 0 (psi, or Pa)")
    make.add_argument("--out", required=True, metavar="FILE", help="packing file to write (.npz)")
    make.add_argument("--overwrite", action="store_true", help="replace an existing --out file instead of refusing")
    _output_options(make)
    make.set_defaults(handler=run_make)

    curve = sub.add_parser(
        "curve", help="stress-strain curve of the DEM specimen on a packing file",
        description="Stress-strain curve of the DEM specimen (LAMMPS) on a packing file from the "
                    "hydrostatic state, with the servo's report of every point; --ranks N runs "
                    "LAMMPS on N MPI ranks (mpiexec).")
    curve.add_argument("file", metavar="FILE", help="a packing file written by 'virtual-lab packing make'")
    from ..specimen.names import TESTS

    curve.add_argument("--test", required=True, choices=TESTS, help="triaxial, one-dimensional or proportional")
    curve.add_argument("--sigma3", required=True, metavar="S", help="confining pressure, >= 0 (psi, or Pa)")
    curve.add_argument("--dsigma1", required=True, metavar="V1,V2,...", help="increments of sigma1, comma-separated")
    curve.add_argument("--ratio", metavar="M", default=None, help="dsigma3/dsigma1 for --test proportional")
    curve.add_argument("--ranks", type=int, default=1, metavar="N", help="MPI ranks (default 1)")
    curve.add_argument("--stress-tol", metavar="X", default=None,
                       help="servo: stress error allowed, relative (default 1e-4 lattices, 1e-3 random)")
    curve.add_argument("--force-tol", metavar="X", default=None,
                       help="servo: unbalanced-force ratio allowed (default 1e-4 lattices, 1e-3 random)")
    _output_options(curve)
    curve.set_defaults(handler=run_curve)

    show = sub.add_parser("show", help="describe a packing file",
                          description="Particles, void ratio, coordination number and fabric of a packing file.")
    show.add_argument("file", metavar="FILE", help="a packing file written by 'virtual-lab packing make'")
    _output_options(show)
    show.set_defaults(handler=run_show)


def _output_options(parser) -> None:
    parser.add_argument("--units", choices=U.UNIT_SYSTEMS, default="us",
                        help="unit system of bare numbers and of the output: us = psi, in (default); si = Pa, m")
    parser.add_argument("--format", choices=("table", "json"), default="table", help="output: table (default) or json")


# --------------------------------------------------------------------------- make
def run_make(args) -> int:
    from ..specimen.dem import packing as pk

    check_output_file(args.out, "--out", overwrite=args.overwrite)  # before the packing is made
    opts = _Options(args.units)
    E = opts.quantity("modulus", args.modulus, "modulus")
    nu = opts.quantity("poisson", args.poisson, "dimensionless")
    f = opts.quantity("friction", args.friction, "dimensionless")
    s3 = opts.quantity("sigma3", args.sigma3, "stress")
    if not s3 > 0:
        raise InputError("--sigma3", args.sigma3, "a confining pressure > 0")
    with opts.blame():
        if args.lattice is not None:
            for option in ("psd", "seed", "prep_friction"):
                if getattr(args, option) is not None:
                    raise InputError("--" + option.replace("_", "-"), getattr(args, option), "only with --particles")
            r = opts.quantity("radius", args.radius, "length")
            opts.note("cells", "--cells", args.cells)
            packing = pk.lattice_packing(args.lattice, r, args.cells)
            _check_material(E, nu, f)
            packing.metadata.update({"material": {"modulus": E, "poisson": nu, "friction": f}, "sigma3": s3})
            packing.metadata["description"] = pk.describe(packing)
        else:
            packing = random_from_args(args, opts, E, nu, f, s3)
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        pk.save_packing(packing, args.out)
    _print(packing, args, sys.stdout, written=args.out)
    return 0


def _check_material(E, nu, f) -> None:
    if not E > 0:
        raise InputError("modulus", E, "E > 0")
    if not 0 <= nu < 0.5:
        raise InputError("poisson", nu, "0 <= nu < 0.5")
    if not f >= 0:
        raise InputError("friction", f, "f >= 0")


def random_from_args(args, opts: _Options, E, nu, f, s3):
    """The random packing of ``--particles``, ``--psd``, ``--seed`` (and ``--prep-friction`` if
    the command has it) compressed to ``s3`` [Pa] with the material E, ν, f (shared with
    ``curve --array dem``)."""
    from ..specimen.dem import packing as pk
    from ..specimen.dem.generate import random_packing

    if args.psd is None:
        raise InputError("--psd", None, "a particle-size distribution with --particles")
    if args.seed is None:
        raise InputError("--seed", None, "an integer >= 0 with --particles")
    opts.note("particles", "--particles", args.particles)
    opts.note("seed", "--seed", args.seed)
    opts.note("psd", "--psd", args.psd)
    prep_text = getattr(args, "prep_friction", None)
    prep = None if prep_text is None else opts.quantity("prep_friction", prep_text, "dimensionless", "--prep-friction")
    psd = pk.parse_psd(args.psd, length_unit=U.factor("length", args.units))
    _check_material(E, nu, f)
    return random_packing(psd, args.particles, args.seed, modulus=E, poisson=nu, friction=f, sigma3=s3,
                          prep_friction=prep, progress=lambda text: sys.stderr.write(f"packing: {text}\n"))


# --------------------------------------------------------------------------- curve
def dem_curve_result(opts: _Options, packing_file: str, test: str, sigma3: float, dsigma1, *, ratio=None, ranks=1,
                     stress_tol=None, force_tol=None, shown_packing: str | None = None) -> dict:
    """The DEM specimen's curve on ``packing_file`` as the JSON contract of ``curve`` (``rows``,
    ``events`` in display units) plus ``packing``, ``ranks`` and the servo's report of every
    point; shared by ``packing curve`` and ``curve --array dem``.  ``stress_tol``/``force_tol``:
    the option texts (None: the defaults of the packing's kind)."""
    from ..specimen.dem import packing as pk
    from ..specimen.dem.model import default_settings
    from ..specimen.dem.parallel import run_curve as dem_curve

    system = opts.system
    opts.note("ranks", "--ranks", ranks)
    with opts.blame():
        packing = pk.load_packing(packing_file)
        settings = default_settings(packing.metadata.get("kind"))
        for name, text in (("stress_tol", stress_tol), ("force_tol", force_tol)):
            if text is not None:
                value = opts.quantity(name, text, "dimensionless", "--" + name.replace("_", "-"))
                settings = type(settings)(**{**settings.to_dict(), name: value})
        res = dem_curve(packing_file, test, sigma3, dsigma1, ranks=ranks, ratio=ratio, servo=settings)
    stress = lambda d: {k: (U.to_display(v, "stress", system) if k in ("sigma1", "sigma3", "dsigma1") else v)  # noqa: E731
                        for k, v in d.items()}
    return {"array": "dem", "formulation": "dem", "tangential": "no-slip", "test": test,
            "packing": shown_packing or packing_file, "ranks": res["ranks"],
            "units": {k: U.unit_label(k, system) for k in ("stress", "length", "strain")},
            "parameters": {"sigma3": U.to_display(sigma3, "stress", system),
                           **({"ratio": ratio} if ratio is not None else {}),
                           "stress_tol": settings.stress_tol, "force_tol": settings.force_tol},
            "rows": [stress(r) for r in res["rows"]], "events": [stress(e) for e in res["events"]],
            "servo": [{k: r[k] for k in ("converged", "moves", "steps", "stress_error", "unbalanced", "sliding", "reason")}
                      for r in res["servo"]]}


def write_dem_curve_text(out, res: dict, system: str) -> None:
    """The table form of :func:`dem_curve_result`."""
    from .common import write_table

    columns = [("dsigma1", "stress", ".6g"), ("sigma1", "stress", ".6g"), ("sigma3", "stress", ".6g"),
               ("eps1", "strain", ".6e"), ("eps3", "strain", ".6e"), ("state", "", "")]
    out.write(f"DEM specimen on {res['packing']}, {res['test']} test, {res['ranks']} rank(s)\n")
    write_table(out, columns, res["rows"], system)
    out.write("\nevents:" + ("" if res["events"] else " none") + "\n")
    for e in res["events"]:
        out.write(f"  {e['kind']}: dsigma1 = {e.get('dsigma1', float('nan')):.6g}\n")
    done = sum(r["converged"] for r in res["servo"])
    out.write(f"servo: {done} of {len(res['servo'])} stress points converged\n")


def run_curve(args) -> int:
    opts = _Options(args.units)
    s3 = opts.quantity("sigma3", args.sigma3, "stress")
    dsigma1 = opts.quantities("dsigma1", args.dsigma1, "stress")
    ratio = None if args.ratio is None else opts.quantity("ratio", args.ratio, "dimensionless")
    opts.note("packing", "FILE", args.file)
    out = dem_curve_result(opts, args.file, args.test, s3, dsigma1, ratio=ratio, ranks=args.ranks,
                           stress_tol=args.stress_tol, force_tol=args.force_tol)
    if args.format == "json":
        write_json(sys.stdout, out)
    else:
        write_dem_curve_text(sys.stdout, out, args.units)
    return 0


# --------------------------------------------------------------------------- show
def run_show(args) -> int:
    from ..specimen.dem import packing as pk

    opts = _Options(args.units)
    opts.note("packing", "FILE", args.file)
    with opts.blame():
        packing = pk.load_packing(args.file)
    _print(packing, args, sys.stdout)
    return 0


def summary(packing, system: str) -> dict:
    """The JSON contract of ``packing show``: what the packing is, its material and σ3 in display
    units, and its description (:func:`~virtual_lab.specimen.dem.packing.describe`)."""
    from ..specimen.dem.packing import describe

    meta = packing.metadata
    d = describe(packing)
    length = U.unit_label("length", system)
    out = {"kind": meta.get("kind"), "particles": d["particles"], "contacts": d["contacts"],
           "void_ratio": d["void_ratio"], "solid_fraction": d["solid_fraction"],
           "coordination": d["coordination"], "mechanical_coordination": d["mechanical_coordination"],
           "rattlers": d["rattlers"], "fabric": d["fabric"], "fabric_anisotropy": d["fabric_anisotropy"],
           "normal_elevation": d["normal_elevation"],
           f"radius_min [{length}]": U.to_display(d["radius_min"], "length", system),
           f"radius_max [{length}]": U.to_display(d["radius_max"], "length", system),
           f"box [{length}]": [U.to_display(x, "length", system) for x in d["box"]]}
    for key in ("lattice", "cells", "seed", "prep_friction"):
        if key in meta:
            out[key] = meta[key]
    if "psd" in meta:
        out["psd"] = meta["psd"]
    mat = meta.get("material")
    if mat:
        out["material"] = {f"modulus [{U.unit_label('modulus', system)}]": U.to_display(mat["modulus"], "modulus", system),
                           "poisson": mat["poisson"], "friction": mat["friction"]}
    if "sigma3" in meta:
        out[f"sigma3 [{U.unit_label('stress', system)}]"] = U.to_display(meta["sigma3"], "stress", system)
    return out


def _print(packing, args, out, written: str | None = None) -> None:
    info = summary(packing, args.units)
    if written is not None:
        info = {"file": written, **info}
    if args.format == "json":
        write_json(out, info)
        return
    for key, value in info.items():
        if key in ("fabric", "normal_elevation", "psd"):
            continue
        if isinstance(value, float):
            value = format(value, ".6g")
        elif isinstance(value, list):
            value = " ".join(format(v, ".6g") for v in value)
        elif isinstance(value, dict):
            value = ", ".join(f"{k} = {format(v, '.6g') if isinstance(v, float) else v}" for k, v in value.items())
        out.write(f"{key:26s} {value}\n")
    diag = [info["fabric"][k][k] for k in range(3)]
    out.write(f"{'fabric diagonal':26s} {' '.join(format(v, '.4f') for v in diag)}\n")
    el = info["normal_elevation"]
    shares = " ".join(f"{a:.0f}-{b:.0f}:{s:.3f}" for a, b, s in zip(el["edges_deg"][:-1], el["edges_deg"][1:], el["fraction"]))
    out.write(f"{'normals by elevation [deg]':26s} {shares}\n")
