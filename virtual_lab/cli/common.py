"""Pieces shared by the subcommands: the one-line-error parser, the unit and output options,
the sphere material options and the table/CSV/JSON writers.

Values are in the unit system chosen with ``--units`` (``us``: psi, in, lb — the default;
``si``: Pa, m, N) or quantities with their unit (``"30 psi"``, ``"206.8 kPa"``); they are
converted to SI at once (``virtual_lab.units``) and displayed back in the chosen system.
"""

from __future__ import annotations

import argparse
import csv
import json
from contextlib import contextmanager
from pathlib import Path
from typing import Mapping

from .. import units
from ..errors import InputError, quoted

PROG = "virtual-lab"

FORMULATIONS = ("published", "consistent")  # virtual_lab.specimen.models.make_model
FORMATS = ("table", "csv", "json")

DEFAULT_RADIUS = "0.1 in"
MAX_STEPS = 100_000


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (no usage block) and exit status 2."""

    def error(self, message):
        self.exit(2, f"{PROG}: error: {message} (see {self.prog} --help)\n")


# --------------------------------------------------------------------------- shared pieces
def add_output_options(parser: argparse.ArgumentParser) -> None:
    """``--units`` and ``--format``, shared by the subcommands that print results."""
    parser.add_argument("--units", choices=units.UNIT_SYSTEMS, default="us",
                        help="unit system of bare numbers and of the output: us = psi, in, lb "
                             "(default); si = Pa, m, N")
    parser.add_argument("--format", choices=FORMATS, default="table",
                        help="output: fixed-width table (default), csv (units in the header) or json")


def add_material_options(parser: argparse.ArgumentParser, radius_required: bool, required: bool = True) -> None:
    """Sphere material: --modulus, --poisson, --friction, --radius, --tangential (``required``
    False: the command checks them itself, e.g. not needed with a DEM packing file)."""
    parser.add_argument("--modulus", required=required, metavar="E",
                        help="Young's modulus of the spheres, E > 0 (psi, or Pa with --units si, "
                             "or a quantity such as '10e6 psi')")
    parser.add_argument("--poisson", required=required, metavar="NU", help="Poisson's ratio, 0 <= nu < 0.5")
    parser.add_argument("--friction", required=required, metavar="F", help="friction coefficient, f >= 0")
    if radius_required:
        parser.add_argument("--radius", required=True, metavar="R", help="sphere radius, r > 0 (in, or m)")
    else:
        parser.add_argument("--radius", metavar="R", default=None,
                            help=f"sphere radius, r > 0 (in, or m); default {DEFAULT_RADIUS}. The strains "
                                 "of these arrays do not depend on r (they are functions of the "
                                 "stresses over E), so the default only sets the contact forces")
    from ..specimen.names import TANGENTIAL_LAWS  # not .contact: the parser stays free of numba

    parser.add_argument("--tangential", choices=TANGENTIAL_LAWS, default="mindlin-deresiewicz",
                        help="tangential contact law (default mindlin-deresiewicz; the published "
                             "formulation has only that one)")


class _Options:
    """Parses option texts into SI and remembers which option and text gave each library field,
    so that an InputError the library raises about a field names the option and the user's text."""

    def __init__(self, system: str):
        self.system = system
        self.given: dict[str, tuple[str, object]] = {}

    def note(self, field: str, option: str, text) -> None:
        self.given[field] = (option, text)

    def quantity(self, field: str, text, kind: str, option: str | None = None) -> float:
        option = option or "--" + field
        self.note(field, option, text)
        return units.parse_quantity(text, kind, self.system, option)

    def quantities(self, field: str, text: str, kind: str, option: str | None = None) -> list[float]:
        """A comma-separated list of values (each a number or a quantity)."""
        option = option or "--" + field
        self.note(field, option, text)
        items = [item.strip() for item in text.split(",")]
        if not all(items):
            raise InputError(option, text, "a comma-separated list of values, e.g. '5,10,20' or "
                             f"'5 psi, 10 psi'; each {units.allowed_text(kind, self.system)}")
        return [units.parse_quantity(item, kind, self.system, option) for item in items]

    def blame(self):
        """Re-raise the library's InputError about a given field as one about its option
        (:func:`option_names` with the texts given)."""
        return option_names(self.given)


def _material(opts: _Options, args, radius_text: str):
    E = opts.quantity("modulus", args.modulus, "modulus")
    nu = opts.quantity("poisson", args.poisson, "dimensionless")
    f = opts.quantity("friction", args.friction, "dimensionless")
    r = opts.quantity("radius", radius_text, "length")
    from ..specimen.contact import Material

    return Material(E, nu, f, r)


def _material_parameters(mat, system: str) -> dict:
    return {
        "modulus": units.to_display(mat.E, "modulus", system),
        "poisson": float(mat.nu),
        "friction": float(mat.f),
        "radius": units.to_display(mat.r, "length", system),
    }


def load_rig_file(path_text: str):
    """The rig file of ``--rig``; its errors name the option and the file (``--rig FILE:LINE``,
    ``--rig FILE: hydraulics.regulator_pressure``)."""
    from ..rig.rigfile import load_rig

    try:
        return load_rig(path_text)
    except InputError as exc:
        if exc.field == "--rig":
            raise
        if str(exc.field).startswith(path_text):  # already "<file>:<line>"
            raise InputError(f"--rig {exc.field}", exc.value, exc.allowed) from None
        where = exc.field if exc.field != path_text else "file"
        raise InputError(f"--rig {path_text}: {where}", exc.value, exc.allowed) from None


# --------------------------------------------------------------------------- output
Column = tuple[str, str, str]  # (key, kind for the unit label or "" for text, number format)


def _header(key: str, kind: str, system: str) -> str:
    label = units.unit_label(kind, system) if kind else ""
    return f"{key} [{label}]" if label else key


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    return format(value, fmt)


def write_table(out, columns: list[Column], rows: list[dict], system: str) -> None:
    """Fixed-width table, units in the header, ``-`` for a missing (null) value."""
    headers = [_header(key, kind, system) for key, kind, _ in columns]
    cells = [[_cell(row[key], fmt) for key, _, fmt in columns] for row in rows]
    widths = [max([len(h)] + [len(c[j]) for c in cells]) for j, h in enumerate(headers)]
    out.write("  ".join(h.rjust(w) for h, w in zip(headers, widths)).rstrip() + "\n")
    for c in cells:
        out.write("  ".join(v.rjust(w) for v, w in zip(c, widths)).rstrip() + "\n")


def write_csv(out, columns: list[Column], rows: list[dict], system: str) -> None:
    """CSV, units in the header names, empty cells for missing (null) values."""
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([_header(key, kind, system) for key, kind, _ in columns])
    for row in rows:
        writer.writerow(["" if row[key] is None else row[key] for key, _, _ in columns])


def write_json(out, obj: dict) -> None:
    """JSON; NaN or inf anywhere is a bug and raises (allow_nan=False)."""
    out.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")


@contextmanager
def option_names(options: Mapping[str, str | tuple[str, object]], files: Mapping[str, object] | None = None):
    """Re-raise an InputError raised inside the library as one about what the user typed.

    options : maps a library parameter (``out``) or a field raised deep inside
              (``start.seed``, ``config.reading_resolution``, ``regulator_pressure``) to the
              command-line option it came from (``--out``), or to ``(option, text)`` with the
              text typed for it (shown instead of the library's SI value).
    files   : maps an option that names a file (``--compliance``) to that path; an error about
              a field of the file (``empty.toml.model``) is re-raised about
              ``--compliance empty.toml: model``.

    The message names the option first; when the library's field is not the option's own
    parameter, the library's words follow in brackets, so nothing is lost:
    ``--seed = 9223372036854775808 is invalid: allowed an integer in [0, 2**63 - 1] (start.seed
    = 9223372036854775808)``.  Errors about other fields propagate unchanged.
    """
    try:
        yield
    except InputError as exc:
        renamed = _renamed(exc, options, files or {})
        if renamed is None:
            raise
        raise renamed from None


def _renamed(exc: InputError, options, files) -> InputError | None:
    field = exc.field
    if not isinstance(field, str):
        return None
    if field in options:
        found = options[field]
        option, text = found if isinstance(found, tuple) else (found, exc.value)
        allowed = exc.allowed
        if field != option.lstrip("-").replace("-", "_").lower():
            allowed += f" ({field} = {quoted(exc.value)})"
        return InputError(option, text, allowed)
    for option, path in files.items():
        if path is None:
            continue
        for spelling in dict.fromkeys((str(path), Path(path).name)):
            if field == spelling or field.startswith((spelling + ".", spelling + ":")):
                rest = field[len(spelling):].lstrip(".:").strip()
                return InputError(f"{option} {spelling}" + (f": {rest}" if rest else ""), exc.value, exc.allowed)
    return None
