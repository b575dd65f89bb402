"""The one interface every specimen model satisfies (:class:`SpecimenModel`).

A specimen model holds P independent parameter sets (one specimen each) and their state.
Stresses are σ1 (axial) and σ3 (radial) [Pa], compression positive; strains ``eps`` (P, 2)
are (ε1, ε3) from the stress-free state, compression positive.  The rig, the drivers and the
protocols talk to a specimen only through these members, so a new model (the DEM packing on
LAMMPS, an interpolating surrogate) plugs in without touching them.

=====================  ===================================================================
member                 meaning
=====================  ===================================================================
``P``                  number of parameter sets
``eps``                (P, 2) committed strains ε1, ε3 [-]
``can_unload``         whether the model follows unloading and reloading (every load cycle
                       of the rig unloads; the report's published equations do not)
``hydrostatic(p)``     load from the stress-free state to σ1 = σ3 = p; returns (P,) bool
``solve_stress(s1, s3, active=None)``
                       strains carrying (s1, s3); commits and returns the sets that converged
``solve_stress_path(s1, s3)``
                       L levels one after the other; returns (eps (n, P, 2), n), stopping
                       before the first level some set cannot carry
``stress()``           (P, 2) committed stresses [Pa]
``status()``           (P,) state codes of :mod:`virtual_lab.specimen.contact`
``snapshot()``/``restore(snap, mask)``
                       copy of the committed state / put the sets in ``mask`` back to it
=====================  ===================================================================
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError


@runtime_checkable
class SpecimenModel(Protocol):
    """Structural interface of a specimen model (see the module docstring)."""

    P: int
    eps: np.ndarray
    can_unload: bool

    def hydrostatic(self, p) -> np.ndarray: ...

    def solve_stress(self, s1, s3, active=None) -> np.ndarray: ...

    def solve_stress_path(self, s1, s3) -> tuple[np.ndarray, int]: ...

    def stress(self) -> np.ndarray: ...

    def status(self) -> np.ndarray: ...

    def snapshot(self) -> Any: ...

    def restore(self, snap: Any, mask) -> None: ...


def one_set_targets(s1, s3, active=None):
    """The (σ1, σ3) of a solve on a one-set model (the DEM specimen, its surrogates) as floats
    [Pa], each given as a number or a length-1 array; None when ``active`` switches the set off
    (the caller then answers ``np.zeros(1, bool)``)."""
    if active is not None and not bool(np.asarray(active).ravel()[0]):
        return None
    return (float(np.broadcast_to(np.asarray(s1, float), (1,))[0]),
            float(np.broadcast_to(np.asarray(s3, float), (1,))[0]))


def path_targets(P: int, s1, s3) -> np.ndarray:
    """(L, P, 2) stress targets of a path from s1, s3 of shape (L,) or (L, P) [Pa]; refuses
    non-finite stresses."""
    s1 = np.asarray(s1, float)
    s3 = np.asarray(s3, float)
    L = s1.shape[0] if s1.ndim else 1
    targets = np.empty((L, P, 2))
    targets[:, :, 0] = np.broadcast_to(s1.reshape(L, -1) if s1.ndim > 1 else s1.reshape(L, 1), (L, P))
    targets[:, :, 1] = np.broadcast_to(s3.reshape(L, -1) if s3.ndim > 1 else s3.reshape(L, 1), (L, P))
    if not np.all(np.isfinite(targets)):
        raise InputError("stress path", "non-finite", "finite stresses [Pa]")
    return targets


class SequentialPath:
    """``solve_stress_path`` as a loop of ``solve_stress`` calls, for models without a
    compiled path (mixed into a model class)."""

    def solve_stress_path(self, s1, s3):
        targets = path_targets(self.P, s1, s3)
        L = targets.shape[0]
        eps = np.empty((L, self.P, 2))
        for level in range(L):
            ok = self.solve_stress(targets[level, :, 0], targets[level, :, 1])
            if not np.all(ok):
                return eps[:level], level
            eps[level] = self.eps
        return eps, L
