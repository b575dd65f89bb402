"""Regular arrays (lattices) of equal spheres, given as data: contact normals and cell volume.

A lattice is its contact normals n_c per sphere (each contact counted once), the loading
axis m, and the volume per sphere V = v r^3 (planar arrays: cell area x thickness 2r).  The
consistent formulation needs nothing else; adding a lattice adds no code.

Under axisymmetric strain ε = ε3 I + (ε1 − ε3) m⊗m (compression positive) the affine
relative displacement of the neighbour across contact c is ε l_c with l_c = 2r n_c, so

    α_c = 2r [ε3 + (ε1 − ε3)(m·n)²],   δ_c = 2r (ε1 − ε3)(m·n)(m·t),

t_c the unit tangent along m − (m·n)n (the tangential displacement of an axisymmetric strain
lies along it).  Love–Weber's σ = (1/V) Σ f⊗l with f = N n + T t then gives σ1 and the
lateral σ3 with the transposed coefficients, so that V(σ1 dε1 + (D−1) σ3 dε3) = Σ N dα + T dδ.

References: report 99-1 Figures 1.2–1.4, 3.1–3.5; DESIGN.md "Physics notes";
Hendron (1963) for the face-centred cubic array; Love (1927), Weber (1966) for the stress.
Sphere rotations vanish by symmetry in these arrays under axisymmetric loading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Lattice:
    """A regular array: name, dimension D (2 planar, 3 spatial), unit contact normals
    (C, D) per sphere, loading axis m (D,), volume per sphere v·r³ (``volume_factor`` v)."""

    name: str
    dim: int
    normals: np.ndarray
    axis: np.ndarray
    volume_factor: float
    description: str = ""

    def __post_init__(self):
        n = np.asarray(self.normals, float)
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        m = np.asarray(self.axis, float)
        m = m / np.linalg.norm(m)
        object.__setattr__(self, "normals", n)
        object.__setattr__(self, "axis", m)
        if n.shape[1] != self.dim or m.shape != (self.dim,):
            raise InputError("lattice.normals", n.shape, f"(C, {self.dim}) normals and a ({self.dim},) axis")
        fabric = n.T @ n
        lateral = np.eye(self.dim) - np.outer(m, m)
        # axisymmetric fabric: the lateral block must be isotropic and decoupled from m
        proj = lateral @ fabric @ lateral
        iso = np.trace(proj) / (self.dim - 1) * lateral
        if not np.allclose(proj, iso, atol=1e-12) or not np.allclose(lateral @ fabric @ m, 0.0, atol=1e-12):
            raise InputError("lattice", self.name, "a lattice whose fabric is axisymmetric about its loading axis")
        # m·n and m·t of every contact, used by every model built on the lattice
        object.__setattr__(self, "_mn", n @ m)
        object.__setattr__(self, "_mt", self._tangents() @ m)

    @property
    def families(self):
        """(rep, sgn, crep) of :func:`contact_families` at unit radius (computed once)."""
        if "_families" not in self.__dict__:
            object.__setattr__(self, "_families", contact_families(*self.coefficients(1.0)))
        return self._families

    @property
    def n_contacts(self) -> int:
        return self.normals.shape[0]

    @property
    def tangents(self) -> np.ndarray:
        """Unit tangents along m − (m·n) n; zero rows where the contact has no tangential
        displacement under axisymmetric strain (n ∥ m or n ⟂ m)."""
        return self._tangents()

    def _tangents(self) -> np.ndarray:
        m = self.axis
        out = np.zeros_like(self.normals)
        for c, n in enumerate(self.normals):
            v = m - (m @ n) * n
            nv = np.linalg.norm(v)
            if nv > 1e-12 and abs(m @ n) > 1e-12:
                out[c] = v / nv
        return out

    def coefficients(self, r):
        """Kinematic coefficients per contact: (a1, a3, b1, b3) with α = a1 ε1 + a3 ε3,
        δ = b1 ε1 + b3 ε3 [m]; r may be an array of radii (P,) → arrays (P, C)."""
        r = np.asarray(r, float)[..., None]
        mn = self._mn
        mt = self._mt
        a1 = 2.0 * r * mn**2
        a3 = 2.0 * r * (1.0 - mn**2)
        b1 = 2.0 * r * mn * mt
        return a1, a3, b1, -b1

    def volume(self, r):
        """Volume per sphere [m³]."""
        return self.volume_factor * np.asarray(r, float) ** 3


_S3 = np.sqrt(3.0)
# loose three-dimensional array: simple cubic standing on its [111] body diagonal
_M111 = np.array([1.0, 1.0, 1.0]) / _S3

LATTICES: dict[str, Lattice] = {
    "loose-planar": Lattice(
        "loose-planar", 2,
        normals=[[1.0, 1.0], [-1.0, 1.0]], axis=[0.0, 1.0],
        volume_factor=8.0,  # cell 2r√2 × 2r√2 / 2 spheres = 4r² per sphere, thickness 2r
        description="square array at 45° (report Fig 1.2, 3.1)",
    ),
    "dense-planar": Lattice(
        "dense-planar", 2,
        normals=[[0.5, _S3 / 2], [-0.5, _S3 / 2], [1.0, 0.0]], axis=[0.0, 1.0],
        volume_factor=4.0 * _S3,  # 2√3 r² per sphere, thickness 2r; third contact = F0
        description="triangular array at 60° with the equatorial contact F0 (Fig 1.3, 3.2)",
    ),
    "loose-3d": Lattice(
        "loose-3d", 3,
        normals=np.eye(3), axis=_M111,
        volume_factor=8.0,  # (2r)³ per sphere
        description="simple cubic on its [111] diagonal (Fig 1.4, 3.3–3.5)",
    ),
    "fcc": Lattice(
        "fcc", 3,
        normals=[[1, 1, 0], [1, -1, 0], [1, 0, 1], [1, 0, -1], [0, 1, 1], [0, 1, -1]], axis=[0.0, 0.0, 1.0],
        volume_factor=4.0 * np.sqrt(2.0),  # cube (2√2 r)³ holds 4 spheres
        description="face-centred cubic loaded along [001] (Hendron 1963)",
    ),
}

ARRAY_NAMES = tuple(LATTICES)


def get_lattice(name: str) -> Lattice:
    try:
        return LATTICES[name]
    except KeyError:
        raise InputError("array", name, "one of " + ", ".join(ARRAY_NAMES)) from None


def contact_families(a1, a3, b1, b3, candidate=None):
    """Families of equivalent contacts from the kinematic coefficients (P, C) of a lattice.

    Contact c belongs to the family of the first contact r whose coefficients equal its own
    for every parameter set, (a1, a3)_c = (a1, a3)_r and (b1, b3)_c = s (b1, b3)_r with s = ±1
    (s = −1: the contact seen from its other side).  Under any history of the axisymmetric
    strain such contacts get the same α and s times the same δ, so they carry the same N and s
    times the same T: the symmetry of the lattice and of the load (module docstring of
    ``_path_kernels``).  Returns (rep, sgn, crep): the family representative and s per contact,
    and the first contact with the same coefficients and the same s (the one the law steps).
    ``candidate``: families found before (``Lattice.families``, at unit radius), only checked.
    """
    a1, a3, b1, b3 = (np.atleast_2d(np.asarray(c, float)) for c in (a1, a3, b1, b3))
    C = a1.shape[-1]
    if candidate is not None:
        return _checked_families(a1, a3, b1, b3, *candidate)
    rep = np.arange(C, dtype=np.int64)
    crep = np.arange(C, dtype=np.int64)
    sgn = np.ones(C)
    first = [row[0].tolist() for row in (a1, a3, b1, b3)]  # candidates from the first set
    for c in range(C):
        for r in range(c):
            if rep[r] != r or first[0][c] != first[0][r] or first[1][c] != first[1][r]:
                continue
            if first[2][c] == first[2][r] and first[3][c] == first[3][r]:
                rep[c] = r
                break
            if first[2][c] == -first[2][r] and first[3][c] == -first[3][r]:
                rep[c] = r
                sgn[c] = -1.0
                break
        for r in range(c):
            if rep[r] == rep[c] and sgn[r] == sgn[c]:
                crep[c] = r
                break
    return _checked_families(a1, a3, b1, b3, rep, sgn, crep)


def _checked_families(a1, a3, b1, b3, rep, sgn, crep):
    """The families if every set's coefficients agree with them bit for bit (they scale with
    each set's radius), else every contact its own family."""
    same = (np.array_equal(a1, a1[:, rep]) and np.array_equal(a3, a3[:, rep])
            and np.array_equal(b1, sgn * b1[:, rep]) and np.array_equal(b3, sgn * b3[:, rep]))
    if not same:
        C = a1.shape[-1]
        return np.arange(C, dtype=np.int64), np.ones(C), np.arange(C, dtype=np.int64)
    return rep, sgn, crep
