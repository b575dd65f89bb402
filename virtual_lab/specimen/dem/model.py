"""The DEM specimen: a LAMMPS packing behind the :class:`~virtual_lab.specimen.base.SpecimenModel`
interface, so the drivers, the rig and the protocols use it as they use the arrays.

One parameter set (P = 1).  The loading axis is the cell's z axis: σ1 = σ_zz, σ3 the mean of
σ_xx and σ_yy (both servo-controlled to σ3); ε1 = ε_zz, ε3 the mean of ε_xx and ε_yy, cell
strains 1 − L/L_ref from the packing's reference cell (the stress-free lattice for the regular
arrays, so ε is counted from the stress-free state as for the array models; the cell at σ3 for
a random packing), compression positive.  The servo's path and criterion default by packing kind
(:func:`default_settings`, :class:`~.servo.ServoSettings`).

Each stress point is reached by the servo (:mod:`.servo`) and judged by its convergence criterion;
its :class:`~.servo.ServoReport` is kept in :attr:`DemSpecimen.reports`.  A point that does not
converge is not committed: the model goes back to the state before it, ``solve_stress`` returns
False (the drivers then mark the point ``failed``), and an Event ``servo_not_converged`` with the
report is appended to :attr:`DemSpecimen.events`.

Snapshots are LAMMPS binary restart files (positions, velocities, angular velocities, cell and
the contact history, normal and tangential) and the model's bookkeeping: a restored state
continues bit for bit as the state that was saved (tests/unit/specimen/dem/test_engine.py).

Status: ``elastic`` (0) no contact at the Coulomb limit; ``slipping`` (1) some contacts at it;
``sliding`` (2) every contact at it (the regular arrays, whose contacts are all alike, then
become a mechanism); ``failed`` (3) the last point did not converge.
"""

from __future__ import annotations

import os

import numpy as np

from ...errors import InputError
from ...events import Event
from ..base import SequentialPath, one_set_targets
from ..models import ELASTIC, FAILED, SLIDING, SLIPPING
from .packing import Packing, describe, load_packing
from .servo import Servo, ServoSettings, contact_strain

#: packings this small run in the default test suite in seconds
SMALL = 2000


#: the drivers' halvings locating a random packing's collapse (:class:`DemSpecimen`)
RANDOM_COLLAPSE_HALVINGS = 4


def default_settings(kind) -> ServoSettings:
    """The servo's default criterion by packing kind: 1e-4 (stress error and unbalanced-force
    ratio) for the regular lattices, which come to rest exactly; 1e-3 for random packings, whose
    slow creep under a deviator (a fifth of the contacts sliding) keeps a 100-sphere packing
    hovering near 1e-3 of stress error and 1e-4 of unbalanced force for 2e5 steps (docs/dem.md)."""
    if kind == "lattice":
        return ServoSettings()
    return ServoSettings(stress_tol=1e-3, force_tol=1e-3)


class _Snapshot:
    """A committed state: a restart file (removed when the snapshot is dropped) and the model's
    own bookkeeping."""

    def __init__(self, path, book):
        self.path = path
        self.book = book

    def __del__(self):
        try:
            os.remove(self.path)
        except OSError:
            pass


class DemSpecimen(SequentialPath):
    """DEM specimen on LAMMPS (module docstring).

    ``packing``: a :class:`~.packing.Packing` or the path of a packing file; ``modulus`` E [Pa],
    ``poisson`` ν, ``friction`` f (default: the packing's own material); ``settings`` the servo's
    :class:`~.servo.ServoSettings`; ``engine_options`` passed to the engine (``density``,
    ``damping``, ``dt_fraction``).
    """

    P = 1
    can_unload = True  # LAMMPS carries the contact history through unloading and reloading
    formulation = "dem"
    tangential = "no-slip"

    def __init__(self, packing, modulus=None, poisson=None, friction=None, *, settings: ServoSettings | None = None,
                 engine_options: dict | None = None):
        if not isinstance(packing, Packing):
            packing = load_packing(packing)
        mat = packing.metadata.get("material", {})
        values = {}
        for name, value in (("modulus", modulus), ("poisson", poisson), ("friction", friction)):
            v = mat.get(name) if value is None else value
            if v is None:
                raise InputError(name, None, "a number (the packing file gives none)")
            v = float(np.asarray(v, float).ravel()[0]) if np.size(v) == 1 else v
            if not isinstance(v, float):
                raise InputError(name, value, "one number (the DEM specimen is one parameter set)")
            values[name] = v
        if values["modulus"] <= 0 or not np.isfinite(values["modulus"]):
            raise InputError("modulus", values["modulus"], "E > 0")
        if not 0 <= values["poisson"] < 0.5:
            raise InputError("poisson", values["poisson"], "0 <= nu < 0.5")
        if not (values["friction"] >= 0 and np.isfinite(values["friction"])):
            raise InputError("friction", values["friction"], "f >= 0")
        self.packing = packing
        self.modulus, self.poisson, self.friction = values["modulus"], values["poisson"], values["friction"]
        self.settings = settings or default_settings(packing.metadata.get("kind"))
        # halvings of the drivers locating a collapse (drivers._halvings): a lattice's 14 (its
        # sliding limit to 2^-14 of the step, cheap at 48 spheres); a random packing's 4 (to 1/16 of
        # the step, within the seeds' scatter of the strength): past the strength every failing
        # halving costs the servo's whole budget, so 14 cost minutes
        self.collapse_halvings = 14 if packing.metadata.get("kind") == "lattice" else RANDOM_COLLAPSE_HALVINGS
        self._engine_options = dict(engine_options or {})
        if packing.metadata.get("kind") == "lattice":
            # the regular arrays do not rotate by symmetry (see LammpsEngine)
            self._engine_options.setdefault("rotations", False)
        self.engine = None
        self._new_engine(1.0)
        self._initial = os.path.join(self.engine.workdir, "initial.restart")
        if packing.restart is not None:
            if self.engine.rank == 0:
                with open(self._initial + ".part", "wb") as fh:
                    fh.write(packing.restart)
                os.replace(self._initial + ".part", self._initial)
            self.engine.lmp.command("variable barrier equal 0")
            self.engine.load_state(self._initial)
        else:
            self.engine.lmp.command(f"write_restart {self._initial}")
        self.servo = Servo(self.engine, self.settings)
        # the lattices deform affinely and hold still at a held strain: straight paths from exact
        # restarts; a random packing may creep at a held strain: continuous stress control
        self.servo.auto_path = "straight" if packing.metadata.get("kind") == "lattice" else "continuous"
        self.description = describe(packing)
        self.eps = np.zeros((1, 2))
        self._stress = np.zeros((1, 2))
        self._status = np.array([ELASTIC])
        self._contacts_hydro = 0
        self._contacts = 0
        self._count = 0
        self.reports: list[dict] = []
        self.events: list[Event] = []

    # ------------------------------------------------------------------ helpers
    def _new_engine(self, scale: float) -> None:
        """A LAMMPS instance holding the packing as made, compressed affinely by ``scale``."""
        from .engine import LammpsEngine

        if self.engine is not None:
            self.engine.close()
        pk = self.packing
        self.engine = LammpsEngine(pk.positions * scale, pk.radii, pk.box * scale, reference_box=pk.reference_box,
                                   modulus=self.modulus, poisson=self.poisson, friction=self.friction,
                                   **self._engine_options)
        if getattr(self, "servo", None) is not None:
            self.servo.engine = self.engine

    def _contact_strain(self, p: float) -> float:
        """Contact strain overlap/diameter expected at mean stress p [Pa] (servo.contact_strain)."""
        d = self.description
        return contact_strain(p, self.engine.mean_radius, self.modulus, self.poisson, d["coordination"],
                              d["solid_fraction"])

    def _checkpoint(self) -> _Snapshot:
        self._count += 1
        path = os.path.join(self.engine.workdir, f"snap{self._count}.restart")
        self.engine.lmp.command(f"write_restart {path}")
        book = (self.eps.copy(), self._stress.copy(), self._status.copy(), self._contacts, self._contacts_hydro,
                None if self.servo.jacobian is None else (self.servo.jacobian.copy(), self.servo.probed))
        return _Snapshot(path, book)

    def _back_to(self, snap: _Snapshot) -> None:
        self.engine.load_state(snap.path)
        eps, stress, status, contacts, hydro, jac = snap.book
        self.eps[:] = eps
        self._stress[:] = stress
        self._status[:] = status
        self._contacts, self._contacts_hydro = contacts, hydro
        self.servo.jacobian = None if jac is None else jac[0].copy()
        self.servo.probed = False if jac is None else jac[1]

    def _to_target(self, s1: float, s3: float) -> bool:
        """Servo to σ_zz = s1, σ_xx = σ_yy = s3 from a state read back from a restart file;
        commits and returns True when converged, else goes back and returns False."""
        if not (np.isfinite(s1) and np.isfinite(s3)):
            raise InputError("stress", (s1, s3), "finite stresses [Pa]")
        before = self._checkpoint()
        scale = max(abs(s1), abs(s3), float(np.max(np.abs(self._stress))), 1.0)
        if s1 != s3 and not self.servo.probed and self.servo.path != "continuous":
            # the first deviatoric point starts from a measured tangent (Servo.probe)
            self.servo.probe(self._contact_strain(scale))
        report = self.servo.solve(np.array([s3, s3, s1]), self._contact_strain(scale))
        info = report.to_dict()
        info["target_sigma1"], info["target_sigma3"] = float(s1), float(s3)
        self.reports.append(info)
        if not report.converged:
            self.events.append(Event("servo_not_converged", step=len(self.reports) - 1,
                                     values={"sigma1": float(s1), "sigma3": float(s3),
                                             "stress_error": report.stress_error, "unbalanced": report.unbalanced,
                                             "moves": report.moves, "steps": report.steps},
                                     detail=report.reason))
            self._back_to(before)
            return False
        strain = np.asarray(report.strain)
        stress = np.asarray(report.stress)
        self.eps[0] = (strain[2], 0.5 * (strain[0] + strain[1]))
        self._stress[0] = (stress[2], 0.5 * (stress[0] + stress[1]))
        self._contacts = report.contacts
        self._status[0] = (SLIDING if report.sliding >= 1.0 - 1e-12 else SLIPPING if report.sliding > 0 else ELASTIC)
        return True

    # ------------------------------------------------------------------ SpecimenModel
    def hydrostatic(self, p) -> np.ndarray:
        """Load from the packing as made (the stress-free lattice, or a random packing as
        generated, contact history included) to σ1 = σ3 = p [Pa]."""
        p = float(np.broadcast_to(np.asarray(p, float), (1,))[0])
        if not np.isfinite(p) or p < 0:
            raise InputError("sigma3", p, "a confining pressure >= 0")
        if self.packing.metadata.get("kind") != "lattice":
            self.engine.load_state(self._initial)
        self.eps[:] = 0.0
        self._stress[:] = 0.0
        self._status[:] = ELASTIC
        self.servo.jacobian = None
        self.servo.probed = False
        self.engine.zero_velocities()
        if self.packing.metadata.get("kind") == "lattice" and p > 0:
            # a regular array is compressed affinely to the Hertzian estimate of its hydrostatic
            # strain first (isotropic affine compression loads no tangential spring, as in the
            # consistent model); the servo then corrects the rest
            scale = 1.0 - self._contact_strain(p)
            self._new_engine(scale)
        if p == 0:
            strain = self.engine.strain()
            self.eps[0] = (strain[2], 0.5 * (strain[0] + strain[1]))
            return np.ones(1, bool)
        ok = self._to_target(p, p)
        self._contacts_hydro = self._contacts
        if not ok:
            self._status[:] = FAILED
        return np.array([ok])

    def solve_stress(self, s1, s3, active=None) -> np.ndarray:
        """Strains carrying (s1, s3) [Pa]; commits and returns (1,) True when the servo
        converged (see the module docstring for a point that does not)."""
        targets = one_set_targets(s1, s3, active)
        if targets is None:
            return np.zeros(1, bool)
        return np.array([self._to_target(*targets)])

    def stress(self) -> np.ndarray:
        return self._stress.copy()

    def status(self) -> np.ndarray:
        return self._status.copy()

    def open_contacts(self) -> np.ndarray:
        """Contacts lost since the hydrostatic state (the drivers report an increase)."""
        return np.array([max(0, self._contacts_hydro - self._contacts)])

    def snapshot(self) -> _Snapshot:
        """The committed state, as a LAMMPS restart file and the model's bookkeeping."""
        return self._checkpoint()

    def restore(self, snap: _Snapshot, mask) -> None:
        if bool(np.asarray(mask).ravel()[0]):
            self._back_to(snap)

    def close(self) -> None:
        self.engine.close()

    def contact_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, |T|) (1, contacts) [N] of the current state (one rank's contacts under MPI)."""
        N, T = self.engine.contact_forces()
        return N[None, :], T[None, :]

    # ------------------------------------------------------------------ extras
    def packing_now(self) -> Packing:
        """The committed state as a :class:`~.packing.Packing` (with its restart file)."""
        pos, rad = self.engine.gather()
        snap = self._checkpoint()
        with open(snap.path, "rb") as fh:
            restart = fh.read()
        meta = dict(self.packing.metadata)
        return Packing(pos, rad, self.engine.box(), self.packing.reference_box, meta, restart)
