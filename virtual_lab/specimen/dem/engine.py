"""The LAMMPS engine behind the DEM specimen (the only module of the project that imports lammps).

:class:`LammpsEngine` holds one LAMMPS instance with one periodic, orthogonal cell of spheres
(``atom_style sphere``, no gravity) and the contact law of the project's ``no-slip`` tangential
law: pair style ``granular`` with

* ``hertz/material E 0 ν`` — F_n = 4/3 E* √R* α^{3/2}, E* = E / 2(1 − ν²) for two identical
  materials (LAMMPS ``mix_stiffnessE``), R* = r_i r_j / (r_i + r_j);
* ``tangential mindlin/force NULL 0 f`` — the *incremental* no-slip Mindlin stiffness
  dT = k_t a dξ with k_t = 8 G_eff = 4G / (2 − ν) (``NULL``: from E and ν, LAMMPS
  ``mix_stiffnessG``), a = √(R* α), capped at f·F_n.  This is ``NoSlip`` of
  :mod:`virtual_lab.specimen.contact` (dT = 2 G_p a dδ with G_p = 2G/(2 − ν)); LAMMPS' plain
  ``mindlin`` would be the total form T = k_t a ξ, which differs once a grows under a held δ.

The contact damping is switched off (``0`` prefactors).  The dynamics are damped by a drag on
the velocity relative to the affine field of the deforming cell (``fix langevin`` at zero
temperature with ``compute temp/deform`` as its temperature, time constant 100 dt, on the spin
too) and, while the cell is held, by Cundall's local non-viscous damping (``fix
damping/cundall``); both vanish at equilibrium and enter no contact history, so a converged state
is that of the elastic–frictional law alone.

The cell deforms affinely through velocities, never by remapping coordinates: LAMMPS integrates
the tangential spring from the relative velocity at the contact, so a coordinate remap would
deform the cell without loading a single tangential spring.  :meth:`LammpsEngine.move` adds the
affine velocity field of a constant box velocity to every particle, runs ``fix deform … vel …
remap v`` (images across the boundary get the box velocity) and takes the field off again.

Parallel runs: the same Python script runs on every MPI rank (``mpiexec -n K python …``); every
quantity the engine returns is a global reduction, identical on all ranks, so every rank takes the
same decisions.

References: LAMMPS documentation, ``pair_style granular``, ``fix deform``,
``fix damping/cundall`` (version 22 Jul 2025, the ``lammps`` wheel on PyPI); Thornton et al.
(2013) Powder Technol. 233, 30–46 (eq. 18, the incremental Mindlin force); Cundall (1987).
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import tempfile

import numpy as np

from ...errors import InputError, VirtualLabError

#: a contact with |T| >= (1 − this) f N counts as sliding: after a move that slid contacts the
#: relaxation unloads them slightly (to 0.99992–0.999999 of the limit on the loose-3d lattice),
#: while the lattice 0.02 psi below its sliding limit carries at most 0.99968
SLIDING_TOLERANCE = 1e-4

#: environment variable naming the directory shared by the MPI ranks (parallel.py sets it)
WORKDIR_VARIABLE = "VL_DEM_TMPDIR"
_ENGINES = 0  # engines started by this process (names their directories under MPI)

#: what to install when LAMMPS is missing (the command line prints it)
INSTALL_HINT = "pip install 'virtual_lab[dem]'"


class EngineMissing(VirtualLabError):
    """LAMMPS (the ``lammps`` wheel with its GRANULAR package) is not importable."""

    def __init__(self, why: str):
        super().__init__(f"the DEM specimen needs LAMMPS ({why}): {INSTALL_HINT}")


def _load_mpi_library() -> None:
    """The MPICH wheel puts ``libmpi.so.12`` in the environment's ``lib/``; the lammps wheel's
    library needs it loaded globally before ``import lammps``."""
    for prefix in (sys.prefix, sys.base_prefix):
        path = os.path.join(prefix, "lib", "libmpi.so.12")
        if os.path.exists(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            return


def import_lammps():
    """The ``lammps`` module, or :class:`EngineMissing` with the extra to install."""
    _load_mpi_library()
    try:
        import lammps
    except ImportError as exc:
        raise EngineMissing(f"import lammps failed: {exc}") from None
    return lammps


def available() -> bool:
    """Whether LAMMPS with pair style granular can be started here."""
    try:
        engine_probe()
    except EngineMissing:
        return False
    return True


def engine_probe() -> str:
    """LAMMPS version string; EngineMissing if it or its GRANULAR package is missing."""
    lammps = import_lammps()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        if not lmp.has_style("pair", "granular"):
            raise EngineMissing("this LAMMPS has no GRANULAR package")
        return str(lmp.version())
    finally:
        lmp.close()


def mpiexec_path() -> str:
    """``mpiexec`` of the MPICH wheel (beside this Python), or the one on PATH."""
    here = os.path.join(os.path.dirname(sys.executable), "mpiexec")
    if os.path.exists(here):
        return here
    import shutil

    found = shutil.which("mpiexec")
    if not found:
        raise EngineMissing("no mpiexec for --ranks > 1")
    return found


# ============================================================================ engine
class LammpsEngine:
    """One LAMMPS instance holding a periodic cell of spheres.

    ``positions`` (n, 3) [m] inside the cell [0, box); ``radii`` (n,) [m]; ``box`` (3,) [m];
    ``modulus`` E [Pa], ``poisson`` ν, ``friction`` f; ``density`` [kg/m³] (any value: the
    quasi-static state does not depend on it, only the cost does); ``damping`` Cundall's
    coefficient; ``dt_fraction`` of the contact time √(m_min/k_n,max) used as the time step.
    ``reference_box`` (3,) [m]: the cell strains are ε_i = 1 − L_i / L_ref,i (compression
    positive).
    """

    def __init__(self, positions, radii, box, *, modulus, poisson, friction, reference_box=None,
                 density=2650.0, damping=0.7, dt_fraction=0.15, skin_fraction=0.1, rotations=True):
        self.box0 = np.asarray(box, float).copy()
        self.radii = np.ascontiguousarray(radii, float)
        small = float(np.min(self.box0)) if self.box0.size == 3 else 0.0
        if not small > 4.0 * float(np.max(self.radii)):
            # LAMMPS keys a contact's history by the partner's atom id: in a cell shorter than
            # two diameters a sphere can touch two images of one sphere, whose tangential
            # springs would then be one (a single 6-sphere loose-3d cell shows it: sigma_xx !=
            # sigma_yy under an axisymmetric strain)
            raise InputError("box", self.box0.tolist(), "every cell length > 2 largest diameters "
                             f"({4.0 * float(np.max(self.radii))!r} m)")
        lammps = import_lammps()
        self._lammps = lammps
        self.positions0 = np.ascontiguousarray(positions, float)
        self.n = int(self.radii.size)
        self.mean_radius = float(self.radii.mean())
        self.reference_box = self.box0.copy() if reference_box is None else np.asarray(reference_box, float)
        self.modulus, self.poisson, self.friction = float(modulus), float(poisson), float(friction)
        self.density, self.damping = float(density), float(damping)
        self.rotations = bool(rotations)
        self.dt_fraction, self.skin = float(dt_fraction), float(skin_fraction) * 2.0 * float(self.radii.min())
        self.steps = 0  # timesteps run since this engine started (restores included)
        self.lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        if not self.lmp.has_style("pair", "granular"):
            raise EngineMissing("this LAMMPS has no GRANULAR package")
        self.workdir = self._make_workdir()
        self._build()

    def _make_workdir(self) -> str:
        """The directory of this engine's data and restart files.  LAMMPS reads and writes them
        on rank 0 but wants the same file name on every rank, so under MPI the directory is
        ``$VL_DEM_TMPDIR/engine-K`` (K counts the engines of this process, the same on every
        rank: every rank runs the same script); on one rank a private temporary directory."""
        global _ENGINES
        _ENGINES += 1
        if self.ranks == 1:
            self._tmp = tempfile.TemporaryDirectory(prefix="vl-dem-")
            return self._tmp.name
        base = os.environ.get(WORKDIR_VARIABLE)
        if not base:
            raise InputError(WORKDIR_VARIABLE, None, "a directory for the engine's files, the same on every MPI "
                             "rank (virtual_lab.specimen.dem.parallel sets it)")
        path = os.path.join(base, f"engine-{_ENGINES}")
        if self.rank == 0:
            os.makedirs(path, exist_ok=True)
        self._tmp = None
        return path

    # ------------------------------------------------------------------ setup
    @property
    def ranks(self) -> int:
        return int(self.lmp.extract_setting("world_size"))

    @property
    def rank(self) -> int:
        return int(self.lmp.extract_setting("world_rank"))

    def _data_file(self) -> str:
        path = os.path.join(self.workdir, "packing.data")
        if self.rank == 0:
            lines = ["virtual_lab DEM packing", "", f"{self.n} atoms", "1 atom types", "",
                     f"0 {float(self.box0[0])!r} xlo xhi", f"0 {float(self.box0[1])!r} ylo yhi",
                     f"0 {float(self.box0[2])!r} zlo zhi",
                     "", "Atoms # sphere", ""]
            for i, (x, r) in enumerate(zip(self.positions0, self.radii)):
                lines.append(f"{i + 1} 1 {float(2.0 * r)!r} {self.density!r} {float(x[0])!r} {float(x[1])!r} {float(x[2])!r}")
            tmp = path + ".part"
            with open(tmp, "w") as fh:
                fh.write("\n".join(lines) + "\n")
            os.replace(tmp, path)
        self.lmp.command("variable barrier equal 0")  # ranks wait for rank 0 at the next command
        return path

    def _build(self):
        path = self._data_file()
        cmd = self.lmp.command
        for line in ("units si", "atom_style sphere", "dimension 3", "boundary p p p",
                     "atom_modify map array", "comm_modify vel yes"):
            cmd(line)
        cmd(f"read_data {path}")
        cmd("pair_style granular")
        self.set_friction(self.friction)
        self._settings()

    def set_friction(self, friction: float) -> None:
        """Contact law with friction coefficient ``friction`` (the packing generation sets a
        different one while it compresses)."""
        self.friction = float(friction)
        # the cutoff is given explicitly (the largest contact distance, 2 r_max): a pair style
        # read back by read_restart otherwise sizes its cutoff before it knows the radii and
        # misses about a third of the contacts (144 -> 88 on the 48-sphere loose-3d lattice)
        cutoff = 2.0 * float(self.radii.max())
        self.lmp.command(f"pair_coeff * * hertz/material {self.modulus!r} 0.0 {self.poisson!r} "
                         f"tangential mindlin/force NULL 0.0 {self.friction!r} damping viscoelastic "
                         f"cutoff {cutoff!r}")
        self._setup = True

    def _settings(self):
        """Everything a restart file does not hold: integrator, damping, computes, time step."""
        cmd = self.lmp.command
        cmd(f"neighbor {self.skin!r} bin")
        # the ghost cutoff is set explicitly: after read_restart LAMMPS would otherwise size it
        # before the granular pair style knows the radii, and contacts across the boundary vanish
        cmd(f"comm_modify vel yes cutoff {2.0 * float(self.radii.max()) + 2.0 * self.skin!r}")
        cmd("neigh_modify delay 0 every 1 check yes")
        # the regular arrays do not rotate by symmetry (arrays.py); their DEM runs hold the
        # rotations at zero so that round-off cannot start the lattice's zero-stiffness rolling
        # ("gear") modes; random packings rotate
        cmd("fix integrate all nve/sphere" if self.rotations else "fix integrate all nve")
        self.dt = self._time_step()
        # the contact forces of each particle, stored before the damping fixes add theirs (fixes
        # act in the order they are defined): the unbalanced force leaves the damping out
        cmd("fix fpair all store/force")
        # drag on the velocity relative to the affine field of a deforming cell (a Langevin
        # thermostat at zero temperature whose temperature removes fix deform's streaming
        # velocity; held cell: no streaming velocity), on the spin too
        tau = 100.0 * self.dt
        cmd("compute tflow all temp/deform")
        cmd(f"fix drag all langevin 0.0 0.0 {tau!r} 1 zero no" + (" omega yes" if self.rotations else ""))
        cmd("fix_modify drag temp tflow")
        self._cundall = False
        self._damping(True)
        cmd("compute pvir all pressure NULL virial")
        cmd("compute contacts all pair/local force p4 cutoff radius")
        cmd("compute fnsum all reduce sum c_contacts[1] inputs local")
        cmd("compute catom all contact/atom")
        cmd("compute csum all reduce sum c_catom")
        cmd("variable fres atom sqrt(f_fpair[1]^2+f_fpair[2]^2+f_fpair[3]^2)")
        cmd("compute fres all reduce sum v_fres")
        cmd("variable rankval atom 0.0")
        cmd("compute ranksum all reduce sum v_rankval")
        # thermo output at the first and last step of every run makes LAMMPS tally the virial there
        cmd("thermo_style custom step c_pvir[1] c_pvir[2] c_pvir[3] c_fres c_fnsum c_csum")
        cmd("thermo_modify norm no lost error")
        self.dt = self._time_step()
        cmd(f"timestep {self.dt!r}")

    def _damping(self, on: bool) -> None:
        """Cundall's local non-viscous damping (−damping · |F| sign(v) per component) while the
        cell is held: it vanishes at equilibrium and enters no contact history.  Off during a
        move, where v carries the affine field and the damping would resist the deformation
        itself.  A fix added or removed takes effect at the next run with set-up (``_setup``)."""
        if self.damping <= 0 or on == self._cundall:
            return
        if on:
            self.lmp.command(f"fix damp all damping/cundall {self.damping!r} {self.damping!r}")
        else:
            self.lmp.command("unfix damp")
        self._cundall = on
        self._setup = True

    def _time_step(self) -> float:
        """dt = dt_fraction · √(m_min / k_max), k the Hertz normal stiffness 2 E* a at an overlap
        of 1 % of the smallest radius — far above the overlaps at the stresses of a triaxial test
        (about 0.05 % at 30 psi for E = 10⁷ psi), so the step is stable there."""
        r = float(self.radii.min())
        m = self.density * 4.0 / 3.0 * math.pi * r**3
        estar = self.modulus / (2.0 * (1.0 - self.poisson**2))
        k = 2.0 * estar * math.sqrt(0.5 * r * 0.01 * r)
        return self.dt_fraction * math.sqrt(m / k)

    # ------------------------------------------------------------------ observables
    def _global(self, name: str) -> float:
        return float(self.lmp.extract_compute(name, self._lammps.LMP_STYLE_GLOBAL, self._lammps.LMP_TYPE_SCALAR))

    def box(self) -> np.ndarray:
        lo, hi = self.lmp.extract_box()[:2]
        return np.array(hi) - np.array(lo)

    def strain(self) -> np.ndarray:
        """(3,) cell strains 1 − L/L_ref, compression positive."""
        return 1.0 - self.box() / self.reference_box

    def measure(self) -> dict:
        """The state of the current configuration, global over the ranks:

        ``stress`` (3,) σ_xx, σ_yy, σ_zz [Pa], compression positive (virial of the contact forces;
        the kinetic part is left out, it vanishes at quasi-static equilibrium); ``unbalanced`` the
        unbalanced-force ratio, mean |resultant force| over the particles / mean normal contact
        force over the contacts (YADE's ``unbalancedForce``; the damping force is left out);
        ``contacts`` the number of contacts; ``sliding`` the fraction of them at the Coulomb limit
        |T| >= (1 − :data:`SLIDING_TOLERANCE`) f N.
        """
        self.lmp.command("run 0 post no")
        self._setup = False
        vec = self.lmp.extract_compute("pvir", self._lammps.LMP_STYLE_GLOBAL, self._lammps.LMP_TYPE_VECTOR)
        stress = np.array([vec[0], vec[1], vec[2]], float)
        fres = self._global("fres")
        fn = self._global("fnsum")
        nc = int(round(0.5 * self._global("csum")))
        arr = self.lmp.numpy.extract_compute("contacts", self._lammps.LMP_STYLE_LOCAL, self._lammps.LMP_TYPE_ARRAY)
        slid = 0
        if arr is not None and np.size(arr):
            arr = np.asarray(arr).reshape(-1, 2)
            live = arr[:, 0] > 0
            slid = int(np.count_nonzero(arr[live, 1] >= (1.0 - SLIDING_TOLERANCE) * self.friction * arr[live, 0]))
        slid = int(round(self._sum_over_ranks(slid)))
        if nc == 0 or fn <= 0:
            unbalanced = 0.0  # no contact network: nothing to balance (a gas)
        else:
            unbalanced = (fres / self.n) / (fn / nc)
        return {"stress": stress, "unbalanced": float(unbalanced), "contacts": nc,
                "sliding": (slid / nc) if nc else 0.0}

    def contact_forces(self) -> tuple[np.ndarray, np.ndarray]:
        """(normal forces N, tangential force magnitudes |T|) [N] of the contacts held by this
        rank (all of them on one rank), in LAMMPS' pair order."""
        self.lmp.command("run 0 post no")
        arr = self.lmp.numpy.extract_compute("contacts", self._lammps.LMP_STYLE_LOCAL, self._lammps.LMP_TYPE_ARRAY)
        arr = np.zeros((0, 2)) if arr is None or not np.size(arr) else np.asarray(arr, float).reshape(-1, 2)
        live = arr[:, 0] > 0
        return arr[live, 0].copy(), arr[live, 1].copy()

    def _sum_over_ranks(self, value: float) -> float:
        """Sum of a per-rank number over the ranks through LAMMPS itself (no mpi4py): each rank
        defines the atom-style variable as its number on its first local atom and zero elsewhere
        (a variable's text may differ between ranks), and a ``compute reduce`` adds it up."""
        if self.ranks == 1:
            return float(value)
        ids = self.lmp.numpy.extract_atom("id")
        nlocal = int(self.lmp.extract_global("nlocal"))
        first = int(ids[0]) if nlocal > 0 else 0
        self.lmp.command(f"variable rankval atom (id=={first})*{float(value)!r}")
        # LAMMPS caches a compute's value within a time step until the next set-up: called once
        # after each set-up run (measure)
        total = self._global("ranksum")
        self.lmp.command("variable rankval atom 0.0")
        return total

    def gather(self):
        """(positions (n, 3) [m] wrapped into the cell, radii (n,) [m]) in atom-id order, on every rank."""
        x = np.ctypeslib.as_array(self.lmp.gather_atoms("x", 1, 3), shape=(self.n * 3,)).reshape(self.n, 3)
        rad = np.ctypeslib.as_array(self.lmp.gather_atoms("radius", 1, 1), shape=(self.n,))
        lo = np.array(self.lmp.extract_box()[0])
        pos = np.mod(np.array(x, float) - lo, self.box())
        return pos, np.array(rad, float)

    # ------------------------------------------------------------------ motion
    def run(self, steps: int) -> None:
        """``steps`` time steps with the cell held (set-up only when a fix, the box or the
        contact law changed since the last run)."""
        if steps > 0:
            self._damping(True)
            self.lmp.command(f"run {int(steps)} pre {'yes' if self._setup else 'no'} post no")
            self._setup = False
            self.steps += int(steps)

    def move(self, dstrain, steps: int, damped: bool = False) -> None:
        """Deform the cell affinely by ``dstrain`` (3,) (compression positive, relative to the
        reference box) at a constant box velocity over ``steps`` time steps.  ``damped`` keeps
        Cundall's damping on (its force, at most damping · |unbalanced force|, then also resists
        the affine motion: for the small moves of a servo near equilibrium)."""
        dstrain = np.asarray(dstrain, float)
        steps = max(int(steps), 1)
        T = steps * self.dt
        vel = -dstrain * self.reference_box / T  # dL/dt per axis [m/s]
        self._damping(bool(damped))
        # fix deform changes the box at the end of a step, after the forces of the step were
        # computed with the atoms already moved: images across the boundary would lag the atoms
        # by one step's deformation (a dimer across the boundary carried a normal force 0.35 %
        # off its twin inside after 10 steps of 1e-7 strain).  So the box is set one step ahead
        # before the run and put back after it.  change_box wraps the atoms into the new box
        # while the velocities carry no affine field (a wrap then needs no velocity remap);
        # the field is added after it.
        self._shift_box(vel, +1.0)
        self._affine_velocity(vel, +1.0)
        axes = " ".join(f"{a} vel {float(v)!r}" for a, v in zip("xyz", vel))
        self.lmp.command(f"fix cell all deform 1 {axes} remap v units box")
        self.lmp.command(f"run {steps} pre yes post no")
        self.steps += steps
        self.lmp.command("unfix cell")
        self._affine_velocity(vel, -1.0)
        self._shift_box(vel, -1.0)
        self.lmp.command("velocity all zero linear")  # no drift of the whole cell
        self._setup = True  # the box changed: neighbour lists of the wrapped atoms at the next run

    def _shift_box(self, vel, sign: float) -> None:
        """Change the cell lengths by ``sign`` · one time step's deformation, about the centre
        (as fix deform's ``vel`` does)."""
        half = 0.5 * sign * np.asarray(vel, float) * self.dt
        parts = [f"{a} delta {float(-h)!r} {float(h)!r}" for a, h in zip("xyz", half) if h != 0.0]
        if parts:
            self.lmp.command("change_box all " + " ".join(parts) + " units box")

    def _affine_velocity(self, vel, sign: float) -> None:
        """Add (sign = +1) or take off (−1) the affine field v_i = (dL_i/dt)(x_i − c_i)/L_i of a
        cell whose lengths change at ``vel`` about its centre c."""
        (lo, hi) = self.lmp.extract_box()[:2]
        for k, axis in enumerate("xyz"):
            if vel[k] == 0.0:
                continue
            c = 0.5 * (lo[k] + hi[k])
            L = hi[k] - lo[k]
            self.lmp.command(f"variable aff{axis} atom v{axis}+{float(sign * vel[k] / L)!r}*({axis}-{float(c)!r})")
            self.lmp.command(f"set group all v{axis} v_aff{axis}")

    def zero_velocities(self) -> None:
        self.lmp.command("velocity all set 0.0 0.0 0.0")
        self.lmp.command("set group all omega 0.0 0.0 0.0")

    # ------------------------------------------------------------------ snapshot / restore
    def save_state(self, name: str) -> str:
        """Write the whole state (atoms, velocities, angular velocities, box, contact history of
        the granular pair style) to a LAMMPS binary restart file; returns its path."""
        path = os.path.join(self.workdir, f"{name}.restart")
        self.lmp.command(f"write_restart {path}")
        return path

    def load_state(self, path: str) -> None:
        """Put the state of a restart file back: atoms, velocities, angular velocities, cell and
        the contact history (normal and tangential) of the granular pair style; a state saved,
        loaded and measured gives the same stress bit for bit."""
        self.lmp.command("clear")
        self.lmp.command("atom_modify map array")
        self.lmp.command(f"read_restart {path}")
        self.set_friction(self.friction)  # the explicit cutoff (see set_friction)
        self._settings()
        # a set-up run hands the restart's per-atom contact history to the pair style's fix
        # (change_box refuses to run before that); set-up runs update no history
        self.lmp.command("run 0 post no")
        self._setup = False

    def close(self) -> None:
        self._rank0 = getattr(self, "lmp", None) is None or self.rank == 0
        if getattr(self, "lmp", None) is not None:
            self.lmp.close()
            self.lmp = None
        if getattr(self, "_tmp", None) is not None:
            self._tmp.cleanup()
            self._tmp = None
        elif getattr(self, "workdir", None) is not None and self._rank0:
            import shutil

            shutil.rmtree(self.workdir, ignore_errors=True)
        self.workdir = None

    def __del__(self):  # pragma: no cover - interpreter shutdown
        try:
            self.close()
        except Exception:
            pass



