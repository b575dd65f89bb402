"""``virtual-lab curve`` and ``virtual-lab contact``: the particulate specimen without the rig.

References: report 99-1 Chapter III (the curves), Eq 2.1–2.4 (the contact).
"""

from __future__ import annotations

import argparse
import sys

from .. import units
from ..errors import InputError
from ..specimen.arrays import ARRAY_NAMES
from ..specimen.names import TESTS
from .common import (
    DEFAULT_RADIUS, FORMULATIONS, MAX_STEPS, Column, _material, _material_parameters, _Options,
    add_material_options, add_output_options, write_csv, write_json, write_table,
)

# --------------------------------------------------------------------------- curve
CURVE_COLUMNS: list[Column] = [
    ("dsigma1", "stress", ".6g"),
    ("sigma1", "stress", ".6g"),
    ("sigma3", "stress", ".6g"),
    ("eps1", "strain", ".6e"),
    ("eps3", "strain", ".6e"),
    ("state", "", ""),
]
_STRESS_KEYS = ("sigma1", "sigma3", "dsigma1")  # the stresses in curve rows and events [Pa]


#: the commands' descriptions (argparse reflows them)
CURVE_DESCRIPTION = """\
Stress-strain curve of a regular array of equal elastic spheres from the hydrostatic state
sigma1 = sigma3 (report 99-1, Chapter III), or of the DEM specimen on LAMMPS (--array dem with
--packing FILE, or a random packing made on the spot with --particles N --psd SPEC --seed K at
--sigma3; needs the 'dem' extra). Strains are increments from the hydrostatic state,
compression positive; a point beyond collapse is a row with state 'failed' and no strains."""

CONTACT_DESCRIPTION = """\
Two identical elastic spheres in contact (Hertz normal, Mindlin-Deresiewicz tangential; report
99-1 Eq 2.1-2.4) driven through the points (N, T) of --path; prints per point the forces
carried, the approach alpha, the tangential displacement delta, the slide, the stick radius, the
slip state and the energy dissipated so far."""


def stresses_display(d: dict, system: str) -> dict:
    """A copy of a row or event dict with its stresses in display units."""
    return {k: (units.to_display(v, "stress", system) if k in _STRESS_KEYS else v) for k, v in d.items()}


def add_curve_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "curve", help="stress-strain curve of a regular array of spheres",
        description=CURVE_DESCRIPTION)
    p.add_argument("--array", required=True, choices=(*ARRAY_NAMES, "dem"),
                   help="regular array of spheres, or dem: a DEM packing on LAMMPS")
    p.add_argument("--formulation", default=None, choices=FORMULATIONS,
                   help="published: the report's equations; consistent: affine kinematics and "
                        "Love-Weber stresses with full contact history (required with an array; "
                        "not with --array dem)")
    p.add_argument("--test", required=True, choices=TESTS,
                   help="triaxial (sigma3 constant), one-dimensional (eps3 = 0) or proportional "
                        "(dsigma3/dsigma1 = --ratio)")
    add_material_options(p, radius_required=False, required=False)
    p.add_argument("--sigma3", required=True, metavar="S",
                   help="confining pressure of the hydrostatic start, >= 0 (psi, or Pa)")
    dem = p.add_argument_group("DEM specimen (--array dem; the material defaults to the packing file's)")
    what = dem.add_mutually_exclusive_group()
    what.add_argument("--packing", metavar="FILE", help="a packing file written by 'virtual-lab packing make'")
    what.add_argument("--particles", type=int, metavar="N",
                      help="a random packing of N spheres made at --sigma3 (with --psd, --seed and the material)")
    dem.add_argument("--psd", metavar="SPEC", help="particle sizes of --particles (as 'virtual-lab packing make')")
    dem.add_argument("--seed", type=int, metavar="K", help="seed of --particles (integer >= 0)")
    dem.add_argument("--ranks", type=int, default=1, metavar="N", help="MPI ranks LAMMPS runs on (default 1)")
    dem.add_argument("--stress-tol", metavar="X", default=None,
                     help="servo: stress error allowed, relative (default 1e-4 lattices, 1e-3 random)")
    dem.add_argument("--force-tol", metavar="X", default=None,
                     help="servo: unbalanced-force ratio allowed (default 1e-4 lattices, 1e-3 random)")
    p.add_argument("--ratio", metavar="M", default=None,
                   help="stress-path slope m = dsigma3/dsigma1 for --test proportional, 0 <= m <= 1000")
    load = p.add_mutually_exclusive_group(required=True)
    load.add_argument("--dsigma1", metavar="V1,V2,...",
                      help="the increments of sigma1 from the hydrostatic state, comma-separated "
                           "(write --dsigma1=-2,-4 when the first one is negative)")
    load.add_argument("--to", metavar="X", help="final increment of sigma1 (with --steps N)")
    p.add_argument("--steps", type=int, metavar="N", default=None,
                   help=f"number of equal increments up to --to, 1 <= N <= {MAX_STEPS}")
    add_output_options(p)
    p.set_defaults(handler=run_curve)
    return p


def _increments(opts: _Options, args) -> list[float]:
    if args.dsigma1 is not None:
        if args.steps is not None:
            raise InputError("--steps", args.steps, "only with --to X (not with --dsigma1)")
        return opts.quantities("dsigma1", args.dsigma1, "stress")
    if args.steps is None:
        raise InputError("--steps", None, f"an integer 1 <= N <= {MAX_STEPS} with --to X")
    if not 1 <= args.steps <= MAX_STEPS:
        raise InputError("--steps", args.steps, f"an integer 1 <= N <= {MAX_STEPS}")
    to = opts.quantity("dsigma1", args.to, "stress", option="--to")
    if to == 0.0:
        raise InputError("--to", args.to, "a nonzero final increment of sigma1")
    return [to * k / args.steps for k in range(1, args.steps + 1)]


def _ratio(opts: _Options, args):
    """``--ratio`` [-] (only with --test proportional), or None."""
    if args.ratio is None:
        return None
    if args.test != "proportional":
        raise InputError("--ratio", args.ratio, "only with --test proportional")
    return opts.quantity("ratio", args.ratio, "dimensionless")


#: options of the DEM specimen only
_DEM_OPTIONS = ("packing", "particles", "psd", "seed", "stress_tol", "force_tol")


def curve_result(args) -> dict:
    """The ``curve`` command's result as a JSON-ready dict (display units)."""
    if args.array == "dem":
        return dem_curve_from_args(args)
    for option in _DEM_OPTIONS:
        if getattr(args, option) is not None:
            raise InputError("--" + option.replace("_", "-"), getattr(args, option), "only with --array dem")
    if args.ranks != 1:
        raise InputError("--ranks", args.ranks, "only with --array dem")
    for option in ("formulation", "modulus", "poisson", "friction"):
        if getattr(args, option) is None:
            raise InputError("--" + option, None, "a value (required with --array " + args.array + ")")
    system = args.units
    opts = _Options(system)
    with opts.blame():
        radius = args.radius if args.radius is not None else DEFAULT_RADIUS
        mat = _material(opts, args, radius)
        sigma3 = opts.quantity("sigma3", args.sigma3, "stress")
        opts.note("ratio", "--ratio", args.ratio)  # the driver blames "ratio" when it is missing
        ratio = _ratio(opts, args)
        dsigma1 = _increments(opts, args)
        for field in ("array", "formulation", "tangential", "test"):
            opts.note(field, "--" + field, getattr(args, field))
        from .. import Specimen  # the models and their compiled kernels: only when a curve is asked for

        specimen = Specimen(args.array, args.formulation, args.tangential,
                            modulus=mat.E, poisson=mat.nu, friction=mat.f, radius=mat.r)
        curve = specimen.curve(args.test, sigma3, dsigma1, ratio)

    parameters = {**_material_parameters(mat, system), "sigma3": units.to_display(sigma3, "stress", system)}
    if ratio is not None:
        parameters["ratio"] = ratio
    return {
        "array": args.array,
        "formulation": args.formulation,
        "tangential": args.tangential,
        "test": args.test,
        "units": {k: units.unit_label(k, system) for k in ("stress", "length", "strain")},
        "parameters": parameters,
        "rows": [stresses_display(r, system) for r in curve.rows()],
        "events": [stresses_display(e.to_dict(), system) for e in curve.events],
    }


def dem_curve_from_args(args) -> dict:
    """``curve --array dem``: the packing file, or a random packing made on the spot (in a
    temporary file), through ``packing curve``'s code (:func:`~.packing.dem_curve_result`)."""
    import os
    import tempfile

    from .packing import dem_curve_result, random_from_args

    if args.formulation is not None:
        raise InputError("--formulation", args.formulation, "none with --array dem (the DEM's contact law is fixed)")
    if (args.packing is None) == (args.particles is None):
        raise InputError("--packing", None, "a packing file, or --particles N --psd SPEC --seed K, with --array dem")
    opts = _Options(args.units)
    sigma3 = opts.quantity("sigma3", args.sigma3, "stress")
    ratio = _ratio(opts, args)
    dsigma1 = _increments(opts, args)
    if args.packing is not None:
        for option in ("psd", "seed", "modulus", "poisson", "friction", "radius"):
            if getattr(args, option) is not None:
                raise InputError("--" + option, getattr(args, option), "not with --packing (the file has it)")
        opts.note("packing", "--packing", args.packing)
        return dem_curve_result(opts, args.packing, args.test, sigma3, dsigma1, ratio=ratio, ranks=args.ranks,
                                stress_tol=args.stress_tol, force_tol=args.force_tol)
    for option in ("modulus", "poisson", "friction"):
        if getattr(args, option) is None:
            raise InputError("--" + option, None, "a value (required with --particles)")
    if not sigma3 > 0:
        raise InputError("--sigma3", args.sigma3, "a confining pressure > 0 (the random packing is made at it)")
    E = opts.quantity("modulus", args.modulus, "modulus")
    nu = opts.quantity("poisson", args.poisson, "dimensionless")
    f = opts.quantity("friction", args.friction, "dimensionless")
    from ..specimen.dem.packing import save_packing

    with opts.blame():
        packing = random_from_args(args, opts, E, nu, f, sigma3)
    with tempfile.TemporaryDirectory(prefix="vl-dem-curve-") as tmp:
        path = save_packing(packing, os.path.join(tmp, "packing.npz"))
        shown = f"{args.particles} spheres, psd {args.psd}, seed {args.seed}"
        return dem_curve_result(opts, path, args.test, sigma3, dsigma1, ratio=ratio, ranks=args.ranks,
                                stress_tol=args.stress_tol, force_tol=args.force_tol, shown_packing=shown)


def _describe_event(e: dict, system: str) -> str:
    unit = units.unit_label("stress", system)
    where = ", ".join(f"{k} = {e[k]:.6g} {unit}" for k in _STRESS_KEYS if k in e)
    extra = {k: v for k, v in e.items() if k not in (*_STRESS_KEYS, "kind", "step", "detail", "time")}
    text = f"{e['kind']}" + (f" (step {e['step']})" if "step" in e else "") + f": {where}"
    if extra:
        text += ", " + ", ".join(f"{k} = {v}" for k, v in extra.items())
    if e.get("detail"):
        text += f"; {e['detail']}"
    return text


def _print_result(args, out, res: dict, columns: list[Column], write_text) -> int:
    """Print a command's result ``res`` in ``--format``: JSON, CSV of the rows, or the table of the
    rows with the text of ``write_text(out, res, system)`` around it."""
    out = out or sys.stdout
    if args.format == "json":
        write_json(out, res)
    elif args.format == "csv":
        write_csv(out, columns, res["rows"], args.units)
    else:
        write_text(out, res, args.units)
    return 0


def run_curve(args, out=None) -> int:
    if args.array == "dem":
        from .packing import write_dem_curve_text

        return _print_result(args, out, curve_result(args), CURVE_COLUMNS, write_dem_curve_text)
    return _print_result(args, out, curve_result(args), CURVE_COLUMNS, _write_curve_text)


def _write_curve_text(out, res: dict, system: str) -> None:
    p = res["parameters"]
    su, lu = units.unit_label("stress", system), units.unit_label("length", system)
    out.write(f"{res['array']} array, {res['formulation']} formulation, {res['tangential']} "
              f"contacts, {res['test']} test\n")
    out.write(f"E = {p['modulus']:.6g} {su}, nu = {p['poisson']:g}, f = {p['friction']:g}, "
              f"r = {p['radius']:.6g} {lu}, sigma3 = {p['sigma3']:.6g} {su}"
              + (f", m = {p['ratio']:g}" if "ratio" in p else "") + "\n")
    out.write("strains: increments from the hydrostatic state, compression positive\n\n")
    write_table(out, CURVE_COLUMNS, res["rows"], system)
    out.write("\nevents:" + ("" if res["events"] else " none") + "\n")
    for e in res["events"]:
        out.write("  " + _describe_event(e, system) + "\n")


# --------------------------------------------------------------------------- contact
CONTACT_COLUMNS: list[Column] = [
    ("N", "force", ".6g"),
    ("T", "force", ".6g"),
    ("alpha", "length", ".6e"),
    ("delta", "length", ".6e"),
    ("slide", "length", ".6e"),
    ("stick_radius", "length", ".6e"),
    ("state", "", ""),
    ("dissipated", "energy", ".6e"),
]


def add_contact_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "contact", help="one Hertz-Mindlin contact driven along a path of forces",
        description=CONTACT_DESCRIPTION)
    add_material_options(p, radius_required=True)
    p.add_argument("--path", required=True, metavar="N1:T1,N2:T2,...",
                   help="normal and tangential forces at each point (lb, or N), e.g. '10:0,10:2,10:-2'")
    add_output_options(p)
    p.set_defaults(handler=run_contact)
    return p


def _force_path(opts: _Options, text: str) -> tuple[list[float], list[float]]:
    opts.note("path", "--path", text)
    for field in ("N", "T"):
        opts.note(field, "--path", text)
    allowed = (f"comma-separated N:T force pairs, e.g. '10:0,10:2,10:-2' (each force "
               f"{units.allowed_text('force', opts.system)})")
    N, T = [], []
    for item in text.split(","):
        parts = item.split(":")
        if len(parts) != 2 or not all(s.strip() for s in parts):
            raise InputError("--path", text, allowed)
        try:
            N.append(units.parse_quantity(parts[0], "force", opts.system, "--path"))
            T.append(units.parse_quantity(parts[1], "force", opts.system, "--path"))
        except InputError:
            raise InputError("--path", text, allowed) from None
    return N, T


def contact_result(args) -> dict:
    """The ``contact`` command's result as a JSON-ready dict (display units)."""
    system = args.units
    opts = _Options(system)
    with opts.blame():
        mat = _material(opts, args, args.radius)
        N, T = _force_path(opts, args.path)
        opts.note("tangential", "--tangential", args.tangential)
        from .. import contact

        res = contact(N, T, modulus=mat.E, poisson=mat.nu, friction=mat.f, radius=mat.r,
                      tangential=args.tangential)
    kinds = {key: kind for key, kind, _ in CONTACT_COLUMNS}
    rows = [{key: (v if kinds[key] == "" else units.to_display(v, kinds[key], system)) for key, v in row.items()}
            for row in res.rows()]
    return {
        "tangential": args.tangential,
        "units": {k: units.unit_label(k, system) for k in ("force", "length", "energy")},
        "parameters": _material_parameters(mat, system),
        "rows": rows,
    }


def run_contact(args, out=None) -> int:
    return _print_result(args, out, contact_result(args), CONTACT_COLUMNS, _write_contact_text)


def _write_contact_text(out, res: dict, system: str) -> None:
    p = res["parameters"]
    out.write(f"two identical spheres, {res['tangential']} tangential law\n")
    out.write(f"E = {p['modulus']:.6g} {units.unit_label('stress', system)}, nu = {p['poisson']:g}, "
              f"f = {p['friction']:g}, r = {p['radius']:.6g} {units.unit_label('length', system)}\n\n")
    write_table(out, CONTACT_COLUMNS, res["rows"], system)


def add_parser(subparsers) -> None:
    """Registry entry: the ``curve`` and ``contact`` commands."""
    add_curve_parser(subparsers)
    add_contact_parser(subparsers)
