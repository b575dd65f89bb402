"""DEM packings: the regular lattices of the array models, particle-size distributions, the
packing's description (void ratio, coordination number, fabric) and its file.

A :class:`Packing` is a periodic, orthogonal cell of spheres: ``positions`` (n, 3) [m] inside
[0, box), ``radii`` (n,) [m], ``box`` (3,) [m] and ``reference_box`` (3,) [m], the cell from which
strains are counted (the stress-free lattice for the regular arrays; the cell as compressed to
σ3 for a random packing).  The loading axis is z.

File format (``.npz``, numpy's zip of arrays, written atomically): arrays ``positions``,
``radii``, ``box``, ``reference_box``, optional ``restart`` (the bytes of the LAMMPS binary
restart file of the packing's state, contact history included, when it was made by LAMMPS), and
``metadata``, a JSON text with ``format`` = ``"virtual_lab.dem.packing"``, ``version`` = 1,
``kind`` (``lattice`` | ``random``), how it was made (lattice and cells, or PSD, seed, particles,
preparation friction), the material, σ3 [Pa] and the description (:func:`describe`).

Random packings are made by :func:`virtual_lab.specimen.dem.generate.random_packing`.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError
from ...fileio import atomic_path

FORMAT = "virtual_lab.dem.packing"
VERSION = 1
LATTICES = ("loose-3d", "fcc")

# --------------------------------------------------------------------------- the packing
@dataclass
class Packing:
    positions: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    reference_box: np.ndarray
    metadata: dict = field(default_factory=dict)
    restart: bytes | None = None

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, float).reshape(-1, 3)
        self.radii = np.ascontiguousarray(self.radii, float).ravel()
        self.box = np.asarray(self.box, float).ravel()
        self.reference_box = np.asarray(self.reference_box, float).ravel()
        if self.radii.size == 0:
            raise InputError("particles", 0, "a packing of at least one sphere")
        if self.positions.shape[0] != self.radii.size or self.box.shape != (3,) or self.reference_box.shape != (3,):
            raise InputError("packing", "inconsistent arrays", "n positions (n, 3), n radii, a box (3,)")
        for name, arr in (("positions", self.positions), ("radii", self.radii), ("box", self.box)):
            if not np.all(np.isfinite(arr)):
                raise InputError("packing", name, "finite numbers")
        if np.any(self.radii <= 0) or np.any(self.box <= 0) or np.any(self.reference_box <= 0):
            raise InputError("packing", "radii or box", "positive radii and cell lengths")

    @property
    def n(self) -> int:
        return int(self.radii.size)


# --------------------------------------------------------------------------- lattices
# loose-3d: simple cubic standing on its [111] diagonal.  The orthogonal cell spanned by the
# lattice vectors [1-10], [11-2] and [111] (lengths 2r√2, 2r√6, 2r√3) holds 6 spheres; its z
# axis is the loading axis, the diagonal [111] (arrays.py, LATTICES["loose-3d"]).
_SC_ROTATION = np.array([[1.0, -1.0, 0.0], [1.0, 1.0, -2.0], [1.0, 1.0, 1.0]])
_SC_ROTATION /= np.linalg.norm(_SC_ROTATION, axis=1, keepdims=True)


def _cell_points(basis_rows: np.ndarray, cell: np.ndarray, span: int = 8) -> np.ndarray:
    """Lattice points sum_k i_k b_k (rows of ``basis_rows``) inside the box [0, cell)."""
    grid = np.arange(-span, span + 1)
    ijk = np.stack(np.meshgrid(grid, grid, grid, indexing="ij"), axis=-1).reshape(-1, 3)
    pts = ijk @ basis_rows
    tol = 1e-9 * cell
    inside = np.all((pts > -tol) & (pts < cell - tol), axis=1)
    return pts[inside]


def lattice_packing(lattice: str, radius: float, cells: int = 2) -> Packing:
    """A regular array as a DEM packing at the touching (stress-free) state: ``loose-3d`` (6
    spheres per cell, see above) or ``fcc`` (the cubic cell of 4, loaded along [001]); ``cells``
    copies of the cell along each axis (at least 2)."""
    if lattice not in LATTICES:
        raise InputError("lattice", lattice, "one of " + ", ".join(LATTICES))
    # one cell is too short: a sphere would touch two images of one sphere, and LAMMPS keys a
    # contact's history by the partner's id (see LammpsEngine)
    if not isinstance(cells, (int, np.integer)) or not 2 <= int(cells) <= 40:
        raise InputError("cells", cells, "an integer 2 <= N <= 40")
    radius = float(radius)
    if not np.isfinite(radius) or radius <= 0:
        raise InputError("radius", radius, "r > 0")
    d = 2.0 * radius
    if lattice == "loose-3d":
        basis = d * _SC_ROTATION.T  # rows: the cubic lattice vectors in the loading frame
        cell = d * np.array([np.sqrt(2.0), np.sqrt(6.0), np.sqrt(3.0)])
        points = _cell_points(basis, cell)
        expected = 6
    else:
        a = d * np.sqrt(2.0)
        cell = np.full(3, a)
        points = a * np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]], float)
        expected = 4
    if points.shape[0] != expected:  # pragma: no cover - geometry guard
        raise RuntimeError(f"{lattice} cell has {points.shape[0]} spheres, expected {expected}")
    n = int(cells)
    shifts = np.stack(np.meshgrid(*(np.arange(n),) * 3, indexing="ij"), axis=-1).reshape(-1, 3) * cell
    pos = (shifts[:, None, :] + points[None, :, :]).reshape(-1, 3)
    box = cell * n
    pos = np.mod(pos + 0.25 * d * 1e-12, box)  # keep every point strictly inside [0, box)
    meta = {"kind": "lattice", "lattice": lattice, "cells": n, "radius": radius}
    return Packing(pos, np.full(pos.shape[0], radius), box, box.copy(), meta)


def tile(packing: Packing, reps) -> Packing:
    """The periodic packing repeated ``reps`` (3 integers >= 1) times along x, y, z: positions
    and radii only (the copy starts without contact history).  A quick large packing for cost
    measurements (tests/benchmarks/bench_dem.py); its response is that of the original until the
    copies drift apart."""
    reps = [int(k) for k in reps]
    if len(reps) != 3 or min(reps) < 1:
        raise InputError("reps", reps, "three integers >= 1")
    shifts = np.stack(np.meshgrid(*(np.arange(k) for k in reps), indexing="ij"), axis=-1).reshape(-1, 3) * packing.box
    pos = (shifts[:, None, :] + packing.positions[None, :, :]).reshape(-1, 3)
    meta = {k: v for k, v in packing.metadata.items() if k not in ("description", "servo")}
    meta.update({"kind": "random", "tiled": reps, "particles": int(pos.shape[0])})
    return Packing(pos, np.tile(packing.radii, len(shifts)), packing.box * reps, packing.reference_box * reps, meta)


# --------------------------------------------------------------------------- PSD
@dataclass(frozen=True)
class PSD:
    """Particle-size distribution: discrete ``diameters`` [m] with ``mass_fractions`` [-]."""

    name: str
    diameters: tuple
    mass_fractions: tuple

    def number_fractions(self) -> np.ndarray:
        d = np.asarray(self.diameters, float)
        m = np.asarray(self.mass_fractions, float)
        w = m / d**3  # number ∝ mass / particle volume
        return w / w.sum()

    def counts(self, particles: int) -> np.ndarray:
        """Integer counts per size summing to ``particles`` (largest-remainder rounding)."""
        frac = self.number_fractions() * particles
        base = np.floor(frac).astype(int)
        rest = particles - int(base.sum())
        order = np.argsort(-(frac - base), kind="stable")
        base[order[:rest]] += 1
        return base

    def to_dict(self) -> dict:
        return {"name": self.name, "diameters": list(self.diameters), "mass_fractions": list(self.mass_fractions)}


_MM = 1e-3
#: named distributions (diameters [m], mass fractions)
PSD_PRESETS = {
    # one size, 0.2 in (the arrays' default sphere radius 0.1 in)
    "uniform": ((0.00508,), (1.0,)),
    # 20-40 mesh sand: between the No. 20 (0.850 mm) and No. 40 (0.425 mm) sieves (ASTM E11),
    # five sizes at equal log spacing with equal mass fractions (a uniform gradation in log d)
    "sand-20-40": (tuple(float(x) for x in np.geomspace(0.425, 0.850, 5) * _MM), (0.2,) * 5),
    # well-graded base course: Fuller's curve P = (d/D)^0.5 from D = 1 in down to D/8 (the fines
    # below D/8 are left out, as DEM practice does: each halving of d multiplies the number of
    # particles by 8); six sizes, mass fraction of each the increment of P over its log bin
    "base-course": None,
}


def _fuller(dmax: float, ratio: float, sizes: int, exponent: float = 0.5):
    edges = np.geomspace(dmax / ratio, dmax, sizes + 1)
    passing = (edges / dmax) ** exponent
    mass = np.diff(passing)
    centres = np.sqrt(edges[:-1] * edges[1:])
    return tuple(float(x) for x in centres), tuple(float(x) for x in mass / mass.sum())


PSD_PRESETS["base-course"] = _fuller(25.4 * _MM, 8.0, 6)
PSD_NAMES = tuple(PSD_PRESETS)
_PSD_ALLOWED = ("one of " + ", ".join(PSD_NAMES) + ", 'uniform:D' (one diameter D) or "
                "'D1:M1,D2:M2,...' (diameters with mass fractions)")


def parse_psd(spec, length_unit: float = 1.0) -> PSD:
    """A PSD from a name (:data:`PSD_NAMES`), ``uniform:D`` or ``D1:M1,D2:M2,…``, the diameters in
    units of ``length_unit`` metres (1: SI; 0.0254: inches)."""
    if isinstance(spec, PSD):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise InputError("psd", spec, _PSD_ALLOWED)
    text = spec.strip()
    if text in PSD_PRESETS:
        d, m = PSD_PRESETS[text]
        return PSD(text, d, m)
    try:
        if text.startswith("uniform:"):
            d, m = (float(text.split(":", 1)[1]),), (1.0,)
        else:
            pairs = [item.split(":") for item in text.split(",")]
            if any(len(p) != 2 for p in pairs):
                raise ValueError
            d = tuple(float(p[0]) for p in pairs)
            m = tuple(float(p[1]) for p in pairs)
    except ValueError:
        raise InputError("psd", spec, _PSD_ALLOWED) from None
    d = tuple(float(x) * float(length_unit) for x in d)
    da, ma = np.asarray(d), np.asarray(m)
    if not (np.all(np.isfinite(da)) and np.all(da > 0) and np.all(np.isfinite(ma)) and np.all(ma >= 0) and ma.sum() > 0):
        raise InputError("psd", spec, "positive finite diameters and mass fractions >= 0 (not all zero)")
    return PSD(text, d, tuple(float(x) for x in ma / ma.sum()))


def sample_radii(psd: PSD, particles: int, rng: np.random.Generator) -> np.ndarray:
    """``particles`` radii [m] with the PSD's number fractions, in a seeded random order."""
    if not isinstance(particles, (int, np.integer)) or int(particles) < 1:
        raise InputError("particles", particles, "an integer >= 1")
    counts = psd.counts(int(particles))
    radii = np.repeat(0.5 * np.asarray(psd.diameters, float), counts)
    return radii[rng.permutation(radii.size)]


# --------------------------------------------------------------------------- description
def contacts(positions, radii, box):
    """Contacts of a periodic packing: pairs (i, j) whose spheres overlap, and the unit branch
    vectors n (from i to j, nearest image)."""
    from scipy.spatial import cKDTree

    pos = np.mod(np.asarray(positions, float), box)
    pos = np.where(pos >= box, 0.0, pos)  # mod of a tiny negative number can give box itself
    tree = cKDTree(pos, boxsize=box)
    pairs = tree.query_pairs(2.0 * float(np.max(radii)) * (1.0 + 1e-6), output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), int), np.zeros((0, 3))
    d = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    d -= box * np.round(d / box)
    dist = np.linalg.norm(d, axis=1)
    # touching within round-off counts (the regular arrays are made at exact touching)
    touch = dist < (radii[pairs[:, 0]] + radii[pairs[:, 1]]) * (1.0 + 1e-9)
    return pairs[touch], d[touch] / dist[touch, None]


def describe(packing: Packing, bins: int = 9) -> dict:
    """Void ratio, coordination number and fabric of a packing (JSON-ready).

    ``void_ratio`` e = V_cell / V_solid − 1 (overlaps not subtracted: they are below 0.1 % of a
    radius at test stresses); ``coordination`` Z = 2 N_c / N; ``mechanical_coordination`` the
    same without the rattlers (spheres with fewer than 2 contacts; Thornton 2000);
    ``fabric`` F = (1/N_c) Σ n ⊗ n (trace 1) and its deviator along the loading axis
    ``fabric_anisotropy`` = F_zz − (F_xx + F_yy)/2; ``normal_elevation`` the distribution of the
    contact normals' elevation above the horizontal (x–y) plane, degrees, in ``bins`` equal
    bins of |sin| (equal solid angle: an isotropic fabric puts the same share in each).
    """
    pairs, normals = contacts(packing.positions, packing.radii, packing.box)
    n = packing.n
    nc = int(pairs.shape[0])
    v_solid = float(np.sum(4.0 / 3.0 * np.pi * packing.radii**3))
    v_cell = float(np.prod(packing.box))
    per = np.bincount(pairs.ravel(), minlength=n) if nc else np.zeros(n, int)
    rattlers = int(np.count_nonzero(per < 2))
    live = per >= 2
    nc_live = int(np.count_nonzero(live[pairs[:, 0]] & live[pairs[:, 1]])) if nc else 0
    fabric = (normals.T @ normals) / nc if nc else np.zeros((3, 3))
    sin_el = np.abs(normals[:, 2]) if nc else np.zeros(0)
    hist, edges = np.histogram(sin_el, bins=bins, range=(0.0, 1.0))
    return {
        "particles": n,
        "contacts": nc,
        "void_ratio": v_cell / v_solid - 1.0,
        "solid_fraction": v_solid / v_cell,
        "coordination": 2.0 * nc / n,
        "mechanical_coordination": (2.0 * nc_live / (n - rattlers)) if n > rattlers else 0.0,
        "rattlers": rattlers,
        "fabric": fabric.tolist(),
        "fabric_anisotropy": float(fabric[2, 2] - 0.5 * (fabric[0, 0] + fabric[1, 1])),
        "normal_elevation": {
            "edges_deg": [float(np.degrees(np.arcsin(e))) for e in edges],
            "fraction": [float(h) / nc if nc else 0.0 for h in hist],
        },
        "radius_min": float(packing.radii.min()),
        "radius_max": float(packing.radii.max()),
        "box": packing.box.tolist(),
    }


# --------------------------------------------------------------------------- file
def save_packing(packing: Packing, path) -> str:
    """Write a packing file (module docstring) atomically; returns the path."""
    path = os.fspath(path)
    meta = {"format": FORMAT, "version": VERSION, **packing.metadata}
    arrays = {"positions": packing.positions, "radii": packing.radii, "box": packing.box,
              "reference_box": packing.reference_box,
              "metadata": np.frombuffer(json.dumps(meta, allow_nan=False).encode(), dtype=np.uint8)}
    if packing.restart is not None:
        arrays["restart"] = np.frombuffer(packing.restart, dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    return path


_NOT_A_PACKING = "a packing file written by 'virtual-lab packing make' (.npz, format " + FORMAT + ")"


def load_packing(path) -> Packing:
    """Read a packing file; InputError if ``path`` is not one."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            meta = json.loads(bytes(z["metadata"]).decode())
            if meta.get("format") != FORMAT:
                raise ValueError
            if int(meta.get("version", 0)) > VERSION:
                raise InputError("packing", path, f"a packing file of version <= {VERSION} (this one is {meta['version']})")
            restart = bytes(z["restart"]) if "restart" in z.files else None
            arrays = {k: np.array(z[k]) for k in ("positions", "radii", "box", "reference_box")}
    except InputError:
        raise
    except (OSError, ValueError, KeyError, EOFError, UnicodeDecodeError, json.JSONDecodeError, Exception) as exc:
        if isinstance(exc, FileNotFoundError):
            raise InputError("packing", path, "an existing packing file") from None
        raise InputError("packing", path, _NOT_A_PACKING) from None
    meta = {k: v for k, v in meta.items() if k not in ("format", "version")}
    return Packing(arrays["positions"], arrays["radii"], arrays["box"], arrays["reference_box"], meta, restart)
