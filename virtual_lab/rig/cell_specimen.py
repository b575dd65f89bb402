"""The specimen in the triaxial cell: a specimen model (``virtual_lab.specimen.base.SpecimenModel``)
under the confining pressure, with its reference state, Bishop's pore-pressure shift and the
empirical permanent strain — the end of the loading chain and the state the rig's controls set.

Strains are from the hydrostatic state the specimen was confined to, compression positive; ε1
includes the empirical permanent strain ε_p = a N^b (Monismith, Ogawa & Freeme 1975, TRR 537;
the particulate arrays shake down to zero permanent strain after a few cycles, so a real soil's
accumulation is added) counted over the load cycles since :meth:`CellSpecimen.set_permanent_law`.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..events import Event
from ..specimen.base import SpecimenModel
from ..specimen.models import ConsistentModel


def specimen_failure(force: float, time, repetition: int, sigma3: float, area0: float) -> Event:
    """The event of a specimen that cannot carry the deviator force ``force`` [N]."""
    return Event("specimen_failure", time=time, step=repetition,
                 values={"sigma1": sigma3 + force / area0, "sigma3": sigma3, "repetition": repetition},
                 detail="the specimen cannot carry the deviator (sliding / collapse)")


class CellSpecimen:
    """A specimen model of one parameter set in a cell of the given dimensions [m]."""

    def __init__(self, model: SpecimenModel, diameter: float, height: float):
        if not model.can_unload:
            raise InputError("formulation", type(model).__name__,
                             "a specimen model that unloads (the consistent formulation or the deformation "
                             "hypothesis) in a rig: every load cycle unloads the specimen, which the report's "
                             "published equations do not cover")
        if model.P != 1:
            raise InputError("specimen", f"{model.P} parameter sets", "one parameter set per rig")
        self.model = model
        self.area0 = math.pi * diameter**2 / 4.0
        self.height0 = height
        self.volume0 = self.area0 * self.height0
        self.sigma3 = 0.0
        self.pore_shift = 0.0
        self.eps_ref = None
        self.eps_perm = 0.0
        self.perm_law = None
        self.perm_base = 0.0
        self.perm_n = 0

    def confine(self, sigma3: float) -> None:
        """Load from the stress-free state to σ1 = σ3 = ``sigma3`` [Pa]: the reference state."""
        ok = self.model.hydrostatic(sigma3)
        if not np.all(ok):
            raise InputError("sigma3", sigma3, "a confining pressure the specimen can carry")
        self.sigma3 = float(sigma3)
        self.eps_ref = self.model.eps.copy()

    # ------------------------------------------------------------------ state
    def strain(self) -> tuple[float, float]:
        """ε1, ε3 from the hydrostatic state (ε1 with the empirical permanent strain)."""
        e = self.model.eps[0] - self.eps_ref[0]
        return float(e[0]) + self.eps_perm, float(e[1])

    def area(self) -> float:
        """Current cross-section V/H [m²]."""
        e1, e3 = self.strain()
        return self.area0 * (1.0 - e1 - 2.0 * e3) / (1.0 - e1)

    def snapshot(self):
        return self.model.snapshot()

    def restore(self, snap) -> None:
        self.model.restore(snap, np.ones(1, bool))

    # ------------------------------------------------------------------ loads
    def solve_deviator(self, force: float) -> bool:
        """Carry the deviator force ``force`` [N] (σ1 = σ3' + F/A0, σ3' with the pore shift)."""
        s3 = self.sigma3 + self.pore_shift
        s1 = s3 + force / self.area0
        if s3 < 0 or s1 < 0:
            return False
        return bool(np.all(self.model.solve_stress(s1, s3)))

    def solve_levels(self, forces) -> tuple[np.ndarray, int]:
        """Carry the deviator forces [N] one after the other (the history carried from level to
        level): (strains (n, 2) as :meth:`strain` gives them after each level, n) with n the
        levels carried — the path stops before the first it cannot carry."""
        forces = np.asarray(forces, float)
        s3 = self.sigma3 + self.pore_shift
        s1 = s3 + forces / self.area0
        bad = np.flatnonzero((s1 < 0) | (s3 < 0) | ~np.isfinite(s1))
        m = int(bad[0]) if bad.size else forces.size
        eps, n = self.model.solve_stress_path(s1[:m], np.full(m, s3))
        if not n:
            return np.zeros((0, 2)), 0
        e = eps[:, 0, :] - self.eps_ref[0]
        return np.column_stack([e[:, 0] + self.eps_perm, e[:, 1]]), int(n)

    def solve_levels_restored(self, forces) -> tuple[np.ndarray, int]:
        """:meth:`solve_levels` on a snapshot of the specimen, restored afterwards: the load path
        the hydraulics see, the state left as it was.  Its answer depends only on the model's
        state, the stresses and the forces, and after shakedown the state a cycle starts from
        repeats bit for bit, so a path asked again from the same state is answered from the
        last one (:meth:`_path_key`: every array of the state but the dissipated energy, which
        the solves only add to, and the restore puts back)."""
        key = self._path_key(forces)
        memo = self.__dict__.get("_path_memo")
        if key is not None and memo is not None and memo[0] == key:
            return memo[1].copy(), memo[2]
        snap = self.snapshot()
        strains, n = self.solve_levels(forces)
        self.restore(snap)
        if key is not None and self._path_key(forces) == key:  # restored as it was (no growth)
            self._path_memo = (key, strains.copy(), n)
        return strains, n

    def _path_key(self, forces) -> bytes | None:
        """The bytes a path of :meth:`solve_levels_restored` depends on, or None for a model
        whose state is not known here (only the consistent model's is: its contacts'
        ``ContactState`` and its strains)."""
        model = self.model
        if type(model) is not ConsistentModel:
            return None
        st = model.state
        arrays = [np.asarray(forces, float), model.eps, self.eps_ref,
                  np.array([self.sigma3, self.pore_shift, self.eps_perm, self.area0], float)]
        arrays += [v for k, v in sorted(vars(st).items()) if isinstance(v, np.ndarray) and k != "dissipated"]
        return b"".join(repr((a.dtype.str, a.shape)).encode() + a.tobytes() for a in arrays)

    # ------------------------------------------------------------------ permanent strain
    def set_permanent_law(self, a: float, b: float) -> None:
        """ε_p = a N^b over the load cycles N counted from now (module docstring)."""
        if not (0 <= a < 1 and 0 <= b <= 1):
            raise InputError("permanent", (a, b), "0 <= a < 1 and 0 <= b <= 1")
        self.perm_law = (float(a), float(b))
        self.perm_base = self.eps_perm
        self.perm_n = 0

    def permanent_after(self, n_more: int) -> float:
        """The permanent strain after ``n_more`` more load cycles [-]."""
        if self.perm_law is None:
            return self.eps_perm
        a, b = self.perm_law
        return self.perm_base + a * (self.perm_n + n_more) ** b

    def count_cycles(self, n: int) -> None:
        """``n`` load cycles have passed: the permanent strain moves on."""
        if self.perm_law is not None:
            self.eps_perm = self.permanent_after(n)
            self.perm_n += n
